"""Scenario files and planner options: loading, validation messages, random obstacles, TOML round trip."""

from __future__ import annotations

import math
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import fttestbed as ft
from fttestbed.collision.scene import CLEARANCE_CAP
from fttestbed.collision.probe import SphereProbe
from fttestbed.scenario import format as S
from fttestbed.scenario import obstacles as O
from fttestbed.scenario import random as R
from fttestbed.scenario import validate as V
from fttestbed.scenario.workspace import workspace
from fttestbed.kinematics.ik import require_reachable
from fttestbed.planning.options import (
    MSG_OPT_NOT_FINITE,
    MSG_OPT_NOT_INT,
    MSG_OPT_NOT_NUMBER,
    MSG_OPT_RANGE,
    MSG_OPT_UNKNOWN,
    PlannerOptions,
)
from fttestbed.resources import MODELS_DIR

from conftest import PA10_START, ROBOT_HINT
from conftest import SCENARIO_TOML as GOOD


def write(tmp_path: Path, text: str, name: str = "case.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def load_error(path: Path) -> str:
    with pytest.raises(ft.ScenarioError) as info:
        S.load_scenario(path)
    msg = str(info.value)
    assert "\n" not in msg
    return msg


def system_i(a: float, b: float, c: float) -> np.ndarray:
    """Rz(a) Rx(b) Rz(c), angles in degrees: the paper's Euler System I."""
    a, b, c = np.radians([a, b, c])

    def rz(t):
        return np.array([[np.cos(t), -np.sin(t), 0], [np.sin(t), np.cos(t), 0], [0, 0, 1]])

    def rx(t):
        return np.array([[1, 0, 0], [0, np.cos(t), -np.sin(t)], [0, np.sin(t), np.cos(t)]])

    return rz(a) @ rx(b) @ rz(c)


# ----------------------------------------------------------------- good files
def test_good_file_loads(tmp_path):
    p = write(tmp_path, GOOD, "paper_a.toml")
    s = S.load_scenario(p)
    assert s.name == "paper_a" and s.path == str(p)
    assert s.robot.name == "pa10" and s.robot.dof == 7 and not s.robot.enforced.any()
    assert not s.self_collision and not s.floor
    np.testing.assert_allclose(s.start_pose.position, [0.4, -0.5, 0.6], atol=1e-15)
    np.testing.assert_allclose(s.start_pose.rotation, system_i(-63.4, 126.9, 63.4), atol=1e-12)
    np.testing.assert_allclose(s.goal_pose.rotation, system_i(10.0, 150.0, -20.0), atol=1e-12)
    assert s.start_config is None and s.goal_config is None
    assert len(s.obstacles) == 11 and s.n_generated == 10
    assert s.obstacles[0] == ft.Sphere((0.5, 0.0, 0.5), 0.127)
    assert all(o.radius == pytest.approx(0.127) for o in s.obstacles)
    assert s.obstacles_random == O.RandomObstacles(10, 0.254, 3)
    assert s.planner == PlannerOptions(margin_m=0.02, path_samples=30)
    scene = s.scene()
    assert scene.margin == 0.02 and len(scene.obstacles) == 11
    assert s.scene(margin=0.0).margin == 0.0


def test_name_and_flags(tmp_path):
    text = 'name = "custom"\njoint_limits = true\nself_collision = true\nfloor = true\n' + PA10_START
    s = S.load_scenario(write(tmp_path, text))
    assert s.name == "custom" and s.robot.enforced.all() and s.self_collision and s.floor
    assert s.obstacles == () and s.obstacles_random is None


def test_configuration_deg_is_degrees(tmp_path):
    deg = [10.0, 20.0, -30.0, 40.0, 50.0, -60.0, 70.0]
    text = f'robot = "pa10"\n[start]\nconfiguration_deg = {deg}\n[goal]\nconfiguration_deg = {deg[::-1]}\n'
    s = S.load_scenario(write(tmp_path, text))
    np.testing.assert_allclose(s.start_config, np.radians(deg), atol=1e-15)
    assert s.start_pose is None
    np.testing.assert_allclose(s.goal_config, np.radians(deg[::-1]), atol=1e-15)
    fk = s.robot.forward(np.radians(deg[::-1]))
    np.testing.assert_allclose(s.goal_pose.position, fk.position, atol=1e-15)
    np.testing.assert_allclose(s.goal_pose.rotation, fk.rotation, atol=1e-15)
    np.testing.assert_allclose(s.start_tool_pose().position, s.robot.forward(np.radians(deg)).position)


def test_quaternion_orientation(tmp_path):
    text = PA10_START.replace("euler_zxz_deg = [10.0, 150.0, -20.0]", "quaternion_wxyz = [0.0, 2.0, 0.0, 0.0]")
    s = S.load_scenario(write(tmp_path, text))
    np.testing.assert_allclose(s.goal_pose.rotation, np.diag([1.0, -1.0, -1.0]), atol=1e-15)


def test_planar_xy_position_padded(tmp_path):
    text = 'robot = "planar3r"\n[start]\nposition = [1.2, 0.5]\n[goal]\nposition = [-1.0, 1.0, 0.1]\n'
    s = S.load_scenario(write(tmp_path, text))
    z_home = s.robot.forward(s.robot.home).position[2]
    np.testing.assert_allclose(s.start_pose.position, [1.2, 0.5, z_home])
    np.testing.assert_allclose(s.start_pose.rotation, np.eye(3))
    np.testing.assert_allclose(s.goal_pose.position, [-1.0, 1.0, 0.1])


def test_relative_robot_path_resolves_against_scenario_folder(tmp_path):
    (tmp_path / "sub").mkdir()
    shutil.copy(MODELS_DIR / "planar3r.xml", tmp_path / "sub" / "arm.xml")
    text = 'robot = "arm.xml"\n[start]\nposition = [1.2, 0.5]\n[goal]\nposition = [-1.0, 1.0]\n'
    s = S.load_scenario(write(tmp_path / "sub", text, "rel.toml"))
    assert s.robot.name == "arm" and s.robot.task == "xy"
    assert s.robot_ref() == str((tmp_path / "sub" / "arm.xml").resolve())
    again = S.load_scenario(write(tmp_path, s.to_toml(), "moved.toml"))  # absolute path written
    assert again.isclose(s)


# ---------------------------------------------------------------- error cases
def _case(body: str, old: str, new: str) -> str:
    assert old in body, old
    return body.replace(old, new)


POS = "position = [0.4, -0.5, 0.6]"
RADIUS = "radius = 0.127"

ERROR_CASES = {
    "missing robot": (
        _case(PA10_START, 'robot = "pa10"\n', ""),
        lambda w: S.MSG_MISSING.format(where=w, key="robot", hint=ROBOT_HINT),
    ),
    "unknown robot": (
        _case(PA10_START, '"pa10"', '"pa11"'),
        lambda w: S.MSG_ROBOT.format(where=w, error=f"robot: unknown 'pa11'; {ROBOT_HINT}"),
    ),
    "robot not a string": (
        _case(PA10_START, '"pa10"', "7"),
        lambda w: V.MSG_NOT_STRING.format(where=w, key="robot", value=7),
    ),
    "unknown top-level key": (
        "colour = 1\n" + PA10_START,
        lambda w: V.MSG_UNKNOWN_KEY.format(where=w, key="colour", valid=", ".join(S.TOP_KEYS)),
    ),
    "unknown start key": (
        _case(PA10_START, POS, POS + "\nspeed = 3"),
        lambda w: V.MSG_UNKNOWN_KEY.format(where=w, key="start.speed", valid=", ".join(S.POSE_KEYS)),
    ),
    "start not a table": (
        'start = 3\nrobot = "pa10"\n[goal]\nposition = [0.5, 0.4, 0.3]\neuler_zxz_deg = [0, 0, 0]\n',
        lambda w: V.MSG_NOT_TABLE.format(where=w, key="start", value=3),
    ),
    "missing start": (
        'robot = "pa10"\n[goal]\nposition = [0.5, 0.4, 0.3]\neuler_zxz_deg = [0, 0, 0]\n',
        lambda w: S.MSG_MISSING.format(where=w, key="start", hint=S._pose_hint("pose")),
    ),
    "missing goal position": (
        _case(PA10_START, "position = [0.5, 0.4, 0.3]\n", ""),
        lambda w: S.MSG_MISSING.format(where=w, key="goal.position", hint=S._pose_hint("pose")),
    ),
    "missing orientation": (
        _case(PA10_START, "euler_zxz_deg = [-63.4, 126.9, 63.4]\n", ""),
        lambda w: S.MSG_MISSING.format(
            where=w, key="start.euler_zxz_deg",
            hint="robot 'pa10' has a 6-D pose task: give euler_zxz_deg or quaternion_wxyz"),
    ),
    "two orientations": (
        _case(PA10_START, POS, POS + "\nquaternion_wxyz = [1, 0, 0, 0]"),
        lambda w: S.MSG_ORIENTATION_BOTH.format(where=w, key="start"),
    ),
    "configuration and pose": (
        _case(PA10_START, POS, POS + "\nconfiguration_deg = [0, 0, 0, 0, 0, 0, 0]"),
        lambda w: S.MSG_START_EXCLUSIVE.format(
            where=w, key="start", keys="configuration_deg, euler_zxz_deg, position"),
    ),
    "wrong length": (
        _case(PA10_START, POS, "position = [0.4, -0.5]"),
        lambda w: V.MSG_LENGTH.format(where=w, key="start.position", n=3, got=2, value=[0.4, -0.5]),
    ),
    "not a list": (
        _case(PA10_START, POS, "position = 0.4"),
        lambda w: V.MSG_NOT_LIST.format(where=w, key="start.position", n=3, value=0.4),
    ),
    "configuration wrong length": (
        'robot = "pa10"\n[start]\nconfiguration_deg = [1, 2, 3]\n[goal]\nposition = [0.5, 0.4, 0.3]\n'
        "euler_zxz_deg = [0, 0, 0]\n",
        lambda w: V.MSG_LENGTH.format(where=w, key="start.configuration_deg", n=7, got=3, value=[1, 2, 3]),
    ),
    "nan": (
        _case(PA10_START, POS, "position = [0.4, nan, 0.6]"),
        lambda w: V.MSG_NOT_FINITE.format(where=w, key="start.position[1]", value=math.nan),
    ),
    "inf": (
        _case(PA10_START, "[10.0, 150.0, -20.0]", "[10.0, -inf, -20.0]"),
        lambda w: V.MSG_NOT_FINITE.format(where=w, key="goal.euler_zxz_deg[1]", value=-math.inf),
    ),
    "non-numeric": (
        _case(PA10_START, POS, 'position = [0.4, "a", 0.6]'),
        lambda w: V.MSG_NOT_NUMBER.format(where=w, key="start.position[1]", value="a"),
    ),
    "bool in vector": (
        _case(PA10_START, POS, "position = [0.4, true, 0.6]"),
        lambda w: V.MSG_NOT_NUMBER.format(where=w, key="start.position[1]", value=True),
    ),
    "zero quaternion": (
        _case(PA10_START, "euler_zxz_deg = [10.0, 150.0, -20.0]", "quaternion_wxyz = [0, 0, 0, 0]"),
        lambda w: S.MSG_ZERO_QUATERNION.format(where=w, key="goal.quaternion_wxyz", value=[0, 0, 0, 0]),
    ),
    "negative radius": (
        PA10_START + "[[obstacles]]\ncenter = [1, 1, 1]\nradius = -0.1\n",
        lambda w: V.MSG_NOT_POSITIVE.format(where=w, key="obstacles[0].radius", unit="m", value=-0.1),
    ),
    "nan radius": (
        PA10_START + "[[obstacles]]\ncenter = [1, 1, 1]\nradius = 0.1\n[[obstacles]]\ncenter = [1, 1, 1]\n"
        "radius = nan\n",
        lambda w: V.MSG_NOT_FINITE.format(where=w, key="obstacles[1].radius", value=math.nan),
    ),
    "missing radius": (
        PA10_START + "[[obstacles]]\ncenter = [1, 1, 1]\n",
        lambda w: S.MSG_MISSING.format(where=w, key="obstacles[0].radius", hint="give radius [m] > 0"),
    ),
    "unknown obstacle key": (
        PA10_START + "[[obstacles]]\ncenter = [1, 1, 1]\nradius = 0.1\ncolor = 'red'\n",
        lambda w: V.MSG_UNKNOWN_KEY.format(where=w, key="obstacles[0].color", valid="center, radius"),
    ),
    "obstacles not an array of tables": (
        "obstacles = 3\n" + PA10_START,
        lambda w: S.MSG_NOT_TABLE_LIST.format(where=w, key="obstacles", value=3),
    ),
    "flag not a bool": (
        "floor = 1\n" + PA10_START,
        lambda w: V.MSG_NOT_BOOL.format(where=w, key="floor", value=1),
    ),
    "name not a string": (
        "name = 3\n" + PA10_START,
        lambda w: V.MSG_NOT_STRING.format(where=w, key="name", value=3),
    ),
    "random unknown key": (
        PA10_START + "[obstacles_random]\ncount = 3\nradius = 0.1\n",
        lambda w: V.MSG_UNKNOWN_KEY.format(where=w, key="obstacles_random.radius",
                                           valid="count, diameter, seed"),
    ),
    "random count not integer": (
        PA10_START + "[obstacles_random]\ncount = 2.5\n",
        lambda w: V.MSG_NOT_INT.format(where=w, key="obstacles_random.count", low=0, value=2.5),
    ),
    "random negative seed": (
        PA10_START + "[obstacles_random]\nseed = -1\n",
        lambda w: V.MSG_NOT_INT.format(where=w, key="obstacles_random.seed", low=0, value=-1),
    ),
    "random zero diameter": (
        PA10_START + "[obstacles_random]\ndiameter = 0\n",
        lambda w: V.MSG_NOT_POSITIVE.format(where=w, key="obstacles_random.diameter", unit="m", value=0),
    ),
    "random obstacles do not fit": (
        PA10_START + "[obstacles_random]\ncount = 1\ndiameter = 10.0\n",
        lambda w: O.MSG_RANDOM_FULL.format(where=w, placed=0, count=1, diameter=10.0,
                                           draws=O.RANDOM_MAX_DRAWS),
    ),
    "planner negative margin": (
        PA10_START + "[planner]\nmargin_m = -1\n",
        lambda w: f"{w}: planner.margin_m: must be >= 0 [m], got -1",
    ),
    "planner unknown key": (
        PA10_START + "[planner]\nmargins = 1\n",
        lambda w: MSG_OPT_UNKNOWN.format(where=w, label="planner.margins",
                                         valid=", ".join(PlannerOptions.keys())),
    ),
    "planner non-integer samples": (
        PA10_START + "[planner]\npath_samples = 10.5\n",
        lambda w: MSG_OPT_NOT_INT.format(where=w, label="planner.path_samples", value=10.5),
    ),
    "planner nan": (
        PA10_START + "[planner]\nmanifold_gap_rad = nan\n",
        lambda w: MSG_OPT_NOT_FINITE.format(where=w, label="planner.manifold_gap_rad", unit="rad",
                                            value=math.nan),
    ),
    "orientation for xy robot": (
        'robot = "planar3r"\n[start]\nposition = [1.2, 0.5]\neuler_zxz_deg = [0, 0, 0]\n'
        "[goal]\nposition = [-1.0, 1.0]\n",
        lambda w: S.MSG_ORIENTATION_FORBIDDEN.format(where=w, key="start.euler_zxz_deg", robot="planar3r",
                                                     task="xy", value=[0, 0, 0]),
    ),
    "xy position wrong length": (
        'robot = "planar3r"\n[start]\nposition = [1.2]\n[goal]\nposition = [-1.0, 1.0]\n',
        lambda w: V.MSG_LENGTH.format(where=w, key="start.position", n="2 or 3", got=1, value=[1.2]),
    ),
    "joint limit": (
        'robot = "pa10"\njoint_limits = true\n[start]\nconfiguration_deg = [0, 100, 0, 0, 0, 0, 0]\n'
        "[goal]\nposition = [0.5, 0.4, 0.3]\neuler_zxz_deg = [0, 180, 0]\n",
        lambda w: S.MSG_JOINT_LIMIT.format(where=w, key="start.configuration_deg", joint=2, deg=100.0,
                                           lo=-93.99945587, hi=93.99945587),
    ),
}


@pytest.mark.parametrize("case", list(ERROR_CASES))
def test_error_messages(tmp_path, case):
    text, expected = ERROR_CASES[case]
    p = write(tmp_path, text)
    assert load_error(p) == expected(str(p))


def test_toml_syntax_error_names_file_and_line(tmp_path):
    p = write(tmp_path, 'robot = "pa10"\n[start\n')
    msg = load_error(p)
    assert msg == S.MSG_TOML.format(where=p, error="Expected ']' at the end of a table declaration "
                                                    "(at line 2, column 7)")


def test_unreadable_file(tmp_path):
    p = tmp_path / "missing.toml"
    assert load_error(p) == S.MSG_READ.format(where=p, error="No such file or directory")
    bad = tmp_path / "latin1.toml"
    bad.write_bytes(b'name = "caf\xe9"\n')
    assert load_error(bad).startswith(S.MSG_READ.format(where=bad, error="not UTF-8 text"))


def test_unknown_robot_path_is_resolved_in_message(tmp_path):
    p = write(tmp_path, _case(PA10_START, '"pa10"', '"nothere.xml"'))
    resolved = tmp_path.resolve() / "nothere.xml"
    assert load_error(p) == f"{p}: robot: unknown '{resolved}'; {ROBOT_HINT}"


def test_pinned_start_touching_obstacle(tmp_path, pa10):
    # straight-up arm: the tool is at z = 0.315 + 1.25; obstacle 1 sits on the upper arm
    obstacles = [ft.Sphere((1.0, 1.0, 0.3), 0.1), ft.Sphere((0.1, 0.0, 0.9), 0.127)]
    text = ('robot = "pa10"\n[start]\nconfiguration_deg = [0, 0, 0, 0, 0, 0, 0]\n'
            "[goal]\nposition = [0.5, 0.4, 0.3]\neuler_zxz_deg = [0, 180, 0]\n")
    for o in obstacles:
        text += f"[[obstacles]]\ncenter = {list(o.center)}\nradius = {o.radius}\n"
    p = write(tmp_path, text)
    clearance = ft.Scene(pa10, obstacles[1:]).clearance(np.zeros(7))
    assert clearance < 0
    assert load_error(p) == S.MSG_START_TOUCHES.format(where=p, index=1, clearance=clearance, margin=0.01)
    # a clearance between 0 and the margin is an error too; a larger margin catches it
    far = ft.Sphere((0.1 + 0.025 - clearance, 0.0, 0.9), 0.127)  # clearance ~ 0.025 m
    c_far = ft.Scene(pa10, [far]).clearance(np.zeros(7))
    assert 0.01 < c_far < 0.05
    text2 = text.split("[[obstacles]]")[0] + f"[[obstacles]]\ncenter = {list(far.center)}\nradius = 0.127\n"
    S.load_scenario(write(tmp_path, text2, "ok.toml"))
    p3 = write(tmp_path, text2 + "[planner]\nmargin_m = 0.05\n", "margin.toml")
    assert load_error(p3) == S.MSG_START_TOUCHES.format(where=p3, index=0, clearance=c_far, margin=0.05)


def test_pinned_start_floor_collision(tmp_path):
    # joint 2 at 90 deg folds the arm horizontal at z = 0.315; joint 4 at 90 deg points it down
    text = ('robot = "pa10"\nfloor = true\n[start]\nconfiguration_deg = [0, 90, 0, 90, 0, 0, 0]\n'
            "[goal]\nposition = [0.5, 0.4, 0.3]\neuler_zxz_deg = [0, 180, 0]\n")
    p = write(tmp_path, text)
    assert load_error(p) == S.MSG_PINNED_START_COLLIDES.format(where=p, what="floor")
    S.load_scenario(write(tmp_path, text.replace("floor = true", "floor = false"), "nofloor.toml"))


# ----------------------------------------------------------- random obstacles
def _random_text(seed: int, start: str | None = None, count: int = 10) -> str:
    base = PA10_START if start is None else start
    return base + f"[obstacles_random]\ncount = {count}\ndiameter = 0.254\nseed = {seed}\n"


def test_same_seed_same_obstacles(tmp_path):
    a = S.load_scenario(write(tmp_path, _random_text(5), "a.toml"))
    b = S.load_scenario(write(tmp_path, _random_text(5), "b.toml"))
    c = S.load_scenario(write(tmp_path, _random_text(6), "c.toml"))
    assert a.obstacles == b.obstacles and len(a.obstacles) == 10
    assert a.obstacles != c.obstacles


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_generated_obstacles_keep_clear_of_start(tmp_path, seed):
    s = S.load_scenario(write(tmp_path, _random_text(seed)))
    robot, margin = s.robot, s.planner.margin_m
    q0 = require_reachable(robot, s.start_pose, np.random.default_rng(seed)).q
    scene = s.scene()
    assert scene.clearance(q0) >= margin - 1e-9
    assert not scene.in_collision(q0)
    ws = workspace(robot)
    centers = np.array([o.center for o in s.obstacles])
    for i, o in enumerate(s.obstacles):
        assert o.radius == pytest.approx(0.127)
        assert o.center[2] > o.radius
        r = np.linalg.norm(np.array(o.center) - ws.shoulder)
        assert O.RANDOM_INNER_RADIUS - 1e-12 <= r <= ws.reach + 1e-12
        gaps = np.linalg.norm(centers - centers[i], axis=1)
        gaps[i] = np.inf
        assert gaps.min() >= 2 * o.radius
        assert np.linalg.norm(np.array(o.center) - s.goal_pose.position) >= o.radius + margin


def test_generated_obstacles_with_pinned_start_and_explicit(tmp_path):
    start = ('robot = "pa10"\n[start]\nconfiguration_deg = [20, 40, -10, 70, 15, 50, 0]\n'
             "[goal]\nposition = [0.5, 0.4, 0.3]\neuler_zxz_deg = [0, 180, 0]\n"
             "[[obstacles]]\ncenter = [0.6, -0.6, 0.4]\nradius = 0.15\n")
    s = S.load_scenario(write(tmp_path, _random_text(11, start, count=12)))
    assert len(s.obstacles) == 13
    q = s.start_config
    assert s.scene().clearance(q) >= s.planner.margin_m - 1e-9
    explicit = s.obstacles[0]
    for o in s.obstacles[1:]:
        assert np.linalg.norm(np.subtract(o.center, explicit.center)) >= o.radius + explicit.radius


def test_planar_random_obstacles_in_plane(tmp_path):
    text = ('robot = "planar3r"\n[start]\nposition = [1.2, 0.5]\n[goal]\nposition = [-1.0, 1.0]\n'
            "[obstacles_random]\ncount = 8\ndiameter = 0.254\nseed = 2\n")
    s = S.load_scenario(write(tmp_path, text))
    ws = workspace(s.robot)
    assert ws.plane_z == pytest.approx(0.1) and ws.reach == pytest.approx(2.4)
    q0 = require_reachable(s.robot, s.start_pose, np.random.default_rng(2)).q
    assert s.scene().clearance(q0) >= s.planner.margin_m - 1e-9
    for o in s.obstacles:
        assert o.center[2] == pytest.approx(0.1)
        assert np.hypot(o.center[0], o.center[1]) <= 2.4 + 1e-12


def test_workspace_pa10(pa10):
    ws = workspace(pa10)
    np.testing.assert_allclose(ws.shoulder, [0, 0, 0.315], atol=1e-12)
    assert ws.reach == pytest.approx(1.25) and ws.plane_z is None
    # the bound is the straight arm's tool distance, and no random configuration exceeds it
    robot = pa10
    Q = np.random.default_rng(0).uniform(-np.pi, np.pi, (300, 7))
    d = [np.linalg.norm(robot.forward(q).position - ws.shoulder) for q in Q]
    assert max(d) <= ws.reach + 1e-12


def test_probe_agrees_with_scene_clearance(pa10):
    robot = pa10
    probe = SphereProbe(robot)
    rng = np.random.default_rng(4)
    for _ in range(5):
        q = rng.uniform(-np.pi, np.pi, 7)
        c = tuple(rng.uniform(-0.6, 0.6, 3) + [0, 0, 0.6])
        probe.set_config(q)
        got = probe.clearance(c, 0.127)
        want = ft.Scene(robot, [ft.Sphere(c, 0.127)]).clearance(q)
        assert got == pytest.approx(min(want, CLEARANCE_CAP), abs=1e-6) or (got > 1 and want >= 1)


# ------------------------------------------------------------ random_scenario
def test_random_scenario_deterministic_and_paper_like():
    a, b, c = R.random_scenario(7), R.random_scenario(7), R.random_scenario(8)
    assert a.isclose(b) and a.to_toml() == b.to_toml()
    assert not a.isclose(c)
    assert a.name == "random_7" and a.robot.name == "pa10"
    assert len(a.obstacles) == 10 and all(o.radius == pytest.approx(0.127) for o in a.obstacles)
    for s in (a, c):
        assert min(s.start_pose.position[2], s.goal_pose.position[2]) >= R.RANDOM_MIN_TOOL_Z
        assert s.start_pose.position_error(s.goal_pose) >= R.RANDOM_MIN_TASK_DISTANCE
        s.check_reachable()


def test_random_scenario_planar():
    s = R.random_scenario(3, robot="planar3r")
    assert s.name == "random_planar3r_3" and s.robot.task == "xy" and len(s.obstacles) == 10


def test_random_scenario_of_a_robot_keeps_its_tool_site_task_and_limit_mode(tmp_path):
    """random_scenario(robot=Robot) loads the scenario's robot exactly as given (it used to
    write only the name and the enforced-limits flag: tool site "tool", the model's task)."""
    robot = ft.load_robot("panda", tool_site="attachment_site", task="position", joint_limits=False)
    s = R.random_scenario(3, robot=robot)
    assert s.robot.robot_spec == robot.robot_spec
    assert s.robot.tool_site == "attachment_site" and s.robot.task == "position" and not s.robot.enforced.any()
    assert _roundtrip(tmp_path, s).robot.robot_spec == robot.robot_spec
    # the model's own limits on one joint of three: the "model" mode, not "all limits enforced"
    xml = (MODELS_DIR / "planar3r.xml").read_text().replace(
        '<joint name="joint2"/>', '<joint name="joint2" limited="true" range="-2 2"/>')
    assert 'range="-2 2"' in xml
    partial = ft.load_robot(write(tmp_path, xml, "partial.xml"))
    assert partial.joint_limits_mode == "model" and partial.enforced.tolist() == [False, True, False]
    s = R.random_scenario(3, robot=partial)
    assert s.robot.robot_spec == partial.robot_spec and s.robot.enforced.tolist() == [False, True, False]
    # a robot whose tool site is not "tool": its scenario used to fail on every one of 200 draws
    iiwa = ft.load_robot(Path(__file__).parent / "data" / "iiwa14.xml", tool_site="attachment_site")
    assert R.random_scenario(3, robot=iiwa).robot.robot_spec == iiwa.robot_spec


def test_random_scenario_retries_only_draw_errors(monkeypatch):
    """A DrawError (unreachable start, obstacles that do not fit) is redrawn up to
    RANDOM_TASK_DRAWS times; any other ScenarioError repeats on every draw: raised at once."""
    from fttestbed.errors import DrawError, ScenarioError

    calls = []

    def deterministic(d, where):
        calls.append(where)
        raise ScenarioError(f"{where}: robot: broken")

    monkeypatch.setattr(R, "scenario_from_dict", deterministic)
    with pytest.raises(ScenarioError, match=r"^random_scenario\(seed=4\): robot: broken$"):
        R.random_scenario(4, robot="planar3r")
    assert len(calls) == 1

    def unlucky(d, where):
        calls.append(where)
        raise DrawError(f"{where}: obstacles do not fit")

    calls.clear()
    monkeypatch.setattr(R, "scenario_from_dict", unlucky)
    with pytest.raises(DrawError) as e:
        R.random_scenario(4, robot="planar3r")
    assert 1 < len(calls) <= R.RANDOM_TASK_DRAWS  # some draws fail the distance tests first
    assert str(e.value) == R.MSG_NO_TASK.format(seed=4, draws=R.RANDOM_TASK_DRAWS,
                                                last="random_scenario(seed=4): obstacles do not fit")


# ------------------------------------------------------------------ round trip
def _roundtrip(tmp_path: Path, s: S.Scenario, name: str = "rt.toml") -> S.Scenario:
    text = s.to_toml()
    tomllib.loads(text)  # valid TOML
    back = S.load_scenario(write(tmp_path, text, name))
    assert back.isclose(s, tol=1e-12)
    assert back.to_toml() == text or S.load_scenario(write(tmp_path, back.to_toml(), "2" + name)).isclose(s)
    return back


def test_to_toml_round_trips(tmp_path):
    s = S.load_scenario(write(tmp_path, GOOD, "paper_a.toml"))
    back = _roundtrip(tmp_path, s)
    assert back.name == "paper_a" and back.obstacles_random is None and len(back.obstacles) == 11
    assert "generated by [obstacles_random] count = 10, diameter = 0.254, seed = 3" in s.to_toml()
    assert back.planner == s.planner


def test_to_toml_round_trips_configs_quaternions_and_planar(tmp_path):
    texts = [
        'robot = "pa10"\njoint_limits = true\nfloor = true\n[start]\n'
        "configuration_deg = [10.5, 20, -30, 40, 50, -60, 70]\n"
        "[goal]\nconfiguration_deg = [1, 2, 3, 4, 5, 6, 7]\n",
        # gimbal lock (beta = 180): written as a quaternion
        _case(PA10_START, "[10.0, 150.0, -20.0]", "[30.0, 180.0, 0.0]"),
        _case(PA10_START, "euler_zxz_deg = [10.0, 150.0, -20.0]", "quaternion_wxyz = [0.3, 0.1, -0.5, 0.8]"),
        'robot = "planar3r"\n[start]\nposition = [1.2, 0.5]\n[goal]\nposition = [-1.0, 1.0]\n'
        "[obstacles_random]\ncount = 4\nseed = 9\n[planner]\nmargin_m = 0.0\nseed = 5\n",
    ]
    for k, text in enumerate(texts):
        s = S.load_scenario(write(tmp_path, text, f"in{k}.toml"))
        _roundtrip(tmp_path, s, f"rt{k}.toml")
    s = R.random_scenario(2)
    _roundtrip(tmp_path, s, "random.toml")
    assert S.scenario_from_dict(s.to_dict()).isclose(s)


def test_isclose_detects_differences(tmp_path):
    s = S.load_scenario(write(tmp_path, GOOD, "paper_a.toml"))
    d = s.to_dict()
    d["obstacles"][3]["radius"] += 1e-9
    assert not S.scenario_from_dict(d, path="paper_a.toml").isclose(s)
    d = s.to_dict()
    d["planner"]["margin_m"] = 0.03
    assert not S.scenario_from_dict(d, path="paper_a.toml").isclose(s)


# ------------------------------------------------------------- PlannerOptions
def test_planner_options_defaults_and_dict():
    o = PlannerOptions()
    assert (o.margin_m, o.manifold_gap_rad, o.path_spacing_rad, o.path_samples) == (0.01, 0.02, 0.05, 48)
    assert (o.start_candidates, o.max_pairs, o.quadratic_tries, o.cubic_tries) == (24, 40, 24, 24)
    assert (o.ik_seeds, o.seed) == (32, 0)
    assert PlannerOptions.from_dict(o.to_dict()) == o
    assert PlannerOptions.from_dict(None) == o
    assert PlannerOptions.from_dict({"margin_m": 0}).margin_m == 0.0


@pytest.mark.parametrize(
    "d, expected",
    [
        ({"margin_m": -1}, "x.toml: planner.margin_m: must be >= 0 [m], got -1"),
        ({"manifold_gap_rad": 0.0}, MSG_OPT_RANGE.format(where="x.toml", label="planner.manifold_gap_rad",
                                                         bound="> 0 [rad]", value=0.0)),
        ({"path_samples": 1}, MSG_OPT_RANGE.format(where="x.toml", label="planner.path_samples",
                                                   bound=">= 2", value=1)),
        ({"path_samples": 4.0}, MSG_OPT_NOT_INT.format(where="x.toml", label="planner.path_samples", value=4.0)),
        ({"seed": True}, MSG_OPT_NOT_INT.format(where="x.toml", label="planner.seed", value=True)),
        ({"path_spacing_rad": math.inf}, MSG_OPT_NOT_FINITE.format(
            where="x.toml", label="planner.path_spacing_rad", unit="rad", value=math.inf)),
        ({"margin_m": "1cm"}, MSG_OPT_NOT_NUMBER.format(where="x.toml", label="planner.margin_m", unit="m",
                                                        value="1cm")),
        ({"nope": 1}, MSG_OPT_UNKNOWN.format(where="x.toml", label="planner.nope",
                                             valid=", ".join(PlannerOptions.keys()))),
    ],
)
def test_planner_options_errors(d, expected):
    with pytest.raises(ft.ScenarioError) as info:
        PlannerOptions.from_dict(d, "x.toml")
    assert str(info.value) == expected


def test_planner_options_constructor_validates():
    with pytest.raises(ft.InputError, match=r"^PlannerOptions: margin_m: must be >= 0 \[m\], got -1$"):
        PlannerOptions(margin_m=-1)
    with pytest.raises(ft.InputError, match="max_pairs"):
        PlannerOptions(max_pairs=0)


def test_scipy_zxz_is_system_i():
    # the convention Pose.from_euler uses for euler_zxz_deg is intrinsic z-x'-z''
    np.testing.assert_allclose(Rotation.from_euler("ZXZ", [-63.4, 126.9, 63.4], degrees=True).as_matrix(),
                               system_i(-63.4, 126.9, 63.4), atol=1e-12)
