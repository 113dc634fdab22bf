"""Angles on the joint torus: unlimited hinges wrap at 2 pi.

A joint *difference* is wrapped to the short way round (``wrap_delta``), a joint *value*
to its principal range (``wrap_to_pi``); both use ``(x + pi) mod 2 pi - pi``, whose
range is [-pi, pi) (a difference of exactly pi reads as -pi).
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


__all__ = ["TWO_PI", "wrap_delta", "wrap_to_pi"]
