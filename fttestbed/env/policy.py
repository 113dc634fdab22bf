"""PlanPolicy: the planner's answer as a dm_env policy (the reference controller of the env).

``PlanPolicy(plan)`` maps a ``dm_env.TimeStep`` of :func:`fttestbed.env.load`'s environment to
an action. Before a failure it tracks the time-parameterized nominal path; at the first
observation with a ``locked_joint`` it drives the other joints along the reference of
``ft.simulate`` after a failure (:func:`fttestbed.sim.reference.post_lock_reference`, the one
home of that rule), restarted at the observed state. Its controller is ``ft.simulate``'s
(:func:`fttestbed.sim.controller.make_controller`), computing with its own model of the arm
at the observed ``qpos``, ``qvel``; the policy's Simulator of ``plan.scene`` is never stepped.

With ``control_timestep`` equal to the physics timestep the policy acts every physics step,
like ``ft.simulate``'s loop, and env + PlanPolicy reproduce ``ft.simulate``'s trial bit for bit
(the blend's torque check uses the bias forces of the previous observation, as ``ft.simulate``
uses those of the step before the lock). With a longer control timestep the torque is held
over the control interval and the lock is seen at the next control step, so the escape may
take another route on the failure surface (paper_a, joint 1 locking at 0.3 of the nominal
duration, 10 ms control step: states up to 0.2 rad apart mid-escape, the goal still reached
to 6e-7 m). ``action="position"`` returns the reference position q_d(t) instead, wrapped to
[-pi, pi) on unlimited hinges.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import dm_env
import mujoco
import numpy as np

from ..errors import InputError
from ..kinematics.angles import wrap_to_pi
from ..sim.controller import NATURAL_FREQUENCY, make_controller
from ..sim.failure import FixedJoint
from ..sim.outcome import Recovery
from ..sim.reference import PostLockReference, ReferenceContext, post_lock_reference
from ..sim.trial import SETTLE_TIME_S
from ..sim.simulator import Simulator
from ..sim.timing import DEFAULT_AMAX, DEFAULT_VMAX, nominal_trajectory, steps_for
from .task import ACTIONS

ERR_ACTION = "action: unknown {value!r}; valid: " + ", ".join(ACTIONS)
ERR_NOT_TIMESTEP = "time_step: expected a dm_env.TimeStep of a fttestbed.env environment, got {type}"


class PlanPolicy:
    """Follows ``plan`` and recovers from the observed lock like ``ft.simulate`` (module docstring).

    Call it with each ``TimeStep``: ``action = policy(time_step)``; a FIRST step resets it.
    """

    def __init__(self, plan: Any, *, action: str = "torque", natural_frequency: float = NATURAL_FREQUENCY,
                 vmax: object = DEFAULT_VMAX, amax: object = DEFAULT_AMAX, escape_start: str = "velocity",
                 settle_time: float = SETTLE_TIME_S):
        if action not in ACTIONS:
            raise InputError(ERR_ACTION.format(value=action))
        self.plan = plan
        self.action = action
        self.robot = robot = plan.robot
        self.vmax, self.amax, self.escape_start = vmax, amax, escape_start
        self.nominal = nominal_trajectory(plan, vmax, amax)
        # the simulation model ft.simulate runs (its dynamics: motorized arms get their motors'
        # armature); its MjData is the policy's scratch
        self.sim = Simulator(plan.scene, sensors=False)
        """The policy's own Simulator of ``plan.scene`` (never stepped)."""
        self.model = self.sim.model
        self.data = self.sim.data
        self.dt = float(self.model.opt.timestep)
        self.dof = robot.dof
        self.settle_steps = steps_for(float(settle_time), self.dt)
        self._ctrl_lo, self._ctrl_hi = self.sim.ctrl_lo, self.sim.ctrl_hi
        self._wn = float(natural_frequency)
        self._ctx = ReferenceContext(plan, self.dt, self.settle_steps, vmax, amax, escape_start)
        self.reset()

    def reset(self) -> None:
        """Forget the episode: back to the nominal path, no lock."""
        self.post_lock: PostLockReference | None = None
        """The reference after the lock (None before)."""
        self.locked_joint: int | None = None
        """1-based locked joint once observed."""
        self._lock_step = 0
        self._bias = np.zeros(self.dof)  # qfrc_bias - qfrc_passive of the previous observation
        self.controller = make_controller(self.model, self._wn)
        """The computed-torque law of ``ft.simulate`` (reset with the episode)."""

    @property
    def recovery_kind(self) -> Recovery | None:
        """``Recovery.ESCAPE_PATH`` or ``Recovery.BEST_EFFORT_DLS`` after the lock (None before)."""
        return None if self.post_lock is None else self.post_lock.recovery.recovery

    def reference(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_d, qd_d, qdd_d) each (dof,) at physics step ``k`` of the episode."""
        if self.post_lock is None:
            return self.nominal.sample(k * self.dt)
        return self.post_lock.row(k - self._lock_step)

    def __call__(self, time_step: dm_env.TimeStep) -> np.ndarray:
        obs = getattr(time_step, "observation", None)
        if not hasattr(time_step, "first") or not isinstance(obs, Mapping) or "locked_joint" not in obs:
            raise InputError(ERR_NOT_TIMESTEP.format(type=type(time_step).__name__))
        if time_step.first():
            self.reset()
        q = np.asarray(obs["qpos"], dtype=float)
        qd = np.asarray(obs["qvel"], dtype=float)
        k = int(round(float(obs["time"][0]) / self.dt))
        locked = np.asarray(obs["locked_joint"])
        if self.post_lock is None and locked.any():
            j = int(np.argmax(locked))
            self.locked_joint = j + 1
            self._lock_step = k
            self.controller.drive(locked == 0)  # the observed failure's undriven joint
            self.controller.start_recovery()
            self.post_lock = post_lock_reference(self._ctx, FixedJoint(j, float(q[j])), q, qd,
                                                 controller=self.controller, bias=self._bias)
        qr, vr, ar = self.reference(k)
        d = self.data
        d.qpos[:] = q
        d.qvel[:] = qd
        mujoco.mj_fwdPosition(self.model, d)
        mujoco.mj_fwdVelocity(self.model, d)
        np.subtract(d.qfrc_bias, d.qfrc_passive, out=self._bias)
        if self.action == "position":
            return wrap_to_pi(qr, self.robot.wraps)
        ff = self.controller.feedforward(qr[None], vr[None], ar[None])[0]
        tau = self.controller.torque(d, ff, np.empty(self.dof))
        return np.clip(tau, self._ctrl_lo, self._ctrl_hi)


__all__ = ["PlanPolicy", "ERR_ACTION", "ERR_NOT_TIMESTEP"]
