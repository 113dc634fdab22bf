"""Failure-tolerant planning: self-motion manifolds, measures, monotonic paths, the failure surface, the plan."""

from __future__ import annotations

from .options import (
    COINCIDENT_TOL,
    EXACT_TOL,
    PlannerOptions,
)
from .manifolds import (
    DEFAULT_GAP,
    EndReason,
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
from .necessary import (
    candidate_pairs,
    CandidatePair,
    coincident_joints,
    crossings,
    exact_hit,
    make_pairs,
    PairSearch,
    shift_arc,
    windows,
    WINDOWS_PER_ARC,
)
from .surface import (
    certify_triangles,
    grid_triangles,
    LevelSetTracer,
)
from .builder import (
    BuiltSurface,
    path_from_shape,
    select_targets,
    shape_cubic,
    shape_linear,
    shape_quadratic,
    SurfaceBuilder,
)
from .plan import (
    Plan,
    PLAN_FORMAT,
    PlanRecord,
)
from .escape import (
    escape_path,
    START_CANDIDATES,
)
from .planner import (
    Plan,
    plan,
)

__all__ = [
    "COINCIDENT_TOL",
    "EXACT_TOL",
    "PlannerOptions",
    "DEFAULT_GAP",
    "EndReason",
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
    "candidate_pairs",
    "CandidatePair",
    "coincident_joints",
    "crossings",
    "exact_hit",
    "make_pairs",
    "PairSearch",
    "shift_arc",
    "windows",
    "WINDOWS_PER_ARC",
    "certify_triangles",
    "grid_triangles",
    "LevelSetTracer",
    "BuiltSurface",
    "path_from_shape",
    "select_targets",
    "shape_cubic",
    "shape_linear",
    "shape_quadratic",
    "SurfaceBuilder",
    "Plan",
    "PLAN_FORMAT",
    "PlanRecord",
    "escape_path",
    "START_CANDIDATES",
    "Plan",
    "plan",
]
