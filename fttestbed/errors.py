"""Exceptions of fttestbed: one base class, so callers (and the CLI) catch one type.

Every error's message is one line naming the offending field and value (the CLI prints it
as ``fttestbed: error: <message>``); :func:`first_line` is the one way to quote another
exception inside such a line (its first line, or its type name when the message is empty).

The subclasses say what went wrong, not where: :class:`InputError` (a bad argument value or
shape), :class:`ScenarioError` (a scenario file; :class:`DrawError` when a random draw, not the
file, failed), :class:`RobotError` (a model the testbed cannot use), :class:`UnreachableError`,
:class:`PlanningError` (no tolerant plan; the message names the failed condition) and
:class:`SimulationError`. Why one base: the CLI turns any :class:`FTError` into exit code 2.
"""

from __future__ import annotations


class FTError(Exception):
    """Base class of every error fttestbed raises on bad input or an impossible task.

    The message is one line that names the offending field and value.
    """


class RobotError(FTError):
    """Unknown robot, or an MJCF the testbed cannot use (no tool site, unsupported joint)."""


class InputError(FTError):
    """Array of the wrong shape, NaN/inf, or a value out of its valid range."""


class ScenarioError(FTError):
    """Malformed or inconsistent scenario file."""


class DrawError(ScenarioError):
    """A random draw (IK seeds, obstacle placement) found no valid value; unlike the other
    scenario errors it depends on the random numbers, so another draw may succeed."""


class UnreachableError(FTError):
    """A task pose that inverse kinematics cannot reach."""


class PlanningError(FTError):
    """No failure-tolerant plan exists for a scenario; the message says which condition failed."""


class SimulationError(FTError):
    """The simulator could not execute a request (bad failure spec, missing plan, ...)."""


def first_line(exc: BaseException) -> str:
    """The first line of ``exc``'s message, or its type name when the message is empty
    (``str(exc).splitlines()[0]`` raises IndexError on an empty message)."""
    lines = str(exc).strip().splitlines()
    return lines[0] if lines else type(exc).__name__


__all__ = [
    "first_line",
    "FTError",
    "RobotError",
    "InputError",
    "ScenarioError",
    "DrawError",
    "UnreachableError",
    "PlanningError",
    "SimulationError",
]
