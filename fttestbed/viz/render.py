"""Off-screen videos, GIFs and snapshot strips of a trial: the arm moving among its obstacles.

:func:`render_tracks` (and its keyword forms :func:`render_trajectory`, one trial, and
:func:`render_compare`, two in sync side by side) resamples each :class:`Track` at the frame
rate, poses a copy of ``scene.model`` frame by frame and renders it off-screen
(:mod:`.gl`, EGL by default: works on a CPU-only machine), as a frozen
:class:`RenderOptions` says (size, fps, camera, caption, gif, snapshots, hold, ...). Each
frame shows the goal triad and a ghost of the arm at the final configuration, the tool's
traced path (cyan before the lock, yellow along the escape), the links carried by a locked
joint in red with a "joint i locked" flash, obstacles closer than the margin tinted violet,
and on the last frame the outcome ("goal reached: 0.0 mm, 0 contacts" or "goal missed by
141 mm"). One fixed camera (:mod:`.camera`) frames the arm, path, goal and nearby obstacles.

Why these defaults: shadows and reflections are off (Mesa's llvmpipe: ~125-260 ms per
640x480 PA-10 frame with shadows, ~16-28 ms without; ``shadows=True`` turns them on). Every
output is written atomically, and the same inputs give identical frames and byte-identical
PNG strips, so renders can be compared in tests.
"""

from __future__ import annotations

import copy
import io as _io
import os
import secrets
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from collections.abc import Iterable, Mapping, Sequence

import mujoco
import imageio.v2 as imageio
import imageio.v3 as iio
import numpy as np

from ..collision.scene import Scene
from ..errors import InputError, first_line
from ..io import atomic_write
from ..kinematics.task import TaskKind
from .camera import (
    CAMERAS,
    VISIBLE_GROUPS,
    check_camera,
    fit_camera,
    framing_spheres,
    project,
    robot_visual_geoms,
    view_of,
)
from .gl import OffscreenRenderer, RenderError
from .overlay import TEXT_RGB, add_path, add_sphere, add_triad, banner, blit_text, text_size, tint

#: Colour of the failed joint's link from the failure time on (RGBA, 0..1).
FAILED_RGBA = (1.0, 0.0, 0.0, 1.0)
#: Translucent sphere drawn around the locked joint from the lock on (RGBA).
LOCK_MARK_RGBA = (1.0, 0.0, 0.0, 0.45)
#: Caption colour of the failure line once the joint is locked (RGB, 0..255).
FAILED_TEXT_RGB = (255, 150, 140)
#: Outcome caption colours (RGB 0..255): goal reached without contact / missed or touched.
REACHED_RGB = (110, 235, 120)
MISSED_RGB = (255, 95, 85)
#: Tool path colours (RGBA): before the lock, and along the escape after it.
PATH_RGBA = (0.0, 0.8, 1.0, 1.0)
ESCAPE_RGBA = (1.0, 0.85, 0.0, 1.0)
#: Translucent ghost of the arm at the final configuration (RGBA).
GHOST_RGBA = (0.55, 1.0, 0.6, 0.28)
#: Obstacles closer to the arm than the scene margin at a frame are drawn in this colour.
NEAR_RGBA = (0.62, 0.25, 1.0, 0.95)
#: How long the "joint i locked" flash stays [s] (fading out over its last third).
FLASH_S = 0.8
#: GIFs are written at half the video resolution and at most this frame rate [Hz].
GIF_MAX_FPS = 15.0
#: White gap between the pictures of a snapshot strip and between compare panels [px].
SNAPSHOT_GAP = 6
VIDEO_SUFFIXES = (".mp4", ".gif")

MSG_GOAL = "goal: expected a Pose (position (3,) [m], rotation (3, 3)), got {value!r}"
MSG_VERDICT = ("outcome: expected an Outcome, its to_dict() or a Verdict (reached, position_error_m, "
               "obstacle_contact_steps), got {value!r}")
MSG_SIZE = "size: expected WxH with even integers >= 16 (e.g. 640x480), got {value!r}"


@dataclass(frozen=True)
class RenderResult:
    """What ``render_trajectory`` / ``render_compare`` wrote."""

    video_path: str
    """The video written at ``out_path`` (.mp4 or .gif)."""
    frames: int
    """Frames rendered (= frames in the mp4, hold frames included)."""
    snapshot_path: str | None
    """The snapshot-strip PNG, or None when ``snapshots == 0``."""
    wall_time: float
    """Wall-clock time of the whole call [s]."""
    gif_path: str | None = None
    """The GIF written (``out_path`` itself if it ends in .gif, else a sibling), or None."""
    width: int = 0
    """Video frame width [px]."""
    height: int = 0
    """Video frame height [px]."""
    fps: float = 0.0
    """Video frame rate [Hz]."""
    frame_time: float = 0.0
    """Mean time to pose and render one panel (scene update + GL render + read-back) [s]."""
    camera: mujoco.MjvCamera | None = field(default=None, repr=False, compare=False)
    """The fixed free camera of every panel (for ``pixel_coords``)."""


