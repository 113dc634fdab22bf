"""CLI commands that execute plans: simulate, render, campaign and the demo main job."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from ..errors import InputError

from ..resources import DEFAULT_SCENARIO


def _failure_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--plan", metavar="PLAN", help="plan JSON (default: plan the scenario now)")
    p.add_argument("--fail-joint", default="random", metavar="J|random|none",
                   help="1-based joint to lock, 'random' (a tolerant joint) or 'none' (default: random)")
    p.add_argument("--fail-time", default="random", metavar="T|random",
                   help="lock time [s] from the start of the motion, or 'random' (default)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random failure (default 0)")
    p.add_argument("--mode", choices=("dynamic", "kinematic"), default="dynamic")


def _load_or_plan(args):
    from ..planning.planner import Plan, plan
    from ..scenario.format import load_scenario

    scenario = load_scenario(args.scenario)
    if args.plan:
        p = Plan.load(args.plan)
        if p.robot.name != scenario.robot.name:
            raise InputError(f"--plan: plan is for robot {p.robot.name!r}, scenario for {scenario.robot.name!r}")
    else:
        p = plan(scenario)
    return scenario, p


def _failure(args, plan):
    from ..sim.simulate import LockedJointFailure, nominal_duration

    rng = np.random.default_rng(args.seed)
    fj, ft_ = str(args.fail_joint), str(args.fail_time)
    if fj == "none":
        return None
    duration = nominal_duration(plan)
    if fj == "random":
        joint = int(plan.tolerant_joints[int(rng.integers(len(plan.tolerant_joints)))])
    else:
        try:
            joint = int(fj)
        except ValueError:
            raise InputError(f"--fail-joint: {fj!r} is not a joint; valid: 1..{plan.dof}, random, none") from None
        plan.robot.check_joint(joint)
    if ft_ == "random":
        t = float(rng.uniform(0.0, duration))
    else:
        try:
            t = float(ft_)
        except ValueError:
            raise InputError(f"--fail-time: {ft_!r} is not a time [s]; valid: 0..{duration:.3f} or random") from None
        if not np.isfinite(t) or t < 0 or t > duration:
            raise InputError(f"--fail-time: {ft_} is outside the motion; valid: 0..{duration:.3f} [s] or random")
    return LockedJointFailure(joint, t)


def _outcome_lines(out) -> list[str]:
    d = out.to_dict()
    f = d["failure"]
    lines = []
    if f is None:
        lines.append("failure: none")
    else:
        lines.append(
            f"failure: joint {f['joint']} locked at t = {f['time_s']:.3f} s at {f['locked_value_rad']:.4f} rad "
            f"({'tolerant' if d['expected_tolerant'] else 'CRITICAL'}), max drift {f['max_drift_rad']:.2e} rad"
        )
    lines.append(
        f"outcome ({d['mode']}): {'REACHED' if d['reached'] else 'NOT reached'} the goal: position error "
        f"{d['position_error_m'] * 1e3:.3f} mm, orientation error {np.degrees(d['orientation_error_rad']):.3f} deg, "
        f"obstacle contact steps {d['obstacle_contact_steps']}, min clearance {d['min_clearance_m'] * 1e3:.1f} mm, "
        f"max tracking error {d['max_tracking_error_rad']:.2e} rad, sim {d['sim_time_s']:.2f} s, wall {d['wall_time_s']:.2f} s"
    )
    return lines


def _render(scenario, plan, out, path: str, gif: bool = False, snapshots: int = 0):
    from ..viz.render import render_trajectory

    f = out.fail_joint or None
    caption = f"{scenario.name}: " + ("no failure" if f is None else f"joint {f} locks at t = {out.fail_time:.2f} s")
    return render_trajectory(
        plan.scene, out.time, out.qpos, path, fail_joint=f, fail_time=None if f is None else out.fail_time,
        caption=caption, gif=gif, snapshots=snapshots,
    )


# --------------------------------------------------------------------- simulate
def _setup_simulate(sub) -> None:
    p = sub.add_parser("simulate", help="execute a plan in MuJoCo with a locked-joint failure",
                       description="Plan (or load --plan), lock a joint at a time, switch to the "
                                   "on-surface escape path and report whether the goal is reached.")
    p.add_argument("scenario", metavar="SCENARIO")
    _failure_args(p)
    p.add_argument("--json", metavar="OUT", help="write the outcome as JSON")
    p.add_argument("--trajectory", metavar="NPZ", help="write time, qpos, fail_joint, fail_time")
    p.add_argument("--video", metavar="MP4", help="render the trajectory to a video")
    p.set_defaults(func=_cmd_simulate)


def _cmd_simulate(args) -> int:
    from ..io import atomic_write
    from ..sim.simulate import simulate

    scenario, plan = _load_or_plan(args)
    out = simulate(plan.scene, plan, failure=_failure(args, plan), mode=args.mode)
    print("\n".join(_outcome_lines(out)))
    if args.json:
        atomic_write(args.json, json.dumps(out.to_dict(), indent=1))
    if args.trajectory:
        out.save_trajectory(args.trajectory)
    if args.video:
        r = _render(scenario, plan, out, args.video)
        print(f"wrote {r.video_path if hasattr(r, 'video_path') else args.video}")
    return 0


# ----------------------------------------------------------------------- render
def _setup_render(sub) -> None:
    p = sub.add_parser("render", help="simulate and render a failure trial to mp4 (off-screen EGL)")
    p.add_argument("scenario", metavar="SCENARIO")
    _failure_args(p)
    p.add_argument("-o", "--output", required=True, metavar="MP4", help="output video (.mp4 or .gif)")
    p.add_argument("--gif", action="store_true", help="also write a GIF next to the mp4")
    p.add_argument("--snapshots", type=int, default=0, metavar="N", help="also write an N-frame snapshot strip PNG")
    p.set_defaults(func=_cmd_render)


def _cmd_render(args) -> int:
    from ..sim.simulate import simulate

    scenario, plan = _load_or_plan(args)
    out = simulate(plan.scene, plan, failure=_failure(args, plan), mode=args.mode)
    print("\n".join(_outcome_lines(out)))
    r = _render(scenario, plan, out, args.output, gif=args.gif, snapshots=args.snapshots)
    print(f"wrote {args.output}" + (f" and {r.snapshot_path}" if getattr(r, "snapshot_path", None) else ""))
    return 0


# --------------------------------------------------------------------- campaign
def _setup_campaign(sub) -> None:
    p = sub.add_parser("campaign", help="randomized failure-injection campaign (JSON lines, resumable)")
    p.add_argument("scenarios", nargs="+", metavar="SCENARIO")
    p.add_argument("--trials", type=int, required=True, help="trials per scenario")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--joints", choices=("tolerant", "all"), default="tolerant")
    p.add_argument("--mode", choices=("dynamic", "kinematic"), default="dynamic")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--resume", action="store_true", help="skip trials already in the output file")
    p.add_argument("-o", "--output", required=True, metavar="JSONL")
    p.set_defaults(func=_cmd_campaign)


def _cmd_campaign(args) -> int:
    from ..experiments.campaign import run_campaign, summarize

    recs = run_campaign(args.scenarios, args.trials, args.seed, args.output, joints=args.joints,
                        mode=args.mode, workers=args.workers, resume=args.resume)
    print(summarize(recs))
    bad = [r for r in recs if r["expected_tolerant"] and (not r["reached"] or r["obstacle_contact_steps"])]
    for r in bad[:10]:
        print(f"FAILED trial: {r['replay']}")
    return 0


# ------------------------------------------------------------------------- demo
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
    from ..sim.simulate import LockedJointFailure, simulate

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
    print("   " + "\n   ".join(_outcome_lines(out)))
    out.save_trajectory(out_dir / f"{name}_trajectory.npz")
    print("3. render (off-screen EGL)")
    r = _render(scenario, plan, out, str(out_dir / f"{name}.mp4"), snapshots=6)
    print(f"   wrote {out_dir / (name + '.mp4')}" + (f" and {r.snapshot_path}" if getattr(r, "snapshot_path", None) else ""))
    return 0 if out.reached and out.obstacle_contact_steps == 0 else 1


COMMANDS = [_setup_simulate, _setup_render, _setup_campaign, _setup_demo]
