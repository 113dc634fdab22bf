"""The exhaustive per-instant check of a path (the paper's reference [14]): a tolerance map.

For each selected joint i and each of N instants t_k along a path (evenly in the path
parameter, both ends included; rows are joined by straight joint-space segments), the audit
decides whether the goal pose is still reachable with joint i locked at c = q_i(t_k),
without coming closer than the scenario's margin to an obstacle:

1. *Goal targets*: the points of the goal's self-motion manifolds (paper eq. 1) with
   θ_i = c on obstacle-free arcs (``SelfMotionManifold.free_arcs``): the crossings of each
   arc chord with the hyperplane H_i: θ_i = c (+ 2 pi n for an unlimited hinge), refined
   onto the goal pose by Newton with joint i fixed. An arc lying in H_i (e.g. the PA-10's
   joint 4, constant on every manifold of a pose, eq. 14) contributes its samples. None:
   status ``no_goal`` — no motion of the other joints can reach the goal.
2. Otherwise a path in the remaining joints from q(t_k) to any target is searched with
   OMPL (RRT-Connect by default) with certified motion edges (see
   :mod:`fttestbed.experiments.audit_ompl`), within ``time_limit`` per cell: ``reachable``
   with the escape path, or ``not_found`` when the time ran out. ``not_found`` is *not* a
   proof that no escape exists: the sampling planner may need longer. An instant that is
   itself closer than the margin to an obstacle is ``not_found`` too (no valid start).

This is what the failure surface makes unnecessary: the audit plans one path per joint and
instant, the planner one surface (``bench/baseline.py`` measures the ratio).
"""

from __future__ import annotations

import csv
import io
import json
import multiprocessing as mp
import os
import time
from dataclasses import dataclass
from pathlib import Path
from collections.abc import Sequence

import numpy as np

from ..digest import array_sha256
from ..errors import InputError, first_line
from ..kinematics.angles import TWO_PI
from ..kinematics.ik import newton_project
from ..planning.binding import scenario_digest
from .audit_ompl import OUTPUT_STEP_RAD, PLANNERS, plan_escape  # noqa: F401 (OUTPUT_STEP_RAD: re-exported)

#: Format tag of audit.json.
AUDIT_FORMAT = "fttestbed.audit/1"
#: Cell statuses, in map order.
STATUSES = ("reachable", "no_goal", "not_found")
#: Default OMPL budget per cell [s].
DEFAULT_TIME_LIMIT = 1.0
#: Default OMPL planner.
DEFAULT_PLANNER = "RRTConnect"
#: Max pose error of a path's first / last row from the start / goal pose ([m] and [rad]).
PATH_POSE_TOL = 1e-4
#: |θ_i - c| [rad] below which a manifold sample counts as lying in the hyperplane θ_i = c.
HIT_TOL = 1e-9
#: Max task residual of a goal target after the fixed-joint Newton refinement.
TARGET_TOL = 1e-10
#: Samples taken from an arc lying in the hyperplane (evenly spread).
IN_PLANE_SAMPLES = 16

#: path file: neither .npz nor .csv
MSG_PATH_SUFFIX = "{where}: unknown path file type {suffix!r}; valid: .npz (array 'qpos'), .csv (one row per sample)"
#: path file missing
MSG_PATH_MISSING = "{where}: no such path file"
#: npz without the qpos array
MSG_PATH_NO_QPOS = "{where}: no array 'qpos' in the npz file; found: {keys}"
#: unreadable npz / csv
MSG_PATH_UNREADABLE = "{where}: cannot read the path file ({error})"
#: wrong array shape
MSG_PATH_SHAPE = "{where}: expected joint positions of shape (T, {dof}) [rad] with T >= 2, got {shape}"
#: NaN or inf in the path
MSG_PATH_NOT_FINITE = "{where}: row {row} is not finite (NaN or inf): {values}"
#: first row off the start pose
MSG_PATH_START = ("{where}: does not start at the start pose: row 0 is {error:.3g} m/rad from it "
                  "(tolerance {tol:g})")
#: last row off the goal pose
MSG_PATH_GOAL = ("{where}: does not end at the goal pose: row {row} is {error:.3g} m/rad from it "
                 "(tolerance {tol:g})")
