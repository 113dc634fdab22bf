"""Tracking-error bound vs measured error over random failures on every bundled scenario.

For each scenario (paper_a/b/c, planar3r_a, panda_a) runs N random tolerant-joint failures
(default 200) in dynamic mode and prints: max and median measured/bound, trials over the bound
(must be 0), saturated trials, certified trials, the largest tracking margin [mm] next to the
plan's certified margin, and the longest blend [s]. Usage: ``python bench/tracking.py [N]``.
"""

from __future__ import annotations

import sys
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from fttestbed.planning.planner import plan as make_plan  # noqa: E402
from fttestbed.scenario.format import load_scenario  # noqa: E402
from fttestbed.sim.failure import LockedJointFailure  # noqa: E402
from fttestbed.sim.trial import simulate  # noqa: E402
from fttestbed.sim.simulator import Simulator  # noqa: E402

NAMES = ("paper_a", "paper_b", "paper_c", "planar3r_a", "panda_a")


def main() -> int:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 200
    print(f"{'scenario':<11} {'trials':>6} {'max e/b':>8} {'med e/b':>8} {'over':>5} {'saturated':>9} "
          f"{'certified':>9} {'max margin [mm]':>15} {'plan margin [mm]':>16} {'max blend [s]':>13}")
    bad = 0
    for name in NAMES:
        path = ROOT / "scenarios" / f"{name}.toml"
        if not path.exists():
            continue
        p = make_plan(load_scenario(path))
        rng = np.random.default_rng([20261214, NAMES.index(name)])
        ratios, sat, cert, margins, blends, notes = [], 0, 0, [], [], Counter()
        with Simulator(p.scene, sensors=False) as sim:
            for _ in range(n):
                o = simulate(sim, p, failure=LockedJointFailure.random(p, rng))
                ratios.append(o.max_tracking_error_rad / o.tracking_error_bound_rad)
                sat += o.saturated_steps > 0
                cert += o.execution_certified
                margins.append(o.tracking_margin_m)
                blends.append(o.failure.blend_duration_s or 0.0)
                if o.execution_note:
                    notes[o.execution_note.split(" ")[0] + " " + o.execution_note.split(" ")[1]] += 1
        r = np.array(ratios)
        over = int(np.count_nonzero(r > 1.0))
        bad += over
        print(f"{name:<11} {n:>6} {r.max():>8.3f} {np.median(r):>8.3f} {over:>5} {sat:>9} {cert:>9} "
              f"{max(margins) * 1e3:>15.2f} {p.margin_m * 1e3:>16.1f} {max(blends):>13.3f}"
              + (f"  not certified: {dict(notes)}" if notes else ""))
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
