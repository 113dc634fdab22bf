"""Failure-injection campaigns: many random locked-joint trials, one JSON line per trial.

Each scenario is planned once (on the client, i.e. the calling process); trial k of
scenario s draws its failure from ``numpy.random.default_rng([seed, s, k])``: a joint
uniformly from the pool (tolerant joints, or all joints) and a time uniformly over the
nominal motion. Trials are generated lazily (trial-major: trial 0 of every scenario, then
trial 1, ...) and run in bounded batches on an executor: in process (``workers=1``), a local
process pool (default), or a Dask cluster (``client=`` / ``scheduler=``, see
:mod:`fttestbed.experiments.dask_backend`). The plans go to each worker once.

The caller alone writes the campaign file (:mod:`fttestbed.experiments.campaign_file`): a
header line, then one complete line per trial, flushed, *in trial order* whatever the
executor, so equal inputs give byte-identical files (wall-clock timings only with
``timing=True``). ``resume=True`` checks the header, drops a torn last line and skips the
trials already in the file. A trial that raises is recorded with its ``error``; Ctrl-C
stops submitting, writes every finished trial and re-raises KeyboardInterrupt.
"""

from __future__ import annotations

import concurrent.futures as cf
import itertools
import multiprocessing as mp
import queue
import signal
import sys
import threading
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from collections.abc import Iterable, Iterator, Sequence

import numpy as np

from ..collision.scene import batch_threads
from ..errors import InputError, SimulationError
from ..version import __version__
from ..sim.failure import JOINT_POOLS, Failure, draw_failure, failure_from_dict, joint_pool
from ..sim.outcome import MODES
from ..sim.trial import simulate
from ..sim.simulator import Simulator
from . import campaign_file as cfile


#: Trials per task of the local pool and of Dask when ``batch`` is not given (dynamic mode).
POOL_BATCH = 8
#: The same for kinematic trials (~1.5 ms each on paper_a): every task costs the parent process,
#: which shares the cores with the workers, ~0.8 ms of CPU (submit, pickling, the executor's
#: threads); 32 trials per task instead of 8 took ~70 us of parent CPU off each trial (2 workers).
#: The campaign file does not depend on it.
KINEMATIC_BATCH = 32
#: Chunks in flight (submitted or finished but not yet written) per worker slot.
WINDOW_PER_SLOT = 4
#: Outcome fields of a record (null in the record of a trial that raised).
OUTCOME_FIELDS = ("reached", "position_error_m", "orientation_error_rad", "obstacle_contact_steps", "min_clearance_m",
                  "failure", "expected_tolerant", "max_tracking_error_rad", "mode", "sim_time_s", "steps",
                  "timestep_s", "nominal_duration_s", "saturated_steps")
#: Modules the local pool's forkserver imports once, before forking the workers.
POOL_PRELOAD = ("fttestbed.experiments.campaign", "fttestbed.sim", "fttestbed.planning.planner")
#: Failed expected-tolerant trials kept in :class:`CampaignResult` (the count is exact).
MAX_FAILURES_KEPT = 1000

MSG_NO_TOLERANT = "joints: scenario {name!r} has no tolerant joints to draw from; use joints='all' (--joints all)"
MSG_POOL_DIED = (
    "campaign: a worker process died ({error}); {written} finished trials are in {path!r}; "
    "run the same command with --resume to continue"
)


@dataclass(frozen=True)
class Trial:
    """One trial to run."""

    scenario: str
    """Scenario name."""
    scenario_index: int
    trial: int
    seed: int
    mode: str
    joint: int
    """1-based failed joint."""
    time: float
    """Failure time [s]."""
    expected_tolerant: bool = True
    """``joint`` is one of the plan's tolerant joints."""


