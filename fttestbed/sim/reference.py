"""The reference after a lock: what the arm is commanded to do from the lock step on.

:func:`post_lock_reference` turns (plan, joint, ``q_now``, ``qd_now``, the model state at the
lock) into the desired ``q``/``qd``/``qdd`` rows of every step after the lock. It is the one
home of that rule: ``ft.simulate`` (both modes) and :class:`fttestbed.env.PlanPolicy` call it,
so the environment's reference controller reproduces ``ft.simulate`` step for step.

1. **Recovery path.** :func:`~.recovery.recovery_path`: the plan's on-surface escape for a
   tolerant joint, the damped-least-squares best effort otherwise.
2. **Time scaling.** :func:`~.timing.time_parameterize` of that polyline from the start
   velocity (``escape_start="velocity"``: the velocity the arm has at the start of the escape,
   the locked joint's component removed) or from rest (``"rest"``).
3. **Dynamic mode: the blend** (:mod:`.controller`, "Escape start (blend) and phase-2 bound").
   The reference restarts at the actual state, ``q_now`` and the predicted post-brake velocity
   ``v+`` (:func:`~.controller.lock_velocity_jump`, mass matrix at ``q_now``); the escape is
   time-scaled from ``v+`` and the velocity off its tangent, ``dv``, decays as
   ``q_d = q_esc + dv t (1 - t/tau)^3`` (:func:`~.controller.blend_profile`) with the blend
   acceleration chosen within the torque limits (:func:`~.controller.blend_accel`). The rows
   are fed discretely (:func:`~.controller.discrete_reference`), and the controller gets the
   locked joint switched off and the implicit-damping compensation
   (:meth:`~.controller.ComputedTorqueController.compensate_implicit_damping`).
   **Kinematic mode** (no model state): the time-scaled escape itself, one row per step up to
   and including its end.
4. **Locked joint.** Its reference is its value at the lock, with zero velocity and
   acceleration (its motor is off; the lock equality holds it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from .controller import ComputedTorqueController, blend_accel, blend_profile, discrete_reference, lock_velocity_jump
from .recovery import RecoveryPath, recovery_path
from .timing import DEFAULT_AMAX, DEFAULT_VMAX, Trajectory, steps_for, time_parameterize

if TYPE_CHECKING:
    from .simulator import Simulator

def mass_matrix(model: mujoco.MjModel, data: mujoco.MjData, q: np.ndarray) -> np.ndarray:
    """(dof, dof) joint-space mass matrix of ``model`` at ``q`` [rad] (``data``'s
    position-dependent fields are overwritten; the next ``mj_step1`` recomputes them)."""
    data.qpos[:] = q
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    mujoco.mj_makeM(model, data)
    M = np.empty((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    return M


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
    plan: Any,
    joint: int,
    q_now: np.ndarray,
    qd_now: np.ndarray,
    *,
    dt: float,
    settle_steps: int,
    sim: Simulator | None = None,
    controller: ComputedTorqueController | None = None,
    bias: np.ndarray | None = None,
    vmax: object = DEFAULT_VMAX,
    amax: object = DEFAULT_AMAX,
    escape_start: str = "velocity",
    derivatives: bool = True,
) -> PostLockReference:
    """The reference after joint ``joint`` (1-based) locked at ``q_now`` (dof,) [rad] while
    moving at ``qd_now`` (dof,) [rad/s] (module docstring).

    Args:
      plan: the plan (``robot``, ``tolerant_joints``, ``goal_pose``, ``escape_path``).
      dt: the step [s]; ``settle_steps``: rows held after the motion (dynamic mode).
      sim: the :class:`~.simulator.Simulator` whose model shapes the dynamic escape start
        (its data is used as scratch for the mass matrix), or None for kinematic mode.
      controller: dynamic mode: the trial's controller; the locked joint is switched off and
        the implicit damping compensated on it here.
      bias: dynamic mode: ``qfrc_bias - qfrc_passive`` (dof,) [N m] of the last step before the
        lock (the blend's torque check; zeros when the lock is at step 0).
      vmax, amax: limits of the time scaling [rad/s], [rad/s^2].
      escape_start: ``"velocity"`` or ``"rest"``.
      derivatives: kinematic mode: False leaves ``qd`` and ``qdd`` out (None), for callers that
        only read the positions.
    """
    j = joint - 1
    q_now = np.array(q_now, dtype=float)
    qd_now = np.array(qd_now, dtype=float)
    rec = recovery_path(plan, plan.robot, joint, q_now)
    if sim is None:  # kinematic: the arm follows the time-scaled escape exactly
        traj = _scale(rec, qd_now, j, vmax, amax, escape_start)
        Q, V, A = traj.sample_steps(dt, steps_for(traj.duration, dt) + 1, derivatives)
        Q[:, j] = q_now[j]  # physically locked
        if derivatives:
            V[:, j] = 0.0
            A[:, j] = 0.0
        return PostLockReference(Q, V, A, joint, float(q_now[j]), rec, traj, None, None, None, 0.0, 0.0)
    if controller is None or bias is None:
        raise TypeError("post_lock_reference: dynamic mode (sim given) needs controller and bias")
    controller.lock(j)
    controller.compensate_implicit_damping(sim.model)
    # the arm's velocity once the brake has acted (mass matrix at q_now)
    M = mass_matrix(sim.model, sim.data, q_now)
    v_after, _ = lock_velocity_jump(M, j, qd_now)
    dof = len(q_now)
    driven = np.arange(dof) != j
    coupling = np.zeros(dof)
    coupling[driven] = np.linalg.solve(M[np.ix_(driven, driven)], M[driven, j])
    traj = _scale(rec, v_after, j, vmax, amax, escape_start)
    # blend: the reference starts at the actual state and decays the velocity off the escape
    # tangent within tau_b with acceleration <= a_b
    _, v_esc, a_esc = traj.sample(0.0)
    dv = v_after - v_esc
    dv[j] = 0.0
    big = float(np.abs(dv).max())
    tau_b, a_b = 0.0, 0.0
    if big > 0.0:
        H = M + np.diag(controller.implicit_damping) if controller.implicit_damping is not None else M
        lim = np.minimum(-sim.ctrl_lo, sim.ctrl_hi)
        a_b = blend_accel(H @ a_esc + bias, H @ (dv / big), lim, driven)
        tau_b = 6.0 * big / a_b
    n2 = max(steps_for(traj.duration, dt), steps_for(tau_b, dt)) + int(settle_steps)
    Qd, _, _ = traj.sample_steps(dt, n2)
    if tau_b > 0.0:
        phi = blend_profile(np.arange(n2) * dt, tau_b)[0]
        Qd += phi[:, None] * dv
    Qd[:, j] = q_now[j]  # the controller's reference of the locked joint: where it locked
    Vd, Ad = discrete_reference(Qd, v_after, dt)
    Vd[:, j] = 0.0
    Ad[:, j] = 0.0
    Vd[0] = qd_now  # at the lock step the brake's jump is in Ad[0], not yet in qvel
    Vd[0, j] = 0.0
    return PostLockReference(Qd, Vd, Ad, joint, float(q_now[j]), rec, traj, v_after, coupling, M,
                             float(tau_b), float(a_b))


def _scale(rec: RecoveryPath, v: np.ndarray, j: int, vmax: object, amax: object, escape_start: str) -> Trajectory:
    v0 = None
    if escape_start == "velocity":
        v0 = v.copy()
        v0[j] = 0.0
    return time_parameterize(rec.path, vmax, amax, start_velocity=v0)


__all__ = ["post_lock_reference", "PostLockReference", "mass_matrix"]
