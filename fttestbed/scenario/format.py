"""Scenario files: parse and validate a TOML scenario into the frozen :class:`Scenario` record.

A scenario is a robot (a bundled name, an MJCF path or a ``[robot]`` table with tool site,
task and joint-limit mode), a start and a goal (poses or configurations), sphere obstacles
(explicit ``[[obstacles]]`` and/or ``[obstacles_random]``) and the ``[planner]`` options
(:class:`~fttestbed.planning.options.PlannerOptions`). The reference of every key, default,
unit and valid value is docs/scenario_format.md (a test keeps it equal to this module's
``*_KEYS`` and the defaults).

Why one module: :func:`load_scenario` / :func:`scenario_from_dict` are the only reader, and
every error is a one-line :class:`~fttestbed.errors.ScenarioError` naming the file, the key
and the value (templates: this module's ``MSG_*``; the value checks shared by every table,
and their templates, are in :mod:`.validate`). Random spheres come from :mod:`.obstacles`
(all randomness from ``default_rng(seed)``); the writer ``Scenario.to_toml`` is
:mod:`.toml` (generated spheres written explicitly, so a written file reloads equal).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from collections.abc import Mapping, Sequence

import mujoco
import numpy as np

from ..collision.probe import SphereProbe
from ..collision.scene import Scene, Sphere
from ..errors import RobotError, ScenarioError, first_line
from ..io import read_capped
from ..kinematics.batch import BatchKinematics
from ..kinematics.ik import IK_TOL, SUCCESS_FLOOR, random_configuration, solve_ik_batch
from ..kinematics.pose import Pose
from ..kinematics.robot import ROBOTS, TOOL_SITE, JointLimits, Robot, load_robot
from ..kinematics.task import TaskKind
from ..planning.options import PlannerOptions
from .obstacles import (MSG_RANDOM_COUNT, MSG_UNREACHABLE, RANDOM_DEFAULTS, RANDOM_MAX_COUNT, RandomObstacles,
                        generate_obstacles, reference_config)
from .toml import euler_zxz_deg, pose_dict, robot_value, scenario_toml
from .validate import (MAX_ANGLE_DEG, MAX_COORD_M, MAX_QUAT, MSG_MAGNITUDE,
                       MSG_NOT_STRING, check_bool, check_integer, check_numbers, check_positive,
                       check_table, fail)

# ----------------------------------------------------------------- message templates
#: The file cannot be read (missing, a directory, not UTF-8).
MSG_READ = "{where}: cannot read scenario file: {error}"
#: IK seeds of :meth:`Scenario.check_reachable` (one batch; about 0.15 s for the Panda).
REACH_SEEDS = 256
#: check_reachable: no IK solution at all.
MSG_NO_IK = ("{what}: position {pos} [m] is unreachable by robot {robot!r} (best task residual {res:.3g} "
             "after {seeds} IK seeds)")
#: check_reachable: solutions exist, but only outside the enforced joint limits.
MSG_OUTSIDE_LIMITS = ("{what}: position {pos} [m] is reachable by robot {robot!r} only outside its enforced "
                      "joint limits ({n} of {seeds} IK seeds solved it, each violating joint(s) {joints}); "
                      "unreachable within the limits")
#: Size cap of a scenario file [bytes] (a scenario is a few KiB; 16 MiB bounds a hostile one).
SCENARIO_CAP_BYTES = 16 * 2**20
#: tomllib's message, which ends in "(at line L, column C)".
MSG_TOML = "{where}: TOML syntax error: {error}"
MSG_NOT_TABLE_LIST = "{where}: {key}: expected an array of tables ([[{key}]]), got {value!r}"
MSG_MISSING = "{where}: {key}: missing; {hint}"
#: Wraps a RobotError, whose text starts with "robot": "robot: unknown 'x'; valid: ...".
MSG_ROBOT = "{where}: {error}"
#: A [robot] table names neither or both of ``name`` and ``path``.
MSG_ROBOT_NAME_OR_PATH = "{where}: robot: give exactly one of name ({names}) or path (an MJCF .xml), got keys {keys}"
#: ``joint_limits`` is not "model", true or false.
MSG_JOINT_LIMITS_VALUE = "{where}: {key}: expected \"model\", true or false, got {value!r}"
#: ``joint_limits`` is given both at the top level and in the [robot] table.
MSG_JOINT_LIMITS_TWICE = "{where}: robot.joint_limits: also given at the top level (joint_limits); keep one"
#: Keys of a [robot] table.
#: ``[robot] arm_joints`` is not a non-empty list of distinct joint names.
MSG_ARM_JOINTS = "{where}: robot.arm_joints: expected a non-empty list of distinct joint names, got {value!r}"
ROBOT_KEYS = ("name", "path", "tool_site", "task", "joint_limits", "arm_joints")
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
MSG_PINNED_START_COLLIDES = "{where}: start.configuration_deg: robot is in collision ({what})"
#: The start or goal tool point lies inside an obstacle (0-based index, explicit then random).
MSG_POINT_IN_OBSTACLE = (
    "{where}: {key}: the tool point {point} m is inside obstacle {index} "
    "(center {center} m, radius {radius:g} m)"
)
#: An obstacle contains the robot base (the anchor of joint 1).
MSG_BASE_IN_OBSTACLE = (
    "{where}: obstacle {index} (center {center} m, radius {radius:g} m) contains the robot base at {point} m"
)

# ----------------------------------------------------------------------- constants
TOP_KEYS = ("name", "robot", "joint_limits", "self_collision", "floor", "start", "goal",
            "obstacles", "obstacles_random", "planner")
POSE_KEYS = ("position", "euler_zxz_deg", "quaternion_wxyz", "configuration_deg")
ORIENTATION_KEYS = ("euler_zxz_deg", "quaternion_wxyz")
OBSTACLE_KEYS = ("center", "radius")
RANDOM_KEYS = ("count", "diameter", "seed")


def _robot_hint() -> str:
    return f"valid: {', '.join(ROBOTS)} or a path to an MJCF .xml file"


def _pose_hint(task: str) -> str:
    if task == TaskKind.POSE:
        return "give position + euler_zxz_deg (or quaternion_wxyz), or configuration_deg"
    return "give position, or configuration_deg"


# ------------------------------------------------------------------ the record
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
        return _tool_pose(self.robot, self.start_pose, self.start_config)

    def scene(self, margin: float | None = None) -> Scene:
        """The robot among the obstacles; ``margin`` [m] defaults to ``planner.margin_m``."""
        m = self.planner.margin_m if margin is None else margin
        return Scene(self.robot, self.obstacles, margin=m, self_collision=self.self_collision, floor=self.floor)

    def check_reachable(self, n_seeds: int = REACH_SEEDS) -> None:
        """Raise ScenarioError if the start or goal pose has no IK solution within the enforced
        joint limits, saying which: unreachable, or reachable only outside the limits.

        The search is the planner's (``solve_ik_batch``: the same iterations and success rule,
        limits included) from ``n_seeds`` uniform seeds inside the limits. Deterministic: the
        seeds come from ``default_rng(planner.seed)``.
        """
        rng = np.random.default_rng(self.planner.seed)
        where = self.path or self.name
        kin = BatchKinematics(self.robot)
        for what, pose in (("start", self.start_pose), ("goal", self.goal_pose)):
            if pose is None:
                continue
            Q, ok, res = solve_ik_batch(kin, pose, random_configuration(self.robot, rng, n_seeds))
            if ok.any():
                continue
            pos = np.round(pose.position, 4).tolist()
            solved = res < max(IK_TOL, SUCCESS_FLOOR)
            if solved.any():
                err = MSG_OUTSIDE_LIMITS.format(what=what, pos=pos, robot=self.robot.name, n=int(solved.sum()),
                                                seeds=n_seeds, joints=_violated(self.robot, Q[solved]))
            else:
                err = MSG_NO_IK.format(what=what, pos=pos, robot=self.robot.name, res=float(res.min()), seeds=n_seeds)
            raise ScenarioError(MSG_UNREACHABLE.format(where=where, error=err))

    # ----------------------------------------------------------- serialisation
    def robot_ref(self) -> str | dict:
        """The ``robot`` value to write: the bundled name, or the MJCF's absolute path; a table
        ``{path or name, tool_site, task}`` when the tool site or task is not the default
        (:func:`.toml.robot_value`)."""
        return robot_value(self.robot)

    def to_dict(self) -> dict:
        """The scenario in the file format (all obstacles explicit), as plain Python data.

        ``scenario_from_dict(s.to_dict())`` rebuilds an equal scenario.
        """
        return {
            "name": self.name,
            "robot": self.robot_ref(),
            "joint_limits": self.robot.joint_limits_mode,
            "self_collision": bool(self.self_collision),
            "floor": bool(self.floor),
            "start": pose_dict(self.robot, self.start_pose, self.start_config),
            "goal": pose_dict(self.robot, self.goal_pose, self.goal_config),
            "obstacles": [s.to_dict() for s in self.obstacles],
            "planner": self.planner.to_dict(),
        }

    def to_toml(self) -> str:
        """TOML text of ``to_dict``; ``load_scenario`` of it gives an equal scenario.

        Generated obstacles are written explicitly; the random spec that made them is kept
        as a comment (reloading does not generate them again). See :mod:`.toml`.
        """
        return scenario_toml(self)

    def isclose(self, other: Scenario, tol: float = 1e-12) -> bool:
        """True if ``other`` describes the same task: name, robot, flags, start, goal,
        obstacles and planner options equal (numbers within ``tol``). ``path`` and the
        random-obstacle provenance are not compared."""
        if not isinstance(other, Scenario):
            return False
        if (self.name, self.robot_ref(), bool(self.robot.enforced.any()), self.self_collision, self.floor,
                self.planner) != (other.name, other.robot_ref(), bool(other.robot.enforced.any()),
                                  other.self_collision, other.floor, other.planner):
            return False
        for qa, qb in ((self.start_config, other.start_config), (self.goal_config, other.goal_config)):
            if (qa is None) != (qb is None) or (qa is not None and qb is not None and np.abs(qa - qb).max() > tol):
                return False
        for pa, pb in ((self.start_pose, other.start_pose), (self.goal_pose, other.goal_pose)):
            if (pa is None) != (pb is None):
                return False
            if pa is not None and pb is not None and (np.abs(pa.position - pb.position).max() > tol
                                                      or np.abs(pa.rotation - pb.rotation).max() > tol):
                return False
        if len(self.obstacles) != len(other.obstacles):
            return False
        for oa, ob in zip(self.obstacles, other.obstacles):
            if np.abs(np.subtract(oa.center, ob.center)).max() > tol or abs(oa.radius - ob.radius) > tol:
                return False
        return True

    def summary(self) -> str:
        """A few lines for humans: robot, start, goal, obstacles, margin."""
        r = self.robot
        lines = [f"name: {self.name}",
                 f"robot: {self.robot_ref()} ({r.dof} joints, task {r.task}, joint limits "
                 f"{'enforced' if r.enforced.any() else 'off'}, self-collision "
                 f"{'on' if self.self_collision else 'off'}, floor {'on' if self.floor else 'off'})"]
        for what, pose, config in (("start", self.start_pose, self.start_config),
                                   ("goal", self.goal_pose, self.goal_config)):
            if config is not None:
                tool = r.forward(config)
                lines.append(f"{what}: configuration_deg {_fmt(np.degrees(config))} "
                             f"(tool at {_fmt(tool.position, 4)} m)")
            elif pose is not None:
                text = f"{what}: position {_fmt(pose.position, 4)} m"
                if r.task == TaskKind.POSE:
                    text += f", euler_zxz_deg {_fmt(euler_zxz_deg(pose))}"
                lines.append(text)
        n_gen = self.n_generated
        text = f"obstacles: {len(self.obstacles)} ({len(self.obstacles) - n_gen} explicit"
        if self.obstacles_random is not None:
            o = self.obstacles_random
            text += f", {n_gen} random: diameter {o.diameter:g} m, seed {o.seed}"
        lines.append(text + ")")
        lines.append(f"planner: margin {self.planner.margin_m:g} m, seed {self.planner.seed}")
        return "\n".join(lines)


def _tool_pose(robot: Robot, pose: Pose | None, config: np.ndarray | None) -> Pose:
    """``pose``, or the forward kinematics of ``config`` when no pose is given (one of the two is)."""
    if pose is not None:
        return pose
    if config is None:
        raise ValueError("a start or goal needs a pose or a configuration")
    return robot.forward(config)


def _fmt(a: np.ndarray, digits: int = 2) -> str:
    return "[" + ", ".join(f"{x:.{digits}f}" for x in np.asarray(a, dtype=float)) + "]"



# ------------------------------------------------------------------ parsing
def _parse_joint_limits(d: Mapping, key: str, where: str, label: str) -> JointLimits:
    """``d[key]`` as a joint-limit mode ("model", true, false; default "model")."""
    v = d.get(key, "model")
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if v == "model":
        return "model"
    raise fail(MSG_JOINT_LIMITS_VALUE, where=where, key=label, value=v)


def _parse_robot(d: Mapping, where: str, base_dir: Path | None) -> Robot:
    """The robot of a scenario: ``robot = "name or path"`` (with top-level ``joint_limits``), or a
    ``[robot]`` table with ``name`` or ``path`` (relative to the scenario file), ``tool_site``
    (default "tool"), ``task`` (default: the model's fttestbed.task, else "pose") and
    ``joint_limits`` ("model" (default), true, false) and ``arm_joints`` (names of the planned
    joints, each on the chain to the tool site; default: that whole chain, the rest held)."""
    if "robot" not in d:
        raise fail(MSG_MISSING, where=where, key="robot", hint=_robot_hint())
    ref = d["robot"]
    tool_site, task = TOOL_SITE, None
    arm_joints: tuple[str, ...] | None = None
    joint_limits = _parse_joint_limits(d, "joint_limits", where, "joint_limits")
    if isinstance(ref, Mapping):
        t = check_table(ref, "robot", where, ROBOT_KEYS)
        if ("name" in t) == ("path" in t):
            raise fail(MSG_ROBOT_NAME_OR_PATH, where=where, names=", ".join(ROBOTS), keys=sorted(t))
        key = "name" if "name" in t else "path"
        ref = t[key]
        if not isinstance(ref, str) or not ref:
            raise fail(MSG_NOT_STRING, where=where, key=f"robot.{key}", value=ref)
        for k in ("tool_site", "task"):
            if k in t and (not isinstance(t[k], str) or not t[k]):
                raise fail(MSG_NOT_STRING, where=where, key=f"robot.{k}", value=t[k])
        tool_site, task = t.get("tool_site", TOOL_SITE), t.get("task")
        if "arm_joints" in t:
            aj = t["arm_joints"]
            if (not isinstance(aj, list) or not aj or not all(isinstance(x, str) and x for x in aj)
                    or len(set(aj)) != len(aj)):
                raise fail(MSG_ARM_JOINTS, where=where, value=aj)
            arm_joints = tuple(aj)
        if "joint_limits" in t:
            if "joint_limits" in d:
                raise fail(MSG_JOINT_LIMITS_TWICE, where=where)
            joint_limits = _parse_joint_limits(t, "joint_limits", where, "robot.joint_limits")
        if key == "path" and ref not in ROBOTS:
            p = Path(ref).expanduser()
            ref = str(p if p.is_absolute() or base_dir is None else base_dir / p)
    elif not isinstance(ref, str) or not ref:
        raise fail(MSG_NOT_STRING, where=where, key="robot", value=ref)
    elif ref not in ROBOTS and (ref.lower().endswith(".xml") or "/" in ref or "\\" in ref):
        p = Path(ref).expanduser()
        if not p.is_absolute() and base_dir is not None:
            p = base_dir / p
        ref = str(p)
    try:
        return load_robot(ref, joint_limits=joint_limits, tool_site=tool_site, task=task, arm_joints=arm_joints)
    except RobotError as exc:
        raise fail(MSG_ROBOT, where=where, error=first_line(exc)) from None


def _check_limits(robot: Robot, q: np.ndarray, key: str, where: str) -> None:
    for i in np.flatnonzero(robot.outside_limits(q)).tolist():
        lo, hi = robot.limits[i]
        raise fail(MSG_JOINT_LIMIT, where=where, key=key, joint=i + 1, deg=math.degrees(q[i]),
                   lo=math.degrees(lo), hi=math.degrees(hi))


def _parse_pose(d: Mapping, key: str, robot: Robot, where: str) -> tuple[Pose | None, np.ndarray | None]:
    """(pose, None) or (None, configuration [rad]) from a [start]/[goal] table."""
    if key not in d:
        raise fail(MSG_MISSING, where=where, key=key, hint=_pose_hint(robot.task))
    t = check_table(d[key], key, where, POSE_KEYS)
    if "configuration_deg" in t:
        others = [k for k in POSE_KEYS if k in t and k != "configuration_deg"]
        if others:
            raise fail(MSG_START_EXCLUSIVE, where=where, key=key, keys=", ".join(sorted(t)))
        deg = check_numbers(t["configuration_deg"], robot.dof, f"{key}.configuration_deg", where,
                            max_abs_deg=MAX_ANGLE_DEG)
        q = np.radians(deg)
        _check_limits(robot, q, f"{key}.configuration_deg", where)
        q.flags.writeable = False
        return None, q
    if "position" not in t:
        raise fail(MSG_MISSING, where=where, key=f"{key}.position", hint=_pose_hint(robot.task))
    if robot.task == TaskKind.POSE:
        pos = check_numbers(t["position"], 3, f"{key}.position", where, max_abs=MAX_COORD_M)
        given = [k for k in ORIENTATION_KEYS if k in t]
        if len(given) == 2:
            raise fail(MSG_ORIENTATION_BOTH, where=where, key=key)
        if not given:
            raise fail(MSG_MISSING, where=where, key=f"{key}.euler_zxz_deg",
                        hint=f"robot {robot.name!r} has a 6-D pose task: give euler_zxz_deg or quaternion_wxyz")
        okey = given[0]
        if okey == "euler_zxz_deg":
            angles = check_numbers(t[okey], 3, f"{key}.{okey}", where, max_abs_deg=MAX_ANGLE_DEG)
            return Pose.from_euler(pos.tolist(), angles.tolist(), "ZXZ"), None
        quat = check_numbers(t[okey], 4, f"{key}.{okey}", where, max_abs=MAX_QUAT, unit="")
        if np.linalg.norm(quat) < 1e-9:
            raise fail(MSG_ZERO_QUATERNION, where=where, key=f"{key}.{okey}", value=t[okey])
        return Pose.from_quaternion(pos.tolist(), quat.tolist()), None
    for okey in ORIENTATION_KEYS:
        if okey in t:
            raise fail(MSG_ORIENTATION_FORBIDDEN, where=where, key=f"{key}.{okey}", robot=robot.name,
                        task=robot.task, value=t[okey])
    if robot.task == TaskKind.XY:
        pos = check_numbers(t["position"], (2, 3), f"{key}.position", where, max_abs=MAX_COORD_M)
        if len(pos) == 2:
            z = float(robot.site_frame(robot.home)[0][2])
            pos = np.array([pos[0], pos[1], z])
    else:
        pos = check_numbers(t["position"], 3, f"{key}.position", where, max_abs=MAX_COORD_M)
    return Pose(pos), None


def _parse_obstacles(d: Mapping, where: str) -> list[Sphere]:
    raw = d.get("obstacles", [])
    if not isinstance(raw, (list, tuple)):
        raise fail(MSG_NOT_TABLE_LIST, where=where, key="obstacles", value=raw)
    out = []
    for k, ob in enumerate(raw):
        key = f"obstacles[{k}]"
        t = check_table(ob, key, where, OBSTACLE_KEYS)
        for req, hint in (("center", "give center = [x, y, z] [m]"), ("radius", "give radius [m] > 0")):
            if req not in t:
                raise fail(MSG_MISSING, where=where, key=f"{key}.{req}", hint=hint)
        c = check_numbers(t["center"], 3, f"{key}.center", where, max_abs=MAX_COORD_M)
        r = check_positive(t["radius"], f"{key}.radius", where)
        if r > MAX_COORD_M:
            raise fail(MSG_MAGNITUDE, where=where, key=f"{key}.radius", max=MAX_COORD_M, unit=" m", value=r)
        out.append(Sphere(tuple(c), r))
    return out


def _parse_random(d: Mapping, where: str) -> RandomObstacles | None:
    if "obstacles_random" not in d:
        return None
    t = check_table(d["obstacles_random"], "obstacles_random", where, RANDOM_KEYS)
    v = {**RANDOM_DEFAULTS, **t}
    count = check_integer(v["count"], "obstacles_random.count", where, low=0)
    if count > RANDOM_MAX_COUNT:
        raise fail(MSG_RANDOM_COUNT, where=where, max=RANDOM_MAX_COUNT, value=count)
    return RandomObstacles(
        count=count,
        diameter=check_positive(v["diameter"], "obstacles_random.diameter", where),
        seed=check_integer(v["seed"], "obstacles_random.seed", where, low=0),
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
            raise fail(MSG_START_TOUCHES, where=where, index=k, clearance=clear[k], margin=margin)
    if self_collision or floor:
        scene = Scene(robot, (), margin=margin, self_collision=self_collision, floor=floor)
        if scene.in_collision(q):
            what = " or ".join(w for w, on in (("self-collision", self_collision), ("floor", floor)) if on)
            raise fail(MSG_PINNED_START_COLLIDES, where=where, what=what)


def _base_point(robot: Robot) -> np.ndarray:
    """(3,) the robot base [m]: the anchor of joint 1 (it does not move with q)."""
    m = robot.model
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    return np.array(d.xanchor[0], dtype=float)


def _check_inside(robot: Robot, points: Sequence[tuple[str, np.ndarray]], obstacles: Sequence[Sphere],
                  where: str) -> None:
    """No obstacle may contain the robot base or a start/goal tool point (``points``: (key, (3,)))."""
    if not obstacles:
        return
    base = _base_point(robot)
    for k, o in enumerate(obstacles):
        c = np.asarray(o.center, dtype=float)
        if np.linalg.norm(base - c) < o.radius:
            raise fail(MSG_BASE_IN_OBSTACLE, where=where, index=k, center=_fmt(c, 3), radius=o.radius,
                       point=_fmt(base, 3))
        for key, p in points:
            if np.linalg.norm(np.asarray(p, dtype=float) - c) < o.radius:
                raise fail(MSG_POINT_IN_OBSTACLE, where=where, key=key, point=_fmt(p, 3), index=k,
                           center=_fmt(c, 3), radius=o.radius)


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
    check_table(d, "scenario", where, TOP_KEYS)
    if "name" in d:
        name = d["name"]
        if not isinstance(name, str) or not name.strip():
            raise fail(MSG_NOT_STRING, where=where, key="name", value=name)
    else:
        name = Path(path).stem if path else "scenario"
    self_collision = check_bool(d, "self_collision", where)
    floor = check_bool(d, "floor", where)
    robot = _parse_robot(d, where, Path(base_dir) if base_dir is not None else None)
    planner = PlannerOptions.from_dict(d.get("planner"), where, "planner")
    start_pose, start_config = _parse_pose(d, "start", robot, where)
    goal_pose, goal_config = _parse_pose(d, "goal", robot, where)
    goal_pose = _tool_pose(robot, goal_pose, goal_config)  # a goal configuration: its forward kinematics
    obstacles = _parse_obstacles(d, where)
    start_tool = _tool_pose(robot, start_pose, start_config)
    points = (("start", start_tool.position), ("goal", goal_pose.position))
    _check_inside(robot, points, obstacles, where)  # explicit spheres: before any random draw
    rand = _parse_random(d, where)
    if rand is not None and rand.count > 0:
        rng = np.random.default_rng(rand.seed)
        q0 = reference_config(robot, start_pose, start_config, rng, where)
        obstacles += generate_obstacles(robot, rand, q0, rng, planner.margin_m, existing=obstacles,
                                        goal_position=goal_pose.position, where=where)
    _check_inside(robot, points, obstacles, where)  # the generated ones too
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


def _violated(robot: Robot, Q: np.ndarray) -> str:
    """The 1-based joints outside their enforced limits in any row of ``Q`` (N, dof), as text."""
    out = np.any(robot.outside_limits(Q), axis=0) if Q.ndim == 2 else robot.outside_limits(Q)
    return ", ".join(str(j + 1) for j in np.flatnonzero(out)) or "none"


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file (format: this module's docstring)."""
    where = str(path)
    p = Path(path)
    try:
        d = tomllib.loads(read_capped(p, SCENARIO_CAP_BYTES).decode("utf-8"))
    except RecursionError:
        raise fail(MSG_READ, where=where, error="nested too deeply") from None
    except tomllib.TOMLDecodeError as exc:
        raise fail(MSG_TOML, where=where, error=first_line(exc)) from None
    except UnicodeDecodeError as exc:
        raise fail(MSG_READ, where=where, error=f"not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise fail(MSG_READ, where=where, error=exc.strerror or str(exc)) from None
    return scenario_from_dict(d, where=where, base_dir=p.resolve().parent, path=where)


__all__ = ["load_scenario", "Scenario", "scenario_from_dict"]
