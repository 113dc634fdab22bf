"""The one damped least-squares (Newton) step onto a task target.

``dq = J_a^T (J_a J_a^T + λ^2 I)^-1 e`` on the active joints a (inactive joints get 0),
scaled down so that ``max |dq| <= max_step``. With λ = 0 this is the minimum-norm
Gauss-Newton step ``J_a^+ e`` for a full-row-rank J_a: orthogonal to the null space of
J_a, the corrector of the manifold tracer and of every projection onto a pose; with
λ > 0 it is the damped (Levenberg-Marquardt / Nakamura-Hanafusa) step that stays bounded
near singularities, as in dm_control's ``inverse_kinematics``. Used by ``ik.solve_ik``,
``ik.newton_project``, the manifold corrector and the simulator's best-effort recovery.
"""

from __future__ import annotations

import numpy as np


def newton_step(
    J: np.ndarray,
    e: np.ndarray,
    active: np.ndarray | None = None,
    damping: float = 0.0,
    max_step: float | None = None,
) -> np.ndarray:
    """One (damped) least-squares step ``dq`` (dof,) [rad] with ``J dq ≈ e``.

    Args:
      J: (task_dim, dof) task Jacobian.
      e: (task_dim,) task error (position rows [m], orientation rows [rad]).
      active: joints allowed to move: (dof,) bool mask or an index array; None = all.
        Inactive joints get exactly 0.
      damping: λ >= 0 [same units as e per rad]; 0 gives the minimum-norm step.
      max_step: if given, dq is scaled so that ``max |dq| <= max_step`` [rad].

    An exactly singular ``J_a J_a^T`` (only possible with λ = 0) falls back to the
    pseudo-inverse (``lstsq``), which is the same minimum-norm step where it exists.
    """
    J = np.asarray(J, dtype=float)
    e = np.asarray(e, dtype=float)
    Ja = J if active is None else J[:, active]
    A = Ja @ Ja.T
    if damping:
        A = A + damping * damping * np.eye(len(e))
    try:
        da = Ja.T @ np.linalg.solve(A, e)
    except np.linalg.LinAlgError:
        da = np.linalg.lstsq(Ja, e, rcond=1e-10)[0]
    if max_step is not None:
        step = np.abs(da).max()
        if step > max_step:
            da *= max_step / step
    if active is None:
        return da
    dq = np.zeros(J.shape[1])
    dq[active] = da
    return dq


__all__ = ["newton_step"]
