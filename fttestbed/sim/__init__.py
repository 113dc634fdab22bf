"""Simulation: time scaling, locked-joint failures, the controller, the MuJoCo trial and its outcome."""

from __future__ import annotations

from .timing import (
    check_path,
    DEFAULT_AMAX,
    DEFAULT_VMAX,
    GRID_STEP,
    steps_for,
    time_parameterize,
    Trajectory,
)
from .simulate import (
    best_effort_path,
    LockedJointFailure,
    MAX_DRIFT_RAD,
    MODES,
    NATURAL_FREQUENCY,
    nominal_duration,
    nominal_trajectory,
    ORIENTATION_TOL_RAD,
    Outcome,
    POSITION_TOL_M,
    SETTLE_TIME_S,
    simulate,
)

__all__ = [
    "check_path",
    "DEFAULT_AMAX",
    "DEFAULT_VMAX",
    "GRID_STEP",
    "steps_for",
    "time_parameterize",
    "Trajectory",
    "best_effort_path",
    "LockedJointFailure",
    "MAX_DRIFT_RAD",
    "MODES",
    "NATURAL_FREQUENCY",
    "nominal_duration",
    "nominal_trajectory",
    "ORIENTATION_TOL_RAD",
    "Outcome",
    "POSITION_TOL_M",
    "SETTLE_TIME_S",
    "simulate",
]
