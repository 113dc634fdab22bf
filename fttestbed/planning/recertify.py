"""Re-certifying a loaded plan's content in the world it is to run in (issue 20, item 2).

A digest says "made for these inputs"; it proves nothing about the content: anyone can edit
a plan.json and recompute its digests. So a plan read from a file or a dict is trusted
(``Plan.surface_certified``: the escapes may skip their runtime end checks) only after its
content passed the checks the planner's builder made when it built it, in the scene and for
the goal pose it will run with (:func:`certification_failure`):

1. every γ_g sample on the goal pose (POSE_TOL) and free at the margin, every surface path
   from θ_s to the goal pose;
2. the joint lists consistent with the measures and the hyperplane hits (critical = the
   measures' critical joints minus the coincident ones, each coincident joint in H_i(θ_s)
   along γ_g (``necessary.in_hyperplane``), each other tolerant joint's H_i(θ_s) crossing
   γ_g (``necessary.crossings``) at the end of a surface path);
3. the nominal path, then every other surface path, certified as a polyline at the margin
   and every surface triangle certified (``collision.certify.certified_polyline``,
   ``surface.certify_triangles``: the builder's bound, the one home of it).

Memoized per (content digest, world digest) in this process: a plan is re-certified once
wherever it is loaded (CLI, API, env, audit, campaign workers).
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Mapping, Sequence
from dataclasses import fields
from typing import Any

import numpy as np

from ..collision.certify import polyline_segments
from ..collision.scene import Scene, Sphere
from ..digest import array_sha256, file_sha256, sha256_of
from ..errors import first_line
from ..kinematics.pose import Pose
from ..kinematics.robot import Robot
from .measures import CRITICAL_EXCURSION
from .necessary import crossings, in_hyperplane
from .plan_record import PlanRecord
from .surface import certify_triangles, grid_triangles

#: Largest position error [m] and orientation error [rad] of θ_s, γ_g and path end points.
POSE_TOL = 1e-6
#: Largest |first row of a surface path - θ_s| [rad].
CONFIG_TOL = 1e-9
#: Largest |θ_i - θ_si| [rad] of the surface path end that holds a tolerant joint's hyperplane hit.
HIT_TOL = 1e-6
#: Verdicts kept in the in-process memo (least recently used dropped first).
MEMO_SIZE = 64

MSG_NOT_CERTIFIED = "{where}: the plan's content is not certified in {world}: {what}"

_MEMO: OrderedDict[tuple[str, str], str | None] = OrderedDict()


def world_digest(robot: Robot, obstacles: Sequence[Sphere], margin: float, self_collision: bool, floor: bool,
                 goal: Pose) -> str:
    """sha256 of what a certification depends on: the robot (name, task, tool site, the model
    file's content), the obstacles, margin [m] and flags, and the goal pose."""
    return sha256_of({
        "robot": [robot.name, int(robot.dof), robot.task, robot.tool_site, file_sha256(robot.path)],
        "obstacles": [o.to_dict() for o in obstacles],
        "margin": float(margin), "self_collision": bool(self_collision), "floor": bool(floor),
        "goal": [np.asarray(goal.position, dtype=float).tolist(), np.asarray(goal.rotation, dtype=float).tolist()],
    })


def record_digest(record: PlanRecord) -> str:
    """sha256 of a record's whole content: its arrays' bytes (``digest.array_sha256``) and the
    canonical JSON of its other fields; as the plan.json content digest, but without encoding
    the arrays as JSON text (a memo lookup then costs milliseconds)."""
    parts: dict[str, Any] = {}
    for f in fields(PlanRecord):
        v = getattr(record, f.name)
        if f.name == "timing_s":
            continue  # wall-clock times: not in plan.json, not content
        if isinstance(v, np.ndarray):
            parts[f.name] = array_sha256(v)
        elif f.name in ("manifold_start", "manifold_goal"):
            parts[f.name] = [array_sha256(m) for m in v]
        elif f.name == "robot_spec":
            parts[f.name] = [v.ref, v.tool_site, v.task, v.joint_limits]
        elif f.name in ("start_pose", "goal_pose"):
            parts[f.name] = [array_sha256(v.position), array_sha256(v.rotation)]
        elif f.name == "obstacles":
            parts[f.name] = [o.to_dict() for o in v]
        else:
            parts[f.name] = v
    return sha256_of(parts)


def scene_digest(scene: Scene, goal: Pose) -> str:
    """:func:`world_digest` of ``scene`` (its robot, obstacles, margin, flags) and ``goal``."""
    return world_digest(scene.robot, scene.obstacles, scene.margin, scene.self_collision, scene.floor, goal)


def _joint_lists(record: PlanRecord, robot: Robot) -> str | None:
    """Why the tolerant/critical/coincident lists disagree with the measures and hits, or None."""
    ts, gg = record.theta_s, record.gamma_g
    crit, tol, coin = set(record.critical_joints), set(record.tolerant_joints), set(record.coincident_joints)
    measures = record.measures if isinstance(record.measures, Mapping) else {}
    crit_all: set[int] = set()
    for part in ("goal", "start"):
        m = measures.get(part)
        if not isinstance(m, Mapping) or not isinstance(m.get("critical_joints"), (list, tuple)):
            return f"measures.{part}.critical_joints missing"
        crit_all |= {int(j) for j in m["critical_joints"]}
    ex = measures["goal"].get("excursion_rad")
    if not isinstance(ex, (list, tuple)) or len(ex) != record.dof:
        return "measures.goal.excursion_rad missing"
    for j in range(1, record.dof + 1):
        below = not (math.isfinite(float(ex[j - 1])) and float(ex[j - 1]) >= CRITICAL_EXCURSION)
        if below != (j in set(measures["goal"]["critical_joints"])):
            return f"joint {j}: goal excursion {float(ex[j - 1]):.3g} rad disagrees with measures' critical joints"
    if not coin <= tol or not coin <= crit_all:
        return f"coincident joints {sorted(coin)} must be tolerant joints critical by the measures"
    if crit != crit_all - coin:
        return f"critical joints {sorted(crit)} differ from the measures' {sorted(crit_all - coin)}"
    if (tol & crit_all) - coin:
        return f"joint {min((tol & crit_all) - coin)} is listed as tolerant but critical by the measures"
    ends = record.surface_paths[:, -1, :]
    for j in sorted(tol):
        i = j - 1
        if j in coin:
            if not in_hyperplane(robot, gg, i, float(ts[i])):
                return f"coincident joint {j}: gamma_g does not lie in H_{j}(theta_s)"
            continue
        if record.hyperplane_hits[i] is None or not crossings(gg, ts, i):
            return f"tolerant joint {j}: H_{j}(theta_s) does not cross gamma_g (eq. 6)"
        if np.abs(ends[:, i] - ts[i]).min() > HIT_TOL:
            return f"tolerant joint {j}: no surface path ends at its hyperplane hit"
    return None


def _polyline(scene: Scene, P: np.ndarray, cl: np.ndarray, margin: float) -> tuple[int, float] | None:
    """(segment, clearance [m]) of the first segment of P (T, dof) with per-geom clearances cl
    (T, G) not certified at ``margin`` (certify.polyline_segments, the builder's test), or None."""
    ok, cmin = polyline_segments(scene, P, margin, clear=cl)
    if ok.all():
        return None
    j = int(np.flatnonzero(~ok)[0])
    return j, float(cmin[j])


def _check(record: PlanRecord, scene: Scene, goal: Pose) -> str | None:
    """The first failing check of the module docstring, as text, or None."""
    robot, m = scene.robot, float(scene.margin)
    if record.dof != robot.dof or record.gamma_g.ndim != 2 or record.gamma_g.shape[1] != robot.dof:
        return f"gamma_g has shape {record.gamma_g.shape}, the robot {robot.dof} joints"
    for k, q in enumerate(record.gamma_g):
        pos, rot = robot.pose_errors(q, goal)
        if pos > POSE_TOL or rot > POSE_TOL:
            return f"gamma_g[{k}] is off the goal pose (position error {pos:.3g} m, orientation error {rot:.3g} rad)"
    cg = scene.clearance_many(record.gamma_g)
    if cg.min() < m:
        k = int(np.argmin(cg))
        return f"gamma_g[{k}] clearance {cg[k]:.4f} m < margin {m:.4f} m"
    for k, P in enumerate(record.surface_paths):
        err = float(np.abs(P[0] - record.theta_s).max())
        if err > CONFIG_TOL:
            return f"surface_paths[{k}] does not start at theta_s (off by {err:.3g} rad)"
        pos, rot = robot.pose_errors(P[-1], goal)
        if pos > POSE_TOL or rot > POSE_TOL:
            return (f"surface_paths[{k}] ends off the goal pose (position error {pos:.3g} m, "
                    f"orientation error {rot:.3g} rad)")
    try:
        why = _joint_lists(record, robot)
    except (TypeError, ValueError, AttributeError) as exc:  # measures edited into other types
        why = f"measures: malformed ({first_line(exc)})"
    if why is not None:
        return why
    P = record.surface_paths
    K, T, dof = P.shape
    V = P.reshape(K * T, dof)
    C = scene.clearance_geoms(V)
    order = [record.nominal_index] + [k for k in range(K) if k != record.nominal_index]
    for k in order:
        bad = _polyline(scene, P[k], C[k * T:(k + 1) * T], m)
        if bad is not None:
            name = f"nominal path (surface_paths[{k}])" if k == record.nominal_index else f"surface_paths[{k}]"
            return f"{name} segment {bad[0]}-{bad[0] + 1}: clearance {bad[1]:.4f} m < margin {m:.4f} m"
    ok_all, ok, _ = certify_triangles(scene, V, C, grid_triangles(K, T), m)
    if not ok_all:
        n = int(np.flatnonzero(~ok)[0])
        strip = n % ((K - 1) * (T - 1))
        k, j = divmod(strip, T - 1)
        return (f"surface triangle {n} (between surface_paths[{k}] and [{k + 1}], rows {j}-{j + 1}) is not "
                f"certified at margin {m:.4f} m")
    return None


def certification_failure(record: PlanRecord, scene: Scene, goal: Pose, where: str = "plan",
                          world: str = "its scene") -> str | None:
    """None if ``record``'s content is certified in ``scene`` for the goal pose ``goal``
    (module docstring), else the one-line reason ``MSG_NOT_CERTIFIED`` (naming ``where``,
    ``world`` and what failed: which path and segment or triangle, clearance vs margin).

    Memoized per (:func:`record_digest`, :func:`scene_digest`)."""
    key = (record_digest(record), scene_digest(scene, goal))
    if key in _MEMO:
        _MEMO.move_to_end(key)
        why = _MEMO[key]
    else:
        why = _check(record, scene, goal)
        _MEMO[key] = why
        while len(_MEMO) > MEMO_SIZE:
            _MEMO.popitem(last=False)
    return None if why is None else MSG_NOT_CERTIFIED.format(where=where, world=world, what=why)


def clear_memo() -> None:
    """Forget every memoized verdict (tests, benchmarks)."""
    _MEMO.clear()


__all__ = ["certification_failure", "record_digest", "world_digest", "scene_digest", "clear_memo", "POSE_TOL",
           "CONFIG_TOL", "HIT_TOL", "MEMO_SIZE", "MSG_NOT_CERTIFIED"]