def trial_failure(plan, seed: int, scenario_index: int, trial: int, pool: str, duration: float) -> tuple[int, float]:
    """(joint 1-based, time [s]) of a trial: :func:`~fttestbed.sim.failure.draw_failure` from
    its own Generator ``default_rng([seed, s, k])`` over the joint pool and [0, duration]."""
    rng = np.random.default_rng([int(seed), int(scenario_index), int(trial)])
    f = draw_failure(rng, joint_pool(plan, pool), duration)
    return f.joint, f.time


def _failure(t: Trial) -> Failure:
    """The Failure of trial ``t`` (its JSON form: records without ``kind`` are locks)."""
    return failure_from_dict({"joint": t.joint, "time": t.time})


# ============================================================== worker side
@dataclass(frozen=True)
class Payload:
    """What every worker receives once: the plans (JSON data) and how to record trials."""

    token: str
    """Digest of the plans: the key of the worker-side cache of built plans."""
    plans: tuple[dict, ...]
    """``Plan.to_dict()`` per scenario index."""
    paths: tuple[str, ...]
    """Scenario path per scenario index (for the records and replay commands)."""
    timing: bool = False
    """Keep ``wall_time_s`` in the records."""


_LOCAL = threading.local()  # per worker thread: {token: ([Plan, ...], [Simulator, ...])} (MjData is not thread-safe)
_POOL_PAYLOAD: list[Payload] = []


def _plans(payload: Payload) -> tuple[list, list]:
    """The payload's plans and one :class:`~fttestbed.sim.simulator.Simulator` per plan (built
    on first use, as ``simulate`` builds its own), cached per worker thread and payload."""
    cache = getattr(_LOCAL, "plans", None)
    if cache is None:
        cache = _LOCAL.plans = {}
    hit = cache.get(payload.token)
    if hit is None:
        from ..planning.planner import Plan

        if len(cache) >= 4:
            for _, sims in cache.values():
                for sim in sims:
                    if sim is not None:
                        sim.close()
            cache.clear()
        plans = [Plan.from_dict(d) for d in payload.plans]
        hit = cache[payload.token] = (plans, [None] * len(plans))
    return hit


def _simulator(payload: Payload, index: int) -> Any:
    """The worker thread's Simulator of scenario ``index`` (compiled once, reused by every trial:
    ``simulate`` resets it per trial, with the same outcomes as a fresh one)."""
    plans, sims = _plans(payload)
    sim = sims[index]
    if sim is None:
        sim = sims[index] = Simulator(plans[index].scene, sensors=False)
    return sim


def _base_record(t: Trial, path: str) -> dict:
    return {
        "scenario": t.scenario,
        "scenario_path": path,
        "trial": t.trial,
        "seed": t.seed,
        "mode": t.mode,
        **_failure(t).to_dict(),
    }


def _replay(t: Trial, path: str) -> str:
    return f"fttestbed simulate {path} --fail-joint {t.joint} --fail-time {t.time!r} --mode {t.mode}"


def failed_record(t: Trial, path: str, error: str) -> dict:
    """The record of a trial that raised instead of producing an outcome: the outcome fields
    are null (``reached`` false), ``error`` says what was raised."""
    rec = _base_record(t, path)
    rec.update({k: None for k in OUTCOME_FIELDS})
    rec.update(reached=False, expected_tolerant=bool(t.expected_tolerant), mode=t.mode, error=error,
               replay=_replay(t, path))
    return rec


def _run_trial(plan: Any, sim: Any, t: Trial, path: str, timing: bool) -> dict:
    out = simulate(sim, plan, failure=_failure(t), mode=t.mode)
    rec = _base_record(t, path)
    rec.update(out.to_dict(timing=timing, final_qpos=False))
    rec["error"] = None
    rec["replay"] = _replay(t, path)
    return rec


def run_chunk(payload: Payload, trials: Sequence[Trial]) -> list[dict]:
    """Run ``trials`` with the payload's plans; one record per trial, never raises for a trial.

    Batched clearance queries run on one thread here (:func:`~fttestbed.collision.scene.batch_threads`):
    a campaign already runs one trial per worker and core (same numbers on any thread count)."""
    with batch_threads(1):
        return _run_chunk(payload, trials)


