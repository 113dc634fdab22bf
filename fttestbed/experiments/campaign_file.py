"""The campaign file: a JSON-lines file whose first line is a header record.

Line 1 is the header (:func:`make_header`): format version, fttestbed version, seed, joint
pool, mode, trials per scenario and, per scenario, its name, path, scenario digest and plan
digest. Every further line is one trial record. A campaign is resumed only onto a file whose
header equals the new run's (:func:`check_header` names the first field that differs).

Lines are appended by :class:`LineWriter`: one ``write`` of one complete line, flushed at
once, so a killed run leaves at most a torn *last* line; :func:`scan` detects it (no final
newline, or not valid JSON), and :meth:`LineWriter.open` truncates it before appending.
No line holds wall-clock times unless asked for, so equal runs give equal bytes.
"""

from __future__ import annotations

import fcntl
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from collections.abc import Callable, Iterator

from ..digest import sha256_of
from ..errors import InputError
from ..planning.plan_record import content_digest

#: The header's ``format`` value; a file whose first line lacks it is not a campaign file.
CAMPAIGN_FORMAT = "fttestbed.campaign/1"

#: Read by resume and by the campaign picture, so the text names neither.
MSG_NOT_CAMPAIGN = "campaign: {path!r} is not a campaign file ({why})"
MSG_HEADER_MISMATCH = (
    "resume: {path!r} was written by a different campaign: header field {field!r} is {old!r} "
    "in the file but {new!r} in this run; use a new output file"
)
MSG_BAD_LINE = "campaign: {path!r} line {line}: {why}; the file was edited or corrupted"
MSG_TORN = "{path}: torn last line ({nbytes} bytes, {why}) removed; that trial runs again"
MSG_EXISTS = "output: {path!r} exists; pass --resume to continue it or choose another file"
MSG_LOCKED = "output: {path!r} is being written by another campaign process"

#: Seconds between fsyncs of the campaign file (each line is flushed at once regardless).
FSYNC_INTERVAL_S = 1.0


#: ``sha256:<hex>`` of canonical JSON (:func:`fttestbed.digest.sha256_of`).
digest = sha256_of


def plan_digest(plan_dict: dict) -> str:
    """Digest of a plan's JSON content (``content_digest`` without timing keys; plan.json holds no wall-clock time)."""
    return content_digest({k: v for k, v in plan_dict.items() if "timing" not in k})


def make_header(version: str, seed: int, joints: str, mode: str, trials: int, scenarios: list[dict]) -> dict:
    """The header record. ``scenarios``: ``[{name, path, scenario_digest, plan_digest}, ...]``."""
    return {
        "format": CAMPAIGN_FORMAT,
        "fttestbed_version": version,
        "seed": int(seed),
        "joints": joints,
        "mode": mode,
        "trials": int(trials),
        "scenarios": [
            {k: s[k] for k in ("name", "path", "scenario_digest", "plan_digest")} for s in scenarios
        ],
    }


#: Header fields compared on resume, in this order (the per-scenario path is informative only).
_COMPARED = ("format", "fttestbed_version", "seed", "joints", "mode", "trials")
_COMPARED_SCENARIO = ("name", "scenario_digest", "plan_digest")


def check_header(path: str | Path, old: dict, new: dict, digests: bool = True) -> None:
    """Raise InputError naming the first header field where ``old`` (file) and ``new`` differ.

    With ``digests=False`` the plan digests are not compared (they need the plans).
    """
    for key in _COMPARED:
        if old.get(key) != new.get(key):
            raise InputError(MSG_HEADER_MISMATCH.format(path=str(path), field=key, old=old.get(key), new=new.get(key)))
    olds, news = old.get("scenarios") or [], new.get("scenarios") or []
    if len(olds) != len(news):
        raise InputError(MSG_HEADER_MISMATCH.format(
            path=str(path), field="scenarios", old=[s.get("name") for s in olds], new=[s.get("name") for s in news]))
    for i, (a, b) in enumerate(zip(olds, news)):
        for key in _COMPARED_SCENARIO:
            if key == "plan_digest" and not digests:
                continue
            if a.get(key) != b.get(key):
                raise InputError(MSG_HEADER_MISMATCH.format(
                    path=str(path), field=f"scenarios[{i}].{key}", old=a.get(key), new=b.get(key)))


@dataclass(frozen=True)
class Scan:
    """What a campaign file holds."""

    header: dict
    lines: int
    """Complete trial records (header excluded)."""
    good_bytes: int
    """Length of the valid prefix (header and complete records) [bytes]."""
    torn_bytes: int
    """Bytes after the valid prefix: a torn last line (0 if none)."""
    torn_why: str
    """Why the last line is torn ("no final newline" / "not valid JSON"), or ""."""


def _parse(raw: bytes) -> Any:
    try:
        return json.loads(raw)
    except (UnicodeDecodeError, json.JSONDecodeError):
        return None


