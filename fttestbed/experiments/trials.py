"""Campaign trials and the worker side: what one trial is, and how a worker runs a chunk.

A :class:`Trial` names a scenario (by index into the campaign's plans), a trial index, the
mode and the drawn failure (1-based joint, time [s]). Every worker receives one
:class:`Payload` (the plans as ``Plan.to_dict()`` data and the scenario paths) once, builds
the live plans and one Simulator per plan per thread, and turns chunks of trials into JSON
records with :func:`run_chunk`; a trial that raises becomes a :func:`failed_record`, never a
crash of the campaign.

Why a module of its own: both the campaign loop (:mod:`.campaign`) and the executors that
run chunks (:mod:`.executors`, :mod:`.dask_backend`) need these types; keeping them here
lets each import them without importing the other.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any
from collections.abc import Sequence

from ..collision.scene import batch_threads
from ..planning.live_plan import Plan
from ..sim.failure import Failure, failure_from_dict
from ..sim.trial import simulate
from ..sim.simulator import Simulator

#: Outcome fields of a record (null in the record of a trial that raised).
OUTCOME_FIELDS = ("reached", "position_error_m", "orientation_error_rad", "obstacle_contact_steps", "min_clearance_m",
                  "failure", "expected_tolerant", "max_tracking_error_rad", "mode", "sim_time_s", "steps",
                  "timestep_s", "nominal_duration_s", "saturated_steps")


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
    expected_tolerant: bool = True
    """``joint`` is one of the plan's tolerant joints."""


# ============================================================== worker side
@dataclass(frozen=True)
class Payload:
    """What every worker receives once: the plans (JSON data) and how to record trials."""

    token: str
    """Digest of the plans: the key of the worker-side cache of built plans."""
    plans: tuple[dict, ...]
    """``Plan.to_dict()`` per scenario index."""
    paths: tuple[str, ...]
    """Scenario path per scenario index (for the records and replay commands)."""
    timing: bool = False
    """Keep ``wall_time_s`` in the records."""


_LOCAL = threading.local()  # per worker thread: {token: ([Plan, ...], [Simulator, ...])} (MjData is not thread-safe)


def _plans(payload: Payload) -> tuple[list, list]:
    """The payload's plans and one :class:`~fttestbed.sim.simulator.Simulator` per plan (built
    on first use, as ``simulate`` builds its own), cached per worker thread and payload."""
    cache = getattr(_LOCAL, "plans", None)
    if cache is None:
        cache = _LOCAL.plans = {}
    hit = cache.get(payload.token)
    if hit is None:

        if len(cache) >= 4:
            for _, sims in cache.values():
                for sim in sims:
                    if sim is not None:
                        sim.close()
            cache.clear()
        plans = [Plan.from_dict(d) for d in payload.plans]
        hit = cache[payload.token] = (plans, [None] * len(plans))
    return hit


def _simulator(payload: Payload, index: int) -> Any:
    """The worker thread's Simulator of scenario ``index`` (compiled once, reused by every trial:
    ``simulate`` resets it per trial, with the same outcomes as a fresh one)."""
    plans, sims = _plans(payload)
    sim = sims[index]
    if sim is None:
        sim = sims[index] = Simulator(plans[index].scene, sensors=False)
    return sim


def _failure(t: Trial) -> Failure:
    """The Failure of trial ``t`` (its JSON form: records without ``kind`` are locks)."""
    return failure_from_dict({"joint": t.joint, "time": t.time})


def _base_record(t: Trial, path: str) -> dict:
    return {
        "scenario": t.scenario,
        "scenario_path": path,
        "trial": t.trial,
        "seed": t.seed,
        "mode": t.mode,
        **_failure(t).to_dict(),
    }


def _replay(t: Trial, path: str) -> str:
    return f"fttestbed simulate {path} --fail-joint {t.joint} --fail-time {t.time!r} --mode {t.mode}"


def failed_record(t: Trial, path: str, error: str) -> dict:
    """The record of a trial that raised instead of producing an outcome: the outcome fields
    are null (``reached`` false), ``error`` says what was raised."""
    rec = _base_record(t, path)
    rec.update({k: None for k in OUTCOME_FIELDS})
    rec.update(reached=False, expected_tolerant=bool(t.expected_tolerant), mode=t.mode, error=error,
               replay=_replay(t, path))
    return rec


def _run_trial(plan: Any, sim: Any, t: Trial, path: str, timing: bool) -> dict:
    out = simulate(sim, plan, failure=_failure(t), mode=t.mode)
    rec = _base_record(t, path)
    rec.update(out.to_dict(timing=timing, final_qpos=False))
    rec["error"] = None
    rec["replay"] = _replay(t, path)
    return rec


def run_chunk(payload: Payload, trials: Sequence[Trial]) -> list[dict]:
    """Run ``trials`` with the payload's plans; one record per trial, never raises for a trial.

    Batched clearance queries run on one thread here (:func:`~fttestbed.collision.scene.batch_threads`):
    a campaign already runs one trial per worker and core (same numbers on any thread count)."""
    with batch_threads(1):
        return _run_chunk(payload, trials)


def _run_chunk(payload: Payload, trials: Sequence[Trial]) -> list[dict]:
    plans, _ = _plans(payload)
    out = []
    for t in trials:
        path = payload.paths[t.scenario_index]
        try:
            sim = _simulator(payload, t.scenario_index)
            out.append(_run_trial(plans[t.scenario_index], sim, t, path, payload.timing))
        except Exception as exc:  # noqa: BLE001 - a trial that raises is a result, not a crash
            out.append(failed_record(t, path, f"{type(exc).__name__}: {exc}"))
    return out


__all__ = ["Trial", "Payload", "run_chunk", "failed_record", "OUTCOME_FIELDS"]
