"""Scenario files: a robot, a start, a goal, sphere obstacles and planner options, in TOML.

Format
------
::

    name = "paper_a"                  # optional; defaults to the file stem
    robot = "pa10"                    # bundled name (pa10, planar3r) or path to an MJCF .xml
                                      # (a relative path resolves against the scenario's folder)
    joint_limits = false              # optional (false); enforce the model's joint limits
    self_collision = false            # optional (false); count robot self-contacts
    floor = false                     # optional (false); count contacts with the floor

    [start]                           # a pose: position [m] + ONE orientation, either
    position = [0.4, -0.5, 0.6]       #   euler_zxz_deg = [a, b, c]   (paper's System I: intrinsic
    euler_zxz_deg = [-63.4, 126.9, 63.4]  #                          z, x', z'' rotations [deg])
                                      #   quaternion_wxyz = [w, x, y, z]
                                      # or configuration_deg = [q1, ..., qn] [deg] to pin the
                                      # start configuration theta_s (no position/orientation then)
    [goal]                            # a pose as for [start]; configuration_deg is accepted too
    position = [0.5, 0.4, 0.3]        # (the goal pose is then its forward kinematics)
    euler_zxz_deg = [0.0, 180.0, 0.0]

    [[obstacles]]                     # optional, repeatable: explicit spheres
    center = [0.5, 0.0, 0.5]          # [m]
    radius = 0.127                    # [m], > 0

    [obstacles_random]                # optional: random spheres (added after the explicit ones)
    count = 10                        # optional (10): number of spheres, >= 0
    diameter = 0.254                  # optional (0.254): sphere diameter [m], > 0
    seed = 3                          # optional (0): numpy.random.default_rng seed, >= 0

    [planner]                         # optional: fttestbed.options.PlannerOptions fields
    margin_m = 0.01                   # e.g. the safety margin [m]; see PlannerOptions

Position-only robots (task ``position``, or ``xy`` like ``planar3r`` whose task is the tool's
(x, y)) take ``position`` only; an orientation key is an error. For ``xy`` a 2-element
position is padded with z = the tool's z at the model's ``home`` keyframe.

Random obstacles (paper Section VI: ten spheres of diameter 0.254 m): centres are drawn
uniformly in the arm's reachable workspace -- for a spatial arm a spherical shell around
the shoulder point (the last joint anchor that no joint moves) between
``RANDOM_INNER_RADIUS`` (0.3 m) and the arm's reach (``workspace``), with z > radius (above
the floor); for an ``xy`` arm an annulus in the plane of motion. A draw is rejected if the
sphere is closer than the planner margin to the robot at the start configuration (the
pinned one, or for a start pose the first solution of
``fttestbed.ik.require_reachable(robot, start_pose, rng)``), overlaps an earlier sphere
(explicit or generated), or is closer than the margin to the goal tool position. All
randomness comes from ``numpy.random.default_rng(seed)``: the same seed gives the same
obstacles. ``Scenario.to_toml`` writes generated obstacles as explicit ``[[obstacles]]``
(the random spec becomes a comment), so a written file reloads to the same scenario.

Every validation error is a one-line :class:`~fttestbed.errors.ScenarioError` naming the
file, the key and the value (templates: the ``MSG_*`` constants of this module).
"""

from __future__ import annotations

import json
import math
import numbers
import tomllib
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import mujoco
import numpy as np

from ..errors import FTError, RobotError, ScenarioError
from ..kinematics.ik import random_configuration, require_reachable
from ..planning.options import PlannerOptions
from ..kinematics.pose import Pose
from ..kinematics.robot import MODELS_DIR, ROBOTS, Robot, load_robot
from ..collision.scene import Scene, Sphere

