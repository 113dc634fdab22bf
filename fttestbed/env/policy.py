"""PlanPolicy: the planner's answer as a dm_env policy (the reference controller of the env).

``PlanPolicy(plan)`` maps a ``dm_env.TimeStep`` of :func:`fttestbed.env.load`'s environment to
an action. Before a failure it tracks the time-parameterized nominal path
(:func:`fttestbed.sim.timing.nominal_trajectory`); at the first observation with a
``locked_joint`` it takes ``q_now``, ``qd_now`` from that observation and switches to the
recovery of ``ft.simulate``: ``plan.escape_path(joint, q_now)`` for a tolerant joint (the
on-surface escape), the damped-least-squares best-effort path for a critical one or when
the plan raises PlanningError (:func:`fttestbed.sim.recovery.recovery_path`), time-scaled from the current velocity projected onto the
escape's start (the locked joint's velocity removed). Each step's torque is the computed-torque
law of ``ft.simulate`` (same gains, same reference, zero gains and torque on the locked joint),
evaluated on the policy's own MjData of the robot model at the observed ``qpos``, ``qvel``.

With ``control_timestep`` equal to the physics timestep the policy acts every physics step,
exactly like ``ft.simulate``'s loop, and env + PlanPolicy reproduce ``ft.simulate``'s trial for
the same failure (same states to rounding). With a longer control timestep the torque is held
over the control interval (zero-order hold) and the lock is seen at the next control step,
so the escape starts from a later ``q_now`` and may take another route on the failure surface
(measured on paper_a, joint 1 locking at 0.3 of the nominal duration, 10 ms control step:
states up to 0.2 rad apart mid-escape, the goal still reached to 6e-7 m).

``action="position"`` returns the reference position q_d(t) instead (for the env's
position-target action), wrapped to [-pi, pi) on unlimited hinges.
"""

from __future__ import annotations

from typing import Any

import dm_env
import mujoco
import numpy as np

from ..errors import InputError
from ..kinematics.angles import wrap_to_pi
from ..sim.controller import NATURAL_FREQUENCY, ComputedTorqueController
from ..sim.outcome import Recovery
from ..sim.recovery import recovery_path
from ..sim.timing import DEFAULT_AMAX, DEFAULT_VMAX, Trajectory, nominal_trajectory, time_parameterize
from .task import ACTIONS

ERR_ACTION = "action: unknown {value!r}; valid: " + ", ".join(ACTIONS)
ERR_NOT_TIMESTEP = "time_step: expected a dm_env.TimeStep of a fttestbed.env environment, got {type}"


def recovery_trajectory(plan: Any, joint: int, q_now: np.ndarray, qd_now: np.ndarray,
                        vmax: object = DEFAULT_VMAX, amax: object = DEFAULT_AMAX,
                        escape_start: str = "velocity") -> tuple[Trajectory, Recovery]:
    """(time-parameterized recovery, kind) after joint ``joint`` (1-based) locked at ``q_now``
    (dof,) [rad] while moving at ``qd_now`` (dof,) [rad/s].

    The path is :func:`fttestbed.sim.recovery.recovery_path` (plan escape or best effort) and
    the time scaling that of ``ft.simulate``'s dynamic mode: from ``qd_now`` with the locked
    joint's component removed (``escape_start="velocity"``) or from rest (``"rest"``).
    """
    rec = recovery_path(plan, plan.robot, joint, np.array(q_now, dtype=float))
    v0 = None
    if escape_start == "velocity":
        v0 = np.array(qd_now, dtype=float)
        v0[joint - 1] = 0.0
    return time_parameterize(rec.path, vmax, amax, start_velocity=v0), rec.recovery


