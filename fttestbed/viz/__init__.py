"""Pictures: off-screen EGL renders of trials, camera framing, failure-surface and campaign plots."""

from __future__ import annotations

from .render import (
    CAMERAS,
    frame_time,
    parse_size,
    pixel_coords,
    render_compare,
    render_trajectory,
    render_tracks,
    RenderError,
    RenderOptions,
    RenderResult,
    scene_camera,
    Track,
    Verdict,
)
from .plot import (
    check_pairs,
    default_pairs,
    ExecutedPath,
    load_trajectory,
    PAPER_PAIRS,
    plot_failure_surface,
    plot_manifolds,
)
from .campaign_plot import (
    plot_campaign,
    read_records,
    summary_line,
)

__all__ = [
    "CAMERAS",
    "frame_time",
    "parse_size",
    "pixel_coords",
    "render_compare",
    "render_trajectory",
    "render_tracks",
    "RenderError",
    "RenderOptions",
    "RenderResult",
    "scene_camera",
    "Track",
    "Verdict",
    "check_pairs",
    "default_pairs",
    "PAPER_PAIRS",
    "plot_failure_surface",
    "plot_manifolds",
    "ExecutedPath",
    "load_trajectory",
    "plot_campaign",
    "read_records",
    "summary_line",
]
