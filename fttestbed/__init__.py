"""fttestbed: a MuJoCo testbed for failure-tolerant path planning of redundant arms."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from .errors import (  # noqa: E402
    FTError,
    InputError,
    PlanningError,
    RobotError,
    ScenarioError,
    SimulationError,
    UnreachableError,
)
from .pose import Pose  # noqa: E402
from .robot import Robot, load_robot  # noqa: E402
from .scene import CLEARANCE_CAP, Scene, Sphere  # noqa: E402
from .simulate import LockedJointFailure, Outcome, simulate  # noqa: E402
from .timing import Trajectory, time_parameterize  # noqa: E402

__version__ = "0.1.0"

__all__ = [
    "FTError",
    "InputError",
    "PlanningError",
    "RobotError",
    "ScenarioError",
    "SimulationError",
    "UnreachableError",
    "Pose",
    "Robot",
    "load_robot",
    "Scene",
    "Sphere",
    "CLEARANCE_CAP",
    "LockedJointFailure",
    "Outcome",
    "simulate",
    "Trajectory",
    "time_parameterize",
]
