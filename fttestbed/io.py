"""File output helpers: atomic writes and all-or-nothing command outputs.

:func:`atomic_write` writes one file through a temporary file in the same directory, fsynced
and ``os.replace``-d over the target, so a crash or Ctrl-C never leaves a half-written file
(the old file, if any, stays). :func:`staged_outputs` extends this to every output of one
command: each destination gets a staged path in a temporary directory next to it, and only
when the whole block succeeds are the staged files moved into place; on any exception
nothing is moved and the temporary directories (and any parent directories the block
created) are removed. :func:`check_written` checks that a written file holds all its bytes;
:func:`read_capped` is the one reader of input files (regular files only, a size cap).

Why: a failed ``fttestbed`` command must leave no new output file (README "Exit codes"),
and plans, campaign pictures and renders are written by code that may fail late. Errors are
plain ``OSError`` naming the file the caller asked for, never the temporary one.
"""

from __future__ import annotations

import contextlib
import errno
import os
import secrets
import shutil
import stat
import tempfile
from pathlib import Path
from collections.abc import Callable, Iterator


def atomic_write(path: str | os.PathLike, data: bytes | str) -> Path:
    """Write ``data`` to ``path`` atomically; return the path.

    The data goes to a temporary file in the same directory (``.NAME.<random>.tmp``), is
    flushed and fsynced, then ``os.replace``-d over ``path``. On any error (including
    KeyboardInterrupt) the temporary file is removed and ``path`` is untouched. ``str`` data
    is encoded as UTF-8. The new file gets the usual permissions (0o666 minus the umask).
    Raises OSError if the directory does not exist or is not writable.
    """
    path = Path(path)
    check_file_name(path)
    check_destination(path)
    if isinstance(data, str):
        data = data.encode("utf-8")
    elif not isinstance(data, (bytes, bytearray, memoryview)):
        raise TypeError(f"atomic_write: data must be bytes or str, got {type(data).__name__}")
    directory = path.parent
    tmp = directory / f".{path.name}.{secrets.token_hex(6)}.tmp"
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    except OSError as exc:  # name the file the caller asked for, not the temporary one
        raise OSError(exc.errno, exc.strerror, str(path)) from None
    try:
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(data)
                f.flush()
                os.fsync(f.fileno())
                check_written(f.fileno(), len(data), path)
        except OSError as exc:  # ENOSPC, EFBIG, EIO: name the file the caller asked for
            raise OSError(exc.errno, exc.strerror, str(path)) from None
        try:
            os.replace(tmp, path)
        except OSError as exc:
            raise OSError(exc.errno, exc.strerror, str(path)) from None
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return path


#: A short write: the file on disk is smaller than the data (a full disk that did not raise).
MSG_SHORT_WRITE = "incomplete write: {size} of {want} bytes on disk (disk full?)"


def check_written(fd: int, want: int, path: str | os.PathLike) -> None:
    """Raise OSError(ENOSPC) naming ``path`` unless the open file ``fd`` holds ``want`` bytes."""
    size = os.fstat(fd).st_size
    if size != want:
        raise OSError(errno.ENOSPC, MSG_SHORT_WRITE.format(size=size, want=want), str(path))


#: An output path that exists and is not a regular file.
MSG_NOT_REGULAR_OUT = "exists and is not a regular file (a device, pipe or directory is never replaced)"


def check_file_name(path: str | os.PathLike) -> None:
    """ValueError if ``path`` names no file (``""``, ``.``, ``..``, a trailing slash's parent)."""
    if not str(path) or Path(path).name in ("", ".", ".."):
        raise ValueError(MSG_NOT_A_NAME.format(path=str(path)))


def check_destination(path: str | os.PathLike) -> None:
    """OSError naming ``path`` if it exists and is not a regular file (after symlinks).

    Why: an output is written beside its destination and renamed over it, so ``-o /dev/full``
    or ``-o /dev/null`` would replace the device node itself (as root) and report success."""
    if os.path.lexists(path):
        try:
            st = os.stat(path)
        except OSError:  # a dangling symlink: replaced by the new file like a missing one
            return
        if not stat.S_ISREG(st.st_mode):
            raise OSError(errno.EINVAL, MSG_NOT_REGULAR_OUT, str(path))


#: Default size cap of an input file read with :func:`read_capped` [bytes] (256 MiB).
READ_CAP_BYTES = 256 * 2**20
#: An input that is not a regular file (a device, a FIFO, a directory).
MSG_NOT_REGULAR = "not a regular file (a device, pipe or directory cannot be read as an input)"
#: An input larger than the cap.
MSG_TOO_BIG = "file too large ({size} bytes; at most {cap} bytes)"


