"""Execute a plan in MuJoCo, with an optional locked-joint failure: did the arm reach the goal?

``simulate(scenario_or_scene, plan, failure=..., rng=..., mode=...)`` runs one trial and
returns an :class:`Outcome`. The plan is duck-typed (see :func:`simulate`).

Modes
-----
``dynamic`` (default)
    ``mj_step1``/``mj_step2`` at the model's timestep (2 ms for the PA-10) with gravity, the
    model's torque motors (their ``ctrlrange`` saturates the command) and joint damping.
    Joint-space computed-torque control tracks the time-parameterized path
    (:mod:`fttestbed.timing`)::

        tau = M(q) (qdd_d + Kp (q_d - q) + Kd (qd_d - qd)) + qfrc_bias - qfrc_passive

    with ``M(q) v`` from ``mj_mulM`` and the bias (Coriolis, centrifugal, gravity) and passive
    (damping) forces all evaluated by ``mj_step1`` at the current state, before the control is
    applied. ``Kp = wn^2``, ``Kd = 2 wn`` (critically damped error dynamics per joint) with
    ``wn`` = :data:`NATURAL_FREQUENCY` = 50 rad/s (``wn dt = 0.1``, well inside the
    discrete-time stability range; an error decays like ``(1 + wn t) exp(-wn t)``, by ~1e-9
    within the 0.5 s settle time). The largest tracking error comes right after a lock, when
    the escape leaves in another direction than the arm was moving: a velocity jump ``dv``
    gives a peak error of about ``dv / (e wn)`` (7e-3 rad for 1 rad/s). Higher gains shrink
    it but ask for more torque at the lock (``2 wn dv`` rad/s^2 of acceleration); with 50 rad/s
    the PA-10's motors did not saturate in any trial measured.
``kinematic``
    The same paths, the same failure logic and the same step grid, but ``qpos`` is set
    directly to the time-parameterized path (no dynamics, tracking error 0, the locked joint
    exactly frozen). The clearance of every step comes from ``Scene.clearance_many`` (batched
    ``geomdist`` sensors, two threads) through :func:`step_clearances`, which evaluates every
    8th step and then, exactly, every step the Lipschitz bound cannot rule out; a step counts
    as an obstacle contact when the clearance is negative, i.e. when a robot geom penetrates
    an obstacle (dist < 0, the same test as the contacts of dynamic mode). Fast: meant for
    campaigns.

Both modes run on the same step grid (the model's timestep): the nominal motion up to the
lock step, then the escape, then the settle time, and report the same fields, so their
outcomes can be compared step for step. ``Outcome.failure`` holds ``joint`` (1-based),
``time_s`` (the lock time: the failure time rounded up to the step grid),
``requested_time_s``, ``locked_value_rad``, ``max_drift_rad`` (largest ``|q_j - locked|``
after the lock; 0 in kinematic mode), ``recovery`` (``escape_path`` or ``best_effort_dls``,
with a ``note`` why), ``escape_duration_s``, ``escape_points``, ``escape_start_speed``
[rad/s] and, for a plan escape, the contract checks ``escape_start_gap_rad`` (``|E[0] -
q_now|``) and ``escape_joint_motion_rad`` (how far the escape moves the locked joint; the
controller holds it regardless).

Failure injection (:class:`LockedJointFailure`)
-----------------------------------------------
The simulation model is the scene's simulation model (obstacles with margin 0, ``geomdist``
sensors) plus one inactive joint equality per joint (``joint1`` = that joint only, polycoef 0,
solref = (2 dt, 1), solimp = (0.99, 0.999, 0.001)). At the first step at or after the failure
time, *before* that step's ``mj_step1`` (so the constraint acts on that very step), the
equality of the failed joint gets ``eq_data[i, 0] = q_i - qpos0_i`` and is activated: the joint
is braked where it actually is, its motor is switched off (ctrl 0) and its commanded
acceleration is 0, so the computed-torque law drives the remaining joints with the correct
constrained (reduced) dynamics. With these constants the brake stops a joint moving at
1 rad/s within one step; the measured drift of the locked joint stays below 1e-4 rad
(:data:`MAX_DRIFT_RAD` = 1e-3 rad is the requirement, reported per trial).

The failure is detected at once: ``plan.escape_path(joint, q_now)`` (``q_now`` = the actual
configuration at the lock) gives the recovery polyline. Its time scaling starts from the
arm's current velocity projected onto the escape's initial tangent (the locked joint's
velocity removed), clipped to the limits, so the arm does not stop and restart; the
velocity component off the escape tangent is absorbed by the feedback and shows up in the
reported tracking error. For a critical joint (not in ``plan.tolerant_joints``, e.g. PA-10
joint 4) or when the plan raises :class:`~fttestbed.errors.PlanningError`, the simulator tries
its best instead: damped-least-squares IK steps of the other joints toward the goal pose with
the locked joint held (:func:`best_effort_path`); the outcome then reports whatever pose the
simulated arm actually ends in. For a critical joint that is the negative control: the goal
is not reached, unless the joint locks at the value the goal needs anyway (a lock at the very
end of the motion, or the paper's "rare exception" of coinciding manifold projections).

After the path ends the final point is held for ``settle_time`` (:data:`SETTLE_TIME_S` =
0.5 s); the pose error is then measured on the simulated state with ``Robot.pose_errors``.
The goal counts as reached when the position error is at most :data:`POSITION_TOL_M` (2 mm)
and the orientation error at most :data:`ORIENTATION_TOL_RAD` (0.5 deg).
"""

