"""Where the bundled MJCF models and scenarios live, in a checkout and in an installed wheel.

In a source checkout they are the repository's top-level ``models/`` and ``scenarios/``
folders; a (non-editable) install ships the same files inside the package, as
``fttestbed/models`` and ``fttestbed/scenarios`` (pyproject.toml maps them there).
"""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


def _data_dir(name: str) -> Path:
    inside = _PACKAGE / name  # installed wheel
    return inside if inside.is_dir() else _PACKAGE.parent / name  # checkout / editable install


#: Directory of the bundled MJCF models (pa10.xml, planar3r.xml, ...).
MODELS_DIR = _data_dir("models")
#: Directory of the bundled scenario files (paper_a.toml, ...).
SCENARIOS_DIR = _data_dir("scenarios")
#: The demo's default scenario.
DEFAULT_SCENARIO = SCENARIOS_DIR / "paper_a.toml"

__all__ = ["MODELS_DIR", "SCENARIOS_DIR", "DEFAULT_SCENARIO"]
