"""Arm kinematics: joint angles, the robot model, task poses and errors, the Newton step, IK.

One concept per module: ``angles`` (the joint torus: wrap a value, a difference, a distance),
``pose`` (tool poses, Euler System I), ``task`` (the task kind and the one task/pose error),
``robot`` (an MJCF arm through MuJoCo: forward kinematics, Jacobian, null vector, limits,
the Lipschitz chain bound), ``batch`` (the same kinematics for B configurations at once),
``newton`` (the one damped least-squares step) and ``ik`` (solve, polish, project).
Everything above (collision, planning, sim, env) asks these modules, so that the planner
and the simulator agree on poses, errors, limits and the geometry bound. Joints are 0-based
in arrays and 1-based in user-facing text; angles [rad], lengths [m].
"""

from __future__ import annotations

from .angles import (
    TWO_PI,
    wrap_delta,
    wrap_distance,
    wrap_to_pi,
)
from .task import (
    pose_error,
    rotation_vector,
    rotation_vectors,
    task_error,
    task_errors,
    TaskKind,
    TASKS,
)
from .pose import (
    as_vector,
    EULER_CONVENTIONS,
    Pose,
)
from .robot import (
    check_joint_limits,
    JOINT_LIMIT_MODES,
    joint_shift,
    JointLimits,
    LIMIT_TOL,
    load_robot,
    MSG_JOINT_LIMITS,
    MSG_NO_SITE,
    MSG_SLIDE_TRAVEL,
    MSG_TASK,
    Robot,
    RobotInfo,
    ROBOTS,
    RobotSpec,
    TOOL_SITE,
)
from .batch import BatchKinematics
from .newton import (
    newton_step,
    newton_steps,
    PINV_RCOND,
    SINGULAR_RESIDUAL,
)
from .ik import (
    DLS_DAMPING,
    DLS_MAX_ITER,
    DLS_TOL,
    ik_solutions,
    IK_TOL,
    IKResult,
    MAX_STEP,
    MSG_FIXED,
    newton_project,
    POLISH_ITER,
    random_configuration,
    require_reachable,
    solve_ik,
    solve_ik_batch,
    SUCCESS_FLOOR,
)

__all__ = [
    "TWO_PI",
    "wrap_delta",
    "wrap_distance",
    "wrap_to_pi",
    "pose_error",
    "rotation_vector",
    "rotation_vectors",
    "task_error",
    "task_errors",
    "TaskKind",
    "TASKS",
    "as_vector",
    "EULER_CONVENTIONS",
    "Pose",
    "check_joint_limits",
    "JOINT_LIMIT_MODES",
    "joint_shift",
    "JointLimits",
    "LIMIT_TOL",
    "load_robot",
    "MSG_JOINT_LIMITS",
    "MSG_NO_SITE",
    "MSG_SLIDE_TRAVEL",
    "MSG_TASK",
    "Robot",
    "RobotInfo",
    "ROBOTS",
    "RobotSpec",
    "TOOL_SITE",
    "BatchKinematics",
    "newton_step",
    "newton_steps",
    "PINV_RCOND",
    "SINGULAR_RESIDUAL",
    "DLS_DAMPING",
    "DLS_MAX_ITER",
    "DLS_TOL",
    "ik_solutions",
    "IK_TOL",
    "IKResult",
    "MAX_STEP",
    "MSG_FIXED",
    "newton_project",
    "POLISH_ITER",
    "random_configuration",
    "require_reachable",
    "solve_ik",
    "solve_ik_batch",
    "SUCCESS_FLOOR",
]
