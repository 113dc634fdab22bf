"""Benchmark: finding all self-motion manifolds of PA-10 poses vs raw MuJoCo kinematics.

Run from the repository root: ``python bench/manifolds.py [--poses 5] [--seed 0]``.

Per pose: wall time of ``self_motion_manifolds`` (IK seeding + tracing every manifold),
manifold count, samples, samples per second. Alongside, in the same run, the cost of one
raw kinematic step: ``mj_fwdKinematics`` (mj_kinematics) + ``mj_comPos`` + ``mj_jacSite`` + a
6x7 SVD, and the ratio (cost per manifold sample) / (raw step); "trace" re-traces each found
manifold from its first sample (tracing alone, no IK seeding) and "t-ratio" is its cost per
sample / raw step. Floor: every pose's
manifolds in under 1 s.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

import fttestbed as ft  # noqa: E402
from fttestbed.kinematics.ik import random_configuration  # noqa: E402
from fttestbed.planning.manifolds import self_motion_manifolds, trace_manifold  # noqa: E402

FLOOR_S = 1.0


def raw_step_cost(robot, n: int = 20000, rng=None) -> float:
    """Seconds per mj_kinematics + mj_comPos + mj_jacSite + SVD of the 6x7 Jacobian."""
    rng = rng or np.random.default_rng(0)
    m = robot.model
    d = mujoco.MjData(m)
    Q = random_configuration(robot, rng, n)
    jacp, jacr = np.zeros((3, robot.dof)), np.zeros((3, robot.dof))
    sid = robot.site_id
    t = time.perf_counter()
    for q in Q:
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_jacSite(m, d, jacp, jacr, sid)
        np.linalg.svd(np.vstack([jacp, jacr]))
    return (time.perf_counter() - t) / n


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    robot = ft.load_robot("pa10")
    rng = np.random.default_rng(args.seed)
    raw = raw_step_cost(robot)
    self_motion_manifolds(robot, robot.forward(robot.home), np.random.default_rng(0))  # warm-up
    rows = []
    print(f"{'pose':>4} {'manifolds':>9} {'samples':>8} {'time [s]':>9} {'samples/s':>10} {'us/sample':>10} {'ratio':>7} {'trace [s]':>9} {'t-ratio':>7}")
    for k in range(args.poses):
        pose = robot.forward(random_configuration(robot, rng))
        t = time.perf_counter()
        ms = self_motion_manifolds(robot, pose, np.random.default_rng(args.seed + k))
        dt = time.perf_counter() - t
        n = sum(len(m.configs) for m in ms)
        t = time.perf_counter()  # tracing alone: re-trace each manifold from its first sample
        for m in ms:
            trace_manifold(robot, pose, m.configs[0], m.gap)
        tr = time.perf_counter() - t
        per = dt / n
        rows.append((len(ms), n, dt))
        print(f"{k:>4} {len(ms):>9} {n:>8} {dt:>9.3f} {n / dt:>10.0f} {per * 1e6:>10.1f} {per / raw:>7.1f}"
              f" {tr:>9.3f} {tr / n / raw:>7.1f}")
    raw2 = raw_step_cost(robot)  # again, to show the run's noise
    times = np.array([r[2] for r in rows])
    print(f"raw kinematics+jacobian+SVD step: {raw * 1e6:.1f} us (start), {raw2 * 1e6:.1f} us (end)")
    print(f"all manifolds per pose: mean {times.mean():.3f} s, max {times.max():.3f} s "
          f"(floor {FLOOR_S} s: {'ok' if times.max() < FLOOR_S else 'FAIL'})")
    return 0 if times.max() < FLOOR_S else 1


if __name__ == "__main__":
    raise SystemExit(main())
