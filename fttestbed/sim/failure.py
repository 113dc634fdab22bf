"""Locked-joint failures: the failure spec and the one random failure draw."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any
from collections.abc import Mapping, Sequence

import numpy as np

from ..errors import InputError, SimulationError


def draw_failure(rng: np.random.Generator, joints: Sequence[int], duration: float) -> LockedJointFailure:
    """A joint drawn uniformly from ``joints`` (1-based), then a time uniform over [0, duration] [s].

    The draw order (joint first, then time) is part of the contract: the same seed gives the
    same failure in the library, the CLI and campaigns.
    """
    pool = tuple(int(j) for j in joints)
    if not pool:
        raise SimulationError("failure: the plan has no tolerant joints to draw a random failure from")
    joint = pool[int(rng.integers(len(pool)))]
    return LockedJointFailure(joint, float(rng.uniform(0.0, float(duration))))


@dataclass(frozen=True)
class LockedJointFailure:
    """Joint ``joint`` (1-based) locks at ``time`` [s] after the start of the nominal motion."""

    joint: int
    """1-based joint number."""
    time: float
    """Failure time [s] from the start of the motion (0 <= time <= nominal duration)."""

    def __post_init__(self) -> None:
        j = self.joint
        if isinstance(j, (bool, np.bool_)) or not isinstance(j, numbers.Integral) or int(j) < 1:
            raise InputError(f"failure.joint: expected a 1-based joint number (integer >= 1), got {j!r}")
        t = self.time
        if isinstance(t, (bool, np.bool_)) or not isinstance(t, numbers.Real) or not math.isfinite(float(t)):
            raise InputError(f"failure.time: expected a finite number of seconds >= 0, got {t!r}")
        if float(t) < 0.0:
            raise InputError(f"failure.time: must be >= 0 [s], got {t!r}")
        object.__setattr__(self, "joint", int(j))
        object.__setattr__(self, "time", float(t))

    @classmethod
    def random(
        cls,
        plan: Any,
        rng: np.random.Generator | int | None,
        duration: float | None = None,
        joints: tuple[int, ...] | None = None,
    ) -> LockedJointFailure:
        """:func:`draw_failure` over ``joints`` (default ``plan.tolerant_joints``) and [0, duration].

        ``duration`` [s] defaults to the nominal motion's duration with the default limits
        (:func:`~fttestbed.sim.timing.nominal_duration`).
        """
        from .timing import nominal_duration

        rng = np.random.default_rng(rng)
        pool = tuple(int(j) for j in (plan.tolerant_joints if joints is None else joints))
        if not pool:
            raise SimulationError("failure: the plan has no tolerant joints to draw a random failure from")
        if duration is None:
            duration = nominal_duration(plan)
        duration = float(duration)
        if not math.isfinite(duration) or duration < 0:
            raise InputError(f"duration: expected a finite number of seconds >= 0, got {duration!r}")
        return draw_failure(rng, pool, duration)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> LockedJointFailure:
        """From ``{"joint": j, "time": t}`` (``time_s`` accepted for ``time``)."""
        if not isinstance(d, Mapping):
            raise InputError(f"failure: expected a mapping with keys joint, time; got {d!r}")
        unknown = set(d) - {"joint", "time", "time_s"}
        if unknown:
            raise InputError(f"failure: unknown key {sorted(unknown)[0]!r}; valid: joint, time")
        if "joint" not in d or ("time" not in d and "time_s" not in d):
            raise InputError(f"failure: needs keys joint and time, got {sorted(d)}")
        return cls(d["joint"], d["time"] if "time" in d else d["time_s"])

    def to_dict(self) -> dict:
        return {"joint": self.joint, "time_s": self.time}


__all__ = ["draw_failure", "LockedJointFailure"]
