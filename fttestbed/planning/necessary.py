"""The necessary condition (paper eq. 6): every tolerant H_i(θ_s) must cross the goal arc.

For a start candidate θ_s and an obstacle-free arc of M_g: each wrapping joint of the arc
is shifted by the 2 pi multiple that puts θ_si inside its range (``shift_multiples``); the
crossings of θ_i = θ_si along the arc are located (``crossings``); γ_g is a shortest
window of the arc holding one crossing of every tolerant joint (``windows``), sampled at
the exact hits (Newton with joint i held, ``exact_hit``) and the arc samples in between.
A critical joint whose θ_si already equals γ_gi along the whole arc (``in_hyperplane``:
excursion below CRITICAL_EXCURSION) is tolerated too (the coincident-projection exception).
The exact θ_s search (``joint_ranges``, ``feasible_intervals``, ``start_candidates``) solves
eq. 6 for θ_s directly on the free arcs of M_s.

Why one module: these are the rules of where a hyperplane meets M_g, and the audit's goal
targets (experiments/audit_targets.py) use the same functions, so that the audit and the
planner agree.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple
from collections.abc import Sequence

import numpy as np

from ..kinematics.angles import TWO_PI, wrap_delta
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


def crossings(arc: np.ndarray, ts: np.ndarray, i: int) -> list[float]:
    """Fractional sample indices where arc[:, i] crosses ts[i] (ascending)."""
    f = arc[:, i] - ts[i]
    a, b = f[:-1], f[1:]
    j = np.flatnonzero((a == 0.0) | (a * b < 0))
    x = j + np.where(a[j] == 0.0, 0.0, a[j] / np.where(a[j] == 0.0, 1.0, a[j] - b[j]))
    out = [float(v) for v in x]
    if f[-1] == 0.0:
        out.append(float(len(f) - 1))
    return out


def windows(hits: dict[int, list[float]], limit: int) -> list[tuple[float, float, dict[int, float]]]:
    """Shortest index windows holding one hit of every joint: [(lo, hi, chosen hit per joint)].

    For each hit value e (ascending), every joint takes its first hit >= e; the window spans
    those choices. Windows are ordered by length (stable), duplicates dropped, at most ``limit``.
    """
    keys = list(hits)
    H = [np.sort(np.asarray(hits[i], dtype=float)) for i in keys]
    if not H or any(len(h) == 0 for h in H):
        return []
    events = np.unique(np.concatenate(H))
    idx = [np.searchsorted(h, events, side="left") for h in H]
    ok = np.all([k < len(h) for k, h in zip(idx, H)], axis=0)
    if not ok.any():
        return []
    ch = np.array([h[np.minimum(k, len(h) - 1)] for k, h in zip(idx, H)])[:, ok]  # (J, E)
    lo, hi = ch.min(axis=0), ch.max(axis=0)
    order = np.argsort(hi - lo, kind="stable")
    out, seen = [], set()
    for e in order:
        key = (round(float(lo[e]), 6), round(float(hi[e]), 6))
        if key in seen:
            continue
        seen.add(key)
        out.append((float(lo[e]), float(hi[e]), {i: float(ch[j, e]) for j, i in enumerate(keys)}))
        if len(out) == limit:
            break
    return out


def shift_multiples(robot: Robot, r: JointRanges, ts: np.ndarray, critical: set[int] | frozenset[int],
                    arc0: np.ndarray) -> np.ndarray:
    """(n, dof) the 2 pi multiples that shift each wrapping joint of an arc (of ranges ``r``,
    first sample ``arc0`` (dof,)) so that θ_si of each row of ``ts`` (n, dof) falls inside its
    range: the multiple nearest the range's middle; on critical joints the one nearest the
    arc's start."""
    ts = np.atleast_2d(ts)
    mid = 0.5 * (r.lo + r.hi)
    m_lo = np.ceil((ts - r.hi) / TWO_PI - 1e-12)
    m_hi = np.floor((ts - r.lo) / TWO_PI + 1e-12)
    near = np.round((ts - mid) / TWO_PI)
    m = np.where(m_lo <= m_hi, np.clip(near, m_lo, m_hi), near)
    crit = np.zeros(robot.dof, dtype=bool)
    crit[list(critical)] = True
    m = np.where(crit, np.round((ts - arc0) / TWO_PI), m)
    return np.where(np.asarray(robot.wraps, dtype=bool), m, 0.0)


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


