"""Monotonic parametric polynomials from θ_s to θ_g on t in [0, 1] (paper Section IV).

Each path is a per-joint cubic ``p_i(t) = sum_k C[i, k] t^k`` (coefficients (dof, 4)) with
p(0) = θ_s, p(1) = θ_g and every coordinate monotonic on [0, 1]:

* linear: p = θ_s (1 - t) + θ_g t;
* quadratic (eq. 7): p = θ_s (1 - t) + θ_g t + α t (1 - t), monotonic iff |α| <= |θ_g - θ_s|;
* cubic case 1 (eq. 8): p' = K (t^2 + 2 a t + a^2 + b^2), a = tan φ1, b = tan φ2 >= 0;
* cubic case 2 (eq. 9): p' = K (t - t1)(t - t2) with t1, t2 outside (0, 1).

Why monotonic: a monotonic path crosses each hyperplane θ_i = c at most once, which is what
makes the failure surface's level sets escape paths (escape.py).
"""

from __future__ import annotations

import numpy as np


def linear_coeffs(ts: np.ndarray, tg: np.ndarray) -> np.ndarray:
    """(dof, 4) coefficients of the straight line θ_s -> θ_g."""
    C = np.zeros((len(ts), 4))
    C[:, 0] = ts
    C[:, 1] = tg - ts
    return C


def quadratic_coeffs(ts: np.ndarray, tg: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """(dof, 4) coefficients of eq. 7 with per-joint α [rad]."""
    C = linear_coeffs(ts, tg)
    C[:, 1] += alpha
    C[:, 2] = -alpha
    return C


def cubic1_coeffs(ts: np.ndarray, tg: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(dof, 4) coefficients of eq. 8 (p' has complex or double roots): any a, b >= 0."""
    d = tg - ts
    den = 2.0 + 3.0 * a + 6.0 * (a * a + b * b)  # > 0 for every real a (discriminant < 0)
    C = np.zeros((len(ts), 4))
    C[:, 0] = ts
    C[:, 1] = d * 6.0 * (a * a + b * b) / den
    C[:, 2] = d * 3.0 * a / den
    C[:, 3] = d * 2.0 / den
    return C


def cubic2_coeffs(ts: np.ndarray, tg: np.ndarray, t1: np.ndarray, t2: np.ndarray) -> np.ndarray:
    """(dof, 4) coefficients of eq. 9 (real roots t1, t2 of p' outside (0, 1))."""
    d = tg - ts
    den = 2.0 - 3.0 * (t1 + t2) + 6.0 * t1 * t2  # never 0 when t1, t2 are outside (0, 1)
    C = np.zeros((len(ts), 4))
    C[:, 0] = ts
    C[:, 1] = d * 6.0 * t1 * t2 / den
    C[:, 2] = -d * 3.0 * (t1 + t2) / den
    C[:, 3] = d * 2.0 / den
    return C


def evaluate(C: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(T, dof) path samples at parameters ``t`` (T,)."""
    t = np.asarray(t, dtype=float)
    return (C[None, :, 0] + t[:, None] * (C[None, :, 1] + t[:, None] * (C[None, :, 2] + t[:, None] * C[None, :, 3])))


def is_monotonic(C: np.ndarray, tol: float = 1e-12) -> np.ndarray:
    """(dof,) bool: p_i' does not change sign on (0, 1) (checked at its real roots and ends)."""
    out = np.ones(len(C), dtype=bool)
    for i, (c0, c1, c2, c3) in enumerate(C):
        # p' = c1 + 2 c2 t + 3 c3 t^2; it changes sign in (0, 1) iff it takes both signs there
        ends = [0.0, 1.0]
        roots = np.roots([3 * c3, 2 * c2, c1]) if abs(c3) > 0 or abs(c2) > 0 else np.zeros(0)
        for r in roots:
            if abs(np.imag(r)) < 1e-12 and 0 < np.real(r) < 1:
                ends.append(float(np.real(r)))
        cand = np.sort(np.array(ends))
        mids = np.concatenate([cand, (cand[1:] + cand[:-1]) / 2])
        d = c1 + 2 * c2 * mids + 3 * c3 * mids * mids
        scale = max(abs(c1), abs(c2), abs(c3), 1e-300)
        out[i] = not (np.any(d > tol * scale) and np.any(d < -tol * scale))
    return out


def random_quadratic(ts: np.ndarray, tg: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Eq. 7 with α_i uniform in [-|Δ_i|, |Δ_i|]."""
    d = np.abs(tg - ts)
    return quadratic_coeffs(ts, tg, rng.uniform(-1.0, 1.0, len(ts)) * d)


def random_cubic(ts: np.ndarray, tg: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A random monotonic cubic per joint: case 1 (eq. 8) or case 2a/2b/2c (eq. 9)."""
    n = len(ts)
    C = np.zeros((n, 4))
    case = rng.integers(0, 4, n)
    phi1 = rng.uniform(-np.pi / 2 + 0.05, np.pi / 2 - 0.05, n)
    phi2 = rng.uniform(0.0, np.pi / 2 - 0.05, n)
    c1 = cubic1_coeffs(ts, tg, np.tan(phi1), np.tan(phi2))
    # case 2: roots outside (0, 1): 2a both <= 0, 2b one <= 0 and one >= 1, 2c both >= 1
    r1 = -rng.exponential(0.7, n)
    r2 = 1.0 + rng.exponential(0.7, n)
    r3 = -rng.exponential(0.7, n)
    r4 = 1.0 + rng.exponential(0.7, n)
    c2a = cubic2_coeffs(ts, tg, r1, r3)
    c2b = cubic2_coeffs(ts, tg, r1, r2)
    c2c = cubic2_coeffs(ts, tg, r2, r4)
    for i in range(n):
        C[i] = (c1, c2a, c2b, c2c)[case[i]][i]
    return C


__all__ = [
    "linear_coeffs",
    "quadratic_coeffs",
    "cubic1_coeffs",
    "cubic2_coeffs",
    "evaluate",
    "is_monotonic",
    "random_quadratic",
    "random_cubic",
]
