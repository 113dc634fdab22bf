"""Failure-injection campaigns: many random locked-joint trials, one JSON line per trial.

A :class:`CampaignSpec` says what a campaign is (scenarios, trials per scenario, seed, joint
pool, mode) and how it runs (workers, batch, limit, timing, scheduler); :func:`run_spec`
runs it, :func:`run_campaign` is its keyword form. Each scenario is planned once in the
calling process; trial k of scenario s draws its failure from ``default_rng([seed, s, k])``
(:func:`trial_failure`: a joint from the pool, a time over the nominal motion). Trials are
generated lazily (trial-major) and run in bounded chunks on an executor (:mod:`.executors`:
in process or a local pool; :mod:`.dask_backend`: a Dask cluster); the workers' side is
:mod:`.trials`. The plans go to each worker once.

The caller alone writes the campaign file (:mod:`.campaign_file`): a header line, then one
line per trial, flushed, *in trial order* whatever the executor, so equal inputs give
byte-identical files (wall-clock timings only with ``timing``). Resuming checks the header,
drops a torn last line and skips the trials already in the file. A trial that raises is
recorded with its ``error``; Ctrl-C stops submitting, writes every finished trial and
re-raises KeyboardInterrupt.
"""

from __future__ import annotations

import concurrent.futures as cf
import itertools
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from collections.abc import Callable, Iterable, Iterator, Sequence

import numpy as np
from tqdm import tqdm

from ..errors import InputError, SimulationError
from ..planning.binding import scenario_digest
from ..planning.planner import plan as make_plan
from ..scenario.format import Scenario, load_scenario
from ..sim.failure import JOINT_POOLS, draw_failure, joint_pool
from ..sim.outcome import MODES
from ..sim.timing import nominal_duration
from ..version import __version__
from . import campaign_file as cfile
from .dask_backend import DaskExecutor
from .executors import Executor, InlineExecutor, PoolExecutor
from .trials import Payload, Trial


#: Trials per task of the local pool and of Dask when ``batch`` is not given (dynamic mode).
POOL_BATCH = 8
#: The same for kinematic trials (~1.5 ms each on paper_a): every task costs the parent process,
#: which shares the cores with the workers, ~0.8 ms of CPU (submit, pickling, the executor's
#: threads); 32 trials per task instead of 8 took ~70 us of parent CPU off each trial (2 workers).
#: The campaign file does not depend on it.
KINEMATIC_BATCH = 32
#: Chunks in flight (submitted or finished but not yet written) per worker slot.
WINDOW_PER_SLOT = 4
#: Failed expected-tolerant trials kept in :class:`CampaignResult` (the count is exact).
MAX_FAILURES_KEPT = 1000

MSG_NO_TOLERANT = "joints: scenario {name!r} has no tolerant joints to draw from; use joints='all' (--joints all)"
MSG_POOL_DIED = (
    "campaign: a worker process died ({error}); {written} finished trials are in {path!r}; "
    "run the same command with --resume to continue"
)


