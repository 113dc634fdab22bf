"""``fttestbed manifolds`` and ``fttestbed measure``: self-motion manifolds and tolerance measures.

``manifolds`` traces every self-motion manifold of one tool pose (``--position``, plus
``--euler-zxz`` for a 6-D pose task) from ``--seed``'s IK seeds and prints each manifold's
samples, closure and per-joint excursion [deg] and the tolerance measures of eqs. 10-13;
``-o`` writes them as JSON, ``--plot`` draws the joint-pair projections (the image
extension is checked before any work).

``measure`` estimates a robot's global measures from ``--samples`` random poses
(``planning.measures.estimate_robot_measures``).

Why: the measures and manifolds are the paper's analysis tools on their own, independent
of any scenario, obstacle or plan.
"""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Sequence

import numpy as np

from ..errors import InputError
from ..io import atomic_write
from ..kinematics.pose import Pose
from ..kinematics.robot import TOOL_SITE, load_robot
from ..kinematics.task import TaskKind
from .common import EXIT_OK, bounded_int, finite_float, seed_int
from ..planning.manifolds import self_motion_manifolds
from ..scenario.validate import MAX_ANGLE_DEG, MAX_COORD_M
from ..planning.measures import estimate_robot_measures, tolerance_measures
from ..viz.plot import FORMATS, plot_manifolds

#: Largest measure --samples (each sample traces the self-motion manifolds of one pose).
MAX_SAMPLES = 10_000


def _pose_from_args(robot, position: Sequence[float], euler: Sequence[float] | None):
    """The task pose of ``--position`` / ``--euler-zxz`` for ``robot`` (InputError if they do not fit)."""
    pos = np.asarray(position, dtype=float)
    if np.abs(pos).max(initial=0.0) > MAX_COORD_M:
        raise InputError(f"--position: |value| must be <= {MAX_COORD_M:g} m, got {list(position)}")
    if euler is not None and np.abs(np.asarray(euler, dtype=float)).max(initial=0.0) > MAX_ANGLE_DEG:
        raise InputError(f"--euler-zxz: |angle| must be <= {MAX_ANGLE_DEG:g} deg, got {list(euler)}")
    if robot.task == TaskKind.POSE:
        if len(pos) != 3:
            raise InputError(f"--position: robot {robot.name!r} needs X Y Z [m], got {len(pos)} numbers")
        if euler is None:
            raise InputError(f"--euler-zxz: robot {robot.name!r} has a 6-D pose task: give A B C [deg]")
        return Pose.from_euler(position, euler, "ZXZ")
    if euler is not None:
        raise InputError(f"--euler-zxz: robot {robot.name!r} has a position-only task {robot.task!r}; remove it")
    if robot.task == TaskKind.XY:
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
    p.add_argument("--tool-site", default=TOOL_SITE, metavar="SITE",
                   help="the MJCF site that is the tool point (default: tool; Menagerie arms: attachment_site)")
    p.add_argument("--position", type=finite_float, nargs="+", required=True, metavar="X",
                   help="tool position [m]: X Y Z (X Y for planar3r)")
    p.add_argument("--euler-zxz", type=finite_float, nargs=3, metavar=("A", "B", "C"),
                   help="tool orientation, System I Euler angles [deg] (6-D pose task only)")
    p.add_argument("--seed", type=seed_int, default=0, help="random seed of the IK seeds (default: 0)")
    p.add_argument("-o", "--output", metavar="FILE", help="write the manifolds and measures as JSON")
    p.add_argument("--plot", metavar="FILE", help="joint-pair projections of the manifolds (.png/.pdf/.svg)")
    p.set_defaults(func=_cmd_manifolds)


def _cmd_manifolds(args: argparse.Namespace) -> int:
    robot = load_robot(args.robot, tool_site=args.tool_site)
    pose = _pose_from_args(robot, args.position, args.euler_zxz)
    if args.plot is not None:  # bad image extension: fail before the work
        if os.path.splitext(args.plot)[1].lower() not in FORMATS:
            raise InputError(f"--plot: {args.plot!r} must end in one of {', '.join(FORMATS)}")
    ms = self_motion_manifolds(robot, pose, np.random.default_rng(args.seed))
    meas = tolerance_measures(ms)
    out = [f"robot: {robot.name}, pose: position {np.round(pose.position, 4).tolist()} m"
           + (f", euler_zxz {np.round(pose.euler('ZXZ'), 3).tolist()} deg" if robot.task == TaskKind.POSE else ""),
           f"manifolds: {len(ms)}"]
    for k, m in enumerate(ms):
        ex = " ".join(f"{v:6.1f}" for v in np.degrees(m.excursion))
        out.append(f"  M{k + 1}: {len(m.configs)} samples, closed={m.closed}, excursion [deg]: {ex}")
    out += _measure_lines(meas)
    if args.plot is not None:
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
    p.add_argument("--tool-site", default=TOOL_SITE, metavar="SITE",
                   help="the MJCF site that is the tool point (default: tool; Menagerie arms: attachment_site)")
    p.add_argument("--samples", type=bounded_int(0, MAX_SAMPLES), default=20, metavar="N",
                   help=f"random poses, 0..{MAX_SAMPLES} (default: 20)")
    p.add_argument("--seed", type=seed_int, default=0, help="random seed (default: 0)")
    p.add_argument("-o", "--output", metavar="FILE", help="write the estimate as JSON")
    p.set_defaults(func=_cmd_measure)


def _cmd_measure(args: argparse.Namespace) -> int:
    robot = load_robot(args.robot, tool_site=args.tool_site)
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


COMMANDS = [_setup_manifolds, _setup_measure]
