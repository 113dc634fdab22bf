"""API-level errors: every bad input raises an FTError subclass with a one-line message naming it."""

from __future__ import annotations

import numpy as np
import pytest

import fttestbed as ft
from fttestbed.kinematics.ik import require_reachable
from fttestbed.kinematics.robot import ROBOTS, TOOL_SITE

ARM_WITHOUT_TOOL = """<mujoco model="notool">
  <worldbody>
    <body name="link1">
      <joint name="joint1" type="hinge" axis="0 0 1"/>
      <geom type="capsule" fromto="0 0 0 1 0 0" size="0.05"/>
      <body name="link2" pos="1 0 0">
        <joint name="joint2" type="hinge" axis="0 0 1"/>
        <geom type="capsule" fromto="0 0 0 1 0 0" size="0.05"/>
        <site name="{site}" pos="1 0 0"/>
      </body>
    </body>
  </worldbody>
  {custom}
</mujoco>
"""


def test_error_classes_share_one_base():
    for cls in (ft.RobotError, ft.InputError, ft.UnreachableError, ft.PlanningError,
                ft.ScenarioError, ft.SimulationError):
        assert issubclass(cls, ft.FTError)


def test_unknown_robot_lists_valid_names():
    with pytest.raises(ft.RobotError) as err:
        ft.load_robot("nosuchbot")
    msg = str(err.value)
    assert "'nosuchbot'" in msg and f"valid: {', '.join(ROBOTS)}" in msg
    assert "pa10" in msg and "planar3r" in msg


def test_mjcf_without_tool_site(tmp_path):
    """An arm MJCF loads by path only if it names its task point ``tool``."""
    path = tmp_path / "notool.xml"
    path.write_text(ARM_WITHOUT_TOOL.format(site="tip", custom=""))
    with pytest.raises(ft.RobotError) as err:
        ft.load_robot(path)
    assert f"no site named {TOOL_SITE!r}" in str(err.value)
    # with a tool site it gets further: a planar 2-link arm is not redundant for an "xy" task
    path.write_text(ARM_WITHOUT_TOOL.format(
        site="tool", custom='<custom><text name="fttestbed.task" data="xy"/></custom>'))
    with pytest.raises(ft.RobotError, match="not redundant"):
        ft.load_robot(path)


def test_unparsable_mjcf(tmp_path):
    path = tmp_path / "broken.xml"
    path.write_text("<mujoco><worldbody><body></mujoco>")
    with pytest.raises(ft.RobotError, match="cannot parse MJCF"):
        ft.load_robot(path)


@pytest.mark.parametrize("bad,phrase", [(np.zeros(6), "q: expected shape (7,)"),
                                        (np.zeros((1, 7)), "q: expected shape (7,)"),
                                        ([0, 0, np.nan, 0, 0, 0, 0], "q: must be finite")])
def test_bad_configurations(pa10, bad, phrase):
    """forward / jacobian / null_vector / in_collision / clearance all validate q the same way."""
    scene = ft.Scene(pa10, [ft.Sphere((0.5, 0, 0.5), 0.127)])
    for call in (pa10.forward, pa10.jacobian, pa10.null_vector, scene.in_collision, scene.clearance):
        with pytest.raises(ft.InputError) as err:
            call(bad)
        assert str(err.value).startswith(phrase), (call, str(err.value))


def test_bad_batches(pa10):
    scene = ft.Scene(pa10)
    with pytest.raises(ft.InputError, match=r"Q: expected shape \(N, 7\)"):
        scene.in_collision_many(np.zeros(7))
    with pytest.raises(ft.InputError, match="Q: must be finite"):
        scene.clearance_many(np.full((3, 7), np.inf))


def test_bad_scene_inputs(pa10):
    with pytest.raises(ft.InputError, match="sphere.radius"):
        ft.Sphere((0, 0, 0), -1.0)
    with pytest.raises(ft.InputError, match="sphere.center"):
        ft.Sphere((0, 0), 0.1)
    with pytest.raises(ft.InputError, match="margin"):
        ft.Scene(pa10, margin=-0.01)
    with pytest.raises(ft.InputError, match=r"obstacles\[0\]"):
        ft.Scene(pa10, [(0, 0, 0)])


def test_unreachable_pose(pa10):
    """A pose 3 m away (the PA-10 reaches ~1.45 m) raises UnreachableError naming the field."""
    target = ft.Pose([3.0, 0.0, 0.5])
    with pytest.raises(ft.UnreachableError) as err:
        require_reachable(pa10, target, np.random.default_rng(0), what="x_g")
    msg = str(err.value)
    assert msg.startswith("x_g: position [3.0, 0.0, 0.5] [m] is unreachable by robot 'pa10'"), msg
    # and a reachable one is solved to the IK tolerance
    goal = pa10.forward(pa10.home)
    sol = require_reachable(pa10, goal, np.random.default_rng(0))
    assert sol.success and max(pa10.pose_errors(sol.q, goal)) < 1e-9


def test_first_line_of_any_message():
    """The one way to quote an exception in a one-line message: its first line, or its type
    name when it has none (``str(exc).splitlines()[0]`` raised IndexError there)."""
    from fttestbed.errors import first_line

    assert first_line(ValueError("bad value\nsecond line")) == "bad value"
    assert first_line(ValueError("  padded  \n")) == "padded"
    assert first_line(ValueError("")) == "ValueError"
    assert first_line(OSError()) == "OSError"
    assert first_line(KeyError("k")) == "'k'"


def test_an_empty_error_message_is_still_a_one_line_input_error(tmp_path, monkeypatch):
    """A call site quoting an exception with an empty message (np.load raising ValueError())
    gives an InputError naming the file and the exception type, not an IndexError."""
    from fttestbed.viz import plot

    p = tmp_path / "t.npz"
    p.write_bytes(b"not a zip")

    def empty(*_a, **_k):
        raise ValueError()

    monkeypatch.setattr(plot.np, "load", empty)
    with pytest.raises(ft.InputError, match=r"^trajectory: '.*t\.npz' is not a \.npz file \(ValueError\)$"):
        plot.load_trajectory(p)
