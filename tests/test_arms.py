"""Published arm files as they come (issue 22): tool sites, random scenarios, the arm files' refusals."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import fttestbed as ft
from fttestbed.errors import InputError, RobotError
from fttestbed.kinematics.robot import MSG_NO_SITE
from fttestbed.scenario.random import random_scenario

MENAGERIE = Path(__file__).parent / "data" / "menagerie"


def test_panda_with_hand_refused_naming_sites_and_the_fix():
    """The Panda-with-hand file has no site: a one-line error that lists the sites (none) and says to add one."""
    with pytest.raises(RobotError) as err:
        ft.load_robot(str(MENAGERIE / "panda.xml"), tool_site="hand")
    msg = str(err.value)
    assert msg == MSG_NO_SITE.format(name="panda", site="hand", sites="none")
    assert "\n" not in msg and "sites: none" in msg and '<site name="hand"/>' in msg


def test_random_scenario_keeps_tool_site_and_limit_mode(tmp_path):
    """A path + tool_site: the scenario names the site, writes the robot's own limit mode
    ("model" on the Gen3, whose joints 1, 3, 5, 7 are continuous) and loads back the same robot."""
    s = random_scenario(3, str(MENAGERIE / "gen3.xml"), tool_site="pinch_site")
    assert s.robot.tool_site == "pinch_site"
    d = tomllib.loads(s.to_toml())
    assert d["robot"]["tool_site"] == "pinch_site"
    assert d["joint_limits"] == "model"
    f = tmp_path / "g.toml"
    f.write_text(s.to_toml())
    back = ft.load_scenario(f)
    assert back.robot.tool_site == "pinch_site"
    assert (back.robot.enforced == s.robot.enforced).all()
    assert not back.robot.enforced[[0, 2, 4, 6]].any()


def test_random_scenario_tool_site_conflict_with_robot():
    rob = ft.load_robot(str(MENAGERIE / "gen3.xml"), tool_site="pinch_site")
    assert random_scenario(3, rob).robot.tool_site == "pinch_site"
    with pytest.raises(InputError, match="tool_site 'tool' differs from the robot's 'pinch_site'"):
        random_scenario(3, rob, tool_site="tool")


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "fttestbed", *args], capture_output=True, text=True, timeout=300)


def test_cli_scenario_random_tool_site(tmp_path):
    out = tmp_path / "s.toml"
    r = _cli("scenario", "random", "--seed", "4", "--robot", str(MENAGERIE / "gen3.xml"),
             "--tool-site", "pinch_site", "-o", str(out))
    assert r.returncode == 0, r.stderr
    d = tomllib.loads(out.read_text())
    assert d["robot"]["tool_site"] == "pinch_site" and d["joint_limits"] == "model"
    c = _cli("scenario", "check", str(out))
    assert c.returncode == 0 and f"{out}: ok" in c.stdout
    bad = _cli("scenario", "random", "--seed", "4", "--robot", str(MENAGERIE / "gen3.xml"))
    assert bad.returncode == 2
    assert "no site named 'tool'" in bad.stderr and "'pinch_site'" in bad.stderr


XARM = MENAGERIE / "xarm7.xml"


def test_xarm_gripper_joints_held_arm_joints_planned():
    """xArm 7 + gripper (13 hinges): the 7 joints on the chain to link_tcp are planned, the 6
    gripper joints held at home; the tool and every geom sit where the full model puts them
    with the gripper at its home values, so collision sees the same gripper."""
    import mujoco
    import numpy as np
    r = ft.load_robot(str(XARM), tool_site="link_tcp")
    assert r.dof == 7 and r.redundancy == 1
    assert r.joint_names == tuple(f"joint{i}" for i in range(1, 8))
    assert len(r.held.names) == 6 and all("knuckle" in n or "finger" in n or "driver" in n for n in r.held.names)
    full = mujoco.MjModel.from_xml_path(str(XARM))
    assert full.njnt == 13
    key = mujoco.mj_name2id(full, mujoco.mjtObj.mjOBJ_KEY, "home")
    assert np.allclose(r.home, full.key_qpos[key][:7])
    assert r.model.ngeom == full.ngeom and r.model.neq == 0 and r.model.nu == 7
    d = mujoco.MjData(full)
    for q in np.random.default_rng(0).uniform(-1.0, 1.0, (3, 7)):
        d.qpos[:] = full.key_qpos[key]
        d.qpos[:7] = q
        mujoco.mj_kinematics(full, d)
        p = r.forward(q)
        assert np.abs(p.position - d.site_xpos[r.site_id]).max() < 1e-12
        rd = r._kinematics(q)
        assert np.abs(rd.geom_xpos - d.geom_xpos).max() < 1e-12


def test_arm_joints_named_must_be_on_chain(tmp_path):
    from fttestbed.kinematics.arm import MSG_ARM_JOINT
    with pytest.raises(RobotError) as err:
        ft.load_robot(str(XARM), tool_site="link_tcp", arm_joints=["joint1", "left_driver_joint"])
    valid = ", ".join(f"joint{i}" for i in range(1, 8))
    assert str(err.value) == MSG_ARM_JOINT.format(name="xarm7", joint="left_driver_joint", valid=valid)
    r = ft.load_robot(str(XARM), tool_site="link_tcp", arm_joints=[f"joint{i}" for i in range(1, 8)])
    assert r.robot_spec.arm_joints == tuple(f"joint{i}" for i in range(1, 8))
    assert r.robot_spec.load().joint_names == r.joint_names


def test_xarm_check_plan_and_dynamic_lock(tmp_path):
    """Through the CLI: scenario check, plan a close-goal task, simulate (dynamic) a lock of a
    tolerated joint; plan and outcome name the arm joints."""
    import json
    import numpy as np
    r = ft.load_robot(str(XARM), tool_site="link_tcp")
    qs = r.home.copy()
    qg = qs + np.array([0.3, -0.2, 0.25, 0.2, -0.3, 0.2, 0.3])
    ps, pg = r.forward(qs), r.forward(qg)

    def table(p: ft.Pose) -> str:
        return f"position = {p.position.tolist()}\nquaternion_wxyz = {p.quaternion_wxyz().tolist()}\n"

    sc = tmp_path / "x.toml"
    sc.write_text(f'name = "xarm7_close"\nrobot = {{ path = "{XARM}", tool_site = "link_tcp", '
                  f'arm_joints = {json.dumps(list(r.joint_names))} }}\n'
                  f"[start]\n{table(ps)}[goal]\n{table(pg)}"
                  "[[obstacles]]\ncenter = [0.6, 0.4, 0.3]\nradius = 0.1\n")
    c = _cli("scenario", "check", str(sc))
    assert c.returncode == 0, c.stdout + c.stderr
    plan = tmp_path / "x.json"
    p = _cli("plan", str(sc), "-o", str(plan))
    assert p.returncode == 0, p.stdout + p.stderr
    rec = json.loads(plan.read_text())
    assert rec["robot_spec"]["arm_joints"] == list(r.joint_names) and rec["dof"] == 7
    tol = rec["tolerant_joints"]
    assert len(tol) >= 1
    out = tmp_path / "o.json"
    s = _cli("simulate", str(sc), "--plan", str(plan), "--fail-joint", str(tol[0]), "--fail-time", "0.5",
             "--mode", "dynamic", "--json", str(out))
    assert s.returncode == 0, s.stdout + s.stderr
    assert "REACHED the goal" in s.stdout and "obstacle contact steps 0" in s.stdout
