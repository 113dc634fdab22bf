"""One trial: execute a plan in MuJoCo, with an optional failure; did the arm reach the goal?

``simulate(scenario_or_scene, plan, failure=..., rng=..., mode=...)`` runs one trial and
returns an :class:`~fttestbed.sim.outcome.Outcome`. Both modes run on the model's step grid:
the nominal motion up to the failure, the recovery, then the settle time (:data:`SETTLE_TIME_S`),
and report the same fields, so their outcomes compare step for step.

* ``dynamic`` (default): ``mj_step1``/``mj_step2`` with gravity, torque motors and damping;
  the controller (:func:`~.controller.make_controller`) tracks the reference and states its
  tracking-error bound, which the run checks at every step; the outcome says whether the
  plan's certificate covers the run (``execution_certified``, ``docs/nominal_certificate.md``).
* ``kinematic``: ``qpos`` set to the reference rows (no dynamics, tracking error 0), the
  clearance of every step known exactly (:func:`~fttestbed.collision.certify.step_clearances`).
  Fast: meant for campaigns.

The failure is injected through its seam (:mod:`.failure`): at each event step, before its
``mj_step1``, :meth:`~.failure.Failure.apply` acts on the plant; from the detection on the
controller drives the :meth:`~.failure.Failure.driven` joints along
:func:`~.reference.post_lock_reference`. A reused Simulator resumes the nominal run recorded
once (same outcomes, bit for bit); the plant is :mod:`.simulator`, the record :mod:`.outcome`.
"""

from __future__ import annotations

import math
import numbers
import time as _time
import weakref
from dataclasses import dataclass
from enum import StrEnum
from typing import Any, NamedTuple
from collections.abc import Mapping

import numpy as np

from ..collision.certify import step_clearances
from ..collision.scene import Scene
from ..errors import InputError, SimulationError
from ..kinematics.pose import Pose
from ..kinematics.robot import Robot
from ..planning.live_plan import Plan, bind_plan
from ..planning.plan_record import PlanRecord
from ..scenario.format import Scenario
from .controller import (
    DISTURBANCE_SAMPLES,
    NATURAL_FREQUENCY,
    ComputedTorqueController,
    PhaseTracking,
    RecoveryTracking,
    make_controller,
)
from .failure import Failure, resolve_failure
from .outcome import MODES, FailureRecord, Mode, Outcome, Recovery
from .reference import ReferenceContext, post_lock_reference
from .simulator import Simulator, StepRecord, _limit_key, summarize_track
from .timing import (
    DEFAULT_AMAX,
    DEFAULT_VMAX,
    PLAN_ATTRIBUTES,
    Trajectory,
    nominal_trajectory,
    plan_attr,
    steps_for,
)

#: Goal reached when the final position error is at most this [m] ...
POSITION_TOL_M = 2e-3
#: ... and the final orientation error at most this [rad] (0.5 deg).
ORIENTATION_TOL_RAD = math.radians(0.5)
#: Time the final point is held before the pose error is measured [s].
SETTLE_TIME_S = 0.5
#: Rate at which Outcome.qpos is recorded [Hz] (every step if the timestep is longer).
RECORD_HZ = 100.0
#: Largest drift of a locked joint [rad] the lock is required to keep (checked by the tests).
MAX_DRIFT_RAD = 1e-3
#: ``execution_note`` when the failure acted ``steps`` steps before the controller knew of it.
NOTE_UNDETECTED = "the failure went undetected for {steps} steps; the plan's certificate assumes none"
#: ``execution_note`` when a nominal-phase reference row (row clearance minus half the largest
#: row step, ``clearance`` [m]) does not keep the tracking margin ``margin`` [m].
#: ``execution_note`` of a plan run with ``force`` on a scenario it was not made for.
NOTE_FORCED = "the plan was made for other inputs ({why}); its certificate does not cover this scenario"
#: ``execution_note`` when the measured tracking error left the controller's bound.
NOTE_BOUND_EXCEEDED = ("the tracking error of joint {joint} reached {measured:.3g} rad at t = {time:.3f} s, "
                       "above its bound {bound:.3g} rad")
NOTE_NOMINAL_CLEARANCE = ("the nominal reference comes within {clearance:.4g} m of an obstacle, "
                          "less than the tracking margin {margin:.4g} m")


class EscapeStart(StrEnum):
    """How an escape's time scaling starts."""

    VELOCITY = "velocity"
    """From the arm's current velocity projected onto the escape tangent."""
    REST = "rest"
    """From rest."""


#: Escape start choices (the values of :class:`EscapeStart`).
ESCAPE_STARTS = tuple(e.value for e in EscapeStart)


