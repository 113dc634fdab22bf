"""``fttestbed demo``: the main job -- plan a paper scenario, simulate a random failure, render.

Plans ``--scenario`` (default: the bundled paper_a), prints the Table-I-style summary, locks
a random tolerant joint at a random time drawn from ``--seed`` (``LockedJointFailure.random``,
the library's draw), simulates it in MuJoCo dynamics and writes to ``--out``: the bound plan
JSON (+ ``.timing.json``), the Fig.-4 failure-surface plot, the trajectory (npz), an mp4 and
a snapshot strip. Every output is staged (``io.staged_outputs``): a failed or interrupted
demo leaves no new file.

Why its own module: it is the one command that chains every stage (plan, plot, simulate,
render) with the same helpers the single-stage commands use (:mod:`.sim`'s outcome lines
and render call), so its output matches theirs. Exit 0 only when the goal was reached with
zero obstacle contact (``common.trial_exit``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..resources import DEFAULT_SCENARIO
from .common import EXIT_FAILED, check_outputs, seed_int, trial_exit
from .sim import outcome_lines, render_outcome
from ..io import atomic_write, safe_name, staged_outputs
from ..planning.plan_record import timing_path
from ..planning.planner import plan as make_plan
from ..scenario.format import load_scenario
from ..sim.failure import LockedJointFailure
from ..sim.trial import simulate
from ..viz.plot import plot_failure_surface

#: The suffixes of the demo's files after the scenario's (safe) name.
DEMO_SUFFIXES = ("_plan.json", "_plan.timing.json", "_fig4.png", "_trajectory.npz", ".mp4")
#: Exit code of a demo whose simulated arm did not reach the goal cleanly (common.EXIT_FAILED).
EXIT_NOT_REACHED = EXIT_FAILED


def _setup_demo(sub) -> None:
    p = sub.add_parser("demo", help="the main job: plan a paper scenario, simulate a random failure, render",
                       description="Plan SCENARIO, lock a random tolerant joint at a random time (from "
                                   "--seed) in MuJoCo dynamics, and write to DIR: NAME_plan.json (+ "
                                   ".timing.json), NAME_fig4.png (failure surface), NAME_trajectory.npz, "
                                   "NAME.mp4 and a snapshot strip. Exit 0: goal reached with zero obstacle "
                                   "contact; 1: missed or touched; 2: bad input; 130: interrupted. Outputs "
                                   "are written only if the whole command succeeds.")
    p.add_argument("--scenario", default=str(DEFAULT_SCENARIO), metavar="SCENARIO",
                   help=f"scenario TOML file (default: the bundled {Path(DEFAULT_SCENARIO).name})")
    p.add_argument("--seed", type=seed_int, default=0,
                   help="seed (integer >= 0) of the random failure joint and time (default 0)")
    p.add_argument("--out", default="renders", metavar="DIR",
                   help="output directory, created if missing (default: renders)")
    p.set_defaults(func=_cmd_demo)


def _cmd_demo(args) -> int:
    out_dir = Path(args.out)
    scenario = load_scenario(args.scenario)  # before creating anything
    name = safe_name(scenario.name)  # one file-name component: never a path outside DIR
    check_outputs([args.scenario], {"--out": out_dir / f"{name}{s}" for s in DEMO_SUFFIXES})
    with staged_outputs() as stage:
        plan_json = stage(out_dir / f"{name}_plan.json")
        timing_json = stage(timing_path(out_dir / f"{name}_plan.json"))
        fig_png, npz, mp4 = (stage(out_dir / f"{name}{suffix}") for suffix in DEMO_SUFFIXES[2:])
        print(f"1. plan {args.scenario} ({scenario.robot.name}, {len(scenario.obstacles)} obstacles)")
        plan = make_plan(scenario).bound(scenario, scenario.planner.seed)
        atomic_write(plan_json, plan.to_json())
        atomic_write(timing_json, plan.timing_json())
        print(plan.table())
        print(f"   plan time {plan.timing_s.get('total', 0):.2f} s, {len(plan.surface_paths)} surface paths, "
              f"critical joints: {', '.join(map(str, plan.critical_joints)) or 'none'}")
        fig = Path(plot_failure_surface(plan, fig_png))
        print(f"   wrote {out_dir / (name + '_plan.json')} and {out_dir / fig.name}")
        rng = np.random.default_rng(args.seed)
        failure = LockedJointFailure.random(plan, rng)
        print(f"2. simulate in MuJoCo dynamics: joint {failure.joint} locks at t = {failure.time:.2f} s "
              f"(seed {args.seed})")
        out = simulate(plan.scene, plan, failure=failure, mode="dynamic")
        print("   " + "\n   ".join(outcome_lines(out)))
        out.save_trajectory(npz)
        print("3. render (off-screen EGL)")
        r = render_outcome(scenario, plan, out, str(mp4), snapshots=6)
        snap = getattr(r, "snapshot_path", None)
        print(f"   wrote {out_dir / (name + '.mp4')}" + (f" and {out_dir / Path(snap).name}" if snap else ""))
    return trial_exit(out)


COMMANDS = [_setup_demo]
