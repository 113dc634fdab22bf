"""Arm kinematics from MuJoCo: tool pose, task Jacobian (mj_jacSite) and its null vector.

Works for any MJCF arm whose joints are all 1-DOF (hinge or slide) with a tool site, by
default named ``tool`` (MuJoCo Menagerie arms call it ``attachment_site``: pass
``tool_site``). The task is the ``task`` argument, else the model's
``<custom><text name="fttestbed.task" data=.../>``, else ``pose``: ``pose`` (6-D),
``position`` (3-D) or ``xy`` (planar 2-D position).

Joint limits (``joint_limits``)
-------------------------------
* ``"model"`` (default): enforce exactly the ranges the MJCF declares as limited
  (``limited="true"``, or ``range`` with ``autolimits``), as MuJoCo compiles them.
* ``True``: enforce every joint's recorded range.
* ``False``: enforce none (``limited`` is cleared on every joint of the spec).

:attr:`Robot.enforced` is the resulting per-joint mask; a hinge wraps at 2 pi (a torus
coordinate) exactly when its limits are not enforced (:attr:`Robot.wraps`), so no joint is
ever both unbounded and non-periodic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from collections.abc import Sequence
from typing import Literal

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from ..errors import InputError, RobotError, first_line
from ..resources import MODELS_DIR
from .angles import wrap_delta
from .arm import HeldJoints, hold_non_arm_joints
from .pose import Pose
from .task import TASKS, TaskKind, task_error

#: Bundled robots, by name.
ROBOTS = {"pa10": "pa10.xml", "panda": "panda.xml", "planar3r": "planar3r.xml"}
#: Default name of the tool site (the task point).
TOOL_SITE = "tool"
#: A joint-limit mode: "model", True (all enforced) or False (none); module docstring.
JointLimits = Literal["model"] | bool
#: Valid joint-limit modes, as written in scenario files and plans.
JOINT_LIMIT_MODES = ("model", True, False)
#: Slack [rad or m] of ``Robot.outside_limits``: a value this close outside its range counts as inside.
LIMIT_TOL = 1e-12

MSG_JOINT_LIMITS = "robot {name!r}: joint_limits {value!r} is not valid; valid: \"model\", true, false"
MSG_NO_SITE = ("robot {name!r}: MJCF has no site named {site!r} (the tool point); sites: {sites}; "
               "add a <site name=\"{site}\"/> to the tool's body (a body is not a tool point)")
MSG_TASK = "robot {name!r}: task {task!r} unknown; valid: {valid}"
MSG_SLIDE_TRAVEL = ("robot {name!r}: slide joint {joint!r} has no enforced range, so the reach of the "
                    "hinge joints above it (the Lipschitz bound) is unbounded; give it a range")


def joint_shift(model: mujoco.MjModel, j: int) -> float:
    """Bound [m] on how far joint ``j`` moves the frame of its body relative to the anchors of
    the joints before it: ``2 |pos|`` for a hinge (a rotation about its anchor moves the body
    origin within that radius), the travel ``max |range - qpos0|`` for a limited slide joint,
    +inf for an unlimited one."""
    if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE:
        if not model.jnt_limited[j]:
            return math.inf
        q0 = float(model.qpos0[model.jnt_qposadr[j]])
        return float(np.abs(np.asarray(model.jnt_range[j], dtype=float) - q0).max())
    return 2.0 * float(np.linalg.norm(model.jnt_pos[j]))


def chain_reach(model: mujoco.MjModel, geom: int) -> tuple[np.ndarray, np.ndarray]:
    """The one walk of the kinematic chain from geom ``geom``'s body to the world:
    (carry (nv,) bool: dof i moves the geom; reach (nv,) [m/rad]: bound on the speed of any
    point of the geom per unit speed of dof i).

    A hinge's reach is the chain length from its anchor to the geom (body offsets, the frame
    shifts of the joints passed (:func:`joint_shift`), the joint's own anchor, the geom offset
    and bounding radius: the triangle inequality along the chain); a slide joint's is 1; 0
    off the chain. A body's joints are walked from the last to the first, so each earlier
    joint's anchor also sees the frame shifts of the later ones. ``Robot.lipschitz`` (the max
    over all geoms), ``Scene.geom_lipschitz`` and ``carried_by`` (collision.scene) are this walk."""
    carry = np.zeros(model.nv, dtype=bool)
    reach = np.zeros(model.nv)
    b = int(model.geom_bodyid[geom])
    length = float(np.linalg.norm(model.geom_pos[geom]) + model.geom_rbound[geom])
    while b != 0:
        adr = int(model.body_jntadr[b])
        n = int(model.body_jntnum[b])
        for j in range(adr + n - 1, adr - 1, -1):
            dof = int(model.jnt_dofadr[j])
            carry[dof] = True  # hinge and slide joints only (Robot): one dof each
            if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE:
                reach[dof] = 1.0
            else:
                reach[dof] = length + float(np.linalg.norm(model.jnt_pos[j]))
            length += joint_shift(model, j)
        length += float(np.linalg.norm(model.body_pos[b]))
        b = int(model.body_parentid[b])
    return carry, reach


def check_joint_limits(value: object, name: str = "robot") -> JointLimits:
    """``value`` as a joint-limit mode ("model", True or False) or raise RobotError."""
    if value == "model" and isinstance(value, str):
        return "model"
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise RobotError(MSG_JOINT_LIMITS.format(name=name, value=value))


@dataclass(frozen=True)
class RobotInfo:
    """Static facts of an arm model."""

    name: str
    path: str
    dof: int
    joint_names: tuple[str, ...]
    task: TaskKind
    task_dim: int


@dataclass(frozen=True)
class RobotSpec:
    """Everything needed to load a robot identically: what a scenario's ``[robot]`` table and a
    plan's ``robot`` record hold."""

    ref: str
    """Bundled name (``pa10``, ``panda``, ``planar3r``) or MJCF path."""
    tool_site: str = TOOL_SITE
    """Name of the tool site."""
    task: str | None = None
    """Task override (``pose``, ``position``, ``xy``); None = the model's fttestbed.task, else pose."""
    joint_limits: JointLimits = "model"
    """Joint-limit mode (module docstring)."""
    arm_joints: tuple[str, ...] | None = None
    """Names of the planned joints; None = the chain to the tool site (kinematics.arm)."""

    def load(self) -> Robot:
        """:func:`load_robot` with these arguments."""
        return load_robot(self.ref, joint_limits=self.joint_limits, tool_site=self.tool_site, task=self.task,
                          arm_joints=self.arm_joints)


