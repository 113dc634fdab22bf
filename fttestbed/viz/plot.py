"""Configuration-space pictures: the failure surface (paper Figs. 1 and 4) and manifolds.

``plot_failure_surface`` draws a plan's failure surface S as a web of paths: the monotonic
surface paths from theta_s to gamma_g (thin) and straight-line connections between
neighbouring paths at equal path parameters, with the portions of the goal (bold) and start
(thin) self-motion manifolds, gamma_g with its end points "0" and "1", the points where the
failure hyperplanes H_i(theta_s) cross gamma_g, and theta_s. For a 7-DOF arm the panels are
the paper's joint-pair projections (1, 3), (2, 7), (5, 6) (Fig. 4); for a 3-DOF arm the 3-D
C-space picture of Fig. 1 with the failure planes through theta_s and the failure cube.
Angles are in radians and translated to theta_s (theta - theta_s, wrapped to (-pi, pi]).

Matplotlib is used through its Agg canvas (no display, no pyplot state); files are written
atomically (temporary file + ``os.replace``).
"""

from __future__ import annotations

import io as _io
import itertools
import os
import zipfile
from pathlib import Path
from typing import Any, NamedTuple
from collections.abc import Mapping, Sequence

import numpy as np

from ..errors import InputError, RobotError, first_line
from ..io import atomic_write, read_capped
from ..kinematics.robot import RobotSpec
from ..planning.plan_record import PlanRecord

#: The paper's Fig. 4 projections (1-based joint pairs) for the 7-DOF PA-10.
PAPER_PAIRS = ((1, 3), (2, 7), (5, 6))
#: Output formats matplotlib writes.
FORMATS = (".png", ".pdf", ".svg")
#: Straight-line connections drawn between neighbouring paths, at this many equal path
#: parameters strictly between theta_s (0) and gamma_g (1).
CONNECTIONS = 5
#: Room around the failure surface in each panel, as a fraction of the largest span.
PAD = 0.25
DPI = 130

MSG_PLAN_TYPE = "plan: expected a Plan, a PlanRecord or a plan.json dict, got {type}"
MSG_TRAJ_FILE = "trajectory: no such file {path!r}"
MSG_TRAJ_KEYS = "trajectory: {path!r} is not a trajectory .npz (needs time, qpos, fail_joint, fail_time; has {keys})"
MSG_TRAJ_SHAPE = "trajectory: qpos must be (T, dof) with T = len(time) = {n}, got {shape}"

#: matplotlib metadata that would make the same figure differ between runs (or versions).
_METADATA = {
    ".png": {"Software": None},
    ".pdf": {"Creator": None, "Producer": None, "CreationDate": None},
    ".svg": {"Creator": None, "Date": None},
}

_STYLE = {
    "path": dict(color="tab:blue", lw=0.6, alpha=0.75),
    "conn": dict(color="tab:blue", lw=0.4, alpha=0.45),
    "goal": dict(color="black", lw=2.6, solid_capstyle="round"),
    "start": dict(color="0.45", lw=1.0),
    "gamma": dict(color="tab:red", lw=1.8),
    "nominal": dict(color="navy", lw=1.6),
    "executed": dict(color="darkorange", lw=2.4, solid_capstyle="round"),
    "escape": dict(color="magenta", lw=2.4, solid_capstyle="round"),
}


class ExecutedPath(NamedTuple):
    """A simulated trial to overlay on the failure surface (``Outcome.save_trajectory`` npz)."""

    time: np.ndarray
    """(T,) sample times [s]."""
    qpos: np.ndarray
    """(T, dof) joint positions [rad]."""
    fail_joint: int
    """1-based locked joint, 0 for none."""
    fail_time: float
    """Lock time [s] (NaN for none)."""

    @property
    def lock_index(self) -> int | None:
        """First sample at or after the lock, or None without a failure."""
        if not self.fail_joint or not np.isfinite(self.fail_time):
            return None
        after = np.nonzero(self.time >= self.fail_time - 1e-12)[0]
        return int(after[0]) if len(after) else None


