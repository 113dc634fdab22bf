"""Joint-space computed-torque control: the torque law of dynamic-mode trials.

::

    tau = M(q) (qdd_d + Kp (q_d - q) + Kd (qd_d - qd)) + qfrc_bias - qfrc_passive

``M(q) v`` comes from ``mj_mulM``; the bias (Coriolis, centrifugal, gravity) and passive
(damping) forces are those ``mj_step1`` evaluated at the current state, before the control is
applied. ``Kp = wn^2``, ``Kd = 2 wn`` give critically damped error dynamics per joint with
natural frequency ``wn`` [rad/s] (:data:`NATURAL_FREQUENCY` = 50 rad/s, ``wn dt = 0.1`` at
the PA-10's 2 ms step, well inside the discrete-time stability range; an error decays like
``(1 + wn t) exp(-wn t)``, by ~1e-9 within the 0.5 s settle time). The largest tracking error
comes right after a lock, when the escape leaves in another direction than the arm was
moving: a velocity jump ``dv`` gives a peak error of about ``dv / (e wn)`` (7e-3 rad for
1 rad/s). Higher gains shrink it but ask for more torque at the lock (``2 wn dv`` rad/s^2);
with 50 rad/s the PA-10's motors did not saturate in any trial measured.

A locked joint gets zero gains and zero torque (its motor is off, the lock equality holds it),
so the law drives the remaining joints with the constrained (reduced) dynamics.

Tracking-error bound
--------------------
With the model the controller uses equal to the simulated one, the error ``e = q_d - q`` of
every driven joint obeys ``e'' + 2 wn e' + wn^2 e = -d`` where ``d`` collects what the law
cannot see. :func:`tracking_error_bound` adds up three terms per joint ``i`` [rad]:

1. **Discretization** (:func:`discretization_error_bound`). The integrator advances
   ``v += dt qacc; q += dt v``: with ``qacc = qdd_d`` exactly, ``q`` runs ahead of ``q_d`` by
   ``qdd_d dt^2 / 2`` per step, a velocity-like bias ``b = qdd_d dt / 2`` with
   ``|b| <= amax dt / 2``. It enters as ``d = 2 wn b + b'``; with the impulse response
   ``h(t) = t exp(-wn t)`` (``int h = 1/wn^2``, ``int |h'| = 2 max h = 2/(e wn)``) its effect is at
   most ``|b|max (2/wn + 2/(e wn))`` = ``(1 + 1/e) amax dt / wn``. The reference
   acceleration also jumps (by at most ``2 amax``) at the time scaling's grid points; a step
   whose sample misses a jump carries a velocity defect ``<= 2 amax dt``, whose response peaks
   at ``2 amax dt / (e wn)``. Sum: ``E_d = (1 + 3/e) amax_i dt / wn`` (1.7e-4 rad for the
   defaults: 2 rad/s^2, 2 ms, 50 rad/s; measured without a failure: <= 8.2e-5 rad).
2. **Lock transient** (:func:`lock_velocity_jump`). The lock brakes joint ``j`` from ``v_j``
   to 0 within a few steps; the constraint force acts on row ``j`` of ``M qacc = ...`` only, so
   the driven joints ``r`` pick up ``dqacc_r = -M_rr^-1 M_rj qacc_j``: a velocity jump
   ``M_rr^-1 M_rj v_j``. Were the brake monotone (one sign of ``qacc_j``), its response would be
   bounded by that of an impulse; the lock's time constant is only 2 steps, so the discrete
   brake overshoots (the joint's velocity briefly reverses) and the coupling's total variation
   is up to ``(1 + 2 k) |M_rr^-1 M_rj v_j|`` with the allowance :data:`BRAKE_OVERSHOOT` ``k``
   (a measured constant, not derived: without it the bound was exceeded by 0.3% in one of 60
   paper_b joint-2 locks).
3. **Escape start.** The escape reference starts at ``q_now`` (no position error) with the
   velocity of its time scaling, ``sdot0 q'(0)`` (the current velocity projected onto the
   escape tangent): the velocity error right after the lock is
   ``dv = qd_d(0+) - (v_r + M_rr^-1 M_rj v_j)``. The response of the error dynamics to an
   initial velocity error ``dv`` is ``dv t exp(-wn t)``, largest at ``t = 1/wn``:
   ``|dv_i| / (e wn)``.

So ``|e_i| <= E_d + (|dv_i| + 2 k |M_rr^-1 M_rj v_j|_i) / (e wn)`` on every driven joint; the locked joint's error is its
drift (the lock's, measured). Assumptions: no torque saturation (``saturated_steps == 0``) and
the mass matrix constant over the ~3-step brake. Through the Lipschitz radii ``R``
(``Robot.lipschitz``), no robot point leaves its reference position by more than
``sum_i R_i bound_i`` [m] (the tracking margin), so a path certified with a clearance margin
at least that large stays collision free when tracked.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

#: Natural frequency of the computed-torque error dynamics [rad/s] (Kp = wn^2, Kd = 2 wn).
NATURAL_FREQUENCY = 50.0
#: Allowance k for the lock brake's velocity overshoot (fraction of the braked velocity; module
#: docstring, term 2).
BRAKE_OVERSHOOT = 0.25


class ComputedTorqueController:
    """Computed-torque tracking of a desired joint trajectory (module docstring).

    Usage per step, after ``mj_step1``: ``controller.torque(model, data, ff[k], tau)`` with
    ``ff = controller.feedforward(Qd, Vd, Ad)`` computed once per trajectory segment.
    """

    def __init__(self, dof: int, natural_frequency: float = NATURAL_FREQUENCY):
        wn = float(natural_frequency)
        self.natural_frequency = wn
        """wn [rad/s]."""
        self.kp = np.full(dof, wn * wn)
        """(dof,) position gains [1/s^2] (0 on a locked joint)."""
        self.kd = np.full(dof, 2.0 * wn)
        """(dof,) velocity gains [1/s] (0 on a locked joint)."""
        self.mask = np.ones(dof)
        """(dof,) 1 for a driven joint, 0 for a locked one (its torque is 0)."""
        self._acc = np.empty(dof)
        self._tmp = np.empty(dof)

    def lock(self, joint0: int) -> None:
        """Stop driving joint ``joint0`` (0-based): zero gains and zero torque."""
        self.mask[joint0] = 0.0
        self.kp[joint0] = 0.0
        self.kd[joint0] = 0.0

    def feedforward(self, Qd: np.ndarray, Vd: np.ndarray, Ad: np.ndarray) -> np.ndarray:
        """(n, dof) ``qdd_d + Kp q_d + Kd qd_d`` [rad/s^2] of desired positions ``Qd`` [rad],
        velocities ``Vd`` [rad/s] and accelerations ``Ad`` [rad/s^2], each (n, dof)."""
        return Ad + self.kp * Qd + self.kd * Vd

    def torque(self, model: mujoco.MjModel, data: mujoco.MjData, ff: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Write the joint torques [N m] (dof,) for feedforward row ``ff`` into ``out``.

        Call after ``mj_step1`` (which evaluates ``qfrc_bias`` and ``qfrc_passive``).
        """
        acc, tmp = self._acc, self._tmp
        np.multiply(data.qpos, self.kp, out=acc)
        np.multiply(data.qvel, self.kd, out=tmp)
        acc += tmp
        np.subtract(ff, acc, out=acc)  # qdd_d + Kp (q_d - q) + Kd (qd_d - qd)
        mujoco.mj_mulM(model, data, out, acc)
        out += data.qfrc_bias
        out -= data.qfrc_passive
        out *= self.mask
        return out