# ----------------------------------------------------------------- message templates
#: The file cannot be read (missing, a directory, not UTF-8).
MSG_READ = "{where}: cannot read scenario file: {error}"
#: tomllib's message, which ends in "(at line L, column C)".
MSG_TOML = "{where}: TOML syntax error: {error}"
MSG_NOT_TABLE = "{where}: {key}: expected a table, got {value!r}"
MSG_NOT_TABLE_LIST = "{where}: {key}: expected an array of tables ([[{key}]]), got {value!r}"
MSG_MISSING = "{where}: {key}: missing; {hint}"
MSG_UNKNOWN_KEY = "{where}: {key}: unknown key; valid: {valid}"
MSG_NOT_BOOL = "{where}: {key}: expected true or false, got {value!r}"
MSG_NOT_STRING = "{where}: {key}: expected a non-empty string, got {value!r}"
MSG_NOT_LIST = "{where}: {key}: expected a list of {n} numbers, got {value!r}"
MSG_LENGTH = "{where}: {key}: expected {n} numbers, got {got}: {value!r}"
MSG_NOT_NUMBER = "{where}: {key}: expected a number, got {value!r}"
MSG_NOT_FINITE = "{where}: {key}: must be finite, got {value!r}"
MSG_NOT_POSITIVE = "{where}: {key}: must be > 0 [{unit}], got {value!r}"
MSG_NOT_INT = "{where}: {key}: expected an integer >= {low}, got {value!r}"
#: Wraps a RobotError, whose text starts with "robot": "robot: unknown 'x'; valid: ...".
MSG_ROBOT = "{where}: {error}"
MSG_START_EXCLUSIVE = (
    "{where}: {key}: give either configuration_deg or position + orientation, not both; got keys {keys}"
)
MSG_ORIENTATION_BOTH = "{where}: {key}: give one orientation, euler_zxz_deg or quaternion_wxyz, not both"
MSG_ORIENTATION_FORBIDDEN = (
    "{where}: {key}: robot {robot!r} has a position-only task {task!r}; remove the orientation, got {value!r}"
)
MSG_ZERO_QUATERNION = "{where}: {key}: zero quaternion, got {value!r}"
MSG_JOINT_LIMIT = (
    "{where}: {key}: joint {joint} = {deg:.6g} deg is outside its limits [{lo:.6g}, {hi:.6g}] deg"
)
#: A pinned start configuration closer than the margin to an obstacle (0-based index).
MSG_START_TOUCHES = (
    "{where}: start.configuration_deg: robot touches obstacle {index} "
    "(clearance {clearance:.3f} m, margin {margin:g} m)"
)
MSG_START_COLLIDES = "{where}: start.configuration_deg: robot is in collision ({what})"
#: Wraps an UnreachableError, whose text starts with the pose's name ("start: position ...").
MSG_UNREACHABLE = "{where}: {error}"
MSG_RANDOM_FULL = (
    "{where}: obstacles_random: placed only {placed} of {count} spheres "
    "(diameter {diameter:g} m) in {draws} draws; lower count or diameter"
)

# ----------------------------------------------------------------------- constants
TOP_KEYS = ("name", "robot", "joint_limits", "self_collision", "floor", "start", "goal",
            "obstacles", "obstacles_random", "planner")
POSE_KEYS = ("position", "euler_zxz_deg", "quaternion_wxyz", "configuration_deg")
ORIENTATION_KEYS = ("euler_zxz_deg", "quaternion_wxyz")
OBSTACLE_KEYS = ("center", "radius")
RANDOM_KEYS = ("count", "diameter", "seed")
#: Paper Section VI: ten spheres of diameter 0.254 m (10 in).
RANDOM_DEFAULTS = {"count": 10, "diameter": 0.254, "seed": 0}
#: Inner radius [m] of the random-obstacle shell around the shoulder point.
RANDOM_INNER_RADIUS = 0.3
#: Random draws allowed to place all spheres.
RANDOM_MAX_DRAWS = 10000
#: random_scenario: smallest tool height [m] above the floor, smallest start-goal distance [m].
RANDOM_MIN_TOOL_Z = 0.1
RANDOM_MIN_TASK_DISTANCE = 0.3
#: Below this |sin(beta)| of System I the Euler angles are degenerate; quaternions are written.
GIMBAL_EPS = 1e-6
_DISTMAX = 10.0


def _robot_hint() -> str:
    return f"valid: {', '.join(ROBOTS)} or a path to an MJCF .xml file"


def _pose_hint(task: str) -> str:
    if task == "pose":
        return "give position + euler_zxz_deg (or quaternion_wxyz), or configuration_deg"
    return "give position, or configuration_deg"


# ------------------------------------------------------------------ data classes
@dataclass(frozen=True)
class RandomObstacles:
    """The ``[obstacles_random]`` spec: ``count`` spheres of ``diameter`` [m] from ``seed``."""

    count: int = 10
    diameter: float = 0.254
    seed: int = 0

    def to_dict(self) -> dict:
        return {"count": self.count, "diameter": self.diameter, "seed": self.seed}


@dataclass(frozen=True)
class Workspace:
    """Where an arm can reach: a ball (or, for ``xy`` arms, a disc) around the shoulder."""

    shoulder: np.ndarray
    """(3,) shoulder point [m]: the last joint anchor (in chain order) that no joint moves."""
    reach: float
    """Upper bound [m] on the distance from the shoulder to the tool (link-length bound)."""
    plane_z: float | None
    """For ``xy`` arms the height [m] of the plane of motion (tool z at home), else None."""