def _run_chunk(payload: Payload, trials: Sequence[Trial]) -> list[dict]:
    plans, _ = _plans(payload)
    out = []
    for t in trials:
        path = payload.paths[t.scenario_index]
        try:
            sim = _simulator(payload, t.scenario_index)
            out.append(_run_trial(plans[t.scenario_index], sim, t, path, payload.timing))
        except Exception as exc:  # noqa: BLE001 - a trial that raises is a result, not a crash
            out.append(failed_record(t, path, f"{type(exc).__name__}: {exc}"))
    return out


def _init_pool(payload: Payload) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    _POOL_PAYLOAD[:] = [payload]


def _pool_chunk(trials: Sequence[Trial]) -> list[dict]:
    return run_chunk(_POOL_PAYLOAD[0], trials)


# ============================================================== executors
class Executor:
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
        pass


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
            max_workers=int(workers), mp_context=ctx, initializer=_init_pool, initargs=(payload,)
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


# ============================================================== results
class _Tally:
    """Streaming per-(scenario, mode, joint) aggregates: memory bounded by the number of keys."""

    def __init__(self) -> None:
        self.rows: dict[tuple, list] = {}
        self.n = 0
        self.n_failed_tolerant = 0
        self.n_errors = 0
        self.failed_tolerant: list[dict] = []

    def add(self, r: dict) -> None:
        key = (r["scenario"], r["mode"], r["joint"])
        row = self.rows.get(key)
        if row is None:
            row = self.rows[key] = [0, 0, 0.0, 0, 0.0, True, 0]
        reached = bool(r.get("reached"))
        contacts = int(r.get("obstacle_contact_steps") or 0)
        row[0] += 1
        row[1] += reached
        row[2] = max(row[2], float(r.get("position_error_m") or 0.0))
        row[3] += contacts
        row[4] = max(row[4], float((r.get("failure") or {}).get("max_drift_rad") or 0.0))
        row[5] &= bool(r.get("expected_tolerant"))
        error = r.get("error")
        row[6] += error is not None
        self.n += 1
        self.n_errors += error is not None
        if r.get("expected_tolerant") and (not reached or contacts or error is not None):
            self.n_failed_tolerant += 1
            if len(self.failed_tolerant) < MAX_FAILURES_KEPT:
                self.failed_tolerant.append(r)

    def table(self) -> str:
        lines = [f"{'scenario':<16} {'mode':<9} {'joint':>5} {'trials':>6} {'reached':>8} {'worst pos err [m]':>18} "
                 f"{'contact steps':>13} {'max drift [rad]':>15}"]
        for (s, m, j), (n, reached, worst, contacts, drift, tolerant, errors) in sorted(self.rows.items()):
            note = ("" if tolerant else " (critical)") + (f" ({errors} raised)" if errors else "")
            lines.append(f"{s:<16} {m:<9} {j:>5} {n:>6} {reached / n:>7.0%} {worst:>18.2e} {contacts:>13d} "
                         f"{drift:>15.1e}{note}")
        return "\n".join(lines)


def summarize(records: Iterable[dict]) -> str:
    """Table: success rate per scenario, mode and joint; worst position error; contacts.

    Streams ``records`` (any iterable, e.g. a :class:`CampaignResult`), so memory does not
    grow with the number of trials.
    """
    tally = _Tally()
    for r in records:
        tally.add(r)
    return tally.table()


