"""The necessary condition (paper eq. 6): every tolerant H_i(θ_s) must cross the goal arc.

For a start candidate θ_s and an obstacle-free arc of M_g: each wrapping joint of the arc
is shifted by the 2 pi multiple that puts θ_si inside its range (``shift_arc``); the
crossings of θ_i = θ_si along the arc are located (``crossings``); γ_g is a shortest
window of the arc holding one crossing of every tolerant joint (``windows``), sampled at
the exact hits (Newton with joint i held, ``exact_hit``) and the arc samples in between.
A critical joint whose θ_si already equals γ_gi along the whole arc (excursion below
CRITICAL_EXCURSION) is tolerated too (the coincident-projection exception).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple, Sequence

import numpy as np

from ..kinematics.angles import TWO_PI
from ..kinematics.ik import newton_project
from ..kinematics.pose import Pose
from ..kinematics.robot import Robot
from .measures import CRITICAL_EXCURSION
from .options import COINCIDENT_TOL, EXACT_TOL

#: Shortest windows kept per (θ_s, arc).
WINDOWS_PER_ARC = 3


@dataclass(frozen=True, eq=False)
class CandidatePair:
    """A (θ_s, γ_g) pair meeting the necessary condition, to be tried by the surface builder."""

    theta_s: np.ndarray
    """(dof,) start configuration [rad]."""
    window: np.ndarray
    """(M, dof) γ_g samples [rad] (shifted arc coordinates), exact hits included."""
    u: np.ndarray
    """(M,) arc-length parameter of each sample in [0, 1]."""
    is_hit: tuple[tuple[int, ...], ...]
    """(M,) per sample: the 0-based joints whose hyperplane H_i(θ_s) passes through it."""
    hits: tuple[tuple[float, ...], ...]
    """(dof,) per joint: every u where H_i(θ_s) crosses γ_g."""
    score: float
    """Weighted length of γ_g plus the distance from θ_s to its middle [m] (smaller first)."""
    coincident: frozenset[int] = frozenset()
    """0-based critical joints tolerated by the coincident exception."""


class PairSearch(NamedTuple):
    """Result of ``make_pairs`` for one (θ_s, arc)."""

    pairs: list[CandidatePair]
    """Pairs found (empty if some joint misses the arc, or no window is usable)."""
    missing: tuple[int, ...]
    """0-based tolerant joints whose hyperplane crosses no point of the arc."""


def shift_arc(robot: Robot, arc: np.ndarray, ts: np.ndarray, critical: set[int] | frozenset[int]) -> np.ndarray:
    """Shift each wrapping joint of ``arc`` (N, dof) by 2 pi m so that θ_si falls inside its range."""
    out = arc.copy()
    for i in range(robot.dof):
        lo, hi = arc[:, i].min(), arc[:, i].max()
        if not robot.wraps[i]:
            continue
        if i in critical:
            m = np.round((ts[i] - arc[0, i]) / TWO_PI)
        else:
            ms = np.arange(np.ceil((ts[i] - hi) / TWO_PI - 1e-12), np.floor((ts[i] - lo) / TWO_PI + 1e-12) + 1)
            if len(ms) == 0:
                m = np.round((ts[i] - 0.5 * (lo + hi)) / TWO_PI)
            else:
                m = ms[np.argmin(np.abs(0.5 * (lo + hi) + TWO_PI * ms - ts[i]))]
        out[:, i] += TWO_PI * m
    return out


def crossings(arc: np.ndarray, ts: np.ndarray, i: int) -> list[float]:
    """Fractional sample indices where arc[:, i] crosses ts[i]."""
    f = arc[:, i] - ts[i]
    out = []
    for j in range(len(f) - 1):
        a, b = f[j], f[j + 1]
        if a == 0.0:
            out.append(float(j))
        elif a * b < 0:
            out.append(j + a / (a - b))
    if f[-1] == 0.0:
        out.append(float(len(f) - 1))
    return out


def windows(hits: dict[int, list[float]], limit: int) -> list[tuple[float, float, dict[int, float]]]:
    """Shortest index windows holding one hit of every joint: [(lo, hi, chosen hit per joint)]."""
    events = sorted((h, i) for i, hs in hits.items() for h in hs)
    out = []
    for lo, _ in events:
        chosen: dict[int, float] | None = {}
        for i, hs in hits.items():
            later = [h for h in hs if h >= lo]
            if not later:
                chosen = None
                break
            chosen[i] = min(later)
        if chosen is None:
            continue
        hi = max(chosen.values())
        lo_eff = min(chosen.values())
        out.append((lo_eff, hi, chosen))
    out.sort(key=lambda w: w[1] - w[0])
    uniq, seen = [], set()
    for w in out:
        key = (round(w[0], 6), round(w[1], 6))
        if key not in seen:
            seen.add(key)
            uniq.append(w)
    return uniq[:limit]


def exact_hit(robot: Robot, pose: Pose, arc: np.ndarray, x: float, i: int, value: float) -> np.ndarray | None:
    """The point of M_g near fractional index ``x`` of ``arc`` with θ_i = ``value`` exactly, or None."""
    j = min(int(np.floor(x)), len(arc) - 2)
    s = x - j
    guess = arc[j] + s * (arc[j + 1] - arc[j])
    guess[i] = value
    q, res, _ = newton_project(robot, guess, pose, tol=EXACT_TOL, max_iter=30, fixed=i)
    if res > 1e-10 or np.abs(q - guess).max() > 0.1:
        return None
    q[i] = value
    return q


def coincident_joints(robot: Robot, ts: np.ndarray, arc: np.ndarray, critical: set[int]) -> frozenset[int]:
    """0-based critical joints with θ_si = γ_gi (within COINCIDENT_TOL) along a near-constant arc."""
    out = set()
    for i in critical:
        d = robot.wrap_delta(np.array([ts - arc[0]]))[0][i] if robot.wraps[i] else ts[i] - arc[0, i]
        if abs(d) < COINCIDENT_TOL and np.ptp(arc[:, i]) < CRITICAL_EXCURSION:
            out.add(i)
    return frozenset(out)


def make_pairs(
    robot: Robot,
    goal: Pose,
    ts: np.ndarray,
    arc: np.ndarray,
    tolerant: Sequence[int],
    critical: set[int] | frozenset[int],
    coincident: frozenset[int] = frozenset(),
) -> PairSearch:
    """Pairs (θ_s = ``ts``, γ_g ⊂ ``arc``) meeting eq. 6 for the 0-based ``tolerant`` joints."""
    shifted = shift_arc(robot, arc, ts, critical)
    hits = {i: crossings(shifted, ts, i) for i in tolerant}
    missing = tuple(i for i, h in hits.items() if not h)
    if missing:
        return PairSearch([], missing)
    pairs = []
    for lo, hi, chosen in windows(hits, WINDOWS_PER_ARC):
        # exact points at every hit inside [lo, hi]
        inside = sorted((h, i) for i, hs in hits.items() for h in hs if lo - 1e-12 <= h <= hi + 1e-12)
        pts: list[tuple[float, np.ndarray, list[int]]] = []
        for h, i in inside:
            q = exact_hit(robot, goal, shifted, h, i, ts[i])
            if q is None:
                break
            pts.append((h, q, [i]))
        else:
            j0, j1 = int(np.floor(lo)) + 1, int(np.ceil(hi))
            for j in range(j0, j1):
                if lo < j < hi:
                    pts.append((float(j), shifted[j], []))
            pts.sort(key=lambda e: e[0])
            merged: list[tuple[float, np.ndarray, list[int]]] = []
            for h, q, js in pts:
                if merged and abs(h - merged[-1][0]) < 1e-9:
                    merged[-1][2].extend(js)
                    continue
                merged.append((h, q, list(js)))
            window = np.array([m[1] for m in merged])
            if len(window) < 2:
                # every hit at one point: a degenerate arc
                continue
            seg = np.linalg.norm(np.diff(window, axis=0), axis=1)
            L = seg.sum()
            if L <= 0:
                continue
            u = np.concatenate([[0.0], np.cumsum(seg) / L])
            u[-1] = 1.0  # exactly (cumsum / L may round to 1 + 1 ulp)
            hits_u: list[list[float]] = [[] for _ in range(robot.dof)]
            for uu, m in zip(u, merged):
                for i in m[2]:
                    hits_u[i].append(float(uu))
            score = robot.path_length(window) + float(robot.joint_distance(window[len(window) // 2], ts))
            pairs.append(CandidatePair(ts, window, u, tuple(tuple(m[2]) for m in merged),
                                       tuple(tuple(h) for h in hits_u), score, coincident))
    return PairSearch(pairs, ())


def candidate_pairs(
    robot: Robot, goal: Pose, starts: Sequence[np.ndarray], arcs: Sequence[np.ndarray], critical_all: set[int]
) -> tuple[list[CandidatePair], np.ndarray]:
    """Every pair of a start candidate and a goal arc meeting eq. 6, best score first, and
    (dof,) int: how often each joint missed an arc (to name the worst in the error)."""
    pairs: list[CandidatePair] = []
    miss_count = np.zeros(robot.dof, dtype=int)
    tolerant = [i for i in range(robot.dof) if i not in critical_all]
    for ts in starts:
        for a in arcs:
            coinc = coincident_joints(robot, ts, a, critical_all)
            found = make_pairs(robot, goal, ts, a, tolerant, critical_all - coinc, coinc)
            for i in found.missing:
                miss_count[i] += 1
            pairs += found.pairs
    pairs.sort(key=lambda p: p.score)
    return pairs, miss_count


__all__ = [
    "CandidatePair",
    "PairSearch",
    "shift_arc",
    "crossings",
    "windows",
    "exact_hit",
    "coincident_joints",
    "make_pairs",
    "candidate_pairs",
    "WINDOWS_PER_ARC",
]
