"""A MuJoCo Menagerie arm as published (tests/data/iiwa14.xml: no ``tool`` site, joint ranges
with autolimits, position servos) through the whole testbed with only a ``[robot]`` table:
load_robot's tool_site and joint-limit modes, the torque-motor replacement of the simulation
model and its limit sources, and the CLI (scenario check, plan, simulate --mode dynamic).
"""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest

import fttestbed as ft
from fttestbed import cli
from fttestbed.kinematics.robot import MSG_JOINT_LIMITS, MSG_NO_SITE
from fttestbed.sim.simulator import (MOTOR_ARMATURE, MSG_NO_TORQUE_LIMITS, TORQUE_LIMITS_NM, Simulator,
                                     motorize, torque_limits)

DATA = Path(__file__).parent / "data"
IIWA = DATA / "iiwa14.xml"
SCENARIO = DATA / "iiwa_a.toml"
IIWA_NM = np.array([320, 320, 176, 176, 110, 40, 40], dtype=float)


@pytest.fixture(scope="module")
def iiwa() -> ft.Robot:
    return ft.load_robot(IIWA, tool_site="attachment_site")


def test_tool_site_and_missing_site_lists_sites(iiwa):
    """The Menagerie tool name works via tool_site; the default 'tool' fails listing the sites."""
    m = iiwa.model
    assert iiwa.dof == 7 and iiwa.task == "pose" and iiwa.tool_site == "attachment_site"
    assert iiwa.site_id == mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "attachment_site")
    with pytest.raises(ft.RobotError) as err:
        ft.load_robot(IIWA)
    assert str(err.value) == MSG_NO_SITE.format(name="iiwa14", site="tool", sites="'attachment_site'")


def test_joint_limit_modes(iiwa, pa10):
    """"model" enforces what the MJCF declares; True all; False none (then every hinge wraps).
    The bundled PA-10 declares limited="false", so "model" is exactly its old default (False)."""
    assert iiwa.enforced.all() and not iiwa.wraps.any() and iiwa.joint_limits_mode is True
    free = ft.load_robot(IIWA, joint_limits=False, tool_site="attachment_site")
    assert not free.enforced.any() and free.wraps.all() and not free.model.jnt_limited.any()
    np.testing.assert_array_equal(free.limits, iiwa.limits)
    assert ft.load_robot(IIWA, joint_limits=True, tool_site="attachment_site").enforced.all()
    off = ft.load_robot("pa10", joint_limits=False)
    assert not pa10.enforced.any() and pa10.wraps.all() and pa10.joint_limits_mode is False
    np.testing.assert_array_equal(pa10.model.jnt_limited, off.model.jnt_limited)
    np.testing.assert_array_equal(pa10.model.jnt_range, off.model.jnt_range)
    with pytest.raises(ft.RobotError) as err:
        ft.load_robot("pa10", joint_limits="yes")
    assert str(err.value) == MSG_JOINT_LIMITS.format(name="pa10", value="yes")


def test_joint_limits_off_manifolds_finish(iiwa):
    """A limited-range MJCF with joint_limits=False: hinges wrap, so every manifold closes (a
    loop) well within the sample budget, in seconds."""
    free = ft.load_robot(IIWA, joint_limits=False, tool_site="attachment_site")
    q = np.radians([20.0, 40.0, -10.0, -70.0, 15.0, 50.0, 5.0])
    ms = ft.self_motion_manifolds(free, free.forward(q), np.random.default_rng(0))
    assert len(ms) >= 1
    for man in ms:
        assert man.closed, man.end_reasons


def _spec() -> mujoco.MjSpec:
    return mujoco.MjSpec.from_file(str(IIWA))


def test_torque_limit_sources(iiwa):
    """Motor ctrlrange x gear, else actuator forcerange, else joint actuatorfrcrange, else the
    published table; a position servo's ctrlrange is never used; no source is an error."""
    np.testing.assert_array_equal(torque_limits(iiwa.model), np.c_[-IIWA_NM, IIWA_NM])
    assert TORQUE_LIMITS_NM["iiwa14"] == tuple(IIWA_NM)
    spec = _spec()  # forcerange on the servos
    for a in spec.actuators:
        a.forcelimited, a.forcerange = mujoco.mjtLimited.mjLIMITED_TRUE, [-50.0, 60.0]
    np.testing.assert_array_equal(torque_limits(spec.compile())[:, 1], np.full(7, 60.0))
    spec = _spec()  # joint actuatorfrcrange
    for j in spec.joints:
        j.actfrclimited, j.actfrcrange = mujoco.mjtLimited.mjLIMITED_TRUE, [-7.0, 7.0]
    np.testing.assert_array_equal(torque_limits(spec.compile())[:, 0], np.full(7, -7.0))
    spec = _spec()  # torque motors with gear 2
    motorize(spec, np.c_[-np.ones(7), np.ones(7)] * 5.0)
    for a in spec.actuators:
        a.gear = [2.0, 0, 0, 0, 0, 0]
    np.testing.assert_array_equal(torque_limits(spec.compile())[:, 1], np.full(7, 10.0))
    spec = _spec()
    spec.modelname = "unknown_arm"
    with pytest.raises(ft.RobotError) as err:
        torque_limits(spec.compile())
    assert str(err.value) == MSG_NO_TORQUE_LIMITS.format(name="unknown_arm", joint=1,
                                                         known=", ".join(sorted(TORQUE_LIMITS_NM)))