from __future__ import annotations

import math
import numbers
import os
import tempfile
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import mujoco
import numpy as np

from ..errors import InputError, PlanningError, SimulationError
from ..kinematics.pose import Pose
from ..kinematics.robot import Robot
from ..collision.scene import Scene
from .timing import DEFAULT_AMAX, DEFAULT_VMAX, Trajectory, check_path, steps_for, time_parameterize

#: Goal reached when the final position error is at most this [m] ...
POSITION_TOL_M = 2e-3
#: ... and the final orientation error at most this [rad] (0.5 deg).
ORIENTATION_TOL_RAD = math.radians(0.5)
#: Natural frequency of the computed-torque error dynamics [rad/s] (Kp = wn^2, Kd = 2 wn).
NATURAL_FREQUENCY = 50.0
#: Time the final point is held before the pose error is measured [s].
SETTLE_TIME_S = 0.5
#: Rate at which Outcome.qpos is recorded [Hz] (every step if the timestep is longer).
RECORD_HZ = 100.0
#: solref of the lock equality: time constant = this many timesteps, damping ratio 1.
LOCK_TIMECONST_STEPS = 2.0
#: solimp of the lock equality (dmin, dmax, width [rad]).
LOCK_SOLIMP = (0.99, 0.999, 0.001)
#: Largest drift of a locked joint [rad] the lock is required to keep (checked by the tests).
MAX_DRIFT_RAD = 1e-3
#: Simulation modes.
MODES = ("dynamic", "kinematic")
#: How an escape's time scaling starts: from the arm's current velocity, or from rest.
ESCAPE_STARTS = ("velocity", "rest")
#: Best-effort recovery (critical joint): DLS damping, largest joint step [rad], iterations.
DLS_DAMPING = 0.05
DLS_STEP = 0.02
DLS_MAX_ITER = 400
#: Kinematic mode evaluates clearance at every KIN_STRIDE-th step, then refines exactly.
KIN_STRIDE = 8
#: An escape path starting farther than this [rad] from q_now gets q_now prepended.
START_GAP_TOL = 1e-9


# ====================================================================== failure spec
@dataclass(frozen=True)
class LockedJointFailure:
    """Joint ``joint`` (1-based) locks at ``time`` [s] after the start of the nominal motion."""

    joint: int
    """1-based joint number."""
    time: float
    """Failure time [s] from the start of the motion (0 <= time <= nominal duration)."""

    def __post_init__(self) -> None:
        j = self.joint
        if isinstance(j, (bool, np.bool_)) or not isinstance(j, numbers.Integral) or int(j) < 1:
            raise InputError(f"failure.joint: expected a 1-based joint number (integer >= 1), got {j!r}")
        t = self.time
        if isinstance(t, (bool, np.bool_)) or not isinstance(t, numbers.Real) or not math.isfinite(float(t)):
            raise InputError(f"failure.time: expected a finite number of seconds >= 0, got {t!r}")
        if float(t) < 0.0:
            raise InputError(f"failure.time: must be >= 0 [s], got {t!r}")
        object.__setattr__(self, "joint", int(j))
        object.__setattr__(self, "time", float(t))

    @classmethod
    def random(
        cls,
        plan: Any,
        rng: np.random.Generator | int | None,
        duration: float | None = None,
        joints: tuple[int, ...] | None = None,
    ) -> "LockedJointFailure":
        """A tolerant joint drawn uniformly and a time uniform over [0, duration].

        ``duration`` defaults to the nominal motion's duration with the default limits
        (:func:`nominal_duration`); ``joints`` defaults to ``plan.tolerant_joints``.
        """
        rng = np.random.default_rng(rng)
        pool = tuple(int(j) for j in (plan.tolerant_joints if joints is None else joints))
        if not pool:
            raise SimulationError("failure: the plan has no tolerant joints to draw a random failure from")
        if duration is None:
            duration = nominal_duration(plan)
        duration = float(duration)
        if not math.isfinite(duration) or duration < 0:
            raise InputError(f"duration: expected a finite number of seconds >= 0, got {duration!r}")
        joint = pool[int(rng.integers(len(pool)))]
        return cls(joint, float(rng.uniform(0.0, duration)))

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "LockedJointFailure":
        """From ``{"joint": j, "time": t}`` (``time_s`` accepted for ``time``)."""
        if not isinstance(d, Mapping):
            raise InputError(f"failure: expected a mapping with keys joint, time; got {d!r}")
        unknown = set(d) - {"joint", "time", "time_s"}
        if unknown:
            raise InputError(f"failure: unknown key {sorted(unknown)[0]!r}; valid: joint, time")
        if "joint" not in d or ("time" not in d and "time_s" not in d):
            raise InputError(f"failure: needs keys joint and time, got {sorted(d)}")
        return cls(d["joint"], d["time"] if "time" in d else d["time_s"])

    def to_dict(self) -> dict:
        return {"joint": self.joint, "time_s": self.time}


