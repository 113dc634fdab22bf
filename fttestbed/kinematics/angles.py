"""Angles on the joint torus: unlimited hinges wrap at 2 pi.

A joint *difference* is wrapped to the short way round (``wrap_delta``), a joint *value*
to its principal range (``wrap_to_pi``); both use ``(x + pi) mod 2 pi - pi``, whose
range is [-pi, pi) (a difference of exactly pi reads as -pi). ``wrap_distance`` is the
per-joint length of a difference, the short way round (the ∞-norm of it is the wrap-aware
distance of the tracer's neighbour search and of the audit's OMPL space).

Why one module: joint space is a torus on the hinges whose limits are not enforced
(``Robot.wraps``), and every comparison of two configurations (tracing, necessary
condition, escapes, the audit) must agree on which way round is short.
"""

from __future__ import annotations

import numpy as np

#: 2 pi [rad].
TWO_PI = 2.0 * np.pi


def wrap_to_pi(q: np.ndarray, wraps: np.ndarray) -> np.ndarray:
    """Joint values (..., dof) [rad] mapped to [-pi, pi) where ``wraps`` (dof,) bool is set.

    Other joints are returned unchanged; the result is a new array.
    """
    out = np.array(q, dtype=float, copy=True)
    out[..., wraps] = (out[..., wraps] + np.pi) % TWO_PI - np.pi
    return out


def wrap_delta(delta: np.ndarray, wraps: np.ndarray) -> np.ndarray:
    """Joint differences (..., dof) [rad], the short way round on wrapping joints: in [-pi, pi)."""
    return wrap_to_pi(delta, wraps)


def wrap_distance(delta: np.ndarray, wraps: np.ndarray) -> np.ndarray:
    """Per-joint distances (..., dof) [rad] of differences ``delta``: ``|delta|``, the short way
    round (``min(|d| mod 2 pi, 2 pi - |d| mod 2 pi)``, in [0, pi]) on wrapping joints; a new array."""
    d = np.abs(delta)
    if np.any(wraps):
        dw = d[..., wraps] % TWO_PI
        d[..., wraps] = np.minimum(dw, TWO_PI - dw)
    return d


__all__ = ["TWO_PI", "wrap_delta", "wrap_distance", "wrap_to_pi"]
