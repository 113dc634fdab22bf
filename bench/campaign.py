"""Campaign throughput: trials/s in dynamic and kinematic mode on 2 workers, next to raw mj_step;
and the local process pool next to a 2-worker Dask LocalCluster (issue 13).

Prints trials per second for each mode (2 worker processes), the fraction of a dynamic
trial's wall time spent inside mj_step1/mj_step2-equivalent physics (estimated from raw
mj_step throughput measured in the same run), and the raw mj_step rate.
Floors (issue): >= 5 dynamic trials/s and >= 50 kinematic trials/s on this machine.

Pool vs Dask: each executor runs the same campaign at two sizes; the marginal rate
(n2 - n1) / (t2 - t1) excludes the fixed costs (planning, starting processes or the cluster),
which are printed separately; the distributed path's overhead per trial is
1 / rate(dask) - 1 / rate(pool).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from fttestbed.experiments.campaign import run_campaign  # noqa: E402
from fttestbed.planning.planner import plan as make_plan  # noqa: E402
from fttestbed.scenario.format import load_scenario  # noqa: E402
from fttestbed.sim.failure import LockedJointFailure  # noqa: E402
from fttestbed.sim.simulate import simulate  # noqa: E402
from fttestbed.sim.simulator import Simulator  # noqa: E402


def main() -> int:
    scen = ROOT / "scenarios" / "paper_a.toml"
    p = make_plan(load_scenario(scen))
    # raw mj_step throughput on the same simulation model
    m = p.scene.model
    d = mujoco.MjData(m)
    n = 5000
    t0 = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(m, d)
    raw_step = (time.perf_counter() - t0) / n
    # one dynamic trial, single process, to split physics vs Python: on a reused Simulator, and
    # from a Scene (a Simulator compiled for the trial)
    f = LockedJointFailure(3, 0.5)
    with Simulator(p.scene) as sim:
        out = simulate(sim, p, failure=f, mode="dynamic")
        t0 = time.perf_counter()
        out = simulate(sim, p, failure=f, mode="dynamic")
        trial = time.perf_counter() - t0
    t0 = time.perf_counter()
    simulate(p.scene, p, failure=f, mode="dynamic")
    trial_scene = time.perf_counter() - t0
    physics = out.steps * raw_step
    rows = []
    floors = {"dynamic": 5.0, "kinematic": 50.0}
    ok = True
    for mode, trials in (("dynamic", 60), ("kinematic", 300)):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            run_campaign([str(scen)], trials, 0, Path(tmp) / "r.jsonl", mode=mode, workers=2, progress=False)
            wall = time.perf_counter() - t0
        # planning happens once in the parent; report it separately
        rate = trials / max(wall - p.timing_s["total"], 1e-9)
        rows.append((mode, trials, wall, rate, floors[mode]))
        ok &= rate >= floors[mode]
    print(f"raw mj_step: {1 / raw_step:,.0f} steps/s ({raw_step * 1e6:.1f} us/step)")
    print(f"one dynamic trial: {trial * 1e3:.1f} ms for {out.steps} steps; physics (steps x raw mj_step) "
          f"{physics * 1e3:.1f} ms = {physics / trial:.0%} of the trial, Python/controller/escape {1 - physics / trial:.0%}")
    print(f"the same trial from a Scene (Simulator compiled per trial): {trial_scene * 1e3:.1f} ms "
          f"= {trial_scene / trial:.2f}x the reused Simulator")
    print(f"{'mode':<10} {'trials':>6} {'wall [s]':>9} {'trials/s':>9} {'floor':>6}")
    for mode, trials, wall, rate, floor in rows:
        print(f"{mode:<10} {trials:>6} {wall:>9.2f} {rate:>9.1f} {floor:>6.0f} {'ok' if rate >= floor else 'BELOW FLOOR'}")
    pool_vs_dask(scen)
    return 0 if ok else 1


def _timed(scen: Path, trials: int, mode: str, **kw) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        run_campaign([str(scen)], trials, 0, Path(tmp) / "r.jsonl", mode=mode, workers=2, progress=False, **kw)
        return time.perf_counter() - t0


def pool_vs_dask(scen: Path) -> None:
    """Marginal trials/s of the local pool and of a 2-worker LocalCluster, measured in this run.

    The cluster is started once (its start-up time is printed) and both campaign sizes run on
    it through ``client=``; the pool is started by each campaign, as ``--workers 2`` does.
    """
    import importlib.util

    if importlib.util.find_spec("distributed") is None:
        print("pool vs dask: dask.distributed is not installed")
        return
    from fttestbed.experiments.dask_backend import start_local_cluster

    t0 = time.perf_counter()
    cluster, client = start_local_cluster(2)
    start = time.perf_counter() - t0
    try:
        execs = [("pool (2 processes)", {}), ("dask LocalCluster(2), batch 8", {"client": client}),
                 ("dask LocalCluster(2), batch 1", {"client": client, "batch": 1})]
        print(f"\nLocalCluster(2) start-up: {start:.2f} s (once per campaign with --scheduler local)")
        print(f"{'mode':<10} {'executor':<30} {'fixed [s]':>9} {'trials/s':>9} {'vs pool':>8} {'overhead/trial':>15}")
        for mode, (n1, n2) in (("dynamic", (20, 300)), ("kinematic", (50, 1000))):
            base = None
            for name, kw in execs:
                t1, t2 = _timed(scen, n1, mode, **kw), _timed(scen, n2, mode, **kw)
                rate = (n2 - n1) / max(t2 - t1, 1e-9)
                fixed = t1 - n1 / rate
                if base is None:
                    base = rate
                over = 1.0 / rate - 1.0 / base
                print(f"{mode:<10} {name:<30} {fixed:>9.2f} {rate:>9.1f} {rate / base:>7.2f}x {over * 1e3:>12.2f} ms")
    finally:
        client.close()
        cluster.close()


if __name__ == "__main__":
    raise SystemExit(main())
