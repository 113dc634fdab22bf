"""Scenario files: the TOML format, validation, workspace and random generation."""

from __future__ import annotations

from .format import (
    generate_obstacles,
    load_scenario,
    random_scenario,
    RandomObstacles,
    reference_config,
    robot_ref,
    Scenario,
    scenario_from_dict,
    SphereProbe,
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
