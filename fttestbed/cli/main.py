"""Command-line interface: ``fttestbed <command> ...`` (also ``python -m fttestbed``).

Commands:

* ``fttestbed info [--robot pa10]``: model summary and the MUJOCO_GL value.
* ``fttestbed scenario random --seed S [--robot pa10] [-o FILE]``: a random paper-like
  scenario as TOML (to FILE, else to stdout).
* ``fttestbed scenario check FILE...``: validate scenario files (and IK reachability of
  their start and goal poses) and print a summary of each.
* ``fttestbed manifolds --robot pa10 --position X Y Z --euler-zxz A B C [--seed S] [-o m.json]
  [--plot m.png]`` (planar3r: ``--position X Y``): all self-motion manifolds of a pose and
  the measures (eqs. 10-13).
* ``fttestbed measure [--robot pa10] [--samples N] [--seed S] [-o FILE]``: a robot's global
  measures estimated from N random poses.
* ``fttestbed plan SCENARIO -o plan.json [--seed S]``: the failure-tolerant planner.
* ``fttestbed plot plan.json -o fig.png [--pairs 1,3 2,7 5,6]``: the failure surface.
* ``fttestbed simulate|render|campaign|demo``: plan execution with failures (fttestbed/cli_sim.py).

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

from .. import __version__
from ..errors import FTError
from ..io import atomic_write
from ..kinematics.robot import ROBOTS, load_robot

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
    from ..scenario.format import workspace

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
    from ..scenario.format import random_scenario

    s = random_scenario(args.seed, robot=args.robot)
    _write_or_print(s.to_toml(), args.output)
    if args.output not in (None, "-"):
        print(f"wrote {args.output}: {s.name} ({s.robot.name}, {len(s.obstacles)} obstacles)")
    return EXIT_OK


def _cmd_scenario_check(args: argparse.Namespace) -> int:
    from ..scenario.format import load_scenario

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


# ----------------------------------------------------------------- manifolds
def _float(text: str) -> float:
    """A finite float (NaN and inf are rejected by the parser: one line, exit 2)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not np.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def _pairs(text: str) -> tuple[int, int]:
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        return int(parts[0]), int(parts[1])
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a joint pair I,J (1-based), got {text!r}") from None


def _pose_from_args(robot, position: Sequence[float], euler: Sequence[float] | None):
    """The task pose of ``--position`` / ``--euler-zxz`` for ``robot`` (InputError if they do not fit)."""
    from ..errors import InputError
    from ..kinematics.pose import Pose

    pos = np.asarray(position, dtype=float)
    if robot.task == "pose":
        if len(pos) != 3:
            raise InputError(f"--position: robot {robot.name!r} needs X Y Z [m], got {len(pos)} numbers")
        if euler is None:
            raise InputError(f"--euler-zxz: robot {robot.name!r} has a 6-D pose task: give A B C [deg]")
        return Pose.from_euler(pos, euler, "ZXZ")
    if euler is not None:
        raise InputError(f"--euler-zxz: robot {robot.name!r} has a position-only task {robot.task!r}; remove it")
    if robot.task == "xy":
        if len(pos) not in (2, 3):
            raise InputError(f"--position: robot {robot.name!r} needs X Y [m], got {len(pos)} numbers")
        if len(pos) == 2:
            pos = np.array([pos[0], pos[1], float(robot.site_frame(robot.home)[0][2])])
    elif len(pos) != 3:
        raise InputError(f"--position: robot {robot.name!r} needs X Y Z [m], got {len(pos)} numbers")
    return Pose(pos)


def _measure_lines(meas) -> list[str]:
    crit = ", ".join(str(j) for j in meas.critical_joints) or "none"
    return [
        f"tau_min   = {meas.tau_min:.6g} rad ({np.degrees(meas.tau_min):.3f} deg)",
        f"tau_ave   = {meas.tau_ave:.6g} rad",
        f"tau_ratio = {meas.tau_ratio:.6g}",
        f"tau_prod  = {meas.tau_prod:.6g} rad^n",
        f"critical joints (1-based): {crit}",
    ]


