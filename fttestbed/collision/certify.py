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

Per geom (tighter, same proofs): clearance is the minimum over the robot's collision geoms g
of c_g, and c_g is 1-Lipschitz in ``w_g(a, b) = |a - b| @ W[g]`` with W = Scene.geom_lipschitz
(only the joints that carry g, with that geom's own reach). A segment or hull keeps the margin
if the bound holds for every geom (each may use its own vertex); since W[g] <= Robot.lipschitz
this certifies everything the whole-robot bound does, and far more near obstacles that only a
link close to the base approaches. The functions below take per-geom clearances (..., G) with
W (G, dof), or whole-robot clearances (...) with W (dof,).
"""

from __future__ import annotations

from contextlib import contextmanager
from contextvars import ContextVar
from typing import Callable, Iterator

import numpy as np


#: Default evaluation stride of ``step_clearances`` (every 8th row, then the undecided ones).
STEP_STRIDE = 8
#: Projected midpoints between two checks of the active time budget (``budget_check``).
CHECK_EVERY = 128

_BUDGET: ContextVar[Callable[[], None] | None] = ContextVar("fttestbed_certify_budget", default=None)


@contextmanager
def budget_check(check: Callable[[], None]) -> Iterator[None]:
    """Within the block, long certifications call ``check()`` between units of work (each
    refinement level, every CHECK_EVERY projections), so that a caller's time budget can stop
    them by raising (the planner's ``Deadline``)."""
    token = _BUDGET.set(check)
    try:
        yield
    finally:
        _BUDGET.reset(token)


def tick() -> None:
    """Call the active ``budget_check`` callback, if any."""
    check = _BUDGET.get()
    if check is not None:
        check()


def segment_certified(w: np.ndarray, ca: np.ndarray, cb: np.ndarray, margin: float) -> np.ndarray:
    """(N,) bool: segments of weighted length ``w`` [m] with end clearances ca, cb [m] keep ``margin``.

    Per geom: w, ca, cb (N, G) (w[:, g] = w_g) and the result is the AND over geoms."""
    ok = (ca >= margin) & (cb >= margin) & (ca + cb - w >= 2.0 * margin)
    return ok.all(axis=-1) if np.ndim(ca) == 2 else ok


def segment_weights(A: np.ndarray, B: np.ndarray, W: np.ndarray) -> np.ndarray:
    """Weighted lengths of segments A-B (..., dof): (...) for W (dof,), (..., G) for W (G, dof)."""
    D = np.abs(np.asarray(A) - np.asarray(B))
    return D @ W if np.ndim(W) == 1 else D @ np.asarray(W).T


def hull_certified(P: np.ndarray, C: np.ndarray, W: np.ndarray, margin: float) -> np.ndarray:
    """(n,) bool: the convex hulls of n point sets P (n, k, dof) [rad] keep ``margin`` [m].

    C (n, k) are the corner clearances [m], W (dof,) the Lipschitz weights (Robot.lipschitz).
    A hull is certified if every corner keeps the margin and some corner v has
    ``c_v - margin >= max_u w(u, v)``. Per geom: C (n, k, G), W (G, dof), and the condition
    must hold for every geom g (each with its own corner v).
    """
    if np.ndim(W) == 1:
        D = np.abs(P[:, :, None, :] - P[:, None, :, :]) @ W  # (n, k, k)
        return np.all(C >= margin, axis=1) & np.any(C - margin >= D.max(axis=2), axis=1)
    D = np.abs(P[:, :, None, :] - P[:, None, :, :]) @ np.asarray(W).T  # (n, k, k, G)
    per_geom = np.any(C - margin >= D.max(axis=2), axis=1)  # (n, G)
    return np.all(C >= margin, axis=(1, 2)) & per_geom.all(axis=1)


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
    A segment still uncertified after ``max_depth`` halvings counts as blocked. Uses the
    per-geom bound (``scene.clearance_geoms``, ``scene.geom_lipschitz``); ``clear`` may give
    the points' per-geom clearances (N, G) (or, whole-robot bound only, clearances (N,)).
    """
    pts = np.asarray(pts, dtype=float)
    if clear is not None and np.ndim(clear) == 1:
        evaluate, W = scene.clearance_many, scene.robot.lipschitz
    else:
        evaluate, W = scene.clearance_geoms, scene.geom_lipschitz
    c = evaluate(pts) if clear is None else np.asarray(clear, dtype=float)
    low = c.min(axis=-1) if c.ndim == 2 else c  # (N,) whole-robot clearance
    n = len(pts)
    if n < 2:
        return pts, np.zeros(0, dtype=bool), low
    # per original segment: list of (s, q, c) interior points and list of (s0, s1, ok)
    interior: list[list[tuple[float, np.ndarray, np.ndarray]]] = [[] for _ in range(n - 1)]
    verdict: list[list[tuple[float, bool]]] = [[] for _ in range(n - 1)]
    ok = segment_certified(segment_weights(pts[1:], pts[:-1], W), c[:-1], c[1:], margin)
    pending = []
    for i in range(n - 1):
        if ok[i]:
            verdict[i].append((0.0, True))
        elif low[i] < margin or low[i + 1] < margin:
            verdict[i].append((0.0, False))
        else:
            pending.append((i, 0.0, 1.0, pts[i], pts[i + 1], c[i], c[i + 1], 0))
    while pending:
        tick()
        mids = np.array([(p[3] + p[4]) * 0.5 for p in pending])
        if project is not None:
            out = []
            for k, m in enumerate(mids):
                if k % CHECK_EVERY == CHECK_EVERY - 1:
                    tick()
                out.append(project(m))
            mids = np.array(out)
        cm = evaluate(mids)
        qa = np.array([p[3] for p in pending])
        qb = np.array([p[4] for p in pending])
        ca = np.array([p[5] for p in pending])
        cb = np.array([p[6] for p in pending])
        lm = cm.min(axis=-1) if cm.ndim == 2 else cm
        ok_a = segment_certified(segment_weights(qa, mids, W), ca, cm, margin)
        ok_b = segment_certified(segment_weights(mids, qb, W), cm, cb, margin)
        nxt = []
        for k, p in enumerate(pending):
            i, s0, s1, xa, xb, da, db, depth = p
            sm = 0.5 * (s0 + s1)
            interior[i].append((sm, mids[k], cm[k]))
            for a0, a1, ya, yb, ea, eb, good in ((s0, sm, xa, mids[k], da, cm[k], ok_a[k]),
                                                 (sm, s1, mids[k], xb, cm[k], db, ok_b[k])):
                if lm[k] < margin:
                    verdict[i].append((a0, False))
                elif good:
                    verdict[i].append((a0, True))
                elif depth + 1 >= max_depth or np.min(ea) < margin or np.min(eb) < margin:
                    verdict[i].append((a0, False))
                else:
                    nxt.append((i, a0, a1, ya, yb, ea, eb, depth + 1))
        pending = nxt
    out_q, out_c, out_ok = [pts[0]], [low[0]], []
    for i in range(n - 1):
        for s_, q, cc in sorted(interior[i], key=lambda t: t[0]):
            out_q.append(q)
            out_c.append(np.min(cc))
        out_q.append(pts[i + 1])
        out_c.append(low[i + 1])
        out_ok += [v for _, v in sorted(verdict[i], key=lambda t: t[0])]
    return np.array(out_q), np.array(out_ok, dtype=bool), np.array(out_c)


def step_clearances(
    scene, Q: np.ndarray, stride: int = STEP_STRIDE, known_min: float = np.inf
) -> tuple[float, int, float]:
    """(min clearance [m], number of rows with clearance < 0, clearance of the last row [m]) of
    a dense sequence of configurations ``Q`` (n, dof) [rad], exactly as if every row were evaluated.

    ``known_min`` [m]: the caller's smallest clearance elsewhere (e.g. the rows before ``Q``);
    the first value returned is then ``min(known_min, min over Q)``, exact, and rows that
    cannot go below it need not be evaluated.

    Clearance is evaluated per geom (batched, ``Scene.clearance_geoms``) at every ``stride``-th
    row and the last, then refined level by level: a row ``k`` between evaluated neighbours
    ``a`` and ``b`` has ``c_k >= min_g max(c_ag - w_g(a, k), c_bg - w_g(b, k))`` (per-geom
    bound, module docstring); a row whose bound is at least ``max(min so far, 0)`` is settled
    (it can neither be in contact nor hold the minimum, and the minimum only decreases), and
    each interval still holding unsettled rows has its midpoint evaluated (all its unsettled
    rows once it has at most two), until every row is evaluated or settled.
    """
    Q = np.asarray(Q, dtype=float)
    n = len(Q)
    W = np.asarray(scene.geom_lipschitz).T  # (dof, G)
    coarse = np.unique(np.concatenate([np.arange(0, n, max(1, int(stride))), [n - 1]]))
    C = np.empty((n, W.shape[1]))
    C[coarse] = scene.clearance_geoms(Q[coarse])
    known = np.zeros(n, dtype=bool)
    known[coarse] = True
    best = min(float(known_min), float(C[coarse].min()))
    unsettled = ~known
    while True:
        rows = np.flatnonzero(unsettled)
        if not len(rows):
            break
        idx = np.flatnonzero(known)
        pos = np.searchsorted(idx, rows)  # rows lie strictly between idx[pos - 1] and idx[pos]
        a, b = idx[pos - 1], idx[pos]
        D = Q[rows]
        lb = np.maximum(C[a] - np.abs(D - Q[a]) @ W, C[b] - np.abs(D - Q[b]) @ W).min(axis=1)
        need = lb < max(best, 0.0)
        unsettled[rows[~need]] = False
        rows, a, b = rows[need], a[need], b[need]
        if not len(rows):
            break
        short = b - a <= 3
        new = np.unique(np.concatenate([rows[short], (a[~short] + b[~short]) // 2]))
        C[new] = scene.clearance_geoms(Q[new])
        known[new] = True
        unsettled[new] = False
        best = min(best, float(C[new].min()))
    low = C[known].min(axis=1)
    return min(float(known_min), float(low.min())), int(np.count_nonzero(low < 0.0)), float(C[-1].min())


__all__ = ["budget_check", "tick", "CHECK_EVERY", "segment_certified", "segment_weights", "hull_certified", "certified_polyline", "step_clearances", "STEP_STRIDE"]