# ====================================================================== outcome
@dataclass(frozen=True, eq=False)
class Outcome:
    """Result of one simulated trial. Joints are 1-based in every user-facing field."""

    reached: bool
    """Final position error <= POSITION_TOL_M and orientation error <= ORIENTATION_TOL_RAD."""
    position_error_m: float
    """Final tool position error w.r.t. the goal pose [m] (after the settle time)."""
    orientation_error_rad: float
    """Final tool orientation error [rad] (0 for tasks without orientation)."""
    obstacle_contact_steps: int
    """Steps with any robot-obstacle contact at dist < 0 (penetration)."""
    min_clearance_m: float
    """Smallest signed robot-obstacle distance over the run [m] (capped at CLEARANCE_CAP)."""
    failure: dict | None
    """{joint, time_s, requested_time_s, locked_value_rad, max_drift_rad, recovery, ...} or None."""
    expected_tolerant: bool
    """The failed joint is in plan.tolerant_joints (True when there is no failure)."""
    max_tracking_error_rad: float
    """Infinity norm of q - q_d over all steps [rad] (0 in kinematic mode)."""
    mode: str
    sim_time_s: float
    """Simulated time [s] (motion + escape + settle)."""
    wall_time_s: float
    """Wall-clock time of the trial [s] (including the plan's escape_path call)."""
    steps: int
    """Control steps simulated."""
    timestep_s: float
    nominal_duration_s: float
    """Duration of the time-parameterized nominal motion [s]."""
    saturated_steps: int
    """Steps where some commanded torque exceeded its motor's ctrlrange (dynamic mode)."""
    time: np.ndarray = field(repr=False)
    """(T,) recording times [s]."""
    qpos: np.ndarray = field(repr=False)
    """(T, dof) recorded joint positions [rad]."""
    fail_joint: int = 0
    """Failed joint (1-based), 0 for none."""
    fail_time: float = float("nan")
    """Lock time [s] (NaN for none)."""
    final_qpos: np.ndarray = field(default=None, repr=False)  # type: ignore[assignment]
    """(dof,) configuration at the end of the settle time [rad]."""

    def to_dict(self) -> dict:
        """JSON-ready summary (no trajectory arrays)."""
        return {
            "reached": bool(self.reached),
            "position_error_m": float(self.position_error_m),
            "orientation_error_rad": float(self.orientation_error_rad),
            "obstacle_contact_steps": int(self.obstacle_contact_steps),
            "min_clearance_m": float(self.min_clearance_m),
            "failure": None if self.failure is None else dict(self.failure),
            "expected_tolerant": bool(self.expected_tolerant),
            "max_tracking_error_rad": float(self.max_tracking_error_rad),
            "mode": self.mode,
            "sim_time_s": float(self.sim_time_s),
            "wall_time_s": float(self.wall_time_s),
            "steps": int(self.steps),
            "timestep_s": float(self.timestep_s),
            "nominal_duration_s": float(self.nominal_duration_s),
            "saturated_steps": int(self.saturated_steps),
            "final_qpos": [float(x) for x in self.final_qpos],
        }

    def save_trajectory(self, path: str | Path) -> Path:
        """Write ``time``, ``qpos``, ``fail_joint``, ``fail_time`` to ``path`` (.npz), atomically."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        try:
            with os.fdopen(fd, "wb") as fh:
                np.savez(
                    fh,
                    time=self.time,
                    qpos=self.qpos,
                    fail_joint=np.int64(self.fail_joint),
                    fail_time=np.float64(self.fail_time),
                )
            os.replace(tmp, path)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise
        return path


# ====================================================================== helpers
def nominal_trajectory(plan: Any, vmax: object = DEFAULT_VMAX, amax: object = DEFAULT_AMAX) -> Trajectory:
    """The time-parameterized ``plan.nominal_path`` (cached by path content and limits)."""
    path = check_path(_attr(plan, "nominal_path"), "plan.nominal_path", int(_attr(plan, "dof")))
    key = (path.shape, hash(np.ascontiguousarray(path).tobytes()), _limit_key(vmax), _limit_key(amax))
    cached = _NOMINAL_CACHE.get("last")
    if cached is not None and cached[0] == key and np.array_equal(cached[1], path):
        return cached[2]
    traj = time_parameterize(path, vmax, amax)
    _NOMINAL_CACHE["last"] = (key, path.copy(), traj)
    return traj


def nominal_duration(plan: Any, vmax: object = DEFAULT_VMAX, amax: object = DEFAULT_AMAX) -> float:
    """Duration [s] of the plan's nominal motion under the given limits."""
    return nominal_trajectory(plan, vmax, amax).duration


_NOMINAL_CACHE: dict[str, tuple] = {}


def _limit_key(v: object) -> tuple:
    return tuple(np.atleast_1d(np.asarray(v, dtype=float)).tolist())