def _setup_manifolds(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("manifolds", help="self-motion manifolds of a pose and its tolerance measures",
                       description="Find every disjoint self-motion manifold of a tool pose (paper "
                                   "eq. 1), print each one's sample count, closed flag and joint "
                                   "excursions [deg], and the measures of eqs. 10-13.")
    p.add_argument("--robot", default="pa10", help="bundled robot or MJCF path (default: pa10)")
    p.add_argument("--position", type=_float, nargs="+", required=True, metavar="X",
                   help="tool position [m]: X Y Z (X Y for planar3r)")
    p.add_argument("--euler-zxz", type=_float, nargs=3, metavar=("A", "B", "C"),
                   help="tool orientation, System I Euler angles [deg] (6-D pose task only)")
    p.add_argument("--seed", type=_nonneg_int, default=0, help="random seed of the IK seeds (default: 0)")
    p.add_argument("-o", "--output", metavar="FILE", help="write the manifolds and measures as JSON")
    p.add_argument("--plot", metavar="FILE", help="joint-pair projections of the manifolds (.png/.pdf/.svg)")
    p.set_defaults(func=_cmd_manifolds)


def _cmd_manifolds(args: argparse.Namespace) -> int:
    import json

    from ..planning.manifolds import self_motion_manifolds
    from ..planning.measures import tolerance_measures

    robot = load_robot(args.robot)
    pose = _pose_from_args(robot, args.position, args.euler_zxz)
    if args.plot is not None:  # bad image extension: fail before the work
        from ..viz import plot as _plot
        from ..errors import InputError

        formats = getattr(_plot, "FORMATS", (".png", ".pdf", ".svg"))
        if os.path.splitext(args.plot)[1].lower() not in formats:
            raise InputError(f"--plot: {args.plot!r} must end in one of {', '.join(formats)}")
    ms = self_motion_manifolds(robot, pose, np.random.default_rng(args.seed))
    meas = tolerance_measures(ms)
    out = [f"robot: {robot.name}, pose: position {np.round(pose.position, 4).tolist()} m"
           + (f", euler_zxz {np.round(pose.euler('ZXZ'), 3).tolist()} deg" if robot.task == "pose" else ""),
           f"manifolds: {len(ms)}"]
    for k, m in enumerate(ms):
        ex = " ".join(f"{v:6.1f}" for v in np.degrees(m.excursion))
        out.append(f"  M{k + 1}: {len(m.configs)} samples, closed={m.closed}, excursion [deg]: {ex}")
    out += _measure_lines(meas)
    if args.plot is not None:
        from ..viz.plot import plot_manifolds

        plot_manifolds([m.loop() for m in ms], args.plot)
        out.append(f"wrote {args.plot}")
    if args.output is not None:
        doc = {
            "robot": robot.name,
            "pose": {"position": pose.position.tolist(), "rotation": pose.rotation.tolist()},
            "manifolds": [{"configs": m.configs.tolist(), "closed": bool(m.closed), "wrap": m.wrap.tolist(),
                           "excursion_rad": m.excursion.tolist()} for m in ms],
            "measures": meas.to_dict(),
        }
        atomic_write(args.output, json.dumps(doc))
        out.append(f"wrote {args.output}")
    print("\n".join(out))
    return EXIT_OK


# ------------------------------------------------------------------- measure
def _setup_measure(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("measure", help="estimate a robot's global failure-tolerance measures",
                       description="Trace the self-motion manifold through N random configurations "
                                   "and aggregate the joint excursions and the measures (eqs. 10-13).")
    p.add_argument("--robot", default="pa10", help="bundled robot or MJCF path (default: pa10)")
    p.add_argument("--samples", type=_nonneg_int, default=20, metavar="N", help="random poses (default: 20)")
    p.add_argument("--seed", type=_nonneg_int, default=0, help="random seed (default: 0)")
    p.add_argument("-o", "--output", metavar="FILE", help="write the estimate as JSON")
    p.set_defaults(func=_cmd_measure)


def _cmd_measure(args: argparse.Namespace) -> int:
    import json

    from ..planning.measures import estimate_robot_measures

    robot = load_robot(args.robot)
    r = estimate_robot_measures(robot, args.samples, np.random.default_rng(args.seed), progress=True)
    out = [f"robot: {robot.name}, samples: {r.samples}, seed: {args.seed}",
           f"  {'joint':>5} {'min [deg]':>10} {'mean [deg]':>10} {'max [deg]':>10}"]
    for j in range(robot.dof):
        out.append(f"  {j + 1:>5} {np.degrees(r.excursion_min[j]):>10.2f} "
                   f"{np.degrees(r.mean.excursion[j]):>10.2f} {np.degrees(r.excursion_max[j]):>10.2f}")
    out += ["measures of the mean excursion:"] + ["  " + s for s in _measure_lines(r.mean)[:4]]
    out.append(f"mean over samples: tau_min {r.tau_min_mean:.6g}, tau_ave {r.tau_ave_mean:.6g}, "
               f"tau_ratio {r.tau_ratio_mean:.6g}, tau_prod {r.tau_prod_mean:.6g}")
    out.append(f"critical joints (1-based): {', '.join(map(str, r.critical_joints)) or 'none'}")
    if args.output is not None:
        atomic_write(args.output, json.dumps({"robot": robot.name, "seed": args.seed, **r.to_dict()}))
        out.append(f"wrote {args.output}")
    print("\n".join(out))
    return EXIT_OK


# ---------------------------------------------------------------------- plan
def _setup_plan(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plan", help="plan a failure-tolerant motion for a scenario",
                       description="Load SCENARIO, run the failure-tolerant planner and write the "
                                   "plan JSON; print the Table-I-style summary, timing and counts. "
                                   "No plan (PlanningError): one-line error, exit 2, no file.")
    p.add_argument("scenario", metavar="SCENARIO", help="scenario TOML file")
    p.add_argument("-o", "--output", metavar="FILE", required=True, help="output plan JSON")
    p.add_argument("--seed", type=_nonneg_int, help="planner random seed (default: the scenario's)")
    p.set_defaults(func=_cmd_plan)


def _cmd_plan(args: argparse.Namespace) -> int:
    from ..planning.planner import plan
    from ..scenario.format import load_scenario

    s = load_scenario(args.scenario)
    rng = None if args.seed is None else np.random.default_rng(args.seed)
    result = plan(s, rng)
    result.save(args.output)
    t = result.timing_s or {}
    timing = ", ".join(f"{k} {v:.2f}" for k, v in t.items())
    out = [
        f"scenario: {result.scenario_name or s.name} ({result.robot.name}, {len(result.scene.obstacles)} obstacles)",
        result.table(),
        f"timing [s]: {timing}",
        f"surface paths: {len(result.surface_paths)}, gamma_g samples: {len(result.gamma_g)}, "
        f"(theta_s, gamma_g) pairs tried: {result.pairs_tried}, collision checks: {result.collision_checks}",
        f"critical joints: {', '.join(map(str, result.critical_joints)) or 'none'}",
        f"wrote {args.output}",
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
    p.add_argument("--pairs", type=_pairs, nargs="+", metavar="I,J", help="1-based joint pairs")
    p.set_defaults(func=_cmd_plot)


def _cmd_plot(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    from ..errors import InputError
    from ..viz.plot import plot_failure_surface

    path = Path(args.plan)
    try:
        d = json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"plan: no such file {str(path)!r}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not a plan JSON file ({exc})") from None
    if not isinstance(d, dict) or d.get("format") != "fttestbed.plan/1":
        raise InputError(f"{path}: not a fttestbed plan (format field missing or wrong)")
    written = plot_failure_surface(d, args.output, pairs=args.pairs)
    print(f"wrote {written}")
    return EXIT_OK


#: Parser set-up functions, one per top-level command, in help order.
COMMANDS: list[Callable[[argparse._SubParsersAction], None]] = [
    _setup_info, _setup_scenario, _setup_manifolds, _setup_measure, _setup_plan, _setup_plot,
]

from .sim import COMMANDS as _EXECUTION_COMMANDS  # noqa: E402  (simulate, render, campaign, demo)

COMMANDS += _EXECUTION_COMMANDS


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