# ====================================================================== the trial
def simulate(
    scenario_or_scene: Any,
    plan: Any,
    failure: Failure | Mapping | str | None = None,
    rng: np.random.Generator | int | None = None,
    mode: str = "dynamic",
    *,
    settle_time: float = SETTLE_TIME_S,
    vmax: object = DEFAULT_VMAX,
    amax: object = DEFAULT_AMAX,
    natural_frequency: float = NATURAL_FREQUENCY,
    record_hz: float = RECORD_HZ,
    escape_start: str = "velocity",
    force: bool = False,
) -> Outcome:
    """Run one trial of ``plan`` in ``scenario_or_scene``; see the module docstring.

    What the trial is judged against (goal pose, obstacles): with a :class:`~fttestbed.Scenario`,
    the *scenario's* goal and scene, after ``plan`` is bound to it by
    :func:`~fttestbed.planning.live_plan.bind_plan` (the CLI's ``--plan`` binding: a plan made for
    other inputs is refused with its one-line InputError unless ``force``; forced, the verdict is
    still against the scenario's goal and the execution is not certified). A Scene or Simulator
    has no goal: the trial is judged against ``plan.goal_pose`` among the scene's obstacles.

    Args:
      scenario_or_scene: a :class:`~fttestbed.Scenario` (bound, see above), a
        :class:`~fttestbed.sim.simulator.Simulator` (reused: pass the same one for repeated
        trials), a :class:`~fttestbed.Scene` (a Simulator is built for this trial and closed
        after it), or another object with ``.scene()`` (or a ``.scene`` attribute).
      plan: a :class:`~fttestbed.Plan`; with a Scene or Simulator also a duck-typed plan:
        ``robot``, ``dof``, ``theta_s`` (dof,), ``goal_pose``, ``nominal_path`` (T, dof),
        ``tolerant_joints`` (1-based), ``escape_path(joint, q_now)`` -> (N, dof) polyline from
        q_now with that joint fixed, ending on the goal pose.
      failure: None (no failure), a :class:`~.failure.Failure` (e.g. a
        :class:`~.failure.LockedJointFailure`), its JSON form ``{"kind": "lock", "joint": j, "time": t}``,
        or ``"random"`` (a lock of a tolerant joint at a time drawn with ``rng``, see
        :meth:`~.failure.LockedJointFailure.random`); :func:`~.failure.resolve_failure`.
      rng: seed or Generator for ``failure="random"``.
      mode: ``"dynamic"`` or ``"kinematic"`` (:class:`Mode`).
      settle_time: hold time at the end before the pose error is measured [s].
      vmax, amax: joint speed [rad/s] and acceleration [rad/s^2] limits of the time scaling.
      natural_frequency: wn of the computed-torque error dynamics [rad/s] (dynamic mode).
      record_hz: rate of the recorded trajectory [Hz].
      escape_start: ``"velocity"`` (escape timing starts from the current velocity projected
        onto the escape tangent) or ``"rest"`` (the escape is commanded from rest).
      force: run a plan made for other inputs than the Scenario (the CLI's ``--force``).
    """
    wall0 = _time.perf_counter()
    if mode not in MODES:
        raise InputError(f"mode: unknown {mode!r}; valid: {', '.join(MODES)}")
    if escape_start not in ESCAPE_STARTS:
        raise InputError(f"escape_start: unknown {escape_start!r}; valid: {', '.join(ESCAPE_STARTS)}")
    for name, v in (("settle_time", settle_time), ("natural_frequency", natural_frequency), ("record_hz", record_hz)):
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v) or v < 0 \
                or (v == 0 and name != "settle_time"):
            bound = ">= 0" if name == "settle_time" else "> 0"
            raise InputError(f"{name}: expected a finite number {bound}, got {v!r}")
    if not isinstance(force, bool):
        raise InputError(f"force: expected True or False, got {force!r}")
    goal_of = None
    binding_note = None
    if isinstance(scenario_or_scene, Scenario):
        plan, binding_note = _bound(plan, scenario_or_scene, force)
        goal_of = scenario_or_scene.goal_pose
    given = scenario_or_scene if isinstance(scenario_or_scene, Simulator) else None
    scene = given.scene if given is not None else _as_scene(scenario_or_scene)
    robot = scene.robot
    for name in PLAN_ATTRIBUTES:
        plan_attr(plan, name)
    if int(plan.dof) != robot.dof or getattr(plan.robot, "name", robot.name) != robot.name:
        raise SimulationError(
            f"plan: robot {getattr(plan.robot, 'name', '?')!r} with {plan.dof} joints does not match the scene's "
            f"robot {robot.name!r} with {robot.dof}"
        )
    goal = plan.goal_pose
    if not isinstance(goal, Pose):
        raise SimulationError(f"plan.goal_pose: expected a fttestbed.Pose, got {type(goal).__name__}")
    nom, tolerant = _checked_plan(given, scene, plan, vmax, amax)
    fail = resolve_failure(failure, plan, rng, nom.duration)
    if fail is not None:
        _check_failure(fail, tolerant, robot, nom.duration, Mode(mode), float(scene.model.opt.timestep))
    trial = _Trial(scene, plan, nom, tolerant, fail, vmax, amax, settle_time, EscapeStart(escape_start),
                   goal if goal_of is None else goal_of, binding_note)
    if mode == Mode.KINEMATIC:  # no dynamics: the compiled simulation model is not needed
        res = trial.run_kinematic(given)
    elif given is not None:
        res = trial.run_dynamic(given, float(natural_frequency))
    else:
        with Simulator(scene, sensors=False) as sim:
            res = trial.run_dynamic(sim, float(natural_frequency))
    return trial.outcome(res, Mode(mode), float(record_hz), wall0)


