"""The failure-injection task: one locked-joint failure trial as a ``dm_control`` Task.

The physics is the scenario's simulation model of :mod:`fttestbed.sim` (the scene's robot,
obstacles at margin 0, ``geomdist`` sensors and one inactive lock equality per joint), run by
:class:`FailurePhysics`, a ``dm_control.mujoco.Physics`` whose ``step`` calls the task once per
physics step, so the lock and the inner control loop act at the model's timestep (2 ms for
the PA-10) whatever the control timestep.

Episode
-------
At reset the arm is at rest at ``plan.theta_s`` and the episode's failure is drawn (joint
first, then time, from the environment's seeded ``numpy.random.Generator``;
:func:`fttestbed.sim.failure.draw_failure`) or taken as given. At the first physics step at
or after the failure time (``steps_for(time, dt)`` steps, the step grid of ``ft.simulate``)
the joint is locked exactly as ``ft.simulate`` locks it: its equality gets ``eq_data[i, 0] =
q_i - qpos0_i`` and is activated, and its motor is switched off (ctrl 0): the locked joint's
action is ignored from then on.

Observation (``OrderedDict``, every entry float64, ``specs.Array``)
    ``qpos`` (dof,) [rad], ``qvel`` (dof,) [rad/s]; ``goal_position_error`` (3,) [m] = goal
    position - tool position (world frame; components outside the task are 0, e.g. z for a
    planar ``xy`` task); ``goal_orientation_error`` (3,) [rad] = world-frame rotation vector
    from the tool to the goal orientation (0 for tasks without orientation); ``clearance``
    (1,) [m] = smallest ``geomdist`` reading of the moving robot geoms to the obstacles
    (negative when penetrating, at most ``CLEARANCE_CAP`` = 1 m; the fixed base is not
    observed); ``locked_joint`` (dof,) one-hot of the locked joint (all 0 before the
    failure); ``time`` (1,) [s] since the start of the motion.

Action (``specs.BoundedArray`` (dof,) float64)
    ``"torque"``: joint torques [N m] within the motors' ``ctrlrange`` (MuJoCo clamps beyond).
    ``"position"``: joint position targets [rad] within the joint ranges (``jnt_range`` of a
    limited joint, [-pi, pi] for an unlimited hinge, whose error is wrapped the short way
    round). The inner loop, every physics step, is the computed-torque law of ``ft.simulate``
    with the target as reference and zero reference velocity and acceleration::

        tau = M(q) (Kp (q_target - q) - Kd qd) + qfrc_bias - qfrc_passive,  Kp = wn^2, Kd = 2 wn

    (wn = 50 rad/s): critically damped convergence to the target, gravity compensated.

Reward (one control step of length ``dt_c`` [s])
    ``r = -dt_c * min(1, |e_p| / POSITION_SCALE_M + |e_o| / ORIENTATION_SCALE_RAD)`` with the
    pose errors after the step, so a return lies in [-time_limit, 0] and is minus the time
    integral of the (capped, normalized) pose error. A step with an obstacle contact (a robot
    geom penetrating an obstacle, dist < 0, at any physics step of it; the contact test of
    ``ft.simulate``) instead gets ``r = -time_limit``: no contact is ever worth it.

Termination
    On obstacle contact (discount 0) or once the goal has been held (``|e_p| <= POSITION_TOL_M``
    and ``|e_o| <= ORIENTATION_TOL_RAD`` at every control step) for ``SETTLE_TIME_S`` = 0.5 s
    (discount 0: the trial is over and succeeded). The environment truncates at the time limit
    (discount 1).
"""

from __future__ import annotations

import collections
from typing import Any

import mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.rl import control
from dm_env import specs

from ..collision.scene import CLEARANCE_CAP
from ..errors import InputError
from ..kinematics.angles import wrap_delta
from ..kinematics.task import pose_error
from ..sim.timing import steps_for

