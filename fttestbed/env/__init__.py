"""dm_env environments of the testbed's scenarios, with locked-joint failure injection.

``fttestbed.env.load(scenario)`` returns a ``dm_env.Environment`` (built on
``dm_control.rl.control.Environment``) whose episodes are failure trials of the scenario in
the simulation model of ``ft.simulate``; :class:`PlanPolicy` is the planner's reference
policy. See :mod:`fttestbed.env.task` for observations, actions, reward and termination.
"""

from __future__ import annotations

from .environment import JOINT_POOLS, TIME_LIMIT_FACTOR, load
from .policy import PlanPolicy
from .task import (
    ACTIONS,
    CONTACT,
    GOAL_HELD,
    OBSERVATION_KEYS,
    ORIENTATION_SCALE_RAD,
    POSITION_SCALE_M,
    FailurePhysics,
    FailureTask,
)

__all__ = [
    "load",
    "JOINT_POOLS",
    "TIME_LIMIT_FACTOR",
    "PlanPolicy",
    "ACTIONS",
    "CONTACT",
    "GOAL_HELD",
    "OBSERVATION_KEYS",
    "ORIENTATION_SCALE_RAD",
    "POSITION_SCALE_M",
    "FailurePhysics",
    "FailureTask",
]