#: Bindings of plans to scenarios already checked: plan -> {(id(scenario), force): (weak scenario
#: reference, bound plan or None for the plan itself, note)}; plans and scenarios are frozen, so
#: a binding holds while both live.
_BINDINGS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _bound(plan: Any, scenario: Scenario, force: bool) -> tuple[Plan, str | None]:
    """(``plan`` bound to ``scenario`` by :func:`~fttestbed.planning.live_plan.bind_plan`, the
    execution note of a forced binding or None), remembered per plan and scenario object."""
    if not isinstance(plan, PlanRecord):
        raise InputError(f"plan: a Scenario binds a fttestbed.Plan (ft.plan or Plan.load), got {type(plan).__name__}; "
                         "valid: a Plan, or pass scenario.scene() to judge a duck-typed plan against its own goal")
    memo = _BINDINGS.setdefault(plan, {})
    key = (id(scenario), force)
    hit = memo.get(key)
    if hit is not None and hit[0]() is scenario:
        if hit[1] is not None:
            return hit[1], hit[2]
        assert isinstance(plan, Plan)  # only a live Plan is its own binding (bind_plan)
        return plan, hit[2]
    bound, warnings = bind_plan(plan, scenario, "plan", force=force)
    note = NOTE_FORCED.format(why=warnings[0].split("; re-plan")[0]) if warnings else None
    # the plan itself is not kept in its own entry's value (a weak key must not be held by it)
    memo[key] = (weakref.ref(scenario), None if bound is plan else bound, note)
    return bound, note


class _CheckedPlan(NamedTuple):
    """A frozen plan whose arrays :func:`_checked_plan` validated on a Simulator (its memo entry)."""

    plan: Plan
    scene: Scene
    limits: tuple  # (vmax, amax) as compared by Simulator.nominal_trajectory
    nom: Trajectory
    tolerant: tuple[int, ...]


def _frozen(plan: Any) -> bool:
    """``plan`` cannot change between trials: exactly a :class:`~fttestbed.planning.live_plan.Plan`
    (a frozen dataclass: ``nominal_path`` is a row of ``surface_paths``) whose arrays are read-only."""
    return type(plan) is Plan and not (plan.surface_paths.flags.writeable or plan.theta_s.flags.writeable)


def _checked_plan(given: Simulator | None, scene: Scene, plan: Any, vmax: object,
                  amax: object) -> tuple[Trajectory, tuple[int, ...]]:
    """(nominal trajectory, tolerant joints (1-based)) of ``plan`` after checking its nominal
    path, ``theta_s`` and that the path starts there.

    On a Simulator, a frozen plan (:func:`_frozen`) that passed these checks is remembered with
    the limits for the current nominal trajectory (:meth:`Simulator.memo`): the same plan object
    with the same limits is not checked again (nothing those checks read can have changed)."""
    key = None
    if given is not None and _frozen(plan):
        key = ("checked plan", id(plan))  # the entry holds the plan: its id is not reused meanwhile
        limits = (_limit_key(vmax), _limit_key(amax))
        hit = given.recall(key)
        if hit is not None and hit.plan is plan and hit.scene is scene and hit.limits == limits:
            return hit.nom, hit.tolerant
    nom = given.nominal_trajectory(plan, vmax, amax) if given is not None else nominal_trajectory(plan, vmax, amax)
    theta_s = scene.robot.check_q(plan.theta_s, "plan.theta_s")
    if np.abs(nom.path[0] - theta_s).max() > 1e-9:
        raise SimulationError("plan.nominal_path: does not start at plan.theta_s "
                              f"(gap {np.abs(nom.path[0] - theta_s).max():.3g} rad)")
    tolerant = tuple(int(j) for j in plan.tolerant_joints)
    if key is not None and given is not None:  # after nominal_trajectory: lives as long as this nominal trajectory
        given.memo(key, lambda: _CheckedPlan(plan, scene, limits, nom, tolerant))
    return nom, tolerant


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