def trial_failure(plan, seed: int, scenario_index: int, trial: int, pool: str, duration: float) -> tuple[int, float]:
    """(joint 1-based, time [s]) of a trial: :func:`~fttestbed.sim.failure.draw_failure` from
    its own Generator ``default_rng([seed, s, k])`` over the joint pool and [0, duration]."""
    rng = np.random.default_rng([int(seed), int(scenario_index), int(trial)])
    f = draw_failure(rng, joint_pool(plan, pool), duration)
    return f.joint, f.time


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
@dataclass(frozen=True)
class CampaignSpec:
    """What a campaign is and how it runs; validated on construction (InputError naming the field).

    ``scenario_paths``, ``trials``, ``seed``, ``joints`` and ``mode`` define the trials (the
    file header records them); ``workers``, ``batch``, ``limit``, ``timing`` and
    ``scheduler`` only say how they run (see :func:`run_campaign`), never what they give.
    """

    scenario_paths: tuple[str, ...]
    """Scenario TOML files (their names must be unique)."""
    trials: int
    """Trials per scenario, >= 1."""
    seed: int
    """Seed of every failure draw (``default_rng([seed, s, k])``), >= 0."""
    joints: str = "tolerant"
    """Joint pool of the draw: one of :data:`JOINT_POOLS`."""
    mode: str = "dynamic"
    """Simulation mode: one of :data:`MODES`."""
    workers: int = 2
    """Local worker processes (1 = in process), or of a ``scheduler="local"`` cluster."""
    batch: int | None = None
    """Trials per task; None = 1 in process, else :data:`POOL_BATCH` or :data:`KINEMATIC_BATCH`."""
    limit: int | None = None
    """Stop after this many new trials (None = all)."""
    timing: bool = False
    """Keep each trial's ``wall_time_s`` (then lines are not byte-reproducible)."""
    scheduler: str | None = None
    """Dask scheduler: ``"local"`` or an address such as ``tcp://10.0.0.5:8786``; None = no Dask."""

    def __post_init__(self) -> None:
        _validate(self.trials, self.seed, self.workers, self.mode, self.joints, self.batch, self.limit)
        set_ = object.__setattr__
        set_(self, "scenario_paths", tuple(str(p) for p in self.scenario_paths))
        for name in ("trials", "seed", "workers"):
            set_(self, name, int(getattr(self, name)))
        for name in ("batch", "limit"):
            v = getattr(self, name)
            set_(self, name, None if v is None else int(v))
        set_(self, "timing", bool(self.timing))

    @property
    def chunk_size(self) -> int:
        """Trials per task on a pool or a cluster (``batch`` or the mode's default)."""
        return self.batch or (KINEMATIC_BATCH if self.mode == "kinematic" else POOL_BATCH)


def _validate(trials: Any, seed: Any, workers: Any, mode: str, joints: str, batch: Any, limit: Any) -> None:
    if mode not in MODES:
        raise InputError(f"mode: unknown {mode!r}; valid: {', '.join(MODES)}")
    if joints not in JOINT_POOLS:
        raise InputError(f"joints: unknown {joints!r}; valid: {', '.join(JOINT_POOLS)}")
    checks = (("trials", trials, 1), ("seed", seed, 0), ("workers", workers, 1), ("batch", batch, 1),
              ("limit", limit, 0))
    for name, v, lo in checks:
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
        name = r.get("scenario")
        si = self.index.get(name) if isinstance(name, str) else None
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
    scenario_paths: Sequence[str | Path],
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

    The keyword form of :func:`run_spec` (the arguments are the :class:`CampaignSpec` fields).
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
    spec = CampaignSpec(scenario_paths=tuple(str(p) for p in scenario_paths), trials=trials, seed=seed,
                        joints=joints, mode=mode, workers=workers, batch=batch, limit=limit, timing=timing,
                        scheduler=scheduler)
    return run_spec(spec, out_path, resume=resume, progress=progress, client=client)


def run_spec(spec: CampaignSpec, out_path: str | Path, *, resume: bool = False, progress: bool = True,
             client: Any = None, executor: Executor | None = None) -> CampaignResult:
    """Run (or resume) the campaign ``spec`` into ``out_path`` (see :func:`run_campaign`).

    ``executor``: run the chunks on this :class:`~.executors.Executor` instead of the one
    ``spec`` and ``client`` choose (it is closed at the end); chunks of ``spec.batch`` trials
    (default 1).
    """
    out_path = Path(out_path)
    if out_path.exists() and not resume:
        raise InputError(cfile.MSG_EXISTS.format(path=str(out_path)))
    if spec.scheduler is not None and client is not None:
        raise InputError("scheduler: give either client or scheduler, not both")
    scenarios, entries = _load(spec)
    old = None
    if resume and out_path.exists():  # refuse a foreign or different file before planning
        old = cfile.scan(out_path)
        cfile.check_header(out_path, old.header, _header(spec, entries), digests=False)
    infos, payload = _plan_all(spec, scenarios, entries)
    header = _header(spec, entries)
    tally = _Tally()
    done = None
    if old is not None:
        cfile.check_header(out_path, old.header, header)
        done = _Done([s.name for s in scenarios], spec.trials, out_path)

        def on_record(r: dict) -> None:
            done.add(r)
            tally.add(r)

        old = cfile.scan(out_path, on_record)
    skipped = done.count if done is not None else 0
    todo = spec.trials * len(scenarios) - skipped
    if spec.limit is not None:
        todo = min(todo, spec.limit)
    # the executor first (a Dask scheduler that cannot be reached leaves no file behind)
    if executor is not None:
        size = spec.batch or 1
    else:
        executor, size = _executor(spec, payload, client, todo)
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

    def write(recs: list[dict]) -> None:
        nonlocal written
        for r in recs:
            writer.write(r)
            tally.add(r)
            written += 1

    try:
        stream: Iterator[Trial] = _trial_stream(infos, spec.seed, spec.trials, spec.joints, spec.mode, done)
        if spec.limit is not None:
            stream = itertools.islice(stream, spec.limit)
        bar = tqdm(total=todo, desc=f"campaign ({spec.mode})", unit="trial", disable=not progress, file=sys.stderr)
        try:
            _drive(executor, _chunks(stream, size), write, bar)
        except cf.process.BrokenProcessPool as exc:
            raise SimulationError(MSG_POOL_DIED.format(error=exc, written=written, path=str(out_path))) from None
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