def load_trajectory(path: str | os.PathLike) -> ExecutedPath:
    """Read a trajectory .npz (time, qpos, fail_joint, fail_time) written by ``simulate --trajectory``."""
    p = Path(path)
    if not p.exists():
        raise InputError(MSG_TRAJ_FILE.format(path=str(p)))
    try:
        data = read_capped(p)  # a regular file, size-capped
    except OSError as exc:
        raise InputError(f"trajectory: {str(p)!r}: {exc.strerror}") from None
    try:
        with np.load(_io.BytesIO(data), allow_pickle=False) as z:
            keys = sorted(z.files)
            if not {"time", "qpos", "fail_joint", "fail_time"} <= set(keys):
                raise InputError(MSG_TRAJ_KEYS.format(path=str(p), keys=", ".join(keys) or "nothing"))
            t = np.asarray(z["time"], dtype=float).reshape(-1)
            q = np.asarray(z["qpos"], dtype=float)
            fj, ftime = int(z["fail_joint"]), float(z["fail_time"])
    except (OSError, ValueError, TypeError, KeyError, EOFError, zipfile.BadZipFile) as exc:
        raise InputError(f"trajectory: {str(p)!r} is not a .npz file ({first_line(exc)})") from None
    if q.ndim != 2 or len(q) != len(t) or len(t) == 0:
        raise InputError(MSG_TRAJ_SHAPE.format(n=len(t), shape=q.shape))
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(t))):
        raise InputError("trajectory: time and qpos must be finite (found NaN or inf)")
    return ExecutedPath(t, q, fj, ftime)


def _executed(value: Any) -> ExecutedPath | None:
    if value is None or isinstance(value, ExecutedPath):
        return value
    if isinstance(value, (str, os.PathLike)):
        return load_trajectory(value)
    try:  # an Outcome (time, qpos, fail_joint, fail_time)
        return ExecutedPath(np.asarray(value.time, float), np.asarray(value.qpos, float),
                            int(value.fail_joint or 0), float(value.fail_time))
    except (AttributeError, TypeError, ValueError):
        raise InputError("trajectory: expected a .npz path, an Outcome or an ExecutedPath, "
                         f"got {type(value).__name__}") from None


# ----------------------------------------------------------------------------- input
def _record(plan: Any):
    """The plan as a ``PlanRecord`` (a ``Plan`` is one); a plan.json dict goes through the one
    plan codec, ``PlanRecord.from_dict``."""
    if isinstance(plan, PlanRecord):
        return plan
    if isinstance(plan, Mapping):
        return PlanRecord.from_dict(plan, "plan")
    raise InputError(MSG_PLAN_TYPE.format(type=type(plan).__name__))


def _array(value: Any, name: str, shape_text: str) -> np.ndarray:
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a numeric array {shape_text}, got {type(value).__name__}") from None


