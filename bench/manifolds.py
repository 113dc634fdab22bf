"""Benchmark: all self-motion manifolds of random poses, current code vs a git revision, vs raw MuJoCo.

Run from the repository root: ``python bench/manifolds.py [--robot pa10] [--poses 5] [--seed 0]
[--rev b0ad8fa]``.

In one run, on the same poses: the raw step, ``mj_kinematics`` + ``mj_comPos`` +
``mj_jacSite`` + an SVD of the task Jacobian on one MjData (the reference every stage is
divided by); ``self_motion_manifolds`` of the current code (IK seeding, branch flips,
confirmation, batched tracing) and of ``--rev`` (its planning/manifolds.py loaded from git;
skipped with ``--rev none``); tracing alone (``trace_many`` of each found manifold's first
sample, all in one lockstep batch); and one batched kinematics + Jacobian evaluation per
lane (``BatchKinematics.error_jacobian`` on the tracer's lane count). Columns "x raw" are
cost per manifold sample / raw step. Floors: the tracer's per-sample cost <= 1.5 x raw,
every pose's manifolds in under 1 s.
"""

from __future__ import annotations

import argparse
import importlib.util
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

import fttestbed as ft  # noqa: E402
from fttestbed.kinematics.ik import random_configuration  # noqa: E402
from fttestbed.planning.manifolds import self_motion_manifolds, trace_many  # noqa: E402
from fttestbed.kinematics.batch import BatchKinematics  # noqa: E402

FLOOR_S = 1.0
FLOOR_RATIO = 1.5


def raw_step_cost(robot, n: int = 20000, rng=None) -> float:
    """Seconds per mj_kinematics + mj_comPos + mj_jacSite + SVD of the task Jacobian (one MjData)."""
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


def load_rev(rev: str):
    """planning/manifolds.py of git revision ``rev`` as a module of this package (its relative imports)."""
    src = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:fttestbed/planning/manifolds.py"],
                         check=True, capture_output=True, text=True).stdout
    name = "fttestbed.planning._bench_manifolds_rev"
    spec = importlib.util.spec_from_loader(name, loader=None)
    mod = importlib.util.module_from_spec(spec)
    mod.__package__ = "fttestbed.planning"
    sys.modules[name] = mod
    exec(compile(src, f"{rev}:manifolds.py", "exec"), mod.__dict__)
    return mod


def batch_eval_cost(robot, lanes: int, n: int = 300) -> float:
    """Seconds per lane of one BatchKinematics.error_jacobian call on ``lanes`` configurations."""
    kin = BatchKinematics(robot)
    Q = random_configuration(robot, np.random.default_rng(1), lanes)
    tgt = robot.forward(Q[0])
    t = time.perf_counter()
    for _ in range(n):
        kin.error_jacobian(Q, tgt.position, tgt.rotation)
    return (time.perf_counter() - t) / n / lanes


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="pa10")
    ap.add_argument("--poses", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rev", default="b0ad8fa",
                    help="git revision to compare with (b0ad8fa: the v0.1.0 tracer in today's layout), or 'none'")
    args = ap.parse_args(argv)
    robot = ft.load_robot(args.robot)
    old = None if args.rev == "none" else load_rev(args.rev)
    rng = np.random.default_rng(args.seed)
    poses = [robot.forward(random_configuration(robot, rng)) for _ in range(args.poses)]
    raw = raw_step_cost(robot)
    self_motion_manifolds(robot, poses[0], np.random.default_rng(0))  # warm-up
    print(f"{'pose':>4} {'count':>5} {'samples':>7} {'new [s]':>8} {'us/smp':>7} {'x raw':>6} "
          f"{'trace [s]':>9} {'us/smp':>7} {'x raw':>6} | {'rev count':>9} {'rev [s]':>8} {'us/smp':>7} {'x raw':>6}")
    new_t, old_t, tr_ratio, lanes = [], [], [], 0
    for k, pose in enumerate(poses):
        t = time.perf_counter()
        ms = self_motion_manifolds(robot, pose, np.random.default_rng(args.seed + k))
        dt = time.perf_counter() - t
        n = sum(len(m.configs) for m in ms)
        starts = np.array([m.configs[0] for m in ms])
        t = time.perf_counter()
        again = trace_many(robot, pose, starts, ms[0].gap)
        tr = time.perf_counter() - t
        n_tr = sum(len(m.configs) for m in again)
        lanes = max(lanes, 2 * len(ms))
        new_t.append(dt)
        tr_ratio.append(tr / n_tr / raw)
        line = (f"{k:>4} {len(ms):>5} {n:>7} {dt:>8.3f} {dt / n * 1e6:>7.1f} {dt / n / raw:>6.2f} "
                f"{tr:>9.3f} {tr / n_tr * 1e6:>7.1f} {tr / n_tr / raw:>6.2f}")
        if old is not None:
            t = time.perf_counter()
            mo = old.self_motion_manifolds(robot, pose, np.random.default_rng(args.seed + k))
            do = time.perf_counter() - t
            no = sum(len(m.configs) for m in mo)
            old_t.append(do)
            line += f" | {len(mo):>9} {do:>8.3f} {do / no * 1e6:>7.1f} {do / no / raw:>6.2f}"
        print(line)
    raw2 = raw_step_cost(robot)  # again, to show the run's noise
    ev = batch_eval_cost(robot, lanes)
    new_t = np.array(new_t)
    print(f"raw kinematics+jacobian+SVD step: {raw * 1e6:.1f} us (start), {raw2 * 1e6:.1f} us (end)")
    print(f"batched error+jacobian, {lanes} lanes: {ev * 1e6:.2f} us per lane ({ev / raw:.2f} x raw)")
    print(f"all manifolds per pose: mean {new_t.mean():.3f} s, max {new_t.max():.3f} s "
          f"(floor {FLOOR_S} s: {'ok' if new_t.max() < FLOOR_S else 'FAIL'})")
    worst = max(tr_ratio)
    print(f"tracing per sample: worst {worst:.2f} x raw (floor {FLOOR_RATIO}: "
          f"{'ok' if worst <= FLOOR_RATIO else 'FAIL'})")
    if old_t:
        old_t = np.array(old_t)
        print(f"rev {args.rev}: mean {old_t.mean():.3f} s per pose; speed-up {old_t.mean() / new_t.mean():.1f}x")
    return 0 if new_t.max() < FLOOR_S and worst <= FLOOR_RATIO else 1


if __name__ == "__main__":
    raise SystemExit(main())
