"""Shared test fixtures: the bundled robots (loaded once per session) and the scenario TOML texts.

The texts are module constants (``from conftest import PA10_START, SCENARIO_TOML``) because
``pytest.mark.parametrize`` cases are built from them at collection time; the fixtures of the same
names serve tests that take them as arguments.
"""

from __future__ import annotations

import pytest

import fttestbed as ft

#: A PA-10 start pose and goal pose, nothing else (the base of the scenario error cases).
PA10_START = """\
robot = "pa10"
[start]
position = [0.4, -0.5, 0.6]
euler_zxz_deg = [-63.4, 126.9, 63.4]
[goal]
position = [0.5, 0.4, 0.3]
euler_zxz_deg = [10.0, 150.0, -20.0]
"""

#: A complete valid scenario: PA10_START + one explicit sphere + 10 random obstacles (seed 3) +
#: planner options.
SCENARIO_TOML = PA10_START + """\
[[obstacles]]
center = [0.5, 0.0, 0.5]
radius = 0.127
[obstacles_random]
count = 10
diameter = 0.254
seed = 3
[planner]
margin_m = 0.02
path_samples = 30
"""

#: The hint every unknown-robot message ends with.
ROBOT_HINT = "valid: pa10, panda, planar3r or a path to an MJCF .xml file"


@pytest.fixture(scope="session")
def pa10() -> ft.Robot:
    """The bundled 7-DOF PA-10."""
    return ft.load_robot("pa10")


@pytest.fixture(scope="session")
def planar3r() -> ft.Robot:
    """The bundled planar 3R arm (task: xy position)."""
    return ft.load_robot("planar3r")


@pytest.fixture(scope="session")
def scenario_toml() -> str:
    """The text of :data:`SCENARIO_TOML`."""
    return SCENARIO_TOML