def _curves(value: Any, dof: int, name: str) -> list[np.ndarray]:
    """A list of (N_i, dof) finite arrays from None, one (N, dof) array, (K, N, dof) or a list."""
    if value is None:
        return []
    if isinstance(value, np.ndarray):
        items = [value] if value.ndim == 2 else list(value) if value.ndim == 3 else None
        if items is None:
            raise InputError(f"{name}: expected (N, {dof}) arrays, got shape {value.shape}")
    else:
        items = list(value)
        if items and np.ndim(items[0]) == 1:  # a single curve given as a list of points
            items = [items]
    out = []
    for k, item in enumerate(items):
        a = _array(item, f"{name}[{k}]", f"(N, {dof})")
        if a.size == 0:
            continue
        if a.ndim != 2 or a.shape[1] != dof:
            raise InputError(f"{name}[{k}]: expected shape (N, {dof}), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise InputError(f"{name}[{k}]: must be finite (found NaN or inf)")
        out.append(a)
    return out


def default_pairs(dof: int) -> list[tuple[int, int]]:
    """The joint pairs (1-based) drawn when none are given: the paper's for 7 joints."""
    if dof == 7:
        return list(PAPER_PAIRS)
    if dof <= 4:
        return list(itertools.combinations(range(1, dof + 1), 2))
    return [(i, min(i + 1, dof)) if i < dof else (dof - 1, dof) for i in range(1, dof + 1, 2)]


def check_pairs(pairs: Any, dof: int) -> list[tuple[int, int]]:
    """Validate 1-based joint pairs; raise InputError naming the bad value and the valid joints."""
    if pairs is None:
        return default_pairs(dof)
    valid = f"valid joints: 1..{dof}"
    try:
        items = [tuple(p) for p in pairs]
    except TypeError:
        raise InputError(f"pairs: expected a list of (joint, joint) pairs, got {pairs!r}") from None
    if not items:
        raise InputError("pairs: expected at least one (joint, joint) pair")
    out = []
    for p in items:
        if len(p) != 2:
            raise InputError(f"pairs: {p!r} is not a (joint, joint) pair; {valid}")
        for j in p:
            if isinstance(j, bool) or not isinstance(j, (int, np.integer)) or not 1 <= int(j) <= dof:
                raise InputError(f"pairs: joint {j!r} in {tuple(p)!r} is not a joint of a {dof}-DOF robot; {valid}")
        if p[0] == p[1]:
            raise InputError(f"pairs: {tuple(p)!r} names joint {p[0]} twice; {valid}")
        out.append((int(p[0]), int(p[1])))
    return out


def _wrap(a: np.ndarray) -> np.ndarray:
    """Angles to (-pi, pi]."""
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


def _breaks(xy: np.ndarray, jump: float = np.pi) -> np.ndarray:
    """Insert NaN rows where consecutive points jump more than ``jump`` (a wrap-around)."""
    if len(xy) < 2:
        return xy
    cut = np.where(np.any(np.abs(np.diff(xy, axis=0)) > jump, axis=1))[0]
    if not len(cut):
        return xy
    return np.insert(xy, cut + 1, np.nan, axis=0)


def _limits_enforced(spec: RobotSpec) -> bool:
    """Whether the plan's robot enforces any joint limit: the spec's flag, or for the "model"
    mode the loaded model's (False when the model cannot be loaded here: every joint wraps)."""
    if isinstance(spec.joint_limits, bool):
        return spec.joint_limits
    try:
        return bool(spec.load().enforced.any())
    except (RobotError, OSError):
        return False


class _Surface:
    """The plan's arrays, translated to theta_s (and wrapped), ready to draw."""

    def __init__(self, plan: Any, wrap: bool, trajectory: ExecutedPath | None = None):
        rec = _record(plan)
        ts = np.asarray(rec.theta_s, dtype=float)
        if ts.ndim != 1 or len(ts) < 2 or not np.all(np.isfinite(ts)):
            raise InputError(f"theta_s: expected a finite (dof,) array [rad], got {np.round(ts, 6).tolist()}")
        dof = len(ts)
        self.dof = dof
        robot = getattr(rec, "robot", None)
        self.robot = str(getattr(robot, "name", None) or rec.robot_name or f"{dof}-DOF arm")
        self.theta_s = ts
        # joints whose offsets wrap at 2 pi: the robot's unlimited hinges when the plan
        # carries a Robot, none when its robot enforces joint limits, else all
        wraps = getattr(robot, "wraps", None)
        if wraps is None or np.shape(wraps) != (dof,):
            wraps = np.full(dof, not _limits_enforced(rec.robot_spec))
        self.wraps = np.asarray(wraps, dtype=bool) & bool(wrap)
        gamma = _curves(rec.gamma_g, dof, "gamma_g")
        self.gamma = gamma[0] if gamma else np.zeros((0, dof))
        self.gamma_u = np.asarray(rec.gamma_u, dtype=float).reshape(-1)
        if len(self.gamma) and len(self.gamma_u) != len(self.gamma):
            raise InputError(f"gamma_u: expected {len(self.gamma)} values (one per gamma_g point), "
                             f"got {len(self.gamma_u)}")
        h = [np.nan if v is None else float(v) for v in rec.hyperplane_hits]
        if len(h) != dof:
            raise InputError(f"hyperplane_hits: expected {dof} values (one per joint), got {len(h)}")
        self.hits = np.array(h)
        self.paths = _curves(rec.surface_paths, dof, "surface_paths")
        su = np.asarray(rec.surface_u, dtype=float).reshape(-1)
        order = np.arange(len(self.paths))
        if len(self.paths):
            if len(su) != len(self.paths):
                raise InputError(f"surface_u: expected {len(self.paths)} values (one per surface path), got {len(su)}")
            order = np.argsort(su, kind="stable")
        self.nominal = None
        if 0 <= int(rec.nominal_index) < len(self.paths):
            self.nominal = self.paths[int(rec.nominal_index)]
        self.paths = [self.paths[k] for k in order]
        self.start = _curves(list(rec.manifold_start), dof, "manifold_start")
        self.goal = _curves(list(rec.manifold_goal), dof, "manifold_goal")
        self.critical = [int(j) for j in rec.critical_joints]
        self.tolerant = [int(j) for j in rec.tolerant_joints]
        self.trajectory = None
        if trajectory is not None:
            if trajectory.qpos.shape[1] != dof:
                raise InputError(f"trajectory: qpos has {trajectory.qpos.shape[1]} joints, the plan {dof}")
            self.trajectory = trajectory

    def rel(self, curve: np.ndarray) -> np.ndarray:
        """theta - theta_s (wrapped on wrapping joints) of points (N, dof) [rad]."""
        d = np.asarray(curve, dtype=float) - self.theta_s
        d[..., self.wraps] = _wrap(d[..., self.wraps])
        return d

    def connections(self) -> list[np.ndarray]:
        """Straight segments (2, dof) between neighbouring paths at equal path parameters."""
        segs = []
        fractions = np.linspace(0.0, 1.0, CONNECTIONS + 2)[1:-1]
        for a, b in zip(self.paths[:-1], self.paths[1:]):
            for s in fractions:
                pa = a[int(round(s * (len(a) - 1)))]
                pb = b[int(round(s * (len(b) - 1)))]
                segs.append(np.vstack([pa, pb]))
        return segs

    def hit_points(self) -> list[tuple[int, np.ndarray]]:
        """(joint (1-based), point on gamma_g) where H_i(theta_s) crosses gamma_g."""
        out: list[tuple[int, np.ndarray]] = []
        if len(self.gamma) < 2:
            return out
        u = self.gamma_u
        order = np.argsort(u, kind="stable")
        for i, h in enumerate(self.hits):
            if np.isfinite(h):
                p = np.array([np.interp(h, u[order], self.gamma[order, k]) for k in range(self.dof)])
                out.append((i + 1, p))
        return out

    def core(self) -> np.ndarray:
        """Points that must be in view: theta_s, gamma_g and the surface paths (relative)."""
        parts = [np.zeros((1, self.dof))]
        if len(self.gamma):
            parts.append(self.rel(self.gamma))
        parts += [self.rel(p) for p in self.paths]
        if self.trajectory is not None:
            parts.append(self.rel(self.trajectory.qpos))
        return np.concatenate(parts)

    def everything(self) -> np.ndarray:
        return np.concatenate([self.core()] + [self.rel(c) for c in self.start + self.goal])


# ----------------------------------------------------------------------------- output
def new_figure(width: float, height: float):
    # matplotlib is heavy (~0.3 s): imported only when a figure is drawn, never by ``import fttestbed``
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=DPI)
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig, out_path: str | os.PathLike) -> str:
    path = Path(out_path)
    fmt = path.suffix.lower()
    if fmt not in FORMATS:
        raise InputError(f"out_path: {str(path)!r} must end in one of {', '.join(FORMATS)}")
    path.parent.mkdir(parents=True, exist_ok=True)
    buf = _io.BytesIO()
    from matplotlib import rc_context  # matplotlib: heavy, see new_figure

    with rc_context({"svg.hashsalt": "fttestbed"}):  # stable SVG ids: same bytes for the same figure
        fig.savefig(buf, format=fmt[1:], dpi=DPI, metadata=_METADATA[fmt])
    atomic_write(path, buf.getvalue())
    return str(path)


