"""dm_env environments of the testbed's scenarios, with failure injection.

``fttestbed.env.load(scenario)`` returns a ``dm_env.Environment`` (built on
``dm_control.rl.control.Environment``) whose episodes are failure trials of the scenario in
the simulation model of ``ft.simulate``, so a learned or hand-written recovery policy can be
judged by the same physics as the planner's; :class:`PlanPolicy` is the planner's reference
policy (with ``control_timestep`` equal to the physics step it reproduces ``ft.simulate``).
Failures are injected through the Failure seam of :mod:`fttestbed.sim.failure`, exactly as in
``ft.simulate``. :mod:`.environment` builds the environment, :mod:`.task` holds the episode
(observations, actions, reward, termination), :mod:`.policy` the reference policy.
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