#: a row outside the enforced joint limits
MSG_PATH_LIMITS = ("{where}: row {row}: joint {joint} = {value:.6g} rad is outside its enforced limits "
                   "[{lo:.6g}, {hi:.6g}]")
#: a joint that the robot does not have
MSG_JOINT = "joints: {joint!r} is not a joint of {robot!r}; valid: 1..{dof}"
#: empty or repeated joints
MSG_JOINTS_LIST = "joints: expected distinct joint numbers 1..{dof}, got {value!r}"
#: bad instants
MSG_INSTANTS = "instants: expected an integer >= 2 or increasing values in [0, 1], got {value!r}"
#: bad time limit
MSG_TIME_LIMIT = "time_limit: must be > 0 [s], got {value!r}"
#: unknown planner
MSG_PLANNER = "planner: unknown {value!r}; valid: {valid}"
#: bad worker count
MSG_WORKERS = "workers: must be an integer >= 1, got {value!r}"
#: rng not a Generator
MSG_RNG = "rng: expected numpy.random.Generator, got {type}"
#: audit.json problems
MSG_AUDIT_FORMAT = "{where}: not a fttestbed audit (format field missing or not {fmt!r})"
MSG_AUDIT_FIELD = "{where}: missing or malformed field {field!r}"


# ----------------------------------------------------------------------------- result
@dataclass(frozen=True)
class AuditResult:
    """A failure-tolerance map of a path: one status per (selected joint, instant)."""

    joints: tuple[int, ...]
    """Audited joints, 1-based."""
    instants: np.ndarray
    """(N,) path parameters t_k in [0, 1] (0 = first row, 1 = last row)."""
    configs: np.ndarray
    """(N, dof) q(t_k) [rad]: the configuration at which the joint locks."""
    status: tuple[tuple[str, ...], ...]
    """Per joint (as ``joints``), N statuses from STATUSES."""
    paths: dict
    """(joint 1-based, k 0-based instant index) -> (M, dof) escape path [rad] of each
    reachable cell: row 0 is configs[k] exactly, the joint constant, the last row on the
    goal pose."""
    cell_time_s: np.ndarray
    """(len(joints), N) wall time per cell [s] (goal targets + OMPL search)."""
    total_time_s: float
    """Wall time of the whole audit [s] (goal manifolds included)."""
    planner: str
    """OMPL planner name."""
    time_limit_s: float
    """OMPL budget per cell [s]."""
    scenario_digest: str
    """sha256 of the scenario's canonical JSON (``scenario_digest``)."""
    path_digest: str
    """sha256 of the audited (T, dof) path (``path_digest``)."""

    def counts(self) -> dict[int, dict[str, int]]:
        """joint (1-based) -> {status: number of instants}."""
        return {j: {s: row.count(s) for s in STATUSES} for j, row in zip(self.joints, self.status)}

    def cells(self, status: str) -> list[tuple[int, int]]:
        """(joint 1-based, k) of every cell with ``status``."""
        return [(j, k) for j, row in zip(self.joints, self.status) for k, s in enumerate(row) if s == status]

    def to_dict(self) -> dict:
        """audit.json content (format ``fttestbed.audit/1``)."""
        return {
            "format": AUDIT_FORMAT,
            "joints": list(self.joints),
            "instants": self.instants.tolist(),
            "configs": self.configs.tolist(),
            "status": [list(row) for row in self.status],
            "paths": {f"{j},{k}": P.tolist() for (j, k), P in sorted(self.paths.items())},
            "time_s": {"cells": self.cell_time_s.tolist(), "total": self.total_time_s},
            "planner": self.planner,
            "time_limit_s": self.time_limit_s,
            "scenario_digest": self.scenario_digest,
            "path_digest": self.path_digest,
        }

    @classmethod
    def from_dict(cls, d: dict, where: str = "audit") -> AuditResult:
        """Parse ``to_dict`` output (InputError naming the field on bad data)."""
        if not isinstance(d, dict) or d.get("format") != AUDIT_FORMAT:
            raise InputError(MSG_AUDIT_FORMAT.format(where=where, fmt=AUDIT_FORMAT))
        field = "joints"
        try:
            joints = tuple(int(j) for j in d["joints"])
            field = "instants"
            instants = np.asarray(d["instants"], dtype=float).reshape(-1)
            field = "configs"
            configs = np.asarray(d["configs"], dtype=float)
            if configs.ndim != 2 or len(configs) != len(instants):
                raise ValueError
            field = "status"
            status = tuple(tuple(str(s) for s in row) for row in d["status"])
            if len(status) != len(joints) or any(len(r) != len(instants) or set(r) - set(STATUSES) for r in status):
                raise ValueError
            field = "paths"
            paths = {}
            for key, P in d["paths"].items():
                j, k = (int(x) for x in key.split(","))
                paths[(j, k)] = np.asarray(P, dtype=float)
            field = "time_s"
            cell_t = np.asarray(d["time_s"]["cells"], dtype=float)
            total = float(d["time_s"]["total"])
            field = "planner"
            return cls(joints, instants, configs, status, paths, cell_t, total, str(d["planner"]),
                       float(d["time_limit_s"]), str(d["scenario_digest"]), str(d["path_digest"]))
        except (KeyError, TypeError, ValueError, AttributeError):
            raise InputError(MSG_AUDIT_FIELD.format(where=where, field=field)) from None

    def save(self, path: str | os.PathLike) -> Path:
        """Write audit.json atomically."""
        from ..io import atomic_write

        return atomic_write(path, json.dumps(self.to_dict()))

    def table(self, width: int = 72) -> str:
        """Text map: one line per joint, one character per instant (``#`` reachable, ``x``
        no_goal, ``?`` not_found), then the counts. More than ``width`` instants are shown
        in bins (worst status of the bin: ``x`` over ``?`` over ``#``)."""
        n = len(self.instants)
        bins = np.array_split(np.arange(n), min(n, width)) if n else []
        mark = {"reachable": "#", "no_goal": "x", "not_found": "?"}
        rank = {"reachable": 0, "not_found": 1, "no_goal": 2}
        lines = [f"audit: {len(self.joints)} joints x {n} instants, planner {self.planner}, "
                 f"{self.time_limit_s:g} s per cell, {self.total_time_s:.1f} s in total",
                 "      t=0" + " " * max(0, len(bins) - 6) + "t=1   reach  no_goal  not_found"]
        for j, row in zip(self.joints, self.status):
            chars = "".join(mark[max((row[k] for k in b), key=rank.__getitem__)] for b in bins)
            c = {s: row.count(s) for s in STATUSES}
            lines.append(f"  J{j:<2} {chars}  {c['reachable']:5d} {c['no_goal']:8d} {c['not_found']:10d}")
        lines.append("  # reachable, x no_goal, ? not_found (OMPL ran out of time: not a proof of impossibility)")
        return "\n".join(lines)

    def plot(self, path: str | os.PathLike) -> Path:
        """Draw the map (joints x instants, coloured by status) to an image file, atomically."""
        import matplotlib

        matplotlib.use("Agg")
        from matplotlib import pyplot as plt
        from matplotlib.colors import BoundaryNorm, ListedColormap
        from matplotlib.patches import Patch

        from ..io import atomic_write

        path = Path(path)
        colours = ["#2ca02c", "#d62728", "#ff7f0e"]
        grid = np.array([[STATUSES.index(s) for s in row] for row in self.status], dtype=float)
        n = len(self.instants)
        fig, ax = plt.subplots(figsize=(9.0, 0.4 * len(self.joints) + 1.4), dpi=120)
        edges = _cell_edges(self.instants)
        ax.pcolormesh(edges, np.arange(len(self.joints) + 1) + 0.5, grid,
                      cmap=ListedColormap(colours), norm=BoundaryNorm([-0.5, 0.5, 1.5, 2.5], 3),
                      edgecolors="white", linewidth=0.3 if n <= 80 else 0.0)
        ax.set_yticks(np.arange(1, len(self.joints) + 1), [f"joint {j}" for j in self.joints])
        ax.set_ylim(len(self.joints) + 0.5, 0.5)
        ax.set_xlim(0.0, 1.0)
        ax.set_xlabel("path parameter t (0 = start, 1 = goal)")
        ax.set_title(f"Failure-tolerance map: goal still reachable with the joint locked at q(t)?\n"
                     f"{n} instants, OMPL {self.planner}, {self.time_limit_s:g} s per cell", fontsize=9)
        c = {s: sum(r.count(s) for r in self.status) for s in STATUSES}
        ax.legend(handles=[Patch(color=col, label=f"{s} ({c[s]})") for col, s in zip(colours, STATUSES)],
                  loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
        fig.tight_layout()
        buf = io.BytesIO()
        fmt = path.suffix.lstrip(".").lower() or "png"
        fig.savefig(buf, format=fmt, bbox_inches="tight")
        plt.close(fig)
        return atomic_write(path, buf.getvalue())


def _cell_edges(t: np.ndarray) -> np.ndarray:
    """(N+1,) x edges of the map's cells around the instants (midpoints, clipped to [0, 1])."""
    if len(t) == 1:
        return np.array([0.0, 1.0])
    mid = 0.5 * (t[1:] + t[:-1])
    return np.concatenate([[0.0], mid, [1.0]])


# ----------------------------------------------------------------------------- inputs
def path_digest(Q: np.ndarray) -> str:
    """``"sha256:<hex>"`` of a ``(T, dof)`` path (:func:`fttestbed.digest.array_sha256`)."""
    return array_sha256(Q)


def load_path(path: str | os.PathLike, dof: int | None = None) -> np.ndarray:
    """Read a path file: ``.npz`` with array ``qpos`` or ``.csv`` rows, (T, dof) [rad].

    CSV: one row per sample, values separated by commas; lines starting with ``#`` and a
    non-numeric header line are skipped. Checks the shape (against ``dof`` if given) and
    finiteness; pose checks need the scenario (``check_path``).
    """
    p = Path(path)
    where = str(p)
    suffix = p.suffix.lower()
    if suffix not in (".npz", ".csv"):
        raise InputError(MSG_PATH_SUFFIX.format(where=where, suffix=p.suffix))
    if not p.is_file():
        raise InputError(MSG_PATH_MISSING.format(where=where))
    if suffix == ".npz":
        try:
            with np.load(p, allow_pickle=False) as z:
                if "qpos" not in z.files:
                    raise InputError(MSG_PATH_NO_QPOS.format(where=where, keys=", ".join(z.files) or "none"))
                Q = np.asarray(z["qpos"])
        except InputError:
            raise
        except Exception as exc:  # zipfile / pickle / format errors
            raise InputError(MSG_PATH_UNREADABLE.format(where=where, error=first_line(exc))) from None
    else:
        rows = []
        try:
            with open(p, newline="") as fh:
                for n, rec in enumerate(csv.reader(fh)):
                    cells = [x.strip() for x in rec]
                    if not cells or all(not x for x in cells) or cells[0].startswith("#"):
                        continue
                    try:
                        rows.append([float(x) for x in cells])
                    except ValueError:
                        if rows or n > 0:
                            raise InputError(MSG_PATH_UNREADABLE.format(
                                where=where, error=f"line {n + 1}: not numbers: {','.join(cells)[:60]!r}")) from None
        except UnicodeDecodeError as exc:
            raise InputError(MSG_PATH_UNREADABLE.format(where=where, error=first_line(exc))) from None
        widths = {len(r) for r in rows}
        if len(widths) > 1:
            raise InputError(MSG_PATH_SHAPE.format(where=where, dof=dof if dof else "dof",
                                                   shape=f"rows of {sorted(widths)} values"))
        Q = np.array(rows, dtype=float) if rows else np.zeros((0, dof or 0))
    return _check_array(Q, dof, where)


def _check_array(Q: object, dof: int | None, where: str) -> np.ndarray:
    try:
        arr = np.asarray(Q, dtype=float)
    except (TypeError, ValueError):
        raise InputError(MSG_PATH_SHAPE.format(where=where, dof=dof or "dof", shape="non-numeric data")) from None
    if arr.ndim != 2 or len(arr) < 2 or (dof is not None and arr.shape[1] != dof):
        raise InputError(MSG_PATH_SHAPE.format(where=where, dof=dof or "dof", shape=arr.shape))
    bad = np.flatnonzero(~np.all(np.isfinite(arr), axis=1))
    if len(bad):
        r = int(bad[0])
        raise InputError(MSG_PATH_NOT_FINITE.format(where=where, row=r, values=arr[r].tolist()))
    return arr


def check_path(scenario, Q: object, where: str = "path") -> np.ndarray:
    """Validate a path (T, dof) [rad] against the scenario: shape, finite, enforced limits,
    first row on the start pose and last row on the goal pose (within PATH_POSE_TOL)."""
    robot = scenario.robot
    Q = _check_array(Q, robot.dof, where)
    if robot.enforced.any():
        lo, hi = robot.limits[:, 0], robot.limits[:, 1]
        out = robot.enforced & ((Q < lo - 1e-9) | (Q > hi + 1e-9))
        if out.any():
            r, j = (int(x) for x in np.argwhere(out)[0])
            raise InputError(MSG_PATH_LIMITS.format(where=where, row=r, joint=j + 1, value=Q[r, j],
                                                    lo=lo[j], hi=hi[j]))
    err0 = max(robot.pose_errors(Q[0], scenario.start_tool_pose()))
    if err0 > PATH_POSE_TOL:
        raise InputError(MSG_PATH_START.format(where=where, error=err0, tol=PATH_POSE_TOL))
    err1 = max(robot.pose_errors(Q[-1], scenario.goal_pose))
    if err1 > PATH_POSE_TOL:
        raise InputError(MSG_PATH_GOAL.format(where=where, row=len(Q) - 1, error=err1, tol=PATH_POSE_TOL))
    return Q


def parse_joints(joints: object, robot) -> tuple[int, ...]:
    """1-based joint list (None: all joints), validated against the robot."""
    if joints is None:
        return tuple(range(1, robot.dof + 1))
    if isinstance(joints, (int, np.integer)) and not isinstance(joints, bool):
        joints = [joints]
    try:
        items = list(joints)  # type: ignore[arg-type]
    except TypeError:
        raise InputError(MSG_JOINTS_LIST.format(dof=robot.dof, value=joints)) from None
    for j in items:
        if isinstance(j, bool) or not isinstance(j, (int, np.integer)) or not 1 <= int(j) <= robot.dof:
            raise InputError(MSG_JOINT.format(joint=j, robot=robot.name, dof=robot.dof))
    if not items or len(set(int(j) for j in items)) != len(items):
        raise InputError(MSG_JOINTS_LIST.format(dof=robot.dof, value=items))
    return tuple(int(j) for j in items)


def instants_of(instants: object, T: int) -> np.ndarray:
    """(N,) path parameters: N evenly spaced in [0, 1] for an integer N >= 2 (None: the path's
    T samples), or the given increasing values in [0, 1]."""
    if instants is None:
        return np.linspace(0.0, 1.0, T)
    if isinstance(instants, (int, np.integer)) and not isinstance(instants, bool):
        if int(instants) < 2:
            raise InputError(MSG_INSTANTS.format(value=instants))
        return np.linspace(0.0, 1.0, int(instants))
    try:
        t = np.asarray(instants, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InputError(MSG_INSTANTS.format(value=instants)) from None
    if len(t) < 1 or not np.all(np.isfinite(t)) or t.min() < 0 or t.max() > 1 or np.any(np.diff(t) <= 0):
        raise InputError(MSG_INSTANTS.format(value=instants))
    return t


def configs_at(Q: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(N, dof) configurations at path parameters t: rows joined by straight segments.

    t = k / (T - 1) is row k exactly."""
    T = len(Q)
    x = np.asarray(t) * (T - 1)
    k = np.minimum(np.floor(x).astype(int), T - 2)
    s = (x - k)[:, None]
    out = Q[k] * (1.0 - s) + Q[k + 1] * s
    exact = np.isclose(x, np.round(x), rtol=0, atol=1e-12)
    out[exact] = Q[np.round(x[exact]).astype(int)]
    return out


# ----------------------------------------------------------------------------- goal targets
def goal_targets(robot, scene, arcs: Sequence[np.ndarray], joint0: int, value: float, pose) -> np.ndarray:
    """(n, dof) goal targets with joint ``joint0`` (0-based) locked at ``value`` [rad].

    Every crossing of a free-arc chord with θ_i = value (+ 2 pi n on an unlimited hinge) is
    refined onto ``pose`` by Newton with joint i fixed; it is kept if the residual is below
    TARGET_TOL, it stays within the enforced limits and keeps the scene's margin. Joint i
    of every target is ``value`` exactly (the 2 pi shift is undone). Chords lying in the
    hyperplane (both ends within HIT_TOL) give up to IN_PLANE_SAMPLES samples of the run.
    """
    i = int(joint0)
    c = float(value)
    wrap = bool(robot.wraps[i])
    raw: list[np.ndarray] = []
    for arc in arcs:
        x = arc[:, i]
        lo_n, hi_n = (int(np.floor((x.min() - c) / TWO_PI)) - 1, int(np.ceil((x.max() - c) / TWO_PI)) + 1) if wrap else (0, 0)
        for n in range(lo_n, hi_n + 1):
            v = c + TWO_PI * n
            d = x - v
            near = np.abs(d) <= HIT_TOL
            # runs of samples in the plane
            if near.any():
                idx = np.flatnonzero(near)
                runs = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
                for run in runs:
                    pick = run if len(run) <= IN_PLANE_SAMPLES else run[np.linspace(0, len(run) - 1, IN_PLANE_SAMPLES).round().astype(int)]
                    for k in pick:
                        q = arc[k].copy()
                        q[i] = v
                        raw.append(q)
            # strict sign changes between samples not in the plane
            s = np.sign(d)
            cross = np.flatnonzero((s[:-1] * s[1:] < 0) & ~near[:-1] & ~near[1:])
            for k in cross:
                a, b = arc[k], arc[k + 1]
                u = d[k] / (d[k] - d[k + 1])
                q = a + u * (b - a)
                q[i] = v
                raw.append(q)
    out: list[np.ndarray] = []
    lo, hi = robot.limits[:, 0], robot.limits[:, 1]
    for q in raw:
        qr, res, _ = newton_project(robot, q, pose, tol=1e-12, max_iter=30, fixed=i)
        if not res < TARGET_TOL or np.abs(qr - q).max() > 0.5:
            continue
        qr[i] = c
        if np.any(robot.enforced & ((qr < lo) | (qr > hi))):
            continue
        if any(np.abs(robot.wrap_delta(qr - o)).max() < 1e-9 for o in out):
            continue
        if scene.clearance(qr) < scene.margin:
            continue
        if scene.self_collision and scene.in_collision(qr):
            continue
        out.append(qr)
    return np.array(out).reshape(-1, robot.dof)


# ----------------------------------------------------------------------------- workers
_WORKER: dict = {}


def _init_worker(scenario_dict: dict) -> None:
    from ..scenario.format import scenario_from_dict

    _WORKER.clear()
    _WORKER["scene"] = scenario_from_dict(scenario_dict).scene()


def _run_cell(job: tuple) -> tuple:
    key, q0, joint0, targets, seed, time_limit, planner = job
    res = plan_escape(_WORKER["scene"], q0, joint0, targets, seed, time_limit, planner)
    return key, res.path, res.time_s


# ----------------------------------------------------------------------------- audit
def audit(
    scenario,
    path,
    instants: int | Sequence[float] | None = None,
    joints: Sequence[int] | None = None,
    time_limit: float = DEFAULT_TIME_LIMIT,
    planner: str = DEFAULT_PLANNER,
    rng: np.random.Generator | None = None,
    workers: int = 1,
) -> AuditResult:
    """Audit a path: for each joint and instant, is the goal reachable with that joint locked?

    Args:
      scenario: a ``Scenario`` or the path of a scenario TOML file.
      path: (T, dof) joint positions [rad], a ``Plan`` (its nominal path) or a path file
        (``.npz`` with ``qpos``, or ``.csv``). Its first row must be on the start pose and
        its last row on the goal pose.
      instants: N evenly spaced instants (both ends included), explicit path parameters in
        [0, 1], or None for the path's own T samples.
      joints: 1-based joints to audit (None: all).
      time_limit: OMPL budget per cell [s].
      planner: OMPL geometric planner, one of PLANNERS.
      rng: the Generator for the goal-manifold discovery and the per-cell OMPL seeds
        (None: ``default_rng(scenario.planner.seed)``).
      workers: processes for the OMPL cells; the result does not depend on it (except
        through the time limit).
    """
    from ..planning.manifolds import self_motion_manifolds
    from ..scenario.format import Scenario, load_scenario

    t_start = time.perf_counter()
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    robot = scenario.robot
    sel = parse_joints(joints, robot)
    if isinstance(time_limit, bool) or not isinstance(time_limit, (int, float, np.number)) \
            or not np.isfinite(time_limit) or time_limit <= 0:
        raise InputError(MSG_TIME_LIMIT.format(value=time_limit))
    if planner not in PLANNERS:
        raise InputError(MSG_PLANNER.format(value=planner, valid=", ".join(PLANNERS)))
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise InputError(MSG_WORKERS.format(value=workers))
    if isinstance(path, (str, os.PathLike)):
        Q = check_path(scenario, load_path(path, robot.dof), str(path))
    else:
        Q = check_path(scenario, getattr(path, "nominal_path", path), "path")
    t = instants_of(instants, len(Q))
    opts = scenario.planner
    if rng is None:
        rng = np.random.default_rng(opts.seed)
    if not isinstance(rng, np.random.Generator):
        raise InputError(MSG_RNG.format(type=type(rng).__name__))
    manifold_rng, cell_rng = rng.spawn(2)
    seeds = cell_rng.integers(1, 2**31 - 1, size=(len(sel), len(t)))

    from ompl import util as ou

    level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_NONE)  # RNG.setSeed per cell logs an error after the first seed
    scene = scenario.scene()
    try:
        goal = scenario.goal_pose
        manifolds = self_motion_manifolds(robot, goal, manifold_rng, n_seeds=opts.ik_seeds, gap=opts.manifold_gap_rad)
        arcs = [a for m in manifolds for a in m.free_arcs(scene)]
        configs = configs_at(Q, t)
        status = [["no_goal"] * len(t) for _ in sel]
        cell_t = np.zeros((len(sel), len(t)))
        jobs = []
        for a, joint in enumerate(sel):
            i = joint - 1
            for k, q in enumerate(configs):
                t0 = time.perf_counter()
                targets = goal_targets(robot, scene, arcs, i, q[i], goal)
                cell_t[a, k] = time.perf_counter() - t0
                if len(targets):
                    jobs.append(((a, k), q, i, targets, int(seeds[a, k]), float(time_limit), planner))
        paths = {}
        for (a, k), P, dt in _run_jobs(scenario, scene, jobs, int(workers)):
            cell_t[a, k] += dt
            if P is None:
                status[a][k] = "not_found"
            else:
                status[a][k] = "reachable"
                paths[(sel[a], k)] = P
    finally:
        ou.setLogLevel(level)
    return AuditResult(
        joints=sel,
        instants=t,
        configs=configs,
        status=tuple(tuple(r) for r in status),
        paths=paths,
        cell_time_s=cell_t,
        total_time_s=time.perf_counter() - t_start,
        planner=planner,
        time_limit_s=float(time_limit),
        scenario_digest=scenario_digest(scenario),
        path_digest=path_digest(Q),
    )


def _run_jobs(scenario, scene, jobs: list, workers: int):
    """Yield (key, path or None, time [s]) of each OMPL cell, in any order."""
    if workers == 1 or len(jobs) <= 1:
        for key, q0, i, targets, seed, tl, planner in jobs:
            res = plan_escape(scene, q0, i, targets, seed, tl, planner)
            yield key, res.path, res.time_s
        return
    # a forkserver, not fork: forking the caller can deadlock a child on a lock held by one of
    # MuJoCo's batch threads (as in the campaign pool)
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(["fttestbed.experiments.audit"])
    with ctx.Pool(min(workers, len(jobs)), initializer=_init_worker, initargs=(scenario.to_dict(),)) as pool:
        yield from pool.imap_unordered(_run_cell, jobs, chunksize=max(1, len(jobs) // (8 * workers)))


__all__ = [
    "AuditResult",
    "audit",
    "load_path",
    "check_path",
    "goal_targets",
    "configs_at",
    "instants_of",
    "parse_joints",
    "path_digest",
    "AUDIT_FORMAT",
    "STATUSES",
    "PATH_POSE_TOL",
    "DEFAULT_TIME_LIMIT",
    "DEFAULT_PLANNER",
]
