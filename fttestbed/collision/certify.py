"""Certified free space from sampled clearances: the one home of the Lipschitz bound.

Clearance c(q) [m] is 1-Lipschitz in the weighted joint distance ``w(a, b) = sum_i R_i
|a_i - b_i|`` (Robot.lipschitz), and each geom's clearance in its own ``w_g`` (Scene.
geom_lipschitz), because no point of the robot moves farther than that along a straight
joint-space segment. From sampled clearances this module certifies, exactly (nothing between
checked samples can come closer than the margin, whatever the resolution): segments
(``segment_certified``, ``segment_free``, ``certified_polyline`` with bisection, per segment
``polyline_segments``), convex hulls
(``hull_certified``: the failure surface's triangles), stretches of a polyline from their
anchors alone (``stretches_certified``) and the minimum clearance of a dense sequence
(``step_clearances``, refined with a first-order per-pair bound for sphere obstacles).

Why one home: the planner, the simulator's nominal check and the audit's OMPL edges must
call the same things free. The derivations (the 1-Lipschitz bound, the per-geom and the
per-pair sphere bound, the step-clearance refinement) are in docs/certification.md.
Long certifications call ``tick()`` so that a caller's ``budget_check`` can stop them.
"""

from __future__ import annotations

import math
from contextlib import contextmanager
from contextvars import ContextVar
from collections.abc import Callable, Iterator

import numpy as np

from ..errors import InputError
from .scene import Scene


#: Default evaluation stride of ``step_clearances`` (every 16th row, then the undecided ones).
STEP_STRIDE = 16
#: ``step_clearances`` evaluates all undecided rows of an interval at most this long at once.
REFINE_ALL = 16
MSG_NO_ROWS = "Q: expected at least one configuration row, got none"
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