def in_hyperplane(robot: Robot, arc: np.ndarray, i: int, value: float) -> bool:
    """The arc (N, dof) lies in H_i: θ_i = ``value`` (mod 2 pi on a wrapping joint): its θ_i
    excursion is below CRITICAL_EXCURSION and its first sample within COINCIDENT_TOL of it.
    The rule of the coincident exception, shared by the planner and the audit."""
    d = np.array([value - arc[0, i]])
    if robot.wraps[i]:
        d = wrap_delta(d, robot.wraps[i : i + 1])
    return bool(abs(d[0]) < COINCIDENT_TOL and np.ptp(arc[:, i]) < CRITICAL_EXCURSION)


def coincident_joints(robot: Robot, ts: np.ndarray, arc: np.ndarray, critical: set[int]) -> frozenset[int]:
    """0-based critical joints with θ_si = γ_gi (``in_hyperplane``) along a near-constant arc."""
    return frozenset(i for i in critical if in_hyperplane(robot, arc, i, ts[i]))


def window_pair(
    robot: Robot,
    goal: Pose,
    ts: np.ndarray,
    shifted: np.ndarray,
    hits: dict[int, list[float]],
    win: tuple[float, float, dict[int, float]],
    coincident: frozenset[int] = frozenset(),
) -> CandidatePair | None:
    """The pair (θ_s = ``ts``, γ_g = window ``win`` of the shifted arc) sampled at the exact
    hyperplane hits (Newton with joint i held) and the arc samples in between, or None if a hit
    does not converge or the window is degenerate."""
    lo, hi, _ = win
    inside = sorted((h, i) for i, hs in hits.items() for h in hs if lo - 1e-12 <= h <= hi + 1e-12)
    pts: list[tuple[float, np.ndarray, list[int]]] = []
    for h, i in inside:
        q = exact_hit(robot, goal, shifted, h, i, ts[i])
        if q is None:
            return None
        pts.append((h, q, [i]))
    j0, j1 = int(np.floor(lo)) + 1, int(np.ceil(hi))
    for j in range(j0, j1):
        if lo < j < hi:
            pts.append((float(j), shifted[j], []))
    if hi - lo < 1e-9:
        # every hit at one point (e.g. a single tolerated joint): γ_g = that point and its
        # neighbouring arc samples, so the surface is a strip around the hit path
        for j in (int(np.ceil(lo - 1e-9)) - 1, int(np.floor(hi + 1e-9)) + 1):
            if 0 <= j < len(shifted):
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
        return None  # every hit at one point: a degenerate arc
    seg = np.linalg.norm(np.diff(window, axis=0), axis=1)
    L = seg.sum()
    if L <= 0:
        return None
    u = np.concatenate([[0.0], np.cumsum(seg) / L])
    u[-1] = 1.0  # exactly (cumsum / L may round to 1 + 1 ulp)
    hits_u: list[list[float]] = [[] for _ in range(robot.dof)]
    for uu, m in zip(u, merged):
        for i in m[2]:
            hits_u[i].append(float(uu))
    score = robot.path_length(window) + float(robot.joint_distance(window[len(window) // 2], ts))
    return CandidatePair(ts, window, u, tuple(tuple(m[2]) for m in merged),
                         tuple(tuple(h) for h in hits_u), score, coincident)


def window_score(robot: Robot, ts: np.ndarray, shifted: np.ndarray,
                 win: tuple[float, float, dict[int, float]]) -> float:
    """``CandidatePair.score`` of a window estimated from the arc samples (no Newton) [m]."""
    lo, hi, _ = win
    j0, j1 = int(np.floor(lo)), min(int(np.ceil(hi)), len(shifted) - 1)
    W = shifted[j0 : j1 + 1]
    return robot.path_length(W) + float(robot.joint_distance(W[len(W) // 2], ts))


# ------------------------------------------------------------------ exact θ_s search
class JointRanges(NamedTuple):
    """The θ_i range of a continuous goal arc: H_i(θ_s) meets the arc iff θ_si is in it."""

    lo: np.ndarray
    """(dof,) smallest θ_i on the arc [rad] (unwrapped arc coordinates)."""
    hi: np.ndarray
    """(dof,) largest θ_i on the arc [rad]."""
    full: np.ndarray
    """(dof,) bool: the arc covers every angle of a wrapping joint (hi - lo >= 2 pi)."""
    wraps: np.ndarray
    """(dof,) bool: the range repeats every 2 pi (Robot.wraps)."""


def joint_ranges(robot: Robot, arc: np.ndarray) -> JointRanges:
    """θ_i ranges of ``arc`` (N, dof): by continuity the arc takes every value in [lo_i, hi_i]."""
    lo, hi = arc.min(axis=0), arc.max(axis=0)
    wraps = np.asarray(robot.wraps, dtype=bool)
    return JointRanges(lo, hi, wraps & (hi - lo >= TWO_PI - 1e-12), wraps)


def hyperplane_slack(r: JointRanges, X: np.ndarray) -> np.ndarray:
    """(..., dof) signed slack [rad] of θ_s = X (..., dof) to each arc range: the distance of
    θ_si to the nearer end of [lo_i, hi_i] (+ 2 pi m on wrapping joints), positive inside,
    minus the distance to the range when outside (+inf where the range is full)."""
    y = np.where(r.wraps, r.lo + np.mod(X - r.lo, TWO_PI), X)
    inside = np.minimum(y - r.lo, r.hi - y)
    outside = -np.minimum(y - r.hi, r.lo + TWO_PI - y)
    s = np.where(r.wraps & (y > r.hi), outside, inside)
    return np.where(r.full, np.inf, s)


def feasible_intervals(r: JointRanges, S: np.ndarray, joints: Sequence[int],
                       breaks: np.ndarray | None = None) -> list[tuple[float, float]]:
    """Maximal intervals [t0, t1] of the polyline parameter t (fractional sample index of
    ``S`` (K, dof), a start arc of M_s) on which every H_i(θ_s(t)), i in ``joints``, meets the
    goal arc of ranges ``r`` (eq. 6 per joint: θ_si(t) in [lo_i, hi_i] mod 2 pi).

    Exact for the polyline when a chord crosses at most one range end per joint (chords are
    at most the manifold gap long, so this holds unless a range is narrower than a chord).
    ``breaks`` (K-1,) bool marks chords that are not part of the curve (between stacked arcs)."""
    J = list(joints)
    K = len(S)
    if K == 0:
        return []
    if not J:
        return [(0.0, float(K - 1))]
    sl = hyperplane_slack(r, S)[:, J]  # (K, |J|)
    ins = sl >= 0.0
    if K == 1:
        return [(0.0, 0.0)] if ins.all() else []
    xa, xb = S[:-1][:, J], S[1:][:, J]
    d = xb - xa
    lo, hi = r.lo[J], r.hi[J]
    wr = r.wraps[J]
    # the range copy holding the inside end point of each chord
    ref = np.where(ins[:-1], xa, xb)
    m = np.where(wr, np.floor((ref - lo) / TWO_PI), 0.0)
    lo_c, hi_c = lo + TWO_PI * m, hi + TWO_PI * m
    with np.errstate(divide="ignore", invalid="ignore"):
        # a inside, b outside: leaves through hi_c (moving up) or lo_c (moving down)
        s_exit = np.where(d > 0, (hi_c - xa) / d, (lo_c - xa) / d)
        # a outside, b inside: enters through lo_c (moving up) or hi_c (moving down)
        s_entry = np.where(d > 0, (lo_c - xa) / d, (hi_c - xa) / d)
    a_in, b_in = ins[:-1], ins[1:]
    s0 = np.where(a_in, 0.0, np.where(b_in, s_entry, 2.0))
    s1 = np.where(b_in, 1.0, np.where(a_in, s_exit, -1.0))
    s0 = np.clip(np.nan_to_num(s0, nan=0.0), 0.0, 2.0).max(axis=1)
    s1 = np.clip(np.nan_to_num(s1, nan=1.0), -1.0, 1.0).min(axis=1)
    if breaks is not None:
        s0[breaks], s1[breaks] = 2.0, -1.0
    singles = np.zeros(K, dtype=bool)  # feasible samples with no feasible chord on either side
    if breaks is not None:
        alone = np.concatenate([[True], breaks]) & np.concatenate([breaks, [True]])
        singles = alone & ins.all(axis=1)
    out: list[tuple[float, float]] = []
    ks = sorted([(float(k), float(k)) for k in np.flatnonzero(singles)]
                + [(k + float(s0[k]), k + float(s1[k])) for k in np.flatnonzero(s0 <= s1)])
    for t0, t1 in ks:
        if out and t0 <= out[-1][1] + 1e-12:
            out[-1] = (out[-1][0], t1)
        else:
            out.append((t0, t1))
    return out


class StartCandidate(NamedTuple):
    """A θ_s on an obstacle-free arc of M_s inside the feasible set of one goal arc."""

    theta_s: np.ndarray
    """(dof,) configuration [rad] on M_s."""
    slack: float
    """Smallest hyperplane slack over the tolerant joints [rad] (larger: hits further inside)."""


class Shortfall(NamedTuple):
    """How far the necessary condition is from holding for one goal arc (the best θ_s)."""

    joint: int
    """0-based joint with the largest deficit at the best θ_s."""
    deficit: float
    """Its deficit [rad]: how far θ_s joint lies outside the arc's θ range."""
    violated: tuple[int, ...]
    """0-based joints violated at the best θ_s (fewest violations, then smallest total deficit)."""
    deficits: np.ndarray
    """(dof,) deficit of each joint at the best θ_s [rad] (0 where its hyperplane meets the arc)."""
    per_joint: np.ndarray
    """(dof,) smallest deficit of each joint over all θ_s of M_s [rad] (0 where some θ_s meets it)."""


def start_candidates(
    robot: Robot,
    pose_project,
    start_arcs: Sequence[np.ndarray],
    arc: np.ndarray,
    joints: Sequence[int],
    cap: int,
    spacing: float,
    clear_ok=None,
) -> tuple[list[StartCandidate], Shortfall | None]:
    """θ_s candidates for one goal arc (at most ``cap``), best first, or ([], shortfall).

    The feasible set (``feasible_intervals``) of each obstacle-free start arc is computed;
    its best-slack point per interval comes first, then samples spread over the feasible
    set (greedy farthest-point, at least ``spacing`` [rad] apart, ∞-norm). A feasible
    interval too short to hold a sample contributes its midpoint, projected onto the start
    pose by ``pose_project`` and kept if ``clear_ok(q)`` (the obstacle-free check).
    """
    r = joint_ranges(robot, arc)
    J = list(joints)
    firsts: list[StartCandidate] = []
    pool_q: list[np.ndarray] = []
    pool_s: list[np.ndarray] = []
    S = np.vstack(start_arcs)  # one pass over every start arc: chords between arcs are breaks
    ends = np.cumsum([len(x) for x in start_arcs])[:-1]
    breaks = np.zeros(max(len(S) - 1, 0), dtype=bool)
    breaks[ends - 1] = True
    for t0, t1 in feasible_intervals(r, S, J, breaks):
        k0, k1 = int(np.ceil(t0 - 1e-9)), int(np.floor(t1 + 1e-9))
        if k1 >= k0:
            Q = S[k0 : k1 + 1]
            sl = hyperplane_slack(r, Q)[:, J].min(axis=1) if J else np.full(len(Q), np.inf)
            b = int(np.argmax(sl))
            firsts.append(StartCandidate(Q[b].copy(), float(sl[b])))
            pool_q.append(Q)
            pool_s.append(sl)
        elif pose_project is not None:
            t = 0.5 * (t0 + t1)
            k = min(int(t), len(S) - 2)
            q = pose_project(S[k] + (t - k) * (S[k + 1] - S[k]))
            if q is None:
                continue
            sl = float(hyperplane_slack(r, q)[J].min()) if J else np.inf
            if sl >= 0.0 and (clear_ok is None or clear_ok(q)):
                firsts.append(StartCandidate(q, sl))
    if not firsts:
        return [], shortfall(r, start_arcs, J)
    firsts.sort(key=lambda c: -c.slack)
    out = firsts[:cap]
    if len(out) < cap and pool_q:
        Q = np.vstack(pool_q)
        sl = np.concatenate(pool_s)
        chosen = np.array([c.theta_s for c in out])
        dmin = np.abs(Q[:, None, :] - chosen[None]).max(axis=2).min(axis=1)
        while len(out) < cap:
            k = int(np.argmax(dmin))
            if dmin[k] < spacing:
                break
            out.append(StartCandidate(Q[k].copy(), float(sl[k])))
            dmin = np.minimum(dmin, np.abs(Q - Q[k]).max(axis=1))
    return out, None


def shortfall(r: JointRanges, start_arcs: Sequence[np.ndarray], joints: Sequence[int]) -> Shortfall:
    """The ``Shortfall`` of a goal arc of ranges ``r`` over every sample of ``start_arcs``."""
    J = list(joints)
    S = np.vstack(start_arcs)
    deficit = np.zeros((len(S), len(r.lo)))
    deficit[:, J] = np.maximum(0.0, -hyperplane_slack(r, S)[:, J])
    nviol = np.count_nonzero(deficit > 0, axis=1)
    best = int(np.lexsort((deficit.sum(axis=1), nviol))[0])
    j = int(np.argmax(deficit[best]))
    return Shortfall(j, float(deficit[best, j]), tuple(int(i) for i in np.flatnonzero(deficit[best] > 0)),
                     deficit[best].copy(), deficit.min(axis=0))


__all__ = [
    "CandidatePair",
    "crossings",
    "windows",
    "exact_hit",
    "coincident_joints",
    "in_hyperplane",
    "WINDOWS_PER_ARC",
    "shift_multiples",
    "window_pair",
    "window_score",
    "JointRanges",
    "joint_ranges",
    "hyperplane_slack",
    "feasible_intervals",
    "StartCandidate",
    "Shortfall",
    "start_candidates",
    "shortfall",
]
