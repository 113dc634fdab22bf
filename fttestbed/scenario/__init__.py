"""Scenario files: the TOML format, validation, the writer, workspace and random generation.

* :mod:`.format`: :func:`load_scenario` / :func:`scenario_from_dict` and the frozen
  :class:`Scenario` record (robot, start, goal, obstacles, planner options);
* :mod:`.validate`: the value checks every table shares, with their message templates;
* :mod:`.toml`: the writer (``Scenario.to_toml``) and the robot value it writes;
* :mod:`.workspace`: the reachable workspace (where random spheres may go);
* :mod:`.obstacles`: random sphere obstacles (``[obstacles_random]``);
* :mod:`.random`: :func:`random_scenario`, paper-like random tasks.

The reference of the file format is docs/scenario_format.md. Why a layer of its own: a
scenario holds a robot, collision obstacles and :class:`~fttestbed.planning.options.PlannerOptions`
(so it sits above kinematics, collision and planning's options), and is read by the planner,
simulator, campaigns and CLI above it. All randomness comes from explicit seeds.
"""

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
