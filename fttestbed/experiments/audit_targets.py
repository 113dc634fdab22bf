"""Goal targets of one audit cell: the goal configurations with joint i locked at c.

The points of the goal's self-motion manifolds (paper eq. 1) with θ_i = c on obstacle-free
arcs are where an escape with joint i locked at c may end. They are found with the
planner's own rules (planning/necessary.py), so that the audit and the planner agree on
where a hyperplane H_i: θ_i = c (+ 2 pi n on an unlimited hinge) meets M_g:

* an arc lying in H_i (the planner's coincident rule: excursion below CRITICAL_EXCURSION and
  θ_i within COINCIDENT_TOL of c, e.g. the PA-10's joint 4, constant on every manifold of a
  pose, eq. 14) contributes up to IN_PLANE_SAMPLES of its samples;
* otherwise every crossing of the arc with H_i (``necessary.crossings``) is made exact by
  Newton with joint i held (``necessary.exact_hit``).

A target is kept if it stays within the enforced limits (``Robot.within_limits``), is not a
duplicate, keeps the scene's margin and (with self-collision on) has no self-contact.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..collision.scene import Scene
from ..kinematics.angles import TWO_PI
from ..kinematics.pose import Pose
from ..kinematics.robot import Robot
from ..planning.necessary import crossings, exact_hit, in_hyperplane

#: Samples taken from an arc lying in the hyperplane (evenly spread).
IN_PLANE_SAMPLES = 16
#: Two targets closer than this (wrap-aware ∞-norm) [rad] are one.
DUPLICATE_TOL = 1e-9


def hyperplane_points(robot: Robot, pose: Pose, arc: np.ndarray, i: int, value: float) -> list[np.ndarray]:
    """Points of M_g (on ``pose``) near the arc (N, dof) with θ_i = ``value`` + 2 pi n exactly
    (n = 0 unless joint i wraps; joint i of each point is the shifted value): samples of an arc
    lying in the hyperplane, else the exact crossings."""
    c = float(value)
    x = arc[:, i]
    if in_hyperplane(robot, arc, i, c):
        v = c + TWO_PI * round((x[0] - c) / TWO_PI) if robot.wraps[i] else c  # c + 2 pi n, at the arc
        pick = np.arange(len(arc)) if len(arc) <= IN_PLANE_SAMPLES else \
            np.linspace(0, len(arc) - 1, IN_PLANE_SAMPLES).round().astype(int)
        hits = [exact_hit(robot, pose, arc, float(k), i, v) for k in pick]
        return [q for q in hits if q is not None]
    if robot.wraps[i]:
        shifts = range(int(np.floor((x.min() - c) / TWO_PI)) - 1, int(np.ceil((x.max() - c) / TWO_PI)) + 2)
    else:
        shifts = range(0, 1)
    out = []
    ts = np.zeros(robot.dof)
    for n in shifts:
        ts[i] = c + TWO_PI * n
        for h in crossings(arc, ts, i):
            q = exact_hit(robot, pose, arc, h, i, float(ts[i]))
            if q is not None:
                out.append(q)
    return out


def goal_targets(robot: Robot, scene: Scene, arcs: Sequence[np.ndarray], joint0: int, value: float,
                 pose: Pose) -> np.ndarray:
    """(n, dof) goal targets [rad] with joint ``joint0`` (0-based) locked at ``value`` [rad]:
    ``hyperplane_points`` of every free arc, with joint i set to ``value`` exactly (the 2 pi
    shift undone), kept if within the enforced limits, new, clear of obstacles by the margin
    and (with self-collision on) free of self-contact."""
    i = int(joint0)
    c = float(value)
    out: list[np.ndarray] = []
    for arc in arcs:
        for q in hyperplane_points(robot, pose, arc, i, c):
            q[i] = c
            if not robot.within_limits(q, tol=0.0):
                continue
            if any(np.abs(robot.wrap_delta(q - o)).max() < DUPLICATE_TOL for o in out):
                continue
            if scene.clearance(q) < scene.margin:
                continue
            if scene.self_collision and scene.in_collision(q):
                continue
            out.append(q)
    return np.array(out).reshape(-1, robot.dof)


__all__ = ["goal_targets", "hyperplane_points", "IN_PLANE_SAMPLES", "DUPLICATE_TOL"]
