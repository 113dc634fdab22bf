"""Recovery after a lock: the plan's escape path, or a best-effort path for a critical joint.

The failure is detected at once: ``plan.escape_path(joint, q_now)`` (``q_now`` = the actual
configuration at the lock) gives the recovery polyline (:attr:`Recovery.ESCAPE_PATH`). For a
critical joint (not in ``plan.tolerant_joints``, e.g. PA-10 joint 4) or when the plan raises
:class:`~fttestbed.errors.PlanningError`, the simulator tries its best instead
(:attr:`Recovery.BEST_EFFORT_DLS`): damped-least-squares IK steps of the other joints toward
the goal pose with the locked joint held (:func:`best_effort_path`). For a critical joint that
is the negative control: the goal is not reached, unless the joint locks at the value the goal
needs anyway.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from ..errors import PlanningError, SimulationError, first_line
from ..kinematics.newton import newton_step
from ..kinematics.pose import Pose
from ..kinematics.robot import Robot
from .outcome import Recovery
from .timing import check_path

#: Best-effort recovery (critical joint): DLS damping, largest joint step [rad], iterations.
DLS_DAMPING = 0.05
DLS_STEP = 0.02
DLS_MAX_ITER = 400
#: An escape path starting farther than this [rad] from q_now gets q_now prepended.
START_GAP_TOL = 1e-9


class RecoveryPath(NamedTuple):
    """The polyline the arm follows after the lock, and how it was obtained."""

    path: np.ndarray
    """(N, dof) joint-space polyline from q_now [rad]."""
    recovery: Recovery
    """Plan escape or best effort."""
    note: str | None
    """Why the recovery is best effort (None for a plan escape)."""
    start_gap_rad: float | None
    """Plan escape: ``max |E[0] - q_now|`` [rad]; None for best effort."""
    joint_motion_rad: float | None
    """Plan escape: largest motion of the locked joint along the path [rad]; None for best effort."""


def recovery_path(plan: Any, robot: Robot, joint: int, q_now: np.ndarray) -> RecoveryPath:
    """The recovery polyline after joint ``joint`` (1-based) locked at ``q_now`` (dof,) [rad]."""
    j = joint - 1
    tolerant = tuple(int(k) for k in plan.tolerant_joints)
    path = None
    note = None
    recovery = Recovery.BEST_EFFORT_DLS
    if joint in tolerant:
        try:
            raw = plan.escape_path(joint, q_now.copy())
            path = check_path(raw, "plan.escape_path", robot.dof)
            recovery = Recovery.ESCAPE_PATH
        except PlanningError as exc:
            note = f"plan.escape_path raised PlanningError: {first_line(exc)}"
        except Exception as exc:  # a malformed path is the plan's bug: say so, in one line
            raise SimulationError(f"plan.escape_path({joint}, q_now) failed: "
                                  f"{type(exc).__name__}: {first_line(exc)}") from None
    else:
        note = f"joint {joint} is critical (not in plan.tolerant_joints)"
    if path is None:
        return RecoveryPath(best_effort_path(robot, q_now, plan.goal_pose, j), recovery, note, None, None)
    gap = float(np.abs(path[0] - q_now).max())
    if gap > START_GAP_TOL:
        path = np.vstack([q_now, path])
    motion = float(np.abs(path[:, j] - q_now[j]).max())
    return RecoveryPath(path, recovery, None, gap, motion)


def best_effort_path(
    robot: Robot,
    q0: np.ndarray,
    goal: Pose,
    fixed: int,
    damping: float = DLS_DAMPING,
    step: float = DLS_STEP,
    max_iter: int = DLS_MAX_ITER,
) -> np.ndarray:
    """(N, dof) damped-least-squares IK path from ``q0`` toward ``goal`` with joint ``fixed``
    (0-based) held; the negative control for a critical joint.

    Each iteration is one :func:`~fttestbed.kinematics.newton.newton_step` of the other joints,
    ``J_r^T (J_r J_r^T + damping^2 I)^-1 e`` capped at ``step`` rad in the infinity norm; it
    stops when a step falls below 1e-7 rad or the task error below 1e-10. Obstacles are ignored
    (contacts, if any, are counted by the simulation).
    """
    q = np.array(q0, dtype=float)
    active = np.ones(robot.dof, dtype=bool)
    active[fixed] = False
    out = [q.copy()]
    for _ in range(max_iter):
        e, J = robot.task_error_and_jacobian(q, goal)
        if np.abs(e).max() < 1e-10:
            break
        dq = newton_step(J, e, active, damping=damping, max_step=step)
        q += dq
        out.append(q.copy())
        if np.abs(dq).max() < 1e-7:
            break
    return np.array(out)


__all__ = ["best_effort_path", "recovery_path", "RecoveryPath", "DLS_DAMPING", "DLS_STEP", "DLS_MAX_ITER"]
