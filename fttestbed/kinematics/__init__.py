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
    check_joint_limits,
    JOINT_LIMIT_MODES,
    joint_shift,
    JointLimits,
    load_robot,
    MODELS_DIR,
    MSG_JOINT_LIMITS,
    MSG_NO_SITE,
    MSG_SLIDE_TRAVEL,
    MSG_TASK,
    Robot,
    RobotInfo,
    ROBOTS,
    RobotSpec,
    TASKS,
    TOOL_SITE,
)
from .newton import (
    newton_step,
    PINV_RCOND,
    SINGULAR_RESIDUAL,
)
from .ik import (
    ik_solutions,
    IK_TOL,
    IKResult,
    MSG_FIXED,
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
    "check_joint_limits",
    "JOINT_LIMIT_MODES",
    "joint_shift",
    "JointLimits",
    "load_robot",
    "MODELS_DIR",
    "MSG_JOINT_LIMITS",
    "MSG_NO_SITE",
    "MSG_SLIDE_TRAVEL",
    "MSG_TASK",
    "Robot",
    "RobotInfo",
    "ROBOTS",
    "RobotSpec",
    "TASKS",
    "TOOL_SITE",
    "newton_step",
    "PINV_RCOND",
    "SINGULAR_RESIDUAL",
    "ik_solutions",
    "IK_TOL",
    "IKResult",
    "MSG_FIXED",
    "newton_project",
    "random_configuration",
    "require_reachable",
    "solve_ik",
]
