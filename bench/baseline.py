"""The paper's claim made a number: the exhaustive audit ([14]) vs the failure-surface planner.

For each case the planner runs once (wall time t_plan), then the full audit of its nominal
path at the plan's own resolution: instants = the nominal path's samples, every tolerant
joint, OMPL RRT-Connect with certified edges (wall time t_audit, goal manifolds included).
Printed per case: t_plan, t_audit, the ratio t_audit / t_plan, the cells and the share of
``not_found`` cells (OMPL out of time: a limit of the sampling planner, not a disproof);
then the median ratio and the overall not_found share. Everything is measured in this run,
single process (``--workers`` > 1 parallelises the audit only and is reported as such).

Cases: the bundled paper scenarios (scenarios/paper_*.toml) and random PA-10 tasks that
plan. ``random_scenario(seed)`` rarely plans (its start and goal are far apart), so the
random tasks are close-goal ones built like paper_a: θ_s uniform, goal = tool pose of
θ_s + U(-0.3, 0.3) rad per joint (about one in four plans), ten random spheres of 0.254 m
(seed = the task's seed), ``max_pairs = 8`` to keep failed plans short; seeds 0, 1, ... are tried until ``--random``
tasks planned (at most ``--max-tries``).

    .venv/bin/python bench/baseline.py           # quick: paper_a + 3 random tasks (under a minute)
    .venv/bin/python bench/baseline.py --full    # the issue's set: 3 paper + 10 random tasks (~5 min)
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
from fttestbed.experiments.audit import audit  # noqa: E402
from fttestbed.resources import SCENARIOS_DIR  # noqa: E402
from fttestbed.scenario.format import scenario_from_dict  # noqa: E402

#: Per-joint perturbation [rad] of the close-goal random tasks.
PERTURB_RAD = 0.3


def close_goal_scenario(seed: int) -> ft.Scenario:
    """A PA-10 task with a pinned random start and a goal pose near it (see module docstring)."""
    rng = np.random.default_rng(seed)
    robot = ft.load_robot("pa10")
    qs = rng.uniform(-np.pi, np.pi, robot.dof)
    qg = qs + rng.uniform(-PERTURB_RAD, PERTURB_RAD, robot.dof)
    d = {
        "name": f"close_{seed}",
        "robot": "pa10",
        "start": {"configuration_deg": [float(x) for x in np.degrees(qs)]},
        "goal": {"configuration_deg": [float(x) for x in np.degrees(qg)]},
        "obstacles_random": {"count": 10, "diameter": 0.254, "seed": int(seed)},
        "planner": {"max_pairs": 8},
    }
    return scenario_from_dict(d, where=f"close_{seed}")


def run_case(scenario: ft.Scenario, plan: ft.Plan, t_plan: float, args) -> dict:
    r = audit(scenario, plan, instants=None, joints=plan.tolerant_joints, time_limit=args.time_limit,
              rng=np.random.default_rng(0), workers=args.workers)
    n = sum(len(row) for row in r.status)
    nf = len(r.cells("not_found"))
    ng = len(r.cells("no_goal"))
    row = {"name": scenario.name, "t_plan": t_plan, "t_audit": r.total_time_s, "ratio": r.total_time_s / t_plan,
           "cells": n, "not_found": nf, "no_goal": ng, "joints": len(r.joints), "instants": len(r.instants)}
    print(f"{row['name']:>10} {t_plan:8.2f} {r.total_time_s:9.2f} {row['ratio']:7.1f} "
          f"{len(r.joints):2d}x{len(r.instants):<3d} {n:6d} {nf:6d} ({nf / n:5.1%}) {ng:6d}", flush=True)
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", action="store_true", help="all paper scenarios and --random tasks (default: "
                    "paper_a and 3 random tasks)")
    ap.add_argument("--random", type=int, default=10, help="random tasks that plan with --full (default 10)")
    ap.add_argument("--max-tries", type=int, default=80, help="random seeds tried at most (default 80)")
    ap.add_argument("--time-limit", type=float, default=1.0, help="OMPL budget per cell [s] (default 1)")
    ap.add_argument("--workers", type=int, default=1, help="audit processes (default 1)")
    args = ap.parse_args(argv)
    papers = ["paper_a", "paper_b", "paper_c"] if args.full else ["paper_a"]
    n_random = args.random if args.full else 3
    print(f"audit of the nominal path at the plan's resolution (all tolerant joints), OMPL RRT-Connect, "
          f"{args.time_limit:g} s per cell, workers {args.workers}")
    print(f"{'case':>10} {'plan [s]':>8} {'audit [s]':>9} {'ratio':>7} {'cells':>6} {'':>6} "
          f"{'not_found':>16} {'no_goal':>6}")
    rows = []
    for name in papers:
        sc = ft.load_scenario(SCENARIOS_DIR / f"{name}.toml")
        t0 = time.perf_counter()
        p = ft.plan(sc)
        rows.append(run_case(sc, p, time.perf_counter() - t0, args))
    planned, tried, t_fail = 0, 0, 0.0
    for seed in range(args.max_tries):
        if planned >= n_random:
            break
        tried += 1
        t0 = time.perf_counter()
        try:
            sc = close_goal_scenario(seed)
            p = ft.plan(sc)
        except ft.FTError:
            t_fail += time.perf_counter() - t0
            continue
        planned += 1
        rows.append(run_case(sc, p, time.perf_counter() - t0, args))
    ratios = np.array([r["ratio"] for r in rows])
    cells = sum(r["cells"] for r in rows)
    nf = sum(r["not_found"] for r in rows)
    print(f"random tasks: {planned} planned of {tried} seeds tried ({t_fail:.1f} s in failed plans, not counted)")
    print(f"median audit / plan time ratio: {np.median(ratios):.1f} (min {ratios.min():.1f}, max {ratios.max():.1f}) "
          f"over {len(rows)} cases")
    print(f"not_found cells: {nf} of {cells} ({nf / max(cells, 1):.2%}); no_goal cells on tolerant joints: "
          f"{sum(r['no_goal'] for r in rows)} (the planner guarantees 0)")
    if planned < n_random:
        print(f"warning: only {planned} random tasks planned (wanted {n_random})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
