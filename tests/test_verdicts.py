"""Verdicts that are earned (issue 20): a trial is judged against what was checked.

Item 1: the goal is the scenario's, never the plan's -- ``ft.simulate`` with a Scenario and
``fttestbed.env.load`` run the CLI's plan-to-scenario binding (``planning.live_plan.bind_plan``).
Item 3: the execution certificate is a checked claim -- measured tracking error within the
controller's bound at every step, the bound covering the model's friction, damping, armature
and torque limits.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import fttestbed as ft
from fttestbed.errors import InputError
from fttestbed.planning.binding import MSG_INPUTS_DIFFER, MSG_RECORD_DIFFERS

ROOT = Path(__file__).resolve().parents[1]
A_TOML = (ROOT / "scenarios" / "planar3r_a.toml").read_text()
#: Scenario b: scenario a's start and obstacles, another goal (1.0 m away from a's).
B_TOML = A_TOML.replace('name = "planar3r_a"', 'name = "planar3r_b_goal"').replace(
    "position = [-2.065, -1.000]", "position = [-1.40, -1.60]")
#: Scenario c: scenario a with a fourth sphere near its goal (off a's nominal path).
C_TOML = A_TOML.replace('name = "planar3r_a"', 'name = "planar3r_c_sphere"') + (
    "[[obstacles]]\ncenter = [-2.30, -1.30, 0.10]\nradius = 0.10\n")


@pytest.fixture(scope="module")
def ab(tmp_path_factory):
    d = tmp_path_factory.mktemp("verdicts")
    (d / "a.toml").write_text(A_TOML)
    (d / "b.toml").write_text(B_TOML)
    (d / "c.toml").write_text(C_TOML)
    a, b = ft.load_scenario(d / "a.toml"), ft.load_scenario(d / "b.toml")
    return d, a, b, ft.plan(a), ft.load_scenario(d / "c.toml")


def _goal_gap(a, b) -> float:
    """Distance between the goal positions of two scenarios [m]."""
    return float(np.linalg.norm(a.goal_pose.position - b.goal_pose.position))


# ------------------------------------------------------------------ item 1: the scenario's goal
def test_plan_of_a_on_scenario_b_is_refused(ab):
    _, a, b, plan_a, c = ab
    assert _goal_gap(a, b) > 0.5
    with pytest.raises(InputError) as exc:
        ft.simulate(b, plan_a, failure=None, mode="kinematic")
    assert str(exc.value) == MSG_RECORD_DIFFERS.format(where="plan", field="goal pose", scenario=b.name)
    assert "\n" not in str(exc.value)


def test_plan_of_a_forced_is_judged_against_the_scenario(ab):
    _, a, b, plan_a, c = ab
    # force waives the binding, never the consistency: a plan ending off b's goal is refused
    with pytest.raises(InputError, match=r"^plan: surface_paths\[0\] ends off the goal pose \(position error"):
        ft.simulate(b, plan_a, failure=None, mode="kinematic", force=True)
    with pytest.raises(InputError, match="the plan's obstacles differ"):
        ft.simulate(c, plan_a, failure=None, mode="kinematic")
    for mode in ("kinematic", "dynamic"):
        own = ft.simulate(a, plan_a, failure=None, mode=mode)
        assert own.reached and own.execution_certified
        out = ft.simulate(c, plan_a, failure=None, mode=mode, force=True)
        # judged among c's obstacles (its fourth sphere is the nearest), against c's goal
        assert out.min_clearance_m < own.min_clearance_m - 0.5
        assert out.min_clearance_m <= float(c.scene().clearance_many(out.qpos).min()) + 1e-9
        err = np.linalg.norm(c.goal_pose.position - c.robot.forward(out.final_qpos).position)
        assert out.position_error_m == pytest.approx(err, abs=1e-12)
        assert not out.execution_certified and "made for other inputs" in out.execution_note
        assert "obstacles" in out.execution_note


def test_same_plan_on_its_own_scenario_still_reaches(ab):
    _, a, _, plan_a, _ = ab
    out = ft.simulate(a, plan_a, failure={"kind": "lock", "joint": 2, "time": 0.3}, mode="dynamic")
    assert out.reached and out.obstacle_contact_steps == 0
    # ... and the Scene path, whose goal is the plan's, gives the same outcome bit for bit
    same = ft.simulate(plan_a.scene, plan_a, failure={"kind": "lock", "joint": 2, "time": 0.3}, mode="dynamic")
    assert same.to_dict() == out.to_dict()
    assert np.array_equal(same.qpos, out.qpos)


def test_saved_plan_of_a_is_refused_like_the_cli(ab):
    d, a, b, plan_a, c = ab
    path = d / "plan_a.json"
    plan_a.bound(a, a.planner.seed).save(path)
    loaded = ft.Plan.load(path)
    with pytest.raises(InputError) as exc:
        ft.simulate(b, loaded, failure=None, mode="kinematic")
    msg = MSG_INPUTS_DIFFER.format(where="plan", scenario=b.name, field="goal")
    assert str(exc.value) == msg
    cli = subprocess.run([sys.executable, "-m", "fttestbed", "simulate", str(d / "b.toml"), "--plan", str(path),
                          "--fail-joint", "none", "--mode", "kinematic"], capture_output=True, text=True)
    assert cli.returncode == 2
    assert MSG_INPUTS_DIFFER.format(where=str(path), scenario=b.name, field="goal") in cli.stderr
    assert ft.simulate(a, loaded, failure=None, mode="kinematic").reached  # bound to its own scenario
    forced = ft.simulate(c, loaded, failure=None, mode="kinematic", force=True)
    assert forced.reached and not forced.execution_certified and "'obstacles'" in forced.execution_note


def test_env_load_binds_the_plan(ab):
    from fttestbed import env

    _, a, b, plan_a, c = ab
    with pytest.raises(InputError) as exc:
        env.load(b, plan=plan_a, failure=None)
    assert str(exc.value) == MSG_RECORD_DIFFERS.format(where="plan", field="goal pose", scenario=b.name)
    e = env.load(c, plan=plan_a, failure=None, force=True, action="position", time_limit=4.0)
    assert e.task.goal is c.goal_pose and e.task.plan.scene is not plan_a.scene
    assert len(e.task.sim.scene.obstacles) == len(c.obstacles) == len(a.obstacles) + 1
    target = plan_a.nominal_path[-1]  # plan a's end: on a's goal
    own = env.load(a, plan=plan_a, failure=None, action="position", time_limit=4.0)
    ts = own.reset()
    while not ts.last():
        ts = own.step(target)
    assert own.task.termination == "goal_held"


def test_binding_inputs_hostile(ab):
    from fttestbed import env

    _, a, _, plan_a, _ = ab
    pa10 = ft.load_scenario(ROOT / "scenarios" / "paper_a.toml")
    msg = "plan: the plan is for robot 'planar3r' (3 joints), scenario 'paper_a' for 'pa10' (7 joints)"
    for call in (lambda: ft.simulate(pa10, plan_a), lambda: env.load(pa10, plan=plan_a)):
        with pytest.raises(InputError) as exc:
            call()
        assert str(exc.value) == msg
    for call in (lambda: ft.simulate(a, plan_a, force="no"), lambda: env.load(a, plan=plan_a, force=1)):
        with pytest.raises(InputError, match="^force: expected True or False"):
            call()
    # a plan record (no robot, no scene) binds too: it runs in the scenario's robot and scene
    assert ft.simulate(a, plan_a.record, failure=None, mode="kinematic").reached
    e = env.load(a, plan=plan_a.record, failure=None)
    assert e.task.goal is a.goal_pose and e.task.plan.robot is a.robot


def test_duck_plan_with_a_scenario_is_refused(ab):
    _, a, _, plan_a, _ = ab

    class Duck:
        robot, dof, theta_s, goal_pose = plan_a.robot, plan_a.dof, plan_a.theta_s, plan_a.goal_pose
        nominal_path, tolerant_joints = plan_a.nominal_path, plan_a.tolerant_joints
        escape_path = plan_a.escape_path

    with pytest.raises(InputError, match="binds a fttestbed.Plan"):
        ft.simulate(a, Duck(), failure=None)
    assert math.isfinite(ft.simulate(a.scene(), Duck(), failure=None, mode="kinematic").position_error_m)


# ------------------------------------------------------------------ item 3: a checked certificate
FR3 = ROOT / "tests" / "data" / "menagerie" / "fr3.xml"
#: A close goal on the Menagerie FR3 (frictionloss, damping, armature, implicitfast), no obstacles.
FR3_TOML = f"""name = "fr3_close"
[robot]
path = "{FR3}"
tool_site = "attachment_site"
joint_limits = "model"
[start]
configuration_deg = [0.0, 0.0, 0.0, -90.0, 0.0, 90.0, -45.0]
[goal]
configuration_deg = [20.0, 15.0, -10.0, -105.0, 10.0, 100.0, -30.0]
"""


def _trials(scenario, plan, n, seed):
    """``n`` dynamic trials: no failure, then random tolerant-joint locks (Generator ``seed``)."""
    from fttestbed.sim.simulator import Simulator

    rng = np.random.default_rng(seed)
    with Simulator(plan.scene, sensors=False) as sim:
        return [ft.simulate(sim, plan, failure=None if k == 0 else ft.LockedJointFailure.random(plan, rng))
                for k in range(n)]


@pytest.fixture(scope="module")
def fr3(tmp_path_factory):
    d = tmp_path_factory.mktemp("fr3")
    out = {}
    for margin in (0.01, 0.02):
        (d / f"fr3_{margin}.toml").write_text(FR3_TOML + f"[planner]\nmargin_m = {margin}\n")
        s = ft.load_scenario(d / f"fr3_{margin}.toml")
        out[margin] = (s, ft.plan(s))
    return out


def _unaware(monkeypatch):
    """The controller's model without its friction (the bound of main before issue 20)."""
    from fttestbed.sim import controller

    init = controller.ArmModel.__init__

    def no_friction(self, model, *, plant_equal):
        init(self, model, plant_equal=plant_equal)
        self.friction = np.zeros_like(self.friction)

    monkeypatch.setattr(controller.ArmModel, "__init__", no_friction)