from ..sim.controller import NATURAL_FREQUENCY, ComputedTorqueController
from ..sim.simulate import ORIENTATION_TOL_RAD, POSITION_TOL_M, SETTLE_TIME_S
from ..sim.simulator import Simulator

#: Action kinds.
ACTIONS = ("torque", "position")
#: Observation keys, in order.
OBSERVATION_KEYS = ("qpos", "qvel", "goal_position_error", "goal_orientation_error", "clearance",
                    "locked_joint", "time")
#: Position error that costs the full reward rate [m].
POSITION_SCALE_M = 0.1
#: Orientation error that costs the full reward rate [rad].
ORIENTATION_SCALE_RAD = 1.0
#: Episode ends: the goal was held for the settle time, or an obstacle was hit.
GOAL_HELD = "goal_held"
CONTACT = "contact"

ERR_ACTION_SHAPE = "action: expected shape ({dof},) of finite numbers, got {shape}"
ERR_ACTION_FINITE = "action: must be finite (found NaN or inf)"


class FailurePhysics(dm_mujoco.Physics):
    """``dm_control`` Physics that calls its task before and after every physics step.

    ``step(n)`` runs ``n`` times: task hook, ``mj_step2``, ``mj_step1``, task hook. This is the
    ``legacy_step`` order of ``dm_control`` (``mj_step1`` already evaluated for the current
    state) and the order of ``ft.simulate``'s loop, so position- and velocity-dependent fields
    (``qfrc_bias``, sensors, contacts) are always those of the current state.
    """

    _hooks: Any = None

    def step(self, nstep: int = 1) -> None:
        m, d = self.model.ptr, self.data.ptr
        hooks = self._hooks
        with self.check_invalid_state():
            for _ in range(nstep):
                if hooks is not None:
                    hooks.before_substep(self)
                mujoco.mj_step2(m, d)
                mujoco.mj_step1(m, d)
                if hooks is not None:
                    hooks.after_substep(self)