@dataclass(frozen=True, eq=False)
class Scenario:
    """A validated planning task. Build with ``load_scenario`` or ``scenario_from_dict``."""

    name: str
    path: str | None
    """The scenario file it was loaded from, or None."""
    robot: Robot
    start_pose: Pose | None
    """Start tool pose, or None when the start configuration is pinned."""
    start_config: np.ndarray | None
    """(dof,) pinned start configuration theta_s [rad], or None when the start is a pose."""
    goal_pose: Pose
    """Goal tool pose (the FK of ``goal_config`` when the goal was given as a configuration)."""
    goal_config: np.ndarray | None
    """(dof,) goal configuration [rad] when the goal was given as configuration_deg, else None."""
    obstacles: tuple[Sphere, ...]
    """Explicit spheres first, then the generated ones."""
    planner: PlannerOptions
    self_collision: bool = False
    floor: bool = False
    obstacles_random: RandomObstacles | None = None
    """The raw random-obstacle spec (its spheres are the last ``count`` of ``obstacles``)."""

    @property
    def dof(self) -> int:
        return self.robot.dof

    @property
    def n_generated(self) -> int:
        """How many of ``obstacles`` (the last ones) were generated by ``obstacles_random``."""
        return 0 if self.obstacles_random is None else self.obstacles_random.count

    def start_tool_pose(self) -> Pose:
        """The start tool pose: ``start_pose``, or the FK of the pinned ``start_config``."""
        return self.start_pose if self.start_pose is not None else self.robot.forward(self.start_config)

    def scene(self, margin: float | None = None) -> Scene:
        """The robot among the obstacles; ``margin`` [m] defaults to ``planner.margin_m``."""
        m = self.planner.margin_m if margin is None else margin
        return Scene(self.robot, self.obstacles, margin=m, self_collision=self.self_collision, floor=self.floor)

    def check_reachable(self, n_seeds: int = 24) -> None:
        """Raise ScenarioError if IK finds no solution of the start or goal pose.

        Deterministic: the IK seeds come from ``default_rng(planner.seed)``.
        """
        rng = np.random.default_rng(self.planner.seed)
        where = self.path or self.name
        for what, pose in (("start", self.start_pose), ("goal", self.goal_pose)):
            if pose is None:
                continue
            try:
                require_reachable(self.robot, pose, rng, what=what, n_seeds=n_seeds)
            except FTError as exc:
                raise ScenarioError(MSG_UNREACHABLE.format(where=where, error=exc)) from None

    # ----------------------------------------------------------- serialisation
    def robot_ref(self) -> str:
        """The ``robot`` value to write: the bundled name, or the MJCF's absolute path."""
        return robot_ref(self.robot)

    def _pose_dict(self, pose: Pose | None, config: np.ndarray | None) -> dict:
        if config is not None:
            return {"configuration_deg": [float(x) for x in np.degrees(config)]}
        d: dict[str, Any] = {"position": [float(x) for x in pose.position]}
        if self.robot.task == "pose":
            euler = _euler(pose)
            if abs(math.sin(math.radians(euler[1]))) > GIMBAL_EPS:
                d["euler_zxz_deg"] = [float(x) for x in euler]
            else:
                d["quaternion_wxyz"] = [float(x) for x in pose.quaternion_wxyz()]
        return d

    def to_dict(self) -> dict:
        """The scenario in the file format (all obstacles explicit), as plain Python data.

        ``scenario_from_dict(s.to_dict())`` rebuilds an equal scenario.
        """
        return {
            "name": self.name,
            "robot": self.robot_ref(),
            "joint_limits": bool(self.robot.joint_limits),
            "self_collision": bool(self.self_collision),
            "floor": bool(self.floor),
            "start": self._pose_dict(self.start_pose, self.start_config),
            "goal": self._pose_dict(self.goal_pose, self.goal_config),
            "obstacles": [s.to_dict() for s in self.obstacles],
            "planner": self.planner.to_dict(),
        }

    def to_toml(self) -> str:
        """TOML text of ``to_dict``; ``load_scenario`` of it gives an equal scenario.

        Generated obstacles are written explicitly; the random spec that made them is kept
        as a comment (reloading does not generate them again).
        """
        d = self.to_dict()
        out = [f"# fttestbed scenario {self.name!r}", ""]
        for key in ("name", "robot", "joint_limits", "self_collision", "floor"):
            out.append(f"{key} = {_toml_value(d[key])}")
        for table in ("start", "goal"):
            out += ["", f"[{table}]"] + [f"{k} = {_toml_value(v)}" for k, v in d[table].items()]
        n_explicit = len(self.obstacles) - self.n_generated
        for k, ob in enumerate(d["obstacles"]):
            out.append("")
            if k == n_explicit and self.obstacles_random is not None:
                r = self.obstacles_random
                out.append(
                    f"# obstacles {k}..{len(self.obstacles) - 1} generated by "
                    f"[obstacles_random] count = {r.count}, diameter = {r.diameter!r}, seed = {r.seed}"
                )
            out += [f"[[obstacles]]  # {k}", f"center = {_toml_value(ob['center'])}",
                    f"radius = {_toml_value(ob['radius'])}"]
        out += ["", "[planner]"] + [f"{k} = {_toml_value(v)}" for k, v in d["planner"].items()]
        return "\n".join(out) + "\n"

    def isclose(self, other: "Scenario", tol: float = 1e-12) -> bool:
        """True if ``other`` describes the same task: name, robot, flags, start, goal,
        obstacles and planner options equal (numbers within ``tol``). ``path`` and the
        random-obstacle provenance are not compared."""
        if not isinstance(other, Scenario):
            return False
        if (self.name, self.robot_ref(), self.robot.joint_limits, self.self_collision, self.floor,
                self.planner) != (other.name, other.robot_ref(), other.robot.joint_limits,
                                  other.self_collision, other.floor, other.planner):
            return False
        for a, b in ((self.start_config, other.start_config), (self.goal_config, other.goal_config)):
            if (a is None) != (b is None) or (a is not None and np.abs(a - b).max() > tol):
                return False
        for a, b in ((self.start_pose, other.start_pose), (self.goal_pose, other.goal_pose)):
            if (a is None) != (b is None):
                return False
            if a is not None and (np.abs(a.position - b.position).max() > tol
                                  or np.abs(a.rotation - b.rotation).max() > tol):
                return False
        if len(self.obstacles) != len(other.obstacles):
            return False
        for a, b in zip(self.obstacles, other.obstacles):
            if np.abs(np.subtract(a.center, b.center)).max() > tol or abs(a.radius - b.radius) > tol:
                return False
        return True

    def summary(self) -> str:
        """A few lines for humans: robot, start, goal, obstacles, margin."""
        r = self.robot
        lines = [f"name: {self.name}",
                 f"robot: {self.robot_ref()} ({r.dof} joints, task {r.task}, joint limits "
                 f"{'enforced' if r.joint_limits else 'off'}, self-collision "
                 f"{'on' if self.self_collision else 'off'}, floor {'on' if self.floor else 'off'})"]
        for what, pose, config in (("start", self.start_pose, self.start_config),
                                   ("goal", self.goal_pose, self.goal_config)):
            if config is not None:
                tool = r.forward(config)
                lines.append(f"{what}: configuration_deg {_fmt(np.degrees(config))} "
                             f"(tool at {_fmt(tool.position, 4)} m)")
            else:
                text = f"{what}: position {_fmt(pose.position, 4)} m"
                if r.task == "pose":
                    text += f", euler_zxz_deg {_fmt(_euler(pose))}"
                lines.append(text)
        n_gen = self.n_generated
        text = f"obstacles: {len(self.obstacles)} ({len(self.obstacles) - n_gen} explicit"
        if self.obstacles_random is not None:
            o = self.obstacles_random
            text += f", {n_gen} random: diameter {o.diameter:g} m, seed {o.seed}"
        lines.append(text + ")")
        lines.append(f"planner: margin {self.planner.margin_m:g} m, seed {self.planner.seed}")
        return "\n".join(lines)


