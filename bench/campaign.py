"""Campaign throughput on 2 workers against the floors (issue 11) and the physical limit of the
MuJoCo calls involved; the local pool next to a 2-worker Dask LocalCluster (issue 13).

Physical limit: a kinematic trial's MuJoCo work is its clearance evaluations: whole ones
(``mj_kinematics`` + ``mj_sensorPos`` of the scene's geomdist sensors, ``Scene.checks``) and
partial ones (one ``mj_kinematics``, ``Scene.partial_checks``, then one ``mj_geomDistance`` per
robot-obstacle pair still undecided, ``Scene.pair_checks``, each costed as one sensor's share of
``mj_sensorPos``). A dynamic trial's is that plus its ``mj_step`` calls (steps simulated after the
lock, where a reused Simulator resumes the nominal run, x raw ``mj_step`` of the simulation model).
The raw costs are measured in this run on one MjData; a trial's limit is the sum of its counts
x their raw costs (+ steps x raw step, from ``Outcome.steps``). The bench
prints, per stage, the time per trial on a reused Simulator (one process, 1-thread batches as in
campaign workers), its limit and the ratio; then the pool's marginal trials/s on 2 workers
((n2 - n1) / (t2 - t1): planning and process start-up excluded, printed separately as fixed
cost) next to the floors (>= 1000 kinematic, >= 100 dynamic trials/s) and to 2 / limit (both
cores doing nothing but the MuJoCo calls). Every timing is the best of REPEAT runs (shared
machine). The stage trials are the campaign's own first 100 (seed 0, tolerant joints).

Usage: ``python bench/campaign.py [--no-dask] [ROOT ...]``: each ROOT (another checkout, e.g. a
``git worktree`` of an older revision; default this one) is measured in its own subprocess, one
after the other in this run, and a before/after table ends the output.
Pool vs Dask (this checkout only, skipped with --no-dask): the same campaign at two sizes per
executor; the distributed path's overhead per trial is 1 / rate(dask) - 1 / rate(pool).
"""

from __future__ import annotations

import contextlib
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent
FLOORS = {"kinematic": 1000.0, "dynamic": 100.0}
#: (n1, n2) trials of the two campaign sizes whose difference gives the marginal rate
SIZES = {"kinematic": (100, 1600), "dynamic": (20, 260)}
MODES = ("kinematic", "dynamic")
#: Each timing is the best of this many runs (the machine is shared)
REPEAT = 3


