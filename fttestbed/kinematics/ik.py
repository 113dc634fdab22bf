"""Inverse kinematics onto a task pose: damped least squares, then Newton (min-norm) polish.

The Newton steps use ``J^+ e`` (the minimum-norm correction), which is orthogonal to the
null space: exactly the corrector the manifold tracer needs.
"""

from __future__ import annotations

import functools
import numbers
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, UnreachableError
from .angles import wrap_to_pi
from .newton import newton_step
from .pose import Pose
from .robot import Robot

#: Convergence tolerance of the task error (position [m] and orientation [rad] rows).
IK_TOL = 1e-12
#: Largest joint step of one iteration [rad] (keeps DLS inside the linear regime).
MAX_STEP = 0.5

MSG_FIXED = "fixed: {fixed!r} is not a 0-based joint index of robot {name!r}; valid: 0..{last}"


@dataclass(frozen=True)
class IKResult:
    """Result of one IK solve."""

    q: np.ndarray
    """(dof,) configuration [rad] (the last iterate when not successful)."""
    success: bool
    """True if the task error is below tolerance."""
    residual: float
    """Max-norm of the final task error (position rows [m], orientation rows [rad])."""
    iterations: int


@functools.cache
def _free_columns(dof: int, fixed: int) -> np.ndarray:
    """(dof - 1,) read-only indices of the joints other than ``fixed``."""
    cols = np.arange(dof)
    cols = cols[cols != fixed]
    cols.setflags(write=False)
    return cols


def newton_project(
    robot: Robot,
    q: np.ndarray,
    target: Pose,
    tol: float = IK_TOL,
    max_iter: int = 20,
    fixed: int | None = None,
) -> tuple[np.ndarray, float, int]:
    """Project ``q`` onto the pose with Gauss-Newton min-norm steps ``dq = J^+ e``.

    With ``fixed`` (0-based joint, 0..dof-1), that joint is held at its value: the 6-DOF
    correction of the remaining joints. Returns (q, residual max-norm, iterations).
    """
    q = np.array(q, dtype=float)
    cols = None
    if fixed is not None:
        if isinstance(fixed, bool) or not isinstance(fixed, numbers.Integral) or not 0 <= fixed < robot.dof:
            raise InputError(MSG_FIXED.format(fixed=fixed, name=robot.name, last=robot.dof - 1))
        cols = _free_columns(robot.dof, int(fixed))
    for it in range(max_iter):
        e = robot.task_error(q, target)
        res = float(np.abs(e).max())
        if res < tol:
            return q, res, it
        # J at the same q (task_error just ran its kinematics): task_error_and_jacobian's pair
        q += newton_step(robot.last_jacobian(), e, active=cols, max_step=MAX_STEP, e_max=res)
    e = robot.task_error(q, target)
    return q, float(np.abs(e).max()), max_iter


def solve_ik(
    robot: Robot,
    target: Pose,
    seed: np.ndarray,
    tol: float = IK_TOL,
    max_iter: int = 200,
) -> IKResult:
    """Solve IK from ``seed`` (dof,) [rad]: damped least squares, then Newton polish."""
    q = robot.check_q(seed, "seed").copy()
    lam = 1e-2
    res = np.inf
    it = 0
    for it in range(max_iter):
        e, J = robot.task_error_and_jacobian(q, target)
        res = float(np.abs(e).max())
        if res < 1e-6:
            break
        q += newton_step(J, e, damping=lam, max_step=MAX_STEP)
    q, res, it2 = newton_project(robot, q, target, tol=tol)
    if robot.joint_limits:
        lo, hi = robot.limits[:, 0], robot.limits[:, 1]
        inside = np.all((q >= lo - 1e-12) | ~robot.limited) and np.all((q <= hi + 1e-12) | ~robot.limited)
    else:
        inside = True
    q = wrap_to_pi(q, robot.wraps)
    return IKResult(q, bool(res < max(tol, 1e-10) and inside), res, it + it2)


def random_configuration(robot: Robot, rng: np.random.Generator, size: int | None = None) -> np.ndarray:
    """Uniform random configuration(s) [rad]: (dof,) or (size, dof), inside recorded limits if enforced."""
    lo = np.where(robot.limited, robot.limits[:, 0], -np.pi)
    hi = np.where(robot.limited, robot.limits[:, 1], np.pi)
    shape = (robot.dof,) if size is None else (size, robot.dof)
    return rng.uniform(lo, hi, size=shape)


def ik_solutions(
    robot: Robot,
    target: Pose,
    rng: np.random.Generator,
    n_seeds: int = 16,
    seeds: np.ndarray | None = None,
) -> list[IKResult]:
    """Successful IK solutions from ``n_seeds`` random seeds (plus any given ``seeds``)."""
    starts = [] if seeds is None else list(np.atleast_2d(seeds))
    starts += list(random_configuration(robot, rng, n_seeds))
    return [r for r in (solve_ik(robot, target, s) for s in starts) if r.success]


def require_reachable(
    robot: Robot,
    target: Pose,
    rng: np.random.Generator,
    what: str = "pose",
    n_seeds: int = 24,
) -> IKResult:
    """First IK solution of ``target`` from random seeds, or UnreachableError naming ``what``."""
    best = None
    for s in random_configuration(robot, rng, n_seeds):
        r = solve_ik(robot, target, s)
        if r.success:
            return r
        if best is None or r.residual < best.residual:
            best = r
    pos = np.round(target.position, 4).tolist()
    raise UnreachableError(
        f"{what}: position {pos} [m] is unreachable by robot {robot.name!r} "
        f"(best task residual {best.residual:.3g} after {n_seeds} IK seeds)"
    )


__all__ = [
    "IKResult",
    "solve_ik",
    "newton_project",
    "ik_solutions",
    "require_reachable",
    "random_configuration",
    "IK_TOL",
    "MSG_FIXED",
]
