"""The exhaustive per-instant check of a path (the paper's reference [14]): a tolerance map.

For each selected joint i and each of N instants t_k along a path (evenly in the path
parameter, both ends included; rows are joined by straight joint-space segments), the audit
decides whether the goal pose is still reachable with joint i locked at c = q_i(t_k),
without coming closer than the scenario's margin to an obstacle:

1. *Goal targets* (:mod:`.audit_targets`): the points of the goal's self-motion manifolds
   with θ_i = c on obstacle-free arcs, found with the planner's own crossing rules. None:
   status ``no_goal`` — no motion of the other joints can reach the goal.
2. Otherwise a path in the remaining joints from q(t_k) to any target is searched with OMPL
   (:mod:`.audit_ompl`, motion edges certified with the planner's segment test) within
   ``time_limit`` per cell, in this process or a pool (:mod:`.audit_pool`): ``reachable``
   with the escape path, or ``not_found`` when the time ran out (*not* a proof that no
   escape exists).

First of all the path itself is certified at the margin, segment by segment
(``collision.certify.polyline_segments``): instants on a segment that is not collision free
are ``path_collides`` (no escape is searched from a path that is itself not safe) and the
result records the colliding segments. A plan passed as the path is checked against the
scenario first (``planning.binding.check_record``, ``check_consistency``).

The result and its audit.json codec are :mod:`.audit_result`, the path files
:mod:`.audit_paths`, the picture ``viz.audit_plot``. Why: this is what the failure surface
makes unnecessary — the audit plans one path per joint and instant, the planner one surface
(``bench/baseline.py`` measures the ratio).
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterable, Sequence
from typing import Protocol

import numpy as np

from ..collision.certify import polyline_segments
from ..errors import InputError
from ..kinematics.robot import Robot
from ..planning.binding import check_consistency, check_record, scenario_digest
from ..planning.plan_record import PlanRecord
from ..planning.manifolds import self_motion_manifolds
from ..scenario.format import Scenario, load_scenario
from .audit_ompl import PLANNERS
from .audit_paths import check_path, configs_at, instants_of, load_path, path_digest
from .audit_pool import Job, run_cells
from .audit_result import AuditResult
from .audit_targets import goal_targets

#: Default OMPL budget per cell [s].
DEFAULT_TIME_LIMIT = 1.0
#: Default OMPL planner.
DEFAULT_PLANNER = "RRTConnect"

#: a joint that the robot does not have
MSG_JOINT = "joints: {joint!r} is not a joint of {robot!r}; valid: 1..{dof}"
#: empty or repeated joints
MSG_JOINTS_LIST = "joints: expected distinct joint numbers 1..{dof}, got {value!r}"
#: bad time limit
MSG_TIME_LIMIT = "time_limit: must be > 0 [s], got {value!r}"
#: unknown planner
MSG_PLANNER = "planner: unknown {value!r}; valid: {valid}"
#: bad worker count
MSG_WORKERS = "workers: must be an integer >= 1, got {value!r}"
#: rng not a Generator
MSG_RNG = "rng: expected numpy.random.Generator, got {type}"


class PathSource(Protocol):
    """Anything with a nominal path (a Plan or a PlanRecord)."""

    @property
    def nominal_path(self) -> np.ndarray:
        """(T, dof) joint positions [rad]."""
        ...


def parse_joints(joints: object, robot: Robot) -> tuple[int, ...]:
    """1-based joint list (None: all joints), validated against the robot."""
    if joints is None:
        return tuple(range(1, robot.dof + 1))
    if isinstance(joints, (int, np.integer)) and not isinstance(joints, bool):
        joints = [joints]
    if not isinstance(joints, Iterable):
        raise InputError(MSG_JOINTS_LIST.format(dof=robot.dof, value=joints))
    try:
        items = list(joints)
    except TypeError:
        raise InputError(MSG_JOINTS_LIST.format(dof=robot.dof, value=joints)) from None
    for j in items:
        if isinstance(j, bool) or not isinstance(j, (int, np.integer)) or not 1 <= int(j) <= robot.dof:
            raise InputError(MSG_JOINT.format(joint=j, robot=robot.name, dof=robot.dof))
    if not items or len(set(int(j) for j in items)) != len(items):
        raise InputError(MSG_JOINTS_LIST.format(dof=robot.dof, value=items))
    return tuple(int(j) for j in items)



def audit(
    scenario: Scenario | str | os.PathLike,
    path: np.ndarray | PathSource | str | os.PathLike,
    instants: int | Sequence[float] | None = None,
    joints: Sequence[int] | None = None,
    time_limit: float = DEFAULT_TIME_LIMIT,
    planner: str = DEFAULT_PLANNER,
    rng: np.random.Generator | None = None,
    workers: int = 1,
) -> AuditResult:
    """Audit a path: for each joint and instant, is the goal reachable with that joint locked?

    Args:
      scenario: a ``Scenario`` or the path of a scenario TOML file.
      path: (T, dof) joint positions [rad], a ``Plan`` (its nominal path) or a path file
        (``.npz`` with ``qpos``, or ``.csv``). Its first row must be on the start pose and
        its last row on the goal pose.
      instants: N evenly spaced instants (both ends included), explicit path parameters in
        [0, 1], or None for the path's own T samples.
      joints: 1-based joints to audit (None: all).
      time_limit: OMPL budget per cell [s].
      planner: OMPL geometric planner, one of PLANNERS.
      rng: the Generator for the goal-manifold discovery and the per-cell OMPL seeds
        (None: ``default_rng(scenario.planner.seed)``).
      workers: processes for the OMPL cells; the result does not depend on it (except
        through the time limit).
    """
    t_start = time.perf_counter()
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(os.fspath(scenario))
    robot = scenario.robot
    sel = parse_joints(joints, robot)
    if isinstance(time_limit, bool) or not isinstance(time_limit, (int, float, np.number)) \
            or not np.isfinite(time_limit) or time_limit <= 0:
        raise InputError(MSG_TIME_LIMIT.format(value=time_limit))
    if planner not in PLANNERS:
        raise InputError(MSG_PLANNER.format(value=planner, valid=", ".join(PLANNERS)))
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise InputError(MSG_WORKERS.format(value=workers))
    if isinstance(path, (str, os.PathLike)):
        Q = check_path(scenario, load_path(path, robot.dof), str(path))
    else:
        if isinstance(path, PlanRecord):  # a plan: made for this scenario, and consistent with it
            check_record(path, scenario)
            check_consistency(path, scenario)
        Q = check_path(scenario, getattr(path, "nominal_path", path), "path")
    t = instants_of(instants, len(Q))
    scene = scenario.scene()
    seg_ok, seg_clear = polyline_segments(scene, Q, scene.margin)
    collides = instants_on(~seg_ok, t)
    opts = scenario.planner
    if rng is None:
        rng = np.random.default_rng(opts.seed)
    if not isinstance(rng, np.random.Generator):
        raise InputError(MSG_RNG.format(type=type(rng).__name__))
    manifold_rng, cell_rng = rng.spawn(2)
    seeds = cell_rng.integers(1, 2**31 - 1, size=(len(sel), len(t)))

    from ompl import util as ou  # optional heavy dependency (the audit extra): only the audit needs it

    level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_NONE)  # RNG.setSeed per cell logs an error after the first seed
    try:
        goal = scenario.goal_pose
        manifolds = self_motion_manifolds(robot, goal, manifold_rng, n_seeds=opts.ik_seeds, gap=opts.manifold_gap_rad)
        arcs = [a for m in manifolds for a in m.free_arcs(scene)]
        configs = configs_at(Q, t)
        status = [["path_collides" if collides[k] else "no_goal" for k in range(len(t))] for _ in sel]
        cell_t = np.zeros((len(sel), len(t)))
        jobs: list[Job] = []
        for a, joint in enumerate(sel):
            i = joint - 1
            for k, q in enumerate(configs):
                if collides[k]:
                    continue
                t0 = time.perf_counter()
                targets = goal_targets(robot, scene, arcs, i, q[i], goal)
                cell_t[a, k] = time.perf_counter() - t0
                if len(targets):
                    jobs.append(((a, k), q, i, targets, int(seeds[a, k]), float(time_limit), planner))
        paths: dict[tuple[int, int], np.ndarray] = {}
        for (a, k), P, dt in run_cells(scenario.to_dict(), scene, jobs, int(workers)):
            cell_t[a, k] += dt
            if P is None:
                status[a][k] = "not_found"
            else:
                status[a][k] = "reachable"
                paths[(sel[a], k)] = P
    finally:
        ou.setLogLevel(level)
    return AuditResult(
        joints=sel,
        instants=t,
        configs=configs,
        status=tuple(tuple(r) for r in status),
        paths=paths,
        cell_time_s=cell_t,
        total_time_s=time.perf_counter() - t_start,
        planner=planner,
        time_limit_s=float(time_limit),
        scenario_digest=scenario_digest(scenario),
        path_digest=path_digest(Q),
        colliding_segments=tuple(int(j) for j in np.flatnonzero(~seg_ok)),
        path_clearance_m=float(seg_clear.min()),
        margin_m=float(scene.margin),
    )


def instants_on(bad: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(N,) bool: instants t (path parameters in [0, 1]) on a segment flagged in ``bad``
    (T-1,): the segment holding t, and at a row both segments that meet there."""
    n = len(bad)
    x = np.asarray(t, dtype=float) * n
    row = np.isclose(x, np.round(x), rtol=0, atol=1e-12)
    r = np.round(x).astype(int)
    inside = bad[np.minimum(np.floor(x).astype(int), n - 1)]
    before = bad[np.clip(r - 1, 0, n - 1)] & (r >= 1)
    after = bad[np.clip(r, 0, n - 1)] & (r <= n - 1)
    return np.where(row, before | after, inside)


__all__ = ["audit", "parse_joints", "instants_on", "PathSource", "DEFAULT_TIME_LIMIT", "DEFAULT_PLANNER", "MSG_JOINT",
           "MSG_JOINTS_LIST", "MSG_TIME_LIMIT", "MSG_PLANNER", "MSG_WORKERS", "MSG_RNG"]
