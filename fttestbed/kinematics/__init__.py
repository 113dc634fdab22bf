"""Arm kinematics: the robot model, task poses and inverse kinematics."""

from __future__ import annotations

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
from .ik import (
    ik_solutions,
    IK_TOL,
    IKResult,
    newton_project,
    random_configuration,
    require_reachable,
    solve_ik,
    wrap_to_pi,
)

__all__ = [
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
    "ik_solutions",
    "IK_TOL",
    "IKResult",
    "newton_project",
    "random_configuration",
    "require_reachable",
    "solve_ik",
    "wrap_to_pi",
]
