"""Collision: the robot among obstacles (Scene) and the certification bound (certify)."""

from __future__ import annotations

from .scene import (
    CLEARANCE_CAP,
    Scene,
    Sphere,
)
from .certify import (
    certified_polyline,
    segment_certified,
)

__all__ = [
    "CLEARANCE_CAP",
    "Scene",
    "Sphere",
    "certified_polyline",
    "segment_certified",
]
