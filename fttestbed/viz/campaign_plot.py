"""A campaign at a glance: per joint, each trial's outcome and smallest clearance vs failure time.

One panel per failed joint (1-based), x = failure time [s], y = smallest robot-obstacle
clearance over the trial [mm]. A trial that reached the goal without any obstacle contact is
a green dot; a miss or a contact is a red cross; hollow markers are trials whose joint is not
failure tolerant for its plan (critical: misses are expected there). The dashed line is the
plan's certified safety margin (``certified_margin_m`` of the records), the solid one zero
clearance (contact). The title counts trials, goals reached and contact trials per scenario
and mode.

Input: the campaign's JSON-lines records (``fttestbed campaign -o results.jsonl``), as a
path or as a list of dicts. A path is read with the campaign file's own reader and every
check of a resume (:func:`fttestbed.experiments.campaign.record_validator`: line checksums,
each record against the header's seed, mode and failure draw; an edited line is an error
naming it, a torn last line of a running campaign is left out); trials that raised carry no
outcome and are not drawn. Fields read per record: ``scenario``, ``mode``, ``joint``,
``time_s``, ``reached``, ``min_clearance_m``, ``obstacle_contact_steps``,
``expected_tolerant`` and, optionally, ``certified_margin_m``.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from ..errors import InputError
from ..experiments.campaign import record_validator
from ..experiments.campaign_file import scan
from .plot import check_output_path, new_figure, save_figure

#: Fields every campaign record must carry for the picture.
FIELDS = ("joint", "time_s", "reached", "min_clearance_m")
#: Marker colours: success (reached, no contact), failure (miss or contact).
OK_COLOR = "tab:green"
BAD_COLOR = "tab:red"
#: Panels per row.
COLUMNS = 4

#: The record field of the margin line [m].
MARGIN_FIELD = "certified_margin_m"

MSG_NO_FILE = "campaign: no such file {path!r}"
MSG_RECORD_FIELD = "campaign: record {index} has no field {field!r}; needs " + ", ".join(FIELDS)
MSG_EMPTY = "campaign: no trial records to plot"


def read_records(path: str | os.PathLike) -> list[dict]:
    """The trial records with an outcome of a campaign file (see the module docstring)."""
    p = Path(path)
    if not p.exists():
        raise InputError(MSG_NO_FILE.format(path=str(p)))
    out: list[dict] = []
    scan(p, out.append, record_validator(p))
    return [r for r in out if not r.get("error")]


def _check(records: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    if not records:
        raise InputError(MSG_EMPTY)
    for k, r in enumerate(records):
        for f in FIELDS:
            if f not in r:
                raise InputError(MSG_RECORD_FIELD.format(index=k, field=f))
    return list(records)


def _clear_mm(r: Mapping[str, Any]) -> float:
    """Smallest clearance of a record [mm]; +inf when the scene has no obstacle (null in JSON)."""
    c = r["min_clearance_m"]
    return math.inf if c is None else float(c) * 1e3


def _success(r: Mapping[str, Any]) -> bool:
    return bool(r["reached"]) and int(r.get("obstacle_contact_steps", 0) or 0) == 0


def summary_line(records: Iterable[Mapping[str, Any]]) -> str:
    """E.g. "paper_a (kinematic): 40 trials, 40 reached, 0 with contact" per scenario and mode."""
    groups: dict[tuple[str, str], list] = {}
    for r in records:
        groups.setdefault((str(r.get("scenario", "?")), str(r.get("mode", "?"))), []).append(r)
    parts = []
    for (s, m), rs in sorted(groups.items()):
        reached = sum(bool(r["reached"]) for r in rs)
        touched = sum(int(r.get("obstacle_contact_steps", 0) or 0) > 0 for r in rs)
        parts.append(f"{s} ({m}): {len(rs)} trials, {reached} reached, {touched} with contact")
    return "; ".join(parts)


def plot_campaign(records: str | os.PathLike | Sequence[Mapping[str, Any]], out_path: str | os.PathLike) -> str:
    """Draw a campaign summary (see the module docstring); return the path written.

    ``records``: a campaign JSONL path or its list of record dicts. ``out_path``: .png, .pdf
    or .svg (written atomically; the same records give the same bytes).
    """
    check_output_path(out_path)
    recs = _check(read_records(records) if isinstance(records, (str, os.PathLike)) else list(records))
    joints = sorted({int(r["joint"]) for r in recs})
    n = len(joints)
    cols = min(n, COLUMNS)
    rows = -(-n // cols)
    fig = new_figure(3.3 * cols + 0.4, 2.7 * rows + 1.0)
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False, sharey=True)).reshape(-1)
    t_max = max(float(r["time_s"]) for r in recs)
    clear = np.array([_clear_mm(r) for r in recs])
    finite = clear[np.isfinite(clear)]
    y_lo = min(float(finite.min()), 0.0) if finite.size else 0.0
    y_hi = max(float(finite.max()), 1.0) if finite.size else 1.0
    pad = 0.08 * (y_hi - y_lo)
    margins = sorted({float(r[MARGIN_FIELD]) for r in recs if r.get(MARGIN_FIELD) is not None})
    for ax, j in zip(axes, joints):
        rs = [r for r in recs if int(r["joint"]) == j]
        ok = sum(_success(r) for r in rs)
        for success, color, marker in ((True, OK_COLOR, "o"), (False, BAD_COLOR, "X")):
            for tolerant in (True, False):
                sel = [r for r in rs if _success(r) == success and bool(r.get("expected_tolerant", True)) == tolerant]
                if not sel:
                    continue
                x = [float(r["time_s"]) for r in sel]
                y = [min(_clear_mm(r), y_hi) for r in sel]  # no obstacle at all: drawn on the top edge
                face = color if tolerant else "none"
                label = (("reached, no contact" if success else "missed or contact")
                         + ("" if tolerant else " (critical joint)"))
                ax.scatter(x, y, s=30 if success else 46, marker=marker, facecolors=face, edgecolors=color,
                           linewidths=1.2, zorder=3, label=label)
        ax.axhline(0.0, color="0.2", lw=0.8, zorder=1, label="contact (0 mm)")
        for m in margins:
            ax.axhline(m * 1e3, color="0.4", lw=0.8, ls="--", zorder=1, label=f"margin {m * 1e3:.0f} mm")
        crit = "" if all(bool(r.get("expected_tolerant", True)) for r in rs) else ", critical"
        ax.set_title(f"joint {j}: {ok}/{len(rs)} ok{crit}", fontsize=10,
                     color="black" if ok == len(rs) else BAD_COLOR)
        ax.set_xlim(-0.03 * t_max, 1.03 * t_max if t_max > 0 else 1.0)
        ax.set_ylim(y_lo - pad, y_hi + pad)
        ax.set_xlabel("failure time [s]", fontsize=9)
        ax.tick_params(labelsize=8)
        ax.grid(True, color="0.9", lw=0.6, zorder=0)
    for ax in axes[: len(axes) : cols]:
        ax.set_ylabel("smallest clearance [mm]", fontsize=9)
    for ax in axes[n:]:
        ax.set_visible(False)
    seen: dict[str, Any] = {}
    for ax in axes[:n]:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            seen.setdefault(lab, h)
    fig.legend(list(seen.values()), list(seen.keys()), loc="lower center", ncol=min(len(seen), 5), fontsize=8,
               frameon=False)
    fig.suptitle(summary_line(recs), fontsize=10)
    bottom = 0.45 / (2.7 * rows + 1.0)
    fig.tight_layout(rect=(0, bottom, 1, 1 - 0.45 / (2.7 * rows + 1.0)))
    return save_figure(fig, out_path)


__all__ = ["plot_campaign", "read_records", "summary_line", "FIELDS", "MARGIN_FIELD"]