def measure(root: Path) -> dict:
    """Per-stage costs and pool rates of the code at ``root`` (run in a subprocess)."""
    import mujoco
    import numpy as np

    from fttestbed.experiments.campaign import run_campaign
    from fttestbed.planning.planner import plan as make_plan
    from fttestbed.scenario.format import load_scenario
    from fttestbed.sim.failure import LockedJointFailure
    from fttestbed.sim.trial import simulate
    from fttestbed.sim.simulator import Simulator

    try:
        from fttestbed.collision.scene import batch_threads
    except ImportError:  # older checkouts: their default threads
        def batch_threads(n: int) -> contextlib.AbstractContextManager:
            return contextlib.nullcontext()

    scen = root / "scenarios" / "paper_a.toml"
    p = make_plan(load_scenario(scen))
    scene = p.scene
    # raw MuJoCo costs, one MjData each
    m = scene.model
    d = mujoco.MjData(m)
    d.qpos[:] = p.theta_s
    n = 3000
    raw_step = raw_eval = raw_kin = np.inf
    dm = scene.distance_model
    dd = mujoco.MjData(dm)
    Q = np.random.default_rng(0).uniform(-1.0, 1.0, (n, p.dof)) + p.theta_s
    for _ in range(REPEAT):  # best of REPEAT: the machine is shared
        t0 = time.perf_counter()
        for _ in range(n):
            mujoco.mj_step(m, d)
        raw_step = min(raw_step, (time.perf_counter() - t0) / n)
        t0 = time.perf_counter()
        for q in Q:
            dd.qpos[:] = q
            mujoco.mj_kinematics(dm, dd)
            mujoco.mj_sensorPos(dm, dd)
        raw_eval = min(raw_eval, (time.perf_counter() - t0) / n)
        t0 = time.perf_counter()
        for q in Q:
            dd.qpos[:] = q
            mujoco.mj_kinematics(dm, dd)
        raw_kin = min(raw_kin, (time.perf_counter() - t0) / n)
    raw_pair = max(raw_eval - raw_kin, 0.0) / max(int(dm.nsensor), 1)  # one sensor's share
    out = {"root": str(root), "raw_step_us": raw_step * 1e6, "raw_eval_us": raw_eval * 1e6,
           "raw_kin_us": raw_kin * 1e6, "nsensor": int(dm.nsensor), "stages": {}, "pool": {}}

    def counts() -> tuple[int, int, int]:  # older checkouts have whole evaluations only
        return scene.checks, getattr(scene, "partial_checks", 0), getattr(scene, "pair_checks", 0)

    def reset_counts() -> None:
        scene.checks = 0
        if hasattr(scene, "partial_checks"):
            scene.partial_checks = scene.pair_checks = 0
    from fttestbed.experiments.campaign import trial_failure
    from fttestbed.sim.timing import nominal_duration

    from fttestbed.sim.timing import steps_for

    dt = float(m.opt.timestep)
    T = nominal_duration(p)  # the campaign's own first 100 trials (seed 0, tolerant joints)
    fails = [LockedJointFailure(*trial_failure(p, 0, 0, k, "tolerant", T)) for k in range(100)]
    try:
        sim = Simulator(scene, sensors=False)
    except TypeError:
        sim = Simulator(scene)
    with sim, batch_threads(1):
        for mode in MODES:
            simulate(sim, p, failure=fails[0], mode=mode)  # warm up (the nominal phase, once)
            per = np.inf
            for _ in range(REPEAT):
                reset_counts()
                steps = 0
                t0 = time.perf_counter()
                for f in fails:  # steps simulated: a dynamic trial resumes the nominal run at the lock
                    o = simulate(sim, p, failure=f, mode=mode)
                    if mode == "dynamic":
                        steps += o.steps - (min(steps_for(f.time, dt), o.steps) if f.time > 0 else 0)
                per = min(per, (time.perf_counter() - t0) / len(fails))
            whole, partial, pairs = (c / len(fails) for c in counts())
            limit = whole * raw_eval + partial * raw_kin + pairs * raw_pair
            limit += steps / len(fails) * raw_step if mode == "dynamic" else 0.0
            out["stages"][mode] = {"ms": per * 1e3, "evals": whole, "partial": partial, "pairs": pairs,
                                   "steps": steps / len(fails), "limit_ms": limit * 1e3}
    t0 = time.perf_counter()
    simulate(scene, p, failure=fails[0], mode="dynamic")
    out["scene_trial_ms"] = (time.perf_counter() - t0) * 1e3
    for mode in MODES:
        ts = [np.inf, np.inf]
        for _ in range(REPEAT):
            for i, k in enumerate(SIZES[mode]):
                with tempfile.TemporaryDirectory() as tmp:
                    t0 = time.perf_counter()
                    run_campaign([str(scen)], k, 0, Path(tmp) / "r.jsonl", mode=mode, workers=2, progress=False)
                    ts[i] = min(ts[i], time.perf_counter() - t0)
        n1, n2 = SIZES[mode]
        rate = (n2 - n1) / max(ts[1] - ts[0], 1e-9)
        out["pool"][mode] = {"rate": rate, "fixed_s": ts[0] - n1 / rate}
    return out


def report(r: dict) -> bool:
    print(f"code: {r['root']}")
    print(f"raw mj_step {r['raw_step_us']:.1f} us; raw clearance evaluation (mj_kinematics + mj_sensorPos, "
          f"{r['nsensor']} geomdist sensors) {r['raw_eval_us']:.2f} us; mj_kinematics alone "
          f"{r.get('raw_kin_us', float('nan')):.2f} us")
    print(f"{'stage (1 process)':<22} {'ms/trial':>9} {'evals':>6} {'partial':>7} {'pairs':>6} {'stepped':>7} "
          f"{'limit [ms]':>11} {'x limit':>8}")
    for mode, s in r["stages"].items():
        print(f"{mode + ' trial':<22} {s['ms']:>9.3f} {s['evals']:>6.0f} {s.get('partial', 0):>7.0f} "
              f"{s.get('pairs', 0):>6.0f} {s['steps']:>7.0f} {s['limit_ms']:>11.3f} {s['ms'] / s['limit_ms']:>7.2f}x")
    print(f"a dynamic trial from a Scene (Simulator compiled per trial, first trial): {r['scene_trial_ms']:.1f} ms")
    print(f"{'pool, 2 workers':<22} {'trials/s':>9} {'floor':>6} {'2/limit':>8} {'of limit':>9} {'fixed [s]':>10}")
    ok = True
    for mode, q in r["pool"].items():
        lim = 2.0 / (r["stages"][mode]["limit_ms"] * 1e-3)
        good = q["rate"] >= FLOORS[mode]
        ok &= good
        print(f"{mode:<22} {q['rate']:>9.1f} {FLOORS[mode]:>6.0f} {lim:>8.0f} {q['rate'] / lim:>8.0%} "
              f"{q['fixed_s']:>10.2f} {'ok' if good else 'BELOW FLOOR'}")
    return ok


