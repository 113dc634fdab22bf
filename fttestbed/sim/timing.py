"""Time parameterization of a joint-space polyline under per-joint velocity/acceleration limits.

A planner hands the simulator polylines ``P`` (N, dof) [rad]. This module turns one into a
trajectory ``q_d(t)``, ``qd_d(t)``, ``qdd_d(t)`` that starts and ends at rest (or starts at a
given speed along the path, for an escape that begins while the arm moves), passes through
every vertex, and respects the limits ``|qd_i| <= vmax_i`` and ``|qdd_i| <= amax_i``.

Method
------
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

``q_d(0)`` is exactly the first vertex and ``q_d(T)`` exactly the last one. Position and
velocity are continuous; acceleration is piecewise continuous (it jumps at grid points).

Limits: :data:`DEFAULT_VMAX` = 1.0 rad/s and :data:`DEFAULT_AMAX` = 2.0 rad/s^2 on every joint.
The real PA-10 (PA10-7C) is rated about 1 rad/s (57 deg/s) on the large shoulder joints and
faster on the forearm and wrist joints, so a uniform 1 rad/s is within its ratings on every
joint; per-joint arrays may be passed instead.
"""

from __future__ import annotations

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


def _limits(value: object, dof: int, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(dof, float(arr))
    if arr.shape != (dof,) or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise InputError(f"{name}: expected a positive number or ({dof},) positive array, got {value!r}")
    return arr


def check_path(path: object, name: str = "path", dof: int | None = None) -> np.ndarray:
    """Return ``path`` as a finite float (N, dof) array with N >= 1, or raise InputError."""
    P = np.asarray(path, dtype=float)
    if P.ndim != 2 or P.shape[0] < 1 or (dof is not None and P.shape[1] != dof):
        want = f"(N, {dof})" if dof is not None else "(N, dof)"
        raise InputError(f"{name}: expected a {want} array with N >= 1, got shape {P.shape}")
    if not np.all(np.isfinite(P)):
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
        scalar = t_arr.ndim == 0
        tt = np.atleast_1d(t_arr).ravel()
        if not np.all(np.isfinite(tt)):
            raise InputError("t: must be finite (found NaN or inf)")
        n, dof = len(tt), self.dof
        if len(self._s) == 1:  # a single point: rest
            q = np.broadcast_to(self.path[0], (n, dof)).copy()
            z = np.zeros((n, dof))
            return (q[0], z[0], z[0].copy()) if scalar else (q, z, z.copy())
        tc = np.clip(tt, 0.0, self.duration)
        G = len(self._sddot)
        g = np.clip(np.searchsorted(self._t, tc, side="right") - 1, 0, G - 1)
        tau = tc - self._t[g]
        v0 = self._sdot[g]
        a = self._sddot[g]
        s = np.clip(self._s[g] + v0 * tau + 0.5 * a * tau * tau, self._s[g], self._s[g + 1])
        sd = np.maximum(v0 + a * tau, 0.0)
        k = self._knot_of[g]
        x = (s - self._knots[k])[:, None]
        c0, c1, c2, c3 = self._coef[0, k], self._coef[1, k], self._coef[2, k], self._coef[3, k]
        q = ((c0 * x + c1) * x + c2) * x + c3
        if not derivatives:
            end = tt >= self.duration
            if np.any(end):
                q[end] = self.path[-1]
            start = tt <= 0.0
            if np.any(start):
                q[start] = self.path[0]
            return (q[0], None, None) if scalar else (q, None, None)  # type: ignore[return-value]
        dq = (3.0 * c0 * x + 2.0 * c1) * x + c2
        ddq = 6.0 * c0 * x + 2.0 * c1
        qd = dq * sd[:, None]
        qdd = ddq * (sd * sd)[:, None] + dq * a[:, None]
        end = tt >= self.duration
        if np.any(end):
            q[end] = self.path[-1]
            qd[end] = 0.0
            qdd[end] = 0.0
        start = tt <= 0.0
        if np.any(start):
            q[start] = self.path[0]
        if scalar:
            return q[0], qd[0], qdd[0]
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
        return self.sample(np.arange(n) * dt, derivatives)


def steps_for(duration: float, dt: float) -> int:
    """Number of steps of ``dt`` that cover ``duration`` (ceil, tolerant of rounding)."""
    return int(np.ceil(duration / dt - 1e-9)) if duration > 0 else 0


def _dedupe(P: np.ndarray) -> np.ndarray:
    """Drop vertices closer than MERGE_TOL to the previously kept one (first and last exact).

    Near-duplicate vertices (planners emit them, e.g. 1e-9 rad apart where two pieces join)
    would make a tiny knot interval carry a whole corner: a huge curvature that forces the
    time scaling to crawl. Merging moves the path by less than MERGE_TOL.
    """
    seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
    if np.all(seg >= MERGE_TOL):
        return P
    keep = [0]
    for i in range(1, len(P)):
        if np.linalg.norm(P[i] - P[keep[-1]]) >= MERGE_TOL:
            keep.append(i)
    if keep[-1] != len(P) - 1:
        if len(keep) > 1:
            keep[-1] = len(P) - 1  # the last vertex exactly (within MERGE_TOL of the dropped one)
        elif np.any(P[-1] != P[0]):
            keep.append(len(P) - 1)  # a path shorter than MERGE_TOL keeps both ends
    return P[keep]


def _pchip_edge(h0: np.ndarray, h1: np.ndarray, m0: np.ndarray, m1: np.ndarray) -> np.ndarray:
    """One-sided three-point end derivative of PCHIP (scipy's ``PchipInterpolator._edge_case``)."""
    d = ((2 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
    mask = np.sign(d) != np.sign(m0)
    mask2 = (np.sign(m0) != np.sign(m1)) & (np.abs(d) > 3.0 * np.abs(m0))
    mmm = (~mask) & mask2
    d[mask] = 0.0
    d[mmm] = 3.0 * m0[mmm]
    return d


def _pchip_coefficients(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(4, n-1, dof) cubic coefficients (highest power first, local to each interval) of the
    monotone piecewise-cubic Hermite interpolant of ``y`` (n, dof) at increasing knots ``x``
    (n,): the arithmetic of ``scipy.interpolate.PchipInterpolator(x, y, axis=0).c`` (Fritsch-
    Carlson derivatives, Moler's end conditions), without its per-call overhead."""
    xv = x[:, None]
    hk = xv[1:] - xv[:-1]
    mk = (y[1:] - y[:-1]) / hk
    dk = np.zeros_like(y)
    if len(y) == 2:
        dk[0] = mk
        dk[1] = mk
    else:
        smk = np.sign(mk)
        condition = (smk[1:] != smk[:-1]) | (mk[1:] == 0) | (mk[:-1] == 0)
        w1 = 2 * hk[1:] + hk[:-1]
        w2 = hk[1:] + 2 * hk[:-1]
        with np.errstate(divide="ignore", invalid="ignore"):
            whmean = (w1 / mk[:-1] + w2 / mk[1:]) / (w1 + w2)
        inner = dk[1:-1]
        inner[~condition] = 1.0 / whmean[~condition]
        dk[0] = _pchip_edge(hk[0], hk[1], mk[0], mk[1])
        dk[-1] = _pchip_edge(hk[-1], hk[-2], mk[-1], mk[-2])
    dxr = np.diff(x)[:, None]
    slope = np.diff(y, axis=0) / dxr
    t = (dk[:-1] + dk[1:] - 2 * slope) / dxr
    return np.stack((t / dxr, (slope - dk[:-1]) / dxr - t, dk[:-1], y[:-1]))


def time_parameterize(
    path: object,
    vmax: object = DEFAULT_VMAX,
    amax: object = DEFAULT_AMAX,
    start_velocity: object | None = None,
) -> Trajectory:
    """Time-parameterize a polyline ``path`` (N, dof) [rad]; see the module docstring.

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
    vmax_a = _limits(vmax, dof, "vmax")
    amax_a = _limits(amax, dof, "amax")
    v_start = None
    if start_velocity is not None:
        v_start = np.asarray(start_velocity, dtype=float)
        if v_start.shape != (dof,) or not np.all(np.isfinite(v_start)):
            raise InputError(f"start_velocity: expected a finite ({dof},) array, got shape {v_start.shape}")
    Q = _dedupe(P)
    if len(Q) == 1:
        one = np.zeros(1)
        return Trajectory(Q, 0.0, vmax_a, amax_a, 0.0, 0.0, one, np.zeros((4, 0, dof)), one,
                          np.zeros(0, dtype=int), one, one, np.zeros(0))
    knots = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(Q, axis=0), axis=1))])
    length = float(knots[-1])
    coef = _pchip_coefficients(knots, Q)  # (4, K, dof), PchipInterpolator(knots, Q, axis=0).c
    # ---------------------------------------------------------------- phase-plane grid
    h = np.diff(knots)
    step = min(GRID_STEP, length / MIN_GRID)
    nsub = np.maximum(1, np.ceil(h / step - 1e-9).astype(int))
    knot_of = np.repeat(np.arange(len(h)), nsub)
    first = np.repeat(np.cumsum(nsub) - nsub, nsub)  # (G,) first grid interval of each knot interval
    frac = (np.arange(len(knot_of)) - first) / nsub[knot_of]  # i / n for i < n sub-intervals, as arange(n) / n
    s = np.concatenate([knots[knot_of] + frac * h[knot_of], [length]])
    G = len(knot_of)
    ds = np.diff(s)
    xl = (s[:-1] - knots[knot_of])[:, None]
    xr = (s[1:] - knots[knot_of])[:, None]
    c0, c1, c2 = coef[0, knot_of], coef[1, knot_of], coef[2, knot_of]  # (G, dof)
    d1l = (3.0 * c0 * xl + 2.0 * c1) * xl + c2
    d1r = (3.0 * c0 * xr + 2.0 * c1) * xr + c2
    dmax = np.maximum(np.abs(d1l), np.abs(d1r))
    with np.errstate(divide="ignore", invalid="ignore"):
        xv = np.where(c0 != 0.0, -c1 / (3.0 * c0), -1.0)  # vertex of the quadratic q'
        inside = (xv > xl) & (xv < xr)
        vert = np.where(inside, np.abs(c2 - c1 * c1 / np.where(c0 != 0.0, 3.0 * c0, 1.0)), 0.0)
    dmax = np.maximum(dmax, vert)
    ddmax = np.maximum(np.abs(6.0 * c0 * xl + 2.0 * c1), np.abs(6.0 * c0 * xr + 2.0 * c1))
    with np.errstate(divide="ignore"):
        u_vel = np.min(np.where(dmax > 0, (vmax_a / dmax) ** 2, np.inf), axis=1)
        u_acc = np.min(np.where(ddmax > 0, 0.5 * amax_a / ddmax, np.inf), axis=1)
        u_int = np.minimum(u_vel, u_acc)  # (G,) bound on sdot^2 over each interval
        budget = amax_a - ddmax * np.where(np.isfinite(u_int), u_int, 0.0)[:, None]  # >= amax/2
        a_int = np.min(np.where(dmax > 0, budget / dmax, np.inf), axis=1)  # (G,) |sddot| bound
    if not np.all(np.isfinite(u_int)) or not np.all(np.isfinite(a_int)):
        # q' = 0 on a whole interval cannot happen on a deduplicated PCHIP curve
        raise InputError("path: degenerate geometry (zero tangent on a segment)")
    u_pt = np.empty(G + 1)
    u_pt[0] = u_int[0]
    u_pt[-1] = u_int[-1]
    u_pt[1:-1] = np.minimum(u_int[:-1], u_int[1:])
    u0 = 0.0
    if v_start is not None:
        t0 = coef[2, 0]  # q'(0)
        tt = float(t0 @ t0)
        if tt > 0.0:
            u0 = max(0.0, float(t0 @ v_start) / tt) ** 2
    u_pt[0] = min(u_pt[0], u0)
    u_pt[-1] = 0.0
    c = 2.0 * a_int * ds
    # forward pass F_k = min(U_k, F_{k-1} + c_{k-1}) as a min-plus prefix scan
    C = np.concatenate([[0.0], np.cumsum(c)])
    F = C + np.minimum.accumulate(u_pt - C)
    # backward pass B_k = min(F_k, B_{k+1} + c_k)
    D = np.concatenate([np.cumsum(c[::-1])[::-1], [0.0]])
    B = D + np.minimum.accumulate((F - D)[::-1])[::-1]
    u = np.maximum(B, 0.0)
    u[-1] = 0.0
    sdot = np.sqrt(u)
    denom = sdot[:-1] + sdot[1:]
    if np.any(denom <= 0.0):
        raise InputError("path: time scaling failed (zero speed on an interval)")
    dt = 2.0 * ds / denom
    t = np.concatenate([[0.0], np.cumsum(dt)])
    sddot = (u[1:] - u[:-1]) / (2.0 * ds)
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
    "nominal_trajectory",
    "nominal_duration",
    "plan_attr",
    "PLAN_ATTRIBUTES",
]
