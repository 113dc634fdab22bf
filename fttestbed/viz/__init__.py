"""Pictures: off-screen EGL video renders and failure-surface plots (paper Fig. 4)."""

from __future__ import annotations

from .render import (
    frame_time,
    render_trajectory,
    RenderError,
    RenderResult,
    scene_camera,
)
from .plot import (
    check_pairs,
    default_pairs,
    PAPER_PAIRS,
    plot_failure_surface,
    plot_manifolds,
)

__all__ = [
    "frame_time",
    "render_trajectory",
    "RenderError",
    "RenderResult",
    "scene_camera",
    "check_pairs",
    "default_pairs",
    "PAPER_PAIRS",
    "plot_failure_surface",
    "plot_manifolds",
]