@dataclass(frozen=True)
class Verdict:
    """The outcome numbers a render shows at the end of a trial."""

    reached: bool
    """The goal pose was reached (within the simulator's tolerances)."""
    position_error_m: float
    """Final tool position error [m]."""
    contact_steps: int = 0
    """Simulation steps with robot-obstacle penetration."""

    @classmethod
    def of(cls, outcome: Any) -> Verdict:
        """From a sim ``Outcome``, its ``to_dict()``, or a Verdict; InputError otherwise."""
        if isinstance(outcome, Verdict):
            return outcome
        get = outcome.get if isinstance(outcome, Mapping) else (lambda k, d=None: getattr(outcome, k, d))
        reached, err = get("reached"), get("position_error_m")
        contacts = get("obstacle_contact_steps", 0)
        try:
            if reached is None or err is None or isinstance(reached, str):
                raise TypeError
            v = cls(bool(reached), float(err), int(contacts or 0))
        except (TypeError, ValueError):
            raise InputError(MSG_VERDICT.format(value=outcome)) from None
        if not np.isfinite(v.position_error_m) or v.position_error_m < 0 or v.contact_steps < 0:
            raise InputError(MSG_VERDICT.format(value=outcome))
        return v

    @property
    def ok(self) -> bool:
        """Reached and never touched an obstacle (the failure-tolerance guarantee held)."""
        return self.reached and self.contact_steps == 0

    def text(self) -> str:
        """E.g. "goal reached: 0.0 mm, 0 contacts" or "goal missed by 141 mm"."""
        mm = self.position_error_m * 1e3
        contacts = f"{self.contact_steps} contact{'s' if self.contact_steps != 1 else ''}"
        if self.reached:
            return f"goal reached: {mm:.1f} mm, {contacts}"
        return f"goal missed by {mm:.0f} mm" + (f", {contacts}" if self.contact_steps else "")

    @property
    def rgb(self) -> tuple[int, int, int]:
        return REACHED_RGB if self.ok else MISSED_RGB


@dataclass(frozen=True)
class Track:
    """One trial to draw: its trajectory, failure and outcome (a panel of ``render_compare``)."""

    time: Sequence[float]
    """(T,) non-decreasing sample times [s]."""
    qpos: Sequence[Sequence[float]]
    """(T, dof) joint positions [rad]."""
    fail_joint: int | None = None
    """1-based locked joint, or None for a healthy run."""
    fail_time: float | None = None
    """Lock time [s] (None with a fail_joint: locked from the start)."""
    outcome: Any = None
    """Outcome / its dict / Verdict shown at the end, or None."""
    label: str | None = None
    """Panel title (default: the failure, e.g. "joint 3 locks at t = 0.50 s", or "no failure")."""

    @classmethod
    def of(cls, outcome: Any, label: str | None = None) -> Track:
        """The trial of a sim ``Outcome`` (its time, qpos, fail_joint, fail_time and numbers)."""
        f = int(getattr(outcome, "fail_joint", 0) or 0) or None
        return cls(outcome.time, outcome.qpos, f, None if f is None else float(outcome.fail_time), outcome, label)


@dataclass(frozen=True)
class RenderOptions:
    """How to draw a video (everything but the scene, the trials and the output path).

    Checked when rendering (one-line InputErrors naming the field); the keyword arguments of
    :func:`render_trajectory` and :func:`render_compare` are these fields.
    """

    fps: float = 30
    """Video frame rate [Hz], in (0, 240]; frames at time[0] + k / fps."""
    width: int = 640
    """Frame (panel) width [px], even, 16..8192."""
    height: int = 480
    """Frame (panel) height [px], even, 16..8192."""
    caption: str | None = None
    """The scene's name, shown at the top of every frame before the failure status."""
    gif: bool = False
    """Also write a GIF (half resolution, <= GIF_MAX_FPS) next to an .mp4 (same stem)."""
    snapshots: int = 0
    """N > 0 writes N frames side by side as one PNG (paper Fig. 5 with a failure)."""
    snapshot_path: str | os.PathLike | None = None
    """That PNG; None = ``<out stem>_snapshots.png`` next to the video."""
    shadows: bool = False
    """Render shadows (about 6x slower with Mesa's software EGL)."""
    goal: Any = None
    """The goal tool pose (a ``Pose``), drawn as an RGB triad; None draws none."""
    camera: str = "auto"
    """One of ``CAMERAS`` (:mod:`fttestbed.viz.camera`)."""
    hold: float = 0.0
    """The last frame is repeated for this long in the video [s], in [0, 60]."""
    ghost: bool = True
    """Draw the translucent arm at the final configuration."""
    trace: bool = True
    """Draw the tool's traced path."""


def parse_size(value: object) -> tuple[int, int]:
    """``"640x480"`` (or a (w, h) pair) -> (width, height) [px]; even, 16..8192."""
    try:
        if isinstance(value, str):
            w, h = (int(p) for p in value.lower().split("x"))
        elif isinstance(value, Iterable):
            w, h = (int(p) for p in value)
        else:
            raise TypeError(type(value).__name__)
    except (TypeError, ValueError):
        raise InputError(MSG_SIZE.format(value=value)) from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192) or w % 2 or h % 2:
        raise InputError(MSG_SIZE.format(value=value))
    return w, h


# ----------------------------------------------------------------------------- checks
def _positive_int(value: object, name: str, low: int = 1, even: bool = False) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or int(value) < low:
        raise InputError(f"{name}: expected an integer >= {low}, got {value!r}")
    if even and int(value) % 2:
        raise InputError(f"{name}: must be even (H.264 with yuv420p), got {value!r}")
    return int(value)


