"""The campaign file: a JSON-lines file whose first line is a header record.

Line 1 is the header (:func:`make_header`): format, fttestbed version, seed, joint pool,
mode, trials per scenario, timing and, per scenario, its name, path, scenario and plan
digests and what the failure draw needs (draw joints, tolerant joints, nominal duration).
Every further line is one trial record. Every line carries ``"sha256"``, the digest of its
canonical JSON without that field (:func:`seal`), so an edited line is refused by its line
number; files of the old format without checksums are refused (re-run the campaign). A
campaign is resumed only onto a file whose header equals the new run's (:func:`check_header`).

Lines are appended by :class:`LineWriter`: one ``write`` of one complete line, flushed at
once, so a killed run leaves at most a torn *last* line; :func:`scan` detects it (no final
newline, or not valid JSON), and :meth:`LineWriter.open` truncates it before appending.
Reads take regular files only, lines up to :data:`MAX_LINE_BYTES`, files up to
:data:`MAX_FILE_BYTES`. No line holds wall-clock times unless asked for.
"""

from __future__ import annotations

import fcntl
import json
import os
import stat
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from collections.abc import Callable, Iterator

from ..digest import canonical_json, sha256_bytes, sha256_of
from ..errors import InputError
from ..planning.plan_record import content_digest

#: The header's ``format`` value; a file whose first line lacks it is not a campaign file.
CAMPAIGN_FORMAT = "fttestbed.campaign/2"
#: Older formats (no line checksums): refused, their records cannot be checked.
OLD_FORMATS = ("fttestbed.campaign/1",)
#: The per-line checksum field: ``"sha256:<hex>"`` of the line's canonical JSON without it.
CHECKSUM_FIELD = "sha256"
#: Longest line read [bytes] (a trial record is ~1 KB; a header ~300 B per scenario).
MAX_LINE_BYTES = 1 << 20
#: Largest campaign file read [bytes] (1 TiB, ~10^9 trial lines).
MAX_FILE_BYTES = 1 << 40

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
MSG_OLD_FORMAT = (
    "campaign: {path!r} is a {fmt} file without line checksums, so its records cannot be checked; "
    "run the campaign again into a new file (the same command with another -o)"
)
MSG_NOT_REGULAR = "campaign: {path!r} is not a regular file"
MSG_DANGLING = ("output: {path!r} is a symbolic link to {target!r}, which does not exist; "
                "remove it or choose another file")
MSG_TOO_BIG = "campaign: {path!r} is larger than {cap} bytes (the cap of a campaign file)"
MSG_CHECKSUM = "its sha256 does not match its content"

#: Seconds between fsyncs of the campaign file (each line is flushed at once regardless).
FSYNC_INTERVAL_S = 1.0


#: ``sha256:<hex>`` of canonical JSON (:func:`fttestbed.digest.sha256_of`).
digest = sha256_of


def plan_digest(plan_dict: dict) -> str:
    """Digest of a plan's JSON content (``content_digest`` without timing keys; plan.json holds no wall-clock time)."""
    return content_digest({k: v for k, v in plan_dict.items() if "timing" not in k})


#: Per-scenario header fields: what the scenario is, and what its failure draw needs.
SCENARIO_FIELDS = ("name", "path", "scenario_digest", "plan_digest", "draw_joints", "tolerant_joints",
                   "nominal_duration_s")


def make_header(version: str, seed: int, joints: str, mode: str, trials: int, scenarios: list[dict],
                timing: bool = False) -> dict:
    """The header record. ``scenarios``: dicts with :data:`SCENARIO_FIELDS` (``draw_joints``:
    the 1-based joints the failure is drawn from; ``nominal_duration_s`` [s]: the time range)."""
    return {
        "format": CAMPAIGN_FORMAT,
        "fttestbed_version": version,
        "seed": int(seed),
        "joints": joints,
        "mode": mode,
        "trials": int(trials),
        "timing": bool(timing),
        "scenarios": [{k: s.get(k) for k in SCENARIO_FIELDS} for s in scenarios],
    }