def test_fr3_friction_unaware_bound_is_caught(fr3, monkeypatch):
    """The reproduction: without the friction term the measured error is >10x the bound; the
    per-step check now refuses the certificate and says which joint, when, measured vs bound."""
    _unaware(monkeypatch)
    s, p = fr3[0.02]
    for o in _trials(s, p, 4, 7):
        assert o.max_tracking_error_rad > 10 * o.tracking_error_bound_rad
        assert not o.execution_certified
        m = re.fullmatch(r"the tracking error of joint (\d) reached (\S+) rad at t = (\S+) s, "
                         r"above its bound (\S+) rad", o.execution_note)
        assert m, o.execution_note
        joint, measured, t, bound = int(m[1]), float(m[2]), float(m[3]), float(m[4])
        assert 1 <= joint <= 7 and measured > bound and 0.0 <= t <= o.sim_time_s
        assert measured <= o.max_tracking_error_rad * (1 + 1e-3)


def test_fr3_certified_trials_are_within_the_bound(fr3):
    """With the friction and damping terms: every trial's measured error is within its bound;
    at the 10 mm planning margin the bound's margin does not fit (not certified, and says so);
    at 20 mm it does, and the trials are certified."""
    for margin, (s, p) in fr3.items():
        outs = _trials(s, p, 6, 3)
        for o in outs:
            assert o.reached and o.max_tracking_error_rad <= o.tracking_error_bound_rad
            if o.execution_certified:
                assert o.execution_note is None and o.tracking_margin_m <= margin
            else:
                assert o.execution_note.startswith("tracking margin") and o.tracking_margin_m > margin
        assert all(o.execution_certified for o in outs) == (margin == 0.02)
        assert not any(o.execution_certified for o in outs) == (margin == 0.01)


