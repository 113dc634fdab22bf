"""Planner options: one frozen dataclass with documented defaults and units.

``PlannerOptions.from_dict`` validates the ``[planner]`` table of a scenario file; every
error is a one-line :class:`~fttestbed.errors.ScenarioError` naming the file, the key and
the value, e.g. ``scenarios/x.toml: planner.margin_m: must be >= 0 [m], got -1``.
Direct construction (``PlannerOptions(margin_m=-1)``) raises :class:`InputError` with the
same text, prefixed ``PlannerOptions``.

Where PlannerOptions lives (issue 19): here, in planning, because its fields and defaults are
the planner's; this module imports only :mod:`fttestbed.errors`. A scenario *holds* an
instance (its ``[planner]`` table), so :mod:`fttestbed.scenario` (the layer above planning)
imports it from here, and planning never imports scenario at run time (``Scenario`` appears
in planning only in type hints). tests/test_imports.py keeps it so.
"""

from __future__ import annotations

import math
import numbers
import time
from dataclasses import asdict, dataclass, field, fields
from typing import Any
from collections.abc import Mapping

import numpy as np

from ..errors import InputError, PlanningError, ScenarioError

#: ``{where}: {label}: unknown key; valid: {valid}`` (``label`` is ``section.key``)
MSG_OPT_UNKNOWN = "{where}: {label}: unknown key; valid: {valid}"
#: ``{where}: {section}: expected a table, got {value}``
MSG_OPT_NOT_TABLE = "{where}: {section}: expected a table, got {value!r}"
#: a float option that is not a number (bool or string): ``... expected a number [unit], got ...``
MSG_OPT_NOT_NUMBER = "{where}: {label}: expected a number [{unit}], got {value!r}"
#: a float option that is NaN or inf
MSG_OPT_NOT_FINITE = "{where}: {label}: must be finite [{unit}], got {value!r}"
#: an integer option given a float, bool or string
MSG_OPT_NOT_INT = "{where}: {label}: expected an integer, got {value!r}"
#: out of range: ``{bound}`` reads e.g. ``>= 0 [m]`` or ``>= 2``
MSG_OPT_RANGE = "{where}: {label}: must be {bound}, got {value!r}"
#: a bool option given something else
MSG_OPT_NOT_BOOL = "{where}: {label}: expected true or false, got {value!r}"
#: ``tolerate`` neither "all" nor a non-empty list of distinct 1-based joints
MSG_OPT_TOLERATE = ('{where}: {label}: expected "all" or a non-empty list of distinct 1-based joints '
                    '(e.g. [1, 2, 3]), got {value!r}')


#: Newton tolerance of exact points on M_g: hyperplane hits and escape end points (task error max-norm).
EXACT_TOL = 1e-12
#: Tolerance for θ_si = γ_gi on a critical joint (the coincident-projection exception) [rad].
COINCIDENT_TOL = 1e-9


def _opt(default: Any, unit: str, low: float, strict: bool = False, high: float | None = None) -> Any:
    """Field with validation metadata: value >= low (> low if strict), <= high (every integer
    has one: a huge count would run for days or exhaust memory), ``unit`` for messages."""
    return field(default=default, metadata={"unit": unit, "low": low, "strict": strict, "high": high})


#: Upper bound of the count options (path_samples, start_candidates, max_pairs, ..._tries).
MAX_COUNT = 10_000
#: Upper bound of ik_seeds.
MAX_IK_SEEDS = 100_000
#: Upper bound of seed (a signed 64-bit integer, as JSON and numpy keep it).
MAX_SEED = 2**63 - 1


def _special(default: Any, kind: str) -> Any:
    """Field validated by ``kind`` ("bool" or "tolerate") instead of a numeric range."""
    return field(default=default, metadata={"kind": kind})


