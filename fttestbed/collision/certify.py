"""Certified free space from sampled clearances: the one home of the Lipschitz bound.

Clearance c(q) (smallest robot-obstacle distance [m]) is 1-Lipschitz in the weighted joint
distance ``w(a, b) = sum_i R_i |a_i - b_i|`` (Robot.lipschitz), because no point of the
robot moves farther than w when the configuration changes along a straight joint-space
segment. Hence, with margin m:

* segment a-b keeps clearance >= m everywhere if ``c_a + c_b - w(a, b) >= 2 m``
  (every p on the segment has ``w(p, a) + w(p, b) = w(a, b)``);
* the convex hull of points V keeps clearance >= m if some vertex v has
  ``c_v - m >= max_u w(u, v)`` (norms are convex); surface.py applies this to triangles;
* a row k of a dense sequence between evaluated rows a, b has
  ``c_k >= max(c_a - w(a, k), c_b - w(b, k))`` (``step_clearances``).

These are exact sufficient conditions: nothing between checked samples can come closer
than m, whatever the sampling resolution.
"""

from __future__ import annotations

from typing import Callable

import numpy as np


#: Default evaluation stride of ``step_clearances`` (every 8th row, then the undecided ones).
STEP_STRIDE = 8


def segment_certified(w: np.ndarray, ca: np.ndarray, cb: np.ndarray, margin: float) -> np.ndarray:
    """(N,) bool: segments of weighted length ``w`` [m] with end clearances ca, cb [m] keep ``margin``."""
    return (ca >= margin) & (cb >= margin) & (ca + cb - w >= 2.0 * margin)


def hull_certified(P: np.ndarray, C: np.ndarray, W: np.ndarray, margin: float) -> np.ndarray:
    """(n,) bool: the convex hulls of n point sets P (n, k, dof) [rad] keep ``margin`` [m].

    C (n, k) are the corner clearances [m], W (dof,) the Lipschitz weights (Robot.lipschitz).
    A hull is certified if every corner keeps the margin and some corner v has
    ``c_v - margin >= max_u w(u, v)``.
    """
    D = np.abs(P[:, :, None, :] - P[:, None, :, :]) @ W  # (n, k, k)
    return np.all(C >= margin, axis=1) & np.any(C - margin >= D.max(axis=2), axis=1)


def certified_polyline(
    scene,
    pts: np.ndarray,
    margin: float,
    project: Callable[[np.ndarray], np.ndarray] | None = None,
    max_depth: int = 10,
    clear: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Certify a polyline (N, dof) [rad], refining uncertified segments by bisection.

    ``project`` maps inserted midpoints (e.g. back onto a manifold). Returns the refined
    points (M, dof), per-segment certification (M-1,) bool and per-point clearance (M,) [m].
    A segment still uncertified after ``max_depth`` halvings counts as blocked.
    """
    robot = scene.robot
    pts = np.asarray(pts, dtype=float)
    c = scene.clearance_many(pts) if clear is None else np.asarray(clear, dtype=float)
    n = len(pts)
    if n < 2:
        return pts, np.zeros(0, dtype=bool), c
    # per original segment: list of (s, q, c) interior points and list of (s0, s1, ok)
    interior: list[list[tuple[float, np.ndarray, float]]] = [[] for _ in range(n - 1)]
    verdict: list[list[tuple[float, bool]]] = [[] for _ in range(n - 1)]
    w = robot.joint_distance(pts[1:], pts[:-1])
    ok = segment_certified(w, c[:-1], c[1:], margin)
    pending = []
    for i in range(n - 1):
        if ok[i]:
            verdict[i].append((0.0, True))
        elif c[i] < margin or c[i + 1] < margin:
            verdict[i].append((0.0, False))
        else:
            pending.append((i, 0.0, 1.0, pts[i], pts[i + 1], c[i], c[i + 1], 0))
    while pending:
        mids = np.array([(p[3] + p[4]) * 0.5 for p in pending])
        if project is not None:
            mids = np.array([project(m) for m in mids])
        cm = scene.clearance_many(mids)
        nxt = []
        for p, qm, cmid in zip(pending, mids, cm):
            i, s0, s1, qa, qb, ca, cb, depth = p
            sm = 0.5 * (s0 + s1)
            interior[i].append((sm, qm, float(cmid)))
            for a0, a1, xa, xb, da, db in ((s0, sm, qa, qm, ca, cmid), (sm, s1, qm, qb, cmid, cb)):
                if da < margin or db < margin:
                    verdict[i].append((a0, False))
                elif segment_certified(robot.joint_distance(xa, xb), da, db, margin):
                    verdict[i].append((a0, True))
                elif depth + 1 >= max_depth:
                    verdict[i].append((a0, False))
                else:
                    nxt.append((i, a0, a1, xa, xb, da, db, depth + 1))
        pending = nxt
    out_q, out_c, out_ok = [pts[0]], [c[0]], []
    for i in range(n - 1):
        for s, q, cc in sorted(interior[i], key=lambda t: t[0]):
            out_q.append(q)
            out_c.append(cc)
        out_q.append(pts[i + 1])
        out_c.append(c[i + 1])
        out_ok += [v for _, v in sorted(verdict[i], key=lambda t: t[0])]
    return np.array(out_q), np.array(out_ok, dtype=bool), np.array(out_c)


def step_clearances(scene, Q: np.ndarray, stride: int = STEP_STRIDE) -> tuple[float, int, float]:
    """(min clearance [m], number of rows with clearance < 0, clearance of the last row [m]) of
    a dense sequence of configurations ``Q`` (n, dof) [rad], exactly as if every row were evaluated.

    Clearance is evaluated (batched) at every ``stride``-th row and the last; a row ``k``
    between evaluated rows ``a`` and ``b`` has ``c_k >= max(c_a - w(a, k), c_b - w(b, k))``.
    Every row whose bound is below ``max(min so far, 0)`` is then evaluated too: the rows
    skipped can neither be in contact nor hold the minimum.
    """
    n = len(Q)
    coarse = np.unique(np.concatenate([np.arange(0, n, stride), [n - 1]]))
    c = np.full(n, np.nan)
    c[coarse] = scene.clearance_many(Q[coarse])
    if len(coarse) < n:
        robot = scene.robot
        seg = np.searchsorted(coarse, np.arange(n), side="right") - 1
        seg = np.minimum(seg, len(coarse) - 2)
        a, b = coarse[seg], coarse[seg + 1]
        lb = np.maximum(c[a] - robot.joint_distance(Q, Q[a]), c[b] - robot.joint_distance(Q, Q[b]))
        threshold = max(float(np.min(c[coarse])), 0.0)
        todo = np.flatnonzero(np.isnan(c) & (lb < threshold))
        if len(todo):
            c[todo] = scene.clearance_many(Q[todo])
    evaluated = ~np.isnan(c)
    return float(np.min(c[evaluated])), int(np.count_nonzero(c[evaluated] < 0.0)), float(c[-1])


__all__ = ["segment_certified", "hull_certified", "certified_polyline", "step_clearances", "STEP_STRIDE"]