def robot_ref(robot: Robot) -> str:
    """A scenario's ``robot`` value for ``robot``: its bundled name, or its MJCF's absolute path."""
    name = robot.name
    if name in ROBOTS and Path(robot.path).resolve() == (MODELS_DIR / ROBOTS[name]).resolve():
        return name
    return str(Path(robot.path).resolve())


def _euler(pose: Pose) -> np.ndarray:
    """System I (intrinsic ZXZ) angles [deg], without scipy's gimbal-lock warning."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return pose.euler("ZXZ")


def _fmt(a: np.ndarray, digits: int = 2) -> str:
    return "[" + ", ".join(f"{x:.{digits}f}" for x in np.asarray(a, dtype=float)) + "]"


def _toml_value(v: Any) -> str:
    """A TOML value for the data ``to_dict`` produces (bool, int, float, str, flat lists)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, numbers.Integral):
        return str(int(v))
    if isinstance(v, numbers.Real):
        x = float(v)
        if math.isnan(x):
            return "nan"
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return repr(x)  # shortest round-tripping form, valid TOML (e.g. 0.1, 1e-05, -0.0)
    if isinstance(v, str):
        return json.dumps(v)  # JSON escapes are valid TOML basic-string escapes
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


# ---------------------------------------------------------------- value checks
def _fail(template: str, **kw: Any) -> ScenarioError:
    return ScenarioError(template.format(**kw))