class PlanPolicy:
    """Follows ``plan`` and recovers from the observed lock like ``ft.simulate`` (module docstring).

    Call it with each ``TimeStep``: ``action = policy(time_step)``; a FIRST step resets it.
    """

    def __init__(self, plan: Any, *, action: str = "torque", natural_frequency: float = NATURAL_FREQUENCY,
                 vmax: object = DEFAULT_VMAX, amax: object = DEFAULT_AMAX, escape_start: str = "velocity"):
        if action not in ACTIONS:
            raise InputError(ERR_ACTION.format(value=action))
        self.plan = plan
        self.action = action
        self.robot = robot = plan.robot
        self.vmax, self.amax, self.escape_start = vmax, amax, escape_start
        self.nominal = nominal_trajectory(plan, vmax, amax)
        self.model = robot.model  # the robot's dynamics (the simulation model adds only static geoms)
        self.data = mujoco.MjData(self.model)
        self.dt = float(self.model.opt.timestep)
        self.dof = robot.dof
        m = self.model
        lim = np.where(m.actuator_ctrllimited[:, None].astype(bool), m.actuator_ctrlrange, [-np.inf, np.inf])
        self._ctrl_lo, self._ctrl_hi = lim[:, 0].copy(), lim[:, 1].copy()
        self._wn = float(natural_frequency)
        self.reset()

    def reset(self) -> None:
        """Forget the episode: back to the nominal path, no lock."""
        self.recovery: Trajectory | None = None
        """The recovery trajectory after the lock (None before)."""
        self.recovery_kind: Recovery | None = None
        """``Recovery.ESCAPE_PATH`` or ``Recovery.BEST_EFFORT_DLS`` after the lock."""
        self.locked_joint: int | None = None
        """1-based locked joint once observed."""
        self._lock_step = 0
        self._locked_value = 0.0
        self.controller = ComputedTorqueController(self.dof, self._wn)
        """The computed-torque law of ``ft.simulate`` (reset with the episode)."""

    def reference(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_d, qd_d, qdd_d) each (dof,) at physics step ``k`` of the episode."""
        if self.recovery is None:
            return self.nominal.sample(k * self.dt)
        j = self.locked_joint - 1
        q, v, a = self.recovery.sample((k - self._lock_step) * self.dt)
        q, v, a = np.array(q), np.array(v), np.array(a)
        q[j] = self._locked_value  # the controller's reference of the locked joint: where it locked
        v[j] = 0.0
        a[j] = 0.0
        return q, v, a

    def __call__(self, time_step: dm_env.TimeStep) -> np.ndarray:
        obs = getattr(time_step, "observation", None)
        if not hasattr(time_step, "first") or not hasattr(obs, "keys") or "locked_joint" not in obs:
            raise InputError(ERR_NOT_TIMESTEP.format(type=type(time_step).__name__))
        if time_step.first():
            self.reset()
        q = np.asarray(obs["qpos"], dtype=float)
        qd = np.asarray(obs["qvel"], dtype=float)
        k = int(round(float(obs["time"][0]) / self.dt))
        locked = np.asarray(obs["locked_joint"])
        if self.recovery is None and locked.any():
            j = int(np.argmax(locked))
            self.locked_joint = j + 1
            self._lock_step = k
            self._locked_value = float(q[j])
            self.recovery, self.recovery_kind = recovery_trajectory(
                self.plan, j + 1, q.copy(), qd.copy(), self.vmax, self.amax, self.escape_start)
            self.controller.lock(j)
        qr, vr, ar = self.reference(k)
        if self.action == "position":
            return wrap_to_pi(qr, self.robot.wraps)
        d = self.data
        d.qpos[:] = q
        d.qvel[:] = qd
        mujoco.mj_fwdPosition(self.model, d)
        mujoco.mj_fwdVelocity(self.model, d)
        ff = self.controller.feedforward(qr[None], vr[None], ar[None])[0]
        tau = self.controller.torque(self.model, d, ff, np.empty(self.dof))
        return np.clip(tau, self._ctrl_lo, self._ctrl_hi)


__all__ = ["PlanPolicy", "recovery_trajectory", "ERR_ACTION", "ERR_NOT_TIMESTEP"]
