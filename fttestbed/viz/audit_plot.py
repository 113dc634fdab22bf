"""The audit's failure-tolerance map as a picture: joints x instants, coloured by status.

Draws an ``AuditResult`` (experiments/audit_result.py): one row per audited joint, one cell
per instant (green ``reachable``, red ``no_goal``, orange ``not_found``, black
``path_collides``), cell edges at the midpoints between instants (``cell_edges``), the status
counts in the legend and, when the audited path is not collision free, that in the title; the
format comes from the file's suffix (png by default) and the file is written atomically.

Why here: pictures live in viz/, above the experiments they draw, so the audit itself needs
no plotting library. matplotlib is used through ``Figure`` and its Agg canvas, never pyplot:
no global figure state or backend switch leaks into the caller (a notebook, a campaign
worker), and nothing is left open.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from ..experiments.audit_result import STATUSES, AuditResult
from ..io import atomic_write

#: Resolution of the picture [dots per inch].
DPI = 120
#: Colours of the statuses, in STATUSES order (reachable, no_goal, not_found, path_collides).
STATUS_COLOURS = ("#2ca02c", "#d62728", "#ff7f0e", "#000000")


def plot_audit(result: AuditResult, path: str | os.PathLike) -> Path:
    """Draw the map of ``result`` to an image file (format from the suffix, png by default), atomically."""
    # matplotlib: an optional heavy dependency, imported only to draw
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    path = Path(path)
    colours = list(STATUS_COLOURS)
    joints = result.joints
    grid = np.array([[STATUSES.index(s) for s in row] for row in result.status], dtype=float)
    n = len(result.instants)
    fig = Figure(figsize=(9.0, 0.4 * len(joints) + 1.4), dpi=DPI)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.pcolormesh(cell_edges(result.instants), np.arange(len(joints) + 1) + 0.5, grid,
                  cmap=ListedColormap(colours), norm=BoundaryNorm(np.arange(len(STATUSES) + 1) - 0.5, len(STATUSES)),
                  edgecolors="white", linewidth=0.3 if n <= 80 else 0.0)
    ax.set_yticks(np.arange(1, len(joints) + 1), [f"joint {j}" for j in joints])
    ax.set_ylim(len(joints) + 0.5, 0.5)
    ax.set_xlim(0.0, 1.0)
    ax.set_xlabel("path parameter t (0 = start, 1 = goal)")
    unsafe = "" if result.path_collision_free else "\nTHE PATH IS NOT COLLISION FREE (black: path_collides)"
    ax.set_title(f"Failure-tolerance map: goal still reachable with the joint locked at q(t)?\n"
                 f"{n} instants, OMPL {result.planner}, {result.time_limit_s:g} s per cell{unsafe}", fontsize=9)
    c = {s: sum(r.count(s) for r in result.status) for s in STATUSES}
    ax.legend(handles=[Patch(color=col, label=f"{s} ({c[s]})") for col, s in zip(colours, STATUSES)],
              loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    fig.tight_layout()
    buf = io.BytesIO()
    fmt = path.suffix.lstrip(".").lower() or "png"
    fig.savefig(buf, format=fmt, bbox_inches="tight", dpi=DPI)
    return atomic_write(path, buf.getvalue())


def cell_edges(t: np.ndarray) -> np.ndarray:
    """(N+1,) x edges of the map's cells around the instants (midpoints, clipped to [0, 1])."""
    if len(t) == 1:
        return np.array([0.0, 1.0])
    mid = 0.5 * (t[1:] + t[:-1])
    return np.concatenate([[0.0], mid, [1.0]])


__all__ = ["plot_audit", "cell_edges", "STATUS_COLOURS"]
