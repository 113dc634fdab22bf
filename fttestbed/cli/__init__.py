"""The ``fttestbed`` command line (also ``python -m fttestbed``): ``main(argv) -> exit code``.

One module per command group, each exposing ``COMMANDS`` (its parser set-up functions);
:mod:`.main` gathers them in help order (``main.COMMAND_MODULES``) and turns every
``FTError``, ``OSError`` or ``ValueError`` into one line ``fttestbed: error: ...`` with exit 2.

* :mod:`.info` (``info``), :mod:`.scenario` (``scenario random|check``),
* :mod:`.manifolds` (``manifolds``, ``measure``), :mod:`.plan` (``plan``, ``plot``),
* :mod:`.sim` (``simulate``, ``render``), :mod:`.campaign` (``campaign``),
* :mod:`.audit` (``audit``), :mod:`.demo` (``demo``);
* :mod:`.common`: what they share (parser, argument types, exit codes, error format).

Why a package: each command's arguments and output live next to each other, and a new
command is one module plus a line in ``main.COMMAND_MODULES``.
"""

from __future__ import annotations

from .common import EXIT_ERROR, EXIT_FAILED, EXIT_INTERRUPT, EXIT_OK, error_message
from .main import build_parser, main

__all__ = ["main", "build_parser", "error_message", "EXIT_OK", "EXIT_FAILED", "EXIT_ERROR", "EXIT_INTERRUPT"]
