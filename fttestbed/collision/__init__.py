"""Collision: the clearance probe, the robot among obstacles (Scene) and the certification bound (certify)."""

from __future__ import annotations

from .probe import (
    CUTOFF_SLACK,
    fixed_to_world,
    model_reach,
    SphereProbe,
)
from .scene import (
    carried_by,
    CLEARANCE_CAP,
    ClearanceFrames,
    geom_lipschitz,
    PairGeometry,
    Scene,
    Sphere,
)
from .certify import (
    BOUND_SLACK,
    budget_check,
    certified_polyline,
    CHECK_EVERY,
    hull_certified,
    MIN_AXIS_DISTANCE,
    MSG_NO_ROWS,
    REFINE_ALL,
    segment_certified,
    segment_weights,
    step_clearances,
    STEP_STRIDE,
    tick,
)

__all__ = [
    "CUTOFF_SLACK",
    "fixed_to_world",
    "model_reach",
    "SphereProbe",
    "carried_by",
    "CLEARANCE_CAP",
    "ClearanceFrames",
    "geom_lipschitz",
    "PairGeometry",
    "Scene",
    "Sphere",
    "BOUND_SLACK",
    "budget_check",
    "certified_polyline",
    "CHECK_EVERY",
    "hull_certified",
    "MIN_AXIS_DISTANCE",
    "MSG_NO_ROWS",
    "REFINE_ALL",
    "segment_certified",
    "segment_weights",
    "step_clearances",
    "STEP_STRIDE",
    "tick",
]
