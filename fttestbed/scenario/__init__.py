"""Scenario files: the TOML format, validation, the writer, workspace and random generation."""

from __future__ import annotations

from ..collision.probe import SphereProbe  # exported here as before (its home is collision.probe)
from .format import (
    load_scenario,
    Scenario,
    scenario_from_dict,
)
from .obstacles import (
    generate_obstacles,
    RandomObstacles,
    reference_config,
)
from .random import random_scenario
from .toml import robot_ref
from .workspace import (
    Workspace,
    workspace,
)

__all__ = [
    "generate_obstacles",
    "load_scenario",
    "random_scenario",
    "RandomObstacles",
    "reference_config",
    "robot_ref",
    "Scenario",
    "scenario_from_dict",
    "SphereProbe",
    "Workspace",
    "workspace",
]