def read_capped(path: str | os.PathLike, cap: int = READ_CAP_BYTES) -> bytes:
    """The bytes of the regular file ``path``, at most ``cap`` bytes.

    Why: ``/dev/zero`` or a FIFO given as a scenario or plan would be read forever (then
    MemoryError). Raises OSError naming ``path``: missing or unreadable, not a regular file
    (checked on the open descriptor, so a symlink to a device is refused too), or larger
    than ``cap``.
    """
    where = str(path)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror, where) from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise OSError(errno.EINVAL, MSG_NOT_REGULAR, where)
        if st.st_size > cap:
            raise OSError(errno.EFBIG, MSG_TOO_BIG.format(size=st.st_size, cap=cap), where)
        chunks, total = [], 0
        while True:
            chunk = os.read(fd, min(1 << 20, cap + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
            if total > cap:  # grew while reading
                raise OSError(errno.EFBIG, MSG_TOO_BIG.format(size=total, cap=cap), where)
        return b"".join(chunks)
    finally:
        os.close(fd)


#: Longest name :func:`safe_name` returns [characters].
SAFE_NAME_MAX = 100


def safe_name(name: str, default: str = "scenario") -> str:
    """``name`` made safe as one file-name component: every character but letters, digits,
    ``.``, ``_`` and ``-`` becomes ``_``, leading dots are dropped, at most
    :data:`SAFE_NAME_MAX` characters, ``default`` if nothing is left.

    Why: a scenario ``name = "../../x"`` must not steer ``demo --out DIR`` outside DIR."""
    cleaned = "".join(c if (c.isascii() and c.isalnum()) or c in "._-" else "_" for c in str(name))
    cleaned = cleaned.lstrip(".")[:SAFE_NAME_MAX]
    return cleaned or default


#: An output path with no file name (``-o ""``, ``-o .``).
MSG_NOT_A_NAME = "output {path!r} is not a file name"
#: ``staged_outputs`` was given the same destination twice.
MSG_STAGE_TWICE = "output {path!r} is given twice"


@contextlib.contextmanager
def staged_outputs() -> Iterator[Callable[[str | os.PathLike], Path]]:
    """All-or-nothing outputs of one command.

    ``with staged_outputs() as stage: tmp = stage(dest)`` returns a path in a temporary
    directory next to ``dest`` (``.fttestbed-stage.<random>``, created at once: an unwritable
    directory raises OSError naming ``dest`` before any work; missing parent directories are
    created, and removed again if the command fails); write the output to
    ``tmp``. When the block ends without an exception every staged file that exists is moved
    onto its destination (``os.replace``, same filesystem); on any exception (including
    KeyboardInterrupt) nothing is moved and the temporary directories are removed, so a failed
    command leaves no new output file. Writers that derive extra files from the staged name
    (``x.mp4`` -> ``x_snapshots.png``) may write them into the same temporary directory: every
    file there is moved next to ``dest`` too.
    """
    stages: dict[Path, Path] = {}  # destination directory -> its temporary directory
    wanted: dict[Path, Path] = {}  # destination -> staged path
    made: list[Path] = []  # parent directories this block created (removed again on failure)
    named: dict[str, str] = {}  # staged path -> destination as given (for error messages)

    def stage(dest: str | os.PathLike) -> Path:
        dest = Path(dest)
        check_file_name(dest)
        check_destination(dest)
        key = Path(os.path.realpath(dest))  # realpath: a symlink loop is an error later, not a RuntimeError
        if key in wanted:
            raise ValueError(MSG_STAGE_TWICE.format(path=str(dest)))
        directory = dest.parent
        tmp_dir = stages.get(Path(os.path.realpath(directory)))
        if tmp_dir is None:
            missing = [p for p in (directory, *directory.parents) if not p.exists()]
            try:
                for p in reversed(missing):
                    p.mkdir()
                    made.append(p)
                tmp_dir = Path(tempfile.mkdtemp(prefix=".fttestbed-stage.", dir=directory))
            except OSError as exc:
                raise OSError(exc.errno, exc.strerror, str(dest)) from None
            stages[Path(os.path.realpath(directory))] = tmp_dir
        wanted[key] = tmp_dir / dest.name
        named[str(tmp_dir / dest.name)] = str(dest)
        return tmp_dir / dest.name

    ok = False
    try:
        try:
            yield stage
        except OSError as exc:  # a write into the stage failed: name the destination, not the stage
            dest = named.get(str(exc.filename))
            if dest is None or exc.errno is None:
                raise
            raise OSError(exc.errno, exc.strerror, dest) from None
        mode = 0o666 & ~_umask()  # mkstemp-style writers create 0o600 files: give the usual mode
        for tmp_dir in stages.values():
            for f in tmp_dir.iterdir():
                if f.is_file():
                    f.chmod(mode)
        for directory, tmp_dir in stages.items():  # derived files too: nothing moves unless all can
            for f in tmp_dir.iterdir():
                check_destination(directory / f.name)
        for directory, tmp_dir in stages.items():
            for f in sorted(tmp_dir.iterdir()):
                os.replace(f, directory / f.name)
        ok = True
    finally:
        for tmp_dir in stages.values():
            shutil.rmtree(tmp_dir, ignore_errors=True)
        if not ok:
            for p in reversed(made):
                try:
                    p.rmdir()  # only if still empty
                except OSError:
                    pass


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


__all__ = ["atomic_write", "check_destination", "check_file_name", "check_written", "read_capped", "safe_name",
           "staged_outputs", "MSG_NOT_A_NAME", "MSG_NOT_REGULAR", "MSG_NOT_REGULAR_OUT", "MSG_SHORT_WRITE",
           "MSG_STAGE_TWICE", "MSG_TOO_BIG", "READ_CAP_BYTES", "SAFE_NAME_MAX"]
