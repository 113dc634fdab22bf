"""The reference after a failure: what the arm is commanded to do from the detection step on.

:func:`post_lock_reference` turns (a :class:`ReferenceContext`, the failure's fixed joint, the
state at the detection, in dynamic mode the controller) into the desired ``q``/``qd``/``qdd``
rows of every step after it. It only computes: locking the plant and reconfiguring the
controller are the failure's and the caller's (:mod:`.failure`). It is the one home of that
rule: ``ft.simulate`` (both modes) and :class:`fttestbed.env.PlanPolicy` call it, so the
environment's reference controller reproduces ``ft.simulate`` step for step.

1. **Recovery path** (:func:`~.recovery.recovery_path`): the plan's on-surface escape for a
   tolerant joint, the damped-least-squares best effort otherwise.
2. **Time scaling** (:func:`~.timing.time_parameterize`) from the arm's velocity along the
   escape tangent (the fixed joint's component removed) or from rest.
3. **Dynamic mode: the blend.** The reference restarts at the actual state with the predicted
   post-brake velocity (the controller model's mass matrix at ``q_now``) and decays the
   velocity off the escape tangent within the controller's torque check; the rows are fed
   discretely (derivation: ``docs/controller_bound.md``). **Kinematic mode**: the time-scaled
   escape itself, one row per step up to and including its end.
4. **Fixed joint.** Its reference is its fixed value, with zero velocity and acceleration.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .controller import Controller, blend_profile, discrete_reference, lock_velocity_jump
from .failure import FixedJoint
from .recovery import RecoveryPath, recovery_path
from .timing import DEFAULT_AMAX, DEFAULT_VMAX, Trajectory, steps_for, time_parameterize

@dataclass(frozen=True)
class ReferenceContext:
    """What the reference after a failure needs from the plan and the trial."""

    plan: Any
    """The plan (``robot``, ``tolerant_joints``, ``goal_pose``, ``escape_path``)."""
    dt: float
    """The step [s]."""
    settle_steps: int
    """Rows held after the motion (dynamic mode)."""
    vmax: object = DEFAULT_VMAX
    """Speed limit of the time scaling [rad/s] (scalar or (dof,))."""
    amax: object = DEFAULT_AMAX
    """Acceleration limit of the time scaling [rad/s^2] (scalar or (dof,))."""
    escape_start: str = "velocity"
    """``"velocity"`` (from the arm's velocity along the escape tangent) or ``"rest"``."""


@dataclass(frozen=True, eq=False)
class PostLockReference:
    """The desired motion from the lock step on (module docstring). Row 0 is the lock step."""

    q: np.ndarray
    """(n, dof) desired positions [rad]; the locked joint at its locked value."""
    qd: np.ndarray | None
    """(n, dof) desired velocities fed to the controller [rad/s] (dynamic mode: row 0 is the
    measured velocity, the brake's jump being in ``qdd[0]``); 0 on the locked joint."""
    qdd: np.ndarray | None
    """(n, dof) desired accelerations [rad/s^2]; 0 on the locked joint (``qd``, ``qdd``: None
    when made with ``derivatives=False``)."""
    joint: int
    """Locked joint (1-based)."""
    locked_value_rad: float
    """The locked joint's value at the lock [rad]."""
    recovery: RecoveryPath
    """The recovery polyline and how it was obtained."""
    trajectory: Trajectory
    """Its time scaling (before the blend)."""
    velocity_after: np.ndarray | None
    """(dof,) predicted post-brake velocity ``v+`` [rad/s] (dynamic mode; None in kinematic)."""
    coupling: np.ndarray | None
    """(dof,) ``M_rr^-1 M_rj`` of the brake [-] (0 on the locked joint; None in kinematic)."""
    mass: np.ndarray | None
    """(dof, dof) mass matrix at ``q_now`` [kg m^2] (None in kinematic mode)."""
    blend_duration_s: float
    """Blend time tau [s] (0: no blend)."""
    blend_accel_rad_s2: float
    """Blend acceleration a_b [rad/s^2] (0: no blend)."""

    def __len__(self) -> int:
        return len(self.q)

    def row(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_d, qd_d, qdd_d) each (dof,) at step ``k`` >= 0 after the lock; past the last row
        the last position is held at rest."""
        if self.qd is None or self.qdd is None:
            raise TypeError("PostLockReference.row: made with derivatives=False (positions only)")
        if k < len(self.q):
            return self.q[k].copy(), self.qd[k].copy(), self.qdd[k].copy()
        z = np.zeros(self.q.shape[1])
        return self.q[-1].copy(), z, z.copy()

    def failure_fields(self) -> dict[str, Any]:
        """The :class:`~.outcome.FailureRecord` fields this reference determines (the blend
        fields in dynamic mode only)."""
        rec, traj = self.recovery, self.trajectory
        out = {
            "recovery": rec.recovery,
            "note": rec.note,
            "escape_start_gap_rad": rec.start_gap_rad,
            "escape_joint_motion_rad": rec.joint_motion_rad,
            "escape_duration_s": float(traj.duration),
            "escape_points": int(len(rec.path)),
            "escape_start_speed": float(traj.start_speed),
        }
        if self.mass is not None:
            out["blend_duration_s"] = float(self.blend_duration_s)
            out["blend_accel_rad_s2"] = float(self.blend_accel_rad_s2)
        out["locked_value_rad"] = float(self.locked_value_rad)
        return out


def post_lock_reference(
    ctx: ReferenceContext,
    fixed: FixedJoint,
    q_now: np.ndarray,
    qd_now: np.ndarray,
    *,
    controller: Controller | None = None,
    bias: np.ndarray | None = None,
    derivatives: bool = True,
) -> PostLockReference:
    """The reference after the failure holds ``fixed`` (the failure's
    :meth:`~.failure.Failure.fixed_joint`) at the state ``q_now`` (dof,) [rad], ``qd_now``
    (dof,) [rad/s] (module docstring). It only computes: the plant and the controller are
    configured by the caller (:meth:`~.failure.Failure.apply`, ``Controller.drive``,
    ``Controller.start_recovery``), before this call.

    Args:
      ctx: the plan, step, settle rows, limits and escape start.
      controller: dynamic mode: the trial's controller, already in recovery; its model gives
        the mass matrix at ``q_now`` and its torque check the blend. None: kinematic mode.
      bias: dynamic mode: ``qfrc_bias - qfrc_passive`` (dof,) [N m] of the last step before the
        failure's detection (the blend's torque check; zeros at step 0).
      derivatives: kinematic mode: False leaves ``qd`` and ``qdd`` out (None), for callers that
        only read the positions.
    """
    j, value = fixed.joint0, fixed.value
    plan, dt = ctx.plan, ctx.dt
    q_now = np.array(q_now, dtype=float)
    qd_now = np.array(qd_now, dtype=float)
    rec = recovery_path(plan, plan.robot, j + 1, q_now)
    if controller is None:  # kinematic: the arm follows the time-scaled escape exactly
        traj = _scale(rec, qd_now, j, ctx)
        Q, V, A = traj.sample_steps(dt, steps_for(traj.duration, dt) + 1, derivatives)
        Q[:, j] = value  # physically fixed
        if derivatives:
            V[:, j] = 0.0
            A[:, j] = 0.0
        return PostLockReference(Q, V, A, j + 1, value, rec, traj, None, None, None, 0.0, 0.0)
    if bias is None:
        raise TypeError("post_lock_reference: dynamic mode (a controller given) needs bias")
    # the arm's velocity once the brake has acted (the controller's mass matrix at q_now)
    M = controller.arm.mass_matrix(q_now)
    v_after, _ = lock_velocity_jump(M, j, qd_now)
    dof = len(q_now)
    driven = np.arange(dof) != j
    coupling = np.zeros(dof)
    coupling[driven] = np.linalg.solve(M[np.ix_(driven, driven)], M[driven, j])
    traj = _scale(rec, v_after, j, ctx)
    # blend: the reference starts at the actual state and decays the velocity off the escape
    # tangent within tau_b with acceleration <= a_b
    _, v_esc, a_esc = traj.sample(0.0)
    dv = v_after - v_esc
    dv[j] = 0.0
    big = float(np.abs(dv).max())
    tau_b, a_b = 0.0, 0.0
    if big > 0.0:
        a_b = controller.blend_accel(M, a_esc, bias, dv / big, driven)
        tau_b = 6.0 * big / a_b
    n2 = max(steps_for(traj.duration, dt), steps_for(tau_b, dt)) + int(ctx.settle_steps)
    Qd, _, _ = traj.sample_steps(dt, n2)
    if tau_b > 0.0:
        phi = blend_profile(np.arange(n2) * dt, tau_b)[0]
        Qd += phi[:, None] * dv
    Qd[:, j] = value  # the controller's reference of the fixed joint
    Vd, Ad = discrete_reference(Qd, v_after, dt)
    Vd[:, j] = 0.0
    Ad[:, j] = 0.0
    Vd[0] = qd_now  # at the lock step the brake's jump is in Ad[0], not yet in qvel
    Vd[0, j] = 0.0
    return PostLockReference(Qd, Vd, Ad, j + 1, value, rec, traj, v_after, coupling, M,
                             float(tau_b), float(a_b))


def _scale(rec: RecoveryPath, v: np.ndarray, j: int, ctx: ReferenceContext) -> Trajectory:
    v0 = None
    if ctx.escape_start == "velocity":
        v0 = v.copy()
        v0[j] = 0.0
    return time_parameterize(rec.path, ctx.vmax, ctx.amax, start_velocity=v0)


__all__ = ["post_lock_reference", "PostLockReference", "ReferenceContext"]