def check_output_path(out_path: str | os.PathLike) -> None:
    if Path(out_path).suffix.lower() not in FORMATS:
        raise InputError(f"out_path: {str(out_path)!r} must end in one of {', '.join(FORMATS)}")


def _limits(points: np.ndarray, pairs: list[tuple[int, int]], pad: float = PAD) -> tuple[list, float]:
    """Per-panel centres and one common half-width, so every panel has the same scale."""
    centres, span = [], 0.0
    for i, j in pairs:
        xy = points[:, [i - 1, j - 1]]
        lo, hi = np.nanmin(xy, axis=0), np.nanmax(xy, axis=0)
        centres.append(0.5 * (lo + hi))
        span = max(span, float(np.max(hi - lo)))
    span = max(span, 0.05)
    return centres, 0.5 * span * (1.0 + 2.0 * pad)


def _line2(ax, curve: np.ndarray, i: int, j: int, breaks: bool, **kw):
    xy = curve[:, [i - 1, j - 1]]
    if breaks:
        xy = _breaks(xy)
    return ax.plot(xy[:, 0], xy[:, 1], **kw)


def _line3(ax, curve: np.ndarray, breaks: bool, **kw):
    xyz = _breaks(curve) if breaks else curve
    return ax.plot(xyz[:, 0], xyz[:, 1], xyz[:, 2], **kw)


