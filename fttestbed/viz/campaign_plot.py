"""A campaign at a glance: per joint, each trial's outcome and smallest clearance vs failure time.

One panel per failed joint (1-based), x = failure time [s], y = smallest robot-obstacle
clearance over the trial [mm]. A trial that reached the goal without any obstacle contact is
a green dot; a miss or a contact is a red cross; hollow markers are trials whose joint is not
failure tolerant for its plan (critical: misses are expected there). The dashed line is the
plan's safety margin when the records name it, the solid one zero clearance (contact). The
title counts trials, goals reached and contact trials per scenario and mode.

Input: the campaign's JSON-lines records (``fttestbed campaign -o results.jsonl``), as a
path or as a list of dicts. Fields read per record: ``scenario``, ``mode``, ``joint``,
``time_s``, ``reached``, ``min_clearance_m``, ``obstacle_contact_steps``,
``expected_tolerant`` and, optionally, ``position_error_m`` and ``margin_m``.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from ..errors import InputError
from .plot import check_output_path, new_figure, save_figure

#: Fields every campaign record must carry for the picture.
FIELDS = ("joint", "time_s", "reached", "min_clearance_m")
#: Marker colours: success (reached, no contact), failure (miss or contact).
OK_COLOR = "tab:green"
BAD_COLOR = "tab:red"
#: Panels per row.
COLUMNS = 4

MSG_NO_FILE = "campaign: no such file {path!r}"
MSG_BAD_LINE = "campaign: {path}:{line}: not a JSON record ({why})"
MSG_MISSING = "campaign: record {index} has no field {field!r}; needs " + ", ".join(FIELDS)
MSG_EMPTY = "campaign: no trial records to plot"


def read_records(path: str | os.PathLike) -> list[dict]:
    """The trial records of a campaign JSONL file (blank lines and a ``format`` header line
    skipped; a line that is not JSON is an InputError)."""
    p = Path(path)
    if not p.is_file():
        raise InputError(MSG_NO_FILE.format(path=str(p)))
    out = []
    with open(p, encoding="utf-8") as fh:
        for n, line in enumerate(fh, 1):
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
            except json.JSONDecodeError as exc:
                raise InputError(MSG_BAD_LINE.format(path=p, line=n, why=exc.msg)) from None
            if not isinstance(rec, dict):
                raise InputError(MSG_BAD_LINE.format(path=p, line=n, why="not an object"))
            if "format" in rec and "joint" not in rec:  # the campaign file's header line
                continue
            if rec.get("error"):  # a trial that raised: no outcome to draw
                continue
            out.append(rec)
    return out


def _check(records: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    if not records:
        raise InputError(MSG_EMPTY)
    for k, r in enumerate(records):
        for f in FIELDS:
            if f not in r:
                raise InputError(MSG_MISSING.format(index=k, field=f))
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
    margins = sorted({float(r["margin_m"]) for r in recs if r.get("margin_m") is not None})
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
                label = ("reached, no contact" if success else "missed or contact") + ("" if tolerant else " (critical joint)")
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


__all__ = ["plot_campaign", "read_records", "summary_line", "FIELDS"]
