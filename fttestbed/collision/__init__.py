"""Collision: the clearance probe, the robot among obstacles (Scene) and the certification bound (certify)."""

from __future__ import annotations

from .probe import (
    CUTOFF_SLACK,
    fixed_to_world,
    model_reach,
    SphereProbe,
)
from .scene import (
    CLEARANCE_CAP,
    geom_lipschitz,
    Scene,
    Sphere,
)
from .certify import (
    certified_polyline,
    hull_certified,
    segment_certified,
    segment_weights,
    step_clearances,
    STEP_STRIDE,
)

__all__ = [
    "CUTOFF_SLACK",
    "fixed_to_world",
    "model_reach",
    "SphereProbe",
    "CLEARANCE_CAP",
    "geom_lipschitz",
    "Scene",
    "Sphere",
    "certified_polyline",
    "hull_certified",
    "segment_certified",
    "segment_weights",
    "step_clearances",
    "STEP_STRIDE",
]
