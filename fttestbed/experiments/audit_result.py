"""The audit's result: a failure-tolerance map of a path, and its audit.json codec.

``AuditResult`` holds one status per (audited joint, instant): ``reachable`` (an escape path
to the goal with that joint locked was found, and is kept), ``no_goal`` (no goal
configuration has the joint at that value: no motion of the other joints can reach the goal),
``not_found`` (the sampling planner ran out of time: not a proof that no escape exists) or
``path_collides`` (the audited path's segment at that instant is not collision free at the
margin: the path itself is unsafe there), and the path's colliding segments.

Why a module of its own: the result is what the CLI writes, what the picture
(``viz.audit_plot``) draws and what a later reader checks, independently of how the audit
was computed. ``to_dict``/``from_dict`` are the ``fttestbed.audit/1`` format (audit.json):
joints 1-based, instants in [0, 1], configurations and escape paths [rad], cell times [s],
the scenario and path digests ("sha256:" strings); ``from_dict`` names the first bad field.
``table`` is the text map the CLI prints.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io import atomic_write

#: Format tag of audit.json.
AUDIT_FORMAT = "fttestbed.audit/1"
#: Cell statuses, in map order.
STATUSES = ("reachable", "no_goal", "not_found", "path_collides")

#: audit.json problems
MSG_AUDIT_FORMAT = "{where}: not a fttestbed audit (format field missing or not {fmt!r})"
MSG_AUDIT_FIELD = "{where}: missing or malformed field {field!r}"


@dataclass(frozen=True)
class AuditResult:
    """A failure-tolerance map of a path: one status per (selected joint, instant)."""

    joints: tuple[int, ...]
    """Audited joints, 1-based."""
    instants: np.ndarray
    """(N,) path parameters t_k in [0, 1] (0 = first row, 1 = last row)."""
    configs: np.ndarray
    """(N, dof) q(t_k) [rad]: the configuration at which the joint locks."""
    status: tuple[tuple[str, ...], ...]
    """Per joint (as ``joints``), N statuses from STATUSES."""
    paths: dict[tuple[int, int], np.ndarray]
    """(joint 1-based, k 0-based instant index) -> (M, dof) escape path [rad] of each
    reachable cell: row 0 is configs[k] exactly, the joint constant, the last row on the
    goal pose."""
    cell_time_s: np.ndarray
    """(len(joints), N) wall time per cell [s] (goal targets + OMPL search)."""
    total_time_s: float
    """Wall time of the whole audit [s] (goal manifolds included)."""
    planner: str
    """OMPL planner name."""
    time_limit_s: float
    """OMPL budget per cell [s]."""
    scenario_digest: str
    """sha256 of the scenario's canonical JSON (``scenario_digest``)."""
    path_digest: str
    """sha256 of the audited (T, dof) path (``path_digest``)."""
    colliding_segments: tuple[int, ...] = ()
    """0-based segments (row j to j + 1) of the audited path not certified collision free at
    the margin; empty: the whole path is."""
    path_clearance_m: float | None = None
    """Smallest clearance [m] found on the audited path (its rows and the points its
    certification evaluated); None in files written before it was recorded."""
    margin_m: float | None = None
    """The scenario's margin [m] the path was certified with (None: not recorded)."""

    @property
    def path_collision_free(self) -> bool:
        """The audited path is certified collision free at the margin."""
        return not self.colliding_segments

    def counts(self) -> dict[int, dict[str, int]]:
        """joint (1-based) -> {status: number of instants}."""
        return {j: {s: row.count(s) for s in STATUSES} for j, row in zip(self.joints, self.status)}

    def cells(self, status: str) -> list[tuple[int, int]]:
        """(joint 1-based, k) of every cell with ``status``."""
        return [(j, k) for j, row in zip(self.joints, self.status) for k, s in enumerate(row) if s == status]

    def to_dict(self) -> dict:
        """audit.json content (format ``fttestbed.audit/1``)."""
        return {
            "format": AUDIT_FORMAT,
            "joints": list(self.joints),
            "instants": self.instants.tolist(),
            "configs": self.configs.tolist(),
            "status": [list(row) for row in self.status],
            "paths": {f"{j},{k}": P.tolist() for (j, k), P in sorted(self.paths.items())},
            "time_s": {"cells": self.cell_time_s.tolist(), "total": self.total_time_s},
            "planner": self.planner,
            "time_limit_s": self.time_limit_s,
            "scenario_digest": self.scenario_digest,
            "path_digest": self.path_digest,
            "colliding_segments": list(self.colliding_segments),
            "path_clearance_m": self.path_clearance_m,
            "margin_m": self.margin_m,
        }

    @classmethod
    def from_dict(cls, d: dict, where: str = "audit") -> AuditResult:
        """Parse ``to_dict`` output (InputError naming the field on bad data)."""
        if not isinstance(d, dict) or d.get("format") != AUDIT_FORMAT:
            raise InputError(MSG_AUDIT_FORMAT.format(where=where, fmt=AUDIT_FORMAT))
        field = "joints"
        try:
            joints = tuple(int(j) for j in d["joints"])
            field = "instants"
            instants = np.asarray(d["instants"], dtype=float).reshape(-1)
            field = "configs"
            configs = np.asarray(d["configs"], dtype=float)
            if configs.ndim != 2 or len(configs) != len(instants):
                raise ValueError
            field = "status"
            status = tuple(tuple(str(s) for s in row) for row in d["status"])
            if len(status) != len(joints) or any(len(r) != len(instants) or set(r) - set(STATUSES) for r in status):
                raise ValueError
            field = "paths"
            paths = {}
            for key, P in d["paths"].items():
                j, k = (int(x) for x in key.split(","))
                paths[(j, k)] = np.asarray(P, dtype=float)
            field = "time_s"
            cell_t = np.asarray(d["time_s"]["cells"], dtype=float)
            total = float(d["time_s"]["total"])
            field = "colliding_segments"
            colliding = tuple(int(j) for j in d.get("colliding_segments", ()))
            field = "path_clearance_m"
            clearance = None if d.get("path_clearance_m") is None else float(d["path_clearance_m"])
            margin = None if d.get("margin_m") is None else float(d["margin_m"])
            field = "planner"
            return cls(joints, instants, configs, status, paths, cell_t, total, str(d["planner"]),
                       float(d["time_limit_s"]), str(d["scenario_digest"]), str(d["path_digest"]), colliding,
                       clearance, margin)
        except (KeyError, TypeError, ValueError, AttributeError):
            raise InputError(MSG_AUDIT_FIELD.format(where=where, field=field)) from None

    def save(self, path: str | os.PathLike) -> Path:
        """Write audit.json atomically."""
        return atomic_write(path, json.dumps(self.to_dict()))

    def summary(self) -> str:
        """One line: whether the audited path itself is collision free at the margin."""
        m = "" if self.margin_m is None else f" {self.margin_m:g} m"
        if self.path_collision_free:
            return f"path: collision free at the margin{m}"
        segs = ", ".join(f"{j}-{j + 1}" for j in self.colliding_segments[:8])
        more = "" if len(self.colliding_segments) <= 8 else f" (+{len(self.colliding_segments) - 8} more)"
        c = "" if self.path_clearance_m is None else f", clearance down to {self.path_clearance_m:.4f} m"
        return (f"path: NOT collision free at the margin{m}: segments {segs}{more}{c}; "
                f"{len(self.cells('path_collides'))} cells path_collides")

    def table(self, width: int = 72) -> str:
        """Text map: one line per joint, one character per instant (``#`` reachable, ``x``
        no_goal, ``?`` not_found, ``!`` path_collides), then the counts, then :meth:`summary`.
        More than ``width`` instants are shown in bins (worst status of the bin: ``!`` over
        ``x`` over ``?`` over ``#``)."""
        n = len(self.instants)
        bins = np.array_split(np.arange(n), min(n, width)) if n else []
        mark = {"reachable": "#", "no_goal": "x", "not_found": "?", "path_collides": "!"}
        rank = {"reachable": 0, "not_found": 1, "no_goal": 2, "path_collides": 3}
        lines = [f"audit: {len(self.joints)} joints x {n} instants, planner {self.planner}, "
                 f"{self.time_limit_s:g} s per cell, {self.total_time_s:.1f} s in total",
                 "      t=0" + " " * max(0, len(bins) - 6) + "t=1   reach  no_goal  not_found  collides"]
        for j, row in zip(self.joints, self.status):
            chars = "".join(mark[max((row[k] for k in b), key=rank.__getitem__)] for b in bins)
            c = {s: row.count(s) for s in STATUSES}
            lines.append(f"  J{j:<2} {chars}  {c['reachable']:5d} {c['no_goal']:8d} {c['not_found']:10d} "
                         f"{c['path_collides']:9d}")
        lines.append("  # reachable, x no_goal, ? not_found (OMPL ran out of time: not a proof of impossibility), "
                     "! path_collides (the path itself is not collision free there)")
        lines.append(self.summary())
        return "\n".join(lines)


__all__ = ["AuditResult", "AUDIT_FORMAT", "STATUSES", "MSG_AUDIT_FORMAT", "MSG_AUDIT_FIELD"]
