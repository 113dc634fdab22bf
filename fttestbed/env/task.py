"""The failure-injection task: one failure trial of a plan as a ``dm_control`` Task.

The physics is the scenario's simulation model of :mod:`fttestbed.sim` (a
:class:`~fttestbed.sim.simulator.Simulator`: the scene's robot, obstacles at margin 0,
``geomdist`` sensors, one inactive lock equality per joint), run by :class:`FailurePhysics`,
whose ``step`` calls the task once per physics step, so the failure and the inner control loop
act at the model's timestep whatever the control timestep.

At reset the arm rests at ``plan.theta_s`` and the episode's failure is drawn
(:func:`fttestbed.sim.failure.draw_failure`, the environment's seeded Generator) or taken as
given. It is injected exactly as ``ft.simulate`` injects it: at each of its event steps
:meth:`~fttestbed.sim.failure.Failure.apply` acts on the Simulator (a lock: the joint's lock
equality at its actual value); from the detection on, the joints the failure leaves undriven
ignore their action. Observations (``OBSERVATION_KEYS``: joint state, the robot's tool-site
pose error to the goal, clearance, the one-hot failed joint, time), the ``torque`` or
``position`` action (the computed-torque inner loop of ``ft.simulate`` toward the target),
the reward (minus the capped pose error per second, ``-time_limit`` on a contact) and the
termination (contact, or the goal held for ``SETTLE_TIME_S``) read the tool site of
``[robot] tool_site``; :class:`FailureTask` gives the details.
"""

from __future__ import annotations

import collections
from collections.abc import Callable
from typing import Any

import mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.rl import control
from dm_env import specs

from ..collision.scene import CLEARANCE_CAP
from ..errors import InputError, SimulationError
from ..kinematics.angles import wrap_delta
from ..kinematics.task import pose_error
from ..kinematics.pose import Pose
from ..sim.timing import steps_for
from ..sim.controller import NATURAL_FREQUENCY, make_controller
from ..sim.failure import Failure
from ..sim.trial import ORIENTATION_TOL_RAD, POSITION_TOL_M, SETTLE_TIME_S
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
    """One failure trial of a plan's scenario (module docstring).

    Built by :func:`fttestbed.env.load`; ``failures`` is a callable drawing the episode's
    :class:`~fttestbed.sim.failure.Failure` (or None) at each reset.

    Observation (``OrderedDict``, every entry float64, ``specs.Array``)
        ``qpos`` (dof,) [rad], ``qvel`` (dof,) [rad/s]; ``goal_position_error`` (3,) [m] = goal
        position - position of the robot's ``tool_site`` (world frame; components outside the
        task are 0, e.g. z for a planar ``xy`` task); ``goal_orientation_error`` (3,) [rad] =
        world-frame rotation vector from the tool to the goal orientation (0 for tasks without
        orientation); ``clearance``
        (1,) [m] = smallest ``geomdist`` reading of the moving robot geoms to the obstacles
        (negative when penetrating, at most ``CLEARANCE_CAP`` = 1 m; the fixed base is not
        observed); ``locked_joint`` (dof,) one-hot of the failed joint (all 0 before the
        failure's detection); ``time`` (1,) [s] since the start of the motion.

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

    def __init__(self, plan: Any, sim: Simulator, failures: Callable[[], Failure | None], action: str,
                 control_timestep: float, time_limit: float, natural_frequency: float = NATURAL_FREQUENCY,
                 goal: Pose | None = None):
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
        self.goal: Pose = plan.goal_pose if goal is None else goal
        """The pose the episode is judged against: the scenario's (``env.load``), else the plan's."""
        self.site_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, self.robot.tool_site)
        """The robot's tool site (``[robot] tool_site``) in the simulation model."""
        if self.site_id < 0:
            raise SimulationError(f"env: the simulation model has no site {self.robot.tool_site!r} "
                                  f"(the robot's tool_site)")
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
        self.failure: Failure | None = None
        """This episode's Failure (1-based joint, requested time [s]) or None."""
        self.events: tuple[int, ...] = ()
        """Physics steps at which the failure acts (``Failure.event_steps``; the last: detection)."""
        self.lock_step: int | None = None
        """Physics step of the failure's onset (None: no failure)."""
        self.locked_joint0: int | None = None
        """0-based fixed joint once the failure is detected, else None."""
        self.locked_value_rad = float("nan")
        """Where that joint is fixed [rad] (NaN before the detection)."""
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
        self._next_event = 0
        self.controller = make_controller(self.sim.model, self._wn)
        """The inner loop of position actions (the controller of ``ft.simulate``)."""

    def initialize_episode(self, physics: FailurePhysics) -> None:
        physics._hooks = self
        self._reset_state()
        self.sim_reset(physics)
        physics.data.qpos[:] = self.theta_s
        physics.data.qvel[:] = 0.0
        self.failure = self._failures()
        if self.failure is not None:
            self.events = self.failure.event_steps(self.dt)
            self.lock_step = self.events[0]
            self._inject()  # at step 0: after_reset's mj_forward then sees the active equality

    def sim_reset(self, physics: FailurePhysics) -> None:
        """``Simulator.reset``: every lock released, ``mj_resetData`` (the physics wraps its data)."""
        self.sim.reset()

    def _inject(self) -> bool:
        """Apply the failure's events due at the current physics step (``Failure.apply`` on the
        Simulator, whose data the physics wraps); at the detection the failed joint's action is
        ignored from then on. True if an event acted."""
        f = self.failure
        acted = False
        while f is not None and self._next_event < len(self.events) and self.steps >= self.events[self._next_event]:
            f.apply(self.sim, self.events[self._next_event])
            self._next_event += 1
            acted = True
            if self._next_event == len(self.events):  # detected
                fixed = f.fixed_joint(self.sim.data.qpos)
                self.locked_joint0, self.locked_value_rad = fixed.joint0, fixed.value
                driven = f.driven(self.dof)
                self._mask[~driven] = 0.0
                self.controller.drive(driven)
        return acted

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
            self.controller.torque(d, ff, self._tau)
        d.ctrl[:] = self._tau

    def after_substep(self, physics: FailurePhysics) -> None:
        """Contacts, clearance and the lock after one physics step."""
        self.steps += 1
        d = physics.data.ptr
        if self._inject():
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