def _attr(plan: Any, name: str) -> Any:
    try:
        return getattr(plan, name)
    except AttributeError:
        raise SimulationError(f"plan: missing attribute {name!r} (a Plan needs robot, dof, theta_s, goal_pose, "
                              "nominal_path, tolerant_joints, escape_path)") from None


def best_effort_path(
    robot: Robot,
    q0: np.ndarray,
    goal: Pose,
    fixed: int,
    damping: float = DLS_DAMPING,
    step: float = DLS_STEP,
    max_iter: int = DLS_MAX_ITER,
) -> np.ndarray:
    """(N, dof) damped-least-squares IK path from ``q0`` toward ``goal`` with joint ``fixed``
    (0-based) held; the negative control for a critical joint.

    Each iteration moves the other joints by ``J_r^T (J_r J_r^T + damping^2 I)^-1 e`` (capped
    at ``step`` rad in the infinity norm); it stops when a step falls below 1e-7 rad or the
    task error below 1e-10. Obstacles are ignored (contacts, if any, are counted by the
    simulation).
    """
    q = np.array(q0, dtype=float)
    cols = np.delete(np.arange(robot.dof), fixed)
    out = [q.copy()]
    eye = np.eye(robot.task_dim)
    for _ in range(max_iter):
        e, J = robot.task_error_and_jacobian(q, goal)
        if np.abs(e).max() < 1e-10:
            break
        Jr = J[:, cols]
        dq = Jr.T @ np.linalg.solve(Jr @ Jr.T + damping * damping * eye, e)
        m = np.abs(dq).max()
        if m > step:
            dq *= step / m
        q[cols] += dq
        out.append(q.copy())
        if m < 1e-7:
            break
    return np.array(out)


def step_clearances(scene: Scene, Q: np.ndarray, stride: int = KIN_STRIDE) -> tuple[float, int, float]:
    """(min clearance [m], number of rows with clearance < 0, clearance of the last row) of a
    dense sequence of configurations ``Q`` (n, dof), exactly as if every row were evaluated.

    Clearance is evaluated (batched) at every ``stride``-th row and the last; clearance is
    1-Lipschitz in the weighted joint distance (``Robot.joint_distance``), so a row ``k``
    between evaluated rows ``a`` and ``b`` has ``c_k >= max(c_a - d(a, k), c_b - d(b, k))``.
    Every row whose bound is below ``max(min so far, 0)`` is then evaluated too: the rows
    skipped can neither be in contact nor hold the minimum.
    """
    n = len(Q)
    coarse = np.unique(np.concatenate([np.arange(0, n, stride), [n - 1]]))
    c = np.full(n, np.nan)
    c[coarse] = scene.clearance_many(Q[coarse])
    if len(coarse) < n:
        R = scene.robot.lipschitz
        seg = np.searchsorted(coarse, np.arange(n), side="right") - 1
        seg = np.minimum(seg, len(coarse) - 2)
        a, b = coarse[seg], coarse[seg + 1]
        lb = np.maximum(c[a] - np.abs(Q - Q[a]) @ R, c[b] - np.abs(Q - Q[b]) @ R)
        threshold = max(float(np.min(c[coarse])), 0.0)
        todo = np.flatnonzero(np.isnan(c) & (lb < threshold))
        if len(todo):
            c[todo] = scene.clearance_many(Q[todo])
    evaluated = ~np.isnan(c)
    return float(np.min(c[evaluated])), int(np.count_nonzero(c[evaluated] < 0.0)), float(c[-1])


class _SimModel:
    """The scene's simulation model plus one inactive lock equality per joint."""

    def __init__(self, scene: Scene):
        spec = _simulation_spec(scene)
        dt = float(spec.option.timestep)
        dof = scene.robot.dof
        names = scene.robot.joint_names
        for i in range(dof):
            eq = spec.add_equality()
            eq.name = f"fttestbed_lock{i + 1}"
            eq.type = mujoco.mjtEq.mjEQ_JOINT
            eq.objtype = mujoco.mjtObj.mjOBJ_JOINT
            eq.name1 = names[i]
            eq.data = np.zeros(len(eq.data))
            eq.active = False
            eq.solref = [LOCK_TIMECONST_STEPS * dt, 1.0]
            sol = np.array(eq.solimp, dtype=float)
            sol[:3] = LOCK_SOLIMP
            eq.solimp = sol
        # a diverging simulation must not be silently reset to the initial state
        spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET
        try:
            self.model = spec.compile()
        except Exception as exc:
            raise SimulationError(f"scene: simulation model does not compile: {str(exc).splitlines()[0]}") from None
        m = self.model
        if m.nq != dof or m.nv != dof:
            raise SimulationError(f"scene: simulation model has nq={m.nq}, nv={m.nv}; expected {dof}")
        if m.nu != dof or not np.all(m.actuator_trntype == mujoco.mjtTrn.mjTRN_JOINT) or \
                not np.array_equal(m.actuator_trnid[:, 0], np.arange(dof)) or np.any(m.actuator_gear[:, 0] != 1.0):
            raise SimulationError(
                f"scene: dynamic mode needs one direct torque motor per joint (joint1..joint{dof}, gear 1), "
                f"model has {m.nu} actuators"
            )
        self.eq_ids = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, f"fttestbed_lock{i + 1}")
                                for i in range(dof)])
        self.data = mujoco.MjData(m)
        self.dt = dt
        obstacle_names = [scene.model.geom(int(g)).name for g in scene.obstacle_geom_ids]
        if scene.floor:
            obstacle_names.append("floor")
        self.obstacle_mask = np.zeros(m.ngeom, dtype=bool)
        for n in obstacle_names:
            gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n)
            if gid >= 0:
                self.obstacle_mask[gid] = True
        lim = np.where(m.actuator_ctrllimited[:, None].astype(bool), m.actuator_ctrlrange, [-np.inf, np.inf])
        self.ctrl_lo = lim[:, 0].copy()
        self.ctrl_hi = lim[:, 1].copy()

    def reset(self) -> mujoco.MjData:
        self.model.eq_data[self.eq_ids, :] = 0.0
        mujoco.mj_resetData(self.model, self.data)
        return self.data