def _table(value: Any, key: str, where: str, valid: Sequence[str]) -> Mapping:
    if not isinstance(value, Mapping):
        raise _fail(MSG_NOT_TABLE, where=where, key=key, value=value)
    for k in value:
        if k not in valid:
            label = k if key == "scenario" else f"{key}.{k}"
            raise _fail(MSG_UNKNOWN_KEY, where=where, key=label, valid=", ".join(valid))
    return value


def _is_number(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))


def _numbers(value: Any, n: int | tuple[int, ...], key: str, where: str) -> np.ndarray:
    """A finite float vector of one of the allowed lengths ``n``."""
    allowed = (n,) if isinstance(n, int) else tuple(n)
    desc = " or ".join(str(a) for a in allowed)
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, (list, tuple)):
        raise _fail(MSG_NOT_LIST, where=where, key=key, n=desc, value=value)
    if len(value) not in allowed:
        raise _fail(MSG_LENGTH, where=where, key=key, n=desc, got=len(value), value=list(value))
    for i, v in enumerate(value):
        if not _is_number(v):
            raise _fail(MSG_NOT_NUMBER, where=where, key=f"{key}[{i}]", value=v)
        if not math.isfinite(v):
            raise _fail(MSG_NOT_FINITE, where=where, key=f"{key}[{i}]", value=v)
    return np.array(value, dtype=float)


def _positive(value: Any, key: str, where: str, unit: str = "m") -> float:
    if not _is_number(value):
        raise _fail(MSG_NOT_NUMBER, where=where, key=key, value=value)
    if not math.isfinite(value):
        raise _fail(MSG_NOT_FINITE, where=where, key=key, value=value)
    if value <= 0:
        raise _fail(MSG_NOT_POSITIVE, where=where, key=key, unit=unit, value=value)
    return float(value)


def _integer(value: Any, key: str, where: str, low: int = 0) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral) or value < low:
        raise _fail(MSG_NOT_INT, where=where, key=key, low=low, value=value)
    return int(value)


def _bool(d: Mapping, key: str, where: str) -> bool:
    v = d.get(key, False)
    if not isinstance(v, (bool, np.bool_)):
        raise _fail(MSG_NOT_BOOL, where=where, key=key, value=v)
    return bool(v)


# ------------------------------------------------------------------ workspace
def workspace(robot: Robot) -> Workspace:
    """Shoulder point and reach bound of an arm (see ``Workspace``).

    The shoulder is the last joint anchor, in chain order, that stays fixed over a set of
    (deterministic) random configurations. The reach is the triangle-inequality bound along
    the kinematic chain from that anchor to the tool site (body offsets, twice every joint
    anchor offset, limited slide ranges), which is exact for arms that can stretch straight
    (the PA-10: 1.25 m, planar3r: 2.4 m).
    """
    m = robot.model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(12345)
    configs = [robot.qpos0, robot.home] + list(random_configuration(robot, rng, 8))
    anchors = []
    for q in configs:
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        anchors.append(d.xanchor.copy())
    anchors = np.array(anchors)  # (configs, njnt, 3)
    fixed = np.abs(anchors - anchors[:1]).max(axis=(0, 2)) < 1e-9
    shoulder_joint = -1
    for j in range(m.njnt):
        if not fixed[j]:
            break
        shoulder_joint = j
    if shoulder_joint >= 0:
        shoulder = anchors[0, shoulder_joint].copy()
        stop_body = int(m.jnt_bodyid[shoulder_joint])
        reach = float(np.linalg.norm(m.jnt_pos[shoulder_joint]))
    else:  # no fixed anchor: measure from the first joint's body origin at qpos0
        stop_body = int(m.jnt_bodyid[0])
        d.qpos[:] = robot.qpos0
        mujoco.mj_kinematics(m, d)
        shoulder = d.xpos[stop_body].copy()
        reach = 0.0
    b = int(m.site_bodyid[robot.site_id])
    reach += float(np.linalg.norm(m.site_pos[robot.site_id]))
    bounded = True
    while b != stop_body and b != 0:
        for k in range(m.body_jntnum[b]):
            j = m.body_jntadr[b] + k
            if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE:
                if m.jnt_limited[j]:
                    reach += float(np.abs(m.jnt_range[j]).max())
                else:
                    bounded = False
            else:
                reach += 2.0 * float(np.linalg.norm(m.jnt_pos[j]))
        reach += float(np.linalg.norm(m.body_pos[b]))
        b = int(m.body_parentid[b])
    if not bounded:  # unlimited slide joint: fall back to the largest sampled distance
        sample = random_configuration(robot, rng, 4096)
        reach = max(float(np.linalg.norm(robot.site_frame(q)[0] - shoulder)) for q in sample)
    plane_z = None
    if robot.task == "xy":
        plane_z = float(robot.site_frame(robot.home)[0][2])
    return Workspace(shoulder, reach, plane_z)