def discretization_error_bound(amax: object, dt: float, natural_frequency: float) -> np.ndarray:
    """Per-joint bound [rad] on the tracking error from the time discretization (module
    docstring, term 1): ``(1 + 3/e) amax dt / wn`` for acceleration limits ``amax``
    [rad/s^2] (scalar or (dof,)), timestep ``dt`` [s] and natural frequency ``wn`` [rad/s]."""
    return (1.0 + 3.0 / math.e) * np.asarray(amax, dtype=float) * float(dt) / float(natural_frequency)


def lock_velocity_jump(M: np.ndarray, joint0: int, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Joint velocities [rad/s] (dof,) right after joint ``joint0`` (0-based) is braked from
    ``qvel`` (dof,) to rest, for the joint-space mass matrix ``M`` (dof, dof), and the jump
    (dof,) [rad/s] the brake gives the driven joints, ``M_rr^-1 M_rj v_j`` (module docstring,
    term 2; the locked joint's entries are 0)."""
    v = np.array(qvel, dtype=float)
    r = np.arange(len(v)) != joint0
    jump = np.zeros_like(v)
    jump[r] = np.linalg.solve(M[np.ix_(r, r)], M[r, joint0]) * v[joint0]
    v += jump
    v[joint0] = 0.0
    return v, jump


def tracking_error_bound(disc: np.ndarray, dv: np.ndarray | None, natural_frequency: float,
                         brake_jump: np.ndarray | None = None) -> np.ndarray:
    """(dof,) per-joint tracking-error bound [rad] (module docstring):
    ``disc + (|dv| + 2 BRAKE_OVERSHOOT |brake_jump|) / (e wn)`` for the discretization bound
    ``disc`` (dof,) [rad], the velocity error ``dv`` (dof,) [rad/s] right after a lock and the
    brake's velocity jump ``brake_jump`` (dof,) [rad/s] (both None without a failure)."""
    b = np.array(np.broadcast_to(disc, np.shape(disc)), dtype=float)
    if dv is not None:
        extra = 0.0 if brake_jump is None else 2.0 * BRAKE_OVERSHOOT * np.abs(brake_jump)
        b = b + (np.abs(dv) + extra) / (math.e * float(natural_frequency))
    return b


__all__ = [
    "ComputedTorqueController",
    "NATURAL_FREQUENCY",
    "BRAKE_OVERSHOOT",
    "discretization_error_bound",
    "lock_velocity_jump",
    "tracking_error_bound",
]