def seal(record: dict) -> dict:
    """``record`` with its checksum field last: the digest of its canonical JSON without that field."""
    body = {k: v for k, v in record.items() if k != CHECKSUM_FIELD}
    body[CHECKSUM_FIELD] = sha256_of(body)
    return body


def sealed_line(record: dict) -> bytes:
    """The bytes of ``record``'s line in a campaign file (sealed, newline-terminated)."""
    return (json.dumps(seal(record)) + "\n").encode("utf-8")


def is_sealed(record: dict) -> bool:
    """``record`` carries a checksum that matches its content."""
    want = record.get(CHECKSUM_FIELD)
    body = {k: v for k, v in record.items() if k != CHECKSUM_FIELD}
    return isinstance(want, str) and want == sha256_bytes(canonical_json(body))


#: Header fields compared on resume, in this order (the per-scenario path is informative only).
_COMPARED = ("format", "fttestbed_version", "seed", "joints", "mode", "trials", "timing")
_COMPARED_SCENARIO = ("name", "scenario_digest", "plan_digest", "draw_joints", "tolerant_joints", "nominal_duration_s")
#: Per-scenario fields that need the plans (not compared with ``digests=False``).
_NEED_PLANS = ("plan_digest", "draw_joints", "tolerant_joints", "nominal_duration_s")


