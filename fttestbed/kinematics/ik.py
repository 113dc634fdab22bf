"""Inverse kinematics onto a task pose: damped least squares, then Newton (min-norm) polish.

One algorithm, in two shapes: ``solve_ik`` (one seed, Robot's MuJoCo kinematics) and
``solve_ik_batch`` (B seeds in lockstep, ``BatchKinematics``), with the same constants
(DLS_DAMPING, DLS_TOL, MAX_STEP, POLISH_ITER), the same step (``newton.newton_step`` /
``newton_steps``) and the same success rule (``_solved``: residual below tolerance and inside
the enforced limits, ``Robot.within_limits``). Wrapping joints are returned in [-pi, pi).

The damped phase brings a random seed into the basin of a solution robustly (bounded steps
near singularities); the Newton polish then uses ``J^+ e`` (the minimum-norm correction),
orthogonal to the null space: exactly the corrector the manifold tracer needs, and what
``newton_project`` (optionally with one joint held fixed) does on its own.
``random_configuration`` draws seeds inside the enforced limits from an explicit Generator.
"""

from __future__ import annotations

import functools
import numbers
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, UnreachableError
from .angles import wrap_to_pi
from .batch import BatchKinematics
from .newton import newton_step, newton_steps
from .pose import Pose
from .robot import Robot

#: Convergence tolerance of the task error (position [m] and orientation [rad] rows).
IK_TOL = 1e-12
#: Largest joint step of one iteration [rad] (keeps DLS inside the linear regime).
MAX_STEP = 0.5
#: Damping λ of the damped least-squares phase.
DLS_DAMPING = 1e-2
#: Task residual (max-norm) at which the damped phase hands over to the Newton polish.
DLS_TOL = 1e-6
#: Iterations of the damped phase.
DLS_MAX_ITER = 200
#: Newton steps of the polish.
POLISH_ITER = 20
#: A solve succeeds below max(tol, SUCCESS_FLOOR) (the polish cannot always reach 1e-12).
SUCCESS_FLOOR = 1e-10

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


def _solved(robot: Robot, Q: np.ndarray, res: np.ndarray | float, tol: float) -> np.ndarray | bool:
    """The success rule of both solvers: residual below max(tol, SUCCESS_FLOOR), inside the limits."""
    return (res < max(tol, SUCCESS_FLOOR)) & robot.within_limits(Q)


def solve_ik(
    robot: Robot,
    target: Pose,
    seed: np.ndarray,
    tol: float = IK_TOL,
    max_iter: int = DLS_MAX_ITER,
) -> IKResult:
    """Solve IK from ``seed`` (dof,) [rad]: damped least squares, then Newton polish."""
    q = robot.check_q(seed, "seed").copy()
    res = np.inf
    it = 0
    for it in range(max_iter):
        e, J = robot.task_error_and_jacobian(q, target)
        res = float(np.abs(e).max())
        if res < DLS_TOL:
            break
        q += newton_step(J, e, damping=DLS_DAMPING, max_step=MAX_STEP)
    q, res, it2 = newton_project(robot, q, target, tol=tol, max_iter=POLISH_ITER)
    ok = bool(_solved(robot, q, res, tol))
    return IKResult(wrap_to_pi(q, robot.wraps), ok, res, it + it2)


def _targets(poses: Pose | Sequence[Pose]) -> tuple[np.ndarray, np.ndarray]:
    """(position, rotation) of one pose ((3,), (3, 3)) or of a pose per seed ((B, 3), (B, 3, 3))."""
    if isinstance(poses, (list, tuple)):
        return np.stack([p.position for p in poses]), np.stack([p.rotation for p in poses])
    assert isinstance(poses, Pose)
    return np.asarray(poses.position, dtype=float), np.asarray(poses.rotation, dtype=float)


def solve_ik_batch(kin: BatchKinematics, pose: Pose | Sequence[Pose], seeds: np.ndarray, tol: float = IK_TOL,
                   max_iter: int = DLS_MAX_ITER) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``solve_ik`` on B seeds (B, dof) at once (one pose, or one per seed), lane for lane the
    same iterations. Returns (Q (B, dof) [rad], success (B,) bool, residual (B,) max-norm task error).
    """
    robot = kin.robot
    tp, tR = _targets(pose)
    Q = np.array(seeds, dtype=float, copy=True).reshape(-1, kin.dof)
    B = len(Q)
    res = np.full(B, np.inf)
    per_lane = tp.ndim == 2
    for phase_tol, n_steps, damping in ((DLS_TOL, max_iter, DLS_DAMPING), (tol, POLISH_ITER, 0.0)):
        todo = np.arange(B)
        # the damped phase evaluates max_iter times (stepping each time); the polish evaluates
        # once more after its last step, as newton_project does
        for it in range(n_steps + (damping == 0.0)):
            if len(todo) == 0:
                break
            E, J = kin.error_jacobian(Q[todo], tp[todo] if per_lane else tp, tR[todo] if per_lane else tR)
            r = np.abs(E).max(axis=1)
            res[todo] = r
            go = r >= phase_tol
            todo, E, J = todo[go], E[go], J[go]
            if len(todo) == 0 or it == n_steps:
                continue
            Q[todo] += newton_steps(J, E, damping=damping, max_step=MAX_STEP)
    ok = np.asarray(_solved(robot, Q, res, tol))
    return wrap_to_pi(Q, robot.wraps), ok, res


def random_configuration(robot: Robot, rng: np.random.Generator, size: int | None = None) -> np.ndarray:
    """Uniform random configuration(s) [rad]: (dof,) or (size, dof), inside recorded limits if enforced."""
    lo = np.where(robot.enforced, robot.limits[:, 0], -np.pi)
    hi = np.where(robot.enforced, robot.limits[:, 1], np.pi)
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
    best: IKResult | None = None
    for s in random_configuration(robot, rng, n_seeds):
        r = solve_ik(robot, target, s)
        if r.success:
            return r
        if best is None or r.residual < best.residual:
            best = r
    pos = np.round(target.position, 4).tolist()
    raise UnreachableError(
        f"{what}: position {pos} [m] is unreachable by robot {robot.name!r} "
        f"(best task residual {best.residual if best else np.inf:.3g} after {n_seeds} IK seeds)"
    )


__all__ = [
    "IKResult",
    "solve_ik",
    "solve_ik_batch",
    "newton_project",
    "ik_solutions",
    "require_reachable",
    "random_configuration",
    "IK_TOL",
    "MAX_STEP",
    "DLS_DAMPING",
    "DLS_TOL",
    "DLS_MAX_ITER",
    "POLISH_ITER",
    "SUCCESS_FLOOR",
    "MSG_FIXED",
]
