"""Markers drawn into a trial's frames: 3-D geoms added to an ``MjvScene`` and 2-D text.

3-D (appended to ``scene.geoms`` after ``mjv_updateScene``, before ``mjr_render``):
``add_triad`` (an RGB frame: x red, y green, z blue), ``add_path`` (a polyline of capsules,
the tool's traced path), ``add_sphere`` and ``tint`` (re-colour geoms already in the scene,
e.g. the translucent ghost of the arm added with ``mjv_addGeoms``).
2-D (alpha-blended into the RGB image): ``blit_text`` (Pillow text on a dark box) and
``banner`` (large centred text, e.g. the "joint 3 locked" flash and the outcome caption).

Why a module: what the pictures *show* (goal, path, locked link, verdict) is kept apart from
how frames are made (:mod:`.render`) and framed (:mod:`.camera`).
"""

from __future__ import annotations

from functools import lru_cache
from collections.abc import Sequence

import mujoco
import numpy as np
from numpy.typing import ArrayLike
from PIL import Image, ImageDraw, ImageFont

#: Axis colours of a frame triad (x, y, z), RGBA 0..1.
TRIAD_RGBA = ((0.95, 0.1, 0.1, 1.0), (0.1, 0.85, 0.1, 1.0), (0.15, 0.35, 1.0, 1.0))
#: Normal caption text colour (RGB 0..255).
TEXT_RGB = (255, 255, 255)


def _free(scn: mujoco.MjvScene, n: int = 1) -> bool:
    return scn.ngeom + n <= scn.maxgeom


def _new_geom(scn: mujoco.MjvScene, gtype: int, size, pos, mat, rgba) -> mujoco.MjvGeom:
    g = scn.geoms[scn.ngeom]
    mujoco.mjv_initGeom(g, gtype, np.asarray(size, float), np.asarray(pos, float),
                        np.asarray(mat, float).reshape(9), np.asarray(rgba, np.float32))
    g.category = mujoco.mjtCatBit.mjCAT_DECOR
    scn.ngeom += 1
    return g


def add_sphere(scn: mujoco.MjvScene, pos: ArrayLike, radius: float, rgba: Sequence[float]) -> None:
    """A sphere of ``radius`` [m] at ``pos`` (3,) [m]."""
    if _free(scn):
        _new_geom(scn, mujoco.mjtGeom.mjGEOM_SPHERE, (radius, 0, 0), pos, np.eye(3), rgba)


def _connector(scn: mujoco.MjvScene, a: np.ndarray, b: np.ndarray, radius: float, rgba, gtype) -> None:
    if not _free(scn) or not np.linalg.norm(b - a) > 1e-9:
        return
    g = _new_geom(scn, gtype, (radius, 0, 0), a, np.eye(3), rgba)
    mujoco.mjv_connector(g, gtype, radius, a, b)


def add_triad(scn: mujoco.MjvScene, pos: ArrayLike, rot: np.ndarray, length: float = 0.12,
              radius: float = 0.008, alpha: float = 1.0) -> None:
    """The frame (``pos`` (3,) [m], rotation ``rot`` (3, 3), columns = axes) as x/y/z rods."""
    p = np.asarray(pos, dtype=float)
    R = np.asarray(rot, dtype=float).reshape(3, 3)
    for k in range(3):
        rgba = (*TRIAD_RGBA[k][:3], alpha)
        _connector(scn, p, p + length * R[:, k], radius, rgba, mujoco.mjtGeom.mjGEOM_CAPSULE)
    add_sphere(scn, p, 1.6 * radius, (1.0, 1.0, 1.0, alpha))


