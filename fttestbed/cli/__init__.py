"""The ``fttestbed`` command line: one module per command group (see ``main.COMMAND_MODULES``)."""

from __future__ import annotations

from .common import EXIT_ERROR, EXIT_FAILED, EXIT_INTERRUPT, EXIT_OK, error_message
from .main import build_parser, main

__all__ = ["main", "build_parser", "error_message", "EXIT_OK", "EXIT_FAILED", "EXIT_ERROR", "EXIT_INTERRUPT"]
