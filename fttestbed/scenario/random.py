"""Random scenarios like the paper's Section VI examples (all randomness from one seed).

:func:`random_scenario` draws a start configuration, a goal configuration near it (or, with
``far``, an independent one) and ten obstacle spheres that spare the robot at both, and
returns the validated :class:`~.format.Scenario` of the two tool poses. The robot is loaded
again by the scenario exactly as given (a :class:`Robot` keeps its tool site, task and
joint-limit mode). Draws are retried only when they, not the inputs, were at fault: an
unreachable start or obstacles that do not fit (:class:`~fttestbed.errors.DrawError`); any
other error is raised at once (it would repeat on every draw). The CLI's ``scenario random``
writes the result as TOML; the same seed and robot always give the same scenario.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..collision.probe import SphereProbe
from ..errors import DrawError, InputError
from ..kinematics.ik import random_configuration
from ..kinematics.pose import Pose
from ..kinematics.robot import TOOL_SITE, Robot, load_robot
from ..kinematics.task import TaskKind
from ..planning.options import PlannerOptions
from .format import Scenario, scenario_from_dict
from .obstacles import RANDOM_DEFAULTS, RandomObstacles, generate_obstacles
from .toml import robot_value
from .validate import check_integer

#: Smallest tool height [m] above the floor of a random start/goal (spatial arms) ...
RANDOM_MIN_TOOL_Z = 0.1
#: ... and smallest start-goal distance [m] (in the task's position coordinates).
RANDOM_MIN_TASK_DISTANCE = 0.3
#: Default largest joint-space step [rad] per joint from the start to the goal configuration
#: (paper-like tasks: the goal near the start; the hidden benchmark cases use the same).
RANDOM_SPREAD_RAD = 0.6
#: Draws of a start-goal pair (and its obstacles) before giving up.
RANDOM_TASK_DRAWS = 200
#: Rounds of obstacle draws allowed to spare the goal configuration too.
RANDOM_SPARE_ROUNDS = 50


MSG_NO_TASK = "random_scenario(seed={seed}): no valid random task in {draws} draws ({last})"
MSG_SPARE = ("random_scenario(seed={seed}): only {kept} of {count} spheres spare both the start and the goal "
             "configuration")


def _pose_table(robot: Robot, pose: Pose) -> dict:
    """A pose table with a quaternion (never gimbal-locked)."""
    d: dict[str, Any] = {"position": [float(x) for x in pose.position]}
    if robot.task == TaskKind.POSE:
        d["quaternion_wxyz"] = [float(x) for x in pose.quaternion_wxyz()]
    return d


#: Largest ``spread`` [rad]: a full turn.
MAX_SPREAD_RAD = 2 * np.pi


def random_scenario(seed: int, robot: str | Robot = "pa10", spread: float = RANDOM_SPREAD_RAD,
                    far: bool = False, tool_site: str | None = None) -> Scenario:
    """A random task like the paper's Section VI examples (all randomness from ``seed``).

    Default (paper-like): a random start configuration q_s with the tool at least
    RANDOM_MIN_TOOL_Z above the floor (spatial arms), a goal configuration
    q_g = q_s + U(-spread, spread) per joint [rad] (inside enforced limits), start and goal
    *poses* their tool poses (at least RANDOM_MIN_TASK_DISTANCE apart), and ten spheres of
    diameter 0.254 m that keep the planner's default margin from the robot at both q_s and
    q_g (and from the goal tool point), written as explicit ``obstacles``.

    ``far=True``: the v0.1.0 task (start and goal from two independent random configurations,
    ``[obstacles_random]`` with ``seed``); ``spread`` is then unused. ``tool_site``: the tool
    site when ``robot`` is a name or path (default ``tool``); a :class:`Robot` keeps its own.
    The scenario records the robot's tool site and its canonical joint-limit mode
    (``Robot.joint_limits_mode``), so it loads the same robot again.
    """
    seed = check_integer(seed, "seed", "random_scenario", low=0)
    if isinstance(spread, bool) or not isinstance(spread, (int, float)) or not np.isfinite(spread) or spread <= 0:
        raise InputError(f"random_scenario: spread: must be a number > 0 [rad], got {spread!r}")
    if spread > MAX_SPREAD_RAD:  # a wider step is no wider on the joint torus; 1e308 overflowed
        raise InputError(f"random_scenario: spread: must be <= {MAX_SPREAD_RAD:g} [rad] (2 pi), got {spread!r}")
    if isinstance(robot, Robot):
        if tool_site is not None and tool_site != robot.tool_site:
            raise InputError(f"random_scenario: tool_site {tool_site!r} differs from the robot's "
                             f"{robot.tool_site!r}; pass one of them")
        rob = robot
    else:
        rob = load_robot(robot, tool_site=TOOL_SITE if tool_site is None else tool_site)
    rng = np.random.default_rng(seed)
    dims = 2 if rob.task == TaskKind.XY else 3
    margin = PlannerOptions().margin_m
    last: Exception | None = None
    for _ in range(RANDOM_TASK_DRAWS):
        if far:
            qs, qg = random_configuration(rob, rng, 2)
        else:
            qs = random_configuration(rob, rng, 1)[0]
            qg = qs + rng.uniform(-spread, spread, rob.dof)
            if not rob.within_limits(qg, tol=0.0):
                continue
        ps, pg = rob.forward(qs), rob.forward(qg)
        if rob.task != TaskKind.XY and min(ps.position[2], pg.position[2]) < RANDOM_MIN_TOOL_Z:
            continue
        if np.linalg.norm(ps.position[:dims] - pg.position[:dims]) < RANDOM_MIN_TASK_DISTANCE:
            continue
        name = f"random_{seed}" if rob.name == "pa10" else f"random_{rob.name}_{seed}"
        d: dict[str, Any] = {
            "name": name,
            "robot": robot_value(rob),
            "joint_limits": rob.joint_limits_mode,
            "start": _pose_table(rob, ps),
            "goal": _pose_table(rob, pg),
        }
        try:
            if far:
                d["obstacles_random"] = {**RANDOM_DEFAULTS, "seed": seed}  # ten spheres of 0.254 m
            else:
                d["obstacles"] = [o.to_dict() for o in _spheres_sparing(rob, qs, qg, pg, rng, margin, seed)]
            return scenario_from_dict(d, where=f"random_scenario(seed={seed})")
        except DrawError as exc:  # start unreachable by IK or obstacles do not fit: redraw
            last = exc
    raise DrawError(MSG_NO_TASK.format(seed=seed, draws=RANDOM_TASK_DRAWS, last=last))


def _spheres_sparing(robot: Robot, qs: np.ndarray, qg: np.ndarray, pg: Pose, rng: np.random.Generator,
                     margin: float, seed: int) -> list:
    """RANDOM_DEFAULTS spheres (``generate_obstacles``: clear of the robot at ``qs`` and of the
    goal tool point) that also keep ``margin`` [m] from the robot at ``qg``."""
    spec = RandomObstacles(**{**RANDOM_DEFAULTS, "seed": seed})
    probe = SphereProbe(robot)
    probe.set_config(qg)
    kept: list = []
    for _ in range(RANDOM_SPARE_ROUNDS):
        todo = spec.count - len(kept)
        if todo == 0:
            return kept
        new = generate_obstacles(robot, RandomObstacles(todo, spec.diameter, seed), qs, rng, margin,
                                 existing=kept, goal_position=pg.position, where="random_scenario")
        kept += [o for o in new if probe.clearance(o.center, o.radius) >= margin]
    if len(kept) < spec.count:
        raise DrawError(MSG_SPARE.format(seed=seed, kept=len(kept), count=spec.count))
    return kept


__all__ = ["random_scenario", "RANDOM_MIN_TASK_DISTANCE", "RANDOM_MIN_TOOL_Z", "RANDOM_SPREAD_RAD", "RANDOM_TASK_DRAWS",
           "MSG_NO_TASK", "MSG_SPARE"]
