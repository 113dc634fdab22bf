"""The one damped least-squares (Newton) step onto a task target.

``dq = J_a^T (J_a J_a^T + λ^2 I)^-1 e`` on the active joints a (inactive joints get 0),
scaled down so that ``max |dq| <= max_step``. With λ = 0 this is the minimum-norm
Gauss-Newton step ``J_a^+ e`` for a full-row-rank J_a: orthogonal to the null space of
J_a, the corrector of the manifold tracer and of every projection onto a pose; with
λ > 0 it is the damped (Levenberg-Marquardt / Nakamura-Hanafusa) step that stays bounded
near singularities, as in dm_control's ``inverse_kinematics``. ``newton_steps`` is the same
step on a batch of lanes (numpy's batched solve). Used by ``ik.solve_ik`` and
``ik.solve_ik_batch``, ``ik.newton_project``, the manifold corrector (planning/tracing.py)
and the simulator's best-effort recovery: one step rule, so that every projection onto a
pose converges the same way.
"""

from __future__ import annotations

import numpy as np

#: Relative residual of J_a dq = e above which an undamped step counts as singular.
SINGULAR_RESIDUAL = 1e-6
#: Relative singular-value cut-off of the pseudo-inverse fallback.
PINV_RCOND = 1e-10


def newton_step(
    J: np.ndarray,
    e: np.ndarray,
    active: np.ndarray | None = None,
    damping: float = 0.0,
    max_step: float | None = None,
    e_max: float | None = None,
) -> np.ndarray:
    """One (damped) least-squares step ``dq`` (dof,) [rad] with ``J dq ≈ e``.

    Args:
      J: (task_dim, dof) task Jacobian.
      e: (task_dim,) task error (position rows [m], orientation rows [rad]).
      active: joints allowed to move: (dof,) bool mask or an index array; None = all.
        Inactive joints get exactly 0.
      damping: λ >= 0 [same units as e per rad]; 0 gives the minimum-norm step.
      max_step: if given, dq is scaled so that ``max |dq| <= max_step`` [rad].
      e_max: ``max |e|`` if the caller has it (else computed when needed).

    With λ = 0 and a (numerically) rank-deficient J_a, the normal equations give garbage;
    this is detected by the residual of the linearisation (``|J_a dq - e| > SINGULAR_RESIDUAL
    |e|``, one mat-vec) and the step falls back to the pseudo-inverse (``lstsq``, the
    least-squares minimum-norm step), which equals the normal-equation step where both exist.
    """
    J = np.asarray(J, dtype=float)
    e = np.asarray(e, dtype=float)
    if active is None:
        Ja = J
    elif J.flags.c_contiguous and np.asarray(active).dtype != bool:
        Ja = J.T.take(active, axis=0).T  # J[:, active]: the same values and column-major layout
    else:
        Ja = J[:, active]
    A = Ja @ Ja.T
    if damping:
        A = A + damping * damping * np.eye(len(e))
    try:
        da = Ja.T @ np.linalg.solve(A, e)
        if not damping:
            scale = np.abs(e).max() if e_max is None else e_max
            singular = np.abs(Ja @ da - e).max() > SINGULAR_RESIDUAL * scale
        else:
            singular = False
    except np.linalg.LinAlgError:
        singular = True
    if singular:
        da = np.linalg.lstsq(Ja, e, rcond=PINV_RCOND)[0]
    if max_step is not None:
        step = np.abs(da).max()
        if step > max_step:
            da *= max_step / step
    if active is None:
        return da
    dq = np.zeros(J.shape[1])
    dq[active] = da
    return dq


def newton_steps(J: np.ndarray, E: np.ndarray, damping: float = 0.0, max_step: float | None = None) -> np.ndarray:
    """``newton_step`` on B lanes at once, all joints active: (B, dof) steps [rad] for
    J (B, task_dim, dof) and E (B, task_dim); the same singular test and pseudo-inverse fallback."""
    A = J @ J.transpose(0, 2, 1)
    if damping:
        A = A + damping * damping * np.eye(J.shape[1])
    try:
        x = np.linalg.solve(A, E[:, :, None])[:, :, 0]
        bad = np.zeros(len(E), dtype=bool)
    except np.linalg.LinAlgError:
        x = np.zeros_like(E)
        bad = np.ones(len(E), dtype=bool)
    dq = np.einsum("bij,bi->bj", J, x)
    if not damping:
        lin = np.abs(np.einsum("bij,bj->bi", J, dq) - E).max(axis=1)
        bad |= ~(lin <= SINGULAR_RESIDUAL * np.abs(E).max(axis=1))
    for b in np.flatnonzero(bad):  # rank-deficient lanes: the pseudo-inverse step, as newton_step
        dq[b] = np.linalg.lstsq(J[b], E[b], rcond=PINV_RCOND)[0]
    if max_step is not None:
        step = np.abs(dq).max(axis=1)
        dq *= np.minimum(1.0, max_step / np.maximum(step, 1e-300))[:, None]
    return dq


__all__ = ["newton_step", "newton_steps", "SINGULAR_RESIDUAL", "PINV_RCOND"]
