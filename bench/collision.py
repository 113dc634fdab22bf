"""Collision-check throughput: Scene.in_collision_many vs a raw single-thread MuJoCo loop.

PA-10 among 10 random spheres of diameter 0.254 m (the paper's), seeded. The reference is
the cheapest possible per-configuration check in Python: mj_kinematics + mj_collision on
one MjData of the scene's check model. The issue's floor: batched >= 1.5x that loop on
2 cores.

    python bench/collision.py [--n 20000] [--seed 0] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout
import fttestbed as ft  # noqa: E402
from fttestbed.collision.scene import BATCH_SIZE  # noqa: E402

FLOOR = 1.5
OBSTACLE_RADIUS = 0.254 / 2


def random_scene(rng: np.random.Generator) -> ft.Scene:
    """10 spheres uniform in [-1, 1] x [-1, 1] x [0, 1.6], none on the base column."""
    centres = []
    while len(centres) < 10:
        c = rng.uniform([-1, -1, 0], [1, 1, 1.6])
        if not (np.hypot(c[0], c[1]) < 0.4 and c[2] < 0.45):
            centres.append(ft.Sphere(tuple(c), OBSTACLE_RADIUS))
    return ft.Scene(ft.load_robot("pa10"), centres)


def best_rate(fn, n: int, repeat: int) -> float:
    """Best of ``repeat`` runs, configurations per second."""
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return n / best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=20000, help="configurations per run")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()

    rng = np.random.default_rng(args.seed)
    scene = random_scene(rng)
    Q = rng.uniform(-np.pi, np.pi, (args.n, 7))
    m = scene.check_model
    d = mujoco.MjData(m)

    def raw_loop() -> np.ndarray:
        out = np.empty(len(Q), dtype=bool)
        for k, q in enumerate(Q):
            d.qpos[:] = q
            mujoco.mj_kinematics(m, d)
            mujoco.mj_collision(m, d)
            out[k] = d.ncon > 0
        return out

    raw_hits = raw_loop()
    batched_hits = scene.in_collision_many(Q)  # warm-up: creates the Batch
    scene.clearance_many(Q[:BATCH_SIZE])
    assert np.array_equal(raw_hits, batched_hits), "batched and raw collision checks disagree"

    rows = [
        ("raw loop: mj_kinematics + mj_collision", best_rate(raw_loop, len(Q), args.repeat)),
        ("Scene.in_collision (single)", best_rate(lambda: [scene.in_collision(q) for q in Q], len(Q), args.repeat)),
        ("Scene.in_collision_many (batched)", best_rate(lambda: scene.in_collision_many(Q), len(Q), args.repeat)),
        ("Scene.clearance_many (batched)", best_rate(lambda: scene.clearance_many(Q), len(Q), args.repeat)),
    ]
    raw = rows[0][1]
    print(f"PA-10, 10 spheres d=0.254 m, seed {args.seed}, N={len(Q)}, "
          f"{raw_hits.mean():.1%} in collision, cpus={os.cpu_count()}, batch={BATCH_SIZE}")
    print(f"{'query':<42}{'configs/s':>12}{'x raw':>8}")
    print("-" * 62)
    for name, rate in rows:
        print(f"{name:<42}{rate:>12,.0f}{rate / raw:>8.2f}")
    ratio = rows[2][1] / raw
    verdict = "PASS" if ratio >= FLOOR else "FAIL"
    print("-" * 62)
    print(f"in_collision_many / raw loop = {ratio:.2f}x  (floor {FLOOR}x): {verdict}")


if __name__ == "__main__":
    main()
