"""Planner timing: per-step plan time, collision-check share and success rate.

Plans the paper scenarios (scenarios/paper_*.toml) and ``random_scenario(seed)`` for
seeds 0..N-1 (default 20), and prints one row per task: the ``timing_s`` steps
(manifolds, candidates, necessary, surface, total), collision checks, the estimated time
in collision checks and its share of the plan time ("efficiency" = checks x raw per-check
cost / plan time; the per-check cost is ``scene.clearance_many`` on random
configurations, measured in the same run), and the outcome (or the failure reason).
Failures are timed too. The floor: median plan time (all tasks) under 2 s.

    python bench/plan.py [--seeds 20] [--no-paper]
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
from fttestbed.planning.planner import plan  # noqa: E402
from fttestbed.scenario.format import load_scenario, random_scenario  # noqa: E402

FLOOR_MEDIAN_S = 2.0
STEPS = ("manifolds", "candidates", "necessary", "surface")


def per_check_cost(scene: ft.Scene, rng: np.random.Generator, n: int = 4000) -> float:
    """Seconds per clearance evaluation (scene.clearance_many, random configurations)."""
    Q = rng.uniform(-np.pi, np.pi, (n, scene.robot.dof))
    scene.clearance_many(Q[:64])  # warm up the batch
    t0 = time.perf_counter()
    scene.clearance_many(Q)
    return (time.perf_counter() - t0) / n


def reason(exc: Exception) -> str:
    s = str(exc)
    for key in ("necessary condition", "sufficient condition", "goal: no obstacle-free", "start:", "unreachable"):
        if key in s:
            return {"necessary condition": "necessary (eq. 6)", "sufficient condition": "sufficient (no surface)",
                    "goal: no obstacle-free": "goal blocked", "start:": "start", "unreachable": "unreachable"}[key]
    return type(exc).__name__


def run_one(name: str, make, rng: np.random.Generator) -> dict:
    t0 = time.perf_counter()
    try:
        sc = make()
    except ft.FTError as exc:
        return {"name": name, "ok": False, "why": f"scenario: {exc}", "total": np.nan}
    t_load = time.perf_counter() - t0
    scene = sc.scene()
    checks0 = scene.checks
    t1 = time.perf_counter()
    try:
        p = plan(sc)
    except ft.FTError as exc:
        dt = time.perf_counter() - t1
        return {"name": name, "ok": False, "why": reason(exc), "detail": str(exc), "total": dt, "load": t_load}
    dt = time.perf_counter() - t1
    cost = per_check_cost(p.scene, rng)
    row = {"name": name, "ok": True, "why": "ok", "total": dt, "load": t_load, "checks": p.collision_checks,
           "per_check_us": cost * 1e6, "paths": p.surface_paths.shape[0], "pairs": p.pairs_tried}
    row.update({k: p.timing_s.get(k, np.nan) for k in STEPS})
    row["check_s"] = p.collision_checks * cost
    row["efficiency"] = row["check_s"] / dt
    del checks0
    return row


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20, help="random scenarios, seeds 0..N-1 (default 20)")
    ap.add_argument("--no-paper", action="store_true", help="skip scenarios/paper_*.toml")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    tasks = []
    if not args.no_paper:
        for f in sorted((ROOT / "scenarios").glob("paper_*.toml")):
            tasks.append((f.stem, lambda f=f: load_scenario(f)))
    for s in range(args.seeds):
        tasks.append((f"random_{s}", lambda s=s: random_scenario(s)))
    # warm-up (imports, model compilation) outside the timed rows
    plan(load_scenario(ROOT / "scenarios" / "planar3r_a.toml"))
    rows = []
    head = (f"{'task':<11} {'result':<24} {'total':>6} " + " ".join(f"{k[:5]:>6}" for k in STEPS)
            + f" {'checks':>7} {'us/chk':>6} {'chk_s':>6} {'eff':>5} {'paths':>5} {'pairs':>5}")
    print(head)
    print("-" * len(head))
    for name, make in tasks:
        r = run_one(name, make, rng)
        rows.append(r)
        if r["ok"]:
            print(f"{name:<11} {'ok':<24} {r['total']:6.2f} " + " ".join(f"{r[k]:6.2f}" for k in STEPS)
                  + f" {r['checks']:7d} {r['per_check_us']:6.1f} {r['check_s']:6.2f} {r['efficiency']:5.2f}"
                  f" {r['paths']:5d} {r['pairs']:5d}", flush=True)
        else:
            print(f"{name:<11} {r['why'][:24]:<24} {r['total']:6.2f}", flush=True)
    ok = [r for r in rows if r["ok"]]
    fail = [r for r in rows if not r["ok"]]
    totals = np.array([r["total"] for r in rows if np.isfinite(r["total"])])
    print("-" * len(head))
    print(f"successes {len(ok)} / {len(rows)}; failures by reason: "
          + ", ".join(f"{w}: {sum(r['why'] == w for r in fail)}" for w in sorted({r['why'] for r in fail})))
    med_all = float(np.median(totals)) if len(totals) else float("nan")
    med_ok = float(np.median([r["total"] for r in ok])) if ok else float("nan")
    eff = float(np.median([r["efficiency"] for r in ok])) if ok else float("nan")
    print(f"median plan time: {med_all:.2f} s (all tasks), {med_ok:.2f} s (successes); "
          f"max {totals.max():.2f} s")
    print(f"median collision-check share (efficiency) of successful plans: {eff:.2f}")
    verdict = "PASS" if med_all < FLOOR_MEDIAN_S else "FAIL"
    print(f"floor: median plan < {FLOOR_MEDIAN_S} s: {verdict}")
    return 0 if verdict == "PASS" else 1


if __name__ == "__main__":
    raise SystemExit(main())
