"""``fttestbed audit``: the exhaustive per-instant failure-tolerance check of a path ([14]).

Reads a scenario and a path (a plan's nominal path with ``--plan``, bound to the scenario as
``simulate --plan`` binds it (``cli.sim.load_or_plan``), or a path file), certifies the
path itself at the margin (``path_collides``), and for each sampled instant and each joint
asks whether a collision-free motion to the goal exists with that joint locked there
(:func:`fttestbed.experiments.audit.audit`: OMPL search with certified edges, ``--planner``
and ``--time-limit`` per cell). Writes audit.json (format ``fttestbed.audit/1``), optionally
the map picture, and prints the map as a text table.

Why a command: the audit is the independent baseline the planner's guarantee is compared
with; running it from the CLI on the same scenario and plan files keeps the two comparable.
Exit 0 when the audit ran (whatever the statuses; the summary line says whether the path is
collision free), 2 on bad input (a stale or foreign plan too).
"""

from __future__ import annotations

import argparse

import numpy as np

from .common import EXIT_OK, bounded_int, finite_float, nonneg_int, positive_int
from ..experiments.audit import DEFAULT_PLANNER, DEFAULT_TIME_LIMIT, audit
from ..experiments.audit_ompl import PLANNERS
from ..experiments.audit_paths import PATH_POSE_TOL
from ..io import staged_outputs
from ..scenario.format import load_scenario
from .sim import load_or_plan
from ..viz.audit_plot import plot_audit

#: Largest --instants (each instant runs one OMPL query per audited joint).
MAX_INSTANTS = 2000


def _joint_list(text: str) -> list[int]:
    try:
        return [int(x) for x in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected 1-based joints like 1,2,5, got {text!r}") from None


def _setup_audit(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "audit", help="exhaustive per-instant check of a path: where would a locked joint strand the arm?",
        description="For each selected joint and each of N instants along a path (evenly in the path "
                    "parameter, both ends included), decide whether the goal pose is still reachable with "
                    "that joint locked, without collision at the scenario's margin: goal targets on the "
                    "free arcs of the goal's self-motion manifolds (none: no_goal), then an OMPL search with "
                    "certified motion edges within --time-limit (reachable, or not_found: OMPL ran out of "
                    "time, which is NOT a proof that no escape exists). The path itself is certified at the "
                    "margin first: instants on a segment that is not collision free are path_collides. "
                    "Writes audit.json (fttestbed.audit/1) and prints the map.")
    p.add_argument("scenario", metavar="SCENARIO", help="scenario TOML file")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--plan", metavar="PLAN",
                     help="audit this plan's nominal path (fttestbed plan -o); refused with exit 2 if it was "
                          "made for other inputs or its content does not re-certify (as simulate --plan)")
    src.add_argument("--path", metavar="FILE",
                     help="audit a path file: .npz with array 'qpos' or .csv rows, (T, dof) joint positions "
                          f"[rad]; first row on the start pose, last on the goal pose (within {PATH_POSE_TOL:g})")
    p.add_argument("--instants", type=bounded_int(2, MAX_INSTANTS), default=None, metavar="N",
                   help=f"instants along the path, 2..{MAX_INSTANTS} (default: one per path row)")
    p.add_argument("--joints", type=_joint_list, default=None, metavar="J,J,...",
                   help="1-based joints to audit (default: all)")
    p.add_argument("--time-limit", type=finite_float, default=DEFAULT_TIME_LIMIT, metavar="S",
                   help=f"OMPL budget per cell [s] (default: {DEFAULT_TIME_LIMIT:g})")
    p.add_argument("--planner", default=DEFAULT_PLANNER,
                   help=f"OMPL planner: {', '.join(PLANNERS)} (default: {DEFAULT_PLANNER})")
    p.add_argument("--seed", type=nonneg_int, default=None,
                   help="random seed, integer >= 0 (goal manifolds and OMPL; default: the scenario's planner.seed)")
    p.add_argument("--workers", type=positive_int, default=1, help="processes for the OMPL cells (default: 1)")
    p.add_argument("-o", "--output", metavar="FILE", required=True, help="output audit JSON")
    p.add_argument("--plot", metavar="FILE", default=None, help="also draw the map (.png, .pdf, .svg)")
    p.set_defaults(func=_cmd_audit)


def _cmd_audit(args: argparse.Namespace) -> int:
    with staged_outputs() as stage:  # an unwritable -o / --plot fails before the audit
        out_json = stage(args.output)
        out_plot = stage(args.plot) if args.plot else None
        if args.plan:  # the binding of simulate --plan: inputs, content, consistency, re-certification
            scenario, path = load_or_plan(argparse.Namespace(scenario=args.scenario, plan=args.plan, force=False))
        else:
            scenario, path = load_scenario(args.scenario), args.path
        seed = scenario.planner.seed if args.seed is None else args.seed
        result = audit(scenario, path, instants=args.instants, joints=args.joints, time_limit=args.time_limit,
                       planner=args.planner, rng=np.random.default_rng(seed), workers=args.workers)
        result.save(out_json)
        if out_plot is not None:
            plot_audit(result, out_plot)
    print(result.table())
    print(f"wrote {args.output}" + (f" and {args.plot}" if args.plot else ""))
    return EXIT_OK


COMMANDS = [_setup_audit]
