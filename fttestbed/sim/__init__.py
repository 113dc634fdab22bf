"""Simulation: time scaling, locked-joint failures, the controller, the MuJoCo trial and its outcome."""

from __future__ import annotations

from .timing import (
    check_path,
    DEFAULT_AMAX,
    DEFAULT_VMAX,
    GRID_STEP,
    nominal_duration,
    nominal_trajectory,
    PLAN_ATTRIBUTES,
    plan_attr,
    steps_for,
    time_parameterize,
    Trajectory,
)
from .failure import (
    draw_failure,
    LockedJointFailure,
)
from .outcome import (
    FailureRecord,
    Mode,
    Outcome,
    Recovery,
)
from .controller import (
    ComputedTorqueController,
    NATURAL_FREQUENCY,
)
from .recovery import (
    best_effort_path,
    DLS_DAMPING,
    DLS_MAX_ITER,
    DLS_STEP,
    recovery_path,
    RecoveryPath,
)
from .simulator import (
    LOCK_SOLIMP,
    LOCK_TIMECONST_STEPS,
    Simulator,
    TrackResult,
)
from .simulate import (
    ESCAPE_STARTS,
    EscapeStart,
    MAX_DRIFT_RAD,
    MODES,
    ORIENTATION_TOL_RAD,
    POSITION_TOL_M,
    RECORD_HZ,
    SETTLE_TIME_S,
    simulate,
)

__all__ = [
    "check_path",
    "DEFAULT_AMAX",
    "DEFAULT_VMAX",
    "GRID_STEP",
    "nominal_duration",
    "nominal_trajectory",
    "PLAN_ATTRIBUTES",
    "plan_attr",
    "steps_for",
    "time_parameterize",
    "Trajectory",
    "draw_failure",
    "LockedJointFailure",
    "FailureRecord",
    "Mode",
    "Outcome",
    "Recovery",
    "ComputedTorqueController",
    "NATURAL_FREQUENCY",
    "best_effort_path",
    "DLS_DAMPING",
    "DLS_MAX_ITER",
    "DLS_STEP",
    "recovery_path",
    "RecoveryPath",
    "LOCK_SOLIMP",
    "LOCK_TIMECONST_STEPS",
    "Simulator",
    "TrackResult",
    "ESCAPE_STARTS",
    "EscapeStart",
    "MAX_DRIFT_RAD",
    "MODES",
    "ORIENTATION_TOL_RAD",
    "POSITION_TOL_M",
    "RECORD_HZ",
    "SETTLE_TIME_S",
    "simulate",
]
