"""Time parameterization of a joint-space polyline under per-joint velocity/acceleration limits.

A planner hands the simulator polylines ``P`` (N, dof) [rad]. This module turns one into a
trajectory ``q_d(t)``, ``qd_d(t)``, ``qdd_d(t)`` that starts and ends at rest (or starts at a
given speed along the path, for an escape that begins while the arm moves), passes through
every vertex, and respects the limits ``|qd_i| <= vmax_i`` and ``|qdd_i| <= amax_i``.

Method (:func:`time_parameterize`): a shape-preserving PCHIP curve through the vertices
(it stays inside each segment's joint-space box, so a joint constant along the polyline, the
locked joint of an escape, stays exactly constant), then the fastest phase-plane time scaling
under the limits, which hold exactly, not only at grid points.

``q_d(0)`` is exactly the first vertex and ``q_d(T)`` exactly the last one. Position and
velocity are continuous; acceleration is piecewise continuous (it jumps at grid points).

Limits: :data:`DEFAULT_VMAX` = 1.0 rad/s and :data:`DEFAULT_AMAX` = 2.0 rad/s^2 on every joint.
The real PA-10 (PA10-7C) is rated about 1 rad/s (57 deg/s) on the large shoulder joints and
faster on the forearm and wrist joints, so a uniform 1 rad/s is within its ratings on every
joint; per-joint arrays may be passed instead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import InputError, SimulationError

#: Default joint speed limit [rad/s] (every joint).
DEFAULT_VMAX = 1.0
#: Default joint acceleration limit [rad/s^2] (every joint).
DEFAULT_AMAX = 2.0
#: Largest arc-length spacing [rad] of the phase-plane grid.
GRID_STEP = 0.01
#: Fewest phase-plane grid intervals of a path.
MIN_GRID = 32
#: Vertices closer than this [rad] to the previous kept vertex are merged.
MERGE_TOL = 1e-6
#: A path whose time scaling has no finite bound on an interval (zero tangent).
MSG_DEGENERATE = "path: degenerate geometry (zero tangent on a segment)"


def _limits(value: object, dof: int, name: str) -> tuple[np.ndarray, float | None]:
    """((dof,) positive limits, their common value if every joint has the same one else None)."""
    if isinstance(value, (int, float)):  # the usual scalar (np.float64 and bool included)
        v = float(value)
        if math.isfinite(v) and v > 0.0:
            arr = np.empty(dof)
            arr.fill(v)
            return arr, v
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(dof, float(arr))
    if arr.shape != (dof,) or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise InputError(f"{name}: expected a positive number or ({dof},) positive array, got {value!r}")
    if dof and arr.min() == arr.max():
        return arr, float(arr[0])
    return arr, None


def check_path(path: object, name: str = "path", dof: int | None = None) -> np.ndarray:
    """Return ``path`` as a finite float (N, dof) array with N >= 1, or raise InputError."""
    P = np.asarray(path, dtype=float)
    if P.ndim != 2 or P.shape[0] < 1 or (dof is not None and P.shape[1] != dof):
        want = f"(N, {dof})" if dof is not None else "(N, dof)"
        raise InputError(f"{name}: expected a {want} array with N >= 1, got shape {P.shape}")
    if not np.isfinite(P).all():
        raise InputError(f"{name}: must be finite (found NaN or inf)")
    return P


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A time-parameterized polyline; sample it with :meth:`sample` (vectorized in ``t``).

    Times are relative to the trajectory's start [s]; before 0 it reads the start, after
    ``duration`` the end point at rest.
    """

    path: np.ndarray
    """(N, dof) vertices [rad] (near-duplicates merged, see MERGE_TOL; first and last exact)."""
    duration: float
    """Total time T [s]."""
    vmax: np.ndarray
    """(dof,) joint speed limits [rad/s]."""
    amax: np.ndarray
    """(dof,) joint acceleration limits [rad/s^2]."""
    start_speed: float
    """Path speed sdot at t = 0 [rad/s] (0 = from rest)."""
    length: float
    """Arc length of the polyline [rad] (joint-space Euclidean)."""
    _knots: np.ndarray  # (K+1,) vertex arc lengths
    _coef: np.ndarray  # (4, K, dof) cubic coefficients per knot interval (highest power first)
    _s: np.ndarray  # (G+1,) grid arc lengths
    _knot_of: np.ndarray  # (G,) knot interval of each grid interval
    _t: np.ndarray  # (G+1,) grid times
    _sdot: np.ndarray  # (G+1,) path speed at the grid points
    _sddot: np.ndarray  # (G,) path acceleration on each grid interval

    @property
    def dof(self) -> int:
        return int(self.path.shape[1])

    def sample(self, t: object, derivatives: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_d, qd_d, qdd_d) at time(s) ``t`` [s]: each (dof,) for a scalar, else (len(t), dof).
        ``derivatives=False``: q_d only (qd_d, qdd_d returned as None; q_d the same numbers)."""
        t_arr = np.asarray(t, dtype=float)
        tt = t_arr.reshape(-1)
        if not np.isfinite(tt).all():
            raise InputError("t: must be finite (found NaN or inf)")
        q, qd, qdd = self._sample(tt, derivatives, ascending=False)
        if t_arr.ndim == 0:
            return q[0], (None if qd is None else qd[0]), (None if qdd is None else qdd[0])  # type: ignore[return-value]
        return q, qd, qdd  # type: ignore[return-value]

    def _sample(self, tt: np.ndarray, derivatives: bool,
                ascending: bool) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """:meth:`sample` at the finite times ``tt`` (n,) [s] (``ascending``: sorted, >= 0, the
        only time <= 0 being the first: the start and end rows are then slices)."""
        n, dof = len(tt), self.dof
        if len(self._s) == 1:  # a single point: rest
            q = np.broadcast_to(self.path[0], (n, dof)).copy()
            return q, np.zeros((n, dof)), np.zeros((n, dof))  # (zero derivatives even when not asked)
        tc = tt.clip(0.0, self.duration)
        # grid interval g of each time: the number of grid times _t[1..G-1] <= tc (_t[0] = 0 <= tc;
        # past _t[G-1] the last interval)
        if ascending:  # from where those grid times fall in the sorted tc
            g = np.bincount(np.searchsorted(tc, self._t[1:-1], side="left"), minlength=n + 1)[:n].cumsum()
        else:
            g = np.searchsorted(self._t, tc, side="right") - 1
            np.minimum(g, len(self._sddot) - 1, out=g)
        tau = tc - self._t.take(g)
        v0 = self._sdot.take(g)
        a = self._sddot.take(g)
        s0 = self._s.take(g)
        s = s0 + v0 * tau + 0.5 * a * tau * tau
        # clipped to the grid interval (the numbers of clip(s0, s1): no signed zeros meet here,
        # s0 is +0.0 or positive)
        np.maximum(s, s0, out=s)
        np.minimum(s, self._s.take(g + 1), out=s)
        k = self._knot_of.take(g)
        x = (s - self._knots.take(k))[:, None].repeat(dof, axis=1)  # (n, dof), for same-shape products
        c0, c1, c2, c3 = self._coef.take(k, axis=1)  # (n, dof) each
        q = c0 * x  # Horner: ((c0 x + c1) x + c2) x + c3, in place
        q += c1
        q *= x
        q += c2
        q *= x
        q += c3
        qd = qdd = None
        if derivatives:
            sd = np.maximum(v0 + a * tau, 0.0)
            two_c1 = 2.0 * c1
            dq = 3.0 * c0 * x  # q' = (3 c0 x + 2 c1) x + c2
            dq += two_c1
            dq *= x
            dq += c2
            qdd = 6.0 * c0 * x  # q'' = 6 c0 x + 2 c1
            qdd += two_c1
            qdd *= (sd * sd)[:, None]  # qdd = q'' sdot^2 + q' sddot
            qdd += dq * a[:, None]
            qd = dq
            qd *= sd[:, None]
        if ascending:
            end_rows: Any = slice(int(np.searchsorted(tt, self.duration, side="left")), None)
            start_rows: Any = slice(0, 1 if n and tt[0] <= 0.0 else 0)
        else:
            end_rows = tt >= self.duration
            start_rows = tt <= 0.0
        q[end_rows] = self.path[-1]
        if derivatives:
            qd[end_rows] = 0.0  # type: ignore[index]
            qdd[end_rows] = 0.0  # type: ignore[index]
        q[start_rows] = self.path[0]
        return q, qd, qdd

    def __call__(self, t: object) -> np.ndarray:
        """q_d(t) [rad]."""
        return self.sample(t)[0]

    def sample_steps(self, dt: float, n: int | None = None,
                     derivatives: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Samples at t = k dt for k = 0..n-1 (default n = steps to reach the end, inclusive);
        ``derivatives`` as in :meth:`sample`."""
        if n is None:
            n = steps_for(self.duration, dt) + 1
        tt = np.arange(n) * dt
        if not (dt > 0.0 and (n == 0 or math.isfinite(tt[-1]))):
            return self.sample(tt, derivatives)
        return self._sample(tt, derivatives, ascending=True)  # type: ignore[return-value]


