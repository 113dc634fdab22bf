"""An off-screen OpenGL renderer whose backend is chosen explicitly, at construction.

``mujoco.Renderer`` takes its GL backend from ``MUJOCO_GL`` as read when ``mujoco`` was
first imported; if a program imported mujoco before setting ``MUJOCO_GL=egl`` it gets GLFW,
which needs a display. ``OffscreenRenderer`` instead creates the context class that
``MUJOCO_GL`` names *now* (``egl`` by default; ``osmesa``, ``glfw``) from the public
``mujoco.egl`` / ``mujoco.osmesa`` / ``mujoco.glfw`` modules, so no mujoco internals are
touched. It exposes the ``MjvScene`` between ``update_scene`` and ``render``, so callers can
append their own geoms (markers, paths, ghosts: see :mod:`fttestbed.viz.overlay`).

Why: renders must work head-less in tests and CI (EGL on CPU) whatever imported mujoco first;
without a usable backend the error names ``MUJOCO_GL`` and the valid values.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable
from typing import Protocol, runtime_checkable

import mujoco
import numpy as np

from ..errors import FTError, first_line

#: MUJOCO_GL values -> the public mujoco module holding that backend's GLContext.
BACKENDS = {"egl": "mujoco.egl", "osmesa": "mujoco.osmesa", "glfw": "mujoco.glfw"}
#: Backend used when MUJOCO_GL is unset or empty.
DEFAULT_BACKEND = "egl"
#: Geoms one scene can hold (model geoms + overlay markers).
MAX_GEOM = 4000

MSG_NO_GL = (
    "render: no off-screen OpenGL context (MUJOCO_GL={backend}): {detail}; "
    "install EGL (e.g. apt-get install libegl1 libgl1-mesa-dri) or set MUJOCO_GL=osmesa"
)
MSG_BAD_BACKEND = "render: MUJOCO_GL={backend!r} is not an off-screen backend; valid: {valid}"


@runtime_checkable
class GLContext(Protocol):
    """What the renderer needs of a GL context (``mujoco.egl`` / ``osmesa`` / ``glfw``.GLContext)."""

    def make_current(self) -> None:
        """Make this context current on the calling thread."""

    def free(self) -> None:
        """Release the context."""


class RenderError(FTError):
    """No off-screen OpenGL context (EGL missing), or the video encoder failed."""


def backend_name() -> str:
    """The backend ``MUJOCO_GL`` names now (lower case; ``egl`` when unset)."""
    return os.environ.get("MUJOCO_GL", "").strip().lower() or DEFAULT_BACKEND


def _context_class(backend: str) -> Callable[[int, int], GLContext]:
    if backend not in BACKENDS:
        raise RenderError(MSG_BAD_BACKEND.format(backend=backend, valid=", ".join(BACKENDS)))
    return importlib.import_module(BACKENDS[backend]).GLContext


class OffscreenRenderer:
    """Renders ``model`` scenes into (height, width, 3) uint8 RGB images.

    Args:
      model: the model drawn (its ``vis.global_.offwidth/offheight`` must be >= the size).
      width, height: image size [px].
      shadows: shadows and reflections on (about 6x slower with Mesa's software EGL).

    Use ``update_scene(data, camera, option)``, optionally add geoms to ``scene``, then
    ``render(out)``. ``close()`` (or a ``with`` block) frees the GL context.
    """

    def __init__(self, model: mujoco.MjModel, width: int, height: int, shadows: bool = False):
        self.model = model
        self.width, self.height = int(width), int(height)
        self.scene = mujoco.MjvScene(model, maxgeom=MAX_GEOM)
        self.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = bool(shadows)
        self.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = bool(shadows)
        self._pert = mujoco.MjvPerturb()
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self._gl: GLContext | None = None
        self._con: mujoco.MjrContext | None = None
        backend = backend_name()
        cls = _context_class(backend)
        try:
            gl = self._gl = cls(self.width, self.height)
            gl.make_current()
            self._con = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100.value)
            mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._con)
        except Exception as exc:  # ImportError, mujoco.FatalError, GLError, RuntimeError ...
            self.close()
            raise RenderError(MSG_NO_GL.format(backend=backend, detail=first_line(exc))) from None
        self._flip = np.empty((self.height, self.width, 3), dtype=np.uint8)

    def update_scene(self, data: mujoco.MjData, camera: mujoco.MjvCamera, option: mujoco.MjvOption) -> None:
        """Rebuild ``scene`` from ``data`` seen by ``camera`` (drops geoms added before)."""
        mujoco.mjv_updateScene(self.model, data, option, self._pert, camera, mujoco.mjtCatBit.mjCAT_ALL.value,
                               self.scene)

    def add_geoms(self, data: mujoco.MjData, option: mujoco.MjvOption) -> int:
        """Append the geoms of another pose ``data`` (e.g. a ghost); return the first new index."""
        first = self.scene.ngeom
        mujoco.mjv_addGeoms(self.model, data, option, self._pert, mujoco.mjtCatBit.mjCAT_DYNAMIC.value, self.scene)
        return first

    def render(self, out: np.ndarray | None = None) -> np.ndarray:
        """Draw ``scene`` and read it back as (height, width, 3) uint8, top row first."""
        if self._gl is None:
            raise RenderError("render: the renderer is closed")
        self._gl.make_current()
        mujoco.mjr_render(self._rect, self.scene, self._con)
        mujoco.mjr_readPixels(self._flip, None, self._rect, self._con)
        if out is None:
            out = np.empty_like(self._flip)
        out[:] = self._flip[::-1]
        return out

    def close(self) -> None:
        if self._con is not None:
            try:
                if self._gl is not None:
                    self._gl.make_current()
                self._con.free()
            except Exception:
                pass
            self._con = None
        if self._gl is not None:
            try:
                self._gl.free()
            except Exception:
                pass
            self._gl = None

    def __enter__(self) -> OffscreenRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:
            pass


__all__ = ["OffscreenRenderer", "RenderError", "backend_name", "BACKENDS", "MSG_NO_GL", "MSG_BAD_BACKEND"]
