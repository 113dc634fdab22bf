"""Time parameterization and MuJoCo execution of plans (fttestbed.timing, fttestbed.simulate).

The plans here are a small fake (``FakePlan``): a straight joint-space line between two IK
solutions of a pose pair, and escapes made by Newton continuation with the failed joint held
(``newton_project(..., fixed=j)`` on poses interpolated toward the goal). The real planner's
plans have the same duck-typed interface.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

import fttestbed as ft
from fttestbed.collision.certify import step_clearances
from fttestbed.kinematics.ik import newton_project, solve_ik
from fttestbed.sim.failure import LockedJointFailure
from fttestbed.sim.timing import DEFAULT_AMAX, DEFAULT_VMAX, nominal_duration, time_parameterize
from fttestbed.sim.trial import MAX_DRIFT_RAD, ORIENTATION_TOL_RAD, POSITION_TOL_M, SETTLE_TIME_S

#: Bound on the dynamic tracking error [rad]. Justification: the PA-10's Lipschitz radii
#: (Robot.lipschitz) sum to 5.67 m/rad, so 1e-3 rad on every joint moves any robot point by at
#: most 5.7 mm, within the planner's default 10 mm safety margin (PlannerOptions.margin_m): a
#: plan certified with that margin stays collision free while tracked within this bound.
#: Measured: ~1e-4 rad without a failure; right after a lock ~2e-3 rad here and up to ~6e-3
#: rad on planner plans (the escape may leave in another direction than the arm was moving).
TRACKING_BOUND_NOMINAL = 1e-3
TRACKING_BOUND_FAILURE = 1e-2


class FakePlan:
    """Straight nominal line theta_s -> q_goal; escapes by fixed-joint Newton continuation."""

    def __init__(self, robot, theta_s, goal, q_goal, n=40, tolerant=(1, 3, 5, 6, 7), refuse=()):
        self.robot = robot
        self.dof = robot.dof
        self.theta_s = np.asarray(theta_s, dtype=float)
        self.goal_pose = goal
        self.nominal_path = np.linspace(self.theta_s, q_goal, n)
        self.tolerant_joints = tuple(tolerant)
        self.critical_joints = tuple(j for j in range(1, robot.dof + 1) if j not in tolerant)
        self.margin_m = 0.0
        self.refuse = tuple(refuse)  # tolerant joints whose escape "fails" (PlanningError)
        self.calls = []

    def escape_path(self, joint, q_now, steps=20):
        self.calls.append((joint, np.array(q_now)))
        if joint not in self.tolerant_joints or joint in self.refuse:
            raise ft.PlanningError(f"joint: {joint} has no escape in this fake plan")
        j = joint - 1
        q = np.array(q_now, dtype=float)
        x0 = self.robot.forward(q)
        slerp = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([x0.rotation, self.goal_pose.rotation])))
        out = [q.copy()]
        for a in np.linspace(0.0, 1.0, steps + 1)[1:]:
            pose = ft.Pose((1 - a) * x0.position + a * self.goal_pose.position, slerp(a).as_matrix())
            q, res, _ = newton_project(self.robot, q, pose, fixed=j, max_iter=50)
            out.append(q.copy())
        if res > 1e-9:
            raise ft.PlanningError(f"fake escape for joint {joint} did not converge ({res:.2g})")
        return np.array(out)


@pytest.fixture(scope="module")
def pose_pair(pa10):
    qs = pa10.home.copy()
    xs = pa10.forward(qs)
    goal = ft.Pose(xs.position + np.array([0.15, 0.2, -0.1]),
                   Rotation.from_rotvec([0.2, -0.1, 0.3]).as_matrix() @ xs.rotation)
    ik = solve_ik(pa10, goal, qs)
    assert ik.success
    return qs, goal, ik.q


@pytest.fixture(scope="module")
def plan(pa10, pose_pair):
    qs, goal, qg = pose_pair
    return FakePlan(pa10, qs, goal, qg)


@pytest.fixture(scope="module")
def free_scene(pa10):
    return ft.Scene(pa10, [])


# ============================================================================ timing
def test_timing_straight_line_is_time_optimal_trapezoid():
    P = np.array([[0.0] * 7, [1.0, -0.5, 0.3, 0.2, 0.0, 0.1, 2.0]])
    tr = time_parameterize(P, 1.0, 2.0)
    # the largest joint move (2 rad) at 1 rad/s with 2 rad/s^2 ramps: 2/1 + 1/2 = 2.5 s (up to
    # the phase-plane grid: the ramp ends between two grid points)
    assert tr.duration == pytest.approx(2.5, rel=1e-4) and tr.duration >= 2.5
    t = np.linspace(0.0, tr.duration, 5001)
    q, qd, qdd = tr.sample(t)
    assert np.array_equal(q[0], P[0]) and np.array_equal(q[-1], P[-1])
    assert np.abs(qd[0]).max() == 0.0 and np.abs(qd[-1]).max() == 0.0
    assert np.abs(qd).max() <= 1.0 + 1e-9
    assert np.abs(qdd).max() <= 2.0 + 1e-9
    # on the straight line every joint moves proportionally
    ratio = (q - P[0]) / (P[1] - P[0] + (P[1] == P[0]))
    assert np.ptp(ratio[:, [0, 1, 2, 3, 5, 6]], axis=1).max() < 1e-9


def test_timing_polyline_limits_continuity_and_constant_coordinate():
    rng = np.random.default_rng(3)
    steps = rng.normal(0.0, 0.05, (120, 7)).cumsum(axis=0) * 0.2 + np.linspace(0, 1, 120)[:, None]
    P = np.vstack([np.zeros(7), steps])
    P[:, 2] = 0.7  # a locked coordinate must stay exactly constant
    P[0, 2] = 0.7
    vmax = np.array([1.0, 1.0, 2.0, 2.0, 3.0, 3.0, 3.0])
    amax = np.array([2.0, 2.0, 4.0, 4.0, 6.0, 6.0, 6.0])
    tr = time_parameterize(P, vmax, amax)
    t = np.linspace(0.0, tr.duration, 40001)
    q, qd, qdd = tr.sample(t)
    assert np.all(np.abs(qd) <= vmax * (1 + 1e-9))
    assert np.all(np.abs(qdd) <= amax * (1 + 1e-9))
    assert np.all(q[:, 2] == 0.7)
    assert np.array_equal(q[0], P[0]) and np.array_equal(q[-1], P[-1])
    # position and velocity continuous: finite differences match the sampled velocity
    h = t[1] - t[0]
    fd = np.diff(q, axis=0) / h
    assert np.abs(fd - 0.5 * (qd[1:] + qd[:-1])).max() < 1e-3
    assert np.abs(np.diff(qd, axis=0)).max() < amax.max() * h * 1.01
    # every vertex is visited (the PCHIP curve interpolates the polyline)
    fine_q, _, _ = tr.sample(np.linspace(0.0, tr.duration, 200001))
    dmin = np.array([np.abs(fine_q - p).max(axis=1).min() for p in P[::10]])
    assert dmin.max() < 2e-3


def test_timing_start_velocity_single_point_and_bad_input():
    P = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    tr = time_parameterize(P, 1.0, 2.0, start_velocity=[0.5, 0.5, 0.5])
    _, qd0, _ = tr.sample(0.0)
    assert np.allclose(qd0, 0.5)
    tr_rest = time_parameterize(P, 1.0, 2.0)
    assert tr.duration < tr_rest.duration
    one = time_parameterize(np.ones((3, 4)))  # all vertices equal: a point
    assert one.duration == 0.0
    q, qd, _ = one.sample([0.0, 1.0])
    assert np.array_equal(q, np.ones((2, 4))) and not qd.any()
    with pytest.raises(ft.InputError, match="path"):
        time_parameterize(np.zeros(3))
    with pytest.raises(ft.InputError, match="vmax"):
        time_parameterize(P, vmax=-1.0)
    with pytest.raises(ft.InputError, match="amax"):
        time_parameterize(P, amax=[1.0, 2.0])
    with pytest.raises(ft.InputError, match="finite"):
        time_parameterize(np.array([[0.0, np.nan], [1.0, 1.0]]))


# ============================================================================ simulate
def test_no_failure_dynamic_reaches_goal(free_scene, plan):
    out = ft.simulate(free_scene, plan)
    assert out.mode == "dynamic" and out.failure is None and out.expected_tolerant
    assert out.reached
    assert out.position_error_m < POSITION_TOL_M and out.orientation_error_rad < ORIENTATION_TOL_RAD
    assert 0.0 < out.max_tracking_error_rad < TRACKING_BOUND_NOMINAL
    assert out.obstacle_contact_steps == 0 and out.min_clearance_m is None  # no obstacles: no clearance
    assert json.loads(json.dumps(out.to_dict()))["min_clearance_m"] is None
    assert out.saturated_steps == 0
    assert out.sim_time_s == pytest.approx(out.nominal_duration_s + SETTLE_TIME_S, abs=2 * out.timestep_s)
    # recorded at 100 Hz, starting at theta_s, ending at the final state
    assert np.allclose(np.diff(out.time[:-1]), 0.01)
    assert np.array_equal(out.qpos[0], plan.theta_s)
    assert np.array_equal(out.qpos[-1], out.final_qpos)
    assert out.fail_joint == 0 and math.isnan(out.fail_time)


def test_tolerant_lock_holds_and_goal_reached(free_scene, plan):
    f = LockedJointFailure(3, 0.4)
    out = ft.simulate(free_scene, plan, failure=f)
    fi = out.failure
    assert fi.joint == 3 and fi.recovery == "escape_path"
    assert fi.time_s == pytest.approx(0.4) and fi.requested_time_s == 0.4
    assert fi.max_drift_rad < MAX_DRIFT_RAD
    assert fi.escape_joint_motion_rad == 0.0 and fi.escape_start_gap_rad == 0.0
    assert out.expected_tolerant and out.reached
    assert out.max_tracking_error_rad < TRACKING_BOUND_FAILURE
    # the plan was asked from the actual (simulated) configuration at the lock
    joint, q_now = plan.calls[-1]
    assert joint == 3 and q_now[2] == fi.locked_value_rad
    k = int(round(fi.time_s / out.timestep_s))
    assert np.abs(q_now - plan.nominal_path[0]).max() > 0.01  # the arm had moved
    # the recorded joint 3 stays at the lock value after the failure
    after = out.time >= fi.time_s
    assert np.abs(out.qpos[after, 2] - fi.locked_value_rad).max() < MAX_DRIFT_RAD
    assert out.fail_joint == 3 and out.fail_time == pytest.approx(k * out.timestep_s)


@pytest.mark.parametrize("joint,t", [(1, 0.0), (5, 0.7), (7, 0.95)])
def test_tolerant_locks_other_joints(free_scene, plan, joint, t):
    out = ft.simulate(free_scene, plan, failure=LockedJointFailure(joint, t))
    assert out.reached and out.failure.max_drift_rad < MAX_DRIFT_RAD


def test_critical_joint_does_not_reach_goal(free_scene, plan):
    out = ft.simulate(free_scene, plan, failure=LockedJointFailure(4, 0.5))
    assert not out.expected_tolerant
    assert out.failure.recovery == "best_effort_dls" and "critical" in out.failure.note
    assert out.failure.max_drift_rad < MAX_DRIFT_RAD
    assert not out.reached
    assert out.position_error_m > 5 * POSITION_TOL_M


def test_planning_error_falls_back_to_best_effort(free_scene, pa10, pose_pair):
    qs, goal, qg = pose_pair
    p = FakePlan(pa10, qs, goal, qg, refuse=(5,))
    out = ft.simulate(free_scene, p, failure=LockedJointFailure(5, 0.5), mode="kinematic")
    assert out.expected_tolerant
    assert out.failure.recovery == "best_effort_dls" and "PlanningError" in out.failure.note


def test_kinematic_mode_agrees(free_scene, plan):
    for f in (None, LockedJointFailure(3, 0.4)):
        dyn = ft.simulate(free_scene, plan, failure=f)
        kin = ft.simulate(free_scene, plan, failure=f, mode="kinematic")
        assert kin.mode == "kinematic" and kin.reached and dyn.reached
        assert kin.steps == dyn.steps and kin.sim_time_s == dyn.sim_time_s
        assert kin.max_tracking_error_rad == 0.0
        assert np.abs(kin.final_qpos - dyn.final_qpos).max() < 1e-3
        assert np.abs(kin.qpos - dyn.qpos).max() < TRACKING_BOUND_FAILURE
        if f is not None:
            assert kin.failure.max_drift_rad == 0.0
            assert kin.failure.locked_value_rad == pytest.approx(dyn.failure.locked_value_rad, abs=1e-3)
    crit = ft.simulate(free_scene, plan, failure=LockedJointFailure(4, 0.5), mode="kinematic")
    assert not crit.reached


def test_escape_from_rest(free_scene, plan):
    out = ft.simulate(free_scene, plan, failure=LockedJointFailure(6, 0.6), escape_start="rest")
    assert out.failure.escape_start_speed == 0.0 and out.reached


def test_contacts_counted_through_a_sphere(pa10, plan):
    mid = plan.nominal_path[len(plan.nominal_path) // 2]
    centre = pa10.forward(mid).position
    scene = ft.Scene(pa10, [ft.Sphere(tuple(centre), 0.06)])
    for mode in ("dynamic", "kinematic"):
        out = ft.simulate(scene, plan, mode=mode)
        assert out.obstacle_contact_steps > 0, mode
        assert out.min_clearance_m < 0.0, mode
    kin = ft.simulate(scene, plan, mode="kinematic")
    clear = scene.clearance_many(plan.nominal_path)
    assert kin.min_clearance_m <= clear.min() + 1e-9


def test_kinematic_clearance_refinement_is_exact(pa10, plan):
    """step_clearances (coarse + Lipschitz-bounded refinement) equals evaluating every step."""
    Q = time_parameterize(plan.nominal_path).sample_steps(0.002)[0]
    rng = np.random.default_rng(5)
    tool = np.array([pa10.forward(q).position for q in plan.nominal_path])
    for trial in range(6):
        centres = tool[rng.integers(len(tool), size=3)] + rng.normal(0.0, 0.1, (3, 3))
        scene = ft.Scene(pa10, [ft.Sphere(tuple(c), float(rng.uniform(0.03, 0.15))) for c in centres])
        full = scene.clearance_many(Q)
        c_min, n_neg, c_last = step_clearances(scene, Q)
        assert c_min == full.min() and n_neg == int(np.count_nonzero(full < 0)) and c_last == full[-1]
        # a known minimum from elsewhere (below, between and above the rows' own): min of both, exact
        for known in (full.min() - 0.05, float(np.median(full)), full.max() + 1.0, -0.01):
            c_min, n_neg, c_last = step_clearances(scene, Q, known_min=known)
            assert c_min == min(known, full.min()) and n_neg == int(np.count_nonzero(full < 0)) and c_last == full[-1]


def test_same_seed_same_outcome(free_scene, plan):
    a = ft.simulate(free_scene, plan, failure="random", rng=11)
    b = ft.simulate(ft.Scene(free_scene.robot, []), plan, failure="random", rng=np.random.default_rng(11))
    assert a.failure.joint == b.failure.joint and a.failure.time_s == b.failure.time_s
    assert a.failure.joint in plan.tolerant_joints
    assert np.array_equal(a.qpos, b.qpos) and np.array_equal(a.time, b.time)
    da, db = a.to_dict(), b.to_dict()
    assert "wall_time_s" not in da and da == db
    # same inputs and seed: byte-identical outcome JSON (wall-clock time only on request)
    assert json.dumps(da, indent=1).encode() == json.dumps(db, indent=1).encode()
    assert a.to_dict(timing=True)["wall_time_s"] == a.wall_time_s > 0.0
    f1 = LockedJointFailure.random(plan, 11, nominal_duration(plan))
    assert (f1.joint, f1.time) == (a.failure.joint, a.failure.requested_time_s)
    draws = {LockedJointFailure.random(plan, s).joint for s in range(40)}
    assert draws == set(plan.tolerant_joints)
    times = [LockedJointFailure.random(plan, s).time for s in range(40)]
    assert 0.0 <= min(times) and max(times) <= nominal_duration(plan)


def test_outcome_json_and_trajectory_file(free_scene, plan, tmp_path):
    out = ft.simulate(free_scene, plan, failure={"joint": 7, "time": 0.3}, mode="kinematic")
    d = json.loads(json.dumps(out.to_dict()))
    assert d["failure"]["joint"] == 7 and d["mode"] == "kinematic"
    for key in ("reached", "position_error_m", "orientation_error_rad", "obstacle_contact_steps",
                "min_clearance_m", "expected_tolerant", "max_tracking_error_rad", "sim_time_s",
                "tracking_error_bound_rad", "tracking_margin_m", "certified_margin_m", "execution_certified"):
        assert key in d
    assert "wall_time_s" not in d and "wall_time_s" in out.to_dict(timing=True)
    for key in ("joint", "time_s", "locked_value_rad", "max_drift_rad"):
        assert key in d["failure"]
    path = out.save_trajectory(tmp_path / "sub" / "traj.npz")
    assert sorted(p.name for p in path.parent.iterdir()) == ["traj.npz"]  # no temp file left
    z = np.load(path)
    assert set(z.files) == {"time", "qpos", "fail_joint", "fail_time"}
    assert np.array_equal(z["qpos"], out.qpos) and int(z["fail_joint"]) == 7
    assert float(z["fail_time"]) == out.fail_time


@pytest.mark.parametrize(
    "failure,exc,msg",
    [
        (LockedJointFailure(8, 0.5), ft.SimulationError, r"failure.joint: 8 is not a joint of 'pa10'; valid: 1..7"),
        ({"joint": 0, "time": 0.5}, ft.InputError, r"failure.joint: expected a 1-based joint number"),
        ({"joint": "x", "time": 0.5}, ft.InputError, r"failure.joint: .*got 'x'"),
        ({"joint": 2, "time": -1.0}, ft.InputError, r"failure.time: must be >= 0"),
        ({"joint": 2, "time": float("nan")}, ft.InputError, r"failure.time: expected a finite number"),
        ({"joint": 2, "time": 99.0}, ft.SimulationError, r"failure.time: 99 s is after the end .*valid: 0 <= time <="),
        ({"joint": 2}, ft.InputError, r"failure: needs keys joint and time"),
        ("bogus", ft.InputError, r"failure: unknown 'bogus'; valid:"),
    ],
)
def test_bad_failure_input(free_scene, plan, failure, exc, msg):
    with pytest.raises(exc, match=msg):
        if isinstance(failure, dict) and "joint" in failure and "time" in failure:
            failure = LockedJointFailure(failure["joint"], failure["time"])
        ft.simulate(free_scene, plan, failure=failure)


def test_bad_mode_and_plan(free_scene, plan):
    with pytest.raises(ft.InputError, match=r"mode: unknown 'fast'; valid: dynamic, kinematic"):
        ft.simulate(free_scene, plan, mode="fast")
    with pytest.raises(ft.SimulationError, match="plan: missing attribute 'robot'"):
        ft.simulate(free_scene, object())
    with pytest.raises(ft.InputError, match="scenario_or_scene"):
        ft.simulate(42, plan)


def test_scenario_like_object_and_planar_robot(planar3r):
    robot = planar3r
    qs = robot.home.copy()
    x = robot.forward(qs)
    goal = ft.Pose(x.position + np.array([-0.3, 0.2, 0.0]))
    qg = solve_ik(robot, goal, qs).q
    qg = qs + robot.wrap_delta(qg - qs)
    p = FakePlan(robot, qs, goal, qg, tolerant=(1, 2, 3))

    class Scenario:
        def scene(self):
            return ft.Scene(robot, [])

    out = ft.simulate(Scenario(), p, failure=LockedJointFailure(2, 0.3))
    assert out.reached and out.orientation_error_rad == 0.0
    assert out.failure.max_drift_rad < MAX_DRIFT_RAD


def test_default_limits_documented():
    assert DEFAULT_VMAX == 1.0 and DEFAULT_AMAX == 2.0
    assert POSITION_TOL_M == 2e-3 and ORIENTATION_TOL_RAD == pytest.approx(math.radians(0.5))


# ============================================================================ Simulator, records, the draw
def test_simulator_reuse_equals_fresh_trials(free_scene, plan):
    """One Simulator for many trials gives exactly the outcomes of a fresh model per trial (the
    reset restores every lock), and close() ends its use."""
    from fttestbed.sim.simulator import Simulator

    failures = (LockedJointFailure(3, 0.4), LockedJointFailure(4, 0.5), None, LockedJointFailure(6, 0.2))
    with Simulator(free_scene) as sim:
        reused = [ft.simulate(sim, plan, failure=f) for f in failures]
        assert sim.data.eq_active.any()  # the last trial left its lock on ...
        sim.reset()
        assert not sim.data.eq_active.any() and not sim.model.eq_data.any()  # ... reset releases it
    fresh = [ft.simulate(free_scene, plan, failure=f) for f in failures]
    for a, b in zip(reused, fresh):
        da, db = a.to_dict(), b.to_dict()
        assert json.dumps(da) == json.dumps(db)
        assert np.array_equal(a.qpos, b.qpos)
    assert sim.closed
    with pytest.raises(ft.SimulationError, match="used after close"):
        ft.simulate(sim, plan)


@pytest.fixture(scope="module")
def paper_b_plan():
    from fttestbed.resources import SCENARIOS_DIR

    return ft.plan(ft.load_scenario(SCENARIOS_DIR / "paper_b.toml"))


def test_escape_walk_reproduces_the_level_set_tracer(paper_b_plan):
    """planning.escape walks level sets on an array form of the surface mesh: the same start
    crossings, the same nearest starts and the same traces as LevelSetTracer, bit for bit."""
    from fttestbed.planning.escape import START_CANDIDATES
    from fttestbed.sim.timing import nominal_trajectory

    p = paper_b_plan
    tracer, walk = p.tracer, p.walk
    nom = nominal_trajectory(p)
    n = 0
    for t in np.linspace(0.0, nom.duration, 9):
        q = nom.sample(t)[0]
        for j in p.tolerant_joints:
            i, c = j - 1, float(q[j - 1])
            old = tracer.start_points(i, c)
            ids, pts = walk.start_points(i, c)
            assert [e for e, _ in old] == list(zip(walk.E0[ids].tolist(), walk.E1[ids].tolist()))
            assert all(np.array_equal(a, b) for (_, a), b in zip(old, pts))
            near = sorted(old, key=lambda e: float(p.robot.joint_distance(e[1], q)))[:START_CANDIDATES]
            mine = walk.nearest(p.robot, ids, pts, q, START_CANDIDATES)
            assert [e for e, _ in near] == [(int(walk.E0[k]), int(walk.E1[k])) for k in mine]
            for (edge, _), k in zip(near, mine):
                a, b = tracer.trace(i, c, edge), walk.trace(i, c, k)
                assert len(a) == len(b)
                for (pa, fa), (pb, rb) in zip(a, b):
                    assert np.array_equal(np.array(pa), pb) and (fa is not None) == rb
                    n += 1
    assert n > 50


def test_reused_simulator_resumes_the_nominal_run_exactly(paper_b_plan):
    """On a reused Simulator the nominal phase is simulated (and its clearances evaluated) once
    and each trial resumes it at its lock step: every outcome equals the trial on a fresh
    model, in both modes, for locks at the start, inside and at the end of the motion, in any
    order."""
    from fttestbed.sim.simulator import Simulator
    from fttestbed.sim.timing import nominal_duration

    p = paper_b_plan
    T = nominal_duration(p)
    j = p.tolerant_joints
    failures = [LockedJointFailure(j[0], 0.6 * T), LockedJointFailure(j[-1], 0.0), None,
                LockedJointFailure(j[1], T), LockedJointFailure(4, 0.3 * T), LockedJointFailure(j[2], 0.1 * T)]
    with Simulator(p.scene, sensors=False) as sim:
        for mode in ("dynamic", "kinematic"):
            for f in failures:
                a = ft.simulate(sim, p, failure=f, mode=mode)
                b = ft.simulate(p.scene, p, failure=f, mode=mode)
                assert a.to_dict() == b.to_dict(), (mode, f)
                assert np.array_equal(a.qpos, b.qpos) and np.array_equal(a.final_qpos, b.final_qpos)
            assert a.min_clearance_m is not None and a.min_clearance_m > 0.0


def test_failure_record_json_keys(free_scene, plan, pa10, pose_pair):
    """The typed FailureRecord serialises to its kind, then the keys (and order) of the former failure dict."""
    from fttestbed.sim.outcome import FailureRecord, Mode, Recovery

    out = ft.simulate(free_scene, plan, failure=LockedJointFailure(3, 0.4), mode="kinematic")
    assert isinstance(out.failure, FailureRecord) and out.failure.recovery is Recovery.ESCAPE_PATH
    assert out.mode is Mode.KINEMATIC and out.to_dict()["mode"] == "kinematic"
    assert list(out.to_dict()["failure"]) == [
        "kind", "joint", "time_s", "requested_time_s", "recovery", "escape_start_gap_rad", "escape_joint_motion_rad",
        "escape_duration_s", "escape_points", "escape_start_speed", "locked_value_rad", "max_drift_rad"]
    assert json.loads(json.dumps(out.to_dict()))["failure"]["recovery"] == "escape_path"
    crit = ft.simulate(free_scene, plan, failure=LockedJointFailure(4, 0.5), mode="kinematic")
    assert list(crit.to_dict()["failure"]) == [
        "kind", "joint", "time_s", "requested_time_s", "recovery", "note", "escape_duration_s", "escape_points",
        "escape_start_speed", "locked_value_rad", "max_drift_rad"]
    assert out.to_dict()["failure"]["kind"] == out.failure.kind == "lock"
    # a field that does not apply is None and left out of the JSON form
    assert crit.failure.escape_start_gap_rad is None and "escape_start_gap_rad" not in crit.to_dict()["failure"]


def test_draw_failure_order_is_joint_then_time(plan):
    """draw_failure draws the joint first, then the time; LockedJointFailure.random uses it."""
    from fttestbed.sim.failure import draw_failure

    rng = np.random.default_rng(11)
    joints = (1, 2, 3, 5, 6, 7)
    j = joints[int(rng.integers(len(joints)))]
    t = float(rng.uniform(0.0, 2.0))
    f = draw_failure(np.random.default_rng(11), joints, 2.0)
    assert (f.joint, f.time) == (j, t)
    g = LockedJointFailure.random(plan, np.random.default_rng(11), 2.0, joints)
    assert g == f
    with pytest.raises(ft.SimulationError, match="no tolerant joints"):
        draw_failure(np.random.default_rng(0), (), 1.0)


def test_time_scaling_pchip_is_scipys_bit_for_bit():
    """timing's PCHIP coefficients are those of scipy's PchipInterpolator, bit for bit (flat
    runs, sign changes, two points, uneven knots)."""
    from scipy.interpolate import PchipInterpolator

    from fttestbed.sim.timing import _pchip_coefficients

    rng = np.random.default_rng(3)
    for trial in range(400):
        n, dof = int(rng.integers(2, 40)), int(rng.integers(1, 8))
        Y = np.cumsum(rng.normal(size=(n, dof)), axis=0)
        if trial % 3 == 1:
            Y = np.round(Y, 1)
        if trial % 3 == 2:
            Y[:, 0] = 0.0
        x = np.concatenate([[0.0], np.cumsum(rng.uniform(1e-6, 1.0, n - 1))])
        a, b = PchipInterpolator(x, Y, axis=0).c, _pchip_coefficients(x, Y)
        assert a.shape == b.shape and np.array_equal(a, b) and np.array_equal(np.signbit(a), np.signbit(b))
