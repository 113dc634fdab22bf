"""Off-screen videos, GIFs and snapshot strips of an arm moving among its obstacles.

``render_trajectory`` resamples a joint trajectory at the video frame rate, poses a copy of
``scene.model`` frame by frame and renders it with ``mujoco.Renderer`` under EGL (headless;
Mesa's software EGL works on a CPU-only machine). A fixed free camera frames the arm over
the whole trajectory and every obstacle: an oblique front view for spatial arms, a top view
for planar (``xy`` task) arms. From the failure time on, the links carried by the failed
joint's body are drawn bright red, and a caption names the locked joint and the time.

Shadows and floor reflections are off by default: with Mesa's llvmpipe (CPU) EGL a
640x480 PA-10 frame takes ~125-260 ms with shadows, ~22-28 ms without shadows and
~16-18 ms without either (2 cores; ranges over runs under load). ``shadows=True`` turns
both back on.

Every output file is written atomically (a temporary file in the same folder, then
``os.replace``), so an interrupted run leaves no half-written video or image.
"""

from __future__ import annotations

import copy
import io as _io
import os
import secrets
import threading
import time as _time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Sequence

import mujoco
import numpy as np

from ..errors import FTError, InputError
from ..io import atomic_write
from ..collision.scene import Scene

#: Geom groups drawn: 0 floor, 1 obstacles, 2 robot visuals; 3 (collision capsules) hidden.
VISIBLE_GROUPS = (1, 1, 1, 0, 0, 0)
#: Colour of the failed joint's link from the failure time on (RGBA, 0..1).
FAILED_RGBA = (1.0, 0.0, 0.0, 1.0)
#: Caption colours (RGB, 0..255): normal text, and the failure line once the joint is locked.
TEXT_RGB = (255, 255, 255)
FAILED_TEXT_RGB = (255, 150, 140)
#: Free-camera view angles [deg]: (azimuth, elevation) for spatial and planar arms.
VIEW_SPATIAL = (150.0, -20.0)
VIEW_PLANAR = (90.0, -90.0)
#: Extra room around the framed bounding box (1.0 = tight).
FRAME_MARGIN = 1.08
#: GIFs are written at half the video resolution and at most this frame rate [Hz].
GIF_MAX_FPS = 15.0
#: White gap between the pictures of a snapshot strip [px].
SNAPSHOT_GAP = 6
#: Trajectory samples used to find the arm's bounding box for the camera.
FRAMING_SAMPLES = 60
VIDEO_SUFFIXES = (".mp4", ".gif")

_GL_LOCK = threading.Lock()


class RenderError(FTError):
    """No off-screen OpenGL context (EGL missing), or the video encoder failed."""


@dataclass(frozen=True)
class RenderResult:
    """What ``render_trajectory`` wrote."""

    video_path: str
    """The video written at ``out_path`` (.mp4 or .gif)."""
    frames: int
    """Frames rendered (= frames in the mp4)."""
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
    """Mean time to pose and render one frame (scene update + GL render + read-back) [s]."""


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


