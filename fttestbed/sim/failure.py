"""Joint failures: the :class:`Failure` seam, its JSON form, and the one random draw.

A failure happens to one joint (1-based ``joint``) from an onset ``time`` [s]. The protocol
says what it does to each part of a trial, so ``simulate`` (both modes), the dm_env task,
campaigns, the CLI and renders inject every kind through the same calls:

* the simulated **plant**: :meth:`Failure.apply` at each of its :meth:`Failure.event_steps`
  (a lock: the joint's lock equality activated at the joint's actual value);
* the **controller**: :meth:`Failure.driven`, the joints it still drives once the failure is
  known (the last event step, the detection);
* the **recovery**: :meth:`Failure.fixed_joint`, which joint the escape holds at which value.

Kinds register their constructors under their ``kind`` (:data:`FAILURE_KINDS`, :func:`register`);
:func:`failure_from_dict` reads the JSON form (records without ``kind`` are locks, the only
kind before kinds existed), :func:`resolve_failure` turns every accepted ``failure=`` argument
into a Failure, and :func:`draw_failure` is the one random draw (joint first, then time).
A new kind is one class here, registered (and its tests); :data:`JOINT_POOLS` are the pools
random failures are drawn from.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple, Protocol, runtime_checkable
from collections.abc import Callable, Mapping, Sequence

import mujoco
import numpy as np

from ..errors import InputError, SimulationError
from .timing import nominal_duration, steps_for

#: Pools of a random failure's joint: the plan's tolerant joints, or every joint.
JOINT_POOLS = ("tolerant", "all")
#: Kind of a failure record without ``kind`` (records written before kinds existed).
DEFAULT_KIND = "lock"


class Plant(Protocol):
    """What a failure acts on: the simulated arm (:class:`~.simulator.Simulator` is one)."""

    @property
    def data(self) -> mujoco.MjData:
        """The plant's state (``qpos`` [rad] (dof,) among it)."""
        ...

    def lock(self, joint0: int, value: float) -> None:
        """Hold joint ``joint0`` (0-based) at ``value`` [rad] from the next step on."""
        ...


class FixedJoint(NamedTuple):
    """The joint a recovery holds fixed, and where."""

    joint0: int
    """0-based joint index."""
    value: float
    """Its value [rad]."""


@runtime_checkable
class Failure(Protocol):
    """A joint failure: what it does to the plant, the controller and the recovery (module docstring)."""

    kind: ClassVar[str]
    """Registry key and the ``kind`` of the JSON form."""
    #: The kinematic mode can execute it (the recovery starts where the nominal path is at the
    #: detection step, the fixed joint held exactly).
    kinematic: ClassVar[bool]

    @property
    def joint(self) -> int:
        """1-based failed joint."""
        ...

    @property
    def time(self) -> float:
        """Onset [s] from the start of the motion."""
        ...

    def to_dict(self) -> dict[str, Any]:
        """JSON form: ``kind``, ``joint`` (1-based), ``time_s`` [s] and the kind's parameters."""
        ...

    def event_steps(self, dt: float) -> tuple[int, ...]:
        """Physics steps (ascending, on the step grid of timestep ``dt`` [s]) at which
        :meth:`apply` acts, before that step's ``mj_step1``; the last one is the detection,
        from which the controller runs the recovery."""
        ...

    def apply(self, plant: Plant, step: int) -> None:
        """What the failure does to ``plant`` at event step ``step``."""
        ...

    def driven(self, dof: int) -> np.ndarray:
        """(dof,) bool: the joints the controller still drives after the detection."""
        ...

    def fixed_joint(self, q: np.ndarray) -> FixedJoint:
        """The joint the recovery holds, and its value, for the state ``q`` (dof,) [rad] at
        the detection."""
        ...


class FailureKind(NamedTuple):
    """How to make failures of one kind (an entry of :data:`FAILURE_KINDS`)."""

    make: Callable[..., Failure]
    """``(joint, time, **params) -> Failure``: joint 1-based, onset [s], the kind's parameters."""
    from_dict: Callable[[Mapping[str, Any]], Failure]
    """Its JSON form back to the Failure."""


