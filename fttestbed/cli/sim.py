"""``fttestbed simulate`` and ``fttestbed render``: execute a plan in MuJoCo with a locked-joint
failure (and render it); the failure and outcome helpers the demo shares.

Both take a scenario and either plan it now or load ``--plan`` (:func:`load_or_plan`: the
plan is verified against the scenario first, ``planning.binding.verify_plan``, and then runs
in the *scenario's* robot and scene). The failure comes from ``--fail-joint`` /
``--fail-time`` (``random`` parts drawn from ``--seed`` with the library's draw,
:func:`failure_from_args`). ``simulate`` prints the outcome line and optionally writes the
outcome JSON, the trajectory and a video; ``render`` writes a video (mp4 or gif), snapshots,
and with ``--compare`` the healthy run side by side (:func:`render_outcome`).

Why together: the two commands run the same trial; ``render`` only adds the pictures.
Exit 0 when the goal was reached with zero obstacle contact, 1 otherwise (a critical-joint
lock is reported as an expected miss), 2 on bad input; outputs are staged.
"""

from __future__ import annotations

import argparse
import contextlib
import json
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ..errors import InputError
from .common import bounded_int, check_outputs, print_warning, seed_int, trial_exit
from ..io import atomic_write, staged_outputs
from ..planning.live_plan import bind_plan
from ..planning.plan_record import PlanRecord
from ..planning.planner import plan
from ..scenario.format import load_scenario
from ..sim.failure import DEFAULT_KIND, draw_failure, failure_kind
from ..sim.trial import simulate
from ..sim.timing import nominal_duration
from ..viz.render import RenderError, Track, check_video_path, parse_size, render_compare, render_trajectory

#: Largest --snapshots of render (frames in the strip).
MAX_SNAPSHOTS = 64


def failure_args(p: argparse.ArgumentParser) -> None:
    """The options that choose the plan and the failure (simulate, render)."""
    p.add_argument("--plan", metavar="PLAN",
                   help="plan JSON made for this scenario (fttestbed plan -o); refused with exit 2 if its "
                        "inputs differ from SCENARIO or its content was altered (default: plan the scenario now)")
    p.add_argument("--force", action="store_true",
                   help="run a --plan whose inputs digest differs from SCENARIO (a warning instead of the "
                        "refusal; a plan inconsistent with SCENARIO's start or goal is still refused)")
    p.add_argument("--fail-joint", default="random", metavar="J|random|none",
                   help="1-based joint to lock, 'random' (a tolerant joint) or 'none' (default: random)")
    p.add_argument("--fail-time", default="random", metavar="T|random",
                   help="lock time [s] from the start of the motion, or 'random' (default)")
    p.add_argument("--seed", type=seed_int, default=0,
                   help="seed (integer >= 0) of the random failure joint and time (default 0)")
    p.add_argument("--mode", choices=("dynamic", "kinematic"), default="dynamic",
                   help="dynamic: MuJoCo dynamics with computed-torque tracking; kinematic: the joint "
                        "positions are set along the path (default dynamic)")


def check_failure_args(args: argparse.Namespace) -> None:
    """Validate --fail-joint / --fail-time before any work (their ranges need the plan: later)."""
    fj, ft_ = str(args.fail_joint), str(args.fail_time)
    if fj not in ("random", "none"):
        try:
            int(fj)
        except ValueError:
            raise InputError(f"--fail-joint: {fj!r} is not a joint; valid: a 1-based joint, random, none") from None
    if ft_ != "random":
        try:
            t = float(ft_)
        except ValueError:
            raise InputError(f"--fail-time: {ft_!r} is not a time [s]; valid: a time >= 0 [s] or random") from None
        if not np.isfinite(t) or t < 0:
            raise InputError(f"--fail-time: {ft_} is outside the motion; valid: a time >= 0 [s] or random")


def load_or_plan(args):
    """(scenario, plan): the scenario of ``args.scenario`` and ``--plan`` loaded or planned now.

    A loaded plan is bound to the scenario first (planning.live_plan.bind_plan, the binding the API
    runs too: inputs digest, content digest, the record against the scenario, cheap consistency
    re-checks); it then runs in the *scenario's* robot and scene, never in a world the plan file
    describes."""
    scenario = load_scenario(args.scenario)
    if not args.plan:
        return scenario, plan(scenario)
    d = PlanRecord.read_json(args.plan)
    record = PlanRecord.from_dict(d, str(args.plan))
    bound, warnings = bind_plan(record, scenario, str(args.plan), force=getattr(args, "force", False), plan_dict=d)
    for warning in warnings:
        print_warning(f"{warning.split('; re-plan')[0]} (--force: running it anyway)")
    # bound to this scenario and intact: its surface was certified in this scene
    return scenario, bound


