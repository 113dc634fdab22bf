"""fttestbed.env: dm_env conformance, seeded failure draws, the lock, and env + PlanPolicy == ft.simulate.

Plans are made once per module (``_plan``): planning a paper scenario takes ~0.5 s.
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np
import pytest
from absl.testing import absltest
from dm_env import test_utils

import fttestbed as ft
import fttestbed.env as fenv
from fttestbed.env import environment as fenv_environment
from fttestbed.resources import MODELS_DIR, SCENARIOS_DIR
from fttestbed.sim import LockedJointFailure, simulate
from fttestbed.sim.trial import MAX_DRIFT_RAD, POSITION_TOL_M
from fttestbed.sim.timing import nominal_duration

PA10 = SCENARIOS_DIR / "paper_a.toml"
PLANAR = SCENARIOS_DIR / "planar3r_a.toml"
PANDA = SCENARIOS_DIR / "panda_a.toml"  # a Menagerie arm: the simulation model replaces its servos by motors


@functools.cache
def _plan(path):
    scenario = ft.load_scenario(path)
    return scenario, ft.plan(scenario)


def _env(path, **kw):
    scenario, plan = _plan(path)
    return fenv.load(scenario, plan=plan, **kw)


def _run(env, policy):
    """Run one episode; return (last TimeStep, (T, dof) qpos of every observation)."""
    ts = env.reset()
    Q = [ts.observation["qpos"]]
    while not ts.last():
        ts = env.step(policy(ts))
        Q.append(ts.observation["qpos"])
    return ts, np.array(Q)


# ---------------------------------------------------------------- dm_env conformance
class _Conformance(test_utils.EnvironmentTestMixin):
    path = PA10

    def make_object_under_test(self):
        # short episodes so that the mixin's action sequences reach LAST (time limit) and reset
        return _env(self.path, seed=0, time_limit=0.05)

    def make_action_sequence(self):
        spec = self.environment.action_spec()
        rng = np.random.default_rng(1)
        for _ in range(25):
            yield rng.uniform(spec.minimum, spec.maximum) * 0.2


class PA10EnvConformanceTest(_Conformance, absltest.TestCase):
    path = PA10


class Planar3REnvConformanceTest(_Conformance, absltest.TestCase):
    path = PLANAR


class PA10PositionEnvConformanceTest(_Conformance, absltest.TestCase):
    path = PA10

    def make_object_under_test(self):
        return _env(self.path, seed=0, time_limit=0.05, action="position")


# ---------------------------------------------------------------- specs and observations
def test_specs_and_first_observation():
    env = _env(PA10, failure=None)
    scenario, plan = _plan(PA10)
    obs_spec = env.observation_spec()
    assert tuple(obs_spec) == fenv.OBSERVATION_KEYS
    assert [obs_spec[k].shape for k in obs_spec] == [(7,), (7,), (3,), (3,), (1,), (7,), (1,)]
    a = env.action_spec()
    assert np.array_equal(a.maximum, plan.scene.model.actuator_ctrlrange[:, 1])
    ts = env.reset()
    o = ts.observation
    assert np.array_equal(o["qpos"], plan.theta_s) and not o["qvel"].any() and not o["locked_joint"].any()
    pos_err, ori_err = plan.robot.pose_errors(plan.theta_s, plan.goal_pose)
    assert abs(np.linalg.norm(o["goal_position_error"]) - pos_err) < 1e-12
    assert abs(np.linalg.norm(o["goal_orientation_error"]) - ori_err) < 1e-9
    assert abs(o["clearance"][0] - plan.scene.clearance(plan.theta_s)) < 1e-9
    # the environment runs the scenario's simulation model: the lock equalities are there
    assert env.physics.model.neq == 7 and env.physics.model.ptr is env.task.sim.model
    pos = env.action_spec()
    assert pos.name == "torque"
    penv = _env(PA10, failure=None, action="position")
    assert np.allclose(penv.action_spec().maximum, np.pi)  # PA-10 joints wrap (limits off)


def test_planar_observation_zeroes_what_the_task_ignores():
    env = _env(PLANAR, failure=None)
    o = env.reset().observation
    assert o["goal_position_error"][2] == 0.0 and not o["goal_orientation_error"].any()
    assert o["goal_position_error"][:2].any()


def _two_site_scenario(tmp_path):
    """planar3r_a on a copy of the planar 3R whose tool site is "tip" and whose site named "tool"
    is a decoy at the middle of link 1 (MjSpec edit of the bundled model)."""
    spec = mujoco.MjSpec.from_file(str(MODELS_DIR / "planar3r.xml"))
    tool = next(site for site in spec.sites if site.name == "tool")
    tool.name = "tip"
    decoy = spec.body("link1").add_site()
    decoy.name = "tool"
    decoy.pos = [0.5, 0.0, 0.0]
    (tmp_path / "arm.xml").write_text(spec.to_xml())
    text = (SCENARIOS_DIR / "planar3r_a.toml").read_text()
    text = text.replace('robot = "planar3r"\n', '[robot]\npath = "arm.xml"\ntool_site = "tip"\n')
    (tmp_path / "two_sites.toml").write_text(text)
    return ft.load_scenario(tmp_path / "two_sites.toml")


def test_env_reads_the_robot_tool_site_not_the_site_named_tool(tmp_path):
    """With ``[robot] tool_site`` on a model with several sites, observations, reward and
    termination read the robot's tool site (issue 19: they read the site named "tool")."""
    scenario = _two_site_scenario(tmp_path)
    assert scenario.robot.tool_site == "tip"
    plan = ft.plan(scenario)
    env = fenv.load(scenario, plan=plan, failure=None, control_timestep=0.002)
    m = env.physics.model.ptr
    tip = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tip")
    decoy = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tool")
    assert tip >= 0 and decoy >= 0 and env.task.site_id == tip
    ts = env.reset()
    d = env.physics.data.ptr
    want = np.array(plan.goal_pose.position, dtype=float) - d.site_xpos[tip]
    want[2] = 0.0  # planar task
    assert np.allclose(ts.observation["goal_position_error"], want, atol=1e-12)
    # the robot's own forward kinematics agrees with the observed tool position
    ep, _ = scenario.robot.pose_errors(np.asarray(plan.theta_s, dtype=float), plan.goal_pose)
    assert np.linalg.norm(ts.observation["goal_position_error"]) == pytest.approx(ep, abs=1e-9)
    # following the plan, the tool (not the decoy) holds the goal: the episode ends GOAL_HELD
    policy = fenv.PlanPolicy(plan)
    rewards = []
    while not ts.last():
        ts = env.step(policy(ts))
        rewards.append(ts.reward)
    assert env.task.termination == fenv.GOAL_HELD and ts.discount == 0.0
    assert np.linalg.norm(ts.observation["goal_position_error"]) <= POSITION_TOL_M
    assert np.linalg.norm(d.site_xpos[decoy][:2] - np.array(plan.goal_pose.position)[:2]) > 0.1
    assert rewards[-1] == pytest.approx(-0.002 * np.linalg.norm(ts.observation["goal_position_error"]) / 0.1,
                                        abs=1e-12)


