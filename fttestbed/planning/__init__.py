"""Failure-tolerant planning: self-motion manifolds, measures, monotonic paths, the failure surface, the plan."""

from __future__ import annotations

from .options import (
    PlannerOptions,
)
from .manifolds import (
    DEFAULT_GAP,
    self_motion_manifolds,
    SelfMotionManifold,
    trace_manifold,
)
from .measures import (
    CRITICAL_EXCURSION,
    estimate_robot_measures,
    measures_from_excursion,
    relative_manipulability,
    RobotMeasures,
    tolerance_measures,
    ToleranceMeasures,
)
from .monotonic import (
    cubic1_coeffs,
    cubic2_coeffs,
    evaluate,
    is_monotonic,
    linear_coeffs,
    quadratic_coeffs,
    random_cubic,
    random_quadratic,
)
from .surface import (
    certify_triangles,
    grid_triangles,
    LevelSetTracer,
)
from .planner import (
    Plan,
    plan,
)

__all__ = [
    "PlannerOptions",
    "DEFAULT_GAP",
    "self_motion_manifolds",
    "SelfMotionManifold",
    "trace_manifold",
    "CRITICAL_EXCURSION",
    "estimate_robot_measures",
    "measures_from_excursion",
    "relative_manipulability",
    "RobotMeasures",
    "tolerance_measures",
    "ToleranceMeasures",
    "cubic1_coeffs",
    "cubic2_coeffs",
    "evaluate",
    "is_monotonic",
    "linear_coeffs",
    "quadratic_coeffs",
    "random_cubic",
    "random_quadratic",
    "certify_triangles",
    "grid_triangles",
    "LevelSetTracer",
    "Plan",
    "plan",
]