def _finite_float(value: object, name: str, unit: str) -> float:
    if isinstance(value, bool):
        raise InputError(f"{name}: expected a number [{unit}], got {value!r}")
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a number [{unit}], got {value!r}") from None
    if not np.isfinite(x):
        raise InputError(f"{name}: must be finite [{unit}], got {value!r}")
    return x


def _check_trajectory(scene: Scene, time: object, qpos: object) -> tuple[np.ndarray, np.ndarray]:
    dof = scene.robot.dof
    try:
        t = np.asarray(time, dtype=float)
        q = np.asarray(qpos, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"time/qpos: expected numeric arrays ({exc})") from None
    if t.ndim != 1 or len(t) == 0:
        raise InputError(f"time: expected shape (T,) with T >= 1 [s], got {t.shape}")
    if q.shape != (len(t), dof):
        raise InputError(
            f"qpos: expected shape ({len(t)}, {dof}) for {len(t)} time samples and robot "
            f"{scene.robot.name!r}, got {q.shape}"
        )
    if not np.all(np.isfinite(t)):
        raise InputError("time: must be finite (found NaN or inf)")
    if not np.all(np.isfinite(q)):
        bad = np.argwhere(~np.isfinite(q))[0]
        raise InputError(f"qpos: must be finite, found {q[bad[0], bad[1]]} at sample {bad[0]}, joint {bad[1] + 1}")
    if np.any(np.diff(t) < 0):
        k = int(np.argmax(np.diff(t) < 0))
        raise InputError(f"time: must be non-decreasing, got {t[k]} then {t[k + 1]} at samples {k}, {k + 1}")
    return t, q


def _check_goal(goal: Any) -> tuple[np.ndarray, np.ndarray] | None:
    if goal is None:
        return None
    try:
        p = np.asarray(goal.position, dtype=float).reshape(3)
        R = np.asarray(goal.rotation, dtype=float).reshape(3, 3)
    except (AttributeError, TypeError, ValueError):
        raise InputError(MSG_GOAL.format(value=goal)) from None
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(R))):
        raise InputError(MSG_GOAL.format(value=goal))
    return p, R


def _sample(robot, t: np.ndarray, q: np.ndarray, frame_t: np.ndarray) -> np.ndarray:
    """qpos (F, dof) at ``frame_t`` (F,) [s], linear, held constant outside [t[0], t[-1]]."""
    # unwrap angles that wrap at 2 pi, so a jump from +pi to -pi is not rendered as a spin
    q = q.copy()
    if robot.wraps.any() and len(q) > 1:
        q[:, robot.wraps] = np.unwrap(q[:, robot.wraps], axis=0)
    # keep the last of repeated time stamps (np.interp wants increasing abscissae)
    keep = np.append(np.diff(t) > 0, True)
    tk, qk = t[keep], q[keep]
    if len(tk) == 1:
        return np.repeat(qk, len(frame_t), axis=0)
    return np.column_stack([np.interp(frame_t, tk, qk[:, i]) for i in range(q.shape[1])])


def _frame_times(t0: float, t1: float, fps: float) -> np.ndarray:
    n = int(np.floor((t1 - t0) * fps + 1e-9)) + 1
    return t0 + np.arange(n) / fps


# ----------------------------------------------------------------------------- panels
class _Panel:
    """One trial's frames: sampled configurations, tool path, near obstacles, markers."""

    def __init__(self, scene: Scene, model: mujoco.MjModel, track: Track, frame_t: np.ndarray, tool_site: int):
        robot = scene.robot
        t, q = _check_trajectory(scene, track.time, track.qpos)
        self.fail_idx: int | None = None
        self.fail_time = float("nan")
        if track.fail_joint is not None:
            self.fail_idx = robot.check_joint(track.fail_joint)
            self.fail_time = (float(t[0]) if track.fail_time is None
                              else _finite_float(track.fail_time, "fail_time", "s"))
        elif track.fail_time is not None:
            raise InputError(f"fail_time: given ({track.fail_time!r}) without a fail_joint")
        if track.label is not None and not isinstance(track.label, str):
            raise InputError(f"label: expected a string, got {type(track.label).__name__}")
        self.verdict = None if track.outcome is None else Verdict.of(track.outcome)
        self.label = track.label
        self.t_end = float(t[-1])
        self.q = _sample(robot, t, q, frame_t)
        self.final_q = q[-1].copy()
        # per frame: tool position and the obstacles closer than the margin
        data = mujoco.MjData(model)
        obs = [int(g) for g in scene.obstacle_geom_ids]
        sensor_obstacle = np.array([obs.index(int(r)) if int(r) in obs else -1 for r in model.sensor_refid], dtype=int)
        adr = model.sensor_adr.astype(int)
        self.tool = np.zeros((len(frame_t), 3))
        self.near = np.zeros((len(frame_t), len(obs)), dtype=bool)
        for k in range(len(frame_t)):
            data.qpos[:] = self.q[k]
            mujoco.mj_kinematics(model, data)
            self.tool[k] = data.site_xpos[tool_site] if tool_site >= 0 else data.xpos[-1]
            if len(obs) and model.nsensor:
                mujoco.mj_sensorPos(model, data)
                d = data.sensordata[adr]
                for o in range(len(obs)):
                    sel = sensor_obstacle == o
                    self.near[k, o] = bool(sel.any() and d[sel].min() < scene.margin)
        self.lock_frame = None
        if self.fail_idx is not None:
            after = np.nonzero(frame_t >= self.fail_time - 1e-9)[0]
            self.lock_frame = int(after[0]) if len(after) else None
        self.highlight = np.zeros(0, dtype=int)
        if self.fail_idx is not None:
            body = int(model.jnt_bodyid[self.fail_idx])
            vis = robot_visual_geoms(model, set(obs))
            self.highlight = vis[model.geom_bodyid[vis] == body]
        self.obstacles = np.array(obs, dtype=int)
        self.ghost = mujoco.MjData(model)
        self.ghost.qpos[:] = self.final_q
        mujoco.mj_kinematics(model, self.ghost)
        self.data = data

    def line(self, caption: str | None, tk: float) -> tuple[str, tuple[int, int, int]]:
        """The one top caption line at time ``tk`` ("<label or caption>: <failure>") and its colour."""
        head = self.label if self.label is not None else caption
        if self.fail_idx is None:
            status, rgb = "no failure", TEXT_RGB
        else:
            locked = tk >= self.fail_time - 1e-9
            status = f"joint {self.fail_idx + 1} {'locked' if locked else 'locks'} at t = {self.fail_time:.2f} s"
            rgb = FAILED_TEXT_RGB if locked else TEXT_RGB
        return (f"{head}: {status}" if head else status), rgb