# ---------------------------------------------------------------- failures and seeds
def test_same_seed_same_episodes_and_first_draw_matches_ft():
    scenario, plan = _plan(PA10)
    a, b, c = (_env(PA10, seed=s) for s in (11, 11, 12))
    fa, fb, fc = [], [], []
    action = np.full(7, 5.0)
    for _ in range(3):
        for env, out in ((a, fa), (b, fb), (c, fc)):
            env.reset()
            out.append(env.task.failure)
            for _ in range(3):
                ts = env.step(action)
            out.append(ts.observation["qpos"].tobytes())
    assert fa == fb and fa != fc
    # the draw is ft's: joint from plan.tolerant_joints first, then a time over the nominal duration
    assert fa[0] == LockedJointFailure.random(plan, np.random.default_rng(11))
    assert all(f.joint in plan.tolerant_joints for f in fa[::2])


def test_joints_all_draws_critical_joints_too():
    env = _env(PA10, seed=0, joints="all")
    drawn = set()
    T = nominal_duration(_plan(PA10)[1])
    for _ in range(40):
        env.reset()
        drawn.add(env.task.failure.joint)
        assert 0.0 <= env.task.failure.time <= T
    assert drawn == set(range(1, 8))


def test_lock_holds_the_joint_and_ignores_its_action():
    env = _env(PA10, failure=LockedJointFailure(2, 0.05), control_timestep=0.01)
    ts = env.reset()
    spec = env.action_spec()
    push = np.zeros(7)
    push[1] = spec.maximum[1]  # full torque on the joint that is going to lock
    held = []
    for k in range(30):
        ts = env.step(push)
        if ts.observation["locked_joint"].any():
            held.append(ts.observation["qpos"][1])
    assert np.array_equal(ts.observation["locked_joint"], np.eye(7)[1])
    assert env.task.lock_step == 25  # 0.05 s on the 2 ms grid
    assert len(held) == 26 and np.abs(np.array(held) - env.task.locked_value_rad).max() < MAX_DRIFT_RAD
    assert env.physics.data.ctrl[1] == 0.0


# ---------------------------------------------------------------- env + PlanPolicy == ft.simulate
@pytest.mark.parametrize("path, joint, frac", [(PA10, 5, 0.7), (PA10, 2, 0.0), (PLANAR, 2, 0.4), (PANDA, 1, 0.5)])
def test_plan_policy_reproduces_simulate(path, joint, frac):
    scenario, plan = _plan(path)
    fail = LockedJointFailure(joint, frac * nominal_duration(plan))
    out = simulate(plan.scene, plan, failure=fail)
    assert out.reached and out.obstacle_contact_steps == 0
    dt = out.timestep_s
    # the policy acts every physics step, as ft.simulate's loop does
    env = _env(path, failure=fail, control_timestep=dt, time_limit=out.sim_time_s + 1.0)
    ts, Q = _run(env, fenv.PlanPolicy(plan))
    task = env.task
    assert task.termination == fenv.GOAL_HELD and ts.discount == 0.0
    # the same states: Outcome.qpos is recorded every 10 ms on the same step grid
    k = np.round(out.time / dt).astype(int)
    common = k < len(Q)
    assert common.sum() > 50
    # bit for bit: the same post-lock reference (sim.reference) and the same simulation model
    assert np.abs(Q[k[common]] - out.qpos[common]).max() == 0.0
    pos_err, ori_err = task.pose_errors(env.physics)
    assert pos_err <= POSITION_TOL_M and abs(pos_err - out.position_error_m) <= 1e-6
    assert abs(ori_err - out.orientation_error_rad) <= 1e-5
    assert task.contact_steps == out.obstacle_contact_steps
    assert task.lock_step * dt == pytest.approx(out.failure.time_s, abs=1e-12)
    assert abs(task.locked_value_rad - out.failure.locked_value_rad) <= 1e-12