@dataclass(frozen=True)
class CampaignResult:
    """What a campaign run did. Iterating it streams every record now in the file."""

    path: Path
    header: dict
    """The file's header record."""
    written: int
    """Trials written by this run."""
    total: int
    """Trials in the file (old and new)."""
    skipped: int
    """Trials already in the file when resuming."""
    torn_bytes: int
    """Bytes of a torn last line removed before appending (0 if none)."""
    n_failed_tolerant: int
    """Trials in the file with an expected-tolerant joint that missed the goal, touched an
    obstacle or raised."""
    n_errors: int
    """Trials in the file that raised (recorded with their ``error``)."""
    failed_tolerant: tuple[dict, ...] = field(repr=False)
    """The first :data:`MAX_FAILURES_KEPT` of those records."""
    table: str = field(repr=False)
    """:func:`summarize` of every record in the file."""

    def __iter__(self) -> Iterator[dict]:
        return cfile.iter_records(self.path)

    def __len__(self) -> int:
        return self.total


# ============================================================== the campaign
def _validate(trials: Any, seed: Any, workers: Any, mode: str, joints: str, batch: Any, limit: Any) -> None:
    if mode not in MODES:
        raise InputError(f"mode: unknown {mode!r}; valid: {', '.join(MODES)}")
    if joints not in JOINT_POOLS:
        raise InputError(f"joints: unknown {joints!r}; valid: {', '.join(JOINT_POOLS)}")
    for name, v, lo in (("trials", trials, 1), ("seed", seed, 0), ("workers", workers, 1), ("batch", batch, 1), ("limit", limit, 0)):
        if v is None and name in ("batch", "limit"):
            continue
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or int(v) < lo:
            raise InputError(f"{name}: must be an integer >= {lo}, got {v!r}")


