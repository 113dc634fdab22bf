"""Command-line interface: ``fttestbed <command> ...`` (also ``python -m fttestbed``).

Commands:

* ``fttestbed info [--robot pa10]``: model summary and the MUJOCO_GL value.
* ``fttestbed scenario random --seed S [--robot pa10] [-o FILE]``: a random paper-like
  scenario as TOML (to FILE, else to stdout).
* ``fttestbed scenario check FILE...``: validate scenario files (and IK reachability of
  their start and goal poses) and print a summary of each.

Errors: any ``fttestbed.FTError``, ``OSError`` (unreadable/unwritable file) or ``ValueError``
becomes one line ``fttestbed: error: <message>`` on stderr and exit code 2 (no traceback);
bad command-line usage also exits 2 with one line; Ctrl-C exits 130. Output files are
written atomically (``fttestbed.io.atomic_write``), so a failing command leaves none behind.

Adding a command ``foo``: write ``_setup_foo(sub)`` that calls ``sub.add_parser("foo", ...)``,
adds its arguments and ``set_defaults(func=_cmd_foo)``; write ``_cmd_foo(args) -> int``
(raise FTError for bad input, return the exit code); append ``_setup_foo`` to ``COMMANDS``.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Callable, Sequence

import mujoco
import numpy as np

from . import __version__
from .errors import FTError
from .io import atomic_write
from .robot import ROBOTS, load_robot

PROG = "fttestbed"
#: Exit codes.
EXIT_OK, EXIT_ERROR, EXIT_INTERRUPT = 0, 2, 130


class UsageError(Exception):
    """Bad command line (reported like any other error: one line, exit 2)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse would print the usage block and exit
        raise UsageError(f"{message} (see '{self.prog} -h')")


def _one_line(text: str) -> str:
    return "; ".join(part.strip() for part in str(text).splitlines() if part.strip()) or "unknown error"


def error_message(exc: BaseException) -> str:
    """The one-line text the CLI prints for ``exc``."""
    if isinstance(exc, OSError) and exc.strerror:
        where = exc.filename if exc.filename is not None else ""
        return _one_line(f"{where}: {exc.strerror}" if where else exc.strerror)
    return _one_line(str(exc) or type(exc).__name__)


def _nonneg_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}")
    return value


def _write_or_print(text: str, output: str | None) -> None:
    if output is None or output == "-":
        sys.stdout.write(text)
    else:
        atomic_write(output, text)


