"""Collision: the robot among obstacles, its clearances, and the certification bound.

One concept per module: ``probe`` (the distance of the robot to arbitrary spheres, without
recompiling: obstacle placement and the base), ``scene`` (a robot among sphere obstacles:
collision checks, exact clearances per robot geom and per robot-obstacle pair, batched on
MuJoCo's threads; the per-geom Lipschitz weights) and ``certify`` (the one home of the
certification bound: segments, triangles, stretches and dense sequences certified from
sampled clearances, derivation in docs/certification.md).

Why a package of its own: planning, simulation and the audit all ask "is this free at the
margin?", and must get the same answer from the same code; collision depends only on
kinematics (the robot model and its chain bound) below it.
"""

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