def check_header(path: str | Path, old: dict, new: dict, digests: bool = True) -> None:
    """Raise InputError naming the first header field where ``old`` (file) and ``new`` differ.

    With ``digests=False`` the fields that need the plans (plan digest, draw) are not compared.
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
            if key in _NEED_PLANS and not digests:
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
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError):
        return None


def open_regular(path: str | Path) -> Any:
    """``path`` opened for binary reading if it is a regular file of at most :data:`MAX_FILE_BYTES`
    (InputError otherwise: a device, a FIFO or a directory would block or never end)."""
    path = Path(path)
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise InputError(MSG_NOT_REGULAR.format(path=str(path)))
        if st.st_size > MAX_FILE_BYTES:
            raise InputError(MSG_TOO_BIG.format(path=str(path), cap=MAX_FILE_BYTES))
        os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def check_output(path: str | Path, resume: bool) -> bool:
    """Whether the campaign output ``path`` exists; InputError if it cannot be one: a dangling
    symbolic link, something other than a regular file, or an existing file without ``resume``."""
    path = Path(path)
    if os.path.islink(path) and not path.exists():
        raise InputError(MSG_DANGLING.format(path=str(path), target=os.readlink(path)))
    if not path.exists():
        return False
    if not path.is_file():
        raise InputError(MSG_NOT_REGULAR.format(path=str(path)))
    if not resume:
        raise InputError(MSG_EXISTS.format(path=str(path)))
    return True


#: ``validate`` of :func:`scan`: given the header, the check of each record (record, line number).
Validate = Callable[[dict], Callable[[dict, int], None]]


def _read_header(path: Path, fh: Any) -> tuple[dict, int]:
    first = fh.readline(MAX_LINE_BYTES + 1)
    if not first:
        raise InputError(MSG_NOT_CAMPAIGN.format(path=str(path), why="empty file"))
    h = _parse(first)
    if isinstance(h, dict) and h.get("format") in OLD_FORMATS:
        raise InputError(MSG_OLD_FORMAT.format(path=str(path), fmt=h["format"]))
    if not isinstance(h, dict) or h.get("format") != CAMPAIGN_FORMAT:
        why = "first line is not JSON" if h is None else f"first line has no \"format\": \"{CAMPAIGN_FORMAT}\""
        if first.endswith(b"\n") or h is not None:
            raise InputError(MSG_NOT_CAMPAIGN.format(path=str(path), why=why))
        raise InputError(MSG_NOT_CAMPAIGN.format(path=str(path), why="no complete header line"))
    if not first.endswith(b"\n"):
        raise InputError(MSG_NOT_CAMPAIGN.format(path=str(path), why="no complete header line"))
    if not is_sealed(h):
        raise InputError(MSG_BAD_LINE.format(path=str(path), line=1, why=f"the header: {MSG_CHECKSUM}"))
    return h, len(first)


def scan(path: str | Path, on_record: Callable[[dict], None] | None = None,
         validate: Validate | None = None) -> Scan:
    """Validate a campaign file and call ``on_record`` on each complete trial record.

    Raises InputError if the file is not a campaign file (not regular, empty, first line not
    a header, old format), if a line other than the last one is broken, or if a complete
    line's checksum does not match (naming its line number); ``validate(header)`` gives a
    further check of each record (raising InputError). A torn last line is reported in the
    result, not raised.
    """
    path = Path(path)
    with open_regular(path) as fh:
        header, pos = _read_header(path, fh)
        check = validate(header) if validate is not None else None
        lines = 0
        lineno = 1
        torn, why = 0, ""
        while True:
            raw = fh.readline(MAX_LINE_BYTES + 1)
            if not raw:
                break
            lineno += 1
            complete = raw.endswith(b"\n")
            rec = _parse(raw) if complete else None
            if not (isinstance(rec, dict) and "scenario" in rec and "trial" in rec):
                if fh.read(1):  # more lines follow: not a torn last line but a broken file
                    raise InputError(MSG_BAD_LINE.format(path=str(path), line=lineno, why="not a trial record"))
                torn, why = len(raw), ("no final newline" if not complete else "not a valid JSON record")
                break
            if not is_sealed(rec):
                raise InputError(MSG_BAD_LINE.format(path=str(path), line=lineno, why=MSG_CHECKSUM))
            if check is not None:
                check(rec, lineno)
            if on_record is not None:
                on_record(rec)
            pos += len(raw)
            lines += 1
    return Scan(header=header, lines=lines, good_bytes=pos, torn_bytes=torn, torn_why=why)


def iter_lines(path: str | Path, validate: Validate | None = None) -> Iterator[tuple[int, bytes, dict]]:
    """(line number, raw bytes, record) of every complete trial line, streamed and checked as
    :func:`scan` checks them (a torn last line is left out)."""
    path = Path(path)
    with open_regular(path) as fh:
        header, _ = _read_header(path, fh)
        check = validate(header) if validate is not None else None
        lineno = 1
        while True:
            raw = fh.readline(MAX_LINE_BYTES + 1)
            if not raw:
                return
            lineno += 1
            rec = _parse(raw) if raw.endswith(b"\n") else None
            if not (isinstance(rec, dict) and "scenario" in rec and "trial" in rec):
                if fh.read(1):
                    raise InputError(MSG_BAD_LINE.format(path=str(path), line=lineno, why="not a trial record"))
                return
            if not is_sealed(rec):
                raise InputError(MSG_BAD_LINE.format(path=str(path), line=lineno, why=MSG_CHECKSUM))
            if check is not None:
                check(rec, lineno)
            yield lineno, raw, rec


def read_header(path: str | Path) -> dict:
    """The checked header of the campaign file ``path``."""
    path = Path(path)
    with open_regular(path) as fh:
        return _read_header(path, fh)[0]


def iter_records(path: str | Path, validate: Validate | None = None) -> Iterator[dict]:
    """The complete trial records of a campaign file, streamed and checked (see :func:`iter_lines`)."""
    for _, _, rec in iter_lines(path, validate):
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
        """Append ``record`` sealed (:func:`seal`) as one JSON line (one write of the complete line, flushed)."""
        data = sealed_line(record)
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
    "MSG_OLD_FORMAT",
    "MSG_NOT_REGULAR",
    "MSG_DANGLING",
    "MSG_TOO_BIG",
    "MSG_CHECKSUM",
    "OLD_FORMATS",
    "CHECKSUM_FIELD",
    "MAX_LINE_BYTES",
    "MAX_FILE_BYTES",
    "SCENARIO_FIELDS",
    "FSYNC_INTERVAL_S",
    "seal",
    "sealed_line",
    "is_sealed",
    "open_regular",
    "check_output",
    "read_header",
    "iter_lines",
    "Validate",
    "digest",
    "plan_digest",
    "make_header",
    "check_header",
    "Scan",
    "scan",
    "iter_records",
    "LineWriter",
]
