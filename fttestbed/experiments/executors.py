"""Executors: where chunks of campaign trials run (in process, or a local process pool).

The campaign loop (:mod:`.campaign`) needs only the :class:`Executor` protocol: ``submit``
a chunk, wait for ``next_done``, take its ``result`` (records; failed records if the task
raised), ask whether a future ``finished`` (on Ctrl-C), and ``close``. ``slots`` says how
many chunks run at once (the loop keeps ``WINDOW_PER_SLOT`` chunks per slot in flight).

* :class:`InlineExecutor` runs each chunk in the calling process when its result is asked.
* :class:`PoolExecutor` runs chunks on ``workers`` processes from a ``forkserver``; each
  worker receives the :class:`~.trials.Payload` once (the pool's initializer) and dies with
  the campaign process (:func:`die_with`: even after its kill -9, so no worker lives on
  holding memory or the caller's stdout).
* :class:`~.dask_backend.DaskExecutor` (its own module: dask is optional) runs them on a
  Dask cluster.

Any object with these methods can drive a campaign (``run_campaign(..., executor=...)``).
"""

from __future__ import annotations

import concurrent.futures as cf
import ctypes
import multiprocessing as mp
import os
import queue
import select
import signal
import sys
import threading
import time
from collections import deque
from typing import Any, Protocol, runtime_checkable
from collections.abc import Sequence

from .trials import Payload, Trial, run_chunk

#: Modules the local pool's forkserver imports once, before forking the workers.
POOL_PRELOAD = ("fttestbed.experiments.executors", "fttestbed.sim", "fttestbed.planning.planner")

_POOL_PAYLOAD: list[Payload] = []


#: ``prctl`` option: the signal a process gets when its parent dies (linux/prctl.h).
PR_SET_PDEATHSIG = 1
#: Seconds between checks of the parent where no pidfd is available.
WATCH_INTERVAL_S = 0.25


def die_with(parent_pid: int) -> None:
    """Make this process exit as soon as ``parent_pid`` (the campaign process) is gone.

    Two independent means: on Linux ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` (fires when the
    direct parent, the forkserver, exits, which it does when the campaign process dies), and
    a daemon thread that waits on a pidfd of ``parent_pid`` (or polls it) and then calls
    ``os._exit``. The worker's stdout goes to /dev/null, so a dying worker never holds the
    caller's pipe open.
    """
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):
            pass
    try:
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 1)
        os.close(null)
    except OSError:
        pass
    threading.Thread(target=_watch, args=(int(parent_pid),), name="fttestbed-parent-watch", daemon=True).start()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _watch(pid: int) -> None:
    fd = -1
    try:
        fd = os.pidfd_open(pid)  # Linux >= 5.3: readable when the process exits
    except (AttributeError, OSError):
        pass
    if fd >= 0 and _alive(pid):
        select.select([fd], [], [])
    else:
        while _alive(pid):
            time.sleep(WATCH_INTERVAL_S)
    os._exit(1)


def _init_pool(payload: Payload, parent_pid: int | None = None) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    if parent_pid is not None:
        die_with(parent_pid)
    _POOL_PAYLOAD[:] = [payload]


def _pool_chunk(trials: Sequence[Trial]) -> list[dict]:
    return run_chunk(_POOL_PAYLOAD[0], trials)


@runtime_checkable
class Executor(Protocol):
    """Runs chunks of trials; the campaign loop needs only these methods."""

    slots: int = 1
    """Chunks that run at the same time."""

    def submit(self, chunk: list[Trial]) -> Any:
        raise NotImplementedError

    def next_done(self) -> Any:
        """Block until a submitted future is done; return it."""
        raise NotImplementedError

    def result(self, fut: Any, chunk: list[Trial]) -> list[dict]:
        """The records of a done future (failed records if its task raised)."""
        raise NotImplementedError

    def finished(self, fut: Any) -> bool:
        """``fut`` is done and has records."""
        return bool(fut.done())

    def close(self, cancel: bool = False) -> None:
        """Release the workers (``cancel``: drop chunks not started); nothing by default."""
        return None


class InlineExecutor(Executor):
    """Runs each chunk in the calling process when its result is asked for."""

    def __init__(self, payload: Payload) -> None:
        self.payload = payload
        self._todo: deque = deque()

    def submit(self, chunk: list[Trial]) -> Any:
        fut: cf.Future = cf.Future()
        self._todo.append((fut, chunk))
        return fut

    def next_done(self) -> Any:
        fut, chunk = self._todo.popleft()
        fut.set_result(run_chunk(self.payload, chunk))
        return fut

    def result(self, fut: Any, chunk: list[Trial]) -> list[dict]:
        return fut.result()


class PoolExecutor(Executor):
    """A local pool of ``workers`` processes, each given the payload once.

    Workers come from a ``forkserver`` (a clean process with fttestbed preloaded): forking
    the caller itself could deadlock a child on a lock held by one of MuJoCo's threads.
    """

    def __init__(self, payload: Payload, workers: int) -> None:
        self.slots = int(workers)
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(list(POOL_PRELOAD))
        self._pool = cf.ProcessPoolExecutor(
            max_workers=int(workers), mp_context=ctx, initializer=_init_pool, initargs=(payload, os.getpid())
        )
        self._done: queue.SimpleQueue = queue.SimpleQueue()

    def submit(self, chunk: list[Trial]) -> Any:
        fut = self._pool.submit(_pool_chunk, chunk)
        fut.add_done_callback(self._done.put)
        return fut

    def next_done(self) -> Any:
        return self._done.get()

    def result(self, fut: Any, chunk: list[Trial]) -> list[dict]:
        return fut.result()  # BrokenProcessPool propagates: the loop stops and reports it

    def finished(self, fut: Any) -> bool:
        return fut.done() and not fut.cancelled() and fut.exception() is None

    def close(self, cancel: bool = False) -> None:
        self._pool.shutdown(wait=not cancel, cancel_futures=cancel)



__all__ = ["Executor", "InlineExecutor", "PoolExecutor", "POOL_PRELOAD", "die_with", "PR_SET_PDEATHSIG",
           "WATCH_INTERVAL_S"]