def _load(spec: CampaignSpec) -> tuple[list[Scenario], list[dict]]:
    """The scenarios (unique names) and their header entries (plan digests still None)."""
    scenarios = [load_scenario(p) for p in spec.scenario_paths]
    names = [s.name for s in scenarios]
    if len(set(names)) != len(names):
        raise InputError(f"scenarios: names must be unique, got {names}")
    entries = [{"name": s.name, "path": str(s.path), "scenario_digest": scenario_digest(s), "plan_digest": None}
               for s in scenarios]
    return scenarios, entries


def _header(spec: CampaignSpec, entries: list[dict]) -> dict:
    return cfile.make_header(__version__, spec.seed, spec.joints, spec.mode, spec.trials, entries)


def _plan_all(spec: CampaignSpec, scenarios: list[Scenario], entries: list[dict]) -> tuple[list, Payload]:
    """Plan every scenario once (filling the entries' plan digests): the trial stream's
    (name, plan, nominal duration) per scenario, and the workers' payload."""
    infos, plan_dicts = [], []
    for s, e in zip(scenarios, entries):
        p = make_plan(s)
        d = p.to_dict()
        e["plan_digest"] = cfile.plan_digest(d)
        if spec.joints == "tolerant" and not p.tolerant_joints:
            raise InputError(MSG_NO_TOLERANT.format(name=s.name))
        plan_dicts.append(d)
        infos.append((s.name, p, nominal_duration(p)))
    payload = Payload(token=cfile.digest([e["plan_digest"] for e in entries]), plans=tuple(plan_dicts),
                      paths=tuple(e["path"] for e in entries), timing=spec.timing)
    return infos, payload


def _executor(spec: CampaignSpec, payload: Payload, client: Any, todo: int) -> tuple[Executor, int]:
    """The executor ``spec`` and ``client`` ask for, and the trials per task."""
    if client is not None or spec.scheduler is not None:
        executor: Executor = DaskExecutor(payload, client=client, scheduler=spec.scheduler, workers=spec.workers)
        return executor, spec.chunk_size
    if spec.workers == 1 or todo <= 1:
        return InlineExecutor(payload), spec.batch or 1
    return PoolExecutor(payload, spec.workers), spec.chunk_size


def _drive(executor: Executor, chunks: Iterator[list[Trial]], write: Callable[[list[dict]], None], bar: Any) -> None:
    """Keep a window of chunks in flight and ``write`` their records in trial order.

    On any exception (Ctrl-C, a dead pool) stop submitting, write every chunk that finished,
    then re-raise.
    """
    bad = errors = 0
    window = max(2, WINDOW_PER_SLOT * executor.slots)
    pending: dict[Any, tuple[int, list[Trial]]] = {}
    ready: dict[int, list[dict]] = {}
    seq = next_write = 0
    exhausted = False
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
    except BaseException:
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
        raise


__all__ = [
    "run_campaign",
    "run_spec",
    "CampaignSpec",
    "summarize",
    "trial_failure",
    "CampaignResult",
    "MODES",
    "JOINT_POOLS",
    "WINDOW_PER_SLOT",
    "POOL_BATCH",
    "KINEMATIC_BATCH",
    "MAX_FAILURES_KEPT",
    "MSG_NO_TOLERANT",
    "MSG_POOL_DIED",
]