class _Frames:
    """Draws the panels of one video frame by frame with one renderer and one camera."""

    def __init__(self, scene: Scene, tracks: Sequence[Track], fps: float, width: int, height: int,
                 options: RenderOptions):
        camera, goal, caption, shadows = options.camera, options.goal, options.caption, options.shadows
        ghost, trace = options.ghost, options.trace
        self.scene = scene
        self.width, self.height = width, height
        self.caption = caption
        self.ghost, self.trace = bool(ghost), bool(trace)
        self.goal = _check_goal(goal)
        model = drawn_model(scene)
        model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
        model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
        self.model = model
        self.tool_site = int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, scene.robot.tool_site))
        starts, ends = [], []
        for tr in tracks:
            t, _ = _check_trajectory(scene, tr.time, tr.qpos)
            starts.append(float(t[0]))
            ends.append(float(t[-1]))
        self.frame_t = _frame_times(min(starts), max(ends), fps)
        self.fps = fps
        self.panels = [_Panel(scene, model, tr, self.frame_t, self.tool_site) for tr in tracks]
        qs = np.concatenate([p.q for p in self.panels] + [p.final_q[None] for p in self.panels])
        framing = framing_spheres(_DrawnScene(scene, model), qs, None if self.goal is None else self.goal[0],
                                  self.tool_site)
        fovy = float(model.vis.global_.fovy)
        view = view_of(camera, framing, scene.robot.task == TaskKind.XY, fovy, width / height)
        self.camera = fit_camera(framing.centers, framing.radii, view, fovy, width / height)
        self.opt = mujoco.MjvOption()
        self.opt.geomgroup[:] = VISIBLE_GROUPS
        self.ghost_opt = mujoco.MjvOption()
        self.ghost_opt.geomgroup[:] = (0, 0, 1, 0, 0, 0)
        self.base_rgba = model.geom_rgba.copy()
        self.base_mat = model.geom_matid.copy()
        self.reach = float(np.max(np.ptp(framing.centers, axis=0))) if len(framing.centers) > 1 else 1.0
        self.renderer = OffscreenRenderer(model, width, height, shadows=shadows)
        self.render_time = 0.0
        self.text = max(10, int(round(height / 26)))
        self.pad = max(4, self.text // 2)

    def close(self) -> None:
        self.renderer.close()

    def _colour(self, p: _Panel, k: int, failed: bool) -> None:
        m = self.model
        m.geom_rgba[:] = self.base_rgba
        m.geom_matid[:] = self.base_mat
        if failed and len(p.highlight):
            m.geom_rgba[p.highlight] = FAILED_RGBA
            m.geom_matid[p.highlight] = -1
        near = p.obstacles[p.near[k]]
        if len(near):
            m.geom_rgba[near] = NEAR_RGBA

    def panel(self, p: _Panel, k: int) -> np.ndarray:
        """Panel ``p`` at frame ``k`` as (height, width, 3) uint8 (with its text)."""
        tk = float(self.frame_t[k])
        failed = p.fail_idx is not None and tk >= p.fail_time - 1e-9
        r0 = _time.perf_counter()
        self._colour(p, k, failed)
        d = p.data
        d.qpos[:] = p.q[k]
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_camlight(self.model, d)
        R = self.renderer
        R.update_scene(d, self.camera, self.opt)
        scn = R.scene
        if self.ghost and np.max(np.abs(p.q[k] - p.final_q)) > 0.02:
            tint(scn, R.add_geoms(p.ghost, self.ghost_opt), GHOST_RGBA)
        if failed:  # the locked joint itself, so even a small last link reads as "locked"
            add_sphere(scn, d.xanchor[p.fail_idx], 0.03 * self.reach + 0.02, LOCK_MARK_RGBA)
        if self.goal is not None:
            add_triad(scn, self.goal[0], self.goal[1], length=0.09 * self.reach + 0.04,
                      radius=0.005 * self.reach + 0.004)
        if self.trace and k > 0:
            rad = 0.003 * self.reach + 0.003
            lock = p.lock_frame if p.lock_frame is not None and p.lock_frame <= k else None
            if lock is None:
                add_path(scn, p.tool[: k + 1], PATH_RGBA, rad)
            else:
                add_path(scn, p.tool[: lock + 1], PATH_RGBA, rad)
                add_path(scn, p.tool[lock : k + 1], ESCAPE_RGBA, rad)
        img = R.render()
        self.render_time += _time.perf_counter() - r0
        self._text(img, p, k, tk, failed)
        return img

    def _text(self, img: np.ndarray, p: _Panel, k: int, tk: float, failed: bool) -> None:
        H = self.height
        size, pad = self.text, self.pad
        text, rgb = p.line(self.caption, tk)
        if text:
            blit_text(img, text, size, pad, pad, rgb)
        last = k == len(self.frame_t) - 1 or tk > p.t_end - 1.0 / self.fps + 1e-9
        if (failed and p.fail_idx is not None and p.fail_time <= tk < p.fail_time + FLASH_S
                and not (p.verdict is not None and last)):
            age = (tk - p.fail_time) / FLASH_S
            opacity = 1.0 if age < 2.0 / 3.0 else 3.0 * (1.0 - age)
            banner(img, f"joint {p.fail_idx + 1} locked", int(round(H / 13)), (255, 90, 80), int(0.13 * H), opacity)
        if p.verdict is not None and last:
            banner(img, p.verdict.text(), int(round(H / 15)), p.verdict.rgb, int(0.13 * H))
        blit_text(img, f"t = {tk:6.2f} s", size, pad, H - pad, anchor_bottom=True)

    def legend(self, img: np.ndarray) -> None:
        """Colour key in the bottom-right corner of ``img``."""
        size = max(9, int(round(self.height / 34)))
        items = [("tool path", PATH_RGBA), ("escape after the lock", ESCAPE_RGBA),
                 ("goal frame, final pose (ghost)", GHOST_RGBA)]
        if any(p.near.any() for p in self.panels):
            items.append((f"obstacle closer than {self.scene.margin * 1e3:.0f} mm", NEAR_RGBA))
        y = img.shape[0] - self.pad
        for text, rgba in reversed(items):
            w, h = text_size("\u2014 " + text, size)
            rgb = tuple(int(round(255 * c)) for c in rgba[:3])
            blit_text(img, "\u2014 " + text, size, img.shape[1] - w - self.pad, y - h, rgb)
            y -= h + 1

    def snapshot_frames(self, n: int) -> list[int]:
        """Frame indices of an n-picture strip: the start, the lock, then the escape (Fig. 5)."""
        last = len(self.frame_t) - 1
        even = np.linspace(0, last, n).round().astype(int).tolist()
        lock = self.panels[0].lock_frame
        if lock is None or n < 3 or lock <= 0 or last - lock < n - 2:
            return even
        idx = [0, lock] + np.linspace(lock, last, n - 1)[1:].round().astype(int).tolist()
        return idx if len(set(idx)) == n else even

# ----------------------------------------------------------------------------- output
def _tmp_path(path: Path) -> Path:
    """A fresh temporary file name next to ``path`` that keeps its suffix (for ffmpeg)."""
    return path.parent / f".{path.stem}.{secrets.token_hex(6)}.tmp{path.suffix}"


class _Mp4Writer:
    """Streams frames to ffmpeg (libx264, yuv420p) into a temporary file; ``commit`` renames."""

    def __init__(self, path: Path, fps: float):
        self.path = path
        self.tmp = _tmp_path(path)
        try:
            self._w = imageio.get_writer(
                str(self.tmp),
                format="FFMPEG",
                mode="I",
                fps=fps,
                codec="libx264",
                pixelformat="yuv420p",
                quality=7,
                macro_block_size=2,
                ffmpeg_log_level="quiet",  # its failures are checked (trailer), never printed
            )
        except Exception as exc:
            self._cleanup()
            raise RenderError(f"render: cannot start the mp4 encoder (imageio-ffmpeg): {first_line(exc)}") from None

    def append(self, frame: np.ndarray) -> None:
        self._w.append_data(frame)

    def commit(self) -> None:
        try:
            self._w.close()
        except Exception as exc:
            self._cleanup()
            raise RenderError(f"render: mp4 encoding failed: {first_line(exc)}") from None
        try:
            fd = os.open(self.tmp, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
            why = mp4_incomplete(self.tmp)
            if why:  # ffmpeg may exit quietly on a full disk: the trailer (moov) is the proof
                raise RenderError(f"render: {str(self.path)!r} is incomplete ({why}; disk full?)")
            os.replace(self.tmp, self.path)
        except BaseException:
            self._cleanup()
            raise

    def abort(self) -> None:
        try:
            self._w.close()
        except Exception:
            pass
        self._cleanup()

    def _cleanup(self) -> None:
        try:
            os.unlink(self.tmp)
        except OSError:
            pass


def mp4_incomplete(path: str | os.PathLike) -> str | None:
    """Why the mp4 file ``path`` is not a complete file, or None if it is.

    Complete: its top-level ISO-BMFF boxes tile the file exactly and include ``moov`` (the
    trailer ffmpeg writes last) and ``mdat``. A file cut short by a full disk (ENOSPC) or a
    file-size limit fails this even when the encoder exits 0."""
    size = os.path.getsize(path)
    seen: set[bytes] = set()
    pos = 0
    with open(path, "rb") as f:
        while pos < size:
            f.seek(pos)
            head = f.read(16)
            if len(head) < 8:
                return f"a truncated box at byte {pos}"
            n = int.from_bytes(head[:4], "big")
            if n == 1 and len(head) == 16:
                n = int.from_bytes(head[8:16], "big")
            elif n == 0:
                n = size - pos
            if n < 8 or pos + n > size:
                return f"the box at byte {pos} runs past the end of the file"
            seen.add(head[4:8])
            pos += n
    missing = [b.decode() for b in (b"moov", b"mdat") if b not in seen]
    return f"no {' and no '.join(missing)} box" if missing else None


def _half(frame: np.ndarray) -> np.ndarray:
    """Frame at half resolution (2x2 box filter; even sizes)."""
    f = frame.astype(np.uint16)
    h, w = f.shape[0] // 2 * 2, f.shape[1] // 2 * 2
    f = f[:h, :w]
    return ((f[0::2, 0::2] + f[1::2, 0::2] + f[0::2, 1::2] + f[1::2, 1::2] + 2) // 4).astype(np.uint8)


def _gif_bytes(frames: list[np.ndarray], fps: float) -> bytes:
    return iio.imwrite("<bytes>", np.stack(frames), extension=".gif", duration=1000.0 / fps, loop=0)


def _png_bytes(image: np.ndarray) -> bytes:
    from PIL import Image

    buf = _io.BytesIO()
    Image.fromarray(image).save(buf, format="PNG", optimize=False)
    return buf.getvalue()


def _strip(frames: list[np.ndarray], gap: int = SNAPSHOT_GAP) -> np.ndarray:
    h, w = frames[0].shape[:2]
    n = len(frames)
    out = np.full((h, n * w + (n - 1) * gap, 3), 255, dtype=np.uint8)
    for k, f in enumerate(frames):
        out[:, k * (w + gap) : k * (w + gap) + w] = f
    return out




# ----------------------------------------------------------------------------- main
def _check_common(opts: RenderOptions, out_path: Any):
    fps, width, height, snapshots, hold = opts.fps, opts.width, opts.height, opts.snapshots, opts.hold
    snapshot_path, gif, caption, camera = opts.snapshot_path, opts.gif, opts.caption, opts.camera
    fps = _finite_float(fps, "fps", "Hz")
    if not 0 < fps <= 240:
        raise InputError(f"fps: must be in (0, 240] [Hz], got {fps!r}")
    width = _positive_int(width, "width", 16, even=True)
    height = _positive_int(height, "height", 16, even=True)
    if width > 8192 or height > 8192:
        raise InputError(f"width/height: at most 8192 px, got {width}x{height}")
    snapshots = _positive_int(snapshots, "snapshots", 0)
    hold = _finite_float(hold, "hold", "s")
    if not 0 <= hold <= 60:
        raise InputError(f"hold: must be in [0, 60] [s], got {hold!r}")
    if caption is not None and not isinstance(caption, str):
        raise InputError(f"caption: expected a string, got {type(caption).__name__}")
    check_camera(camera)
    out = check_video_path(out_path)
    gif_only = out.suffix.lower() == ".gif"
    gif_path = out if gif_only else (out.with_suffix(".gif") if gif else None)
    snap = None
    if snapshots:
        snap = Path(snapshot_path) if snapshot_path is not None else out.with_name(out.stem + "_snapshots.png")
        if snap.suffix.lower() != ".png":
            raise InputError(f"snapshot_path: {str(snap)!r} must end in .png")
    elif snapshot_path is not None:
        raise InputError("snapshot_path: given without snapshots > 0")
    return fps, width, height, snapshots, hold, out, gif_only, gif_path, snap


def check_video_path(out_path: Any, name: str = "out_path") -> Path:
    """``out_path`` as a Path if it ends in a video suffix (.mp4, .gif), else InputError naming
    ``name``; the CLI calls it before any simulation so a wrong suffix costs nothing."""
    out = Path(out_path)
    if out.suffix.lower() not in VIDEO_SUFFIXES:
        raise InputError(f"{name}: {str(out)!r} must end in one of {', '.join(VIDEO_SUFFIXES)}")
    return out


def render_tracks(scene: Scene, tracks: Sequence[Track], out_path: str | os.PathLike,
                  options: RenderOptions = RenderOptions()) -> RenderResult:
    """Render one track (:func:`render_trajectory`) or two side by side (:func:`render_compare`)
    of ``scene`` to ``out_path`` (.mp4 or .gif) as ``options`` say."""
    t_start = _time.perf_counter()
    if not isinstance(scene, Scene):
        raise InputError(f"scene: expected fttestbed.Scene, got {type(scene).__name__}")
    fps, width, height, snapshots, hold, out, gif_only, gif_path, snap = _check_common(options, out_path)
    # validates every track before any GL or file work; the renderer is made last
    frames = _Frames(scene, tracks, fps, width, height, options)
    try:
        nframes = len(frames.frame_t)
        if snapshots > nframes:
            raise InputError(f"snapshots: {snapshots} > the {nframes} frames of this trajectory")
        snap_idx = frames.snapshot_frames(snapshots) if snapshots else []
        nhold = int(round(hold * fps))
        gif_step = max(1, int(round(fps / GIF_MAX_FPS))) if gif_path is not None else 0
        out.parent.mkdir(parents=True, exist_ok=True)
        if snap is not None:
            snap.parent.mkdir(parents=True, exist_ok=True)
        writer = None
        gif_frames: list[np.ndarray] = []
        snap_frames: dict[int, np.ndarray] = {}
        try:
            if not gif_only:
                writer = _Mp4Writer(out, fps)
            img = None
            written = 0
            for k in range(nframes):
                img = _side_by_side([frames.panel(p, k) for p in frames.panels])
                if k in snap_idx:
                    snap_frames[k] = img.copy()
                frames.legend(img)
                for _ in range(1 + (nhold if k == nframes - 1 else 0)):
                    if writer is not None:
                        writer.append(img)
                    if gif_step and written % gif_step == 0:
                        gif_frames.append(_half(img))
                    written += 1
            if gif_path is not None:
                atomic_write(gif_path, _gif_bytes(gif_frames, fps / gif_step))
            if snap is not None:
                strip_frames = [snap_frames[k] for k in snap_idx]
                strip_frames[0] = strip_frames[0].copy()
                frames.legend(strip_frames[0])
                atomic_write(snap, _png_bytes(_strip(strip_frames)))
            if writer is not None:
                writer.commit()
                writer = None
        finally:
            if writer is not None:
                writer.abort()
        total = nframes + nhold
        return RenderResult(
            video_path=str(out),
            frames=total,
            snapshot_path=str(snap) if snap is not None else None,
            wall_time=_time.perf_counter() - t_start,
            gif_path=str(gif_path) if gif_path is not None else None,
            width=img.shape[1] if img is not None else width,
            height=height,
            fps=fps,
            frame_time=frames.render_time / max(nframes * len(frames.panels), 1),
            camera=frames.camera,
        )
    finally:
        frames.close()


def _side_by_side(panels: list[np.ndarray], gap: int = SNAPSHOT_GAP) -> np.ndarray:
    return panels[0] if len(panels) == 1 else _strip(panels, gap)


def render_trajectory(
    scene: Scene,
    time: Sequence[float],
    qpos: Sequence[Sequence[float]],
    out_path: str | os.PathLike,
    fail_joint: int | None = None,
    fail_time: float | None = None,
    fps: float = 30,
    width: int = 640,
    height: int = 480,
    caption: str | None = None,
    gif: bool = False,
    snapshots: int = 0,
    snapshot_path: str | os.PathLike | None = None,
    *,
    shadows: bool = False,
    goal: Any = None,
    outcome: Any = None,
    camera: str = "auto",
    hold: float = 0.0,
    ghost: bool = True,
    trace: bool = True,
) -> RenderResult:
    """Render a joint trajectory of ``scene.robot`` among ``scene``'s obstacles.

    Args:
      scene: the robot and its sphere obstacles (``scene.model`` is copied, not changed).
      time: (T,) non-decreasing sample times [s].
      qpos: (T, dof) joint positions [rad] at those times; resampled (linearly) at ``fps``.
      out_path: the video, ``.mp4`` (H.264) or ``.gif``; parent folders are created.
      fail_joint: 1-based joint that locks, or None for a healthy run.
      fail_time: failure time [s] (same clock as ``time``); None with a ``fail_joint``
        means locked from the start.
      fps: video frame rate [Hz]; frames at time[0] + k / fps up to time[-1].
      width, height: frame size [px], even.
      caption: the scene's name, shown at the top of every frame before the failure status
        (one line: "paper_a: joint 7 locked at t = 0.29 s").
      gif: also write a GIF (half resolution, <= 15 fps) next to an .mp4 (same stem).
      snapshots: N > 0 writes N frames side by side as one PNG: evenly spaced, or with a
        failure (N >= 3) the start, the lock and N - 2 frames along the escape (paper Fig. 5).
      snapshot_path: that PNG; default ``<out stem>_snapshots.png`` next to the video.
      shadows: render shadows (about 6x slower with Mesa's software EGL).
      goal: the goal tool pose (a ``Pose``: position (3,) [m], rotation (3, 3)), drawn as an
        RGB triad; None draws none.
      outcome: the trial's ``Outcome`` (or its dict, or a ``Verdict``): the last frame shows
        "goal reached: 0.0 mm, 0 contacts" (green) or "goal missed by 141 mm" (red).
      camera: one of ``CAMERAS`` (auto, front, side, top); see :mod:`fttestbed.viz.camera`.
      hold: the last frame is repeated for this long [s] in the video (not in the strip).
      ghost: draw the translucent arm at the final configuration ``qpos[-1]``.
      trace: draw the tool's traced path.

    Returns:
      RenderResult. Raises InputError on bad arguments, RenderError without EGL.
    """
    track = Track(time, qpos, fail_joint, fail_time, outcome)
    options = RenderOptions(fps=fps, width=width, height=height, caption=caption, gif=gif, snapshots=snapshots,
                            snapshot_path=snapshot_path, shadows=shadows, goal=goal, camera=camera, hold=hold,
                            ghost=ghost, trace=trace)
    return render_tracks(scene, [track], out_path, options)


def render_compare(
    scene: Scene,
    left: Track,
    right: Track,
    out_path: str | os.PathLike,
    fps: float = 30,
    width: int = 480,
    height: int = 360,
    caption: str | None = None,
    gif: bool = False,
    snapshots: int = 0,
    snapshot_path: str | os.PathLike | None = None,
    *,
    shadows: bool = False,
    goal: Any = None,
    camera: str = "auto",
    hold: float = 0.0,
    ghost: bool = True,
    trace: bool = True,
) -> RenderResult:
    """Two trials of ``scene`` side by side in one video, in sync, seen by one camera.

    ``left`` and ``right`` are ``Track`` s (e.g. ``Track.of(failure_outcome)`` and
    ``Track.of(healthy_outcome)``); frames run from the earlier start to the later end,
    and a trial that ends first holds its last pose (with its outcome caption). ``width``
    and ``height`` are one panel's size [px]; the video is ``2 * width + SNAPSHOT_GAP``
    wide. The other arguments are those of :func:`render_trajectory`; the snapshot strip
    shows the two panels at each picked time, with frames picked by the left trial's lock.
    """
    for name, tr in (("left", left), ("right", right)):
        if not isinstance(tr, Track):
            raise InputError(f"{name}: expected a fttestbed.viz.render.Track, got {type(tr).__name__}")
    options = RenderOptions(fps=fps, width=width, height=height, caption=caption, gif=gif, snapshots=snapshots,
                            snapshot_path=snapshot_path, shadows=shadows, goal=goal, camera=camera, hold=hold,
                            ghost=ghost, trace=trace)
    return render_tracks(scene, [left, right], out_path, options)


def scene_camera(scene: Scene, qpos: np.ndarray, width: int = 640, height: int = 480,
                 view: tuple[float, float] | None = None, camera: str = "auto", goal: Any = None) -> mujoco.MjvCamera:
    """The fixed camera ``render_trajectory`` uses for configurations ``qpos`` (N, dof) [rad].

    ``view`` (azimuth, elevation) [deg] overrides the ``camera`` preset's direction.
    """
    g = _check_goal(goal)
    model = drawn_model(scene)
    site = int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, scene.robot.tool_site))
    framing = framing_spheres(_DrawnScene(scene, model), np.atleast_2d(np.asarray(qpos, dtype=float)),
                              None if g is None else g[0], site)
    fovy = float(model.vis.global_.fovy)
    if view is None:
        view = view_of(camera, framing, scene.robot.task == TaskKind.XY, fovy, width / height)
    return fit_camera(framing.centers, framing.radii, view, fovy, width / height)


def drawn_model(scene: Scene) -> mujoco.MjModel:
    """A copy of ``scene.model`` to draw. When no robot geom is in a visible group (an arm
    without visual geoms, e.g. a MuJoCo Menagerie file stripped of its visual meshes), the
    robot's collision geoms (every non-obstacle, non-plane geom of a body other than the world) go to
    group 2 in the copy, so the arm is drawn as its collision shapes."""
    model = copy.copy(scene.model)
    obstacles = {int(i) for i in scene.obstacle_geom_ids}
    if len(robot_visual_geoms(model, obstacles)) == 0:
        for g in range(model.ngeom):
            if g not in obstacles and model.geom_type[g] != mujoco.mjtGeom.mjGEOM_PLANE \
                    and int(model.geom_bodyid[g]) != 0:
                model.geom_group[g] = 2
    return model


class _DrawnScene:
    """``scene`` seen with its drawn model (:func:`drawn_model`), for camera framing."""

    def __init__(self, scene: Scene, model: mujoco.MjModel):
        self._scene, self.model = scene, model

    def __getattr__(self, name: str) -> Any:
        return getattr(self._scene, name)


def pixel_coords(scene: Scene, cam: mujoco.MjvCamera, points: np.ndarray, width: int, height: int) -> np.ndarray:
    """Where world points (N, 3) [m] land in a ``width`` x ``height`` frame seen by ``cam``:
    (N, 2) (column, row) [px], row 0 at the top (the projection mjr_render uses)."""
    model = scene.model
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    scn = mujoco.MjvScene(model, maxgeom=model.ngeom + 10)
    mujoco.mjv_updateScene(model, data, mujoco.MjvOption(), mujoco.MjvPerturb(), cam,
                           mujoco.mjtCatBit.mjCAT_ALL.value, scn)
    return project(mujoco.mjv_averageCamera(scn.camera[0], scn.camera[1]), points, width, height)


def frame_time(scene: Scene, q: Sequence[float] | None = None, width: int = 640, height: int = 480,
               shadows: bool = False, repeats: int = 10) -> float:
    """Mean time to pose and render one frame of ``scene`` at ``q`` (default: home) [s]."""
    qv = scene.robot.home if q is None else scene.robot.check_q(q)
    model = drawn_model(scene)
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
    data = mujoco.MjData(model)
    cam = scene_camera(scene, np.asarray([qv]), width, height)
    opt = mujoco.MjvOption()
    opt.geomgroup[:] = VISIBLE_GROUPS
    with OffscreenRenderer(model, width, height, shadows=shadows) as renderer:
        out = np.empty((height, width, 3), dtype=np.uint8)
        data.qpos[:] = qv
        mujoco.mj_kinematics(model, data)
        mujoco.mj_camlight(model, data)
        renderer.update_scene(data, cam, opt)
        renderer.render(out)  # warm-up
        t0 = _time.perf_counter()
        for _ in range(repeats):
            mujoco.mj_kinematics(model, data)
            renderer.update_scene(data, cam, opt)
            renderer.render(out)
        return (_time.perf_counter() - t0) / repeats


__all__ = [
    "render_trajectory", "render_compare", "render_tracks", "RenderOptions", "Track", "Verdict", "RenderResult",
    "RenderError", "frame_time", "mp4_incomplete", "check_video_path",
    "scene_camera", "pixel_coords", "parse_size", "CAMERAS", "drawn_model",
]