def failure_from_args(args: argparse.Namespace, plan):
    """The Failure (a lock, :data:`~fttestbed.sim.failure.DEFAULT_KIND`) of ``--fail-joint`` /
    ``--fail-time`` (None for ``none``); random parts come from
    :func:`~fttestbed.sim.failure.draw_failure` with ``--seed`` (joint first, then time: the
    same seed gives the same failure as the library and campaigns)."""
    rng = np.random.default_rng(args.seed)
    fj, ft_ = str(args.fail_joint), str(args.fail_time)
    if fj == "none":
        return None
    duration = nominal_duration(plan)
    if fj == "random":
        pool = tuple(int(j) for j in plan.tolerant_joints)
    else:
        try:
            joint = int(fj)
        except ValueError:
            raise InputError(f"--fail-joint: {fj!r} is not a joint; valid: 1..{plan.dof}, random, none") from None
        plan.robot.check_joint(joint)
        pool = (joint,)
    t = None
    if ft_ != "random":
        try:
            t = float(ft_)
        except ValueError:
            raise InputError(f"--fail-time: {ft_!r} is not a time [s]; valid: 0..{duration:.3f} or random") from None
        if not np.isfinite(t) or t < 0 or t > duration:
            raise InputError(f"--fail-time: {ft_} is outside the motion; valid: 0..{duration:.3f} [s] or random")
        if len(pool) == 1:
            return failure_kind(DEFAULT_KIND).make(pool[0], t)
    drawn = draw_failure(rng, pool, duration, DEFAULT_KIND)
    return drawn if t is None else failure_kind(DEFAULT_KIND).make(drawn.joint, t)


def outcome_lines(out) -> list[str]:
    """The two report lines of an Outcome (failure, then the outcome)."""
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
    clearance = d.get("min_clearance_m")
    wall = d.get("wall_time_s", getattr(out, "wall_time_s", None))
    line = (
        f"outcome ({d['mode']}): {'REACHED' if d['reached'] else 'NOT reached'} the goal: position error "
        f"{d['position_error_m'] * 1e3:.3f} mm, orientation error {np.degrees(d['orientation_error_rad']):.3f} deg, "
        f"obstacle contact steps {d['obstacle_contact_steps']}, min clearance "
        f"{'none' if clearance is None else format(clearance * 1e3, '.1f') + ' mm'}, "
        f"max tracking error {d['max_tracking_error_rad']:.2e} rad, sim {d['sim_time_s']:.2f} s"
        + ("" if wall is None else f", wall {wall:.2f} s")
    )
    if f is not None and not d["expected_tolerant"] and not d["reached"]:
        line += f" (expected: joint {f['joint']} is critical, a negative control)"
    lines.append(line)
    return lines


def render_outcome(scenario, plan, out, path: str, gif: bool = False, snapshots: int = 0,
                   camera: str = "auto", size: tuple[int, int] = (640, 480), compare=None):
    """Render a simulated Outcome to ``path``: goal marker, traced path, locked link, outcome
    caption; with ``compare`` (a second Outcome) both trials side by side."""
    w, h = size
    if compare is not None:
        return render_compare(plan.scene, Track.of(out), Track.of(compare), path, width=w, height=h,
                              caption=scenario.name, gif=gif, snapshots=snapshots, goal=scenario.goal_pose,
                              camera=camera, hold=1.0)
    f = out.fail_joint or None
    return render_trajectory(
        plan.scene, out.time, out.qpos, path, fail_joint=f, fail_time=None if f is None else out.fail_time,
        width=w, height=h, caption=scenario.name, gif=gif, snapshots=snapshots, goal=scenario.goal_pose,
        outcome=out, camera=camera, hold=1.0,
    )


@contextlib.contextmanager
def _named(staged: Path, dest: str) -> Iterator[None]:
    """Errors of the block name ``dest``, the file the user asked for, not its staged path."""
    try:
        yield
    except RenderError as exc:
        text = str(exc).replace(str(staged), dest).replace(str(staged.parent), str(Path(dest).parent))
        raise RenderError(text) from None