def _check_failure(f: Failure, tol: tuple[int, ...], robot: Robot, duration: float, mode: Mode, dt: float) -> None:
    """``f`` hits a joint of ``robot`` within the nominal motion (``tol``: the tolerant joints),
    and ``mode`` can execute it (kinematic: a kind that fixes its joint at its one event)."""
    if not 1 <= f.joint <= robot.dof:
        crit = tuple(j for j in range(1, robot.dof + 1) if j not in tol)
        raise SimulationError(
            f"failure.joint: {f.joint} is not a joint of {robot.name!r}; valid: 1..{robot.dof} "
            f"(tolerant: {', '.join(map(str, tol)) or 'none'}; critical: {', '.join(map(str, crit)) or 'none'})"
        )
    if f.time > duration + 1e-9:
        raise SimulationError(
            f"failure.time: {f.time:g} s is after the end of the nominal motion; "
            f"valid: 0 <= time <= {duration:.6g} s"
        )
    if mode == Mode.KINEMATIC and (not f.kinematic or len(f.event_steps(dt)) != 1):
        raise InputError(f"failure: kind {f.kind!r} cannot be executed kinematically; valid: mode='dynamic'")


@dataclass
class _Result:
    # qpos at the start of each step (n, dof): the stacked pieces (n_i, dof), then `held` rows equal to `final`
    rows: tuple[np.ndarray, ...]
    held: int
    Qd: np.ndarray | None  # (n, dof) desired qpos in dynamic mode (rows is then one piece); None in kinematic mode
    final: np.ndarray  # (dof,) state after the last step (a fresh array, not a view)
    contact_steps: int
    min_clear: float
    saturated: int
    lock_step: int | None
    failure: dict | None  # the FailureRecord fields measured by the run
    bound: np.ndarray | None  # (dof,) per-joint tracking-error bound [rad] (controller.tracking_error_bound); None: 0
    escape_rows: np.ndarray | None = None  # (n2, dof) reference after the lock (dynamic mode)
    escape_clear_lb: float = -math.inf  # lower bound [m] on the clearance of every escape row
    nominal: _NominalCheck | None = None  # the phase-1 reference rows to certify (dynamic mode)
    undetected: int = 0  # steps between the failure's onset and its detection


class _NominalReference:
    """The nominal phase's reference rows (n = motion + settle steps) on a Simulator
    (:meth:`Simulator.memo`): the largest row step up to each row, evaluated when built, and
    each row's exact clearance, evaluated once, on the first :meth:`min_clearance` call."""

    def __init__(self, scene: Scene, rows: np.ndarray):
        self.scene, self.rows = scene, rows  # rows: (n, dof) [rad]
        n = len(rows)
        self.step = np.zeros(n)
        """(n,) largest ``joint_distance`` [m] between consecutive rows among rows 0..k."""
        if n > 1:
            np.maximum.accumulate(scene.robot.joint_distance(rows[1:], rows[:-1]), out=self.step[1:])
        self._low: np.ndarray | None = None  # (n,) smallest exact clearance of rows 0..k [m]

    def min_clearance(self, k: int) -> float:
        """Smallest clearance [m] of rows 0..k-1 (``Scene.clearance_many``, exact)."""
        if self._low is None:
            self._low = np.minimum.accumulate(self.scene.clearance_many(self.rows))
        return float(self._low[k - 1])


class _NominalCheck(NamedTuple):
    """The phase-1 reference rows 0..rows-1 of a trial, to certify against the tracking margin."""

    reference: _NominalReference
    rows: int  # number of phase-1 reference rows (>= 1)
    clear_lb: float  # lower bound [m] on their clearance (executed clearance minus the w-gap)


class _NominalRun(NamedTuple):
    """The nominal phase of a plan simulated once on a Simulator (n = motion + settle steps)."""

    desired: np.ndarray  # (n, dof) reference positions [rad]
    qpos: np.ndarray  # (n, dof) qpos at the start of each step [rad]
    record: StepRecord  # per-step bias, contact flag, integration state, torque
    low: np.ndarray  # (n,) smallest clearance of rows 0..k [m] (every row evaluated)
    # (n,) lower bound [m] on the smallest clearance of reference rows 0..k: the prefix minimum
    # of each executed row's clearance minus joint_distance(reference row, executed row)
    desired_low: np.ndarray
    accel: np.ndarray | None = None  # (dof,) peak commanded |qacc| [rad/s^2] of the whole phase, or None


