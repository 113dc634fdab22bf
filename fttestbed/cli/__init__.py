"""The ``fttestbed`` command line: one module per command group."""

from __future__ import annotations

from .main import EXIT_ERROR, EXIT_INTERRUPT, EXIT_OK, build_parser, error_message, main

__all__ = ["main", "build_parser", "error_message", "EXIT_OK", "EXIT_ERROR", "EXIT_INTERRUPT"]