@dataclass(frozen=True)
class PlannerOptions:
    """Tuning of the failure-tolerant planner (paper Sections III-IV).

    All defaults are the ones the bundled scenarios and tests use.
    """

    margin_m: float = _opt(0.01, "m", 0.0)
    """Safety margin [m] every certified configuration keeps from the obstacles.

    It covers the dynamic tracking error of the simulated controller: a plan certified with
    this margin stays collision free while tracked with an error below it."""

    manifold_gap_rad: float = _opt(0.02, "rad", 0.0, strict=True)
    """Largest infinity-norm joint gap [rad] between consecutive samples of a traced
    self-motion manifold (M_s, M_g)."""

    path_spacing_rad: float = _opt(0.05, "rad", 0.0, strict=True)
    """Largest infinity-norm distance [rad] between the end points on gamma_g of two
    neighbouring surface paths (the density of the failure-surface web)."""

    path_samples: int = _opt(48, "", 2, high=MAX_COUNT)
    """Samples [count] stored per surface path from theta_s to gamma_g (>= 2)."""

    start_candidates: int = _opt(24, "", 1, high=MAX_COUNT)
    """Cap [count] on the start configurations theta_s taken per goal arc from the exact
    feasible set of eq. 6 on M_s (best hyperplane slack first, then spread over the set)."""

    max_pairs: int = _opt(40, "", 1, high=MAX_COUNT)
    """(theta_s, gamma_g) pairs [count] tried before the planner gives up."""

    quadratic_tries: int = _opt(24, "", 0, high=MAX_COUNT)
    """Random monotonic quadratic paths [count] tried per path after the linear one."""

    cubic_tries: int = _opt(24, "", 0, high=MAX_COUNT)
    """Random monotonic cubic paths [count] tried per path after the quadratic ones."""

    ik_seeds: int = _opt(32, "", 1, high=MAX_IK_SEEDS)
    """Random IK seeds [count] used to discover the self-motion manifolds."""

    seed: int = _opt(0, "", 0, high=MAX_SEED)
    """Seed of the planner's ``numpy.random.Generator`` (>= 0)."""

    time_budget_s: float = _opt(60.0, "s", 0.0, strict=True)
    """Wall-time budget [s] of one plan: the search stops with a PlanningError naming the
    stage and what was tried once it is spent (checked between units of work, each well
    under a second)."""

    tolerate: str | tuple[int, ...] = _special("all", "tolerate")
    """Joints the plan must tolerate: "all" (every non-critical joint) or 1-based joints."""

    fallback: bool = _special(True, "bool")
    """When the necessary condition (eq. 6) fails only for some of the requested joints,
    plan for the others and record which were dropped and why (``Plan.dropped_joints``)."""

    def __post_init__(self) -> None:
        for f in fields(self):
            err = _check(f, getattr(self, f.name))
            if err is not None:
                template, extra = err
                raise InputError(template.format(where="PlannerOptions", label=f.name,
                                                 value=getattr(self, f.name), **extra))
        if self.tolerate != "all":
            object.__setattr__(self, "tolerate", tuple(int(j) for j in self.tolerate))
        object.__setattr__(self, "fallback", bool(self.fallback))

    def tolerated(self, dof: int) -> tuple[int, ...]:
        """0-based joints requested by ``tolerate`` on a ``dof``-joint arm; InputError
        (naming ``planner.tolerate``) for a joint outside 1..dof."""
        if isinstance(self.tolerate, str):  # "all" (validated)
            return tuple(range(dof))
        bad = [j for j in self.tolerate if j > dof]
        if bad:
            raise InputError(MSG_OPT_RANGE.format(where="planner", label="planner.tolerate",
                                                  bound=f"joints in 1..{dof}", value=list(self.tolerate)))
        return tuple(sorted(j - 1 for j in self.tolerate))

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        """The valid option names, in declaration order."""
        return tuple(f.name for f in fields(cls))

    @classmethod
    def from_dict(cls, d: Mapping[str, Any] | None, where: str = "planner", section: str = "planner") -> PlannerOptions:
        """Validated options from a mapping (a scenario's ``[planner]`` table).

        Missing keys take their defaults. Raises ScenarioError (one line, naming ``where``,
        ``section.key`` and the value) on an unknown key, a wrong type or a value out of range.
        """
        if d is None:
            return cls()
        if not isinstance(d, Mapping):
            raise ScenarioError(MSG_OPT_NOT_TABLE.format(where=where, section=section, value=d))
        by_name = {f.name: f for f in fields(cls)}
        for key in d:
            if key not in by_name:
                raise ScenarioError(
                    MSG_OPT_UNKNOWN.format(where=where, label=f"{section}.{key}", valid=", ".join(by_name))
                )
        values: dict[str, Any] = {}
        for name, f in by_name.items():
            if name not in d:
                continue
            v = d[name]
            err = _check(f, v)
            if err is not None:
                template, extra = err
                raise ScenarioError(template.format(where=where, label=f"{section}.{name}", value=v, **extra))
            kind = f.metadata.get("kind")
            if kind == "tolerate":
                values[name] = v if v == "all" else tuple(int(j) for j in v)
            elif kind == "bool":
                values[name] = bool(v)
            else:
                values[name] = float(v) if f.type in ("float", float) else int(v)
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of all options (the inverse of ``from_dict``); ``tolerate`` is "all" or a list."""
        d = asdict(self)
        if d["tolerate"] != "all":
            d["tolerate"] = list(d["tolerate"])
        return d


def _check(f, v: Any) -> tuple[str, dict] | None:
    """None if ``v`` is valid for field ``f``, else (message template, extra format args)."""
    kind = f.metadata.get("kind")
    if kind == "bool":
        return None if isinstance(v, (bool, np.bool_)) else (MSG_OPT_NOT_BOOL, {})
    if kind == "tolerate":
        if isinstance(v, str):
            return None if v == "all" else (MSG_OPT_TOLERATE, {})
        if not isinstance(v, (list, tuple)) or not v:
            return MSG_OPT_TOLERATE, {}
        if any(isinstance(j, (bool, np.bool_)) or not isinstance(j, numbers.Integral) or j < 1 for j in v):
            return MSG_OPT_TOLERATE, {}
        if len(set(int(j) for j in v)) != len(v):
            return MSG_OPT_TOLERATE, {}
        return None
    unit = f.metadata["unit"]
    low = f.metadata["low"]
    strict = f.metadata["strict"]
    is_float = f.type in ("float", float)
    if is_float:
        if isinstance(v, bool) or not isinstance(v, numbers.Real):
            return MSG_OPT_NOT_NUMBER, {"unit": unit}
        if not math.isfinite(v):
            return MSG_OPT_NOT_FINITE, {"unit": unit}
    else:
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Integral):
            return MSG_OPT_NOT_INT, {}
    high = f.metadata.get("high")
    if v < low or (strict and v == low):
        lo = f"{low:g}"
        bound = f"{'>' if strict else '>='} {lo}" + (f" [{unit}]" if unit else "")
        return MSG_OPT_RANGE, {"bound": bound}
    if high is not None and v > high:
        return MSG_OPT_RANGE, {"bound": f"<= {high}" + (f" [{unit}]" if unit else "")}
    return None


class Deadline:
    """The wall-time budget of one plan (``PlannerOptions.time_budget_s``), from ``time.perf_counter``."""

    def __init__(self, budget_s: float, t0: float | None = None):
        self.budget_s = float(budget_s)
        """The budget [s]."""
        self.t0 = time.perf_counter() if t0 is None else float(t0)
        """Start time [s] (perf_counter)."""

    def elapsed(self) -> float:
        """Seconds since the start [s]."""
        return time.perf_counter() - self.t0

    def expired(self) -> bool:
        """True once the budget is spent."""
        return self.elapsed() > self.budget_s

    def check(self, stage: str, tried: str) -> None:
        """PlanningError (MSG_BUDGET) naming ``stage`` and ``tried`` if the budget is spent."""
        if self.expired():
            raise PlanningError(MSG_BUDGET.format(budget=self.budget_s, stage=stage,
                                                  elapsed=self.elapsed(), tried=tried))


#: The time budget ran out: ``{stage}`` is the planner step, ``{tried}`` what it had tried.
MSG_BUDGET = ("time budget {budget:g} s spent in stage '{stage}' after {elapsed:.1f} s ({tried}); "
              "raise planner.time_budget_s (CLI --time-budget)")

__all__ = ["PlannerOptions", "Deadline", "EXACT_TOL", "COINCIDENT_TOL", "MSG_BUDGET"]
