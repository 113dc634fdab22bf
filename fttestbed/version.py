"""The package version: the ground floor every module may import (no other fttestbed import)."""

from __future__ import annotations

__version__ = "0.2.0"

__all__ = ["__version__"]
