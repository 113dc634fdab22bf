"""What every command module shares: the parser class, argument types, exit codes, the one-line
error format and the output helpers.

* :class:`Parser`: an ``ArgumentParser`` whose usage errors raise :class:`UsageError`, so they
  are reported like any other error (one line, exit 2) instead of argparse's usage block;
* argument types that reject bad values with a one-line message (``nonneg_int``,
  ``positive_int``, ``finite_float``, ``joint_pair``, ``seed_int``);
* the exit codes (``EXIT_OK``, ``EXIT_FAILED``, ``EXIT_ERROR``, ``EXIT_INTERRUPT``) and
  :func:`trial_exit`, the code of a simulated trial's outcome;
* :func:`error_message` / :func:`print_error` / :func:`print_warning`: ``fttestbed: error:
  <one line>`` on stderr; :func:`write_or_print`: a text output to a file or stdout.

Why one module: every command reports errors and exits the same way (README "Exit codes").
"""

from __future__ import annotations

import argparse
import functools
import os
import sys
import warnings
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from ..errors import InputError
from ..io import atomic_write

PROG = "fttestbed"
#: Exit codes, the same for every command (README "Exit codes"):
#: 0 success (simulate/render/demo: the goal reached with zero obstacle contact);
#: 1 the trial ran but the goal was missed or an obstacle touched (also for a critical-joint
#: negative control, whose outcome line says the miss was expected);
#: 2 bad input or usage (one line ``fttestbed: error: ...``, no output files); 130 interrupted.
EXIT_OK, EXIT_FAILED, EXIT_ERROR, EXIT_INTERRUPT = 0, 1, 2, 130


class UsageError(Exception):
    """Bad command line (reported like any other error: one line, exit 2)."""


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors raise :class:`UsageError` (one line, exit 2)."""

    def error(self, message: str) -> NoReturn:  # argparse would print the usage block and exit
        raise UsageError(f"{message} (see '{self.prog} -h')")

    def set_defaults(self, **kwargs: Any) -> None:
        """As argparse's; a command ``func`` runs with :func:`quiet_warnings` (no raw warnings)."""
        if "func" in kwargs:
            kwargs["func"] = quiet_warnings(kwargs["func"])
        super().set_defaults(**kwargs)


def quiet_warnings(func: Callable[..., int]) -> Callable[..., int]:
    """``func`` with Python warnings (a gimbal-lock UserWarning, numpy RuntimeWarnings) not
    printed: a command's stderr holds only its own one-line errors and warnings."""
    @functools.wraps(func)
    def run(*args: Any, **kwargs: Any) -> int:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return func(*args, **kwargs)
    return run


def _one_line(text: str) -> str:
    return "; ".join(part.strip() for part in str(text).splitlines() if part.strip()) or "unknown error"


def error_message(exc: BaseException) -> str:
    """The one-line text the CLI prints for ``exc``."""
    if isinstance(exc, OSError) and exc.strerror:
        where = exc.filename if exc.filename is not None else ""
        return _one_line(f"{where}: {exc.strerror}" if where else exc.strerror)
    return _one_line(str(exc) or type(exc).__name__)


def _int_at_least(text: str, low: int, what: str, high: int | None = None) -> int:
    """``int(text)`` if it is in ``low..high``, else an argparse error ``expected <what>, got '<text>'``."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
    if value < low or (high is not None and value > high):
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
    return value


#: Largest seed an option accepts (a signed 64-bit integer, as JSON and numpy keep it).
MAX_SEED = 2**63 - 1


def bounded_int(low: int, high: int) -> Callable[[str], int]:
    """An argparse type: an integer in ``low..high`` (every count option has a documented bound)."""
    def parse(text: str) -> int:
        return _int_at_least(text, low, f"an integer in {low}..{high}", high)
    parse.__name__ = f"int {low}..{high}"
    return parse


def nonneg_int(text: str) -> int:
    """An integer >= 0."""
    return _int_at_least(text, 0, "an integer >= 0")


def positive_int(text: str) -> int:
    """An integer >= 1 (counts: trials, instants, workers, batch sizes)."""
    return _int_at_least(text, 1, "an integer >= 1")


def write_or_print(text: str, output: str | None) -> None:
    if output is None or output == "-":
        sys.stdout.write(text)
    else:
        atomic_write(output, text)


def finite_float(text: str) -> float:
    """A finite float (NaN and inf are rejected by the parser: one line, exit 2)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not np.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def joint_pair(text: str) -> tuple[int, int]:
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        return int(parts[0]), int(parts[1])
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a joint pair I,J (1-based), got {text!r}") from None


def trial_exit(out) -> int:
    """EXIT_OK if the Outcome ``out`` reached the goal with zero obstacle contact, else EXIT_FAILED."""
    return EXIT_OK if out.reached and out.obstacle_contact_steps == 0 else EXIT_FAILED


def seed_int(text: str) -> int:
    """A random seed: an integer in 0..MAX_SEED (numpy.random.default_rng refuses negative seeds)."""
    return _int_at_least(text, 0, f"a seed (integer in 0..{MAX_SEED})", MAX_SEED)


def check_outputs(inputs: Sequence[str | os.PathLike | None],
                  outputs: Mapping[str, str | os.PathLike | None]) -> None:
    """InputError if an output (``{option: path}``) is one of the ``inputs`` (the same resolved
    path or the same file), so ``plan s.toml -o s.toml`` cannot overwrite its scenario; call it
    before any work."""
    ins = [Path(p) for p in inputs if p is not None]
    for option, out in outputs.items():
        if out is None or str(out) == "-":
            continue
        o = Path(out)
        for i in ins:
            same = os.path.realpath(o) == os.path.realpath(i)  # never raises on a symlink loop
            if not same and o.exists() and i.exists():
                try:
                    same = os.path.samefile(o, i)
                except OSError:
                    same = False
            if same:
                raise InputError(f"{option}: {str(out)!r} is an input of this command ({str(i)!r}); "
                                 "choose another output file")


def print_warning(text: str) -> None:
    """Print ``fttestbed: warning: <text>`` on stderr (one line)."""
    print(f"{PROG}: warning: {_one_line(text)}", file=sys.stderr)


def print_error(exc: BaseException) -> None:
    """Print ``exc`` as the one line ``fttestbed: error: ...`` on stderr."""
    print(f"{PROG}: error: {error_message(exc)}", file=sys.stderr)


__all__ = ["bounded_int", "check_outputs", "error_message", "EXIT_ERROR", "EXIT_FAILED", "EXIT_INTERRUPT", "EXIT_OK",
           "finite_float", "joint_pair", "MAX_SEED", "positive_int", "nonneg_int", "Parser", "print_error",
           "print_warning", "PROG", "quiet_warnings", "seed_int", "trial_exit", "UsageError", "write_or_print"]