def _simulation_spec(scene: Scene) -> mujoco.MjSpec:
    """An MjSpec that compiles to a copy of ``scene.model`` (obstacles at margin 0 + sensors)."""
    hook = getattr(scene, "simulation_spec", None)
    if callable(hook):
        return hook()
    # replicate Scene's construction of `model`: robot spec copy + obstacles, then the same
    # geomdist sensors (read back from scene.model so the two cannot diverge)
    spec, _, _ = scene._spec(0.0)
    sm = scene.model
    for i in range(sm.nsensor):
        if sm.sensor_type[i] != mujoco.mjtSensor.mjSENS_GEOMDIST:
            continue
        s = spec.add_sensor()
        s.type = mujoco.mjtSensor.mjSENS_GEOMDIST
        s.objtype = mujoco.mjtObj.mjOBJ_GEOM
        s.objname = sm.geom(int(sm.sensor_objid[i])).name
        s.reftype = mujoco.mjtObj.mjOBJ_GEOM
        s.refname = sm.geom(int(sm.sensor_refid[i])).name
        s.cutoff = float(sm.sensor_cutoff[i])
    return spec


_SIM_CACHE: dict[int, tuple[Scene, _SimModel]] = {}
_SIM_CACHE_SIZE = 8


def _sim_model(scene: Scene) -> _SimModel:
    hit = _SIM_CACHE.get(id(scene))
    if hit is not None and hit[0] is scene:
        return hit[1]
    sim = _SimModel(scene)
    if len(_SIM_CACHE) >= _SIM_CACHE_SIZE:
        _SIM_CACHE.pop(next(iter(_SIM_CACHE)))
    _SIM_CACHE[id(scene)] = (scene, sim)
    return sim


def _as_scene(obj: Any) -> Scene:
    if isinstance(obj, Scene):
        return obj
    s = getattr(obj, "scene", None)
    if s is None:
        raise InputError(f"scenario_or_scene: expected a fttestbed.Scene or a Scenario with .scene(), "
                         f"got {type(obj).__name__}")
    s = s() if callable(s) else s
    if not isinstance(s, Scene):
        raise InputError(f"scenario_or_scene: .scene() returned {type(s).__name__}, not a fttestbed.Scene")
    return s


def _as_failure(failure: Any, plan: Any, rng: Any, duration: float) -> LockedJointFailure | None:
    if failure is None:
        return None
    if isinstance(failure, LockedJointFailure):
        return failure
    if isinstance(failure, str):
        if failure == "random":
            return LockedJointFailure.random(plan, rng, duration)
        if failure == "none":
            return None
        raise InputError(f"failure: unknown {failure!r}; valid: None, 'none', 'random', a LockedJointFailure "
                         "or {joint, time}")
    if isinstance(failure, Mapping):
        return LockedJointFailure.from_dict(failure)
    raise InputError(f"failure: expected None, 'random', a LockedJointFailure or {{joint, time}}, "
                     f"got {type(failure).__name__}")


def _check_failure(f: LockedJointFailure, plan: Any, robot: Robot, duration: float) -> None:
    tol = tuple(int(j) for j in plan.tolerant_joints)
    crit = tuple(j for j in range(1, robot.dof + 1) if j not in tol)
    if not 1 <= f.joint <= robot.dof:
        raise SimulationError(
            f"failure.joint: {f.joint} is not a joint of {robot.name!r}; valid: 1..{robot.dof} "
            f"(tolerant: {', '.join(map(str, tol)) or 'none'}; critical: {', '.join(map(str, crit)) or 'none'})"
        )
    if f.time > duration + 1e-9:
        raise SimulationError(
            f"failure.time: {f.time:g} s is after the end of the nominal motion; "
            f"valid: 0 <= time <= {duration:.6g} s"
        )