def test_fr3_bound_names_its_disturbances(fr3):
    from fttestbed.sim import controller as c
    from fttestbed.sim.simulator import Simulator

    s, p = fr3[0.02]
    with Simulator(p.scene, sensors=False) as sim:
        ctl = c.make_controller(sim.model)
        assert ctl.disturbed("nominal") and ctl.disturbed("recovery")
        assert np.allclose(ctl.arm.friction, [1.137] * 4 + [0.763, 0.44, 0.248])
        minv = ctl.arm.inverse_mass_envelope(p.nominal_path)
        b0 = ctl.tracking_bound(np.full(7, 2.0), sim.dt, c.PhaseTracking(None, p.theta_s), None)
        b1 = ctl.tracking_bound(np.full(7, 2.0), sim.dt, c.PhaseTracking(None, p.theta_s, minv), None)
    for a in (c.ASSUMPTION_FRICTION, c.ASSUMPTION_DAMPING, c.ASSUMPTION_ARMATURE):
        assert a in b0.assumptions and a in b1.assumptions
    assert c.ASSUMPTION_INERTIA in b1.assumptions and c.ASSUMPTION_INERTIA not in b0.assumptions
    # the friction term: DISTURBANCE_SAFETY |M^-1| frictionloss / wn^2 on top of the discretization term
    extra = b1.per_joint - b0.per_joint
    assert np.all(extra >= c.DISTURBANCE_SAFETY * (minv @ ctl.arm.friction) / c.NATURAL_FREQUENCY ** 2)
    assert np.all(extra > 5 * b0.per_joint)  # friction dominates the FR3 bound