def _title(s: _Surface) -> str:
    crit = ", ".join(map(str, s.critical)) or "none"
    text = f"{s.robot}: failure surface, {len(s.paths)} paths; critical joints: {crit}"
    tr = s.trajectory
    if tr is not None:
        text += (f"; trial: joint {tr.fail_joint} locked at t = {tr.fail_time:.2f} s" if tr.lock_index is not None
                 else "; trial without failure")
    return text


def _trial_parts(s: _Surface, tr: ExecutedPath):
    """(nominal part, escape part or None, lock point or None, end point, joint) relative to theta_s."""
    q = s.rel(tr.qpos)
    k = tr.lock_index
    if k is None:
        return q, None, None, q[-1], 0
    return q[: k + 1], q[k:], q[k], q[-1], int(tr.fail_joint)


def _draw_trial2(ax, s: _Surface, tr: ExecutedPath, i: int, j: int, breaks: bool) -> None:
    before, after, lock, end, joint = _trial_parts(s, tr)
    _line2(ax, before, i, j, breaks, label="executed: nominal part", zorder=7, **_STYLE["executed"])
    if after is not None:
        _line2(ax, after, i, j, breaks, label=f"escape, $\\theta_{{{joint}}}$ locked", zorder=7, **_STYLE["escape"])
        ax.plot([lock[i - 1]], [lock[j - 1]], "s", color="red", mec="black", ms=8, zorder=8,
                label=f"lock: joint {joint}")
    ax.plot([end[i - 1]], [end[j - 1]], "*", color="gold", mec="black", ms=13, zorder=8, label="end of the trial")