class SphereProbe:
    """Signed distance [m] between the robot's collision geoms at a configuration and any sphere.

    Uses ``mujoco.mj_geomDistance`` on a copy of the robot model with one extra world sphere
    that is moved and resized per query (the same geoms ``Scene.clearance`` measures).
    """

    def __init__(self, robot: Robot):
        spec = robot.spec.copy()
        g = spec.worldbody.add_geom()
        g.name = "fttestbed_probe"
        g.type = mujoco.mjtGeom.mjGEOM_SPHERE
        g.size = [0.1, 0.0, 0.0]
        g.contype = 0
        g.conaffinity = 0
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.probe = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "fttestbed_probe")
        self.geoms = [
            i for i in range(m.ngeom)
            if i != self.probe and (m.geom_contype[i] or m.geom_conaffinity[i]) and m.geom(i).name != "floor"
        ]
        self._fromto = np.zeros(6)

    def set_config(self, q: np.ndarray) -> None:
        """Place the robot at ``q`` (dof,) [rad]."""
        self.data.qpos[:] = q
        mujoco.mj_kinematics(self.model, self.data)

    def clearance(self, center: Sequence[float], radius: float) -> float:
        """Smallest signed distance [m] of the robot (at the last ``set_config``) to the sphere."""
        m, d, p = self.model, self.data, self.probe
        m.geom_size[p, 0] = radius
        m.geom_rbound[p] = radius
        d.geom_xpos[p] = center
        d.geom_xmat[p] = np.eye(3).ravel()
        best = _DISTMAX
        for g in self.geoms:
            best = min(best, mujoco.mj_geomDistance(m, d, g, p, _DISTMAX, self._fromto))
        return float(best)


def reference_config(robot: Robot, start_pose: Pose | None, start_config: np.ndarray | None,
                     rng: np.random.Generator, where: str = "scenario") -> np.ndarray:
    """The start configuration random obstacles are kept clear of.

    The pinned ``start_config``, or the first IK solution of ``start_pose`` from
    ``require_reachable(robot, start_pose, rng)`` (which draws from ``rng``).
    """
    if start_config is not None:
        return np.asarray(start_config, dtype=float)
    try:
        return require_reachable(robot, start_pose, rng, what="start").q
    except FTError as exc:
        raise ScenarioError(MSG_UNREACHABLE.format(where=where, error=exc)) from None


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

    Raises ScenarioError if RANDOM_MAX_DRAWS draws do not place them all.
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
        sphere = Sphere(tuple(float(x) for x in c), radius)
        placed.append(sphere)
        others.append(sphere)
    if len(placed) < spec.count:
        raise _fail(MSG_RANDOM_FULL, where=where, placed=len(placed), count=spec.count,
                    diameter=spec.diameter, draws=draws)
    return tuple(placed)


# ------------------------------------------------------------------ parsing
def _parse_robot(d: Mapping, where: str, base_dir: Path | None, joint_limits: bool) -> Robot:
    if "robot" not in d:
        raise _fail(MSG_MISSING, where=where, key="robot", hint=_robot_hint())
    ref = d["robot"]
    if not isinstance(ref, str) or not ref:
        raise _fail(MSG_NOT_STRING, where=where, key="robot", value=ref)
    if ref not in ROBOTS and (ref.lower().endswith(".xml") or "/" in ref or "\\" in ref):
        p = Path(ref).expanduser()
        if not p.is_absolute() and base_dir is not None:
            p = base_dir / p
        ref = str(p)
    try:
        return load_robot(ref, joint_limits=joint_limits)
    except RobotError as exc:
        raise _fail(MSG_ROBOT, where=where, error=str(exc).splitlines()[0]) from None


def _check_limits(robot: Robot, q: np.ndarray, key: str, where: str) -> None:
    if not robot.joint_limits:
        return
    for i in range(robot.dof):
        lo, hi = robot.limits[i]
        if robot.limited[i] and not lo - 1e-12 <= q[i] <= hi + 1e-12:
            raise _fail(MSG_JOINT_LIMIT, where=where, key=key, joint=i + 1, deg=math.degrees(q[i]),
                        lo=math.degrees(lo), hi=math.degrees(hi))