# --------------------------------------------------------------------- simulate
def _setup_simulate(sub) -> None:
    p = sub.add_parser("simulate", help="execute a plan in MuJoCo with a locked-joint failure",
                       description="Plan (or load --plan), lock a joint at a time, switch to the "
                                   "on-surface escape path and report whether the goal is reached. "
                                   "Exit 0: goal reached with zero obstacle contact; 1: missed or touched "
                                   "(also a critical-joint negative control); 2: bad input; 130: interrupted. "
                                   "Outputs are written only if the whole command succeeds.")
    p.add_argument("scenario", metavar="SCENARIO", help="scenario TOML file")
    failure_args(p)
    p.add_argument("--json", metavar="OUT", help="write the outcome as JSON (lengths [m], angles [rad], times [s])")
    p.add_argument("--trajectory", metavar="NPZ", help="write time, qpos, fail_joint, fail_time")
    p.add_argument("--video", metavar="MP4", help="render the trajectory to a video (640x480, off-screen EGL)")
    p.set_defaults(func=_cmd_simulate)


def _cmd_simulate(args) -> int:
    check_failure_args(args)
    check_outputs([args.scenario, args.plan], {"--json": args.json, "--trajectory": args.trajectory,
                                                "--video": args.video})
    if args.video:
        check_video_path(args.video, "--video")
    with staged_outputs() as stage:  # unwritable destinations fail here, before any work
        dest = {k: stage(v) for k, v in (("json", args.json), ("trajectory", args.trajectory),
                                          ("video", args.video)) if v}
        scenario, plan = load_or_plan(args)
        out = simulate(scenario, plan, failure=failure_from_args(args, plan), mode=args.mode,
                       force=getattr(args, "force", False))
        print("\n".join(outcome_lines(out)))
        if "json" in dest:
            atomic_write(dest["json"], json.dumps(out.to_dict(), indent=1))
        if "trajectory" in dest:
            out.save_trajectory(dest["trajectory"])
        if "video" in dest:
            with _named(dest["video"], args.video):
                render_outcome(scenario, plan, out, str(dest["video"]))
    if args.video:
        print(f"wrote {args.video}")
    return trial_exit(out)


# ----------------------------------------------------------------------- render
def _setup_render(sub) -> None:
    p = sub.add_parser("render", help="simulate and render a failure trial to mp4 (off-screen EGL)",
                       description="Simulate a locked-joint failure trial as 'simulate' does and render it "
                                   "off-screen (MUJOCO_GL=egl) to a video; exit codes as for simulate. "
                                   "Outputs are written only if the whole command succeeds.")
    p.add_argument("scenario", metavar="SCENARIO", help="scenario TOML file")
    failure_args(p)
    p.add_argument("-o", "--output", required=True, metavar="MP4", help="output video (.mp4 or .gif)")
    p.add_argument("--gif", action="store_true", help="also write a GIF next to the mp4")
    p.add_argument("--snapshots", type=bounded_int(0, MAX_SNAPSHOTS), default=0, metavar="N",
                   help=f"also write an N-frame snapshot strip PNG, 0..{MAX_SNAPSHOTS}")
    p.add_argument("--camera", default="auto", choices=("auto", "front", "side", "top"),
                   help="camera direction (default auto: frames the arm, its path, the goal, near obstacles)")
    p.add_argument("--size", default="640x480", metavar="WxH",
                   help="frame (panel) size in pixels, even (default 640x480)")
    p.add_argument("--compare", action="store_true",
                   help="two panels in sync: this trial and the same plan without failure")
    p.set_defaults(func=_cmd_render)


def _cmd_render(args) -> int:
    size = parse_size(args.size)
    check_failure_args(args)
    check_video_path(args.output, "--output")
    check_outputs([args.scenario, args.plan], {"--output": args.output})
    with staged_outputs() as stage:  # an unwritable -o fails here: one line, exit 2, no ffmpeg
        video = stage(args.output)
        scenario, plan = load_or_plan(args)
        out = simulate(scenario, plan, failure=failure_from_args(args, plan), mode=args.mode,
                       force=getattr(args, "force", False))
        print("\n".join(outcome_lines(out)))
        healthy = (simulate(scenario, plan, failure=None, mode=args.mode, force=getattr(args, "force", False))
                   if args.compare else None)
        with _named(video, args.output):
            r = render_outcome(scenario, plan, out, str(video), gif=args.gif, snapshots=args.snapshots,
                               camera=args.camera, size=size, compare=healthy)
    snap = getattr(r, "snapshot_path", None)
    snap = None if snap is None else Path(args.output).parent / Path(snap).name
    print(f"wrote {args.output}" + (f" and {snap}" if snap else ""))
    return trial_exit(out)


COMMANDS = [_setup_simulate, _setup_render]