def scan(path: str | Path, on_record: Callable[[dict], None] | None = None) -> Scan:
    """Validate a campaign file and call ``on_record`` on each complete trial record.

    Raises InputError if the file is not a campaign file (empty, first line not a header)
    or if a line other than the last one is broken. A torn last line is reported in the
    result, not raised.
    """
    path = Path(path)
    header: dict | None = None
    pos = lines = 0
    with open(path, "rb") as fh:
        first = fh.readline()
        if not first:
            raise InputError(MSG_NOT_CAMPAIGN.format(path=str(path), why="empty file"))
        h = _parse(first)
        if not isinstance(h, dict) or h.get("format") != CAMPAIGN_FORMAT:
            why = "first line is not JSON" if h is None else f"first line has no \"format\": \"{CAMPAIGN_FORMAT}\""
            if first.endswith(b"\n") or h is not None:
                raise InputError(MSG_NOT_CAMPAIGN.format(path=str(path), why=why))
            raise InputError(MSG_NOT_CAMPAIGN.format(path=str(path), why="no complete header line"))
        if not first.endswith(b"\n"):
            raise InputError(MSG_NOT_CAMPAIGN.format(path=str(path), why="no complete header line"))
        header = h
        pos = len(first)
        lineno = 1
        torn, why = 0, ""
        for raw in fh:
            lineno += 1
            complete = raw.endswith(b"\n")
            rec = _parse(raw) if complete else None
            if not (isinstance(rec, dict) and "scenario" in rec and "trial" in rec):
                if fh.read(1):  # more lines follow: not a torn last line but a broken file
                    raise InputError(MSG_BAD_LINE.format(path=str(path), line=lineno, why="not a trial record"))
                torn, why = len(raw), ("no final newline" if not complete else "not a valid JSON record")
                break
            if on_record is not None:
                on_record(rec)
            pos += len(raw)
            lines += 1
    return Scan(header=header, lines=lines, good_bytes=pos, torn_bytes=torn, torn_why=why)


def iter_records(path: str | Path) -> Iterator[dict]:
    """The complete trial records of a campaign file, streamed (header and torn line skipped)."""
    with open(path, "rb") as fh:
        fh.readline()
        for raw in fh:
            if not raw.endswith(b"\n"):
                return
            rec = _parse(raw)
            if isinstance(rec, dict):
                yield rec


class LineWriter:
    """Appends complete lines to a campaign file: one ``write`` per line, then flushed.

    Holds an exclusive ``flock`` on the file while open, so two campaign processes never
    append to the same file. fsyncs at most every :data:`FSYNC_INTERVAL_S` and on close.
    """

    def __init__(self, fd: int, path: Path) -> None:
        self._fd = fd
        self.path = path
        self._synced = time.monotonic()

    @classmethod
    def create(cls, path: str | Path, header: dict) -> LineWriter:
        """Create ``path`` (must not exist) holding only ``header``."""
        path = Path(path)
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_APPEND, 0o666)
        except FileExistsError:
            raise InputError(MSG_EXISTS.format(path=str(path))) from None
        w = cls(fd, path)
        try:
            w._lock()
            w.write(header)
        except BaseException:
            w.close()
            os.unlink(path)
            raise
        return w

    @classmethod
    def open(cls, path: str | Path, good_bytes: int) -> LineWriter:
        """Open an existing campaign file for appending after truncating it to ``good_bytes``."""
        path = Path(path)
        fd = os.open(path, os.O_WRONLY | os.O_APPEND)
        w = cls(fd, path)
        try:
            w._lock()
            if os.fstat(fd).st_size != good_bytes:
                os.ftruncate(fd, good_bytes)
                os.fsync(fd)
        except BaseException:
            w.close()
            raise
        return w

    def _lock(self) -> None:
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise InputError(MSG_LOCKED.format(path=str(self.path))) from None

    def write(self, record: dict) -> None:
        """Append ``record`` as one JSON line (one write of the complete line, flushed)."""
        data = (json.dumps(record) + "\n").encode("utf-8")
        view = memoryview(data)
        while view:  # a regular file takes the whole line in one write; loop only on a short write
            n = os.write(self._fd, view)
            view = view[n:]
        now = time.monotonic()
        if now - self._synced >= FSYNC_INTERVAL_S:
            os.fsync(self._fd)
            self._synced = now

    def close(self) -> None:
        if self._fd < 0:
            return
        try:
            os.fsync(self._fd)
        except OSError:
            pass
        os.close(self._fd)  # releases the flock
        self._fd = -1

    def __enter__(self) -> LineWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


__all__ = [
    "CAMPAIGN_FORMAT",
    "MSG_NOT_CAMPAIGN",
    "MSG_HEADER_MISMATCH",
    "MSG_BAD_LINE",
    "MSG_TORN",
    "MSG_EXISTS",
    "MSG_LOCKED",
    "FSYNC_INTERVAL_S",
    "digest",
    "plan_digest",
    "make_header",
    "check_header",
    "Scan",
    "scan",
    "iter_records",
    "LineWriter",
]
