"""Verdicts that are earned (issue 20): a trial is judged against what was checked.

Item 1: the goal is the scenario's, never the plan's -- ``ft.simulate`` with a Scenario and
``fttestbed.env.load`` run the CLI's plan-to-scenario binding (``planning.binding.bind_plan``).
Item 3: the execution certificate is a checked claim -- measured tracking error within the
controller's bound at every step, the bound covering the model's friction, damping, armature
and torque limits.
"""

from __future__ import annotations

import math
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


def test_duck_plan_with_a_scenario_is_refused(ab):
    _, a, _, plan_a, _ = ab

    class Duck:
        robot, dof, theta_s, goal_pose = plan_a.robot, plan_a.dof, plan_a.theta_s, plan_a.goal_pose
        nominal_path, tolerant_joints = plan_a.nominal_path, plan_a.tolerant_joints
        escape_path = plan_a.escape_path

    with pytest.raises(InputError, match="binds a fttestbed.Plan"):
        ft.simulate(a, Duck(), failure=None)
    assert math.isfinite(ft.simulate(a.scene(), Duck(), failure=None, mode="kinematic").position_error_m)
