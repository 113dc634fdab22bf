"""A checkout of a git revision for the side-by-side benches (bench/plan.py, bench/arms.py)."""

from __future__ import annotations

import subprocess
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def tree_of(rev: str) -> Path:
    """A checkout of ``rev`` (a git worktree under the temp dir, made once)."""
    sha = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", rev], check=True,
                         capture_output=True, text=True).stdout.strip()
    path = Path(tempfile.gettempdir()) / f"fttestbed_rev_{sha}"
    if not (path / "fttestbed" / "__init__.py").exists():
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(path), sha], check=True,
                       capture_output=True)
    return path
