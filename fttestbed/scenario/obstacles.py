"""Random sphere obstacles (paper Section VI: ten spheres of diameter 0.254 m).

Centres are drawn uniformly in the arm's reachable workspace -- for a spatial arm a spherical
shell around the shoulder point between :data:`RANDOM_INNER_RADIUS` and the arm's reach
(:func:`~fttestbed.scenario.workspace.workspace`), with z > radius (above the floor); for an
``xy`` arm an annulus in the plane of motion. A draw is rejected if the sphere is closer than
the planner margin to the robot at the start configuration, overlaps an earlier sphere, or is
closer than the margin to the goal tool position. All randomness comes from the Generator
passed in; a draw that places too few spheres, or a start pose IK cannot reach, raises
:class:`~fttestbed.errors.DrawError` (another draw may succeed, see :mod:`.random`).

Why a module: ``[obstacles_random]`` in files and :func:`~.random.random_scenario` place
spheres by the same rules.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any
from collections.abc import Sequence

import numpy as np

from ..collision.probe import SphereProbe
from ..collision.scene import Sphere
from ..errors import DrawError, FTError
from ..kinematics.ik import require_reachable
from ..kinematics.pose import Pose
from ..kinematics.robot import Robot
from .workspace import workspace

#: The random spheres do not fit.
MSG_RANDOM_FULL = (
    "{where}: obstacles_random: placed only {placed} of {count} spheres "
    "(diameter {diameter:g} m) in {draws} draws; lower count or diameter"
)
#: Wraps an UnreachableError, whose text starts with the pose's name ("start: position ...").
MSG_UNREACHABLE = "{where}: {error}"

#: Paper Section VI: ten spheres of diameter 0.254 m (10 in).
RANDOM_DEFAULTS: dict[str, Any] = {"count": 10, "diameter": 0.254, "seed": 0}
#: Inner radius [m] of the random-obstacle shell around the shoulder point.
RANDOM_INNER_RADIUS = 0.3
#: Random draws allowed to place all spheres.
RANDOM_MAX_DRAWS = 10000
#: Largest ``obstacles_random.count`` accepted (the paper uses 10; more than 100 spheres of any
#: useful size do not fit around an arm, so a larger count fails at once instead of searching).
RANDOM_MAX_COUNT = 100
#: ``obstacles_random.count`` above :data:`RANDOM_MAX_COUNT`.
MSG_RANDOM_COUNT = "{where}: obstacles_random.count: must be <= {max}, got {value!r}"


@dataclass(frozen=True)
class RandomObstacles:
    """The ``[obstacles_random]`` spec: ``count`` spheres of ``diameter`` [m] from ``seed``."""

    count: int = RANDOM_DEFAULTS["count"]
    """Number of spheres (>= 0)."""
    diameter: float = RANDOM_DEFAULTS["diameter"]
    """Sphere diameter [m] (> 0)."""
    seed: int = RANDOM_DEFAULTS["seed"]
    """``numpy.random.default_rng`` seed (>= 0)."""

    def to_dict(self) -> dict:
        return {"count": self.count, "diameter": self.diameter, "seed": self.seed}


def reference_config(robot: Robot, start_pose: Pose | None, start_config: np.ndarray | None,
                     rng: np.random.Generator, where: str = "scenario") -> np.ndarray:
    """The start configuration random obstacles are kept clear of.

    The pinned ``start_config``, or the first IK solution of ``start_pose`` from
    ``require_reachable(robot, start_pose, rng)`` (which draws from ``rng``).
    """
    if start_config is not None:
        return np.asarray(start_config, dtype=float)
    if start_pose is None:
        raise ValueError("reference_config: give a start pose or a start configuration")
    try:
        return require_reachable(robot, start_pose, rng, what="start").q
    except FTError as exc:
        raise DrawError(MSG_UNREACHABLE.format(where=where, error=exc)) from None


def generate_obstacles(
    robot: Robot,
    spec: RandomObstacles,
    start_q: np.ndarray,
    rng: np.random.Generator,
    margin: float,
    existing: Sequence[Sphere] = (),
    goal_position: np.ndarray | None = None,
    where: str = "scenario",
) -> tuple[Sphere, ...]:
    """``spec.count`` random spheres (see the module doc for the rules), drawn from ``rng``.

    Raises DrawError (a ScenarioError) if RANDOM_MAX_DRAWS draws do not place them all.
    """
    radius = 0.5 * spec.diameter
    ws = workspace(robot)
    probe = SphereProbe(robot)
    probe.set_config(start_q)
    r_out = ws.reach
    r_in = min(RANDOM_INNER_RADIUS, 0.5 * r_out)
    placed: list[Sphere] = []
    others = list(existing)
    draws = 0
    while len(placed) < spec.count and draws < RANDOM_MAX_DRAWS:
        draws += 1
        if ws.plane_z is None:
            u = rng.normal(size=3)
            s = rng.uniform()
            norm = np.linalg.norm(u)
            if norm < 1e-12:
                continue
            r = (s * (r_out**3 - r_in**3) + r_in**3) ** (1.0 / 3.0)
            c = ws.shoulder + r * u / norm
            if c[2] <= radius:
                continue
        else:
            phi = rng.uniform(0.0, 2.0 * np.pi)
            s = rng.uniform()
            r = math.sqrt(s * (r_out**2 - r_in**2) + r_in**2)
            c = np.array([ws.shoulder[0] + r * math.cos(phi), ws.shoulder[1] + r * math.sin(phi), ws.plane_z])
        if any(np.linalg.norm(c - np.asarray(o.center)) < radius + o.radius for o in others):
            continue
        if goal_position is not None and np.linalg.norm(c - goal_position) < radius + margin:
            continue
        if probe.clearance(c, radius) < margin:
            continue
        sphere = Sphere((float(c[0]), float(c[1]), float(c[2])), radius)
        placed.append(sphere)
        others.append(sphere)
    if len(placed) < spec.count:
        raise DrawError(MSG_RANDOM_FULL.format(where=where, placed=len(placed), count=spec.count,
                                               diameter=spec.diameter, draws=draws))
    return tuple(placed)


__all__ = ["generate_obstacles", "MSG_RANDOM_FULL", "MSG_UNREACHABLE", "RANDOM_DEFAULTS", "RANDOM_INNER_RADIUS",
           "RANDOM_MAX_DRAWS", "RandomObstacles", "reference_config"]