#: Failure kinds by their ``kind`` string (:func:`register`).
FAILURE_KINDS: dict[str, FailureKind] = {}


def register(kind: str, make: Callable[..., Failure], from_dict: Callable[[Mapping[str, Any]], Failure]) -> None:
    """Make ``make`` / ``from_dict`` the constructors of failures of ``kind``."""
    FAILURE_KINDS[kind] = FailureKind(make, from_dict)


def _kinds() -> str:
    return ", ".join(sorted(FAILURE_KINDS))


def failure_kind(kind: object) -> FailureKind:
    """The registered constructors of ``kind``; InputError listing the valid kinds otherwise."""
    entry = FAILURE_KINDS.get(kind) if isinstance(kind, str) else None
    if entry is None:
        raise InputError(f"failure.kind: unknown {kind!r}; valid: {_kinds()}")
    return entry


def failure_from_dict(d: Mapping[str, Any]) -> Failure:
    """The Failure of its JSON form (:meth:`Failure.to_dict`); ``kind`` defaults to ``"lock"``."""
    if not isinstance(d, Mapping):
        raise InputError(f"failure: expected a mapping with keys kind, joint, time; got {d!r}")
    return failure_kind(d.get("kind", DEFAULT_KIND)).from_dict(d)


def draw_failure(rng: np.random.Generator, joints: Sequence[int], duration: float, kind: str = DEFAULT_KIND,
                 **params: Any) -> Failure:
    """A ``kind`` failure (with ``params``) of a joint drawn uniformly from ``joints`` (1-based),
    then at a time uniform over [0, duration] [s].

    The draw order (joint first, then time) is part of the contract: the same seed gives the
    same failure in the library, the env, the CLI and campaigns.
    """
    make = failure_kind(kind).make
    return make(*_draw(rng, joints, duration), **params)


def _draw(rng: np.random.Generator, joints: Sequence[int], duration: float) -> tuple[int, float]:
    """(joint, time [s]): the joint first, then the time (:func:`draw_failure`)."""
    pool = tuple(int(j) for j in joints)
    if not pool:
        raise SimulationError("failure: the plan has no tolerant joints to draw a random failure from")
    joint = pool[int(rng.integers(len(pool)))]
    return joint, float(rng.uniform(0.0, float(duration)))


def joint_pool(plan: Any, pool: str) -> tuple[int, ...]:
    """The 1-based joints of :data:`JOINT_POOLS` entry ``pool`` for ``plan``."""
    if pool not in JOINT_POOLS:
        raise InputError(f"joints: unknown {pool!r}; valid: {', '.join(JOINT_POOLS)}")
    return tuple(int(j) for j in plan.tolerant_joints) if pool == "tolerant" else tuple(range(1, int(plan.dof) + 1))


def resolve_failure(failure: Any, plan: Any, rng: np.random.Generator | int | None,
                    duration: float) -> Failure | None:
    """The Failure of a ``failure=`` argument: None or ``"none"`` (no failure), a Failure, its
    JSON form (a mapping), or ``"random"`` (a lock of a tolerant joint drawn with ``rng`` over
    [0, duration] [s], :func:`draw_failure`)."""
    if failure is None:
        return None
    if isinstance(failure, Failure):
        return failure
    if isinstance(failure, str):
        if failure == "random":
            return LockedJointFailure.random(plan, rng, duration)
        if failure == "none":
            return None
        raise InputError(f"failure: unknown {failure!r}; valid: None, 'none', 'random', a Failure "
                         f"({_kinds()}) or {{kind, joint, time}}")
    if isinstance(failure, Mapping):
        return failure_from_dict(failure)
    raise InputError(f"failure: expected None, 'random', a Failure or {{kind, joint, time}}, "
                     f"got {type(failure).__name__}")


