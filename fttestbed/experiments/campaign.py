"""Failure-injection campaigns: many random locked-joint trials, one JSON line per trial.

Each scenario is planned once (in the parent process); trial k of scenario s draws its
failure from ``numpy.random.default_rng([seed, s, k])``: a joint uniformly from the pool
(tolerant joints, or all joints) and a time uniformly over the nominal motion. Results are
appended to the output file as each trial finishes (flushed), so a killed run loses
nothing; ``resume=True`` skips the (scenario, trial, mode) triples already in the file.
Trials run in parallel worker processes; the results do not depend on the worker count.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError

MODES = ("dynamic", "kinematic")
JOINT_POOLS = ("tolerant", "all")

_WORKER: dict = {}


@dataclass(frozen=True)
class Trial:
    """One trial to run."""

    scenario: str
    """Scenario name."""
    scenario_index: int
    trial: int
    seed: int
    mode: str
    joint: int
    """1-based failed joint."""
    time: float
    """Failure time [s]."""


def trial_failure(plan, seed: int, scenario_index: int, trial: int, pool: str, duration: float) -> tuple[int, float]:
    """(joint 1-based, time [s]) of a trial, from its own seeded Generator."""
    rng = np.random.default_rng([int(seed), int(scenario_index), int(trial)])
    joints = plan.tolerant_joints if pool == "tolerant" else tuple(range(1, plan.dof + 1))
    joint = int(joints[int(rng.integers(len(joints)))])
    return joint, float(rng.uniform(0.0, duration))


def _init_worker(plans: dict, scenario_paths: dict) -> None:
    from ..planning.planner import Plan
    from ..scenario.format import load_scenario

    _WORKER.clear()
    for name, d in plans.items():
        plan = Plan.from_dict(d)
        _WORKER[name] = (load_scenario(scenario_paths[name]), plan)


def _run_trial(t: Trial) -> dict:
    from ..sim.simulate import LockedJointFailure, simulate

    scenario, plan = _WORKER[t.scenario]
    out = simulate(plan.scene, plan, failure=LockedJointFailure(t.joint, t.time), mode=t.mode)
    rec = {
        "scenario": t.scenario,
        "scenario_path": str(scenario.path),
        "trial": t.trial,
        "seed": t.seed,
        "mode": t.mode,
        "joint": t.joint,
        "time_s": t.time,
    }
    rec.update(out.to_dict())
    rec.pop("final_qpos", None)
    rec["replay"] = (
        f"fttestbed simulate {scenario.path} --fail-joint {t.joint} --fail-time {t.time!r} --mode {t.mode}"
    )
    return rec


def done_keys(path: Path) -> set[tuple[str, int, str]]:
    """(scenario, trial, mode) of every complete line already in a results file."""
    keys = set()
    if not path.exists():
        return keys
    with open(path) as fh:
        for line in fh:
            line = line.strip()
            if not line:
                continue
            try:
                r = json.loads(line)
                keys.add((r["scenario"], int(r["trial"]), r["mode"]))
            except (json.JSONDecodeError, KeyError, TypeError, ValueError):
                continue  # a line cut by a kill: that trial runs again
    return keys


def run_campaign(
    scenario_paths: list[str],
    trials: int,
    seed: int,
    out_path: str | Path,
    joints: str = "tolerant",
    mode: str = "dynamic",
    workers: int = 2,
    resume: bool = False,
    progress: bool = True,
) -> list[dict]:
    """Run the campaign; returns every record now in the output file (old and new)."""
    from tqdm import tqdm

    from ..planning.planner import plan as make_plan
    from ..scenario.format import load_scenario
    from ..sim.simulate import nominal_duration

    if mode not in MODES:
        raise InputError(f"mode: unknown {mode!r}; valid: {', '.join(MODES)}")
    if joints not in JOINT_POOLS:
        raise InputError(f"joints: unknown {joints!r}; valid: {', '.join(JOINT_POOLS)}")
    if int(trials) < 1:
        raise InputError(f"trials: must be >= 1, got {trials!r}")
    if int(workers) < 1:
        raise InputError(f"workers: must be >= 1, got {workers!r}")
    out_path = Path(out_path)
    if out_path.exists() and not resume:
        raise InputError(f"output: {str(out_path)!r} exists; pass --resume to continue it or choose another file")
    scenarios = [load_scenario(p) for p in scenario_paths]
    names = [s.name for s in scenarios]
    if len(set(names)) != len(names):
        raise InputError(f"scenarios: names must be unique, got {names}")
    plans, durations = {}, {}
    for s in scenarios:
        p = make_plan(s)
        plans[s.name] = p.to_dict()
        durations[s.name] = (p, nominal_duration(p))
    done = done_keys(out_path) if resume else set()
    todo = []
    for si, s in enumerate(scenarios):
        p, dur = durations[s.name]
        for k in range(int(trials)):
            if (s.name, k, mode) in done:
                continue
            j, t = trial_failure(p, seed, si, k, joints, dur)
            todo.append(Trial(s.name, si, k, int(seed), mode, j, t))
    out_path.parent.mkdir(parents=True, exist_ok=True)
    paths = {s.name: str(s.path) for s in scenarios}
    with open(out_path, "a") as fh:
        bar = tqdm(total=len(todo), desc=f"campaign ({mode})", unit="trial", disable=not progress)
        if int(workers) == 1 or len(todo) <= 1:
            _init_worker(plans, paths)
            results = map(_run_trial, todo)
            pool = None
        else:
            ctx = mp.get_context("fork")
            pool = ctx.Pool(int(workers), initializer=_init_worker, initargs=(plans, paths))
            results = pool.imap_unordered(_run_trial, todo)
        try:
            for rec in results:
                fh.write(json.dumps(rec) + "\n")
                fh.flush()
                os.fsync(fh.fileno())
                bar.update(1)
        finally:
            bar.close()
            if pool is not None:
                pool.terminate()
    return [json.loads(line) for line in open(out_path) if line.strip()]


def summarize(records: list[dict]) -> str:
    """Table: success rate per scenario, mode and joint; worst position error; contacts."""
    rows = {}
    for r in records:
        key = (r["scenario"], r["mode"], r["joint"])
        rows.setdefault(key, []).append(r)
    lines = [f"{'scenario':<16} {'mode':<9} {'joint':>5} {'trials':>6} {'reached':>8} {'worst pos err [m]':>18} {'contact steps':>13} {'max drift [rad]':>15}"]
    for (s, m, j), rs in sorted(rows.items()):
        reached = sum(bool(r["reached"]) for r in rs)
        worst = max(r["position_error_m"] for r in rs)
        contacts = sum(int(r["obstacle_contact_steps"]) for r in rs)
        drift = max((r["failure"] or {}).get("max_drift_rad", 0.0) or 0.0 for r in rs)
        tol = "" if all(r["expected_tolerant"] for r in rs) else " (critical)"
        lines.append(f"{s:<16} {m:<9} {j:>5} {len(rs):>6} {reached / len(rs):>7.0%} {worst:>18.2e} {contacts:>13d} {drift:>15.1e}{tol}")
    return "\n".join(lines)


__all__ = ["run_campaign", "summarize", "trial_failure", "done_keys", "Trial", "MODES", "JOINT_POOLS"]