def _resample(robot, t: np.ndarray, q: np.ndarray, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Frame times (F,) [s] at ``fps`` from t[0] to t[-1], and qpos (F, dof) interpolated."""
    # unwrap angles that wrap at 2 pi, so a jump from +pi to -pi is not rendered as a spin
    q = q.copy()
    if robot.wraps.any() and len(q) > 1:
        q[:, robot.wraps] = np.unwrap(q[:, robot.wraps], axis=0)
    n = int(np.floor((t[-1] - t[0]) * fps + 1e-9)) + 1
    ft = t[0] + np.arange(n) / fps
    # keep the last of repeated time stamps (np.interp wants increasing abscissae)
    keep = np.append(np.diff(t) > 0, True)
    tk, qk = t[keep], q[keep]
    if len(tk) == 1:
        return ft, np.repeat(qk, n, axis=0)
    fq = np.column_stack([np.interp(ft, tk, qk[:, i]) for i in range(q.shape[1])])
    return ft, fq


# ----------------------------------------------------------------------------- camera
def _visual_geoms(model: mujoco.MjModel, obstacles: set[int]) -> np.ndarray:
    """Ids of the drawn robot geoms (not obstacles, not the floor plane, not group 3)."""
    ids = [
        g
        for g in range(model.ngeom)
        if g not in obstacles
        and model.geom_type[g] != mujoco.mjtGeom.mjGEOM_PLANE
        and VISIBLE_GROUPS[min(int(model.geom_group[g]), 5)]
    ]
    return np.array(ids, dtype=int)


def _frame_points(scene: Scene, model: mujoco.MjModel, data: mujoco.MjData, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bounding spheres to keep in view: centres (P, 3) [m] and radii (P,) [m].

    The robot's drawn geoms at up to FRAMING_SAMPLES configurations of ``qs`` (its reach
    over the trajectory) and every obstacle.
    """
    obstacles = set(int(i) for i in scene.obstacle_geom_ids)
    geoms = _visual_geoms(model, obstacles)
    pts, rad = [], []
    idx = np.unique(np.linspace(0, len(qs) - 1, min(len(qs), FRAMING_SAMPLES)).round().astype(int))
    for k in idx:
        data.qpos[:] = qs[k]
        mujoco.mj_kinematics(model, data)
        pts.append(data.geom_xpos[geoms].copy())
        rad.append(model.geom_rbound[geoms])
    for ob in scene.obstacles:
        pts.append(np.array([ob.center]))
        rad.append(np.array([ob.radius]))
    return np.concatenate(pts), np.concatenate(rad)


def _camera(points: np.ndarray, radii: np.ndarray, view: tuple[float, float], fovy_deg: float, aspect: float) -> mujoco.MjvCamera:
    """A free camera at the given (azimuth, elevation) [deg] that keeps every sphere in view.

    The look-at point starts at the centre of the spheres' bounding box and is moved to
    the middle of their projection; the distance is the smallest that fits them all
    (times FRAME_MARGIN), for the vertical ``fovy_deg`` and the ``aspect`` (width/height).
    """
    az, el = np.radians(view[0]), np.radians(view[1])
    fwd = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    up = np.array([-np.sin(el) * np.cos(az), -np.sin(el) * np.sin(az), np.cos(el)])
    right = np.cross(fwd, up)
    tan_v = np.tan(np.radians(fovy_deg) / 2.0)
    tan_h = tan_v * aspect
    r = radii
    lookat = 0.5 * ((points - r[:, None]).min(axis=0) + (points + r[:, None]).max(axis=0))
    dist = 1.0
    for _ in range(4):  # the perspective projection depends on the distance: refine
        rel = points - lookat
        x, y, z = rel @ right, rel @ up, -(rel @ fwd)  # z > 0 towards the camera
        # a sphere fits when (|x| + r) <= tan * (depth - r), depth = dist - z
        dist = float(max(np.max(z + r + (np.abs(x) + r) / tan_h), np.max(z + r + (np.abs(y) + r) / tan_v)))
        dist *= FRAME_MARGIN
        depth = np.maximum(dist - z, 1e-6)
        sx_lo, sx_hi = ((x - r) / depth).min(), ((x + r) / depth).max()
        sy_lo, sy_hi = ((y - r) / depth).min(), ((y + r) / depth).max()
        lookat = lookat + (right * 0.5 * (sx_lo + sx_hi) + up * 0.5 * (sy_lo + sy_hi)) * dist
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = lookat
    cam.distance = max(dist, 1e-3)
    cam.azimuth = float(view[0])
    cam.elevation = float(view[1])
    return cam


def scene_camera(scene: Scene, qpos: np.ndarray, width: int = 640, height: int = 480,
                 view: tuple[float, float] | None = None) -> mujoco.MjvCamera:
    """The fixed camera ``render_trajectory`` uses for configurations ``qpos`` (N, dof) [rad]."""
    model = scene.model
    data = mujoco.MjData(model)
    pts, rad = _frame_points(scene, model, data, np.atleast_2d(np.asarray(qpos, dtype=float)))
    if view is None:
        view = VIEW_PLANAR if scene.robot.task == "xy" else VIEW_SPATIAL
    return _camera(pts, rad, view, float(model.vis.global_.fovy), width / height)


# ----------------------------------------------------------------------------- text
@lru_cache(maxsize=4)
def _font(size: int):
    from PIL import ImageFont

    try:
        from matplotlib import font_manager

        return ImageFont.truetype(font_manager.findfont("DejaVu Sans"), size)
    except Exception:  # no matplotlib font: Pillow's built-in one
        return ImageFont.load_default(size)


@lru_cache(maxsize=256)
def _text_bitmap(text: str, size: int, rgb: tuple[int, int, int]) -> tuple[np.ndarray, np.ndarray]:
    """(rgb (h, w, 3) float, alpha (h, w, 1) float) of ``text`` on a translucent dark box."""
    from PIL import Image, ImageDraw

    font = _font(size)
    l, t, r, b = font.getbbox(text)
    pad = max(2, size // 4)
    w, h = r - l + 2 * pad, b - t + 2 * pad
    img = Image.new("RGBA", (w, h), (0, 0, 0, 150))
    ImageDraw.Draw(img).text((pad - l, pad - t), text, font=font, fill=(*rgb, 255))
    a = np.asarray(img, dtype=np.float32) / 255.0
    return a[..., :3] * 255.0, a[..., 3:4]


def _blit(frame: np.ndarray, text: str, size: int, x: int, y: int, rgb=TEXT_RGB, anchor_bottom: bool = False) -> int:
    """Alpha-blend ``text`` into ``frame`` at (x, y) (top-left, or bottom-left); return its height."""
    col, alpha = _text_bitmap(text, size, tuple(rgb))
    h, w = alpha.shape[:2]
    H, W = frame.shape[:2]
    if anchor_bottom:
        y = y - h
    y0, x0 = max(y, 0), max(x, 0)
    y1, x1 = min(y + h, H), min(x + w, W)
    if y1 <= y0 or x1 <= x0:
        return h
    c = col[y0 - y : y1 - y, x0 - x : x1 - x]
    a = alpha[y0 - y : y1 - y, x0 - x : x1 - x]
    region = frame[y0:y1, x0:x1].astype(np.float32)
    frame[y0:y1, x0:x1] = (region * (1.0 - a) + c * a + 0.5).astype(np.uint8)
    return h


# ----------------------------------------------------------------------------- GL
def _renderer(model: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
    """A mujoco.Renderer on the backend MUJOCO_GL names (EGL by default), or RenderError.

    mujoco picks its GL backend when it is first imported. If that happened before
    fttestbed set MUJOCO_GL=egl (``import mujoco`` first, no MUJOCO_GL), it picked GLFW,
    which needs a display; the context class is then swapped for EGL while the Renderer
    is built (the Renderer keeps its own context object).
    """
    from mujoco.rendering.classic import gl_context

    want = os.environ.get("MUJOCO_GL", "egl").strip().lower() or "egl"
    chosen = getattr(gl_context, "_MUJOCO_GL", want)
    with _GL_LOCK:
        saved = getattr(gl_context, "GLContext", None)
        try:
            if chosen != want and want in ("egl", "osmesa"):
                if want == "egl":
                    from mujoco.egl import GLContext
                else:
                    from mujoco.osmesa import GLContext
                gl_context.GLContext = GLContext
            return mujoco.Renderer(model, height=height, width=width)
        except Exception as exc:  # ImportError, mujoco.FatalError, GLError, RuntimeError ...
            first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            raise RenderError(
                f"render: no off-screen OpenGL context (MUJOCO_GL={want}): {first}; "
                "install EGL (e.g. apt-get install libegl1 libgl1-mesa-dri) or set MUJOCO_GL=osmesa"
            ) from None
        finally:
            if saved is not None:
                gl_context.GLContext = saved


# ----------------------------------------------------------------------------- output
def _tmp_path(path: Path) -> Path:
    """A fresh temporary file name next to ``path`` that keeps its suffix (for ffmpeg)."""
    return path.parent / f".{path.stem}.{secrets.token_hex(6)}.tmp{path.suffix}"


class _Mp4Writer:
    """Streams frames to ffmpeg (libx264, yuv420p) into a temporary file; ``commit`` renames."""

    def __init__(self, path: Path, fps: float):
        import imageio.v2 as imageio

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
                ffmpeg_log_level="error",
            )
        except Exception as exc:
            self._cleanup()
            raise RenderError(f"render: cannot start the mp4 encoder (imageio-ffmpeg): {str(exc).splitlines()[0]}") from None

    def append(self, frame: np.ndarray) -> None:
        self._w.append_data(frame)

    def commit(self) -> None:
        try:
            self._w.close()
        except Exception as exc:
            self._cleanup()
            raise RenderError(f"render: mp4 encoding failed: {str(exc).splitlines()[0]}") from None
        try:
            fd = os.open(self.tmp, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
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


def _half(frame: np.ndarray) -> np.ndarray:
    """Frame at half resolution (2x2 box filter; even sizes)."""
    f = frame.astype(np.uint16)
    h, w = f.shape[0] // 2 * 2, f.shape[1] // 2 * 2
    f = f[:h, :w]
    return ((f[0::2, 0::2] + f[1::2, 0::2] + f[0::2, 1::2] + f[1::2, 1::2] + 2) // 4).astype(np.uint8)


def _gif_bytes(frames: list[np.ndarray], fps: float) -> bytes:
    import imageio.v3 as iio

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
      caption: an extra line shown at the top of every frame (e.g. the scenario name).
      gif: also write a GIF (half resolution, <= 15 fps) next to an .mp4 (same stem).
      snapshots: N > 0 writes N evenly spaced frames side by side as one PNG (paper Fig. 5).
      snapshot_path: that PNG; default ``<out stem>_snapshots.png`` next to the video.
      shadows: render shadows (about 6x slower with Mesa's software EGL).

    Returns:
      RenderResult. Raises InputError on bad arguments, RenderError without EGL.
    """
    t_start = _time.perf_counter()
    if not isinstance(scene, Scene):
        raise InputError(f"scene: expected fttestbed.Scene, got {type(scene).__name__}")
    robot = scene.robot
    t, q = _check_trajectory(scene, time, qpos)
    fps = _finite_float(fps, "fps", "Hz")
    if not 0 < fps <= 240:
        raise InputError(f"fps: must be in (0, 240] [Hz], got {fps!r}")
    width = _positive_int(width, "width", 16, even=True)
    height = _positive_int(height, "height", 16, even=True)
    if width > 8192 or height > 8192:
        raise InputError(f"width/height: at most 8192 px, got {width}x{height}")
    snapshots = _positive_int(snapshots, "snapshots", 0)
    fail_idx = None
    if fail_joint is not None:
        fail_idx = robot.check_joint(fail_joint)
        fail_time = t[0] if fail_time is None else _finite_float(fail_time, "fail_time", "s")
    elif fail_time is not None:
        raise InputError(f"fail_time: given ({fail_time!r}) without a fail_joint")
    if caption is not None and not isinstance(caption, str):
        raise InputError(f"caption: expected a string, got {type(caption).__name__}")
    out = Path(out_path)
    if out.suffix.lower() not in VIDEO_SUFFIXES:
        raise InputError(f"out_path: {str(out)!r} must end in one of {', '.join(VIDEO_SUFFIXES)}")
    gif_only = out.suffix.lower() == ".gif"
    gif_path = out if gif_only else (out.with_suffix(".gif") if gif else None)
    snap = None
    if snapshots:
        snap = Path(snapshot_path) if snapshot_path is not None else out.with_name(out.stem + "_snapshots.png")
        if snap.suffix.lower() != ".png":
            raise InputError(f"snapshot_path: {str(snap)!r} must end in .png")
    elif snapshot_path is not None:
        raise InputError("snapshot_path: given without snapshots > 0")

    frame_t, frame_q = _resample(robot, t, q, fps)
    nframes = len(frame_t)
    if snapshots > nframes:
        raise InputError(f"snapshots: {snapshots} > the {nframes} frames of this trajectory")
    snap_idx = set(np.linspace(0, nframes - 1, snapshots).round().astype(int).tolist()) if snapshots else set()
    gif_step = max(1, int(round(fps / GIF_MAX_FPS))) if gif_path is not None else 0

    # render model: a copy with a large enough off-screen buffer and the highlight colours
    model = copy.copy(scene.model)
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
    data = mujoco.MjData(model)
    obstacles = set(int(i) for i in scene.obstacle_geom_ids)
    highlight = np.zeros(0, dtype=int)
    if fail_idx is not None:
        body = int(model.jnt_bodyid[fail_idx])
        vis = _visual_geoms(model, obstacles)
        highlight = vis[model.geom_bodyid[vis] == body]
    normal_rgba = model.geom_rgba[highlight].copy()
    normal_mat = model.geom_matid[highlight].copy()

    opt = mujoco.MjvOption()
    opt.geomgroup[:] = VISIBLE_GROUPS
    cam = scene_camera(scene, frame_q, width, height)

    size = max(10, int(round(height / 26)))
    margin = max(4, size // 2)
    fail_line_before = fail_line_after = None
    if fail_idx is not None:
        fail_line_before = f"joint {fail_idx + 1} locks at t = {fail_time:.2f} s"
        fail_line_after = f"joint {fail_idx + 1} locked at t = {fail_time:.2f} s"

    out.parent.mkdir(parents=True, exist_ok=True)
    if snap is not None:
        snap.parent.mkdir(parents=True, exist_ok=True)
    renderer = _renderer(model, height, width)
    writer = None
    gif_frames: list[np.ndarray] = []
    snap_frames: list[np.ndarray] = []
    render_time = 0.0
    try:
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = bool(shadows)
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = bool(shadows)
        if not gif_only:
            writer = _Mp4Writer(out, fps)
        failed_drawn = False
        frame = np.empty((height, width, 3), dtype=np.uint8)
        for k in range(nframes):
            tk = float(frame_t[k])
            failed = fail_idx is not None and tk >= fail_time - 1e-9
            if failed != failed_drawn and len(highlight):
                if failed:
                    model.geom_rgba[highlight] = FAILED_RGBA
                    model.geom_matid[highlight] = -1
                else:
                    model.geom_rgba[highlight] = normal_rgba
                    model.geom_matid[highlight] = normal_mat
                failed_drawn = failed
            r0 = _time.perf_counter()
            data.qpos[:] = frame_q[k]
            mujoco.mj_kinematics(model, data)
            mujoco.mj_camlight(model, data)
            renderer.update_scene(data, cam, opt)
            renderer.render(out=frame)
            render_time += _time.perf_counter() - r0
            img = frame.copy()
            y = margin
            if caption:
                y += _blit(img, caption, size, margin, y) + 2
            if fail_idx is not None:
                if failed:
                    _blit(img, fail_line_after, size, margin, y, FAILED_TEXT_RGB)
                else:
                    _blit(img, fail_line_before, size, margin, y)
            _blit(img, f"t = {tk:6.2f} s", size, margin, height - margin, anchor_bottom=True)
            if writer is not None:
                writer.append(img)
            if gif_step and k % gif_step == 0:
                gif_frames.append(_half(img))
            if k in snap_idx:
                snap_frames.append(img)
        if gif_path is not None:
            atomic_write(gif_path, _gif_bytes(gif_frames, fps / gif_step))
        if snap is not None:
            atomic_write(snap, _png_bytes(_strip(snap_frames)))
        if writer is not None:
            writer.commit()
            writer = None
    finally:
        if writer is not None:
            writer.abort()
        renderer.close()

    return RenderResult(
        video_path=str(out),
        frames=nframes,
        snapshot_path=str(snap) if snap is not None else None,
        wall_time=_time.perf_counter() - t_start,
        gif_path=str(gif_path) if gif_path is not None else None,
        width=width,
        height=height,
        fps=fps,
        frame_time=render_time / max(nframes, 1),
    )


def frame_time(scene: Scene, q: Sequence[float] | None = None, width: int = 640, height: int = 480,
               shadows: bool = False, repeats: int = 10) -> float:
    """Mean time to pose and render one frame of ``scene`` at ``q`` (default: home) [s]."""
    q = scene.robot.home if q is None else scene.robot.check_q(q)
    model = copy.copy(scene.model)
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
    data = mujoco.MjData(model)
    cam = scene_camera(scene, np.asarray([q]), width, height)
    opt = mujoco.MjvOption()
    opt.geomgroup[:] = VISIBLE_GROUPS
    renderer = _renderer(model, height, width)
    try:
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = bool(shadows)
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = bool(shadows)
        out = np.empty((height, width, 3), dtype=np.uint8)
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_camlight(model, data)
        renderer.update_scene(data, cam, opt)
        renderer.render(out=out)  # warm-up
        t0 = _time.perf_counter()
        for _ in range(repeats):
            mujoco.mj_kinematics(model, data)
            renderer.update_scene(data, cam, opt)
            renderer.render(out=out)
        return (_time.perf_counter() - t0) / repeats
    finally:
        renderer.close()


__all__ = ["render_trajectory", "RenderResult", "RenderError", "frame_time", "scene_camera"]