class _Trial:
    """One trial of a plan: the step grid, the two phases (nominal up to the lock, recovery)."""

    def __init__(self, scene: Scene, plan: Any, nom: Trajectory, tolerant: tuple[int, ...],
                 fail: Failure | None, vmax: object, amax: object, settle_time: float,
                 escape_start: EscapeStart, goal: Pose, binding_note: str | None = None):
        self.scene, self.robot, self.plan = scene, scene.robot, plan
        self.goal = goal
        """The pose the trial is judged against (the scenario's, else the plan's)."""
        self.binding_note = binding_note
        self.nom, self.fail = nom, fail
        self.vmax, self.amax = vmax, amax
        self.dt = float(scene.model.opt.timestep)
        self.settle_steps = steps_for(float(settle_time), self.dt)
        self.escape_start = escape_start
        self.tolerant = tolerant
        self.events = () if fail is None else fail.event_steps(self.dt)
        """Steps at which the failure acts on the plant (the last: its detection)."""
        self.lock_step = self.events[0] if self.events else None
        """The failure's onset step (None without a failure)."""
        self.n_nom = steps_for(nom.duration, self.dt)
        self.ctx = ReferenceContext(plan, self.dt, self.settle_steps, vmax, amax, str(escape_start))
        """What the reference after the failure needs."""

    def _segments(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired (q, qd, qdd) arrays of the first phase (nominal up to the lock or the end)."""
        return self._nominal_rows(self.n_nom + self.settle_steps if self.lock_step is None else self.lock_step)

    def _nominal_rows(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired (q, qd, qdd), each (n, dof), of the nominal phase's steps 0..n-1."""
        Q, V, A = self.nom.sample_steps(self.dt, n)
        assert V is not None and A is not None  # derivatives=True
        return Q, V, A

    # ------------------------------------------------------------- dynamic
    def _nominal_run(self, sim: Simulator, wn: float) -> _NominalRun | None:
        """The whole nominal phase (motion + settle) of this plan on ``sim``, simulated once per
        Simulator and nominal trajectory (:meth:`Simulator.memo`); None if it went unstable."""

        def build() -> _NominalRun | None:
            n = self.n_nom + self.settle_steps
            d = sim.reset()
            d.qpos[:] = self.nom.path[0]
            d.qvel[:] = 0.0
            Qd, Vd, Ad = self._nominal_rows(n)
            rec = StepRecord.empty(n, self.robot.dof, sim.state_size())
            controller = make_controller(sim.model, wn, arm=sim.arm)
            run = sim.track(controller, Qd, Vd, Ad, record=rec)
            if sim.unstable() or not np.all(np.isfinite(d.qpos)):
                return None
            peak = controller.accel_peak
            accel = None if peak is None else peak.copy()
            if not n:
                return _NominalRun(Qd, run.qpos, rec, np.zeros(0), np.zeros(0), accel)
            clear = self.scene.clearance_many(run.qpos)
            # clearance is 1-Lipschitz in joint_distance (collision.certify)
            ref_lb = clear - self.robot.joint_distance(Qd, run.qpos)
            return _NominalRun(Qd, run.qpos, rec, np.minimum.accumulate(clear), np.minimum.accumulate(ref_lb), accel)

        return sim.memo(("dynamic", float(wn), self.n_nom + self.settle_steps), build)

    def _nominal_reference(self, sim: Simulator, Qd: np.ndarray) -> _NominalReference:
        """The :class:`_NominalReference` of the whole nominal phase, once per Simulator and
        nominal trajectory; ``Qd``: its rows, ``nom.sample_steps(dt, n_nom + settle_steps)[0]``."""
        return sim.memo(("nominal reference", self.n_nom + self.settle_steps),
                        lambda: _NominalReference(self.scene, Qd))

    def _kinematic_rows(self, sim: Simulator | None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
        """(rows (n_nom + 1, dof) [rad], prefix min clearance (n_nom,) [m], prefix count of rows in
        contact (n_nom,), velocities (n_nom + 1, dof) [rad/s]) of the nominal motion at steps
        0..n_nom, evaluated once per Simulator and nominal trajectory; None without a Simulator."""
        if sim is None:
            return None

        def build() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
            Q, V, _ = self.nom.sample_steps(self.dt, self.n_nom + 1)
            assert V is not None  # derivatives=True
            c = self.scene.clearance_many(Q[:-1]) if self.n_nom else np.zeros(0)
            low = np.minimum.accumulate(c) if len(c) else c
            return Q, low, np.cumsum(c < 0.0), V

        return sim.memo(("kinematic", self.n_nom), build)

    @staticmethod
    def _phase_accel(controller: ComputedTorqueController, cached: _NominalRun | None) -> np.ndarray | None:
        """(dof,) peak commanded |qacc| [rad/s^2] of phase 1 so far: the controller's, with the
        recorded nominal run's (its whole phase: at least the resumed prefix) when resumed."""
        peak = controller.accel_peak
        if peak is None:
            return None
        if cached is not None and cached.accel is not None:
            return np.maximum(peak, cached.accel)
        return peak.copy()

    def run_dynamic(self, sim: Simulator, wn: float) -> _Result:
        dt = self.dt
        L = self.lock_step or 0
        cached = self._nominal_run(sim, wn) if L else None  # L: a failure after step 0
        prefix_clear = None
        if cached is not None:  # resume the run simulated once at the lock step
            d = sim.restore(cached.record.state[L - 1])
            controller = make_controller(sim.model, wn, arm=sim.arm)
            Qd1 = cached.desired[:L]
            runs = [summarize_track(cached.qpos[:L], int(np.count_nonzero(cached.record.contact[:L])),
                                    cached.record.tau[:L], sim.ctrl_lo, sim.ctrl_hi)]
            prefix_clear = float(cached.low[L - 1])
        else:
            d = sim.reset()
            controller = make_controller(sim.model, wn, arm=sim.arm)
            d.qpos[:] = self.nom.path[0]
            d.qvel[:] = 0.0
            Qd1, Vd1, Ad1 = self._segments()
            runs = [sim.track(controller, Qd1, Vd1, Ad1)]
        desired = [Qd1]
        finfo = None
        recovery = None
        escape_rows = None
        undetected = 0
        accel1 = None
        if self.fail is not None:
            # at the last step (the torque check's estimate)
            bias = cached.record.bias[L - 1].copy() if cached is not None else d.qfrc_bias - d.qfrc_passive
            step = self.events[0]
            for e in self.events:  # the plant's events; the controller learns of the failure at the last
                if e > step:  # undetected: the controller keeps tracking the nominal reference
                    Qm, Vm, Am = self._nominal_rows(e)
                    runs.append(sim.track(controller, Qm[step:], Vm[step:], Am[step:]))
                    desired.append(Qm[step:])
                    bias = d.qfrc_bias - d.qfrc_passive
                    undetected += e - step
                    step = e
                self.fail.apply(sim, e)
            q_now = d.qpos.copy()
            qd_now = d.qvel.copy()
            fixed = self.fail.fixed_joint(q_now)
            j = fixed.joint0
            accel1 = self._phase_accel(controller, cached)  # before the recovery feeds the controller
            controller.drive(self.fail.driven(self.robot.dof))
            controller.start_recovery()
            ref = post_lock_reference(self.ctx, fixed, q_now, qd_now, controller=controller, bias=bias)
            assert ref.qd is not None and ref.qdd is not None and ref.mass is not None and ref.coupling is not None
            runs.append(sim.track(controller, ref.q, ref.qd, ref.qdd))
            desired.append(ref.q)
            escape_rows = ref.q
            finfo = ref.failure_fields()
            Qpost = np.vstack([runs[-1].qpos, d.qpos[None]])
            drift = float(np.abs(Qpost[:, j] - fixed.value).max())
            finfo["max_drift_rad"] = drift
            minv2 = None
            if controller.disturbed("recovery"):  # the reduced inertia the friction acts through
                rows = ref.q[::max(1, -(-len(ref.q) // DISTURBANCE_SAMPLES))]
                minv2 = controller.arm.inverse_mass_envelope(np.vstack([rows, ref.q[-1:]]), fixed0=j)
            recovery = RecoveryTracking(j, drift, ref.coupling, ref.mass,
                                        runs[-1].clipped if runs[-1].saturated_steps else None, minv2)
        bad = sim.unstable()
        if bad or not np.all(np.isfinite(d.qpos)):
            raise SimulationError(f"simulation: unstable ({', '.join(bad) or 'non-finite qpos'}); "
                                  "the trial has no valid outcome")
        final = d.qpos.copy()
        if self.fail is None:
            accel1 = self._phase_accel(controller, cached)
        minv1 = None
        if controller.disturbed("nominal"):  # the inertia a disturbance acts through, once per nominal path
            arm = controller.arm
            minv1 = sim.memo(("inverse mass", "nominal"), lambda: arm.inverse_mass_envelope(self.nom.path))
        nominal_phase = PhaseTracking(runs[0].clipped if runs[0].saturated_steps else None, self.nom.path[0],
                                      minv1, accel1)
        bound = controller.tracking_bound(self.nom.amax, dt, nominal_phase, recovery).per_joint
        Q = np.vstack([r.qpos for r in runs])
        Qd = np.vstack(desired)
        if prefix_clear is not None:  # rows before the lock: known exactly; the rest as usual
            Q2 = runs[-1].qpos if len(runs) == 2 else np.vstack([r.qpos for r in runs[1:]])
            min_clear = step_clearances(self.scene, Q2, known_min=prefix_clear)[0] if len(Q2) else prefix_clear
        else:
            min_clear = step_clearances(self.scene, Q)[0] if len(Q) else float("inf")
        clear0 = sim.memo(("clearance0",), lambda: self.scene.clearance(self.nom.path[0]))  # with the base
        nominal = None
        if len(Qd1) and (len(self.scene.obstacle_geom_ids) or self.scene.floor):  # phase-1 reference rows
            if cached is not None:
                nref = self._nominal_reference(sim, cached.desired)
                nominal = _NominalCheck(nref, L, float(cached.desired_low[L - 1]))
            else:  # the executed rows keep min_clear: reference row k keeps min_clear - w(Qd_k, Q_k)
                gap = float(self.robot.joint_distance(Qd1, runs[0].qpos).max())
                nref = self._nominal_reference(sim, Qd1) if self.fail is None else _NominalReference(self.scene, Qd1)
                nominal = _NominalCheck(nref, len(Qd1), float(min_clear) - gap)
        escape_lb = -math.inf
        if escape_rows is not None and len(escape_rows):
            # every executed row k keeps min_clear, and clearance is 1-Lipschitz in joint_distance
            # (collision.certify): reference row k keeps min_clear - w(E_k, Q_k)
            gap = float(self.robot.joint_distance(escape_rows, runs[-1].qpos).max())
            escape_lb = float(min_clear) - gap
        return _Result((Q,), 0, Qd, final, sum(r.contact_steps for r in runs), min(min_clear, clear0),
                       sum(r.saturated_steps for r in runs), self.lock_step, finfo, bound, escape_rows, escape_lb,
                       nominal, undetected)

    # ------------------------------------------------------------- kinematic
    def run_kinematic(self, sim: Simulator | None = None) -> _Result:
        rows = self._kinematic_rows(sim) if self.fail is not None else None
        L = self.lock_step or 0
        Qd1 = rows[0][:min(L, self.n_nom)] if rows is not None else self._segments()[0]
        finfo = None
        held = self.settle_steps + 1
        moving: tuple[np.ndarray, ...]
        if self.fail is not None:
            if rows is not None and L <= self.n_nom:  # the same numbers as nom.sample(L * dt) (elementwise arithmetic)
                q_now, qd_now = rows[0][L], rows[3][L]
            else:
                q_now, qd_now, _ = self.nom.sample(L * self.dt)
            ref = post_lock_reference(self.ctx, self.fail.fixed_joint(q_now), q_now, qd_now, derivatives=False)
            Qd2 = ref.q
            finfo = ref.failure_fields()
            finfo["max_drift_rad"] = 0.0
            moving = (Qd1, Qd2[:-1])
            final = Qd2[-1].copy()
        else:
            moving = (Qd1[: self.n_nom],)
            final = self.nom.path[-1].copy()  # the end point, at rest
        if rows is not None:  # rows before the lock: known exactly; the escape as usual
            # Qd2 = escape rows + final; with the prefix's exact minimum as the known minimum
            known = float(rows[1][L - 1]) if L else math.inf
            c_min, n_contact, c_end = step_clearances(self.scene, Qd2, known_min=known)
            if L:
                n_contact += int(rows[2][L - 1])
        else:
            c_min, n_contact, c_end = step_clearances(self.scene, np.vstack([*moving, final[None]]))
        contact = n_contact - int(c_end < 0.0) + (held - 1) * int(c_end < 0.0)
        # the held rows (settle) are the final point; only `held - 1` of them are steps before the end
        # no tracking error (bound None)
        return _Result(moving, held - 1, None, final, contact, c_min, 0, self.lock_step, finfo, None)

    # ------------------------------------------------------------- summary
    def _certificate(self, res: _Result, record: FailureRecord | None, margin: float, cert_margin: float,
                     exceeded: str | None = None) -> str | None:
        """None if the plan's certificate covers this execution, else why not
        (docs/nominal_certificate.md); ``exceeded``: :func:`_bound_exceeded`'s note."""
        if self.binding_note is not None:
            return self.binding_note
        if record is not None and record.recovery != Recovery.ESCAPE_PATH:
            return "the recovery is best effort, not the plan's escape"
        if res.undetected:
            return NOTE_UNDETECTED.format(steps=res.undetected)
        if res.saturated:
            return f"torque saturated in {res.saturated} steps"
        if exceeded is not None:
            return exceeded
        if margin > cert_margin:
            return f"tracking margin {margin:.4g} m exceeds the plan's certified margin {cert_margin:.4g} m"
        nominal = res.nominal
        if nominal is not None:  # the phase-1 reference rows (dynamic mode, with obstacles)
            step = float(nominal.reference.step[nominal.rows - 1])
            if nominal.clear_lb - 0.5 * step < margin:  # the cheap bound fails: the rows' exact clearance
                c = nominal.reference.min_clearance(nominal.rows)
                if c - 0.5 * step < margin:
                    return NOTE_NOMINAL_CLEARANCE.format(clearance=c - 0.5 * step, margin=margin)
        if res.escape_rows is not None and len(res.escape_rows) > 1 and (
                len(self.scene.obstacle_geom_ids) or self.scene.floor):
            E = res.escape_rows
            step = float(self.robot.joint_distance(E[1:], E[:-1]).max())
            if res.escape_clear_lb - 0.5 * step >= margin:
                return None  # the executed rows' clearance already bounds the reference's
            c = step_clearances(self.scene, E)[0]
            if c - 0.5 * step < margin:
                return (f"the reference after the lock comes within {c - 0.5 * step:.4g} m of an obstacle, "
                        f"less than the tracking margin {margin:.4g} m")
        return None

    def outcome(self, res: _Result, mode: Mode, record_hz: float, wall0: float) -> Outcome:
        robot, plan = self.robot, self.plan
        pos_err, ori_err = robot.pose_errors(res.final, self.goal)
        reached = pos_err <= POSITION_TOL_M and ori_err <= ORIENTATION_TOL_RAD
        n = sum(len(r) for r in res.rows) + res.held
        dt = self.dt
        track = 0.0
        exceeded = None
        if n and mode == Mode.DYNAMIC and res.Qd is not None:
            E = np.abs(res.rows[0] - res.Qd)  # (steps, dof) measured tracking error [rad]
            track = float(E.max())
            if res.bound is not None:
                exceeded = _bound_exceeded(E, res.bound, dt)
        stride = max(1, int(round(1.0 / (record_hz * dt))))
        k = len(range(0, n, stride))  # recorded steps
        times = np.empty(k + 1)
        np.multiply(np.arange(0, n, stride), dt, out=times[:k])  # step index x dt
        times[k] = n * dt
        qpos = _recorded(res.rows, res.final, stride, k)
        record = None
        fail_joint, fail_time = 0, float("nan")
        expected = True
        if self.fail is not None:
            assert res.lock_step is not None and res.failure is not None  # a failure was run
            fail_joint = self.fail.joint
            fail_time = res.lock_step * dt
            expected = self.fail.joint in self.tolerant
            record = FailureRecord.of(self.fail, float(fail_time), res.failure)
        if res.bound is None:  # a zero bound: margin sum_i R_i * 0 = 0 (R finite, >= 0)
            bound = margin = 0.0
        else:
            bound = float(res.bound.max()) if len(res.bound) else 0.0
            margin = float(res.bound @ robot.lipschitz)
        cert_margin = float(getattr(plan, "margin_m", self.scene.margin))
        note = self._certificate(res, record, margin, cert_margin, exceeded)
        certified = note is None
        no_obstacles = len(self.scene.obstacle_geom_ids) == 0 and not self.scene.floor
        min_clear = None if no_obstacles or not math.isfinite(res.min_clear) else float(res.min_clear)
        return Outcome(
            reached=bool(reached),
            position_error_m=float(pos_err),
            orientation_error_rad=float(ori_err),
            obstacle_contact_steps=int(res.contact_steps),
            min_clearance_m=min_clear,
            failure=record,
            expected_tolerant=bool(expected),
            max_tracking_error_rad=track,
            tracking_error_bound_rad=bound,
            tracking_margin_m=margin,
            certified_margin_m=cert_margin,
            execution_certified=bool(certified),
            execution_note=note,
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
            final_qpos=res.final,
            tolerant_joints=self.tolerant,
        )


def _bound_exceeded(E: np.ndarray, bound: np.ndarray, dt: float) -> str | None:
    """None if the measured errors ``E`` (n, dof) [rad] stay within the per-joint ``bound``
    (dof,) [rad] at every step, else :data:`NOTE_BOUND_EXCEEDED` at the first step (of timestep
    ``dt`` [s]) that leaves it, naming its joint (1-based) with the largest excess."""
    over = E > bound
    if not over.any():
        return None
    k = int(np.argmax(over.any(axis=1)))
    i = int(np.argmax(np.where(over[k], E[k] - bound, -np.inf)))
    return NOTE_BOUND_EXCEEDED.format(joint=i + 1, measured=float(E[k, i]), time=k * dt, bound=float(bound[i]))


def _recorded(pieces: tuple[np.ndarray, ...], final: np.ndarray, stride: int, k: int) -> np.ndarray:
    """(k + 1, dof) rows 0, stride, ..., (k - 1) stride of the steps (the stacked ``pieces``,
    (n_i, dof) each, then rows equal to ``final``), then ``final``: copied, never stacked whole."""
    out = np.empty((k + 1, len(final)))
    i = start = 0  # rows written; index in the next piece of its first row to keep
    for P in pieces:
        if start < len(P):
            kept = P[start::stride]
            out[i:i + len(kept)] = kept
            i += len(kept)
        start = (start - len(P)) % stride
    out[i:] = final  # the held rows kept, and the final point
    return out


__all__ = [
    "simulate",
    "EscapeStart",
    "ESCAPE_STARTS",
    "POSITION_TOL_M",
    "ORIENTATION_TOL_RAD",
    "SETTLE_TIME_S",
    "RECORD_HZ",
    "MAX_DRIFT_RAD",
    "NOTE_BOUND_EXCEEDED",
    "NOTE_FORCED",
    "NOTE_NOMINAL_CLEARANCE",
    "NOTE_UNDETECTED",
]