def test_geomdist_sensors_do_not_change_the_physics():
    """The environment's Simulator carries the geomdist sensors (its clearance observation);
    ft.simulate builds its own without them: the trials are identical."""
    from fttestbed.sim.simulator import Simulator

    scenario, plan = _plan(PA10)
    fail = LockedJointFailure(3, 0.4 * nominal_duration(plan))
    with Simulator(plan.scene, sensors=True) as sim:
        assert sim.model.nsensor > 0
        a = simulate(sim, plan, failure=fail)
    b = simulate(plan.scene, plan, failure=fail)
    assert a.to_dict() == b.to_dict() and np.array_equal(a.qpos, b.qpos) and a.failure.recovery == "escape_path"


def test_critical_joint_lock_fails_the_episode():
    scenario, plan = _plan(PA10)
    assert 4 not in plan.tolerant_joints
    fail = LockedJointFailure(4, 0.5 * nominal_duration(plan))
    out = simulate(plan.scene, plan, failure=fail)
    env = _env(PA10, failure=fail, control_timestep=out.timestep_s, time_limit=out.sim_time_s)
    policy = fenv.PlanPolicy(plan)
    ts, Q = _run(env, policy)
    assert policy.recovery_kind == ft.sim.Recovery.BEST_EFFORT_DLS
    assert ts.last() and ts.discount == 1.0 and env.task.termination is None  # truncated, not held
    pos_err, _ = env.task.pose_errors(env.physics)
    assert not out.reached and pos_err > 10 * POSITION_TOL_M
    assert abs(pos_err - out.position_error_m) <= 1e-6  # same final state as ft.simulate


def test_plan_policy_at_the_default_control_timestep_and_position_actions():
    scenario, plan = _plan(PLANAR)
    fail = LockedJointFailure(3, 0.5 * nominal_duration(plan))
    for action in fenv.ACTIONS:
        env = _env(PLANAR, failure=fail, action=action)
        ts, _ = _run(env, fenv.PlanPolicy(plan, action=action))
        assert env.task.termination == fenv.GOAL_HELD, action
        assert env.task.contact_steps == 0


def test_contact_terminates_with_discount_zero():
    # planar 3R without a failure; drive joint 1 at full torque: the arm sweeps into a sphere
    env = _env(PLANAR, failure=None, time_limit=3.0)
    ts = env.reset()
    push = np.zeros(3)
    push[0] = env.action_spec().maximum[0]
    push[1:] = 0.0
    while not ts.last():
        ts = env.step(push)
    assert env.task.termination == fenv.CONTACT and ts.discount == 0.0
    assert ts.reward == -3.0 and ts.observation["clearance"][0] < 0.0


# ---------------------------------------------------------------- rendering and errors
def test_physics_render_egl():
    env = _env(PA10, failure=None)
    env.reset()
    img = env.physics.render(height=48, width=64)
    assert img.shape == (48, 64, 3) and img.dtype == np.uint8 and img.std() > 1.0


@pytest.mark.parametrize("kw, message", [
    ({"joints": "some"}, fenv_environment.ERR_JOINTS.format(value="some")),
    ({"action": "velocity"}, fenv_environment.ERR_ACTION.format(value="velocity")),
    ({"failure": "sometimes"}, fenv_environment.ERR_FAILURE.format(value="sometimes")),
    ({"failure": LockedJointFailure(9, 0.1)},
     fenv_environment.ERR_FAILURE_JOINT.format(joint=9, robot="pa10", dof=7)),
    ({"control_timestep": 0.003}, fenv_environment.ERR_CONTROL_TIMESTEP.format(value=0.003, dt=0.002)),
    ({"time_limit": -1.0}, fenv_environment.ERR_TIME_LIMIT.format(value=-1.0)),
    ({"seed": 1.5}, fenv_environment.ERR_SEED.format(value=1.5)),
])
def test_bad_arguments_one_line_errors(kw, message):
    with pytest.raises(ft.InputError) as exc:
        _env(PA10, **kw)
    assert str(exc.value) == message and "\n" not in message


def test_bad_action_shape():
    env = _env(PA10, failure=None)
    env.reset()
    with pytest.raises(ft.InputError, match=r"action: expected shape \(7,\)"):
        env.step(np.zeros(3))
