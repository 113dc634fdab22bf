"""The ``fttestbed`` entry point: build the parser from the command modules and run one command.

:func:`main` parses ``argv`` with the parser of every module in :data:`COMMAND_MODULES` (help
order; the commands are listed in :mod:`fttestbed.cli`) and returns the command's exit code.
Exit codes (every command; README "Exit codes"): 0 success (simulate/render/demo: the goal
reached with zero obstacle contact); 1 the trial ran but missed the goal or touched an
obstacle (also a critical-joint negative control, whose outcome line says the miss was
expected); 2 bad input or usage: any ``FTError``, ``OSError`` or ``ValueError`` becomes one
line ``fttestbed: error: <message>`` on stderr (no traceback); 130 interrupted (Ctrl-C); 143
terminated (SIGTERM, handled like Ctrl-C: :class:`Terminated` is a KeyboardInterrupt, so
every cleanup runs). Outputs are staged (:func:`fttestbed.io.staged_outputs`), so a failed
or interrupted command leaves no new file.

Adding a command ``foo``: in ``cli/foo.py`` write ``_setup_foo(sub)`` that calls
``sub.add_parser("foo", ...)``, adds its arguments and ``set_defaults(func=_cmd_foo)``; write
``_cmd_foo(args) -> int`` (raise FTError for bad input, return the exit code); set
``COMMANDS = [_setup_foo]`` and add the module to :data:`COMMAND_MODULES`. Shared argument
types and the error format: :mod:`.common`.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from types import FrameType

from ..version import __version__
from ..errors import FTError
from . import audit, campaign, demo, info, manifolds, plan, scenario, sim
from .common import (  # noqa: F401  (EXIT_FAILED re-exported)
    EXIT_ERROR,
    EXIT_FAILED,
    EXIT_INTERRUPT,
    EXIT_OK,
    PROG,
    Parser,
    UsageError,
    error_message,
    print_error,
)

#: Exit code of a command ended by SIGTERM (128 + 15, the shell's convention; README "Exit codes").
EXIT_TERMINATED = 128 + int(signal.SIGTERM)


class Terminated(KeyboardInterrupt):
    """Raised in the main thread by SIGTERM: a KeyboardInterrupt, so it unwinds through the
    same cleanups as Ctrl-C (staged outputs removed, a campaign's finished prefix written)."""


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[list[bool]]:
    """While active (main thread only), SIGTERM raises :class:`Terminated` once; a second
    SIGTERM during the cleanup is ignored (SIGKILL still ends the process). Yields a flag
    list, ``[True]`` once SIGTERM came. The previous handler is restored on exit."""
    came = [False]
    if threading.current_thread() is not threading.main_thread():
        yield came
        return

    def handler(signum: int, frame: FrameType | None) -> None:
        if came[0]:
            return
        came[0] = True
        raise Terminated()

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield came
    finally:
        signal.signal(signal.SIGTERM, old)


#: The command modules, in help order; each exposes ``COMMANDS`` (parser set-up functions).
COMMAND_MODULES = (info, scenario, manifolds, plan, sim, campaign, audit, demo)

#: Parser set-up functions, one per top-level command, in help order.
COMMANDS: list[Callable[[argparse._SubParsersAction], None]] = [
    setup for module in COMMAND_MODULES for setup in module.COMMANDS
]


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog=PROG, description="MuJoCo testbed for failure-tolerant path planning of "
                                           "redundant arms.")
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True, parser_class=Parser)
    for setup in COMMANDS:
        setup(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI with ``argv`` (default: ``sys.argv[1:]``); return the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    with sigterm_as_interrupt() as terminated:
        try:
            return _main(argv, terminated)
        except Terminated:
            pass
    print(f"{PROG}: terminated", file=sys.stderr)
    return EXIT_TERMINATED


def _main(argv: list[str], terminated: list[bool]) -> int:
    try:
        try:
            if argv[:2] == ["campaign", "verify"]:  # its own parser: `campaign` takes scenario files
                args = campaign.build_verify_parser().parse_args(argv[2:])
            else:
                args = build_parser().parse_args(argv)
        except SystemExit as exc:  # -h / --version
            return int(exc.code or 0) if not isinstance(exc.code, str) else EXIT_ERROR
        return int(args.func(args))
    except Terminated:
        raise
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPT
    except (FTError, UsageError, OSError, ValueError) as exc:
        if terminated[0]:  # raised by the cleanup after SIGTERM (e.g. workers killed with the group)
            raise Terminated() from None
        print_error(exc)
        return EXIT_ERROR


__all__ = ["build_parser", "COMMAND_MODULES", "COMMANDS", "error_message", "EXIT_ERROR", "EXIT_FAILED",
           "EXIT_INTERRUPT", "EXIT_OK", "EXIT_TERMINATED", "main", "sigterm_as_interrupt", "Terminated"]


if __name__ == "__main__":
    raise SystemExit(main())