def _parse_pose(d: Mapping, key: str, robot: Robot, where: str) -> tuple[Pose | None, np.ndarray | None]:
    """(pose, None) or (None, configuration [rad]) from a [start]/[goal] table."""
    if key not in d:
        raise _fail(MSG_MISSING, where=where, key=key, hint=_pose_hint(robot.task))
    t = _table(d[key], key, where, POSE_KEYS)
    if "configuration_deg" in t:
        others = [k for k in POSE_KEYS if k in t and k != "configuration_deg"]
        if others:
            raise _fail(MSG_START_EXCLUSIVE, where=where, key=key, keys=", ".join(sorted(t)))
        deg = _numbers(t["configuration_deg"], robot.dof, f"{key}.configuration_deg", where)
        q = np.radians(deg)
        _check_limits(robot, q, f"{key}.configuration_deg", where)
        q.flags.writeable = False
        return None, q
    if "position" not in t:
        raise _fail(MSG_MISSING, where=where, key=f"{key}.position", hint=_pose_hint(robot.task))
    if robot.task == "pose":
        pos = _numbers(t["position"], 3, f"{key}.position", where)
        given = [k for k in ORIENTATION_KEYS if k in t]
        if len(given) == 2:
            raise _fail(MSG_ORIENTATION_BOTH, where=where, key=key)
        if not given:
            raise _fail(MSG_MISSING, where=where, key=f"{key}.euler_zxz_deg",
                        hint=f"robot {robot.name!r} has a 6-D pose task: give euler_zxz_deg or quaternion_wxyz")
        okey = given[0]
        if okey == "euler_zxz_deg":
            angles = _numbers(t[okey], 3, f"{key}.{okey}", where)
            return Pose.from_euler(pos, angles, "ZXZ"), None
        quat = _numbers(t[okey], 4, f"{key}.{okey}", where)
        if np.linalg.norm(quat) < 1e-9:
            raise _fail(MSG_ZERO_QUATERNION, where=where, key=f"{key}.{okey}", value=t[okey])
        return Pose.from_quaternion(pos, quat), None
    for okey in ORIENTATION_KEYS:
        if okey in t:
            raise _fail(MSG_ORIENTATION_FORBIDDEN, where=where, key=f"{key}.{okey}", robot=robot.name,
                        task=robot.task, value=t[okey])
    if robot.task == "xy":
        pos = _numbers(t["position"], (2, 3), f"{key}.position", where)
        if len(pos) == 2:
            z = float(robot.site_frame(robot.home)[0][2])
            pos = np.array([pos[0], pos[1], z])
    else:
        pos = _numbers(t["position"], 3, f"{key}.position", where)
    return Pose(pos), None


def _parse_obstacles(d: Mapping, where: str) -> list[Sphere]:
    raw = d.get("obstacles", [])
    if not isinstance(raw, (list, tuple)):
        raise _fail(MSG_NOT_TABLE_LIST, where=where, key="obstacles", value=raw)
    out = []
    for k, ob in enumerate(raw):
        key = f"obstacles[{k}]"
        t = _table(ob, key, where, OBSTACLE_KEYS)
        for req, hint in (("center", "give center = [x, y, z] [m]"), ("radius", "give radius [m] > 0")):
            if req not in t:
                raise _fail(MSG_MISSING, where=where, key=f"{key}.{req}", hint=hint)
        c = _numbers(t["center"], 3, f"{key}.center", where)
        r = _positive(t["radius"], f"{key}.radius", where)
        out.append(Sphere(tuple(c), r))
    return out


def _parse_random(d: Mapping, where: str) -> RandomObstacles | None:
    if "obstacles_random" not in d:
        return None
    t = _table(d["obstacles_random"], "obstacles_random", where, RANDOM_KEYS)
    v = {**RANDOM_DEFAULTS, **t}
    return RandomObstacles(
        count=_integer(v["count"], "obstacles_random.count", where, low=0),
        diameter=_positive(v["diameter"], "obstacles_random.diameter", where),
        seed=_integer(v["seed"], "obstacles_random.seed", where, low=0),
    )


def _check_start(robot: Robot, q: np.ndarray, obstacles: Sequence[Sphere], margin: float,
                 self_collision: bool, floor: bool, where: str) -> None:
    """A pinned start must keep the margin from every obstacle (and be contact-free)."""
    if obstacles:
        probe = SphereProbe(robot)
        probe.set_config(q)
        clear = [probe.clearance(o.center, o.radius) for o in obstacles]
        k = int(np.argmin(clear))
        if clear[k] < margin:
            raise _fail(MSG_START_TOUCHES, where=where, index=k, clearance=clear[k], margin=margin)
    if self_collision or floor:
        scene = Scene(robot, (), margin=margin, self_collision=self_collision, floor=floor)
        if scene.in_collision(q):
            what = " or ".join(w for w, on in (("self-collision", self_collision), ("floor", floor)) if on)
            raise _fail(MSG_START_COLLIDES, where=where, what=what)


