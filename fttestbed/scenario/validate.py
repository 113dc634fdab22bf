"""The shared value checks of scenario data, each a one-line ScenarioError.

Every check (:func:`check_table`, :func:`check_bool`, :func:`check_numbers`,
:func:`check_positive`, :func:`check_integer`) raises a :class:`~fttestbed.errors.ScenarioError`
naming the place (``where``: the file), the key and the value, from one of this module's
``MSG_*`` templates (:func:`fail` formats one); unknown keys name the valid ones. Angles
(``euler_zxz_deg``, ``configuration_deg``) are bounded by :data:`MAX_ANGLE_DEG`.

Why a module: the same checks serve every table of the format (:mod:`.format`) and the
random-obstacle spec, so a type or range error reads the same wherever it occurs; the
templates are the one home of these messages (tests format them to compare).
"""

from __future__ import annotations

import math
import numbers
from typing import Any
from collections.abc import Mapping, Sequence

import numpy as np

from ..errors import ScenarioError

MSG_NOT_TABLE = "{where}: {key}: expected a table, got {value!r}"
MSG_UNKNOWN_KEY = "{where}: {key}: unknown key; valid: {valid}"
MSG_NOT_BOOL = "{where}: {key}: expected true or false, got {value!r}"
MSG_NOT_STRING = "{where}: {key}: expected a non-empty string, got {value!r}"
MSG_NOT_LIST = "{where}: {key}: expected a list of {n} numbers, got {value!r}"
MSG_LENGTH = "{where}: {key}: expected {n} numbers, got {got}: {value!r}"
MSG_NOT_NUMBER = "{where}: {key}: expected a number, got {value!r}"
MSG_NOT_FINITE = "{where}: {key}: must be finite, got {value!r}"
MSG_NOT_POSITIVE = "{where}: {key}: must be > 0 [{unit}], got {value!r}"
MSG_NOT_INT = "{where}: {key}: expected an integer >= {low}, got {value!r}"
#: An angle (euler_zxz_deg, configuration_deg) beyond :data:`MAX_ANGLE_DEG`.
MSG_ANGLE_RANGE = "{where}: {key}: |angle| must be <= {max:g} deg, got {value!r}"

#: Largest |angle| [deg] accepted in euler_zxz_deg and configuration_deg (about 28 turns: any
#: sane angle, while 1e300 -- which makes sin/cos meaningless -- is refused).
MAX_ANGLE_DEG = 1e4
#: Largest |coordinate| of a position or obstacle centre, and largest radius [m]: far beyond
#: any arm, small enough that squares and products stay finite (1e308 overflowed in IK).
MAX_COORD_M = 1e3
#: Largest |component| of a quaternion (it is normalized; 1e308 overflows the norm).
MAX_QUAT = 1e6
#: A coordinate (or component) beyond its bound.
MSG_MAGNITUDE = "{where}: {key}: |value| must be <= {max:g}{unit}, got {value!r}"


def fail(template: str, **kw: Any) -> ScenarioError:
    return ScenarioError(template.format(**kw))


def check_table(value: Any, key: str, where: str, valid: Sequence[str]) -> Mapping:
    if not isinstance(value, Mapping):
        raise fail(MSG_NOT_TABLE, where=where, key=key, value=value)
    for k in value:
        if k not in valid:
            label = k if key == "scenario" else f"{key}.{k}"
            raise fail(MSG_UNKNOWN_KEY, where=where, key=label, valid=", ".join(valid))
    return value


def is_number(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))


def check_numbers(value: Any, n: int | tuple[int, ...], key: str, where: str,
                  max_abs_deg: float | None = None, max_abs: float | None = None, unit: str = " m") -> np.ndarray:
    """A finite float vector of one of the allowed lengths ``n``; with ``max_abs_deg`` an angle
    vector [deg] whose every |value| <= max_abs_deg (:data:`MSG_ANGLE_RANGE`); with ``max_abs``
    every |value| <= max_abs (:data:`MSG_MAGNITUDE`, ``unit`` in the message)."""
    allowed = (n,) if isinstance(n, int) else tuple(n)
    desc = " or ".join(str(a) for a in allowed)
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, (list, tuple)):
        raise fail(MSG_NOT_LIST, where=where, key=key, n=desc, value=value)
    if len(value) not in allowed:
        raise fail(MSG_LENGTH, where=where, key=key, n=desc, got=len(value), value=list(value))
    for i, v in enumerate(value):
        if not is_number(v):
            raise fail(MSG_NOT_NUMBER, where=where, key=f"{key}[{i}]", value=v)
        if not math.isfinite(v):
            raise fail(MSG_NOT_FINITE, where=where, key=f"{key}[{i}]", value=v)
        if max_abs_deg is not None and abs(v) > max_abs_deg:
            raise fail(MSG_ANGLE_RANGE, where=where, key=f"{key}[{i}]", max=max_abs_deg, value=v)
        if max_abs is not None and abs(v) > max_abs:
            raise fail(MSG_MAGNITUDE, where=where, key=f"{key}[{i}]", max=max_abs, unit=unit, value=v)
    return np.array(value, dtype=float)


def check_positive(value: Any, key: str, where: str, unit: str = "m") -> float:
    if not is_number(value):
        raise fail(MSG_NOT_NUMBER, where=where, key=key, value=value)
    if not math.isfinite(value):
        raise fail(MSG_NOT_FINITE, where=where, key=key, value=value)
    if value <= 0:
        raise fail(MSG_NOT_POSITIVE, where=where, key=key, unit=unit, value=value)
    return float(value)


def check_integer(value: Any, key: str, where: str, low: int = 0) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral) or value < low:
        raise fail(MSG_NOT_INT, where=where, key=key, low=low, value=value)
    return int(value)


def check_bool(d: Mapping, key: str, where: str) -> bool:
    v = d.get(key, False)
    if not isinstance(v, (bool, np.bool_)):
        raise fail(MSG_NOT_BOOL, where=where, key=key, value=v)
    return bool(v)


__all__ = [
    "MAX_COORD_M", "MAX_QUAT", "MSG_MAGNITUDE",
    "check_bool", "check_integer", "check_numbers", "check_positive", "check_table", "fail", "is_number",
    "MSG_NOT_TABLE",
    "MSG_UNKNOWN_KEY",
    "MSG_NOT_BOOL",
    "MSG_NOT_STRING",
    "MSG_NOT_LIST",
    "MSG_LENGTH",
    "MSG_NOT_NUMBER",
    "MSG_NOT_FINITE",
    "MSG_NOT_POSITIVE",
    "MSG_NOT_INT",
    "MSG_ANGLE_RANGE",
    "MAX_ANGLE_DEG",
]
