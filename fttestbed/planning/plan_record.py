"""The plan as data: a frozen record of arrays, and its one JSON codec (``plan.json``).

``PlanRecord`` holds what a plan *is* (θ_s, γ_g, the failure surface, hyperplane hits,
measures, how to load its robot) as read-only arrays and tuples, with no live robot or
scene: it is the only reader and writer of ``plan.json`` (format ``fttestbed.plan/1``),
including the file's own digests (:func:`content_digest` over its content,
:func:`inputs_digest` over the recorded input digests). Plans written before
``robot_spec`` was recorded are still read: their ``robot``, ``robot_path`` and
``joint_limits`` fields become the spec (new plans no longer write those three).

What builds on it (and is therefore not imported here): the live
:class:`~fttestbed.planning.live_plan.Plan` (a record plus robot, scene and escapes) and
:mod:`~fttestbed.planning.binding` (the checks of a plan against a scenario's inputs).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from collections.abc import Mapping

import numpy as np

from ..collision.scene import Sphere
from ..digest import sha256_of
from ..errors import InputError, first_line
from ..io import atomic_write, read_capped
from ..kinematics.pose import Pose
from ..kinematics.robot import ROBOTS, RobotSpec, check_joint_limits

#: The ``format`` field of plan.json.
PLAN_FORMAT = "fttestbed.plan/1"
MSG_PLAN_NO_FILE = "plan: no such file {path!r}"
MSG_PLAN_NOT_JSON = "{where}: not a plan JSON file ({why})"
MSG_PLAN_FORMAT = "{where}: not a fttestbed plan (format field missing or wrong)"
MSG_PLAN_MISSING = "{where}: missing field {field!r}"
MSG_PLAN_PATHS = "{where}: surface_paths: expected shape (K, T, {dof}), got {shape}"
MSG_PLAN_DOF = "{where}: robot {robot!r} has {dof} joints, the plan has {plan_dof}"
#: A field of the right name but a wrong value or shape.
MSG_PLAN_FIELD = "{where}: {field}: {why}"
#: The fields a plan is bound to (``inputs``: one digest each), in the order a mismatch is reported.
INPUT_FIELDS = ("robot", "model", "start", "goal", "obstacles", "margin", "self_collision", "floor",
                "planner", "version")
#: Suffix of the wall-clock timing file written next to a plan (``plan.json`` -> ``plan.timing.json``).
TIMING_SUFFIX = ".timing.json"


def timing_path(plan_path: str | Path) -> Path:
    """Where the wall-clock timings of ``plan_path`` go: ``x.json`` -> ``x.timing.json``
    (plan.json itself holds no wall-clock time, so identical inputs give identical bytes)."""
    p = Path(plan_path)
    return p.with_name((p.name[:-5] if p.name.endswith(".json") else p.name) + TIMING_SUFFIX)


def inputs_digest(digests: Mapping[str, str]) -> str:
    """The one digest over the per-field input digests (in :data:`INPUT_FIELDS` order)."""
    return sha256_of({k: digests[k] for k in INPUT_FIELDS})


def content_digest(plan_dict: Mapping[str, Any]) -> str:
    """sha256 over a plan.json dict without its ``content_digest`` key."""
    return sha256_of({k: v for k, v in plan_dict.items() if k != "content_digest"})


def _frozen(x: Any) -> np.ndarray:
    a = np.array(x, dtype=float)
    a.flags.writeable = False
    return a


def _finite(x: Any, shape: tuple[int | None, ...], desc: str | None = None) -> np.ndarray:
    """A finite float array of ``shape`` (None = any length); ValueError naming the shape."""
    try:
        a = np.array(x, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"expected numbers of shape {desc or shape}, got {type(x).__name__}") from None
    if a.ndim != len(shape) or any(n is not None and a.shape[i] != n for i, n in enumerate(shape)):
        want = desc or "(" + ", ".join("N" if n is None else str(n) for n in shape) + ")"
        raise ValueError(f"expected shape {want}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError("must be finite (NaN or inf found)")
    return a


def _count(a: np.ndarray, n: int, what: str) -> np.ndarray:
    if len(a) != n:
        raise ValueError(f"expected {n} values (one per {what}), got {len(a)}")
    return a


def _nonneg_float(v: Any) -> float:
    f = float(v)
    if not math.isfinite(f) or f < 0:
        raise ValueError(f"must be a finite number >= 0, got {v!r}")
    return f


def _pose_dict(p: Pose) -> dict:
    return {"position": p.position.tolist(), "rotation": p.rotation.tolist()}


@dataclass(frozen=True, kw_only=True, eq=False)
class PlanRecord:
    """A failure-tolerant plan as data (no robot, no scene); arrays are read-only."""

    scenario_name: str
    robot_spec: RobotSpec
    """How to load the robot identically (ref, tool site, task, joint-limit mode)."""
    start_pose: Pose
    goal_pose: Pose
    obstacles: tuple[Sphere, ...]
    self_collision: bool
    floor: bool
    theta_s: np.ndarray
    """(dof,) start configuration [rad]."""
    gamma_g: np.ndarray
    """(M, dof) obstacle-free goal arc [rad], in the surface's (unwrapped) coordinates."""
    gamma_u: np.ndarray
    """(M,) parameter of each γ_g sample in [0, 1] (joint-space arc length)."""
    hyperplane_hits: tuple[float | None, ...]
    """(dof,) u in [0, 1] where H_i(θ_s) crosses γ_g, None for "n.a." (critical joints)."""
    hits_all: tuple[tuple[float, ...], ...]
    """(dof,) every u where H_i(θ_s) crosses γ_g."""
    critical_joints: tuple[int, ...]
    """1-based joints whose failure cannot be tolerated."""
    tolerant_joints: tuple[int, ...]
    """1-based joints with an escape on the surface."""
    coincident_joints: tuple[int, ...]
    """1-based critical joints with θ_si = γ_gi (tolerated by the coincident exception)."""
    surface_u: np.ndarray
    """(K,) u of each surface path's end point."""
    surface_paths: np.ndarray
    """(K, T, dof) monotonic paths [rad] from θ_s (row 0) to γ_g(u_k) (row T-1)."""
    path_kinds: tuple[str, ...]
    """(K,) "linear", "quadratic", "cubic" or "shared" (a neighbour's shape)."""
    nominal_index: int
    """Index of the no-failure path (the shortest in the weighted joint distance)."""
    margin_m: float
    """Safety margin the surface is certified with [m]."""
    resolution_rad: float
    """Largest joint step between consecutive path samples [rad]."""
    collision_checks: int
    timing_s: Mapping[str, float]
    """Wall time per planner step [s]."""
    measures: Mapping[str, Any]
    """Tolerance measures of the goal and start manifolds (eqs. 10-13), as dicts."""
    manifold_start: tuple[np.ndarray, ...] = ()
    """Obstacle-free arcs (N_k, dof) [rad] of the start manifolds."""
    manifold_goal: tuple[np.ndarray, ...] = ()
    """Obstacle-free arcs (N_k, dof) [rad] of the goal manifolds."""
    pairs_tried: int = 1
    inputs: Mapping[str, str] | None = None
    """Per-field sha256 digests of the inputs the plan was made from (:data:`INPUT_FIELDS`), or None."""
    planner_seed: int | None = None
    """Seed of the planner's Generator when known (recorded, not part of the binding)."""
    dropped_joints: tuple[tuple[int, str], ...] = ()
    """(1-based joint, reason) for each joint ``planner.tolerate`` asked for that the plan does
    not tolerate (critical, or dropped by ``planner.fallback``); simulated like critical joints."""

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for name in ("theta_s", "gamma_g", "gamma_u", "surface_u", "surface_paths"):
            set_(self, name, _frozen(getattr(self, name)))
        set_(self, "manifold_start", tuple(_frozen(m) for m in self.manifold_start))
        set_(self, "manifold_goal", tuple(_frozen(m) for m in self.manifold_goal))
        set_(self, "hyperplane_hits", tuple(None if h is None else float(h) for h in self.hyperplane_hits))
        set_(self, "hits_all", tuple(tuple(float(u) for u in h) for h in self.hits_all))
        for name in ("critical_joints", "tolerant_joints", "coincident_joints"):
            set_(self, name, tuple(int(j) for j in getattr(self, name)))
        set_(self, "path_kinds", tuple(str(k) for k in self.path_kinds))
        set_(self, "dropped_joints", tuple((int(j), str(r)) for j, r in self.dropped_joints))
        set_(self, "obstacles", tuple(self.obstacles))
        if self.inputs is not None:
            set_(self, "inputs", {str(k): str(v) for k, v in self.inputs.items()})

    @property
    def robot_name(self) -> str:
        """Bundled robot name (pa10, panda, planar3r) or the MJCF file stem (as ``load_robot`` names it)."""
        ref = self.robot_spec.ref
        return ref if ref in ROBOTS else Path(ref).stem

    @property
    def dof(self) -> int:
        return int(self.theta_s.shape[0])

    @property
    def nominal_path(self) -> np.ndarray:
        """(T, dof) the no-failure motion: the shortest surface path [rad]."""
        return self.surface_paths[self.nominal_index]

    # ------------------------------------------------------------------ codec
    def to_dict(self) -> dict:
        """The plan.json dict (format ``fttestbed.plan/1``), ending in ``content_digest``."""
        d = {
            "format": PLAN_FORMAT,
            "scenario": self.scenario_name,
            "robot_spec": _robot_spec_dict(self.robot_spec),
            "dof": self.dof,
            "start_pose": _pose_dict(self.start_pose),
            "goal_pose": _pose_dict(self.goal_pose),
            "obstacles": [o.to_dict() for o in self.obstacles],
            "self_collision": self.self_collision,
            "floor": self.floor,
            "theta_s": self.theta_s.tolist(),
            "theta_s_deg": np.degrees(self.theta_s).tolist(),
            "gamma_g": self.gamma_g.tolist(),
            "gamma_u": self.gamma_u.tolist(),
            "hyperplane_hits": list(self.hyperplane_hits),
            "hyperplane_hits_all": [list(h) for h in self.hits_all],
            "critical_joints": list(self.critical_joints),
            "tolerant_joints": list(self.tolerant_joints),
            "coincident_joints": list(self.coincident_joints),
            "dropped_joints": [{"joint": j, "reason": r} for j, r in self.dropped_joints],
            "surface_u": self.surface_u.tolist(),
            "surface_paths": self.surface_paths.tolist(),
            "path_kinds": list(self.path_kinds),
            "nominal_index": self.nominal_index,
            "nominal_path": self.nominal_path.tolist(),
            "margin_m": self.margin_m,
            "resolution_rad": self.resolution_rad,
            "collision_checks": self.collision_checks,
            "measures": dict(self.measures),
            "manifold_start": [m.tolist() for m in self.manifold_start],
            "manifold_goal": [m.tolist() for m in self.manifold_goal],
            "pairs_tried": self.pairs_tried,
            "planner_seed": self.planner_seed,
        }
        if self.inputs is not None:
            d["inputs_digest"] = inputs_digest(self.inputs)
            d["inputs"] = dict(self.inputs)
        d = json.loads(json.dumps(d))  # exactly what a reader gets back
        d["content_digest"] = content_digest(d)
        return d

    def to_json(self) -> str:
        """The plan.json text: no wall-clock time in it, so the same inputs and seed give the
        same bytes (timings: :meth:`timing_json`)."""
        return json.dumps(self.to_dict())

    def timing_json(self) -> str:
        """The ``*.timing.json`` text: wall time per planner step [s]."""
        return json.dumps({"format": "fttestbed.plan-timing/1", "timing_s": dict(self.timing_s)}, indent=1)

    def save(self, path: str | Path, timing: bool = False) -> None:
        """Write plan.json atomically (with ``timing`` also :func:`timing_path` of it)."""
        atomic_write(path, self.to_json())
        if timing:
            atomic_write(timing_path(path), self.timing_json())

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str = "plan") -> PlanRecord:
        """Parse a plan.json dict; InputError naming ``where`` and the field if malformed."""
        if not isinstance(d, Mapping):
            raise InputError(MSG_PLAN_FORMAT.format(where=where))

        def get(name: str, conv, default: Any = KeyError) -> Any:
            """``conv(d[name])`` with one-line InputErrors naming the field."""
            if name not in d:
                if default is KeyError:
                    raise InputError(MSG_PLAN_MISSING.format(where=where, field=name))
                return default
            try:
                return conv(d[name])
            except InputError:
                raise
            except (TypeError, ValueError, KeyError, IndexError, AttributeError) as exc:
                why = f"missing key {exc.args[0]!r}" if isinstance(exc, KeyError) else first_line(exc)
                raise InputError(MSG_PLAN_FIELD.format(where=where, field=name, why=why)) from None

        def pose(p: Any) -> Pose:
            pos, rot = _finite(p["position"], (3,)), _finite(p["rotation"], (3, 3))
            return Pose(pos, rot)

        theta_s = get("theta_s", lambda v: _finite(v, (None,)))
        dof = len(theta_s)
        paths = get("surface_paths", lambda v: _finite(v, (None, None, dof), "(K, T, dof)"))
        if paths.shape[0] < 1 or paths.shape[1] < 2:
            raise InputError(MSG_PLAN_PATHS.format(where=where, dof=dof, shape=paths.shape))
        k_paths = paths.shape[0]

        def index(v: Any) -> int:
            if isinstance(v, bool) or not isinstance(v, int):
                raise ValueError(f"expected an integer, got {v!r}")
            if not 0 <= v < k_paths:
                raise ValueError(f"must be in 0..{k_paths - 1} (the surface paths), got {v!r}")
            return v

        def joints(v: Any) -> tuple[int, ...]:
            out = tuple(v)
            for j in out:
                if isinstance(j, bool) or not isinstance(j, int) or not 1 <= j <= dof:
                    raise ValueError(f"expected 1-based joints in 1..{dof}, got {j!r}")
            if len(set(out)) != len(out):
                raise ValueError(f"joint listed twice in {list(out)}")
            return out

        def sphere(o: Any) -> Sphere:
            c, r = _finite(o["center"], (3,)), o["radius"]
            if isinstance(r, bool) or not isinstance(r, (int, float)) or not math.isfinite(r) or r <= 0:
                raise ValueError(f"radius must be a number > 0 [m], got {r!r}")
            return Sphere((float(c[0]), float(c[1]), float(c[2])), float(r))

        def hits(v: Any) -> tuple:
            out = tuple(None if h is None else float(h) for h in v)
            if len(out) != dof:
                raise ValueError(f"expected {dof} entries, got {len(out)}")
            return out

        critical = get("critical_joints", joints)
        tolerant = get("tolerant_joints", joints)
        if set(critical) & set(tolerant):
            raise InputError(MSG_PLAN_FIELD.format(where=where, field="tolerant_joints",
                                                   why=f"joint {min(set(critical) & set(tolerant))} is also critical"))
        gamma_g = get("gamma_g", lambda v: _finite(v, (None, None), "(M, dof)"))  # dof: checked by users
        if len(gamma_g) < 1:
            raise InputError(MSG_PLAN_FIELD.format(where=where, field="gamma_g", why="empty"))
        record = PlanRecord(
            scenario_name=get("scenario", str, ""),
            robot_spec=_robot_spec_from(d["robot_spec"], where) if "robot_spec" in d else _legacy_robot_spec(get),
            start_pose=get("start_pose", pose),
            goal_pose=get("goal_pose", pose),
            obstacles=get("obstacles", lambda v: tuple(sphere(o) for o in v)),
            self_collision=get("self_collision", bool, False),
            floor=get("floor", bool, False),
            theta_s=theta_s,
            gamma_g=gamma_g,
            gamma_u=get("gamma_u", lambda v: _finite(v, (None,), "(M,)")),
            hyperplane_hits=get("hyperplane_hits", hits),
            hits_all=get("hyperplane_hits_all", lambda v: tuple(tuple(float(u) for u in h) for h in v), ()),
            critical_joints=critical,
            tolerant_joints=tolerant,
            coincident_joints=get("coincident_joints", joints, ()),
            surface_u=get("surface_u", lambda v: _count(_finite(v, (None,)), k_paths, "surface path")),
            surface_paths=paths,
            path_kinds=get("path_kinds", lambda v: tuple(str(k) for k in v), ()),
            nominal_index=get("nominal_index", index),
            margin_m=get("margin_m", _nonneg_float),
            resolution_rad=get("resolution_rad", float),
            collision_checks=get("collision_checks", int),
            timing_s=get("timing_s", dict, {}),
            measures=get("measures", dict),
            manifold_start=get("manifold_start", lambda v: tuple(_finite(m, (None, dof)) for m in v), ()),
            manifold_goal=get("manifold_goal", lambda v: tuple(_finite(m, (None, dof)) for m in v), ()),
            pairs_tried=get("pairs_tried", int, 1),
            inputs=get("inputs", lambda v: {str(k): str(x) for k, x in dict(v).items()}, None),
            planner_seed=get("planner_seed", lambda v: None if v is None else int(v), None),
            dropped_joints=get("dropped_joints", lambda v: tuple(
                (joints([o["joint"]])[0], str(o["reason"])) for o in v), ()),
        )
        if set(j for j, _ in record.dropped_joints) & set(tolerant):
            raise InputError(MSG_PLAN_FIELD.format(where=where, field="dropped_joints",
                                                   why="a dropped joint is also listed as tolerant"))
        return record

    @staticmethod
    def read_json(path: str | Path) -> dict:
        """The dict of a plan.json file (format checked); InputError if missing or not a plan."""
        p = Path(path)
        try:
            d = json.loads(read_capped(p).decode("utf-8"))
        except FileNotFoundError:
            raise InputError(MSG_PLAN_NO_FILE.format(path=str(p))) from None
        except RecursionError:
            raise InputError(MSG_PLAN_NOT_JSON.format(where=p, why="nested too deeply")) from None
        except OSError as exc:  # not a regular file, too large, unreadable
            raise InputError(f"{p}: cannot read plan: {exc.strerror or first_line(exc)}") from None
        except json.JSONDecodeError as exc:
            raise InputError(MSG_PLAN_NOT_JSON.format(where=p, why=f"{exc.msg} at line {exc.lineno}")) from None
        except UnicodeDecodeError as exc:
            raise InputError(MSG_PLAN_NOT_JSON.format(where=p, why=exc.reason)) from None
        if not isinstance(d, dict) or d.get("format") != PLAN_FORMAT:
            raise InputError(MSG_PLAN_FORMAT.format(where=p))
        return d

    @classmethod
    def load(cls, path: str | Path) -> PlanRecord:
        """Read a plan.json file."""
        return PlanRecord.from_dict(PlanRecord.read_json(path), str(Path(path)))

    def table(self) -> str:
        """Table-I-style text: θ_s [deg] and where each H_i(θ_s) crosses γ_g (n.a. if critical)."""
        n = self.dof
        head = (" ".join(f"{'θs' + str(i + 1):>7}" for i in range(n)) + " |"
                + " ".join(f"{'H' + str(i + 1):>5}" for i in range(n)))
        vals = " ".join(f"{v:7.1f}" for v in np.degrees(self.theta_s))
        hits = " ".join(f"{'n.a.':>5}" if h is None else f"{h:5.2f}" for h in self.hyperplane_hits)
        lines = [head, f"{vals} |{hits}",
                 "tolerated joints: " + (", ".join(map(str, self.tolerant_joints)) or "none")]
        lines += [f"dropped joint {j}: {r}" for j, r in self.dropped_joints]
        return "\n".join(lines)


