"""The record of one simulated trial: :class:`Outcome` and its :class:`FailureRecord`.

An outcome is what a trial measured and what it means: whether the goal was reached (the
final tool pose within tolerance), the obstacle contacts and smallest clearance, the
tracking error next to the controller's bound and the margin it implies, and whether the
plan's certificate covers the execution. Joints are 1-based in every field.

:class:`Mode` (and :data:`MODES`, its values) says how a trial is simulated; :class:`Recovery`
which recovery path followed the failure. The failure record carries the failure's kind,
joint and parameters (from :meth:`~.failure.Failure.to_dict`) with its onset on the step grid
and what happened after it. ``to_dict`` of a record is reproducible (the same inputs
give the same JSON bytes); wall-clock time is only added on request.
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field, fields
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Any
from collections.abc import Mapping

import numpy as np

from ..io import atomic_write

if TYPE_CHECKING:  # type only: failure.py does not import this module, but keep outcome light
    from .failure import Failure


class Mode(StrEnum):
    """How a trial is simulated (see :mod:`fttestbed.sim.trial`)."""

    DYNAMIC = "dynamic"
    """MuJoCo dynamics with the computed-torque controller and an equality joint lock."""
    KINEMATIC = "kinematic"
    """qpos set to the time-parameterized path; clearance checked per step."""


#: Simulation modes (the values of :class:`Mode`): the one list of valid ``mode`` strings.
MODES = tuple(m.value for m in Mode)


class Recovery(StrEnum):
    """Which recovery path the simulator followed after the lock."""

    ESCAPE_PATH = "escape_path"
    """The plan's on-surface escape ``plan.escape_path(joint, q_now)``."""
    BEST_EFFORT_DLS = "best_effort_dls"
    """Damped-least-squares steps toward the goal with the locked joint held (critical joint)."""


