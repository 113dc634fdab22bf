"""``fttestbed plan`` and ``fttestbed plot``: the failure-tolerant planner and its failure surface.

``plan SCENARIO -o plan.json`` runs :func:`fttestbed.planning.planner.plan` with
``--seed`` (and ``--time-budget``), binds the plan to the scenario's inputs
(``Plan.bound``: per-field digests, see :mod:`fttestbed.planning.binding`) and writes the
plan JSON plus its wall-clock ``.timing.json`` (kept apart so equal inputs give equal plan
bytes), then prints the Table-I-style summary.

``plot plan.json -o fig.png`` reads a plan with the one plan codec
(``PlanRecord.read_json``) and draws its failure surface (paper Fig. 4) for ``--pairs``,
optionally with an executed ``--trajectory``.

Why together: both are about one plan file, and plot never re-plans.
"""

from __future__ import annotations

import argparse

import numpy as np

from .common import EXIT_OK, check_outputs, finite_float, joint_pair, seed_int
from ..io import atomic_write, check_file_name, staged_outputs
from ..planning.plan_record import PlanRecord, timing_path
from ..planning.planner import plan
from ..scenario.format import load_scenario
from ..viz.plot import plot_failure_surface


def _setup_plan(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plan", help="plan a failure-tolerant motion for a scenario",
                       description="Load SCENARIO, run the failure-tolerant planner and write the "
                                   "plan JSON; print the Table-I-style summary, timing and counts. "
                                   "No plan (PlanningError): one-line error, exit 2, no file. The plan "
                                   "records digests of its inputs (simulate/render --plan check them) and "
                                   "no wall-clock time: the same scenario and seed give the same bytes; "
                                   "timings go to <plan>.timing.json next to it.")
    p.add_argument("scenario", metavar="SCENARIO", help="scenario TOML file")
    p.add_argument("-o", "--output", metavar="FILE", required=True,
                   help="output plan JSON (plus FILE's .timing.json: wall time per planner step [s])")
    p.add_argument("--seed", type=seed_int,
                   help="planner random seed, integer >= 0 (default: the scenario's planner.seed, 0 if unset)")
    p.add_argument("--time-budget", type=_positive_seconds, metavar="S",
                   help="wall-time budget of the search [s] (default: the scenario's planner.time_budget_s, "
                        "60 if unset); when spent: one-line error naming the stage, exit 2")
    p.set_defaults(func=_cmd_plan)


def _positive_seconds(text: str) -> float:
    value = finite_float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a number of seconds > 0, got {text!r}")
    return value


def _cmd_plan(args: argparse.Namespace) -> int:
    check_file_name(args.output)  # before timing_path derives a name from it
    check_outputs([args.scenario], {"--output": args.output, "--output (timings)": timing_path(args.output)})
    with staged_outputs() as stage:  # an unwritable -o fails before planning
        out_plan, out_timing = stage(args.output), stage(timing_path(args.output))
        s = load_scenario(args.scenario)
        seed = s.planner.seed if args.seed is None else args.seed
        result = plan(s, np.random.default_rng(seed), time_budget_s=args.time_budget).bound(s, seed)
        atomic_write(out_plan, result.to_json())
        atomic_write(out_timing, result.timing_json())
    t = result.timing_s or {}
    timing = ", ".join(f"{k} {v:.2f}" for k, v in t.items())
    out = [
        f"scenario: {result.scenario_name or s.name} ({result.robot.name}, {len(result.scene.obstacles)} obstacles)",
        result.table(),
        f"timing [s]: {timing}",
        f"surface paths: {len(result.surface_paths)}, gamma_g samples: {len(result.gamma_g)}, "
        f"(theta_s, gamma_g) pairs tried: {result.pairs_tried}, collision checks: {result.collision_checks}",
        f"critical joints: {', '.join(map(str, result.critical_joints)) or 'none'}",
        f"wrote {args.output} (timings: {timing_path(args.output)})",
    ]
    print("\n".join(out))
    return EXIT_OK


# ---------------------------------------------------------------------- plot
def _setup_plot(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plot", help="draw a plan's failure surface (paper Fig. 4)",
                       description="Draw the failure surface of a plan JSON as joint-pair "
                                   "projections (default for 7 joints: 1,3 2,7 5,6; a 3-DOF arm "
                                   "without --pairs gets the 3-D C-space picture).")
    p.add_argument("plan", metavar="PLAN", help="plan JSON (fttestbed plan -o)")
    p.add_argument("-o", "--output", metavar="FILE", required=True, help="output image (.png, .pdf, .svg)")
    p.add_argument("--pairs", type=joint_pair, nargs="+", metavar="I,J", help="1-based joint pairs")
    p.add_argument("--trajectory", metavar="NPZ",
                   help="overlay a trial (simulate --trajectory): nominal part, lock, escape, end")
    p.set_defaults(func=_cmd_plot)


def _cmd_plot(args: argparse.Namespace) -> int:
    check_outputs([args.plan, args.trajectory], {"--output": args.output})
    d = PlanRecord.read_json(args.plan)  # the plan codec's reader: format checked, one-line errors
    written = plot_failure_surface(d, args.output, pairs=args.pairs, trajectory=args.trajectory)
    print(f"wrote {written}")
    return EXIT_OK


COMMANDS = [_setup_plan, _setup_plot]
