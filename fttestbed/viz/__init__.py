"""Pictures: off-screen EGL renders of trials, camera framing, failure-surface and campaign plots.

* :mod:`.render`: videos (mp4/gif), snapshot strips and side-by-side compares of trials,
  drawn as :class:`~.render.RenderOptions` say;
* :mod:`.gl`: the off-screen GL context (EGL by default, ``MUJOCO_GL``);
* :mod:`.camera`: cameras that frame a trial, world-to-pixel projection;
* :mod:`.overlay`: goal triad, ghost, tool path, locked link, captions;
* :mod:`.plot`: the failure surface (paper Figs. 1, 4) and manifold plots (matplotlib,
  without pyplot, deterministic bytes);
* :mod:`.campaign_plot`: the campaign picture, read with the campaign file's own reader.

Why a layer near the top: pictures read plans, outcomes and campaign files but nothing in
the library depends on them (imports of matplotlib stay inside the plotting functions).
"""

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