def add_path(scn: mujoco.MjvScene, points: np.ndarray, rgba: Sequence[float], radius: float = 0.006,
             max_segments: int = 240) -> None:
    """A polyline through ``points`` (N, 3) [m] as capsules (at most ``max_segments``)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(pts) < 2:
        return
    if len(pts) - 1 > max_segments:
        pts = pts[np.unique(np.linspace(0, len(pts) - 1, max_segments + 1).round().astype(int))]
    for a, b in zip(pts[:-1], pts[1:]):
        _connector(scn, a, b, radius, rgba, mujoco.mjtGeom.mjGEOM_CAPSULE)


def tint(scn: mujoco.MjvScene, first: int, rgba: Sequence[float]) -> None:
    """Re-colour scene geoms ``first..ngeom-1`` to ``rgba`` (no material: flat, maybe translucent)."""
    col = np.asarray(rgba, dtype=np.float32)
    for k in range(first, scn.ngeom):
        g = scn.geoms[k]
        g.rgba[:] = col
        g.matid = -1
        g.texid = -1
        g.category = mujoco.mjtCatBit.mjCAT_DECOR
        g.transparent = 1 if col[3] < 1 else 0


# ----------------------------------------------------------------------------- text
@lru_cache(maxsize=4)
def _font(size: int):
    try:
        from matplotlib import font_manager  # matplotlib: heavy, loaded only when a caption is drawn

        return ImageFont.truetype(font_manager.findfont("DejaVu Sans"), size)
    except Exception:  # no matplotlib font: Pillow's built-in one
        return ImageFont.load_default(size)


@lru_cache(maxsize=256)
def _text_bitmap(text: str, size: int, rgb: tuple[int, int, int], box_alpha: int) -> tuple[np.ndarray, np.ndarray]:
    """(rgb (h, w, 3) float, alpha (h, w, 1) float) of ``text`` on a translucent dark box."""
    font = _font(size)
    left, top, right, bottom = font.getbbox(text)
    pad = max(2, size // 4)
    w, h = right - left + 2 * pad, bottom - top + 2 * pad
    img = Image.new("RGBA", (w, h), (0, 0, 0, box_alpha))
    ImageDraw.Draw(img).text((pad - left, pad - top), text, font=font, fill=(*rgb, 255))
    a = np.asarray(img, dtype=np.float32) / 255.0
    return a[..., :3] * 255.0, a[..., 3:4]


def text_size(text: str, size: int) -> tuple[int, int]:
    """(width, height) [px] of ``blit_text``'s box."""
    _, alpha = _text_bitmap(text, size, TEXT_RGB, 150)
    return alpha.shape[1], alpha.shape[0]


def blit_text(frame: np.ndarray, text: str, size: int, x: int, y: int, rgb: Sequence[int] = TEXT_RGB,
              anchor_bottom: bool = False, opacity: float = 1.0, box_alpha: int = 150) -> int:
    """Alpha-blend ``text`` into ``frame`` at (x, y) (top-left, or bottom-left); return its height."""
    col, alpha = _text_bitmap(text, size, tuple(int(c) for c in rgb), int(box_alpha))
    h, w = alpha.shape[:2]
    H, W = frame.shape[:2]
    if anchor_bottom:
        y = y - h
    y0, x0 = max(y, 0), max(x, 0)
    y1, x1 = min(y + h, H), min(x + w, W)
    if y1 <= y0 or x1 <= x0 or opacity <= 0:
        return h
    c = col[y0 - y : y1 - y, x0 - x : x1 - x]
    a = alpha[y0 - y : y1 - y, x0 - x : x1 - x] * float(min(opacity, 1.0))
    region = frame[y0:y1, x0:x1].astype(np.float32)
    frame[y0:y1, x0:x1] = (region * (1.0 - a) + c * a + 0.5).astype(np.uint8)
    return h


def banner(frame: np.ndarray, text: str, size: int, rgb: Sequence[int], y: int, opacity: float = 1.0) -> int:
    """``text`` centred horizontally with its top at row ``y`` (darker box); return its height."""
    w, _ = text_size(text, size)
    x = max(0, (frame.shape[1] - w) // 2)
    return blit_text(frame, text, size, x, y, rgb, opacity=opacity, box_alpha=190)


__all__ = ["add_sphere", "add_triad", "add_path", "tint", "blit_text", "banner", "text_size", "TRIAD_RGBA", "TEXT_RGB"]
