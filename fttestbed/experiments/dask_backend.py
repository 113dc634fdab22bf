"""Campaign trials on a Dask cluster (``dask.distributed``).

What is sent where: the client plans every scenario once and scatters one
:class:`~fttestbed.experiments.trials.Payload` (the plans as JSON data and the scenario
paths) to all workers with ``broadcast=True``; every task then carries only a chunk of
:class:`~fttestbed.experiments.trials.Trial` values (scenario index, trial index, joint,
time) and returns their JSON records. Each worker thread builds the plans' MuJoCo models
once and keeps them for the whole campaign. The client alone writes the campaign file.

Backpressure: the campaign loop keeps at most ``WINDOW_PER_SLOT`` chunks per worker thread
in flight and takes results from ``distributed.as_completed``, so neither the client nor
the scheduler holds more than a window of tasks. A worker that dies has its tasks re-run
elsewhere by the scheduler; a task whose worker died ``distributed.scheduler.allowed-failures``
times (``KilledWorker``) becomes failed records carrying that error.
"""

from __future__ import annotations

import importlib.util
import logging
import secrets
import signal
import sys
import threading
from typing import Any

from ..errors import InputError, SimulationError, first_line
from .executors import Executor
from .trials import Payload, Trial, failed_record, run_chunk

MSG_CONNECT = "scheduler: cannot connect to {address!r}: {error}"
MSG_LOST = "campaign: lost the Dask scheduler ({error}); the finished trials are in the file; rerun with --resume"
#: Seconds to wait for a scheduler address to answer.
CONNECT_TIMEOUT_S = 10


def dashboard_available() -> bool:
    """The Dask dashboard needs bokeh; without it a cluster runs but serves no dashboard."""
    return importlib.util.find_spec("bokeh") is not None


def start_local_cluster(workers: int) -> tuple[Any, Any]:
    """A ``LocalCluster`` of ``workers`` single-threaded worker processes and its Client."""
    from distributed import Client, LocalCluster  # dask: optional and heavy, only for --scheduler/client=

    # the worker processes inherit an ignored SIGINT: Ctrl-C is the client's to handle
    # (it stops submitting and writes what finished), not a traceback in every worker
    main = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        cluster = LocalCluster(
            n_workers=int(workers), threads_per_worker=1, processes=True, silence_logs=logging.ERROR,
            dashboard_address=":0" if dashboard_available() else None,
        )
    finally:
        if main:
            signal.signal(signal.SIGINT, old)
    client = Client(cluster)
    board = cluster.dashboard_link if dashboard_available() else "unavailable (install bokeh to serve it)"
    print(f"fttestbed: dask LocalCluster {cluster.scheduler_address} with {workers} worker processes; "
          f"dashboard {board}", file=sys.stderr)
    return cluster, client


def connect(address: str) -> Any:
    """A Client of the scheduler at ``address``; InputError naming it if it does not answer."""
    from distributed import Client  # dask: optional and heavy

    try:
        client = Client(address, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError(MSG_CONNECT.format(address=address, error=first_line(exc))) from None
    info = client.scheduler_info()
    board = (f"{client.dashboard_link} (served if bokeh is installed on the scheduler)"
             if "dashboard" in info.get("services", {}) else "none")
    print(f"fttestbed: dask scheduler {address}: {len(info.get('workers', {}))} workers, dashboard {board}",
          file=sys.stderr)
    return client


class DaskExecutor(Executor):
    """Runs trial chunks as Dask tasks; the payload is scattered to every worker once."""

    def __init__(self, payload: Payload, client: Any = None, scheduler: str | None = None, workers: int = 2) -> None:
        from distributed import as_completed  # dask: optional and heavy

        self._own_client = client is None
        self._cluster = None
        if client is None:
            if scheduler == "local":
                self._cluster, client = start_local_cluster(workers)
            else:
                client = connect(str(scheduler))
        self.client = client
        self.paths = payload.paths
        try:
            threads = sum(client.nthreads().values())
            self.slots = max(1, int(threads))
            [self._payload] = client.scatter([payload], broadcast=True, hash=False)
        except BaseException:
            self.close()
            raise
        self._run = secrets.token_hex(6)  # task keys unique to this run on a shared cluster
        self._n = 0
        self._ac = as_completed()

    def submit(self, chunk: list[Trial]) -> Any:
        first = chunk[0]
        key = f"fttestbed-trials-{self._run}-{self._n}-s{first.scenario_index}-t{first.trial}"
        self._n += 1
        fut = self.client.submit(run_chunk, self._payload, chunk, key=key, pure=False)
        self._ac.add(fut)
        return fut

    def next_done(self) -> Any:
        return next(self._ac)

    def result(self, fut: Any, chunk: list[Trial]) -> list[dict]:
        from distributed.client import FutureCancelledError  # dask: optional and heavy

        try:
            return fut.result()
        except (FutureCancelledError, OSError) as exc:
            raise SimulationError(MSG_LOST.format(error=f"{type(exc).__name__}: {exc}")) from None
        except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker: record the trials as failed
            error = f"{type(exc).__name__}: {exc}"
            return [failed_record(t, self.paths[t.scenario_index], error) for t in chunk]

    def finished(self, fut: Any) -> bool:
        return fut.status == "finished"

    def close(self, cancel: bool = False) -> None:
        try:
            ac = getattr(self, "_ac", None)
            futs = list(ac.futures) if cancel and ac is not None else []
            if futs:
                self.client.cancel(futs)
        finally:
            self._payload = None
            if self._own_client:
                self.client.close()
            if self._cluster is not None:
                self._cluster.close()


__all__ = [
    "DaskExecutor",
    "start_local_cluster",
    "connect",
    "dashboard_available",
    "MSG_CONNECT",
    "MSG_LOST",
    "CONNECT_TIMEOUT_S",
]
