"""``fttestbed scenario random|check``: make or validate scenario files.

``random --seed S [--robot NAME|FILE] [--tool-site SITE] [--spread RAD] [--far]`` writes a paper-like random scenario
(:func:`fttestbed.scenario.random.random_scenario`: ten 0.254 m spheres that spare the start
and goal configurations) as TOML to ``-o`` or stdout. ``check FILE...`` loads each file
(format, obstacles, IK reachability of the start and goal poses) and prints its summary;
a file that fails prints its one-line error and the command exits 2 after checking the rest.

Why: a scenario is the input of every other command; these two make a valid one and tell
why an invalid one is refused, before any planning time is spent. The format is documented
in docs/scenario_format.md.
"""

from __future__ import annotations

import argparse

from ..errors import FTError
from .common import EXIT_ERROR, EXIT_OK, Parser, finite_float, print_error, seed_int, write_or_print
from ..scenario.format import load_scenario
from ..scenario.random import random_scenario


def _setup_scenario(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("scenario", help="make or check scenario files",
                       description="Make a random scenario, or validate scenario files.")
    ssub = p.add_subparsers(dest="action", metavar="ACTION", required=True, parser_class=Parser)
    r = ssub.add_parser("random", help="write a random paper-like scenario (10 spheres of 0.254 m)",
                        description="A paper-like random task from --seed: a random start configuration, "
                                    "a goal configuration a joint-space step of at most +-SPREAD rad per "
                                    "joint away (tools above the floor, >= 0.3 m apart), their tool poses as "
                                    "start and goal, and 10 spheres of diameter 0.254 m that spare the arm "
                                    "at both. --far: the v0.1.0 task (start and goal from independent random "
                                    "configurations, [obstacles_random] with the seed), which rarely plans.")
    r.add_argument("--seed", type=seed_int, required=True, help="random seed (integer >= 0)")
    r.add_argument("--spread", type=finite_float, default=0.6, metavar="RAD",
                   help="largest start-to-goal step per joint [rad] (default: 0.6)")
    r.add_argument("--far", action="store_true", help="independent start and goal (the v0.1.0 behaviour)")
    r.add_argument("--robot", default="pa10", metavar="NAME|FILE",
                   help="bundled robot or MJCF file path (default: pa10)")
    r.add_argument("--tool-site", default=None, metavar="SITE",
                   help="name of the tool site in the MJCF (default: tool; Menagerie arms: e.g. attachment_site)")
    r.add_argument("-o", "--output", metavar="FILE", help="output TOML file (default: stdout)")
    r.set_defaults(func=_cmd_scenario_random)
    c = ssub.add_parser("check", help="validate scenario files and print a summary",
                        description="Validate each FILE (format, obstacles, IK reachability of the "
                                    "start and goal poses, no start/goal tool point or robot base inside "
                                    "an obstacle, angles within +-1e4 deg, at most 100 random spheres) and "
                                    "print a summary. Exit 2 if any fails.")
    c.add_argument("files", nargs="+", metavar="FILE",
                   help="scenario TOML files (relative paths: from the working directory)")
    c.set_defaults(func=_cmd_scenario_check)


def _cmd_scenario_random(args: argparse.Namespace) -> int:
    s = random_scenario(args.seed, robot=args.robot, spread=args.spread, far=args.far, tool_site=args.tool_site)
    write_or_print(s.to_toml(), args.output)
    if args.output not in (None, "-"):
        print(f"wrote {args.output}: {s.name} ({s.robot.name}, {len(s.obstacles)} obstacles)")
    return EXIT_OK


def _cmd_scenario_check(args: argparse.Namespace) -> int:
    failed = 0
    for k, path in enumerate(args.files):
        try:
            s = load_scenario(path)
            s.check_reachable()
        except FTError as exc:
            failed += 1
            print_error(exc)
            continue
        if k:
            print()
        print(f"{path}: ok")
        print("\n".join("  " + line for line in s.summary().splitlines()))
    return EXIT_ERROR if failed else EXIT_OK


COMMANDS = [_setup_scenario]