class _Done:
    """Bitmap of the (scenario index, trial) pairs already in the file: trials/8 bytes per scenario."""

    def __init__(self, names: list[str], trials: int, path: Path) -> None:
        self.index = {n: i for i, n in enumerate(names)}
        self.trials = trials
        self.bits = [bytearray((trials + 7) // 8) for _ in names]
        self.path = path
        self.count = 0
        self.line = 1

    def add(self, r: dict) -> None:
        self.line += 1
        si = self.index.get(r.get("scenario"))
        k = r.get("trial")
        if si is None or isinstance(k, bool) or not isinstance(k, int) or not 0 <= k < self.trials:
            raise InputError(cfile.MSG_BAD_LINE.format(
                path=str(self.path), line=self.line,
                why=f"trial {r.get('scenario')!r} #{k!r} is not one of this campaign's trials"))
        if self.has(si, k):
            raise InputError(cfile.MSG_BAD_LINE.format(
                path=str(self.path), line=self.line, why=f"trial {r.get('scenario')!r} #{k} appears twice"))
        self.bits[si][k >> 3] |= 1 << (k & 7)
        self.count += 1

    def has(self, si: int, k: int) -> bool:
        return bool(self.bits[si][k >> 3] >> (k & 7) & 1)


def _trial_stream(infos: list, seed: int, trials: int, joints: str, mode: str, done: _Done | None) -> Iterator[Trial]:
    """Every trial not in ``done``, trial-major, generated on demand."""
    for k in range(trials):
        for si, (name, plan, duration) in enumerate(infos):
            if done is not None and done.has(si, k):
                continue
            j, t = trial_failure(plan, seed, si, k, joints, duration)
            yield Trial(name, si, k, int(seed), mode, j, t, j in plan.tolerant_joints)


def _chunks(it: Iterator[Trial], size: int) -> Iterator[list[Trial]]:
    while True:
        chunk = list(itertools.islice(it, size))
        if not chunk:
            return
        yield chunk


def _is_bad(r: dict) -> bool:
    return bool(r.get("expected_tolerant")) and (
        not r.get("reached") or bool(r.get("obstacle_contact_steps")) or r.get("error") is not None)


def run_campaign(
    scenario_paths: list[str],
    trials: int,
    seed: int,
    out_path: str | Path,
    joints: str = "tolerant",
    mode: str = "dynamic",
    workers: int = 2,
    resume: bool = False,
    progress: bool = True,
    *,
    client: Any = None,
    scheduler: str | None = None,
    batch: int | None = None,
    limit: int | None = None,
    timing: bool = False,
) -> CampaignResult:
    """Run (or resume) a campaign of ``trials`` trials per scenario into ``out_path``.

    Executor: ``client`` (a ``dask.distributed.Client``), else ``scheduler`` (``"local"``
    starts a ``LocalCluster`` of ``workers`` processes; any other value is a scheduler
    address such as ``tcp://10.0.0.5:8786``), else a local pool of ``workers`` processes
    (in process for ``workers=1``). ``batch`` trials go in one task (default 1 in process;
    in the local pool and on Dask :data:`POOL_BATCH` = 8, or :data:`KINEMATIC_BATCH` = 32 for
    kinematic trials: a task's round trip costs the parent about a kinematic trial's CPU
    time). ``limit`` stops after that many new trials (resume continues). ``timing`` keeps
    each trial's ``wall_time_s`` in its line (then lines are not byte-reproducible).
    The results do not depend on the executor or the worker count.
    """
    from tqdm import tqdm

    from ..planning.planner import plan as make_plan
    from ..scenario.format import load_scenario
    from ..sim import nominal_duration

    _validate(trials, seed, workers, mode, joints, batch, limit)
    trials, workers, seed = int(trials), int(workers), int(seed)
    out_path = Path(out_path)
    if out_path.exists() and not resume:
        raise InputError(cfile.MSG_EXISTS.format(path=str(out_path)))
    if scheduler is not None and client is not None:
        raise InputError("scheduler: give either client or scheduler, not both")
    scenarios = [load_scenario(p) for p in scenario_paths]
    names = [s.name for s in scenarios]
    if len(set(names)) != len(names):
        raise InputError(f"scenarios: names must be unique, got {names}")
    paths = [str(s.path) for s in scenarios]
    entries = [{"name": s.name, "path": p, "scenario_digest": cfile.scenario_digest(s), "plan_digest": None}
               for s, p in zip(scenarios, paths)]
    old = None
    if resume and out_path.exists():  # refuse a foreign or different file before planning
        old = cfile.scan(out_path)
        cfile.check_header(out_path, old.header, cfile.make_header(__version__, seed, joints, mode, trials, entries),
                           digests=False)
    infos, plan_dicts = [], []
    for s, e in zip(scenarios, entries):
        p = make_plan(s)
        d = p.to_dict()
        e["plan_digest"] = cfile.plan_digest(d)
        if joints == "tolerant" and not p.tolerant_joints:
            raise InputError(MSG_NO_TOLERANT.format(name=s.name))
        plan_dicts.append(d)
        infos.append((s.name, p, nominal_duration(p)))
    header = cfile.make_header(__version__, seed, joints, mode, trials, entries)
    payload = Payload(token=cfile.digest([e["plan_digest"] for e in entries]), plans=tuple(plan_dicts),
                      paths=tuple(paths), timing=bool(timing))
    tally = _Tally()
    done = None
    if old is not None:
        cfile.check_header(out_path, old.header, header)
        done = _Done(names, trials, out_path)

        def on_record(r: dict) -> None:
            done.add(r)
            tally.add(r)

        old = cfile.scan(out_path, on_record)
    skipped = done.count if done is not None else 0
    todo = trials * len(scenarios) - skipped
    if limit is not None:
        todo = min(todo, int(limit))
    # the executor first (a Dask scheduler that cannot be reached leaves no file behind)
    default_batch = KINEMATIC_BATCH if mode == "kinematic" else POOL_BATCH
    if client is not None or scheduler is not None:
        from .dask_backend import DaskExecutor

        executor: Executor = DaskExecutor(payload, client=client, scheduler=scheduler, workers=workers)
        size = batch or default_batch
    elif workers == 1 or todo <= 1:
        executor, size = InlineExecutor(payload), batch or 1
    else:
        executor, size = PoolExecutor(payload, workers), batch or default_batch
    torn = 0
    try:
        if old is not None:
            torn = old.torn_bytes
            if torn:
                print(f"fttestbed: warning: {cfile.MSG_TORN.format(path=out_path, nbytes=torn, why=old.torn_why)}",
                      file=sys.stderr)
            writer = cfile.LineWriter.open(out_path, old.good_bytes)
        else:
            out_path.parent.mkdir(parents=True, exist_ok=True)
            writer = cfile.LineWriter.create(out_path, header)
    except BaseException:
        executor.close(cancel=True)
        raise
    written = 0
    try:
        stream = _trial_stream(infos, seed, trials, joints, mode, done)
        if limit is not None:
            stream = itertools.islice(stream, int(limit))
        bar = tqdm(total=todo, desc=f"campaign ({mode})", unit="trial", disable=not progress, file=sys.stderr)
        bad = errors = 0
        window = max(2, WINDOW_PER_SLOT * executor.slots)
        chunks = _chunks(stream, size)
        pending: dict[Any, tuple[int, list[Trial]]] = {}
        ready: dict[int, list[dict]] = {}
        seq = next_write = 0
        exhausted = False

        def write(recs: list[dict]) -> None:
            nonlocal written
            for r in recs:
                writer.write(r)
                tally.add(r)
                written += 1

        try:
            while True:
                while not exhausted and len(pending) + len(ready) < window:
                    chunk = next(chunks, None)
                    if chunk is None:
                        exhausted = True
                        break
                    pending[executor.submit(chunk)] = (seq, chunk)
                    seq += 1
                if not pending:
                    break
                fut = executor.next_done()
                s, chunk = pending.pop(fut)
                recs = executor.result(fut, chunk)
                ready[s] = recs
                bad += sum(map(_is_bad, recs))
                errors += sum(r.get("error") is not None for r in recs)
                bar.update(len(recs))
                bar.set_postfix(failed=bad, raised=errors, refresh=False)
                while next_write in ready:  # in trial order, whatever order they finish in
                    write(ready.pop(next_write))
                    next_write += 1
        except BaseException as exc:
            # stop submitting; keep every trial that finished, then re-raise
            for fut, (s, chunk) in list(pending.items()):
                if executor.finished(fut):
                    try:
                        ready[s] = executor.result(fut, chunk)
                    except BaseException:  # noqa: BLE001
                        continue
            for s in sorted(ready):
                write(ready[s])
            ready.clear()
            if isinstance(exc, cf.process.BrokenProcessPool):
                raise SimulationError(MSG_POOL_DIED.format(error=exc, written=written, path=str(out_path))) from None
            raise
        finally:
            bar.close()
    finally:
        executor.close(cancel=written < todo)
        writer.close()
    return CampaignResult(
        path=out_path, header=header, written=written, total=skipped + written, skipped=skipped, torn_bytes=torn,
        n_failed_tolerant=tally.n_failed_tolerant, n_errors=tally.n_errors,
        failed_tolerant=tuple(tally.failed_tolerant), table=tally.table(),
    )


def done_keys(path: Path) -> set[tuple[str, int, str]]:
    """(scenario, trial, mode) of every complete trial record in a campaign file."""
    path = Path(path)
    if not path.exists():
        return set()
    return {(r["scenario"], int(r["trial"]), r["mode"]) for r in cfile.iter_records(path)}


__all__ = [
    "run_campaign",
    "summarize",
    "trial_failure",
    "done_keys",
    "run_chunk",
    "failed_record",
    "Trial",
    "Payload",
    "CampaignResult",
    "Executor",
    "InlineExecutor",
    "PoolExecutor",
    "MODES",
    "JOINT_POOLS",
    "WINDOW_PER_SLOT",
    "POOL_BATCH",
    "KINEMATIC_BATCH",
    "POOL_PRELOAD",
    "OUTCOME_FIELDS",
    "MAX_FAILURES_KEPT",
    "MSG_NO_TOLERANT",
    "MSG_POOL_DIED",
]