def scenario_from_dict(
    d: Mapping[str, Any],
    where: str = "scenario",
    base_dir: str | Path | None = None,
    path: str | None = None,
) -> Scenario:
    """Validate a scenario given as data (the parsed TOML) and build it.

    ``where`` prefixes every error message (the file name for files). A relative robot
    path resolves against ``base_dir`` (default: the working directory). ``name``
    defaults to the stem of ``path`` (or "scenario").
    """
    _table(d, "scenario", where, TOP_KEYS)
    if "name" in d:
        name = d["name"]
        if not isinstance(name, str) or not name.strip():
            raise _fail(MSG_NOT_STRING, where=where, key="name", value=name)
    else:
        name = Path(path).stem if path else "scenario"
    joint_limits = _bool(d, "joint_limits", where)
    self_collision = _bool(d, "self_collision", where)
    floor = _bool(d, "floor", where)
    robot = _parse_robot(d, where, Path(base_dir) if base_dir is not None else None, joint_limits)
    planner = PlannerOptions.from_dict(d.get("planner"), where, "planner")
    start_pose, start_config = _parse_pose(d, "start", robot, where)
    goal_pose, goal_config = _parse_pose(d, "goal", robot, where)
    if goal_config is not None:
        goal_pose = robot.forward(goal_config)
    obstacles = _parse_obstacles(d, where)
    rand = _parse_random(d, where)
    if rand is not None and rand.count > 0:
        rng = np.random.default_rng(rand.seed)
        q0 = reference_config(robot, start_pose, start_config, rng, where)
        obstacles += generate_obstacles(robot, rand, q0, rng, planner.margin_m, existing=obstacles,
                                        goal_position=goal_pose.position, where=where)
    if start_config is not None:
        _check_start(robot, start_config, obstacles, planner.margin_m, self_collision, floor, where)
    return Scenario(
        name=name,
        path=path,
        robot=robot,
        start_pose=start_pose,
        start_config=start_config,
        goal_pose=goal_pose,
        goal_config=goal_config,
        obstacles=tuple(obstacles),
        planner=planner,
        self_collision=self_collision,
        floor=floor,
        obstacles_random=rand,
    )


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file (format: this module's docstring)."""
    where = str(path)
    p = Path(path)
    try:
        with open(p, "rb") as f:
            d = tomllib.load(f)
    except tomllib.TOMLDecodeError as exc:
        raise _fail(MSG_TOML, where=where, error=str(exc).splitlines()[0]) from None
    except UnicodeDecodeError as exc:
        raise _fail(MSG_READ, where=where, error=f"not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise _fail(MSG_READ, where=where, error=exc.strerror or str(exc)) from None
    return scenario_from_dict(d, where=where, base_dir=p.resolve().parent, path=where)


def _pose_table(robot: Robot, pose: Pose) -> dict:
    d: dict[str, Any] = {"position": [float(x) for x in pose.position]}
    if robot.task == "pose":
        d["quaternion_wxyz"] = [float(x) for x in pose.quaternion_wxyz()]
    return d


def random_scenario(seed: int, robot: str | Robot = "pa10") -> Scenario:
    """A random task like the paper's Section VI examples.

    Start and goal are the tool poses of random configurations with the tool at least
    RANDOM_MIN_TOOL_Z above the floor (spatial arms) and at least RANDOM_MIN_TASK_DISTANCE
    apart (in the task's position coordinates); ten random spheres of diameter 0.254 m
    generated with ``seed``. All randomness from ``numpy.random.default_rng(seed)``.
    """
    seed = _integer(seed, "seed", "random_scenario", low=0)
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
            "obstacles_random": {"count": 10, "diameter": 0.254, "seed": seed},
        }
        try:
            return scenario_from_dict(d, where=f"random_scenario(seed={seed})")
        except ScenarioError as exc:  # start unreachable by IK or obstacles do not fit: redraw
            last = exc
    raise ScenarioError(f"random_scenario(seed={seed}): no valid random task in 200 draws ({last})")


__all__ = [
    "Scenario",
    "RandomObstacles",
    "Workspace",
    "SphereProbe",
    "load_scenario",
    "scenario_from_dict",
    "random_scenario",
    "workspace",
    "generate_obstacles",
    "reference_config",
    "robot_ref",
]