# ====================================================================== the trial
def simulate(
    scenario_or_scene: Any,
    plan: Any,
    failure: LockedJointFailure | Mapping | str | None = None,
    rng: np.random.Generator | int | None = None,
    mode: str = "dynamic",
    *,
    settle_time: float = SETTLE_TIME_S,
    vmax: object = DEFAULT_VMAX,
    amax: object = DEFAULT_AMAX,
    natural_frequency: float = NATURAL_FREQUENCY,
    record_hz: float = RECORD_HZ,
    escape_start: str = "velocity",
) -> Outcome:
    """Run one trial of ``plan`` in ``scenario_or_scene``; see the module docstring.

    Args:
      scenario_or_scene: a :class:`~fttestbed.Scene`, or an object with ``.scene()`` (or a
        ``.scene`` attribute). The compiled simulation model is cached per Scene object:
        pass the same Scene for repeated trials. Not thread-safe per Scene (one MjData).
      plan: duck-typed plan: ``robot``, ``dof``, ``theta_s`` (dof,), ``goal_pose``,
        ``nominal_path`` (T, dof), ``tolerant_joints`` (1-based), ``escape_path(joint, q_now)``
        -> (N, dof) polyline from q_now with that joint fixed, ending on the goal pose.
      failure: None (no failure), a :class:`LockedJointFailure`, ``{"joint": j, "time": t}``, or
        ``"random"`` (a tolerant joint and a time drawn with ``rng``, see
        :meth:`LockedJointFailure.random`).
      rng: seed or Generator for ``failure="random"``.
      mode: ``"dynamic"`` or ``"kinematic"``.
      settle_time: hold time at the end before the pose error is measured [s].
      vmax, amax: joint speed [rad/s] and acceleration [rad/s^2] limits of the time scaling.
      natural_frequency: wn of the computed-torque error dynamics [rad/s] (dynamic mode).
      record_hz: rate of the recorded trajectory [Hz].
      escape_start: ``"velocity"`` (escape timing starts from the current velocity projected
        onto the escape tangent) or ``"rest"`` (the escape is commanded from rest).
    """
    wall0 = _time.perf_counter()
    if mode not in MODES:
        raise InputError(f"mode: unknown {mode!r}; valid: {', '.join(MODES)}")
    if escape_start not in ESCAPE_STARTS:
        raise InputError(f"escape_start: unknown {escape_start!r}; valid: {', '.join(ESCAPE_STARTS)}")
    for name, v in (("settle_time", settle_time), ("natural_frequency", natural_frequency), ("record_hz", record_hz)):
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v) or v < 0 \
                or (v == 0 and name != "settle_time"):
            raise InputError(f"{name}: expected a finite number {'>= 0' if name == 'settle_time' else '> 0'}, got {v!r}")
    scene = _as_scene(scenario_or_scene)
    robot = scene.robot
    for name in ("robot", "dof", "theta_s", "goal_pose", "nominal_path", "tolerant_joints", "escape_path"):
        _attr(plan, name)
    if int(plan.dof) != robot.dof or getattr(plan.robot, "name", robot.name) != robot.name:
        raise SimulationError(
            f"plan: robot {getattr(plan.robot, 'name', '?')!r} with {plan.dof} joints does not match the scene's "
            f"robot {robot.name!r} with {robot.dof}"
        )
    goal = plan.goal_pose
    if not isinstance(goal, Pose):
        raise SimulationError(f"plan.goal_pose: expected a fttestbed.Pose, got {type(goal).__name__}")
    nom = nominal_trajectory(plan, vmax, amax)
    theta_s = robot.check_q(plan.theta_s, "plan.theta_s")
    if np.abs(nom.path[0] - theta_s).max() > 1e-9:
        raise SimulationError("plan.nominal_path: does not start at plan.theta_s "
                              f"(gap {np.abs(nom.path[0] - theta_s).max():.3g} rad)")
    fail = _as_failure(failure, plan, rng, nom.duration)
    if fail is not None:
        _check_failure(fail, plan, robot, nom.duration)
    sim = _sim_model(scene)
    ctx = _Context(scene, robot, plan, sim, nom, fail, vmax, amax, settle_time, escape_start)
    if mode == "dynamic":
        res = ctx.run_dynamic(float(natural_frequency))
    else:
        res = ctx.run_kinematic()
    return ctx.outcome(res, mode, float(record_hz), wall0)


@dataclass
class _Result:
    Q: np.ndarray  # (n, dof) qpos at the start of each step
    Qd: np.ndarray  # (n, dof) desired qpos
    final: np.ndarray  # (dof,) state after the last step
    contact_steps: int
    min_clear: float
    saturated: int
    lock_step: int | None
    failure: dict | None


