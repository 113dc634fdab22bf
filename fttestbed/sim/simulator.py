"""The simulated plant of a scene: its compiled MuJoCo model, state, joint locks and motors.

:class:`Simulator` owns the compiled ``MjModel`` (the scene's simulation model: obstacles at
margin 0, the ``geomdist`` sensors unless ``sensors=False``, one inactive lock equality per
joint), its ``MjData``, the obstacle geom mask and the motors' control limits. It is the
*plant*: failures act on it (:meth:`Simulator.lock`, the :class:`~.failure.Plant` protocol)
and controllers read its measured state, but compute with their own model of the arm
(:class:`~.controller.ArmModel`). Build one per scene and pass it to
:func:`~fttestbed.sim.trial.simulate` for repeated trials (it is reset at the start of each,
and remembers the plan's nominal run, :meth:`Simulator.memo`). Not thread-safe (one MjData).

Dynamic mode commands torque, so an arm whose actuators are not one direct torque motor per
joint (MuJoCo Menagerie arms ship position servos) gets them replaced in the simulation
model by :func:`motorize`, bounded by :func:`torque_limits`; the robot's own model
(kinematics, planning) is not changed. The sensors cost about half of each ``mj_step1``
among ten obstacles, so ``simulate`` builds its Simulators without them and takes the
clearance of the recorded steps afterwards.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import mujoco
import numpy as np

from ..collision.scene import Scene
from ..errors import RobotError, SimulationError, first_line
from .controller import ArmModel, Controller
from .timing import DEFAULT_AMAX, DEFAULT_VMAX, Trajectory, check_path, nominal_trajectory, plan_attr

#: solref of the lock equality: time constant = this many timesteps, damping ratio 1.
LOCK_TIMECONST_STEPS = 2.0
#: solimp of the lock equality (dmin, dmax, width [rad]).
LOCK_SOLIMP = (0.99, 0.999, 0.001)
#: Published joint torque limits [N m] of arms whose MJCF declares none, by MJCF model name.
#: iiwa14: KUKA LBR iiwa 14 R820 (KUKA "LBR iiwa 7 R800, LBR iiwa 14 R820" specification,
#: maximum torques A1..A7), the values Menagerie's iiwa 14 omits. iiwa7: same document.
TORQUE_LIMITS_NM: dict[str, tuple[float, ...]] = {
    "iiwa14": (320.0, 320.0, 176.0, 176.0, 110.0, 40.0, 40.0),
    "iiwa7": (176.0, 176.0, 110.0, 110.0, 110.0, 40.0, 40.0),
}
#: The state a run is resumed from (time, qpos, qvel, act, ctrl, applied forces, eq_active,
#: mocap, userdata, plugin state and the solver's warm start): ``mjSTATE_INTEGRATION``.
STATE_SPEC = int(mujoco.mjtState.mjSTATE_INTEGRATION)
#: Rotor inertia [kg m^2] given to a replaced joint whose MJCF declares armature 0 (:func:`motorize`).
MOTOR_ARMATURE = 0.1
MSG_NO_TORQUE_LIMITS = (
    "robot {name!r}: dynamic mode needs joint torque limits and the model has none for joint {joint} "
    "(no motor ctrlrange, actuator forcerange or joint actuatorfrcrange); known arms: {known}"
)


def _joint_actuators(m: mujoco.MjModel, joint0: int) -> list[int]:
    return [a for a in range(m.nu) if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT
            and m.actuator_trnid[a, 0] == joint0]


def _is_torque_motor(m: mujoco.MjModel, a: int) -> bool:
    """A direct torque actuator: fixed gain, no bias (force = gain * gear * ctrl)."""
    return (m.actuator_gaintype[a] == mujoco.mjtGain.mjGAIN_FIXED
            and m.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_NONE
            and m.actuator_dyntype[a] == mujoco.mjtDyn.mjDYN_NONE)


def is_direct_torque(m: mujoco.MjModel, dof: int) -> bool:
    """True if actuator ``i`` is a torque motor on joint ``i`` with gain 1 and gear 1, for all i."""
    return bool(m.nu == dof and all(_joint_actuators(m, i) == [i] for i in range(dof))
            and all(_is_torque_motor(m, a) for a in range(dof))
            and np.all(m.actuator_gear[:, 0] == 1.0) and np.all(m.actuator_gainprm[:, 0] == 1.0))


def torque_limits(model: mujoco.MjModel, name: str | None = None) -> np.ndarray:
    """(dof, 2) joint torque limits [N m] of an arm model (:func:`motorize`: the sources, in order).

    ``name`` looks up :data:`TORQUE_LIMITS_NM` (default: the MJCF model name); RobotError naming
    the arm and joint when no source has a bound.
    """
    m = model
    dof = m.njnt
    key = name if name is not None else m.names.split(b"\0", 1)[0].decode()
    table = TORQUE_LIMITS_NM.get(key)
    out = np.empty((dof, 2))
    for i in range(dof):
        lim = None
        for a in _joint_actuators(m, i):
            scale = float(m.actuator_gear[a, 0] * m.actuator_gainprm[a, 0])
            if _is_torque_motor(m, a) and m.actuator_ctrllimited[a] and scale != 0.0:
                lim = np.sort(m.actuator_ctrlrange[a] * scale)
            elif m.actuator_forcelimited[a]:
                lim = np.array(m.actuator_forcerange[a], dtype=float)
            if lim is not None:
                break
        if lim is None and m.jnt_actfrclimited[i]:
            lim = np.array(m.jnt_actfrcrange[i], dtype=float)
        if lim is None and table is not None and len(table) == dof:
            lim = np.array([-table[i], table[i]])
        if lim is None:
            raise RobotError(MSG_NO_TORQUE_LIMITS.format(name=key, joint=i + 1,
                                                         known=", ".join(sorted(TORQUE_LIMITS_NM))))
        out[i] = lim
    return out


def motorize(spec: mujoco.MjSpec, limits: np.ndarray, armature: float = MOTOR_ARMATURE) -> None:
    """Replace the actuators of ``spec`` by one torque motor per joint (in joint order), gain 1,
    gear 1, ``ctrlrange = limits[i]`` [N m] ((dof, 2)); keyframe ``ctrl`` becomes zeros (dof,);
    joints with armature 0 get ``armature`` [kg m^2].

    Dynamic mode sends computed torques (:mod:`.controller`) as ``ctrl``, which means torque only
    for a direct torque motor per joint (``motor``: joint transmission, fixed gain 1, no bias,
    gear 1), as in the bundled models. Any other actuation (MuJoCo Menagerie arms ship position
    servos, ``general`` with ``biastype="affine"``, whose ``ctrl`` is a joint angle) is replaced in
    the simulation model by :func:`motorize`: the arm's actuators are deleted and one torque motor
    per joint is added, bounded by :func:`torque_limits` -- the model's own torque bounds where it
    has them (a motor's ``ctrlrange`` x gear x gain, else the actuator's ``forcerange``, else the
    joint's ``actuatorfrcrange``), else the published limits of :data:`TORQUE_LIMITS_NM`, else an
    error naming the arm. A position servo's ``ctrlrange`` is a position range [rad], never a
    torque bound. A geared drive also has rotor inertia reflected to its joint: a replaced joint
    whose MJCF declares no ``armature`` gets :data:`MOTOR_ARMATURE` (the bundled PA-10's and
    Panda's value; without it the light distal joints of Menagerie's iiwa 14 take the reaction of
    a lock on joint 1 as a 2e-2 rad tracking transient, with it < 5e-3 rad). The robot's own
    model (kinematics, planning) is not changed.
    """
    for act in list(spec.actuators):
        spec.delete(act)
    joints = list(spec.joints)
    for i, j in enumerate(joints):
        a = spec.add_actuator()
        a.name = f"fttestbed_motor{i + 1}"
        a.target = j.name
        a.trntype = mujoco.mjtTrn.mjTRN_JOINT
        a.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        a.biastype = mujoco.mjtBias.mjBIAS_NONE
        a.dyntype = mujoco.mjtDyn.mjDYN_NONE
        gain = np.zeros(len(a.gainprm))
        gain[0] = 1.0
        a.gainprm = gain
        a.biasprm = np.zeros(len(a.biasprm))
        gear = np.zeros(len(a.gear))
        gear[0] = 1.0
        a.gear = gear
        a.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        a.ctrlrange = np.asarray(limits[i], dtype=float)
        a.forcelimited = mujoco.mjtLimited.mjLIMITED_FALSE
        if j.armature == 0.0:
            j.armature = float(armature)
    for key in spec.keys:
        if len(key.ctrl):
            key.ctrl = np.zeros(len(joints))


class TrackResult(NamedTuple):
    """What :meth:`Simulator.track` measured over one trajectory segment."""

    qpos: np.ndarray
    """(n, dof) joint positions at the start of each step (after ``mj_step1``) [rad]."""
    contact_steps: int
    """Steps with a robot-obstacle contact at dist < 0."""
    saturated_steps: int
    """Steps where some commanded torque exceeded its motor's ctrlrange."""
    clipped: np.ndarray
    """(dof,) largest ``|commanded - applied|`` torque of each motor over the steps [N m] (0 when
    nothing saturated)."""

class StepRecord(NamedTuple):
    """Per-step arrays filled by :meth:`Simulator.track` (``record=``); n rows each."""

    bias: np.ndarray
    """(n, dof) ``qfrc_bias - qfrc_passive`` [N m] evaluated by the step's ``mj_step1``."""
    contact: np.ndarray
    """(n,) bool: the step had a robot-obstacle contact at dist < 0."""
    state: np.ndarray
    """(n, nstate) integration state (:data:`STATE_SPEC`) after the step's ``mj_step2``."""
    tau: np.ndarray
    """(n, dof) commanded torques [N m] (before the motors' clamping)."""

    @classmethod
    def empty(cls, n: int, dof: int, nstate: int) -> StepRecord:
        return cls(np.empty((n, dof)), np.zeros(n, dtype=bool), np.empty((n, nstate)), np.empty((n, dof)))


def summarize_track(Qa: np.ndarray, contact_steps: int, Tau: np.ndarray, ctrl_lo: np.ndarray,
                    ctrl_hi: np.ndarray) -> TrackResult:
    """The :class:`TrackResult` of steps with positions ``Qa`` (n, dof) [rad], ``contact_steps``
    steps in contact and commanded torques ``Tau`` (n, dof) [N m] against the control limits."""
    if len(Tau):
        over = np.maximum(Tau - ctrl_hi, 0.0) + np.maximum(ctrl_lo - Tau, 0.0)
        saturated = int(np.count_nonzero(np.any(over > 0.0, axis=1)))
        clipped = over.max(axis=0)
    else:
        saturated, clipped = 0, np.zeros(Tau.shape[1])
    return TrackResult(Qa, int(contact_steps), saturated, clipped)


class Simulator:
    """The compiled simulation model of ``scene`` and its state (module docstring)."""

    def __init__(self, scene: Scene, sensors: bool = True):
        if not isinstance(scene, Scene):
            raise SimulationError(f"Simulator: expected a fttestbed.Scene, got {type(scene).__name__}")
        self.scene = scene
        """The scene simulated."""
        self._arm: ArmModel | None = None
        robot = scene.robot
        spec = scene.simulation_spec()  # compiles to a copy of scene.model
        if not sensors:  # simulate() computes clearances from the recorded qpos instead
            for sensor in list(spec.sensors):
                spec.delete(sensor)
        self.sensors = bool(sensors)
        """The model carries the scene's ``geomdist`` sensors (evaluated in every ``mj_step1``)."""
        dt = float(spec.option.timestep)
        dof = robot.dof
        self.motorized = not is_direct_torque(robot.model, dof)
        """True when the arm's actuators were replaced by torque motors (:func:`motorize`)."""
        if self.motorized:
            try:
                motorize(spec, torque_limits(robot.model, spec.modelname or robot.name))
            except RobotError as exc:
                raise SimulationError(str(exc)) from None
        for i, name in enumerate(robot.joint_names[:dof]):
            eq = spec.add_equality()
            eq.name = f"fttestbed_lock{i + 1}"
            eq.type = mujoco.mjtEq.mjEQ_JOINT
            eq.objtype = mujoco.mjtObj.mjOBJ_JOINT
            eq.name1 = name
            eq.data = np.zeros(len(eq.data))
            eq.active = False
            eq.solref = [LOCK_TIMECONST_STEPS * dt, 1.0]
            sol = np.array(eq.solimp, dtype=float)
            sol[:3] = LOCK_SOLIMP
            eq.solimp = sol
        # a diverging simulation must not be silently reset to the initial state
        spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET
        try:
            m = spec.compile()
        except Exception as exc:
            raise SimulationError(f"scene: simulation model does not compile: {first_line(exc)}") from None
        if m.nq != dof or m.nv != dof:
            raise SimulationError(f"scene: simulation model has nq={m.nq}, nv={m.nv}; expected {dof}")
        if m.nu != dof or not np.all(m.actuator_trntype == mujoco.mjtTrn.mjTRN_JOINT) or \
                not np.array_equal(m.actuator_trnid[:, 0], np.arange(dof)) or np.any(m.actuator_gear[:, 0] != 1.0):
            raise SimulationError(
                f"scene: dynamic mode needs one direct torque motor per joint (joint1..joint{dof}, gear 1), "
                f"model has {m.nu} actuators"
            )
        self.model: mujoco.MjModel = m
        """The compiled simulation model."""
        self.data: mujoco.MjData = mujoco.MjData(m)
        """Its state (reset by :meth:`reset`)."""
        self.dt = dt
        """Timestep [s]."""
        self.eq_ids = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, f"fttestbed_lock{i + 1}")
                                for i in range(dof)])
        """(dof,) equality id of each joint's lock."""
        obstacle_names = [scene.model.geom(int(g)).name for g in scene.obstacle_geom_ids]
        if scene.floor:
            obstacle_names.append("floor")
        self.obstacle_mask = np.zeros(m.ngeom, dtype=bool)
        """(ngeom,) True for obstacle geoms (and the floor)."""
        for n in obstacle_names:
            gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n)
            if gid >= 0:
                self.obstacle_mask[gid] = True
        lim = np.where(m.actuator_ctrllimited[:, None].astype(bool), m.actuator_ctrlrange, [-np.inf, np.inf])
        self.ctrl_lo = lim[:, 0].copy()
        """(nu,) lower control limits [N m] (-inf if unlimited)."""
        self.ctrl_hi = lim[:, 1].copy()
        """(nu,) upper control limits [N m] (+inf if unlimited)."""
        self._nominal: tuple | None = None
        self._memo: dict[tuple, Any] = {}

    @property
    def arm(self) -> ArmModel:
        """The controllers' model of the arm: one copy of the plant's model per Simulator (built
        on first use; nothing mutates it, so every trial's controller can share it)."""
        if self._arm is None:
            self._arm = ArmModel.copy_of(self.model)
        return self._arm

    # ------------------------------------------------------------------ state
    def reset(self) -> mujoco.MjData:
        """All locks released (``eq_data`` 0, inactive) and ``mj_resetData``; returns the data."""
        self._check_open()
        self.model.eq_data[self.eq_ids, :] = 0.0
        mujoco.mj_resetData(self.model, self.data)
        return self.data

    def lock(self, joint0: int, value: float) -> None:
        """Lock joint ``joint0`` (0-based) at ``value`` [rad] from the next ``mj_step1`` on.

        Equality ``fttestbed_lock{i}`` constrains joint ``i`` alone (``joint1`` = that joint,
        polycoef 0) with ``solref = (2 dt, 1)`` and ``solimp = (0.99, 0.999, 0.001)``. :meth:`lock`
        sets ``eq_data[i, 0] = q_i - qpos0_i`` and activates it: the joint is braked where it is. With
        these constants the brake stops a joint moving at 1 rad/s within one step; the measured drift
        of a locked joint stays below 1e-4 rad.
        """
        self._check_open()
        eq = self.eq_ids[joint0]
        self.model.eq_data[eq, 0] = value - self.model.qpos0[joint0]
        self.data.eq_active[eq] = 1

    def unstable(self) -> list[str]:
        """Names of the instability warnings raised since the last reset (empty when stable)."""
        d = self.data
        return [w.name for w in (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS,
                                 mujoco.mjtWarning.mjWARN_BADQVEL) if d.warning[w].number]

    # ------------------------------------------------------------------ stepping
    def track(self, controller: Controller, Qd: np.ndarray, Vd: np.ndarray,
              Ad: np.ndarray, record: StepRecord | None = None) -> TrackResult:
        """Step the dynamics once per row of the desired trajectory (``Qd`` [rad], ``Vd`` [rad/s],
        ``Ad`` [rad/s^2], each (n, dof)) with ``controller``'s torques as the motor commands.

        ``record`` (arrays of at least n rows) also keeps, per step, the bias forces after
        ``mj_step1``, the contact flag, the commanded torque and the integration state after
        ``mj_step2`` (what :class:`NominalRun` needs to resume a run at any step).
        """
        self._check_open()
        m, d = self.model, self.data
        n, dof = len(Qd), m.nv
        FF = controller.feedforward(Qd, Vd, Ad)
        Qa = np.empty((n, dof))
        Tau = np.empty((n, dof))
        qpos, ctrl = d.qpos, d.ctrl
        omask = self.obstacle_mask
        v0 = d.qvel.copy()
        contact_steps = 0
        step1, step2, torque = mujoco.mj_step1, mujoco.mj_step2, controller.torque
        for k in range(n):
            step1(m, d)
            Qa[k] = qpos
            hit = False
            if d.ncon:
                con = d.contact
                g = con.geom
                if np.any((omask[g[:, 0]] | omask[g[:, 1]]) & (con.dist < 0)):
                    contact_steps += 1
                    hit = True
            tau = Tau[k]
            torque(d, FF[k], tau)
            ctrl[:] = tau
            step2(m, d)
            if record is not None:
                np.subtract(d.qfrc_bias, d.qfrc_passive, out=record.bias[k])  # step2 keeps step1's values
                record.contact[k] = hit
                mujoco.mj_getState(m, d, record.state[k], STATE_SPEC)
        if record is not None:
            record.tau[:n] = Tau
        controller.observe(FF, Qa, v0, self.dt)
        return summarize_track(Qa, contact_steps, Tau, self.ctrl_lo, self.ctrl_hi)

    def restore(self, state: np.ndarray) -> mujoco.MjData:
        """Reset (:meth:`reset`) and set the integration state ``state`` (:data:`STATE_SPEC`,
        e.g. a row of :attr:`StepRecord.state`); returns the data."""
        d = self.reset()
        mujoco.mj_setState(self.model, d, state, STATE_SPEC)
        return d

    def state_size(self) -> int:
        """Length of an integration state vector of this model (:data:`STATE_SPEC`)."""
        return int(mujoco.mj_stateSize(self.model, STATE_SPEC))

    def memo(self, key: tuple, build: Any) -> Any:
        """``build()`` remembered under ``key`` for the current nominal trajectory (see
        :meth:`nominal_trajectory`; forgotten when another nominal path or limits come in)."""
        self._check_open()
        hit = self._memo.get(key)
        if hit is None:
            hit = self._memo[key] = build()
        return hit

    def recall(self, key: tuple) -> Any:
        """What :meth:`memo` remembers under ``key`` for the current nominal trajectory, or None
        (nothing is built)."""
        self._check_open()
        return self._memo.get(key)

    # ------------------------------------------------------------------ nominal motion
    def nominal_trajectory(self, plan: Any, vmax: object = DEFAULT_VMAX, amax: object = DEFAULT_AMAX) -> Trajectory:
        """:func:`~fttestbed.sim.timing.nominal_trajectory`, remembered for the last plan path and
        limits (repeated trials of one plan time-scale it once)."""
        path = check_path(plan_attr(plan, "nominal_path"), "plan.nominal_path", int(plan_attr(plan, "dof")))
        key = (_limit_key(vmax), _limit_key(amax))
        hit = self._nominal
        if hit is not None and hit[0] == key and np.array_equal(hit[1], path):
            return hit[2]
        traj = nominal_trajectory(plan, vmax, amax)
        self._nominal = (key, path.copy(), traj)
        self._memo = {}
        return traj

    # ------------------------------------------------------------------ lifetime
    def close(self) -> None:
        """Release the model and data (the scene is not closed: it is the caller's)."""
        self.model = None
        self.data = None
        self._arm = None
        self._nominal = None
        self._memo = {}

    @property
    def closed(self) -> bool:
        return self.model is None

    def __enter__(self) -> Simulator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _check_open(self) -> None:
        if self.model is None:
            raise SimulationError("Simulator: used after close()")


def _limit_key(v: object) -> tuple:
    """A speed or acceleration limit (scalar or (dof,)) as a tuple of floats, for comparisons."""
    if type(v) is float:  # the defaults: the same tuple without the array round trip
        return (v,)
    return tuple(np.atleast_1d(np.asarray(v, dtype=float)).tolist())


__all__ = ["LOCK_SOLIMP", "LOCK_TIMECONST_STEPS", "MOTOR_ARMATURE", "MSG_NO_TORQUE_LIMITS", "STATE_SPEC", "Simulator",
           "StepRecord", "TORQUE_LIMITS_NM", "TrackResult", "is_direct_torque", "motorize", "summarize_track",
           "torque_limits"]