def _panels(s: _Surface, pairs: list[tuple[int, int]], out_path) -> str:
    n = len(pairs)
    fig = new_figure(4.0 * n + 0.4, 4.9)
    axes = fig.subplots(1, n, squeeze=False)[0]
    core = s.core()
    view = core if len(core) > 1 else s.everything()
    centres, half = _limits(view, pairs)
    w = bool(s.wraps.any())
    conns = s.connections()
    hits = s.hit_points()
    for ax, (i, j), c in zip(axes, pairs, centres):
        for k, m in enumerate(s.start):
            _line2(ax, s.rel(m), i, j, w, label="$\\mathcal{M}_s$" if k == 0 else None, zorder=2, **_STYLE["start"])
        for k, m in enumerate(s.goal):
            _line2(ax, s.rel(m), i, j, w, label="$\\mathcal{M}_g$" if k == 0 else None, zorder=2, **_STYLE["goal"])
        for k, p in enumerate(s.paths):
            _line2(ax, s.rel(p), i, j, w, label="surface paths" if k == 0 else None, zorder=3, **_STYLE["path"])
        for k, seg in enumerate(conns):
            _line2(ax, s.rel(seg), i, j, False, label="connections" if k == 0 else None, zorder=3, **_STYLE["conn"])
        if s.nominal is not None:
            _line2(ax, s.rel(s.nominal), i, j, w, label="nominal path", zorder=3, **_STYLE["nominal"])
        if len(s.gamma):
            g = s.rel(s.gamma)
            _line2(ax, g, i, j, w, label="$\\gamma_g$", zorder=4, **_STYLE["gamma"])
            for label, idx in (("0", int(np.argmin(s.gamma_u))), ("1", int(np.argmax(s.gamma_u)))):
                x, y = g[idx, i - 1], g[idx, j - 1]
                ax.plot([x], [y], "o", color="tab:red", ms=4, zorder=5)
                ax.annotate(label, (x, y), xytext=(5, 5), textcoords="offset points", fontsize=11,
                            fontweight="bold", color="tab:red", zorder=6)
        for joint, p in hits:
            x, y = s.rel(p[None])[0, [i - 1, j - 1]]
            ax.plot([x], [y], "x", color="0.15", ms=5, mew=1.2, zorder=5)
            ax.annotate(f"H{joint}", (x, y), xytext=(-4, -11), textcoords="offset points", fontsize=7, color="0.15")
        if s.trajectory is not None:
            _draw_trial2(ax, s, s.trajectory, i, j, w)
        ax.plot([0], [0], "o", color="black", ms=6, zorder=6, label="$\\theta_s$")
        ax.annotate("$\\theta_s$", (0, 0), xytext=(6, -12), textcoords="offset points", fontsize=11, zorder=6)
        ax.axhline(0, color="0.7", lw=0.6, zorder=1)
        ax.axvline(0, color="0.7", lw=0.6, zorder=1)
        ax.set_xlim(c[0] - half, c[0] + half)
        ax.set_ylim(c[1] - half, c[1] + half)
        ax.set_aspect("equal")
        ax.set_xlabel(f"$\\theta_{{{i}}} - \\theta_{{s{i}}}$ [rad]")
        ax.set_ylabel(f"$\\theta_{{{j}}} - \\theta_{{s{j}}}$ [rad]")
        ax.set_title(f"joints {i} and {j}", fontsize=10)
        ax.tick_params(labelsize=8)
    handles, labels = axes[0].get_legend_handles_labels()
    rows = 1 if len(labels) <= 7 else 2
    fig.legend(handles, labels, loc="lower center", ncol=-(-len(labels) // rows), fontsize=8, frameon=False)
    fig.suptitle(_title(s), fontsize=11)
    fig.tight_layout(rect=(0, 0.06 + 0.05 * rows, 1, 0.95))
    return save_figure(fig, out_path)


def _cube(ax, lo: np.ndarray, hi: np.ndarray) -> None:
    """Dashed wireframe of the box [lo, hi] (the failure cube)."""
    first = True
    for a in range(3):
        b, c = [k for k in range(3) if k != a]
        for vb in (lo[b], hi[b]):
            for vc in (lo[c], hi[c]):
                p = np.zeros((2, 3))
                p[:, a] = (lo[a], hi[a])
                p[:, b] = vb
                p[:, c] = vc
                ax.plot(p[:, 0], p[:, 1], p[:, 2], "--", color="tab:green", lw=0.8,
                        label="failure cube" if first else None)
                first = False


def _space3(s: _Surface, out_path) -> str:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # matplotlib: heavy, see new_figure

    fig = new_figure(7.0, 6.4)
    ax = fig.add_subplot(projection="3d")
    w = bool(s.wraps.any())
    core = s.core()
    view = core if len(core) > 1 else s.everything()
    lo, hi = np.nanmin(view, axis=0), np.nanmax(view, axis=0)
    centre = 0.5 * (lo + hi)
    half = 0.5 * max(float(np.max(hi - lo)), 0.05) * (1.0 + 2.0 * PAD)
    lim = np.stack([centre - half, centre + half], axis=1)

    def clip(curve: np.ndarray) -> np.ndarray:
        # mplot3d does not clip to the axes box: hide points outside it
        c = np.array(curve, dtype=float)
        out = np.any((c < lim[:, 0] - 1e-9) | (c > lim[:, 1] + 1e-9), axis=1)
        c[out] = np.nan
        return c

    # failure planes H_i(theta_s): theta_i = theta_si, i.e. the coordinate planes through 0
    colours = ("tab:purple", "tab:olive", "tab:cyan")
    for i in range(3):
        a, b = [k for k in range(3) if k != i]
        corners = np.zeros((4, 3))
        corners[:, a] = [lim[a, 0], lim[a, 1], lim[a, 1], lim[a, 0]]
        corners[:, b] = [lim[b, 0], lim[b, 0], lim[b, 1], lim[b, 1]]
        poly = Poly3DCollection([corners], alpha=0.12, facecolor=colours[i], edgecolor=colours[i], lw=0.5)
        poly.set_label(f"$H_{{{i + 1}}}(\\theta_s)$")
        ax.add_collection3d(poly)
    for k, m in enumerate(s.start):
        _line3(ax, clip(s.rel(m)), w, label="$\\mathcal{M}_s$" if k == 0 else None, **_STYLE["start"])
    for k, m in enumerate(s.goal):
        _line3(ax, clip(s.rel(m)), w, label="$\\mathcal{M}_g$" if k == 0 else None, **_STYLE["goal"])
    for k, p in enumerate(s.paths):
        _line3(ax, s.rel(p), w, label="surface paths" if k == 0 else None, **_STYLE["path"])
    for k, seg in enumerate(s.connections()):
        _line3(ax, s.rel(seg), False, label="connections" if k == 0 else None, **_STYLE["conn"])
    if s.nominal is not None:
        _line3(ax, s.rel(s.nominal), w, label="nominal path", **_STYLE["nominal"])
    if len(s.gamma):
        g = s.rel(s.gamma)
        _line3(ax, g, w, label="$\\gamma_g$", **_STYLE["gamma"])
        for label, idx in (("0", int(np.argmin(s.gamma_u))), ("1", int(np.argmax(s.gamma_u)))):
            ax.scatter(*g[idx], color="tab:red", s=14)
            ax.text(*g[idx], f" {label}", color="tab:red", fontsize=11, fontweight="bold")
        _cube(ax, np.minimum(g.min(axis=0), 0.0), np.maximum(g.max(axis=0), 0.0))
    for joint, p in s.hit_points():
        q = s.rel(p[None])[0]
        ax.scatter(*q, color="0.15", marker="x", s=20)
        ax.text(*q, f" H{joint}", color="0.15", fontsize=7)
    if s.trajectory is not None:
        before, after, lock, end, joint = _trial_parts(s, s.trajectory)
        _line3(ax, before, w, label="executed: nominal part", **_STYLE["executed"])
        if after is not None:
            _line3(ax, after, w, label=f"escape, $\\theta_{{{joint}}}$ locked", **_STYLE["escape"])
            ax.scatter(*lock, color="red", marker="s", s=50, edgecolor="black", depthshade=False,
                       label=f"lock: joint {joint}")
        ax.scatter(*end, color="gold", marker="*", s=120, edgecolor="black", depthshade=False, label="end of the trial")
    ax.scatter([0], [0], [0], color="black", s=30, depthshade=False, label="$\\theta_s$")
    ax.text(0, 0, 0, "  $\\theta_s$", fontsize=11)
    ax.set_xlim(*lim[0])
    ax.set_ylim(*lim[1])
    ax.set_zlim(*lim[2])
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("$\\theta_1 - \\theta_{s1}$ [rad]")
    ax.set_ylabel("$\\theta_2 - \\theta_{s2}$ [rad]")
    ax.set_zlabel("$\\theta_3 - \\theta_{s3}$ [rad]")
    ax.tick_params(labelsize=7)
    ax.view_init(elev=22, azim=-58)
    ax.legend(loc="upper left", fontsize=7, frameon=False)
    ax.set_title(_title(s), fontsize=10)
    fig.subplots_adjust(left=0.0, right=0.95, bottom=0.03, top=0.95)
    return save_figure(fig, out_path)


# ----------------------------------------------------------------------------- API
def plot_failure_surface(plan: Any, out_path: str | os.PathLike, pairs: Sequence[Sequence[int]] | None = None,
                         wrap: bool = True, trajectory: Any = None) -> str:
    """Draw a plan's failure surface (paper Fig. 4, or Fig. 1 for a 3-DOF arm).

    Args:
      plan: a ``Plan``, a ``PlanRecord``, or a plan.json dict (parsed by
        ``PlanRecord.from_dict``, the one plan codec).
      out_path: .png, .pdf or .svg.
      pairs: 1-based joint pairs to project on; default (1, 3), (2, 7), (5, 6) for 7 joints.
        For a 3-DOF arm without ``pairs`` the 3-D C-space picture is drawn instead.
      wrap: wrap theta - theta_s to (-pi, pi] on joints that turn freely (a Robot's
        ``wraps``; all joints for a plan.json unless ``joint_limits`` is true).
      trajectory: a trial to overlay (a ``simulate --trajectory`` .npz path, an ``Outcome``
        or an ``ExecutedPath``): the executed nominal part, the lock point, the escape with
        the locked joint fixed (a level set of the surface) and the end of the trial.

    Returns the path written. Raises InputError on malformed input or bad pairs.
    """
    check_output_path(out_path)
    s = _Surface(plan, bool(wrap), _executed(trajectory))
    if s.dof == 3 and pairs is None:
        return _space3(s, out_path)
    return _panels(s, check_pairs(pairs, s.dof), out_path)


def plot_manifolds(manifolds: Sequence[Any], out_path: str | os.PathLike, pairs: Sequence[Sequence[int]] | None = None,
                   labels: Sequence[str] | None = None, wrap: bool = True) -> str:
    """Joint-pair projections of self-motion manifolds, (N_i, dof) arrays [rad].

    Default pairs: all pairs of a 3-DOF arm, the paper's (1, 3), (2, 7), (5, 6) for 7 joints.
    With ``wrap`` the angles are shown in (-pi, pi] (curves break where they wrap around).
    Returns the path written.
    """
    check_output_path(out_path)
    if manifolds is None or isinstance(manifolds, (str, bytes)):
        raise InputError(f"manifolds: expected a list of (N, dof) arrays, got {type(manifolds).__name__}")
    items = [manifolds] if isinstance(manifolds, np.ndarray) and manifolds.ndim == 2 else list(manifolds)
    if not items:
        raise InputError("manifolds: expected at least one (N, dof) array")
    first = _array(items[0], "manifolds[0]", "(N, dof)")
    if first.ndim != 2 or first.shape[1] < 2:
        raise InputError(f"manifolds[0]: expected shape (N, dof) with dof >= 2, got {first.shape}")
    dof = first.shape[1]
    curves = []
    for k, item in enumerate(items):
        a = _array(item, f"manifolds[{k}]", f"(N, {dof})")
        if a.ndim != 2 or a.shape[1] != dof:
            raise InputError(f"manifolds[{k}]: expected shape (N, {dof}), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise InputError(f"manifolds[{k}]: must be finite (found NaN or inf)")
        curves.append(_wrap(a) if wrap else a)
    if labels is None:
        labels = [f"$\\mathcal{{M}}_{{{k + 1}}}$" for k in range(len(curves))]
    elif len(labels) != len(curves):
        raise InputError(f"labels: expected {len(curves)} labels (one per manifold), got {len(labels)}")
    pairs = check_pairs(pairs, dof)
    n = len(pairs)
    fig = new_figure(4.0 * n + 0.4, 4.8)
    axes = fig.subplots(1, n, squeeze=False)[0]
    pts = np.concatenate([c for c in curves if len(c)]) if any(len(c) for c in curves) else np.zeros((1, dof))
    centres, half = _limits(pts, pairs, pad=0.05)
    for ax, (i, j), c in zip(axes, pairs, centres):
        for k, (m, lab) in enumerate(zip(curves, labels)):
            xy = m[:, [i - 1, j - 1]]
            if wrap:
                xy = _breaks(xy)
            style = "-" if len(m) > 1 else "o"
            ax.plot(xy[:, 0], xy[:, 1], style, color=f"C{k % 10}", lw=1.4, ms=3, label=str(lab))
        if wrap:
            ax.set_xlim(-np.pi, np.pi)
            ax.set_ylim(-np.pi, np.pi)
        else:
            ax.set_xlim(c[0] - half, c[0] + half)
            ax.set_ylim(c[1] - half, c[1] + half)
        ax.set_aspect("equal")
        ax.set_xlabel(f"$\\theta_{{{i}}}$ [rad]")
        ax.set_ylabel(f"$\\theta_{{{j}}}$ [rad]")
        ax.set_title(f"joints {i} and {j}", fontsize=10)
        ax.tick_params(labelsize=8)
    handles, labs = axes[0].get_legend_handles_labels()
    fig.legend(handles, labs, loc="lower center", ncol=min(len(labs), 8), fontsize=8, frameon=False)
    fig.suptitle(f"self-motion manifolds ({len(curves)})", fontsize=11)
    fig.tight_layout(rect=(0, 0.1, 1, 0.95))
    return save_figure(fig, out_path)


__all__ = ["plot_failure_surface", "plot_manifolds", "default_pairs", "check_pairs", "PAPER_PAIRS", "ExecutedPath",
           "load_trajectory"]
