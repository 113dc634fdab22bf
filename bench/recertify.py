"""Cost of re-certifying a loaded plan (issue 20, item 2) vs the plan's own planning time.

For each bundled scenario (or the ones named): plan it (wall time of ``ft.plan``, the
plan's own ``timing_s``), then re-certify its content the way a loaded plan is
(``planning.recertify.certification_failure`` in the scenario's scene, memo cleared: the
first load in a process), best of ``--repeat`` runs, split into its parts (gamma_g and joint
lists, surface paths, triangles). Printed per scenario: plan time [s], re-certification time
[s], their ratio (floor: <= 25 %), and the time of a second, memoized load.

    python bench/recertify.py [--repeat 3] [SCENARIO ...]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # run from a checkout

import fttestbed as ft  # noqa: E402
from fttestbed.planning import recertify  # noqa: E402
from fttestbed.planning.surface import certify_triangles, grid_triangles  # noqa: E402
from fttestbed.resources import SCENARIOS_DIR  # noqa: E402

#: The floor of the issue: re-certification at most this fraction of the planning time.
FLOOR = 0.25


def best(f, repeat: int) -> float:
    """Smallest wall time [s] of ``repeat`` calls of f."""
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        out.append(time.perf_counter() - t0)
    return min(out)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", help="scenario names or files (default: every bundled scenario)")
    ap.add_argument("--repeat", type=int, default=3, help="runs per timing, the best is kept (default 3)")
    args = ap.parse_args()
    names = args.scenarios or sorted(p.stem for p in SCENARIOS_DIR.glob("*.toml"))
    print(f"{'scenario':<12} {'plan [s]':>9} {'recert [s]':>10} {'ratio':>7} {'tri [s]':>8} {'memo [s]':>9}  K x T")
    worst = 0.0
    for name in names:
        path = Path(name) if name.endswith(".toml") else SCENARIOS_DIR / f"{name}.toml"
        s = ft.load_scenario(path)
        t0 = time.perf_counter()
        p = ft.plan(s)
        t_plan = time.perf_counter() - t0
        rec = p.record
        scene = s.scene()

        def cold() -> None:
            recertify.clear_memo()
            assert recertify.certification_failure(rec, scene, s.goal_pose) is None

        t_rc = best(cold, args.repeat)
        K, T, dof = p.surface_paths.shape
        V = p.surface_paths.reshape(-1, dof)
        C = scene.clearance_geoms(V)
        t_tri = best(lambda: certify_triangles(scene, V, C, grid_triangles(K, T), scene.margin), args.repeat)
        t_memo = best(lambda: recertify.certification_failure(rec, scene, s.goal_pose), args.repeat)
        ratio = t_rc / t_plan
        worst = max(worst, ratio)
        print(f"{s.name:<12} {t_plan:9.3f} {t_rc:10.3f} {100 * ratio:6.1f}% {t_tri:8.3f} {t_memo:9.4f}  {K} x {T}"
              + ("" if ratio <= FLOOR else "   over the floor"), flush=True)
    print(f"worst ratio {100 * worst:.1f}% (floor {100 * FLOOR:.0f}%)")
    return 0 if worst <= FLOOR else 1


if __name__ == "__main__":
    np.set_printoptions(precision=4)
    raise SystemExit(main())