def steps_for(duration: float, dt: float) -> int:
    """Number of steps of ``dt`` that cover ``duration`` (ceil, tolerant of rounding)."""
    return int(np.ceil(duration / dt - 1e-9)) if duration > 0 else 0


def _segments(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The polyline's segments: (N-1, dof) ``np.diff(P, axis=0)`` [rad] and their (N-1,)
    Euclidean lengths [rad] (``np.linalg.norm(..., axis=1)``, the same arithmetic)."""
    d = P[1:] - P[:-1]
    return d, np.sqrt(np.add.reduce(d * d, axis=1))


def _dedupe(P: np.ndarray, seg: np.ndarray) -> np.ndarray:
    """Drop vertices closer than MERGE_TOL to the previously kept one (first and last exact);
    ``seg``: the segment lengths of ``P`` (:func:`_segments`).

    Near-duplicate vertices (planners emit them, e.g. 1e-9 rad apart where two pieces join)
    would make a tiny knot interval carry a whole corner: a huge curvature that forces the
    time scaling to crawl. Merging moves the path by less than MERGE_TOL.
    """
    if not len(seg) or seg.min() >= MERGE_TOL:
        return P
    # Each vertex is compared with the last kept one. A segment clearly longer than MERGE_TOL
    # that starts at a kept vertex keeps its end without a new norm (its length is that norm up
    # to rounding), so a run of such segments is kept whole, up to the next short one.
    n = len(P)
    flag = seg < MERGE_TOL * (1.0 + 1e-9)
    is_short = flag.tolist()
    short = np.flatnonzero(flag).tolist() + [n - 1]  # ascending; sentinel: the last vertex
    keep = list(range(short[0] + 1))
    i, nxt = short[0] + 1, 1  # the next vertex to decide; short[nxt]: the next short segment
    while i < n:
        last = keep[-1]
        if last == i - 1 and not is_short[i - 1]:
            while short[nxt] < i:
                nxt += 1
            keep.extend(range(i, short[nxt] + 1))  # vertices i..j over long segments (j: next short)
            i = short[nxt] + 1
        else:
            if np.linalg.norm(P[i] - P[last]) >= MERGE_TOL:
                keep.append(i)
            i += 1
    if keep[-1] != len(P) - 1:
        if len(keep) > 1:
            keep[-1] = len(P) - 1  # the last vertex exactly (within MERGE_TOL of the dropped one)
        elif np.any(P[-1] != P[0]):
            keep.append(len(P) - 1)  # a path shorter than MERGE_TOL keeps both ends
    return P[keep]


def _sign(x: float) -> float:
    """``np.sign`` of one float (nan stays nan)."""
    return 1.0 if x > 0.0 else -1.0 if x < 0.0 else x


def _pchip_edge(h0: float, h1: float, m0: list[float], m1: list[float]) -> list[float]:
    """One-sided three-point end derivative of PCHIP (scipy's ``PchipInterpolator._edge_case``)
    per joint, for one end: spacings ``h0``, ``h1`` and slopes ``m0``, ``m1`` of its two
    intervals. In Python floats (the same IEEE arithmetic): one row of dof numbers costs less
    than numpy calls."""
    a, b = 2 * h0 + h1, h0 + h1
    out = []
    for p, q in zip(m0, m1):
        d = (a * p - h0 * q) / b
        sp = _sign(p)
        if _sign(d) != sp:
            d = 0.0
        elif sp != _sign(q) and abs(d) > 3.0 * abs(p):
            d = 3.0 * p
        out.append(d)
    return out


def _pchip_coefficients(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(4, n-1, dof) cubic coefficients (highest power first, local to each interval) of the
    monotone piecewise-cubic Hermite interpolant of ``y`` (n, dof) at increasing knots ``x``
    (n,): the arithmetic of ``scipy.interpolate.PchipInterpolator(x, y, axis=0).c`` (Fritsch-
    Carlson derivatives, Moler's end conditions), without its per-call overhead."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return _pchip(x[1:] - x[:-1], y[1:] - y[:-1], y)


def _pchip(h: np.ndarray, dy: np.ndarray, y: np.ndarray) -> np.ndarray:
    """:func:`_pchip_coefficients` from the knot spacings ``h`` = ``np.diff(x)`` (n-1,) and
    ``dy`` = ``np.diff(y, axis=0)`` (n-1, dof); call it with divide and invalid ignored (a zero
    slope makes a harmonic mean that is not used)."""
    hk = h[:, None]
    mk = dy / hk  # (n-1, dof) secant slopes
    K = len(mk)
    dk = np.zeros(y.shape)
    if K == 1:
        dk[0] = mk[0]
        dk[1] = mk[0]
    else:
        # interior: weighted harmonic mean of the two slopes where they have the same strict
        # sign, else 0
        smk = np.sign(mk)
        same = smk[1:] * smk[:-1] > 0.0
        h2 = 2 * hk
        w1 = h2[1:] + hk[:-1]
        w2 = hk[1:] + h2[:-1]
        whmean = w1 / mk[:-1]
        whmean += w2 / mk[1:]
        whmean /= w1 + w2
        np.divide(1.0, whmean, out=dk[1:-1], where=same)
        dk[0] = _pchip_edge(float(h[0]), float(h[1]), mk[0].tolist(), mk[1].tolist())
        dk[-1] = _pchip_edge(float(h[-1]), float(h[-2]), mk[-1].tolist(), mk[-2].tolist())
    t = dk[:-1] + dk[1:]
    t -= 2 * mk
    t /= hk
    coef = np.empty((4, K, y.shape[1]))
    np.divide(t, hk, out=coef[0])
    np.subtract(mk, dk[:-1], out=coef[1])
    coef[1] /= hk
    coef[1] -= t
    coef[2] = dk[:-1]
    coef[3] = y[:-1]
    return coef


def time_parameterize(
    path: object,
    vmax: object = DEFAULT_VMAX,
    amax: object = DEFAULT_AMAX,
    start_velocity: object | None = None,
) -> Trajectory:
    """Time-parameterize a polyline ``path`` (N, dof) [rad] (module docstring).

    1. **Geometric curve.** The vertices are parameterized by cumulative chord length ``s`` [rad]
       (Euclidean norm in joint space) and interpolated by a shape-preserving piecewise cubic
       Hermite curve (PCHIP, Fritsch-Carlson). The curve is C1 (so joint velocity is continuous),
       passes through every vertex, and on each polyline segment every coordinate is monotone
       between the segment's end values: the curve never leaves the joint-space box spanned by a
       segment's end points, a coordinate that is constant along the polyline (the locked joint of
       an escape path) stays exactly constant, and per-joint monotone paths (the paper's
       monotonic paths) stay monotone. For a dense planner polyline the deviation from the
       certified straight segments is bounded by the box, i.e. by ``Robot.joint_distance`` of the
       segment's ends in the workspace.
    2. **Time scaling** ``s(t)`` by the phase-plane method: on a grid of ``s`` (every vertex plus
       subdivisions no longer than :data:`GRID_STEP`) the speed ``u = sdot^2`` is piecewise linear
       in ``s`` (constant ``sddot`` per grid interval). With ``q' = dq/ds`` and ``q'' = d2q/ds2``,
       ``qd = q' sdot`` and ``qdd = q'' sdot^2 + q' sddot``; on each interval the exact maxima of
       ``|q_i'|`` (a quadratic) and ``|q_i''|`` (linear) bound ``u`` by the velocity limit and by
       half the acceleration limit, and ``sddot`` by the acceleration budget that remains. A
       forward (accelerate) and a backward (brake) pass, vectorized as min-plus prefix sums, give
       the fastest such profile: trapezoidal in ``s`` on straight stretches, slowing down where
       the path bends. The limits hold exactly (up to rounding), not only at grid points.

    Args:
      path: vertices [rad]; N = 1 gives a trajectory of duration 0.
      vmax: joint speed limit(s) [rad/s], scalar or (dof,).
      amax: joint acceleration limit(s) [rad/s^2], scalar or (dof,).
      start_velocity: (dof,) joint velocity [rad/s] the motion starts with (None = rest).
        Its projection onto the path's initial tangent (clipped to >= 0 and to what the
        limits allow, including stopping at the end) is the initial path speed; the
        component off the tangent cannot be followed and is left to the controller.

    Returns:
      A :class:`Trajectory` ending at rest on the last vertex.
    """
    P = check_path(path)
    dof = P.shape[1]
    vmax_a, v_all = _limits(vmax, dof, "vmax")
    amax_a, a_all = _limits(amax, dof, "amax")
    v_start = None
    if start_velocity is not None:
        v_start = np.asarray(start_velocity, dtype=float)
        if v_start.shape != (dof,) or not np.isfinite(v_start).all():
            raise InputError(f"start_velocity: expected a finite ({dof},) array, got shape {v_start.shape}")
    dP, seg = _segments(P)
    Q = _dedupe(P, seg)
    if len(Q) == 1:
        one = np.zeros(1)
        return Trajectory(Q, 0.0, vmax_a, amax_a, 0.0, 0.0, one, np.zeros((4, 0, dof)), one,
                          np.zeros(0, dtype=int), one, one, np.zeros(0))
    if Q is not P:
        dP, seg = _segments(Q)
    K = len(seg)
    knots = np.empty(K + 1)
    knots[0] = 0.0
    np.add.accumulate(seg, out=knots[1:])  # np.cumsum
    length = float(knots[-1])
    h = knots[1:] - knots[:-1]
    # one errstate for: zero slopes (PCHIP harmonic means not used), c0 = 0 (the vertex x*) and
    # a joint with max |q'| = 0 (its bounds, +inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        coef = _pchip(h, dP, Q)  # (4, K, dof), PchipInterpolator(knots, Q, axis=0).c
        # ---------------------------------------------------------------- phase-plane grid
        step = min(GRID_STEP, length / MIN_GRID)
        r = h / step
        r -= 1e-9
        nsub = np.ceil(r, out=r).astype(int)
        np.maximum(nsub, 1, out=nsub)
        knot_of = np.arange(K).repeat(nsub)
        G = len(knot_of)
        # grid point i of a knot interval cut in n: knot + (i / n) h, as arange(n) / n
        frac = (np.arange(G) - (nsub.cumsum() - nsub).take(knot_of)) / nsub.take(knot_of)
        s = np.empty(G + 1)
        np.multiply(frac, h.take(knot_of), out=s[:-1])
        knot_s = knots.take(knot_of)
        s[:-1] += knot_s
        s[-1] = length
        ds = s[1:] - s[:-1]
        X = np.empty((2, dof, G))  # both ends of each grid interval, local to its knot interval
        np.subtract(s[:-1], knot_s, out=X[0, 0])
        np.subtract(s[1:], knot_s, out=X[1, 0])
        X[:, 1:] = X[:, :1]  # the same for every joint (same-shape products below)
        xl, xr = X[0], X[1]
        # Per knot interval and joint: 3 c0, 6 c0, 2 c1, c2, the vertex x* = -c1 / (3 c0) of the
        # quadratic q' and |q'(x*)| = |c2 - c1^2 / (3 c0)| (c0 = 0: x* is +-inf or nan, inside no
        # interval, and neither is used).
        cT = coef.transpose(0, 2, 1)
        c0, c1, c2 = cT[0], cT[1], cT[2]  # (dof, K) each
        per_knot = np.empty((6, dof, K))
        np.multiply(3.0, c0, out=per_knot[0])
        np.multiply(6.0, c0, out=per_knot[1])
        np.multiply(2.0, c1, out=per_knot[2])
        per_knot[3] = c2
        np.divide(c1, per_knot[0], out=per_knot[4])
        np.negative(per_knot[4], out=per_knot[4])
        np.abs(c2 - c1 * c1 / per_knot[0], out=per_knot[5])
        per_grid = per_knot[:, :, knot_of]  # (6, dof, G): the same on every grid interval
        two_c1, c2_g, x_vert, q_vert = per_grid[2], per_grid[3], per_grid[4], per_grid[5]
        # q' = (3 c0 x + 2 c1) x + c2 and q'' = 6 c0 x + 2 c1 at both ends (layout: derivative,
        # end, joint, grid interval); max |q''| is at an end (linear), max |q'| at an end or x*
        W = per_grid[:2, None] * X  # (2, 2, dof, G)
        W += two_c1
        W[0] *= X
        W[0] += c2_g
        np.abs(W, out=W)
        M = np.maximum(W[:, 0], W[:, 1])
        np.maximum(M[0], np.where((x_vert > xl) & (x_vert < xr), q_vert, 0.0), out=M[0])
        dmax, ddmax = M[0], M[1]  # (dof, G) max |q'|, max |q''| on each grid interval
        # (G,) bounds on sdot^2 over each interval: min over joints of (vmax / max|q'|)^2 and of
        # amax / (2 max|q''|); a joint with max 0 bounds nothing (quotient +inf). With one limit
        # for every joint that min is the bound at the joints' largest max (the rounded quotient
        # is monotone), the same number.
        big = M.max(axis=1)
        u_vel = (v_all / big[0]) ** 2 if v_all is not None else ((vmax_a[:, None] / dmax) ** 2).min(axis=0)
        u_acc = 0.5 * a_all / big[1] if a_all is not None else (0.5 * amax_a[:, None] / ddmax).min(axis=0)
        u_int = np.minimum(u_vel, u_acc)
        if not math.isfinite(u_int.max()):  # q' = 0 on a whole interval: not on a deduplicated PCHIP curve
            raise InputError(MSG_DEGENERATE)
        budget = (a_all if a_all is not None else amax_a[:, None]) - ddmax * u_int  # >= amax/2 > 0
        a_int = (budget / dmax).min(axis=0)  # (G,) |sddot| bound
    if not math.isfinite(a_int.max()):
        raise InputError(MSG_DEGENERATE)
    u0 = 0.0
    if v_start is not None:
        t0 = coef[2, 0]  # q'(0)
        tt = float(t0 @ t0)
        if tt > 0.0:
            u0 = max(0.0, float(t0 @ v_start) / tt) ** 2
    u_pt = np.empty(G + 1)  # bound at the grid points: the start speed, 0 at the end
    u_pt[0] = min(u_int[0], u0)
    np.minimum(u_int[:-1], u_int[1:], out=u_pt[1:-1])
    u_pt[-1] = 0.0
    two_ds = 2.0 * ds
    c = a_int * two_ds  # 2 a ds (scaling by 2 is exact: the same number as (2 a) ds)
    # forward pass F_k = min(U_k, F_{k-1} + c_{k-1}) as a min-plus prefix scan
    C = np.empty(G + 1)
    C[0] = 0.0
    np.add.accumulate(c, out=C[1:])
    F = C + np.minimum.accumulate(u_pt - C)
    # backward pass B_k = min(F_k, B_{k+1} + c_k)
    D = np.empty(G + 1)
    D[-1] = 0.0
    np.add.accumulate(c[::-1], out=D[-2::-1])
    B = D + np.minimum.accumulate((F - D)[::-1])[::-1]
    u = np.maximum(B, 0.0, out=B)
    u[-1] = 0.0
    sdot = np.sqrt(u)
    denom = sdot[:-1] + sdot[1:]
    if not denom.all():  # any(denom <= 0): sdot >= 0, so only a zero
        raise InputError("path: time scaling failed (zero speed on an interval)")
    t = np.empty(G + 1)
    t[0] = 0.0
    np.add.accumulate(two_ds / denom, out=t[1:])
    sddot = (u[1:] - u[:-1]) / two_ds
    return Trajectory(Q, float(t[-1]), vmax_a, amax_a, float(sdot[0]), length, knots, coef, s,
                      knot_of, t, sdot, sddot)


# ------------------------------------------------------------------ the plan's nominal motion
#: What the simulator reads from a plan (duck typing; :class:`fttestbed.Plan` has all of them).
PLAN_ATTRIBUTES = ("robot", "dof", "theta_s", "goal_pose", "nominal_path", "tolerant_joints", "escape_path")


def plan_attr(plan: Any, name: str) -> Any:
    """``getattr(plan, name)``, or a one-line SimulationError naming what a plan needs."""
    try:
        return getattr(plan, name)
    except AttributeError:
        raise SimulationError(f"plan: missing attribute {name!r} (a Plan needs {', '.join(PLAN_ATTRIBUTES)})") from None


def nominal_trajectory(plan: Any, vmax: object = DEFAULT_VMAX, amax: object = DEFAULT_AMAX) -> Trajectory:
    """The time-parameterized ``plan.nominal_path`` under joint speed limits ``vmax`` [rad/s] and
    acceleration limits ``amax`` [rad/s^2] (scalars or (dof,) arrays)."""
    path = check_path(plan_attr(plan, "nominal_path"), "plan.nominal_path", int(plan_attr(plan, "dof")))
    return time_parameterize(path, vmax, amax)


def nominal_duration(plan: Any, vmax: object = DEFAULT_VMAX, amax: object = DEFAULT_AMAX) -> float:
    """Duration [s] of the plan's nominal motion under the given limits."""
    return nominal_trajectory(plan, vmax, amax).duration


__all__ = [
    "Trajectory",
    "time_parameterize",
    "check_path",
    "steps_for",
    "DEFAULT_VMAX",
    "DEFAULT_AMAX",
    "GRID_STEP",
    "MSG_DEGENERATE",
    "nominal_trajectory",
    "nominal_duration",
    "plan_attr",
    "PLAN_ATTRIBUTES",
]
