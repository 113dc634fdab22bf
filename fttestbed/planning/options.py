"""Planner options: one frozen dataclass with documented defaults and units.

``PlannerOptions.from_dict`` validates the ``[planner]`` table of a scenario file; every
error is a one-line :class:`~fttestbed.errors.ScenarioError` naming the file, the key and
the value, e.g. ``scenarios/x.toml: planner.margin_m: must be >= 0 [m], got -1``.
Direct construction (``PlannerOptions(margin_m=-1)``) raises :class:`InputError` with the
same text, prefixed ``PlannerOptions``.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import asdict, dataclass, field, fields
from typing import Any, Mapping

import numpy as np

from ..errors import InputError, ScenarioError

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


#: Newton tolerance of exact points on M_g: hyperplane hits and escape end points (task error max-norm).
EXACT_TOL = 1e-12
#: Tolerance for θ_si = γ_gi on a critical joint (the coincident-projection exception) [rad].
COINCIDENT_TOL = 1e-9


def _opt(default: Any, unit: str, low: float, strict: bool = False) -> Any:
    """Field with validation metadata: value >= low (> low if strict), ``unit`` for messages."""
    return field(default=default, metadata={"unit": unit, "low": low, "strict": strict})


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

    path_samples: int = _opt(48, "", 2)
    """Samples [count] stored per surface path from theta_s to gamma_g (>= 2)."""

    start_candidates: int = _opt(24, "", 1)
    """Start configurations theta_s [count] tried from M_s when the start is a pose."""

    max_pairs: int = _opt(40, "", 1)
    """(theta_s, gamma_g) pairs [count] tried before the planner gives up."""

    quadratic_tries: int = _opt(24, "", 0)
    """Random monotonic quadratic paths [count] tried per path after the linear one."""

    cubic_tries: int = _opt(24, "", 0)
    """Random monotonic cubic paths [count] tried per path after the quadratic ones."""

    ik_seeds: int = _opt(32, "", 1)
    """Random IK seeds [count] used to discover the self-motion manifolds."""

    seed: int = _opt(0, "", 0)
    """Seed of the planner's ``numpy.random.Generator`` (>= 0)."""

    def __post_init__(self) -> None:
        for f in fields(self):
            err = _check(f, getattr(self, f.name))
            if err is not None:
                template, extra = err
                raise InputError(template.format(where="PlannerOptions", label=f.name,
                                                 value=getattr(self, f.name), **extra))

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        """The valid option names, in declaration order."""
        return tuple(f.name for f in fields(cls))

    @classmethod
    def from_dict(cls, d: Mapping[str, Any] | None, where: str = "planner", section: str = "planner") -> "PlannerOptions":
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
        values = {}
        for name, f in by_name.items():
            if name not in d:
                continue
            v = d[name]
            err = _check(f, v)
            if err is not None:
                template, extra = err
                raise ScenarioError(template.format(where=where, label=f"{section}.{name}", value=v, **extra))
            values[name] = float(v) if f.type in ("float", float) else int(v)
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of all options (the inverse of ``from_dict``)."""
        return asdict(self)


def _check(f, v: Any) -> tuple[str, dict] | None:
    """None if ``v`` is valid for field ``f``, else (message template, extra format args)."""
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
    if v < low or (strict and v == low):
        lo = f"{low:g}"
        bound = f"{'>' if strict else '>='} {lo}" + (f" [{unit}]" if unit else "")
        return MSG_OPT_RANGE, {"bound": bound}
    return None


__all__ = ["PlannerOptions", "EXACT_TOL", "COINCIDENT_TOL"]