def test_simulator_motorizes_servos_only(iiwa, pa10):
    """The iiwa's servos become gear-1 torque motors bounded by its published limits (keyframe
    ctrl resized, armature added where the MJCF has none); the PA-10's motors are kept as is."""
    with Simulator(ft.Scene(iiwa, [])) as sim:
        m = sim.model
        assert sim.motorized and m.nu == 7
        assert np.all(m.actuator_biastype == mujoco.mjtBias.mjBIAS_NONE)
        np.testing.assert_array_equal(m.actuator_trnid[:, 0], np.arange(7))
        np.testing.assert_array_equal(sim.ctrl_hi, IIWA_NM)
        np.testing.assert_array_equal(m.key_ctrl, np.zeros((m.nkey, 7)))
        np.testing.assert_array_equal(m.dof_armature, np.full(7, MOTOR_ARMATURE))
    assert iiwa.model.nu == 7 and iiwa.model.actuator_biastype[0] == mujoco.mjtBias.mjBIAS_AFFINE
    with Simulator(ft.Scene(pa10, [])) as sim:
        assert not sim.motorized
        np.testing.assert_array_equal(sim.model.actuator_ctrlrange, pa10.model.actuator_ctrlrange)
        np.testing.assert_array_equal(sim.model.dof_armature, pa10.model.dof_armature)


def run(argv, capsys):
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def plan_json(tmp_path_factory):
    path = tmp_path_factory.mktemp("iiwa") / "plan.json"
    assert cli.main(["plan", str(SCENARIO), "-o", str(path)]) == 0
    return path


def test_cli_scenario_check(capsys):
    code, out, err = run(["scenario", "check", SCENARIO], capsys)
    assert code == 0, err
    assert "attachment_site" in out and "joint limits enforced" in out


def test_plan_records_robot_spec(plan_json):
    """plan.json records the whole robot spec, and the plan reloads with the same tool site."""
    d = json.loads(plan_json.read_text())
    assert d["robot_spec"] == {"ref": str(IIWA.resolve()), "tool_site": "attachment_site", "task": None,
                               "joint_limits": True}
    assert d["critical_joints"] == [4] and d["tolerant_joints"] == [1, 2, 3, 5, 6, 7]
    plan = ft.Plan.load(plan_json)
    assert plan.robot.tool_site == "attachment_site" and plan.robot.enforced.all()


@pytest.mark.parametrize("joint,time", [(1, 0.0), (2, 1.0), (3, 2.0), (5, 1.5), (6, 0.9), (7, 2.8)])
def test_cli_dynamic_tolerant_lock_reaches_goal(plan_json, tmp_path, capsys, joint, time):
    """Each tolerant joint locked in dynamic mode: goal within 2 mm / 0.5 deg, no obstacle
    contact, tracking error < 1e-2 rad (the servos replaced by the published torque limits)."""
    out_json = tmp_path / "outcome.json"
    code, out, err = run(["simulate", SCENARIO, "--plan", plan_json, "--fail-joint", joint,
                          "--fail-time", time, "--mode", "dynamic", "--json", out_json], capsys)
    assert code == 0, out + err
    o = json.loads(out_json.read_text())
    assert o["reached"] and o["position_error_m"] < 2e-3 and np.degrees(o["orientation_error_rad"]) < 0.5
    assert o["obstacle_contact_steps"] == 0
    assert o["max_tracking_error_rad"] < 1e-2
    assert o["saturated_steps"] == 0


def test_render_draws_collision_geoms(iiwa, pa10, tmp_path):
    """The stripped iiwa has no visual geoms: the renderer draws its collision geoms (group 2 in
    its copy), and a few frames render; models with visual geoms are drawn unchanged."""
    from fttestbed.viz.camera import robot_visual_geoms
    from fttestbed.viz.render import drawn_model, render_trajectory

    scene = ft.Scene(iiwa, [ft.Sphere((0.5, 0.0, 0.5), 0.1)])
    obstacles = {int(g) for g in scene.obstacle_geom_ids}
    assert len(robot_visual_geoms(scene.model, obstacles)) == 0
    drawn = drawn_model(scene)
    assert len(robot_visual_geoms(drawn, obstacles)) >= 30
    assert np.array_equal(scene.model.geom_group[list(obstacles)], drawn.geom_group[list(obstacles)])
    pa = ft.Scene(pa10, [])
    np.testing.assert_array_equal(drawn_model(pa).geom_group, pa.model.geom_group)
    q = np.vstack([iiwa.home, iiwa.home + 0.05, iiwa.home + 0.1])
    res = render_trajectory(scene, [0.0, 0.05, 0.1], q, tmp_path / "iiwa.mp4", fps=20, width=96, height=64)
    assert (tmp_path / "iiwa.mp4").stat().st_size > 0 and res is not None


def test_info_panda(capsys):
    code, out, err = run(["info", "--robot", "panda"], capsys)
    assert code == 0, err
    assert out.startswith("robot: panda (") and out.count("] on ") == 7
    code, out, err = run(["info", "--robot", IIWA, "--tool-site", "attachment_site"], capsys)
    assert code == 0 and "robot: iiwa14" in out, err
