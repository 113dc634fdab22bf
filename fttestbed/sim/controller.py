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
"""

from __future__ import annotations

import mujoco
import numpy as np

#: Natural frequency of the computed-torque error dynamics [rad/s] (Kp = wn^2, Kd = 2 wn).
NATURAL_FREQUENCY = 50.0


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


__all__ = ["ComputedTorqueController", "NATURAL_FREQUENCY"]