class FailureTask(control.Task):
    """One locked-joint failure trial of a plan's scenario (module docstring).

    Built by :func:`fttestbed.env.load`; ``failures`` is a callable drawing the episode's
    :class:`~fttestbed.sim.simulate.LockedJointFailure` (or None) at each reset.
    """

    def __init__(self, plan: Any, sim: Simulator, failures: Any, action: str, control_timestep: float,
                 time_limit: float, natural_frequency: float = NATURAL_FREQUENCY):
        self.plan = plan
        self.robot = plan.robot
        self.sim = sim
        self._failures = failures
        self.action = action
        self.control_timestep = float(control_timestep)
        self.time_limit = float(time_limit)
        m = sim.model
        self.dof = dof = self.robot.dof
        self.dt = float(m.opt.timestep)
        self.theta_s = np.array(plan.theta_s, dtype=float)
        self.goal = plan.goal_pose
        self.site_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tool")
        self.settle_steps = steps_for(SETTLE_TIME_S, self.dt)
        self.wraps = np.array([m.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE and not m.jnt_limited[i]
                               for i in range(dof)])
        self._wn = float(natural_frequency)
        if action == "torque":
            lo, hi = sim.ctrl_lo, sim.ctrl_hi
        else:
            limited = m.jnt_limited.astype(bool)
            lo = np.where(limited, m.jnt_range[:, 0], np.where(self.wraps, -np.pi, -mujoco.mjMAXVAL))
            hi = np.where(limited, m.jnt_range[:, 1], np.where(self.wraps, np.pi, mujoco.mjMAXVAL))
        lo = np.where(np.isfinite(lo), lo, -mujoco.mjMAXVAL)
        hi = np.where(np.isfinite(hi), hi, mujoco.mjMAXVAL)
        self._action_spec = specs.BoundedArray((dof,), np.float64, lo.astype(float), hi.astype(float),
                                               name=action)
        self._obs_spec = collections.OrderedDict(
            (k, specs.Array((n,), np.float64, name=k))
            for k, n in zip(OBSERVATION_KEYS, (dof, dof, 3, 3, 1, dof, 1))
        )
        self._tau = np.zeros(dof)
        self._zero = np.zeros((1, dof))
        self._reset_state()

    # ------------------------------------------------------------------ episode state
    def _reset_state(self) -> None:
        self.failure = None
        """This episode's LockedJointFailure (1-based joint, requested time [s]) or None."""
        self.lock_step: int | None = None
        """Physics step at which the failure locks the joint (None: no failure)."""
        self.locked_joint0: int | None = None
        """0-based locked joint once the lock happened, else None."""
        self.locked_value_rad = float("nan")
        """Where the joint was locked [rad] (NaN before the lock)."""
        self.contact_steps = 0
        """Physics steps (of the episode so far) with a robot-obstacle penetration."""
        self.min_clearance_m = float("inf")
        """Smallest clearance observed at any physics step of the episode so far [m]."""
        self.termination: str | None = None
        """GOAL_HELD or CONTACT once the episode has terminated, else None."""
        self.steps = 0
        """Physics steps simulated in this episode."""
        self._held_steps = 0
        self._contact_now = False
        self._action = np.zeros(self.dof)
        self._mask = np.ones(self.dof)
        self.controller = ComputedTorqueController(self.dof, self._wn)
        """The inner loop of position actions (the controller of ``ft.simulate``)."""

    def initialize_episode(self, physics: FailurePhysics) -> None:
        physics._hooks = self
        self._reset_state()
        self.sim_reset(physics)
        physics.data.qpos[:] = self.theta_s
        physics.data.qvel[:] = 0.0
        self.failure = self._failures()
        if self.failure is not None:
            self.lock_step = steps_for(self.failure.time, self.dt)
            if self.lock_step == 0:
                self._lock(physics)  # after_reset's mj_forward then sees the active equality

    def sim_reset(self, physics: FailurePhysics) -> None:
        """``Simulator.reset``: every lock released, ``mj_resetData`` (the physics wraps its data)."""
        self.sim.reset()

    def _lock(self, physics: FailurePhysics) -> None:
        """Lock the failure's joint where it is now (``Simulator.lock``) and switch its motor off."""
        j = self.failure.joint - 1
        q = float(physics.data.ptr.qpos[j])
        self.sim.lock(j, q)
        self.locked_joint0 = j
        self.locked_value_rad = q
        self._mask[j] = 0.0
        self.controller.lock(j)

    # ------------------------------------------------------------------ stepping
    def before_step(self, action: Any, physics: FailurePhysics) -> None:
        a = np.asarray(action, dtype=float)
        if a.shape != (self.dof,):
            raise InputError(ERR_ACTION_SHAPE.format(dof=self.dof, shape=a.shape))
        if not np.all(np.isfinite(a)):
            raise InputError(ERR_ACTION_FINITE)
        np.copyto(self._action, a)
        self._contact_now = False

    def before_substep(self, physics: FailurePhysics) -> None:
        """Motor commands of one physics step (called by FailurePhysics.step)."""
        d = physics.data.ptr
        if self.action == "torque":
            np.multiply(self._action, self._mask, out=self._tau)
        else:
            # computed-torque inner loop toward the target (wrapped error on unlimited hinges)
            target = self._action
            if self.wraps.any():
                target = d.qpos + wrap_delta(target - d.qpos, self.wraps)
            ff = self.controller.feedforward(target[None], self._zero, self._zero)[0]
            self.controller.torque(physics.model.ptr, d, ff, self._tau)
        d.ctrl[:] = self._tau

    def after_substep(self, physics: FailurePhysics) -> None:
        """Contacts, clearance and the lock after one physics step."""
        self.steps += 1
        d = physics.data.ptr
        if self.lock_step is not None and self.locked_joint0 is None and self.steps >= self.lock_step:
            self._lock(physics)
            mujoco.mj_step1(physics.model.ptr, d)  # the constraint acts on the very next step
        if d.ncon:
            con = d.contact
            g = con.geom
            om = self.sim.obstacle_mask
            if np.any((om[g[:, 0]] | om[g[:, 1]]) & (con.dist < 0)):
                self.contact_steps += 1
                self._contact_now = True
        if d.sensordata.size:
            self.min_clearance_m = min(self.min_clearance_m, float(d.sensordata.min()))

    def after_step(self, physics: FailurePhysics) -> None:
        ep, eo = self.pose_errors(physics)
        if ep <= POSITION_TOL_M and eo <= ORIENTATION_TOL_RAD:
            self._held_steps += int(round(self.control_timestep / self.dt))
        else:
            self._held_steps = 0

    # ------------------------------------------------------------------ readings
    def goal_errors(self, physics: FailurePhysics) -> tuple[np.ndarray, np.ndarray]:
        """(position error (3,) [m], orientation error (3,) [rad] rotation vector) of the tool."""
        d = physics.data.ptr
        return pose_error(self.robot.task, self.goal.position, self.goal.rotation, d.site_xpos[self.site_id],
                          d.site_xmat[self.site_id].reshape(3, 3))

    def pose_errors(self, physics: FailurePhysics) -> tuple[float, float]:
        """(position error [m], orientation error [rad]) of the tool w.r.t. the goal."""
        ep, eo = self.goal_errors(physics)
        return float(np.linalg.norm(ep)), float(np.linalg.norm(eo))

    def reached(self, physics: FailurePhysics) -> bool:
        """The pose errors are within ``ft.simulate``'s tolerances (POSITION_TOL_M, ORIENTATION_TOL_RAD)."""
        ep, eo = self.pose_errors(physics)
        return ep <= POSITION_TOL_M and eo <= ORIENTATION_TOL_RAD

    # ------------------------------------------------------------------ dm_control API
    def action_spec(self, physics: FailurePhysics) -> specs.BoundedArray:
        return self._action_spec

    def observation_spec(self, physics: FailurePhysics) -> collections.OrderedDict:
        return self._obs_spec

    def get_observation(self, physics: FailurePhysics) -> collections.OrderedDict:
        d = physics.data.ptr
        ep, eo = self.goal_errors(physics)
        locked = np.zeros(self.dof)
        if self.locked_joint0 is not None:
            locked[self.locked_joint0] = 1.0
        clear = float(d.sensordata.min()) if d.sensordata.size else CLEARANCE_CAP
        return collections.OrderedDict((
            ("qpos", d.qpos.copy()),
            ("qvel", d.qvel.copy()),
            ("goal_position_error", ep),
            ("goal_orientation_error", eo),
            ("clearance", np.array([min(clear, CLEARANCE_CAP)])),
            ("locked_joint", locked),
            ("time", np.array([float(d.time)])),
        ))

    def get_reward(self, physics: FailurePhysics) -> float:
        if self._contact_now:
            return -self.time_limit
        ep, eo = self.pose_errors(physics)
        return -self.control_timestep * min(1.0, ep / POSITION_SCALE_M + eo / ORIENTATION_SCALE_RAD)

    def get_termination(self, physics: FailurePhysics) -> float | None:
        if self._contact_now:
            self.termination = CONTACT
            return 0.0
        if self._held_steps >= self.settle_steps:
            self.termination = GOAL_HELD
            return 0.0
        return None


__all__ = [
    "FailurePhysics",
    "FailureTask",
    "ACTIONS",
    "OBSERVATION_KEYS",
    "POSITION_SCALE_M",
    "ORIENTATION_SCALE_RAD",
    "GOAL_HELD",
    "CONTACT",
    "ERR_ACTION_SHAPE",
    "ERR_ACTION_FINITE",
]
