"""Digests: the one ``"sha256:<hex>"`` format of plans, campaign headers and audits.

Ground floor: imports nothing of fttestbed but :mod:`.errors`. A digest says "made from these
inputs"; it proves nothing about content (verdicts re-check the content itself).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError

PREFIX = "sha256:"


def canonical_json(obj: Any) -> bytes:
    """Canonical bytes of JSON data: sorted keys, no spaces, floats as repr (NaN/inf as Python's
    json writes them, so a corrupted plan still hashes -- and then fails its checks)."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=True).encode()


def sha256_bytes(data: bytes) -> str:
    """``"sha256:<hex>"`` of raw bytes."""
    return PREFIX + hashlib.sha256(data).hexdigest()


def sha256_of(obj: Any) -> str:
    """``"sha256:<hex>"`` of :func:`canonical_json` of ``obj``."""
    return sha256_bytes(canonical_json(obj))


def array_sha256(a: np.ndarray) -> str:
    """``"sha256:<hex>"`` of an array's shape (``"T,dof;"`` for a ``(T, dof)`` path) then its
    float64 little-endian C-order bytes."""
    q = np.ascontiguousarray(a, dtype="<f8")
    return sha256_bytes(",".join(str(n) for n in q.shape).encode() + b";" + q.tobytes())


def file_sha256(path: str | Path) -> str:
    """``"sha256:<hex>"`` of a file's bytes (InputError naming the file if unreadable)."""
    try:
        return sha256_bytes(Path(path).read_bytes())
    except OSError as exc:
        raise InputError(f"model: cannot read {str(path)!r}: {exc.strerror}") from None


__all__ = ["PREFIX", "array_sha256", "canonical_json", "file_sha256", "sha256_bytes", "sha256_of"]