class _Context:
    def __init__(self, scene, robot, plan, sim, nom, fail, vmax, amax, settle_time, escape_start):
        self.scene, self.robot, self.plan, self.sim = scene, robot, plan, sim
        self.nom, self.fail = nom, fail
        self.vmax, self.amax = vmax, amax
        self.dt = sim.dt
        self.settle_steps = steps_for(float(settle_time), self.dt)
        self.escape_start = escape_start
        self.tolerant = tuple(int(j) for j in plan.tolerant_joints)
        self.lock_step = None if fail is None else steps_for(fail.time, self.dt)
        self.n_nom = steps_for(nom.duration, self.dt)

    # ------------------------------------------------------------- recovery path
    def escape(self, joint: int, q_now: np.ndarray, qd_now: np.ndarray) -> tuple[Trajectory, dict]:
        j = joint - 1
        info: dict = {}
        path = None
        if joint in self.tolerant:
            try:
                raw = self.plan.escape_path(joint, q_now.copy())
                path = check_path(raw, "plan.escape_path", self.robot.dof)
                info["recovery"] = "escape_path"
            except PlanningError as exc:
                info["recovery"] = "best_effort_dls"
                info["note"] = f"plan.escape_path raised PlanningError: {str(exc).splitlines()[0] if str(exc) else ''}"
            except Exception as exc:  # a malformed path is the plan's bug: say so, in one line
                raise SimulationError(f"plan.escape_path({joint}, q_now) failed: "
                                      f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}") from None
        else:
            info["recovery"] = "best_effort_dls"
            info["note"] = f"joint {joint} is critical (not in plan.tolerant_joints)"
        if path is None:
            path = best_effort_path(self.robot, q_now, self.plan.goal_pose, j)
        else:
            gap = float(np.abs(path[0] - q_now).max())
            info["escape_start_gap_rad"] = gap
            if gap > START_GAP_TOL:
                path = np.vstack([q_now, path])
            info["escape_joint_motion_rad"] = float(np.abs(path[:, j] - q_now[j]).max())
        v0 = None
        if self.escape_start == "velocity":
            v0 = qd_now.copy()
            v0[j] = 0.0
        traj = time_parameterize(path, self.vmax, self.amax, start_velocity=v0)
        info["escape_duration_s"] = traj.duration
        info["escape_points"] = int(len(path))
        info["escape_start_speed"] = traj.start_speed
        return traj, info

    def _segments(self):
        """Desired (q, qd, qdd) arrays of the first phase (nominal up to the lock or the end)."""
        if self.fail is None:
            n = self.n_nom + self.settle_steps
        else:
            n = self.lock_step
        return self.nom.sample_steps(self.dt, n)

    def _phase2(self, traj: Trajectory):
        n = steps_for(traj.duration, self.dt) + self.settle_steps
        return traj.sample_steps(self.dt, n)

    # ------------------------------------------------------------- dynamic
    def run_dynamic(self, wn: float) -> _Result:
        sim, m = self.sim, self.sim.model
        d = sim.reset()
        dof = self.robot.dof
        d.qpos[:] = self.nom.path[0]
        d.qvel[:] = 0.0
        kp_all, kd_all = wn * wn, 2.0 * wn
        Qd1, Vd1, Ad1 = self._segments()
        chunks_Q, chunks_Qd = [], []
        stats = {"contact": 0, "clear": np.inf, "sat": 0}
        mask = np.ones(dof)
        kp = np.full(dof, kp_all)
        kd = np.full(dof, kd_all)

        def track(Qd, Vd, Ad):
            n = len(Qd)
            FF = Ad + kp * Qd + kd * Vd  # acc = FF - kp q - kd qd
            Qa = np.empty((n, dof))
            Tau = np.empty((n, dof))
            nsd = m.nsensordata
            S = np.empty((n, max(nsd, 1)))  # all geomdist readings; min taken after the loop
            qpos, qvel, ctrl = d.qpos, d.qvel, d.ctrl
            bias, passive, sens = d.qfrc_bias, d.qfrc_passive, d.sensordata
            acc = np.empty(dof)
            tmp = np.empty(dof)
            tau = np.empty(dof)
            omask = sim.obstacle_mask
            contact_steps = 0
            step1, step2, mulM = mujoco.mj_step1, mujoco.mj_step2, mujoco.mj_mulM
            for k in range(n):
                step1(m, d)
                Qa[k] = qpos
                S[k, :nsd] = sens
                if d.ncon:
                    con = d.contact
                    g = con.geom
                    if np.any((omask[g[:, 0]] | omask[g[:, 1]]) & (con.dist < 0)):
                        contact_steps += 1
                np.multiply(qpos, kp, out=acc)
                np.multiply(qvel, kd, out=tmp)
                acc += tmp
                np.subtract(FF[k], acc, out=acc)
                mulM(m, d, tau, acc)
                tau += bias
                tau -= passive
                tau *= mask
                Tau[k] = tau
                ctrl[:] = tau
                step2(m, d)
            stats["contact"] += contact_steps
            if n and nsd:
                stats["clear"] = min(stats["clear"], float(S.min()))
            if n:
                stats["sat"] += int(np.count_nonzero(np.any((Tau > sim.ctrl_hi) | (Tau < sim.ctrl_lo), axis=1)))
            chunks_Q.append(Qa)
            chunks_Qd.append(Qd)

        track(Qd1, Vd1, Ad1)
        finfo = None
        if self.fail is not None:
            j = self.fail.joint - 1
            q_now = d.qpos.copy()
            qd_now = d.qvel.copy()
            m.eq_data[sim.eq_ids[j], 0] = q_now[j] - m.qpos0[j]
            d.eq_active[sim.eq_ids[j]] = 1
            mask[j] = 0.0
            kp[j] = 0.0
            kd[j] = 0.0
            traj, finfo = self.escape(self.fail.joint, q_now, qd_now)
            Qd2, Vd2, Ad2 = self._phase2(traj)
            Qd2[:, j] = q_now[j]  # the controller's reference of the locked joint: where it locked
            Vd2[:, j] = 0.0
            Ad2[:, j] = 0.0
            track(Qd2, Vd2, Ad2)
            finfo["locked_value_rad"] = float(q_now[j])
            Qpost = np.vstack([chunks_Q[-1], d.qpos[None]])
            finfo["max_drift_rad"] = float(np.abs(Qpost[:, j] - q_now[j]).max())
        bad = [w.name for w in (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS,
                                mujoco.mjtWarning.mjWARN_BADQVEL) if d.warning[w].number]
        if bad or not np.all(np.isfinite(d.qpos)):
            raise SimulationError(f"simulation: unstable ({', '.join(bad) or 'non-finite qpos'}); "
                                  "the trial has no valid outcome")
        final = d.qpos.copy()
        Q = np.vstack(chunks_Q)
        Qd = np.vstack(chunks_Qd)
        clear0 = self.scene.clearance(self.nom.path[0])  # includes the static (base) geoms
        return _Result(Q, Qd, final, stats["contact"], min(stats["clear"], clear0), stats["sat"],
                       self.lock_step, finfo)

    # ------------------------------------------------------------- kinematic
    def run_kinematic(self) -> _Result:
        Qd1, Vd1, _ = self._segments()
        finfo = None
        parts = [Qd1]
        if self.fail is not None:
            j = self.fail.joint - 1
            q_now, qd_now, _ = self.nom.sample(self.lock_step * self.dt)
            q_now = np.array(q_now)
            traj, finfo = self.escape(self.fail.joint, q_now, np.array(qd_now))
            n2 = steps_for(traj.duration, self.dt)
            Qd2 = traj.sample_steps(self.dt, n2 + 1)[0]
            Qd2[:, j] = q_now[j]  # physically locked
            finfo["locked_value_rad"] = float(q_now[j])
            finfo["max_drift_rad"] = 0.0
            parts.append(Qd2[:-1])
            final = Qd2[-1].copy()
            moving = np.vstack(parts)
            held = self.settle_steps + 1
        else:
            moving = Qd1[: self.n_nom]
            final = self.nom.path[-1].copy()  # the end point, at rest
            held = self.settle_steps + 1
        c_min, n_contact, c_end = step_clearances(self.scene, np.vstack([moving, final[None]]))
        contact = n_contact - int(c_end < 0.0) + (held - 1) * int(c_end < 0.0)
        # the held rows (settle) are the final point; only `held - 1` of them are steps before the end
        Q = np.vstack([moving, np.broadcast_to(final, (held - 1, len(final)))])
        return _Result(Q, Q, final, contact, c_min, 0, self.lock_step, finfo)

    # ------------------------------------------------------------- summary
    def outcome(self, res: _Result, mode: str, record_hz: float, wall0: float) -> Outcome:
        robot, plan = self.robot, self.plan
        pos_err, ori_err = robot.pose_errors(res.final, plan.goal_pose)
        reached = pos_err <= POSITION_TOL_M and ori_err <= ORIENTATION_TOL_RAD
        n = len(res.Q)
        dt = self.dt
        track = float(np.abs(res.Q - res.Qd).max()) if n and mode == "dynamic" else 0.0
        stride = max(1, int(round(1.0 / (record_hz * dt))))
        idx = np.arange(0, n, stride)
        times = np.concatenate([idx * dt, [n * dt]])
        qpos = np.vstack([res.Q[idx], res.final[None]])
        finfo = None
        fail_joint, fail_time = 0, float("nan")
        expected = True
        if self.fail is not None:
            fail_joint = self.fail.joint
            fail_time = res.lock_step * dt
            expected = self.fail.joint in self.tolerant
            finfo = {
                "joint": self.fail.joint,
                "time_s": fail_time,
                "requested_time_s": self.fail.time,
                **res.failure,
            }
            finfo = {k: (float(v) if isinstance(v, (np.floating,)) else v) for k, v in finfo.items()}
        return Outcome(
            reached=bool(reached),
            position_error_m=float(pos_err),
            orientation_error_rad=float(ori_err),
            obstacle_contact_steps=int(res.contact_steps),
            min_clearance_m=float(res.min_clear),
            failure=finfo,
            expected_tolerant=bool(expected),
            max_tracking_error_rad=track,
            mode=mode,
            sim_time_s=float(n * dt),
            wall_time_s=float(_time.perf_counter() - wall0),
            steps=int(n),
            timestep_s=float(dt),
            nominal_duration_s=float(self.nom.duration),
            saturated_steps=int(res.saturated),
            time=times,
            qpos=qpos,
            fail_joint=int(fail_joint),
            fail_time=float(fail_time),
            final_qpos=res.final.copy(),
        )


__all__ = [
    "simulate",
    "Outcome",
    "LockedJointFailure",
    "best_effort_path",
    "nominal_trajectory",
    "nominal_duration",
    "POSITION_TOL_M",
    "ORIENTATION_TOL_RAD",
    "NATURAL_FREQUENCY",
    "SETTLE_TIME_S",
    "MAX_DRIFT_RAD",
    "MODES",
]