class Robot:
    """An arm MJCF with a ``tool`` site: forward kinematics, Jacobian, null vector.

    Joints are 0-based in arrays (``q[0]`` is ``joint1``) and 1-based in user-facing text.
    """

    def __init__(self, spec: mujoco.MjSpec, name: str, path: str, joint_limits: JointLimits = "model",
                 tool_site: str = TOOL_SITE, task: str | None = None, arm_joints: Sequence[str] | None = None):
        self.name = name
        self.path = path
        mode = check_joint_limits(joint_limits, name)
        self.tool_site = str(tool_site)
        """Name of the tool site."""
        self._task_override = task
        self.spec = spec
        self._arm_joints = None if arm_joints is None else tuple(str(a) for a in arm_joints)
        #: Joints not on the arm, removed and held fixed at their home value (kinematics.arm).
        self.held: HeldJoints = hold_non_arm_joints(spec, name, self.tool_site, self._arm_joints)
        for j in spec.joints:
            if j.type not in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE):
                raise RobotError(
                    f"robot {name!r}: joint {j.name!r} has type {j.type.name}; "
                    "only hinge and slide joints are supported"
                )
            if mode is True:
                j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
            elif mode is False:
                j.limited = mujoco.mjtLimited.mjLIMITED_FALSE
        try:
            self.model = spec.compile()
        except Exception as exc:  # mujoco raises ValueError with a multi-line text
            raise RobotError(f"robot {name!r}: MJCF does not compile: {first_line(exc)}")
        m = self.model
        self.site_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, self.tool_site)
        if self.site_id < 0:
            sites = ", ".join(repr(m.site(i).name) for i in range(m.nsite) if m.site(i).name) or "none"
            raise RobotError(MSG_NO_SITE.format(name=name, site=self.tool_site, sites=sites))
        if m.njnt == 0 or m.nq != m.njnt or m.nv != m.njnt:
            raise RobotError(f"robot {name!r}: expected only 1-DOF joints, got nq={m.nq}, njnt={m.njnt}")
        self.dof = int(m.nq)
        self.joint_names = tuple(m.joint(i).name or f"joint{i + 1}" for i in range(m.njnt))
        if task is not None:
            if task not in TASKS:
                raise RobotError(MSG_TASK.format(name=name, task=task, valid=", ".join(TASKS)))
        else:
            task = "pose"
            for t in spec.texts:
                if t.name == "fttestbed.task":
                    task = t.data.strip()
            if task not in TASKS:
                raise RobotError(f"robot {name!r}: fttestbed.task {task!r} unknown; valid: {', '.join(TASKS)}")
        self.task = TaskKind(task)
        """What the goal constrains (TaskKind)."""
        self.task_dim = TASKS[self.task]
        if self.dof <= self.task_dim:
            raise RobotError(
                f"robot {name!r}: {self.dof} joints for a {self.task_dim}-D task is not redundant"
            )
        self.redundancy = self.dof - self.task_dim
        #: (dof,) True where the joint's range is enforced (planner, IK, and MuJoCo's limit constraint).
        self.enforced = np.array(m.jnt_limited, dtype=bool).copy()
        #: (dof,) True where the coordinate is an angle that wraps at 2 pi: a hinge whose limits
        #: are not enforced (wraps = hinge & ~enforced).
        self.wraps = np.array([m.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE for i in range(m.njnt)]) & ~self.enforced
        #: (dof, 2) joint ranges [rad] recorded in the model (enforced where ``enforced``).
        self.limits = np.array(m.jnt_range, dtype=float).copy()
        #: The joint-limit mode, canonical: True if every joint's limits are enforced, False if
        #: none, else "model" (loading with it gives this robot again; what scenarios and plans write).
        self.joint_limits_mode: JointLimits = (
            True if self.enforced.all() else False if not self.enforced.any() else "model")
        self.qpos0 = np.array(m.qpos0, dtype=float).copy()
        self.home = self.qpos0.copy()
        key = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home")
        if key >= 0:
            self.home = np.array(m.key_qpos[key], dtype=float).copy()
        self._data = mujoco.MjData(m)
        # views into _data (its arrays live as long as it): joint positions, the tool frame
        self._qpos = self._data.qpos
        self._site_pos = self._data.site_xpos[self.site_id]
        self._site_rot = self._data.site_xmat[self.site_id].reshape(3, 3)
        self._quat = np.empty(4)
        self._jacp = np.zeros((3, self.dof))
        self._jacr = np.zeros((3, self.dof))
        self.lipschitz = self._lipschitz()

    # ------------------------------------------------------------------ basics
    @property
    def bundled(self) -> bool:
        """True for a bundled model (loaded by name from MODELS_DIR)."""
        return self.name in ROBOTS and Path(self.path) == MODELS_DIR / ROBOTS[self.name]

    @property
    def robot_spec(self) -> RobotSpec:
        """How to load this robot again identically (the bundled name, else the MJCF's absolute path)."""
        ref = self.name if self.bundled else str(Path(self.path).resolve())
        return RobotSpec(ref, self.tool_site, self._task_override, self.joint_limits_mode, self._arm_joints)

    @property
    def info(self) -> RobotInfo:
        return RobotInfo(self.name, self.path, self.dof, self.joint_names, self.task, self.task_dim)

    def check_q(self, q: object, name: str = "q") -> np.ndarray:
        """Return ``q`` as a finite ``(dof,)`` float array [rad] or raise InputError."""
        arr = np.asarray(q, dtype=float)
        if arr.shape != (self.dof,):
            raise InputError(f"{name}: expected shape ({self.dof},) for robot {self.name!r}, got {arr.shape}")
        if not np.isfinite(arr).all():
            raise InputError(f"{name}: must be finite, got {np.round(arr, 6).tolist()}")
        return arr

    def outside_limits(self, Q: np.ndarray, tol: float = LIMIT_TOL) -> np.ndarray:
        """(..., dof) bool: True where a joint of Q (..., dof) [rad] lies outside its enforced
        range by more than ``tol`` (or is NaN); False on joints whose limits are not enforced.
        The one rule of "inside the limits" (IK, tracing, scenarios, the audit)."""
        lo, hi = self.limits[:, 0], self.limits[:, 1]
        return ~((Q >= lo - tol) & (Q <= hi + tol)) & self.enforced

    def within_limits(self, Q: np.ndarray, tol: float = LIMIT_TOL) -> np.ndarray | bool:
        """Q (dof,) or (N, dof) [rad] inside every enforced range (``outside_limits``):
        a bool, or (N,) bool."""
        out = ~self.outside_limits(np.asarray(Q, dtype=float), tol).any(axis=-1)
        return bool(out) if np.ndim(out) == 0 else np.asarray(out)

    def check_joint(self, joint: object) -> int:
        """Validate a 1-based joint number; return the 0-based index."""
        if isinstance(joint, bool) or not isinstance(joint, (int, np.integer)) or not 1 <= int(joint) <= self.dof:
            raise InputError(f"joint: {joint!r} is not a joint of {self.name!r}; valid: 1..{self.dof}")
        return int(joint) - 1

    def _kinematics(self, q: np.ndarray) -> mujoco.MjData:
        d = self._data
        self._qpos[:] = q
        mujoco.mj_kinematics(self.model, d)
        return d

    def forward(self, q: ArrayLike) -> Pose:
        """Tool pose at configuration ``q`` (dof,) [rad]."""
        d = self._kinematics(self.check_q(q))
        return Pose(d.site_xpos[self.site_id].copy(), d.site_xmat[self.site_id].reshape(3, 3).copy())

    def site_frame(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(position (3,) [m], rotation (3, 3)) of the tool; unchecked fast path."""
        d = self._kinematics(q)
        return d.site_xpos[self.site_id].copy(), d.site_xmat[self.site_id].reshape(3, 3).copy()

    def last_jacobian(self) -> np.ndarray:
        """Task Jacobian (task_dim, dof), a new array, at the configuration of this robot's last
        :meth:`task_error` / :meth:`task_error_and_jacobian` / :meth:`jacobian` call, without
        recomputing its kinematics (a Newton loop that checks the error first, then steps)."""
        d = self._data
        mujoco.mj_comPos(self.model, d)
        if self.task == TaskKind.POSE:  # linear rows, then angular: mj_jacSite fills both halves
            J = np.empty((6, self.dof))
            mujoco.mj_jacSite(self.model, d, J[:3], J[3:], self.site_id)
            return J
        mujoco.mj_jacSite(self.model, d, self._jacp, self._jacr, self.site_id)
        if self.task == TaskKind.POSITION:
            return self._jacp.copy()
        return self._jacp[:2].copy()

    def _error_current(self, target: Pose) -> np.ndarray:
        """Task error (task_dim,) w.r.t. ``target`` at the configuration of the last kinematics
        call (see task_error_and_jacobian), a new array."""
        return task_error(self.task, target.position, target.rotation, self._site_pos, self._site_rot, self._quat)

    def jacobian(self, q: ArrayLike) -> np.ndarray:
        """(task_dim, dof) world-frame task Jacobian from mj_jacSite (linear rows, then angular)."""
        self._kinematics(self.check_q(q))
        return self.last_jacobian()

    def task_error_and_jacobian(self, q: np.ndarray, target: Pose) -> tuple[np.ndarray, np.ndarray]:
        """Task error ``e`` (task_dim,) with J dq = e reaching ``target``, and J (task_dim, dof).

        Position rows in [m]; orientation rows a world-frame rotation vector [rad].
        """
        self._kinematics(q)
        return self._error_current(target), self.last_jacobian()

    def task_error(self, q: np.ndarray, target: Pose) -> np.ndarray:
        """(task_dim,) task error of ``q`` w.r.t. ``target`` (see task_error_and_jacobian; the
        Jacobian is not computed)."""
        self._kinematics(q)
        return self._error_current(target)

    def pose_errors(self, q: np.ndarray, target: Pose) -> tuple[float, float]:
        """(position error [m], orientation error [rad]) of ``q`` w.r.t. ``target``.

        The orientation error is 0 for tasks without orientation.
        """
        e = self.task_error(np.asarray(q, dtype=float), target)
        if self.task == TaskKind.POSE:
            return float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:]))
        return float(np.linalg.norm(e)), 0.0

    def null_vector(self, q: ArrayLike, reference: ArrayLike | None = None) -> np.ndarray:
        """(dof,) unit null vector of J(q) from the SVD (r = 1).

        Its sign is chosen so that ``n . reference >= 0`` when a reference direction (e.g. the
        previous null vector along a curve) is given; otherwise the largest component is > 0.
        """
        J = self.jacobian(q)
        return self.null_vector_of(J, reference)

    def null_vector_of(self, J: np.ndarray, reference: ArrayLike | None = None) -> np.ndarray:
        """(dof,) unit null vector of a Jacobian (last right-singular vector), sign as null_vector."""
        if self.redundancy != 1:
            raise RobotError(f"robot {self.name!r}: null_vector needs r = 1, robot has r = {self.redundancy}")
        _, _, vt = np.linalg.svd(J)
        n = vt[-1]
        if reference is not None:
            if float(np.dot(n, reference)) < 0.0:
                n = -n
        elif n[np.argmax(np.abs(n))] < 0.0:
            n = -n
        return n

    # ------------------------------------------------------------ geometry bound
    def _lipschitz(self) -> np.ndarray:
        """(dof,) bound R_i [m/rad] on the speed of any robot geometry point per unit speed of joint i.

        R_i is the largest :func:`chain_reach` of joint i over every geom of the model (1 for
        a slide joint), so for any two configurations ``|x(q') - x(q)| <= sum_i R_i |q'_i - q_i|``
        for every point x of the robot. This makes clearance 1-Lipschitz in that weighted
        norm, which is what lets the planner certify whole segments from samples
        (docs/certification.md). RobotError (MSG_SLIDE_TRAVEL) if an unlimited slide joint
        makes some R_i infinite.
        """
        m = self.model
        R = np.zeros(self.dof)
        for g in range(m.ngeom):
            R = np.maximum(R, chain_reach(m, g)[1])
        bad = np.flatnonzero(~np.isfinite(R))
        if len(bad):
            slide = next(k for k in range(m.njnt) if not math.isfinite(joint_shift(m, k)))
            raise RobotError(MSG_SLIDE_TRAVEL.format(name=self.name, joint=self.joint_names[slide]))
        return R

    def joint_distance(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Weighted distance sum_i R_i |a_i - b_i| [m]: bounds any robot point's displacement.

        ``a`` and ``b`` broadcast: (..., dof) -> (...).
        """
        return np.abs(np.subtract(a, b)) @ self.lipschitz

    def path_length(self, P: np.ndarray) -> float:
        """Weighted length [m] of a polyline P (N, dof): the sum of joint_distance over its segments."""
        P = np.asarray(P)
        return float((np.abs(P[1:] - P[:-1]) @ self.lipschitz).sum())

    def wrap_delta(self, delta: np.ndarray) -> np.ndarray:
        """Joint differences (..., dof) [rad] the short way round on wrapping joints (angles.wrap_delta)."""
        return wrap_delta(delta, self.wraps)

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, dof={self.dof}, task={self.task!r})"


def load_robot(name_or_path: str | Path, joint_limits: JointLimits = "model", tool_site: str = TOOL_SITE,
               task: str | None = None, arm_joints: Sequence[str] | None = None) -> Robot:
    """Load a bundled robot by name (``pa10``, ``panda``, ``planar3r``) or any arm MJCF by path.

    ``joint_limits``: "model" (enforce what the MJCF declares), True (all) or False (none);
    ``tool_site``: the site whose frame is the task point (Menagerie: ``attachment_site``);
    ``task``: override of the model's fttestbed.task text; ``arm_joints``: the planned joints
    (default: those on the chain from the world to the tool site; kinematics.arm holds the rest).
    The bundled PA-10 and planar 3R declare their ranges ``limited="false"``, so "model" leaves
    them unenforced as before.
    """
    key = str(name_or_path)
    if key in ROBOTS:
        path = MODELS_DIR / ROBOTS[key]
        name = key
    else:
        path = Path(key)
        if path.suffix.lower() != ".xml" or not path.is_file():
            raise RobotError(
                f"robot: unknown {key!r}; valid: {', '.join(ROBOTS)} or a path to an MJCF .xml file"
            )
        name = path.stem
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except Exception as exc:
        raise RobotError(f"robot {key!r}: cannot parse MJCF: {first_line(exc)}") from None
    return Robot(spec, name, str(path), joint_limits=joint_limits, tool_site=tool_site, task=task,
                 arm_joints=arm_joints)


__all__ = ["Robot", "RobotInfo", "RobotSpec", "load_robot", "check_joint_limits", "JointLimits",
           "JOINT_LIMIT_MODES", "LIMIT_TOL", "MSG_JOINT_LIMITS", "MSG_NO_SITE", "MSG_TASK", "MSG_SLIDE_TRAVEL",
           "joint_shift", "chain_reach", "ROBOTS", "TOOL_SITE"]