def stretches_certified(P: np.ndarray, C: np.ndarray, W: np.ndarray, margin: float, s: int) -> np.ndarray:
    """(T,) bool per stretch of s segments of the polyline P (N, dof), T = ceil((N-1)/s): every
    chord in it passes ``segment_certified`` at the true clearances, known from its two end
    anchors' per-geom clearances C (T+1, G) [m] alone.

    Per geom g and anchor a (either end): the clearance is 1-Lipschitz in w_g, so a chord u-v
    has c_u + c_v - w(u, v) >= 2 c_a - (w(u, a) + w(v, a) + w(u, v)) >= 2 margin when
    c_a - margin >= (w(u, a) + w(v, a) + w(u, v)) / 2 (which also gives c_u, c_v >= margin)."""
    N = len(P)
    k = np.arange(N - 1)
    a = (k // s) * s
    b = np.minimum(a + s, N - 1)
    Wt = np.asarray(W).T
    w_uv = np.abs(P[1:] - P[:-1]) @ Wt
    first = np.arange(0, N - 1, s)
    good = []
    for end, Ce in ((a, C[:-1]), (b, C[1:])):
        need = 0.5 * (np.abs(P[:-1] - P[end]) @ Wt + np.abs(P[1:] - P[end]) @ Wt + w_uv)
        good.append(Ce - margin >= np.maximum.reduceat(need, first, axis=0))  # (T, G)
    return np.all(good[0] | good[1], axis=1)


def segment_free(scene: Scene, a: np.ndarray, b: np.ndarray, margin: float, max_depth: int = 10,
                 clear: Callable[[np.ndarray], np.ndarray] | None = None) -> tuple[bool, list[np.ndarray]]:
    """(free, midpoints): the straight joint-space segment a-b (dof,) [rad] keeps ``margin`` [m]
    everywhere by the per-geom bound, bisected at most ``max_depth`` levels: the verdict of
    ``certified_polyline`` on [a, b] (the same bound, the same bisection depth), found depth
    first and stopping at the first piece that fails. ``clear(q)``: the per-geom clearances
    (G + 1,) of one configuration (``Scene.clearance_geoms``' row; a caller may cache them),
    by default evaluated on ``scene``. Returns the midpoints evaluated, in evaluation order.
    The segment test of the audit's OMPL motion validator (planning/manifolds.py certifies
    whole polylines with ``certified_polyline``)."""
    evaluate = scene.geom_clearances if clear is None else clear
    WT = scene.geom_lipschitz.T  # (dof, G + 1)
    two_m = 2.0 * margin
    mids: list[np.ndarray] = []
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    ca, cb = evaluate(a), evaluate(b)
    if ca.min() < margin or cb.min() < margin:
        return False, mids
    stack = [(a, b, ca, cb, 0)]
    while stack:
        qa, qb, ca, cb, depth = stack.pop()
        if (ca + cb - np.abs(qa - qb) @ WT).min() >= two_m:  # segment_certified, per geom
            continue
        if depth >= max_depth:
            return False, mids
        qm = 0.5 * (qa + qb)
        cm = evaluate(qm)
        mids.append(qm)
        if cm.min() < margin:
            return False, mids
        stack.append((qm, qb, cm, cb, depth + 1))
        stack.append((qa, qm, ca, cm, depth + 1))
    return True, mids


def certified_polyline(
    scene: Scene,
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


def polyline_segments(scene: Scene, pts: np.ndarray, margin: float,
                      clear: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Per segment of the polyline ``pts`` (N >= 2, dof) [rad]: (certified (N-1,) bool, smallest
    clearance found on it (N-1,) [m]), each segment certified at ``margin`` [m] as
    ``certified_polyline`` certifies it (the same bound and bisection, refined only where the
    end clearances alone do not decide). ``clear``: the points' per-geom clearances (N, G)."""
    pts = np.asarray(pts, dtype=float)
    c = scene.clearance_geoms(pts) if clear is None else np.asarray(clear, dtype=float)
    low = c.min(axis=-1)
    ok = segment_certified(segment_weights(pts[1:], pts[:-1], scene.geom_lipschitz), c[:-1], c[1:], margin)
    cmin = np.minimum(low[:-1], low[1:])
    for j in np.flatnonzero(~ok & (cmin >= margin)):
        _, seg_ok, cj = certified_polyline(scene, pts[j:j + 2], margin, clear=c[j:j + 2])
        ok[j] = bool(seg_ok.all())
        cmin[j] = float(cj.min())
    return ok, cmin


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (..., 3) arrays."""
    return np.stack([u[..., 1] * v[..., 2] - u[..., 2] * v[..., 1],
                     u[..., 2] * v[..., 0] - u[..., 0] * v[..., 2],
                     u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]], axis=-1)


def _dot(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Row-wise dot product of (F, k) arrays: (F,)."""
    return np.einsum("fi,fi->f", u, v)


class _Rows:
    """The evaluated rows of a ``step_clearances`` call (rows of Q (n, dof) [rad]) in evaluation
    order (row r at ``slot[r]``): per-pair and per-geom clearances and, for
    ``_sphere_pair_motion``, the joint axes a_i, the anchors o_i and the geom frames of the same
    kinematics. Row-major 2-D layouts, so that ``take`` gathers: ``pairs[slot * G + g]`` (K,),
    ``center[slot * G + g]`` (3,)."""

    def __init__(self, scene: Scene, Q: np.ndarray):
        self.scene, self.Q = scene, Q
        self.G, self.K = scene.pair_geometry.segment.shape
        self.known = np.zeros(len(Q), dtype=bool)
        self.slot = np.zeros(len(Q), dtype=np.intp)
        self.rows = np.zeros(0, dtype=np.intp)
        self._parts: list[tuple[np.ndarray, ...]] = []
        self._axo: np.ndarray | None = None

    def evaluate(self, rows: np.ndarray) -> float:
        """Evaluate ``rows`` (one ``Scene.clearance_frames`` call); their smallest clearance [m]."""
        f = self.scene._clearance_frames(self.Q.take(rows, axis=0))
        N, G = len(rows), self.G
        self.known[rows] = True
        self.slot[rows] = np.arange(len(self.rows), len(self.rows) + N)
        self.rows = np.concatenate([self.rows, rows])
        self._parts.append((f.pairs.reshape(N * G, self.K), f.geoms, f.axis, f.anchor,
                            f.center.reshape(N * G, 3), f.zaxis.reshape(N * G, 3)))
        merged = self._parts[0] if len(self._parts) == 1 else tuple(np.concatenate(x) for x in zip(*self._parts))
        self.pairs, self.geoms, self.axis, self.anchor, self.center, self.zaxis = merged
        self._axo = None
        return float(f.geoms.min())

    @property
    def axo(self) -> np.ndarray:
        """(slots, dof, 3) ``a_i x o_i`` [m] of the evaluated rows (computed when first needed)."""
        if self._axo is None:
            self._axo = _cross(self.axis, self.anchor)
        return self._axo


#: Slack [m] added to ``_sphere_pair_motion`` for rounding (sensor values and frames agree to ~1e-16 m).
BOUND_SLACK = 1e-10
#: A sphere-segment pair whose centre is closer than this to the segment [m] has no usable normal.
MIN_AXIS_DISTANCE = 1e-4


def _sphere_pair_motion(ev: _Rows, delta: np.ndarray, s: np.ndarray, g: np.ndarray, k: np.ndarray) -> np.ndarray:
    """(F,) ``B`` [m] with ``c_gk(q_s + delta) >= c_gk(q_s) - B`` for F sphere-segment pairs
    (``PairGeometry.segment``): geom g, sphere obstacle k, evaluated row at slot s, joint step
    delta (F, dof). ``B = l . delta + rho + tau L . |delta| + BOUND_SLACK``: first-order exact
    (a geom sliding past an obstacle gets a bound of the clearance's own change), proof in
    docs/certification.md ("The per-pair sphere bound"). Pairs whose centre lies within
    MIN_AXIS_DISTANCE of the segment get +inf.
    """
    geo = ev.scene.pair_geometry
    F, dof = delta.shape
    sg = s * ev.G + g
    cx = geo.centers.take(k, axis=0) - ev.center.take(sg, axis=0)
    z = ev.zaxis.take(sg, axis=0)
    half = geo.half.take(g)
    t = np.minimum(np.maximum(_dot(cx, z), -half), half)
    normal = cx - t[:, None] * z  # from the closest segment point to c, length dist
    dist = np.sqrt(_dot(normal, normal))
    cw = geo.weights.take(g, axis=0).reshape(F, 2, dof)  # carry_g, W_g
    d = delta * cw[:, 0]
    omega = np.einsum("fd,fdi->fi", d, ev.axis.take(s, axis=0))
    sigma = np.einsum("fd,fdi->fi", d, ev.axo.take(s, axis=0))
    jac = np.einsum("fij,fj->fi", geo.cross_centers.take(k, axis=0), omega) + sigma  # -(omega x c - sigma)
    ad = np.abs(delta)
    psi = ad * (ad + 2.0 * (ad @ _STRICT_UPPER[dof]))
    r = np.sqrt(_dot(cx, cx))
    tau, adw = np.einsum("fd,fcd->cf", ad, cw)
    psc, psw = np.einsum("fd,fcd->cf", psi, cw)
    with np.errstate(divide="ignore", invalid="ignore"):
        lin = _dot(normal, jac) / -dist
    B = lin + 0.5 * (r * psc + psw) + tau * (r * tau + adw) + BOUND_SLACK
    return np.where(dist > MIN_AXIS_DISTANCE, B, np.inf)


class _StrictUpper(dict):
    """dof -> (dof, dof) matrix U with ``(x @ U)_j = sum_{i<j} x_i``."""

    def __missing__(self, dof: int) -> np.ndarray:
        self[dof] = np.triu(np.ones((dof, dof)), 1)
        return self[dof]


_STRICT_UPPER = _StrictUpper()


def _undecided(ev: _Rows, rows: np.ndarray, a: np.ndarray, b: np.ndarray,
               floor: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Which of ``rows`` (m,), between evaluated rows a < rows < b, may have a clearance below
    ``floor`` [m]: ``(whole, i, g, k)`` with whole (m,) bool (a fixed geom: only a whole
    evaluation decides) and the robot-obstacle pairs (geom g[f], obstacle k[f]) of row
    rows[i[f]] whose lower bound is below ``floor`` (i sorted). Bounds, each pass only on what
    the previous one left open: per geom (``geom_lipschitz``) and per pair from both
    neighbours (index j < m: neighbour a of row j, m + j: neighbour b), then
    ``_sphere_pair_motion`` from the nearer one."""
    Q, WT, G, K = ev.Q, ev.scene.pair_geometry.lipschitz_t, ev.G, ev.K
    m = len(rows)
    ab = ev.slot.take(np.concatenate([a, b]))  # (2m,) slots of the neighbours
    D = np.tile(Q.take(rows, axis=0), (2, 1)) - Q.take(np.concatenate([a, b]), axis=0)  # (2m, dof)
    w = np.abs(D) @ WT  # (2m, G + 1)
    lo = ev.geoms.take(ab, axis=0) - w
    open_ = np.flatnonzero(np.maximum(lo[:m], lo[m:]) < floor)
    i, g = np.divmod(open_, G + 1)
    whole = np.zeros(m, dtype=bool)
    fixed = g == G
    if fixed.any():  # the fixed geoms: constant, nothing finer to say
        whole[i[fixed]] = True
        i, g, open_ = i[~fixed], g[~fixed], open_[~fixed]
    E = len(i)
    i2 = np.concatenate([i, i + m])
    g2 = np.concatenate([g, g])
    w2 = w.reshape(-1).take(np.concatenate([open_, open_ + m * (G + 1)]))  # (2E,) w_g
    lo = ev.pairs.take(ab.take(i2) * G + g2, axis=0) - w2[:, None]  # (2E, K)
    e, k = np.divmod(np.flatnonzero(np.maximum(lo[:E], lo[E:]) < floor), K)
    i, g = i.take(e), g.take(e)
    fine = ev.scene.pair_geometry.segment.reshape(-1).take(g * K + k)
    if fine.any():
        f = np.flatnonzero(fine)
        ri = i.take(f)
        near_b = (b.take(ri) - rows.take(ri)) < (rows.take(ri) - a.take(ri))
        e2 = e.take(f) + E * near_b  # the open pairs, at the nearer neighbour
        s, gg, kk = ab.take(i2.take(e2)), g2.take(e2), k.take(f)
        B = _sphere_pair_motion(ev, D.take(i2.take(e2), axis=0), s, gg, kk)
        lb = ev.pairs.reshape(-1).take((s * G + gg) * K + kk) - np.minimum(B, w2.take(e2))
        fine[f] = lb >= floor  # settled by the finer bound
        keep = ~fine
        i, g, k = i[keep], g[keep], k[keep]
    return whole, i, g, k


def step_clearances(
    scene: Scene, Q: np.ndarray, stride: int = STEP_STRIDE, known_min: float = np.inf
) -> tuple[float, int, float]:
    """(min clearance [m], number of rows with clearance < 0, clearance of the last row [m]) of
    a dense sequence of configurations ``Q`` (n >= 1, dof) [rad], exactly as if every row were
    evaluated.

    ``known_min`` [m]: the caller's smallest clearance elsewhere (e.g. the rows before ``Q``);
    the first value returned is then ``min(known_min, min over Q)``, exact, and rows that
    cannot go below it need not be evaluated. Every ``stride``-th row and the last are
    evaluated per robot-obstacle pair; the rows between are settled by the per-geom and the
    per-pair sphere bounds from their evaluated neighbours, and only what stays unsettled is
    evaluated (pairs singly in short intervals, midpoints level by level in long ones): the
    refinement in docs/certification.md. Evaluations count in ``Scene.checks`` (whole rows),
    ``Scene.partial_checks`` and ``Scene.pair_checks`` (rows and pairs of partial evaluations).
    """
    Q = scene._check_many_shape(Q)
    n = len(Q)
    if n == 0:
        raise InputError(MSG_NO_ROWS)
    ev = _Rows(scene, Q)
    coarse = np.arange(0, n, max(1, int(stride)))
    if coarse[-1] != n - 1:
        coarse = np.append(coarse, n - 1)
    best = min(float(known_min), ev.evaluate(coarse))
    # partially evaluated rows (never evaluated whole): smallest pair value [m], rows below 0
    pair_min, pair_contacts = math.inf, 0
    unsettled = ~ev.known
    while True:
        rows = np.flatnonzero(unsettled)
        if not len(rows):
            break
        idx = np.flatnonzero(ev.known)
        pos = np.searchsorted(idx, rows)  # rows lie strictly between idx[pos - 1] and idx[pos]
        a, b = idx[pos - 1], idx[pos]
        whole, i, g, k = _undecided(ev, rows, a, b, max(best, 0.0))
        unsettled[rows] = False
        short = b - a <= REFINE_ALL
        t = (short & ~whole)[i]
        if t.any():  # the open pairs of the rows in short intervals
            r = rows[i[t]]
            c = scene._pair_clearances(Q, r, g[t], k[t])
            pair_min = min(pair_min, float(c.min()))
            best = min(best, pair_min)
            if pair_min < 0.0:
                pair_contacts += len(np.unique(r[c < 0.0]))
        # whole rows in short intervals, midpoints of the long ones that still hold open rows
        wait = whole & ~short
        wait[i[~short[i]]] = True
        new = np.unique(np.concatenate([rows[whole & short], (a[wait] + b[wait]) // 2]))
        if len(new):
            best = min(best, ev.evaluate(new))
            unsettled[rows[wait]] = True
            unsettled[new] = False
    low = ev.geoms.min(axis=1)  # the rows evaluated whole
    return (min(float(known_min), float(low.min()), pair_min), int(np.count_nonzero(low < 0.0)) + pair_contacts,
            float(ev.geoms[ev.slot[-1]].min()))


__all__ = ["budget_check", "tick", "CHECK_EVERY", "segment_certified", "segment_weights", "hull_certified",
           "stretches_certified", "segment_free", "certified_polyline", "polyline_segments", "step_clearances",
           "STEP_STRIDE", "MSG_NO_ROWS", "REFINE_ALL", "BOUND_SLACK", "MIN_AXIS_DISTANCE"]
