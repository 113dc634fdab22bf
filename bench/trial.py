"""Per-trial cost of dynamic and kinematic trials on a reused Simulator, next to raw mj_step.

Prints ms/trial for each mode on paper_a/paper_b (one process), the steps per trial, and the
ratio of a dynamic trial's time to ``steps x raw mj_step`` of the simulation model (the physical
limit of the MuJoCo calls involved: 1.0 would be pure physics), measured in this run.
Usage: ``python bench/trial.py [N_TRIALS] [ROOT]`` (ROOT: another checkout to time, e.g. a
``git worktree`` of an older revision, for before/after in one run).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import mujoco
import numpy as np

ROOT = Path(sys.argv[2]).resolve() if len(sys.argv) > 2 else Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from fttestbed.planning.planner import plan as make_plan  # noqa: E402
from fttestbed.scenario.format import load_scenario  # noqa: E402
from fttestbed.sim.failure import LockedJointFailure  # noqa: E402
from fttestbed.sim.trial import simulate  # noqa: E402
from fttestbed.sim.simulator import Simulator  # noqa: E402


def main() -> int:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 40
    print(f"code: {ROOT}")
    print(f"{'scenario':<10} {'mode':<10} {'ms/trial':>9} {'steps':>6} {'raw mj_step [us]':>17} {'trial/physics':>14}")
    for name in ("paper_a", "paper_b"):
        p = make_plan(load_scenario(ROOT / "scenarios" / f"{name}.toml"))
        rng = np.random.default_rng(7)
        fails = [LockedJointFailure.random(p, rng) for _ in range(n)]
        try:  # what simulate() builds for itself (no geomdist sensors) where supported
            sim = Simulator(p.scene, sensors=False)
        except TypeError:
            sim = Simulator(p.scene)
        with sim:
            m = sim.model
            d = mujoco.MjData(m)
            d.qpos[:] = p.theta_s
            t0 = time.perf_counter()
            for _ in range(5000):
                mujoco.mj_step(m, d)
            raw = (time.perf_counter() - t0) / 5000
            for mode in ("dynamic", "kinematic"):
                simulate(sim, p, failure=fails[0], mode=mode)  # warm up
                steps = 0
                t0 = time.perf_counter()
                for f in fails:
                    steps += simulate(sim, p, failure=f, mode=mode).steps
                per = (time.perf_counter() - t0) / n
                phys = steps / n * raw
                print(f"{name:<10} {mode:<10} {per * 1e3:>9.2f} {steps // n:>6} {raw * 1e6:>17.1f} "
                      f"{per / phys:>13.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
