"""Failure-tolerant planning: self-motion manifolds, measures, the necessary and sufficient
conditions, the failure surface, the plan and its escapes (paper Sections III-V).

One concept per module: ``manifolds`` and ``tracing`` (self-motion manifolds, traced in
lockstep), ``measures`` (global tolerance measures, critical joints), ``necessary`` (eq. 6:
crossings, windows, exact hits, the exact θ_s search), ``monotonic`` (the path shapes of
eqs. 7-9), ``builder`` and ``surface`` (the certified triangulated surface), ``escape`` (level
sets of a locked joint), ``planner`` (steps 1-4 within a time budget), ``options`` (planner
options and the deadline), ``plan_record`` (the plan data and its plan.json codec), ``binding``
(a plan checked against a scenario's inputs), ``recertify`` (a loaded plan's content
re-certified) and ``live_plan`` (the record with its robot, scene and escapes).

Why: the planner answers the testbed's question before anything moves; everything here
depends only on kinematics and collision (and its certification bound), so that the
simulator and the audit can check its answers independently.
"""

from __future__ import annotations

from .options import (
    COINCIDENT_TOL,
    Deadline,
    EXACT_TOL,
    MSG_BUDGET,
    PlannerOptions,
)
from .manifolds import (
    branch_flips,
    CONFIRM,
    DEFAULT_GAP,
    EndReason,
    free_arcs_many,
    MAX_SAMPLES,
    MAX_SEEDS,
    MAX_TURN,
    self_motion_manifolds,
    self_motion_manifolds_many,
    SelfMotionManifold,
    trace_manifold,
    trace_many,
    TRACE_TOL,
    TRAVEL_TURNS,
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
    CandidatePair,
    coincident_joints,
    crossings,
    exact_hit,
    feasible_intervals,
    hyperplane_slack,
    joint_ranges,
    JointRanges,
    shift_multiples,
    Shortfall,
    shortfall,
    start_candidates,
    StartCandidate,
    window_pair,
    window_score,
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
from ..digest import (
    canonical_json,
    file_sha256,
    sha256_of,
)
from .plan_record import (
    content_digest,
    INPUT_FIELDS,
    inputs_digest,
    PLAN_FORMAT,
    PlanRecord,
    timing_path,
    TIMING_SUFFIX,
)
from .recertify import certification_failure
from .binding import (
    check_consistency,
    check_record,
    CONFIG_TOL,
    field_digests,
    POSE_TOL,
    scenario_digest,
    scenario_inputs,
    verify_plan,
)
from .escape import (
    escape_path,
    LevelSet,
    LevelSetWalk,
    START_CANDIDATES,
    SURFACE_SLACK_M,
)
from .live_plan import Plan
from .planner import plan

__all__ = [
    "COINCIDENT_TOL",
    "Deadline",
    "EXACT_TOL",
    "MSG_BUDGET",
    "PlannerOptions",
    "branch_flips",
    "CONFIRM",
    "DEFAULT_GAP",
    "EndReason",
    "free_arcs_many",
    "MAX_SAMPLES",
    "MAX_SEEDS",
    "MAX_TURN",
    "self_motion_manifolds",
    "self_motion_manifolds_many",
    "SelfMotionManifold",
    "trace_manifold",
    "trace_many",
    "TRACE_TOL",
    "TRAVEL_TURNS",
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
    "CandidatePair",
    "coincident_joints",
    "crossings",
    "exact_hit",
    "feasible_intervals",
    "hyperplane_slack",
    "joint_ranges",
    "JointRanges",
    "shift_multiples",
    "Shortfall",
    "shortfall",
    "start_candidates",
    "StartCandidate",
    "window_pair",
    "window_score",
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
    "timing_path",
    "TIMING_SUFFIX",
    "canonical_json",
    "check_consistency",
    "CONFIG_TOL",
    "content_digest",
    "field_digests",
    "file_sha256",
    "INPUT_FIELDS",
    "inputs_digest",
    "POSE_TOL",
    "scenario_digest",
    "scenario_inputs",
    "sha256_of",
    "verify_plan",
    "check_record",
    "certification_failure",
    "escape_path",
    "LevelSet",
    "LevelSetWalk",
    "START_CANDIDATES",
    "SURFACE_SLACK_M",
    "plan",
]