@dataclass(frozen=True)
class FailureRecord:
    """What happened at and after the failure. Serialised by :meth:`to_dict` in field order
    (``parameters`` after ``requested_time_s``); optional fields that do not apply (None) are
    left out."""

    kind: str
    """The failure's kind (``"lock"``, :data:`~.failure.FAILURE_KINDS`)."""
    joint: int
    """Locked joint (1-based)."""
    time_s: float
    """Lock time [s]: the requested time rounded up to the step grid."""
    requested_time_s: float
    """Failure time asked for [s]."""
    recovery: Recovery
    """Which recovery path was followed."""
    note: str | None
    """Why the recovery is best effort (None for a plan escape)."""
    escape_start_gap_rad: float | None
    """Plan escape only: ``max |E[0] - q_now|`` [rad] (contract: 0)."""
    escape_joint_motion_rad: float | None
    """Plan escape only: largest motion of the locked joint along the escape [rad] (contract: 0)."""
    escape_duration_s: float
    """Duration of the time-parameterized recovery path [s]."""
    escape_points: int
    """Vertices of the recovery polyline."""
    escape_start_speed: float
    """Path speed at which the recovery's time scaling starts [rad/s]."""
    locked_value_rad: float
    """Value of the locked joint at the lock [rad]."""
    max_drift_rad: float
    """Largest ``|q_j - locked_value|`` after the lock [rad] (0 in kinematic mode)."""
    blend_duration_s: float | None = None
    """Dynamic mode: duration of the escape-start blend [s] (0: the escape starts at the arm's
    velocity already; :mod:`~fttestbed.sim.controller`, Escape start)."""
    blend_accel_rad_s2: float | None = None
    """Dynamic mode: the blend's largest acceleration [rad/s^2] (infinity norm)."""
    parameters: tuple[tuple[str, Any], ...] = ()
    """The kind's own parameters (its JSON form beyond ``kind``, ``joint``, ``time_s``); none for a lock."""

    @classmethod
    def of(cls, failure: Failure, time_s: float, measured: Mapping[str, Any]) -> FailureRecord:
        """The record of ``failure`` with onset step time ``time_s`` [s] and the ``measured``
        fields (recovery, escape, drift, ...)."""
        spec = failure.to_dict()
        params = tuple((k, v) for k, v in spec.items() if k not in ("kind", "joint", "time_s"))
        return cls(kind=str(spec["kind"]), joint=failure.joint, time_s=time_s, requested_time_s=failure.time,
                   parameters=params, **measured)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (recovery as its string value; None fields omitted)."""
        out: dict[str, Any] = {}
        for name in _FAILURE_FIELDS:
            v = getattr(self, name)
            if v is None:
                continue
            out[name] = str(v) if isinstance(v, Recovery) else v
            if name == "requested_time_s":
                out.update(self.parameters)
        return out


#: FailureRecord's field names in order (what :meth:`FailureRecord.to_dict` writes).
_FAILURE_FIELDS = tuple(f.name for f in fields(FailureRecord) if f.name != "parameters")


@dataclass(frozen=True, eq=False)
class Outcome:
    """Result of one simulated trial. Joints are 1-based in every user-facing field."""

    reached: bool
    """Final position error <= POSITION_TOL_M and orientation error <= ORIENTATION_TOL_RAD."""
    position_error_m: float
    """Final tool position error w.r.t. the goal pose [m] (after the settle time)."""
    orientation_error_rad: float
    """Final tool orientation error [rad] (0 for tasks without orientation)."""
    obstacle_contact_steps: int
    """Steps with any robot-obstacle contact at dist < 0 (penetration)."""
    min_clearance_m: float | None
    """Smallest signed robot-obstacle distance over the run [m]; None when the scene has no
    obstacle (and no floor)."""
    failure: FailureRecord | None
    """What happened at the lock, or None without a failure."""
    expected_tolerant: bool
    """The failed joint is in plan.tolerant_joints (True when there is no failure)."""
    max_tracking_error_rad: float
    """Infinity norm of q - q_d over all steps [rad] (0 in kinematic mode)."""
    tracking_error_bound_rad: float
    """Bound on ``max_tracking_error_rad`` [rad] (the largest joint's) derived from the
    controller's error dynamics, the time scaling's limits, the timestep, the lock transient and
    the disturbances the model declares (friction, the implicit damping step)
    (:meth:`~fttestbed.sim.controller.ComputedTorqueController.tracking_bound`; 0 in kinematic mode)."""
    tracking_margin_m: float
    """``sum_i R_i bound_i`` [m] (``Robot.lipschitz``): how far any robot point can be from where
    the reference puts it; the clearance margin the execution needs."""
    certified_margin_m: float
    """The clearance margin the plan was certified with [m] (``plan.margin_m``)."""
    execution_certified: bool
    """The plan's certificate covers this execution: the plan is bound to the scenario without
    ``force``, the recovery is the plan's escape (or no failure), no torque saturated (the
    bound's assumption), every joint's measured tracking error stayed within its bound at every
    step, ``tracking_margin_m <= certified_margin_m`` and the reference rows keep that margin
    (``docs/nominal_certificate.md``)."""
    mode: Mode
    """How the trial was simulated."""
    execution_note: str | None = field(default=None, kw_only=True)
    """Why ``execution_certified`` is false (None when it is true)."""
    sim_time_s: float
    """Simulated time [s] (motion + escape + settle)."""
    wall_time_s: float
    """Wall-clock time of the trial [s] (including the plan's escape_path call). Not in
    :meth:`to_dict` (whose bytes are reproducible) unless asked for."""
    steps: int
    """Control steps simulated."""
    timestep_s: float
    """Simulation timestep [s]."""
    nominal_duration_s: float
    """Duration of the time-parameterized nominal motion [s]."""
    saturated_steps: int
    """Steps where some commanded torque exceeded its motor's ctrlrange (dynamic mode)."""
    time: np.ndarray = field(repr=False)
    """(T,) recording times [s]."""
    qpos: np.ndarray = field(repr=False)
    """(T, dof) recorded joint positions [rad]."""
    fail_joint: int = 0
    """Failed joint (1-based), 0 for none."""
    fail_time: float = float("nan")
    """Lock time [s] (NaN for none)."""
    final_qpos: np.ndarray | None = field(default=None, repr=False)
    """(dof,) configuration at the end of the settle time [rad]."""
    tolerant_joints: tuple[int, ...] = ()
    """The plan's tolerated joints (1-based): a lock of any other joint is a negative control."""

    def to_dict(self, timing: bool = False, *, final_qpos: bool = True) -> dict:
        """JSON-ready summary (no trajectory arrays). Same inputs and seed give the same dict
        (and JSON bytes); ``timing=True`` adds the wall-clock ``wall_time_s``, which does not;
        ``final_qpos=False`` leaves out ``final_qpos`` (the last key; campaign records)."""
        out: dict[str, Any] = {
            "reached": bool(self.reached),
            "position_error_m": float(self.position_error_m),
            "orientation_error_rad": float(self.orientation_error_rad),
            "obstacle_contact_steps": int(self.obstacle_contact_steps),
            "min_clearance_m": None if self.min_clearance_m is None else float(self.min_clearance_m),
            "failure": None if self.failure is None else self.failure.to_dict(),
            "expected_tolerant": bool(self.expected_tolerant),
            "tolerant_joints": [int(j) for j in self.tolerant_joints],
            "max_tracking_error_rad": float(self.max_tracking_error_rad),
            "tracking_error_bound_rad": float(self.tracking_error_bound_rad),
            "tracking_margin_m": float(self.tracking_margin_m),
            "certified_margin_m": float(self.certified_margin_m),
            "execution_certified": bool(self.execution_certified),
            "execution_note": self.execution_note,
            "mode": str(self.mode),
            "sim_time_s": float(self.sim_time_s),
            "steps": int(self.steps),
            "timestep_s": float(self.timestep_s),
            "nominal_duration_s": float(self.nominal_duration_s),
            "saturated_steps": int(self.saturated_steps),
        }
        if final_qpos and self.final_qpos is not None:
            out["final_qpos"] = [float(x) for x in self.final_qpos]
        if timing:
            out["wall_time_s"] = float(self.wall_time_s)
        return out

    def save_trajectory(self, path: str | Path) -> Path:
        """Write ``time``, ``qpos``, ``fail_joint``, ``fail_time`` to ``path`` (.npz), atomically
        (missing parent directories are created)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        buf = io.BytesIO()
        np.savez(buf, time=self.time, qpos=self.qpos, fail_joint=np.int64(self.fail_joint),
                 fail_time=np.float64(self.fail_time))
        return atomic_write(path, buf.getvalue())


__all__ = ["FailureRecord", "MODES", "Mode", "Outcome", "Recovery"]