@pytest.fixture(scope="module")
def planar_friction(tmp_path_factory):
    """planar3r_a on the bundled planar 3R given frictionloss 0.3 N m per joint via MjSpec."""
    import mujoco

    d = tmp_path_factory.mktemp("planar_friction")
    spec = mujoco.MjSpec.from_file(str(ROOT / "models" / "planar3r.xml"))
    for j in spec.joints:
        j.frictionloss = 0.3
    xml = d / "planar3r_friction.xml"
    xml.write_text(spec.to_xml())
    toml = A_TOML.replace('name = "planar3r_a"', 'name = "planar3r_friction"').replace(
        'robot = "planar3r"\n', f'[robot]\npath = "{xml}"\ntask = "xy"\n')
    (d / "a.toml").write_text(toml)
    s = ft.load_scenario(d / "a.toml")
    return s, ft.plan(s)


def test_bundled_arm_with_friction(planar_friction, monkeypatch):
    s, p = planar_friction
    outs = _trials(s, p, 6, 5)
    for o in outs:  # a tracking margin of ~7 mm: within the 10 mm planning margin
        assert o.reached and o.max_tracking_error_rad <= o.tracking_error_bound_rad
        assert o.execution_certified and o.execution_note is None
    _unaware(monkeypatch)
    for o in _trials(s, p, 3, 5):
        assert not o.execution_certified and "above its bound" in o.execution_note


def test_bound_exceeded_names_the_first_step():
    from fttestbed.sim.trial import NOTE_BOUND_EXCEEDED, _bound_exceeded

    E = np.zeros((5, 3))
    bound = np.array([1e-3, 2e-3, 1e-3])
    assert _bound_exceeded(E, bound, 0.002) is None
    E[3, 1] = 2.5e-3  # joint 2 at step 3
    E[4, 0] = 5e-3  # joint 1 later
    E[2, 2] = 1e-3  # on the bound: within
    assert _bound_exceeded(E, bound, 0.002) == NOTE_BOUND_EXCEEDED.format(joint=2, measured=2.5e-3, time=0.006,
                                                                          bound=2e-3)


def test_binding_is_remembered_without_keeping_the_plan(ab):
    import gc
    import weakref

    from fttestbed.sim import trial

    _, a, _, _, _ = ab
    p = ft.plan(a)
    first = ft.simulate(a, p, failure=None, mode="kinematic")
    assert p in trial._BINDINGS and ft.simulate(a, p, failure=None, mode="kinematic").to_dict() == first.to_dict()
    ref = weakref.ref(p)
    del p
    gc.collect()
    assert ref() is None


def test_controller_accel_peak_seam():
    """``Controller.accel_peak``: the peak commanded acceleration per joint, kept only where the
    bound needs it (implicitly integrated damping)."""
    import copy

    import mujoco

    from fttestbed.sim.controller import ArmModel, ComputedTorqueController, make_controller
    from fttestbed.sim.simulator import Simulator

    s = ft.load_scenario(ROOT / "scenarios" / "planar3r_a.toml")
    with Simulator(s.scene(), sensors=False) as sim:
        ctl = make_controller(sim.model)
        assert ctl.accel_peak is not None and not ctl.accel_peak.any()
        d = sim.reset()
        w = np.outer(np.arange(200) * sim.dt, np.ones(3)) * 3.0
        Qd = s.start_config + 0.1 * np.sin(w)  # qdd_d = -0.9 sin(3 t)
        Vd, Ad = 0.3 * np.cos(w), -0.9 * np.sin(w)
        d.qpos[:] = Qd[0]
        d.qvel[:] = Vd[0]
        commanded, torque = [], ctl.torque

        def spy(state, ff, out):  # the law's acceleration at each step, from the measured state
            commanded.append(ff - ctl.kp * state.qpos - ctl.kd * state.qvel)
            return torque(state, ff, out)

        ctl.torque = spy
        sim.track(ctl, Qd, Vd, Ad)
        del ctl.torque
        peak = ctl.accel_peak
        assert peak == pytest.approx(np.abs(commanded).max(axis=0), rel=1e-9, abs=1e-9)
        assert np.all(peak >= 0.9 * np.abs(Ad).max(axis=0)) and np.all(peak <= np.abs(Ad).max() + 0.5)
        before = peak.copy()
        ctl.start_recovery()  # the phase-1 peak is kept, no longer updated
        sim.track(ctl, Qd, 10 * Vd, 100 * Ad)
        assert np.array_equal(ctl.accel_peak, before)
        rk4 = copy.copy(sim.model)
        rk4.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
        other = ComputedTorqueController(ArmModel(rk4, plant_equal=False))
        assert other.accel_peak is None and not other.disturbed("nominal")
