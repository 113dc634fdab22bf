"""One cell of the exhaustive audit: an OMPL search in the joints left free by a locked one.

With joint i locked at c, the search runs in the other dof - 1 joints: unlimited hinges are
``SO2StateSpace`` subspaces (so paths may cross ±pi), the others bounded ``RealVectorStateSpace``
ones, weighted by the Lipschitz bounds R_j so that OMPL's distance is the weighted joint
distance ``w = sum_j R_j |dq_j|`` [m] (docs/certification.md).

* A state is valid when ``scene.clearance(q) >= margin`` (and, with self-collision on, it has
  no robot self-contact).
* A motion edge a-b is valid only if it is *certified* with the planner's own test,
  ``collision.certify.segment_free`` (the per-geom Lipschitz bound, bisected at most
  ``MAX_DEPTH`` times), so the audit and the planner call the same segments free; with
  self-collision on, every point that test evaluated must also be free of self-contact.
  Nothing between samples is assumed free.
* The found path is simplified by OMPL (through the same validator), re-checked as a whole
  with ``certify.certified_polyline`` and rejected if any segment fails.

OMPL's own random numbers are seeded per cell with ``ompl.util.RNG.setSeed`` right before the
cell's planner and samplers are created, so a cell's result depends only on its seed (and on
the time limit, when a search is cut by it) — not on the order or the process it runs in.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..collision.certify import certified_polyline, segment_free
from ..collision.scene import Scene
from ..kinematics.angles import wrap_delta, wrap_to_pi
from ..kinematics.robot import Robot

#: OMPL geometric planners that work here. Left out: the informed ones (BITstar, AORRTC,
#: InformedRRTstar, SORRTstar: their samplers need a pure RealVector space, not SO2), the
#: KPIECE family (needs a projection), PRM/PRMstar (grow the roadmap in a second thread that
#: deadlocks on the Python validity callbacks). RRTstar runs its whole budget (it reports
#: its solution only at the end).
PLANNERS = ("RRTConnect", "RRT", "RRTstar", "FMT", "BFMT")
#: Largest bisection depth of one motion edge's certification.
MAX_DEPTH = 12
#: Extension range of the tree planners [m of the weighted joint distance w]: about the
#: clearance scale, so most edges are certified with few bisections.
RANGE_M = 0.5
#: Share of the time limit given to OMPL's path simplifier (after a solution is found).
SIMPLIFY_SHARE = 0.1
#: Largest joint step [rad] (infinity norm) between rows of a returned escape path.
OUTPUT_STEP_RAD = 0.05
#: Max task residual of the last row of a returned path (position [m], orientation [rad]).
GOAL_TOL = 1e-9


@dataclass(frozen=True)
class CellResult:
    """The OMPL search of one (joint, instant) cell."""

    found: bool
    """True if a certified collision-free path to a goal target was found."""
    path: np.ndarray | None
    """(M, dof) escape path [rad] (row 0 is the cell's configuration exactly, the locked
    joint constant, the last row a goal target up to 2 pi shifts of unlimited hinges)."""
    time_s: float
    """Wall time of the search [s] (set-up, solve, simplification, re-check)."""


def _bounds_of(robot: Robot, j: int, values: np.ndarray) -> tuple[float, float]:
    """Bounds [rad or m] of a non-wrapping joint j: its limits if enforced, else the values ± pi
    (an unlimited slide joint)."""
    if robot.enforced[j]:
        return float(robot.limits[j, 0]), float(robot.limits[j, 1])
    return float(values.min() - np.pi), float(values.max() + np.pi)


def plan_escape(
    scene: Scene,
    q0: np.ndarray,
    joint0: int,
    targets: np.ndarray,
    seed: int,
    time_limit: float,
    planner: str = "RRTConnect",
) -> CellResult:
    """Search a certified collision-free path from ``q0`` (dof,) [rad] to any row of
    ``targets`` (n, dof) [rad] with joint ``joint0`` (0-based) locked at ``q0[joint0]``.

    ``targets`` must have the locked joint at that value, lie on the goal pose and be valid.
    ``seed`` (>= 1) seeds OMPL; ``time_limit`` [s] bounds the search. Not finding a path in
    time (``found`` False) is no proof that none exists.
    """
    # OMPL: an optional heavy dependency (the audit extra), needed only to search a cell
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    t0 = time.perf_counter()
    robot = scene.robot
    margin = float(scene.margin)
    i = int(joint0)
    c = float(q0[i])
    free = [j for j in range(robot.dof) if j != i]
    wraps = robot.wraps
    R = robot.lipschitz

    ou.RNG.setSeed(int(seed))
    space = ob.CompoundStateSpace()
    allq = np.vstack([q0[None], targets])
    for j in free:
        if wraps[j]:
            space.addSubspace(ob.SO2StateSpace(), float(R[j]))
        else:
            sub = ob.RealVectorStateSpace(1)
            lo, hi = _bounds_of(robot, j, allq[:, j])
            b = ob.RealVectorBounds(1)
            b.setLow(lo)
            b.setHigh(hi)
            sub.setBounds(b)
            space.addSubspace(sub, float(R[j]))
    si = ob.SpaceInformation(space)
    cache: dict[bytes, float] = {}
    geom_cache: dict[bytes, np.ndarray] = {}

    def to_q(s: Any) -> np.ndarray:  # an OMPL compound state (untyped extension object)
        q = np.empty(robot.dof)
        q[i] = c
        for k, j in enumerate(free):
            q[j] = s[k].value if wraps[j] else s[k][0]
        return q

    def clearance_geoms(q: np.ndarray) -> np.ndarray:
        """(G + 1,) per-geom clearances [m] of q, evaluated once per configuration."""
        key = q.tobytes()
        v = geom_cache.get(key)
        if v is None:
            if len(geom_cache) > 200_000:
                geom_cache.clear()
            v = scene.geom_clearances(q)
            geom_cache[key] = v
        return v

    def clearance(q: np.ndarray) -> float:
        """Clearance [m] of q (``Scene.clearance``: the row minimum), -inf at a self-contact."""
        key = q.tobytes()
        v = cache.get(key)
        if v is None:
            if len(cache) > 200_000:
                cache.clear()
            v = float(clearance_geoms(q).min())
            if v >= margin and scene.self_collision and scene.in_collision(q):
                v = -np.inf  # a self-contact: invalid whatever the obstacle distance
            cache[key] = v
        return v

    def valid(s: Any) -> bool:
        return bool(clearance(to_q(s)) >= margin)

    def certified(a: np.ndarray, b: np.ndarray) -> bool:
        if clearance(a) < margin or clearance(b) < margin:
            return False
        b = a + wrap_delta(b - a, wraps)  # SO2 interpolates the short way round
        free_, mids = segment_free(scene, a, b, margin, max_depth=MAX_DEPTH, clear=clearance_geoms)
        if free_ and scene.self_collision:
            return all(clearance(q) >= margin for q in mids)
        return free_

    class _Certified(ob.MotionValidator):
        def checkMotion(self, s1: Any, s2: Any, *rest: Any) -> bool:  # noqa: N802 (OMPL's name)
            return certified(to_q(s1), to_q(s2))

    si.setStateValidityChecker(valid)
    validator = _Certified(si)
    si.setMotionValidator(validator)
    si.setup()

    def state(space_info: Any, q: np.ndarray) -> Any:
        s = space_info.allocState()
        qw = wrap_to_pi(q, wraps)
        for k, j in enumerate(free):
            if wraps[j]:
                s[k].value = float(qw[j])
            else:
                s[k][0] = float(qw[j])
        return s

    found_path = None
    if clearance(q0) >= margin:
        pdef = ob.ProblemDefinition(si)
        pdef.addStartState(state(si, q0))
        goal = ob.GoalStates(si)
        for t in targets:
            goal.addState(state(si, t))
        pdef.setGoal(goal)
        algo = getattr(og, planner)(si)
        if hasattr(algo, "setRange"):
            algo.setRange(RANGE_M)
        algo.setProblemDefinition(pdef)
        algo.setup()
        ptc = ob.plannerOrTerminationCondition(
            ob.timedPlannerTerminationCondition(float(time_limit)), ob.exactSolnPlannerTerminationCondition(pdef)
        )
        algo.solve(ptc)
        if pdef.hasExactSolution():
            path = pdef.getSolutionPath()
            left = float(time_limit) - (time.perf_counter() - t0)
            if left > 0:
                og.PathSimplifier(si, goal).simplify(path, min(left, SIMPLIFY_SHARE * float(time_limit)))
            W = np.array([to_q(s) for s in path.getStates()])
            found_path = _finish(scene, q0, i, W)
        del algo, pdef, goal, ptc
    del validator, si, space
    return CellResult(found_path is not None, found_path, time.perf_counter() - t0)


def _finish(scene: Scene, q0: np.ndarray, i: int, W: np.ndarray) -> np.ndarray | None:
    """Unwrap OMPL states W (M, dof) from q0 exactly, re-certify, densify; None if rejected."""
    robot = scene.robot
    U = np.empty_like(W)
    U[0] = q0
    for m in range(1, len(W)):
        U[m] = U[m - 1] + robot.wrap_delta(W[m] - W[m - 1])
    U[:, i] = q0[i]
    U[0] = q0
    if len(U) == 1:
        U = np.vstack([U, U])
    keep = np.concatenate([[True], np.abs(np.diff(U, axis=0)).max(axis=1) > 0.0])
    keep[-1] = True
    U = U[keep]
    _, ok, _ = certified_polyline(scene, U, scene.margin, max_depth=MAX_DEPTH)
    if len(ok) and not ok.all():
        return None
    rows = [U[:1]]
    for a, b in zip(U[:-1], U[1:]):
        n = max(1, int(np.ceil(np.abs(b - a).max() / OUTPUT_STEP_RAD)))
        s = np.arange(1, n + 1)[:, None] / n
        seg = a + s * (b - a)
        seg[-1] = b
        rows.append(seg)
    out = np.vstack(rows)
    out[:, i] = q0[i]
    out[0] = q0
    return out


__all__ = ["CellResult", "plan_escape", "PLANNERS", "RANGE_M", "OUTPUT_STEP_RAD", "MAX_DEPTH"]