def _robot_spec_dict(spec: RobotSpec) -> dict:
    """plan.json ``robot_spec``: {"ref", "tool_site", "task" (null = the model's), "joint_limits"
    (, "arm_joints" when named)}."""
    d: dict[str, object] = {"ref": spec.ref, "tool_site": spec.tool_site, "task": spec.task,
                            "joint_limits": spec.joint_limits}
    if spec.arm_joints is not None:  # only when named: older plans keep their bytes
        d["arm_joints"] = list(spec.arm_joints)
    return d


def _legacy_robot_spec(get: Any) -> RobotSpec:
    """The spec of a plan written before ``robot_spec`` was recorded: its ``robot`` (a bundled
    name, else ``robot_path``) loaded with its ``joint_limits`` flag, the tool site "tool"."""
    name = get("robot", str)
    ref = name if name in ROBOTS else get("robot_path", str, name)
    return RobotSpec(ref, joint_limits=get("joint_limits", bool, False))


def _robot_spec_from(d: Any, where: str) -> RobotSpec:
    """Parse plan.json ``robot_spec``; InputError naming the field if malformed."""
    if not isinstance(d, Mapping) or not isinstance(d.get("ref"), str):
        raise InputError(MSG_PLAN_MISSING.format(where=where, field="robot_spec.ref"))
    task = d.get("task")
    try:
        limits = check_joint_limits(d.get("joint_limits", "model"), d["ref"])
    except Exception as exc:
        raise InputError(f"{where}: robot_spec.joint_limits: {exc}") from None
    arm = d.get("arm_joints")
    if arm is not None and (not isinstance(arm, list) or not all(isinstance(x, str) for x in arm)):
        raise InputError(f"{where}: robot_spec.arm_joints: expected a list of joint names, got {arm!r}")
    return RobotSpec(d["ref"], str(d.get("tool_site", "tool")), None if task is None else str(task), limits,
                     None if arm is None else tuple(arm))


__all__ = ["PlanRecord", "PLAN_FORMAT", "INPUT_FIELDS", "content_digest", "inputs_digest", "timing_path",
           "TIMING_SUFFIX"]
