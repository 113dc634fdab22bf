"""The audit's worker pool: the OMPL cells run in this process or in a forkserver pool.

Each cell is a job (key, q(t_k), locked joint (0-based), goal targets, OMPL seed, time limit
[s], planner); ``run_cells`` yields (key, escape path or None, wall time [s]) in any order.
Each pool worker builds its Scene once from the scenario's dict (``_WORKER``).

Why a module of its own: the worker state and the start method are process plumbing, not
audit logic. The result does not depend on the worker count: every cell seeds OMPL itself
(``audit_ompl.plan_escape``). A forkserver, not fork: forking the caller can deadlock a
child on a lock held by one of MuJoCo's batch threads (as in the campaign pool).
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np

from ..collision.scene import Scene
from ..scenario.format import scenario_from_dict
from .audit_ompl import plan_escape

#: One cell: (key, q0 (dof,) [rad], joint (0-based), targets (n, dof) [rad], seed, time limit [s], planner).
Job = tuple[Any, np.ndarray, int, np.ndarray, int, float, str]

_WORKER: dict[str, Scene] = {}


def _init_worker(scenario_dict: dict) -> None:
    _WORKER.clear()
    _WORKER["scene"] = scenario_from_dict(scenario_dict).scene()


def _run_cell(job: Job) -> tuple[Any, np.ndarray | None, float]:
    key, q0, joint0, targets, seed, time_limit, planner = job
    res = plan_escape(_WORKER["scene"], q0, joint0, targets, seed, time_limit, planner)
    return key, res.path, res.time_s


def run_cells(scenario_dict: dict, scene: Scene, jobs: Sequence[Job],
              workers: int) -> Iterator[tuple[Any, np.ndarray | None, float]]:
    """Yield (key, path or None, time [s]) of each OMPL cell, in any order: in this process on
    ``scene`` for one worker (or one job), else in a pool of ``workers`` processes."""
    if workers == 1 or len(jobs) <= 1:
        for key, q0, i, targets, seed, tl, planner in jobs:
            res = plan_escape(scene, q0, i, targets, seed, tl, planner)
            yield key, res.path, res.time_s
        return
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(["fttestbed.experiments.audit_pool"])
    with ctx.Pool(min(workers, len(jobs)), initializer=_init_worker, initargs=(scenario_dict,)) as pool:
        yield from pool.imap_unordered(_run_cell, jobs, chunksize=max(1, len(jobs) // (8 * workers)))


__all__ = ["run_cells", "Job"]