def _check_joint_time(j: object, t: object) -> tuple[int, float]:
    if isinstance(j, (bool, np.bool_)) or not isinstance(j, numbers.Integral) or int(j) < 1:
        raise InputError(f"failure.joint: expected a 1-based joint number (integer >= 1), got {j!r}")
    if isinstance(t, (bool, np.bool_)) or not isinstance(t, numbers.Real) or not math.isfinite(float(t)):
        raise InputError(f"failure.time: expected a finite number of seconds >= 0, got {t!r}")
    if float(t) < 0.0:
        raise InputError(f"failure.time: must be >= 0 [s], got {t!r}")
    return int(j), float(t)


@dataclass(frozen=True)
class LockedJointFailure:
    """Joint ``joint`` (1-based) locks at ``time`` [s] after the start of the motion: exactly and
    instantly, at the value it has then (the failure the paper's guarantee is derived for)."""

    kind: ClassVar[str] = "lock"
    kinematic: ClassVar[bool] = True

    joint: int
    """1-based joint number."""
    time: float
    """Failure time [s] from the start of the motion (0 <= time <= nominal duration)."""

    def __post_init__(self) -> None:
        j, t = _check_joint_time(self.joint, self.time)
        object.__setattr__(self, "joint", j)
        object.__setattr__(self, "time", t)

    # ------------------------------------------------------------------ the seam
    def event_steps(self, dt: float) -> tuple[int, ...]:
        """One event: the first step at or after ``time`` (the lock is also the detection)."""
        return (steps_for(self.time, dt),)

    def apply(self, plant: Plant, step: int) -> None:
        """The lock equality of the joint, at the joint's actual value (``Plant.lock``)."""
        j = self.joint - 1
        plant.lock(j, float(plant.data.qpos[j]))

    def driven(self, dof: int) -> np.ndarray:
        """Every joint but the locked one (its motor is off; the lock holds it)."""
        out = np.ones(dof, dtype=bool)
        out[self.joint - 1] = False
        return out

    def fixed_joint(self, q: np.ndarray) -> FixedJoint:
        """The locked joint, at its value at the lock."""
        j = self.joint - 1
        return FixedJoint(j, float(q[j]))

    # ------------------------------------------------------------------ construction and JSON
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
        rng = np.random.default_rng(rng)
        pool = tuple(int(j) for j in (plan.tolerant_joints if joints is None else joints))
        if not pool:
            raise SimulationError("failure: the plan has no tolerant joints to draw a random failure from")
        if duration is None:
            duration = nominal_duration(plan)
        duration = float(duration)
        if not math.isfinite(duration) or duration < 0:
            raise InputError(f"duration: expected a finite number of seconds >= 0, got {duration!r}")
        return cls(*_draw(rng, pool, duration))

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> LockedJointFailure:
        """From ``{"kind": "lock", "joint": j, "time": t}`` (``kind`` optional, ``time_s``
        accepted for ``time``)."""
        if not isinstance(d, Mapping):
            raise InputError(f"failure: expected a mapping with keys kind, joint, time; got {d!r}")
        unknown = set(d) - {"kind", "joint", "time", "time_s"}
        if unknown:
            raise InputError(f"failure: unknown key {sorted(unknown)[0]!r}; valid: kind, joint, time")
        if d.get("kind", cls.kind) != cls.kind:
            raise InputError(f"failure.kind: {d['kind']!r} is not {cls.kind!r}; valid: {cls.kind}")
        if "joint" not in d or ("time" not in d and "time_s" not in d):
            raise InputError(f"failure: needs keys joint and time, got {sorted(d)}")
        return cls(d["joint"], d["time"] if "time" in d else d["time_s"])

    def to_dict(self) -> dict[str, Any]:
        """``{"kind": "lock", "joint": j, "time_s": t}``."""
        return {"kind": self.kind, "joint": self.joint, "time_s": self.time}


register(LockedJointFailure.kind, LockedJointFailure, LockedJointFailure.from_dict)

__all__ = [
    "DEFAULT_KIND",
    "FAILURE_KINDS",
    "Failure",
    "FailureKind",
    "FixedJoint",
    "JOINT_POOLS",
    "LockedJointFailure",
    "Plant",
    "draw_failure",
    "failure_kind",
    "failure_from_dict",
    "joint_pool",
    "register",
    "resolve_failure",
]
