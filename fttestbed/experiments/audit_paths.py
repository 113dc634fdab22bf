"""The audited path: reading path files (.npz / .csv), checking a path against a scenario,
its digest, and the configurations at the audit's instants.

A path is (T, dof) joint positions [rad], rows joined by straight joint-space segments; the
audit's instants are path parameters t in [0, 1] (t = k / (T - 1) is row k exactly). Why a
module of its own: the file formats and their one-line errors (``MSG_PATH_*``: missing file,
unknown suffix, no ``qpos`` array, unreadable, wrong shape, not finite, off the start or goal
pose, outside the enforced limits) are the audit's input contract, shared by the API and
``fttestbed audit --path``. Limits are checked with the one rule of the robot
(``Robot.outside_limits``), the path digest is ``digest.array_sha256`` ("sha256:<hex>").
"""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

from ..digest import array_sha256
from ..errors import InputError, first_line

#: Max pose error of a path's first / last row from the start / goal pose ([m] and [rad]).
PATH_POSE_TOL = 1e-4
#: Slack [rad] of a path row's enforced limits (a saved path may round its values).
PATH_LIMIT_TOL = 1e-9
#: bad instants
MSG_INSTANTS = "instants: expected an integer >= 2 or increasing values in [0, 1], got {value!r}"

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
    out = robot.outside_limits(Q, tol=PATH_LIMIT_TOL)
    if out.any():
        r, j = (int(x) for x in np.argwhere(out)[0])
        lo, hi = robot.limits[j]
        raise InputError(MSG_PATH_LIMITS.format(where=where, row=r, joint=j + 1, value=Q[r, j], lo=lo, hi=hi))
    err0 = max(robot.pose_errors(Q[0], scenario.start_tool_pose()))
    if err0 > PATH_POSE_TOL:
        raise InputError(MSG_PATH_START.format(where=where, error=err0, tol=PATH_POSE_TOL))
    err1 = max(robot.pose_errors(Q[-1], scenario.goal_pose))
    if err1 > PATH_POSE_TOL:
        raise InputError(MSG_PATH_GOAL.format(where=where, row=len(Q) - 1, error=err1, tol=PATH_POSE_TOL))
    return Q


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


__all__ = ["load_path", "check_path", "path_digest", "instants_of", "configs_at", "PATH_POSE_TOL",
           "PATH_LIMIT_TOL", "MSG_PATH_SUFFIX", "MSG_PATH_MISSING", "MSG_PATH_NO_QPOS", "MSG_PATH_UNREADABLE",
           "MSG_PATH_SHAPE", "MSG_PATH_NOT_FINITE", "MSG_PATH_START", "MSG_PATH_GOAL", "MSG_PATH_LIMITS",
           "MSG_INSTANTS"]
