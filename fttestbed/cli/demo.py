"""``fttestbed demo``: the main job -- plan a paper scenario, simulate a random failure, render."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..resources import DEFAULT_SCENARIO
from .common import EXIT_OK
from .sim import outcome_lines, render_outcome

#: Exit code of a demo whose simulated arm did not reach the goal cleanly.
EXIT_NOT_REACHED = 1


def _setup_demo(sub) -> None:
    p = sub.add_parser("demo", help="the main job: plan a paper scenario, simulate a random failure, render")
    p.add_argument("--scenario", default=str(DEFAULT_SCENARIO), metavar="SCENARIO")
    p.add_argument("--seed", type=int, default=0, help="seed of the random failure")
    p.add_argument("--out", default="renders", metavar="DIR")
    p.set_defaults(func=_cmd_demo)


def _cmd_demo(args) -> int:
    from ..planning.planner import plan as make_plan
    from ..viz.plot import plot_failure_surface
    from ..scenario.format import load_scenario
    from ..sim.failure import LockedJointFailure
    from ..sim.simulate import simulate

    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    scenario = load_scenario(args.scenario)
    name = scenario.name
    print(f"1. plan {args.scenario} ({scenario.robot.name}, {len(scenario.obstacles)} obstacles)")
    plan = make_plan(scenario)
    plan.save(out_dir / f"{name}_plan.json")
    print(plan.table())
    print(f"   plan time {plan.timing_s.get('total', 0):.2f} s, {len(plan.surface_paths)} surface paths, "
          f"critical joints: {', '.join(map(str, plan.critical_joints)) or 'none'}")
    fig = plot_failure_surface(plan, out_dir / f"{name}_fig4.png")
    print(f"   wrote {out_dir / (name + '_plan.json')} and {fig}")
    rng = np.random.default_rng(args.seed)
    failure = LockedJointFailure.random(plan, rng)
    print(f"2. simulate in MuJoCo dynamics: joint {failure.joint} locks at t = {failure.time:.2f} s (seed {args.seed})")
    out = simulate(plan.scene, plan, failure=failure, mode="dynamic")
    print("   " + "\n   ".join(outcome_lines(out)))
    out.save_trajectory(out_dir / f"{name}_trajectory.npz")
    print("3. render (off-screen EGL)")
    r = render_outcome(scenario, plan, out, str(out_dir / f"{name}.mp4"), snapshots=6)
    print(f"   wrote {out_dir / (name + '.mp4')}" + (f" and {r.snapshot_path}" if getattr(r, "snapshot_path", None) else ""))
    return EXIT_OK if out.reached and out.obstacle_contact_steps == 0 else EXIT_NOT_REACHED


COMMANDS = [_setup_demo]