def pool_vs_dask(scen: Path) -> None:
    """Marginal trials/s of the local pool and of a 2-worker LocalCluster, measured in this run.

    The cluster is started once (its start-up time is printed) and both campaign sizes run on
    it through ``client=``; the pool is started by each campaign, as ``--workers 2`` does.
    """
    import importlib.util

    from fttestbed.experiments.campaign import run_campaign

    if importlib.util.find_spec("distributed") is None:
        print("pool vs dask: dask.distributed is not installed")
        return
    from fttestbed.experiments.dask_backend import start_local_cluster

    def timed(trials: int, mode: str, **kw) -> float:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            run_campaign([str(scen)], trials, 0, Path(tmp) / "r.jsonl", mode=mode, workers=2, progress=False, **kw)
            return time.perf_counter() - t0

    t0 = time.perf_counter()
    cluster, client = start_local_cluster(2)
    start = time.perf_counter() - t0
    try:
        execs = [("pool (2 processes)", {}), ("dask LocalCluster(2), batch 8", {"client": client}),
                 ("dask LocalCluster(2), batch 1", {"client": client, "batch": 1})]
        print(f"\nLocalCluster(2) start-up: {start:.2f} s (once per campaign with --scheduler local)")
        print(f"{'mode':<10} {'executor':<30} {'fixed [s]':>9} {'trials/s':>9} {'vs pool':>8} {'overhead/trial':>15}")
        for mode, (n1, n2) in (("dynamic", (20, 260)), ("kinematic", (50, 1000))):
            base = None
            for name, kw in execs:
                t1, t2 = timed(n1, mode, **kw), timed(n2, mode, **kw)
                rate = (n2 - n1) / max(t2 - t1, 1e-9)
                fixed = t1 - n1 / rate
                if base is None:
                    base = rate
                over = 1.0 / rate - 1.0 / base
                print(f"{mode:<10} {name:<30} {fixed:>9.2f} {rate:>9.1f} {rate / base:>7.2f}x {over * 1e3:>12.2f} ms")
    finally:
        client.close()
        cluster.close()


def main(argv: list[str]) -> int:
    if argv[:1] == ["--measure"]:  # child: measure one checkout, print JSON
        root = Path(argv[1]).resolve()
        sys.path.insert(0, str(root))
        import fttestbed

        assert Path(fttestbed.__file__).resolve().is_relative_to(root), fttestbed.__file__
        print(json.dumps(measure(root)))
        return 0
    dask = "--no-dask" not in argv
    roots = [Path(a).resolve() for a in argv if not a.startswith("--")] or [HERE]
    results = []
    for root in roots:
        res = subprocess.run([sys.executable, __file__, "--measure", str(root)], capture_output=True, text=True,
                             cwd=tempfile.gettempdir())
        if res.returncode != 0:
            print(res.stderr, file=sys.stderr)
            return 2
        results.append(json.loads(res.stdout.strip().splitlines()[-1]))
    ok = True
    for r in results:
        ok = report(r)  # the last root's verdict (this checkout when it is given last)
        print()
    if len(results) > 1:
        print(f"{'before/after':<14}" + "".join(f" {Path(r['root']).name[:16]:>16}" for r in results))
        for mode in MODES:
            print(f"{mode + ' ms':<14}" + "".join(f" {r['stages'][mode]['ms']:>16.3f}" for r in results))
            print(f"{mode + ' /s':<14}" + "".join(f" {r['pool'][mode]['rate']:>16.1f}" for r in results))
    if dask:
        sys.path.insert(0, str(HERE))
        pool_vs_dask(HERE / "scenarios" / "paper_a.toml")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