# ---------------------------------------------------------------------- info
def _setup_info(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("info", help="summary of a robot model and of the rendering backend",
                       description="Print a robot model's joints, task, link lengths, joint limits "
                                   "[deg], masses and Lipschitz bound, and the MUJOCO_GL value.")
    p.add_argument("--robot", default="pa10",
                   help=f"bundled robot ({', '.join(ROBOTS)}) or path to an MJCF .xml (default: pa10)")
    p.set_defaults(func=_cmd_info)


def _cmd_info(args: argparse.Namespace) -> int:
    from .scenario import workspace

    robot = load_robot(args.robot)
    m = robot.model
    ws = workspace(robot)
    tool = robot.forward(robot.home)
    out = [
        f"robot: {robot.name} ({robot.path})",
        f"dof: {robot.dof}, task: {robot.task} ({robot.task_dim}-D), redundancy r = {robot.redundancy}",
        "joints (limits [deg, m] recorded in the model: on = enforced, off = recorded only):",
        f"  {'#':>2} {'name':<10} {'type':<6} {'axis':<16} {'limits':<20} {'R_i [m/rad]':>11}",
    ]
    for j in range(robot.dof):
        jtype = mujoco.mjtJoint(m.jnt_type[j]).name.removeprefix("mjJNT_").lower()
        axis = "[" + " ".join(f"{a:g}" for a in m.jnt_axis[j]) + "]"
        lo, hi = np.degrees(robot.limits[j]) if jtype == "hinge" else robot.limits[j]
        lim = f"[{lo:.1f}, {hi:.1f}]" if lo < hi else "none"
        if lo < hi:
            lim += " on" if robot.limited[j] else " off"
        out.append(f"  {j + 1:>2} {robot.joint_names[j]:<10} {jtype:<6} {axis:<16} {lim:<20} "
                   f"{robot.lipschitz[j]:>11.3f}")
    out.append("links (offset from the parent body [m], mass [kg]):")
    total = 0.0
    for b in range(1, m.nbody):
        total += float(m.body_mass[b])
        out.append(f"  {m.body(b).name or f'body{b}':<10} {np.linalg.norm(m.body_pos[b]):>7.3f} "
                   f"{m.body_mass[b]:>8.3f}")
    out.append(f"  {'tool site':<10} {np.linalg.norm(m.site_pos[robot.site_id]):>7.3f}   (offset in "
               f"{m.body(int(m.site_bodyid[robot.site_id])).name})")
    out += [
        f"total mass: {total:.3f} kg",
        f"Lipschitz bound R [m/rad]: {np.round(robot.lipschitz, 4).tolist()}",
        f"shoulder point: {np.round(ws.shoulder, 4).tolist()} m, reach bound: {ws.reach:.4f} m",
        f"home [deg]: {np.round(np.degrees(robot.home), 2).tolist()}, tool at home: "
        f"{np.round(tool.position, 4).tolist()} m",
        f"MUJOCO_GL: {os.environ.get('MUJOCO_GL', '(unset)')}",
    ]
    print("\n".join(out))
    return EXIT_OK


# ------------------------------------------------------------------ scenario
def _setup_scenario(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("scenario", help="make or check scenario files",
                       description="Make a random scenario, or validate scenario files.")
    ssub = p.add_subparsers(dest="action", metavar="ACTION", required=True, parser_class=_Parser)
    r = ssub.add_parser("random", help="write a random paper-like scenario (10 spheres of 0.254 m)",
                        description="A random start and goal pose (FK of random configurations, "
                                    "tool above the floor, > 0.3 m apart) and 10 random spheres of "
                                    "diameter 0.254 m, all from --seed.")
    r.add_argument("--seed", type=_nonneg_int, required=True, help="random seed (integer >= 0)")
    r.add_argument("--robot", default="pa10", help="bundled robot or MJCF path (default: pa10)")
    r.add_argument("-o", "--output", metavar="FILE", help="output TOML file (default: stdout)")
    r.set_defaults(func=_cmd_scenario_random)
    c = ssub.add_parser("check", help="validate scenario files and print a summary",
                        description="Validate each FILE (format, obstacles, IK reachability of the "
                                    "start and goal poses) and print a summary. Exit 2 if any fails.")
    c.add_argument("files", nargs="+", metavar="FILE")
    c.set_defaults(func=_cmd_scenario_check)


def _cmd_scenario_random(args: argparse.Namespace) -> int:
    from .scenario import random_scenario

    s = random_scenario(args.seed, robot=args.robot)
    _write_or_print(s.to_toml(), args.output)
    if args.output not in (None, "-"):
        print(f"wrote {args.output}: {s.name} ({s.robot.name}, {len(s.obstacles)} obstacles)")
    return EXIT_OK


def _cmd_scenario_check(args: argparse.Namespace) -> int:
    from .scenario import load_scenario

    failed = 0
    for k, path in enumerate(args.files):
        try:
            s = load_scenario(path)
            s.check_reachable()
        except FTError as exc:
            failed += 1
            _print_error(exc)
            continue
        if k:
            print()
        print(f"{path}: ok")
        print("\n".join("  " + line for line in s.summary().splitlines()))
    return EXIT_ERROR if failed else EXIT_OK


#: Parser set-up functions, one per top-level command, in help order.
COMMANDS: list[Callable[[argparse._SubParsersAction], None]] = [_setup_info, _setup_scenario]


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog=PROG, description="MuJoCo testbed for failure-tolerant path planning of "
                                            "redundant arms.")
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True, parser_class=_Parser)
    for setup in COMMANDS:
        setup(sub)
    return parser


def _print_error(exc: BaseException) -> None:
    print(f"{PROG}: error: {error_message(exc)}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI with ``argv`` (default: ``sys.argv[1:]``); return the exit code."""
    try:
        try:
            args = build_parser().parse_args(argv)
        except SystemExit as exc:  # -h / --version
            return int(exc.code or 0) if not isinstance(exc.code, str) else EXIT_ERROR
        return int(args.func(args))
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPT
    except (FTError, UsageError, OSError, ValueError) as exc:
        _print_error(exc)
        return EXIT_ERROR


if __name__ == "__main__":
    raise SystemExit(main())
