"""Arm kinematics: joint angles, the robot model, task poses, the Newton step and inverse kinematics."""

from __future__ import annotations

from .angles import (
    TWO_PI,
    wrap_delta,
    wrap_to_pi,
)
from .pose import (
    as_vector,
    EULER_CONVENTIONS,
    Pose,
    rotation_error,
)
from .robot import (
    load_robot,
    MODELS_DIR,
    Robot,
    RobotInfo,
    ROBOTS,
    TASKS,
    TOOL_SITE,
)
from .newton import (
    newton_step,
)
from .ik import (
    ik_solutions,
    IK_TOL,
    IKResult,
    newton_project,
    random_configuration,
    require_reachable,
    solve_ik,
)

__all__ = [
    "TWO_PI",
    "wrap_delta",
    "wrap_to_pi",
    "as_vector",
    "EULER_CONVENTIONS",
    "Pose",
    "rotation_error",
    "load_robot",
    "MODELS_DIR",
    "Robot",
    "RobotInfo",
    "ROBOTS",
    "TASKS",
    "TOOL_SITE",
    "newton_step",
    "ik_solutions",
    "IK_TOL",
    "IKResult",
    "newton_project",
    "random_configuration",
    "require_reachable",
    "solve_ik",
]
