"""Random scenarios like the paper's Section VI examples (all randomness from one seed)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ScenarioError
from ..kinematics.ik import random_configuration
from ..kinematics.pose import Pose
from ..kinematics.robot import Robot, load_robot
from .obstacles import RANDOM_DEFAULTS
from .toml import robot_ref
from .validate import check_integer

if TYPE_CHECKING:
    from .format import Scenario

#: Smallest tool height [m] above the floor of a random start/goal (spatial arms) ...
RANDOM_MIN_TOOL_Z = 0.1
#: ... and smallest start-goal distance [m] (in the task's position coordinates).
RANDOM_MIN_TASK_DISTANCE = 0.3


def _pose_table(robot: Robot, pose: Pose) -> dict:
    """A pose table with a quaternion (never gimbal-locked)."""
    d: dict[str, Any] = {"position": [float(x) for x in pose.position]}
    if robot.task == "pose":
        d["quaternion_wxyz"] = [float(x) for x in pose.quaternion_wxyz()]
    return d


def random_scenario(seed: int, robot: str | Robot = "pa10") -> "Scenario":
    """A random task like the paper's Section VI examples.

    Start and goal are the tool poses of random configurations with the tool at least
    RANDOM_MIN_TOOL_Z above the floor (spatial arms) and at least RANDOM_MIN_TASK_DISTANCE
    apart (in the task's position coordinates); ten random spheres of diameter 0.254 m
    generated with ``seed``. All randomness from ``numpy.random.default_rng(seed)``.
    """
    from .format import scenario_from_dict  # format re-exports this function: import at call time

    seed = check_integer(seed, "seed", "random_scenario", low=0)
    rob = robot if isinstance(robot, Robot) else load_robot(robot)
    rng = np.random.default_rng(seed)
    dims = 2 if rob.task == "xy" else 3
    last: Exception | None = None
    for _ in range(200):
        qs, qg = random_configuration(rob, rng, 2)
        ps, pg = rob.forward(qs), rob.forward(qg)
        if rob.task != "xy" and min(ps.position[2], pg.position[2]) < RANDOM_MIN_TOOL_Z:
            continue
        if np.linalg.norm(ps.position[:dims] - pg.position[:dims]) < RANDOM_MIN_TASK_DISTANCE:
            continue
        name = f"random_{seed}" if rob.name == "pa10" else f"random_{rob.name}_{seed}"
        d = {
            "name": name,
            "robot": robot_ref(rob),
            "joint_limits": bool(rob.joint_limits),
            "start": _pose_table(rob, ps),
            "goal": _pose_table(rob, pg),
            "obstacles_random": {**RANDOM_DEFAULTS, "seed": seed},  # ten spheres of 0.254 m
        }
        try:
            return scenario_from_dict(d, where=f"random_scenario(seed={seed})")
        except ScenarioError as exc:  # start unreachable by IK or obstacles do not fit: redraw
            last = exc
    raise ScenarioError(f"random_scenario(seed={seed}): no valid random task in 200 draws ({last})")


__all__ = ["random_scenario", "RANDOM_MIN_TASK_DISTANCE", "RANDOM_MIN_TOOL_Z"]
