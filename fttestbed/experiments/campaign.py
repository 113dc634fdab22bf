"""Failure-injection campaigns: many random locked-joint trials, one JSON line per trial.

A :class:`CampaignSpec` says what a campaign is (scenarios, trials per scenario, seed, joint
pool, mode, timing) and how it runs (workers, batch, limit, scheduler); :func:`run_spec` runs
it, :func:`run_campaign` is its keyword form. Each scenario is planned once in the calling
process; trial k of scenario s draws its failure from ``default_rng([seed, s, k])``
(:func:`trial_failure`, the one draw). Trials are generated lazily (trial-major) and run in
bounded chunks on an executor (:mod:`.executors`, :mod:`.dask_backend`); the workers' side
is :mod:`.trials`.

The caller alone writes the campaign file (:mod:`.campaign_file`): a header, then one sealed
line per trial *in trial order*, and only the contiguous prefix of finished trials (Ctrl-C,
SIGTERM or a dead pool drop the out-of-order rest), so an interrupted and resumed file is
byte-identical to an uninterrupted one. Every read (resume, picture, summaries,
:func:`verify_campaign`) checks each record against the header (:func:`record_validator`:
order, seed, mode and the draw of its trial index). ``verify_campaign`` re-runs recorded
trials and compares them byte for byte: the only real proof that a file is what it says.
"""

from __future__ import annotations

import concurrent.futures as cf
import itertools
import sys
from collections import deque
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
#: Upper bounds of the integer fields of :class:`CampaignSpec` (and the CLI options).
MAX_TRIALS = 10**12
"""Trials per scenario, and ``limit``."""
MAX_SEED = 2**63 - 1
MAX_WORKERS = 256
MAX_BATCH = 10_000

MSG_NO_TOLERANT = "joints: scenario {name!r} has no tolerant joints to draw from; use joints='all' (--joints all)"
MSG_POOL_DIED = (
    "campaign: a worker process died ({error}); {written} finished trials are in {path!r}; "
    "run the same command with --resume to continue"
)


def trial_failure(plan, seed: int, scenario_index: int, trial: int, pool: str, duration: float) -> tuple[int, float]:
    """(joint 1-based, time [s]) of a trial: :func:`~fttestbed.sim.failure.draw_failure` from
    its own Generator ``default_rng([seed, s, k])`` over the joint pool and [0, duration]."""
    return trial_draw(joint_pool(plan, pool), duration, seed, scenario_index, trial)


def trial_draw(joints: Sequence[int], duration: float, seed: int, scenario_index: int, trial: int) -> tuple[int, float]:
    """The draw of :func:`trial_failure` from the header's data: the pool's 1-based ``joints``
    and the nominal ``duration`` [s] (what a file's records are checked against)."""
    rng = np.random.default_rng([int(seed), int(scenario_index), int(trial)])
    f = draw_failure(rng, joints, duration)
    return f.joint, f.time


MSG_RECORD = "{field} is {got!r} but trial {index} of this campaign has {want!r}"


def _same(a: Any, b: Any) -> bool:
    return type(a) is type(b) and a == b


def record_validator(path: str | Path) -> cfile.Validate:
    """The check of every record of a campaign file against its header (``scan``'s ``validate``).

    Record i (0-based, after the header) must be trial ``i // S`` of scenario ``i % S`` (S
    scenarios: the trial-major order, as the campaign writes it), with the header's seed and
    mode, the joint and time :func:`trial_draw` gives that index, ``expected_tolerant`` as the
    header's tolerant joints say, and ``wall_time_s`` only if the header says ``timing``.
    Otherwise InputError naming the line.
    """
    path = str(path)

    def make(header: dict) -> Callable[[dict, int], None]:
        def bad(line: int, why: str) -> InputError:
            return InputError(cfile.MSG_BAD_LINE.format(path=path, line=line, why=why))

        try:
            seed, mode, trials, timing = header["seed"], header["mode"], header["trials"], header["timing"]
            entries = list(header["scenarios"])
            draws = [(str(e["name"]), tuple(int(j) for j in e["draw_joints"]), float(e["nominal_duration_s"]),
                      frozenset(int(j) for j in e["tolerant_joints"])) for e in entries]
            if not draws or not isinstance(trials, int) or not isinstance(seed, int) or seed < 0:
                raise ValueError
        except (KeyError, TypeError, ValueError):
            raise bad(1, "the header lacks the campaign's seed, mode, trials, timing or scenarios") from None
        count = [0]

        def check(rec: dict, line: int) -> None:
            i = count[0]
            count[0] += 1
            si, k = i % len(draws), i // len(draws)
            if k >= trials:
                raise bad(line, f"more trial lines than the header's {trials} trials per scenario")
            name, joints, duration, tolerant = draws[si]
            j, t = trial_draw(joints, duration, seed, si, k)
            want = {"scenario": name, "trial": k, "seed": seed, "mode": mode, "joint": j, "time_s": t,
                    "expected_tolerant": j in tolerant}
            for f, v in want.items():
                if not _same(rec.get(f), v):
                    raise bad(line, MSG_RECORD.format(field=f, got=rec.get(f), want=v, index=i))
            if ("wall_time_s" in rec) != (timing and rec.get("error") is None):
                raise bad(line, f"wall_time_s {'missing' if timing else 'present'} but the header says "
                                f"timing {'true' if timing else 'false'}")

        return check

    return make


def checked_records(path: str | Path) -> Iterator[dict]:
    """The trial records of a campaign file, streamed, each checked (checksum, :func:`record_validator`)."""
    return cfile.iter_records(path, record_validator(path))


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
        return checked_records(self.path)

    def __len__(self) -> int:
        return self.total


# ============================================================== the campaign
@dataclass(frozen=True)
class CampaignSpec:
    """What a campaign is and how it runs; validated on construction (InputError naming the field).

    ``scenario_paths``, ``trials``, ``seed``, ``joints``, ``mode`` and ``timing`` define the
    trials (the file header records them); ``workers``, ``batch``, ``limit`` and ``scheduler``
    only say how they run (see :func:`run_campaign`), never what they give. Upper bounds:
    ``trials`` and ``limit`` <= :data:`MAX_TRIALS`, ``seed`` <= :data:`MAX_SEED`, ``workers``
    <= :data:`MAX_WORKERS`, ``batch`` <= :data:`MAX_BATCH`.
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
    checks = (("trials", trials, 1, MAX_TRIALS), ("seed", seed, 0, MAX_SEED), ("workers", workers, 1, MAX_WORKERS),
              ("batch", batch, 1, MAX_BATCH), ("limit", limit, 0, MAX_TRIALS))
    for name, v, lo, hi in checks:
        if v is None and name in ("batch", "limit"):
            continue
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or int(v) < lo:
            raise InputError(f"{name}: must be an integer >= {lo}, got {v!r}")
        if int(v) > hi:
            raise InputError(f"{name}: must be at most {hi}, got {v!r}")



def _trial_stream(infos: list, seed: int, trials: int, joints: str, mode: str, start: int = 0) -> Iterator[Trial]:
    """Every trial from the ``start``-th on (trial-major: trial k of every scenario, then k + 1),
    generated on demand (a resume skips the file's prefix without a per-trial table)."""
    n = len(infos)
    first = start % n
    for k in range(start // n, trials):
        for si in range(first, n):
            name, plan, duration = infos[si]
            j, t = trial_failure(plan, seed, si, k, joints, duration)
            yield Trial(name, si, k, int(seed), mode, j, t, j in plan.tolerant_joints)
        first = 0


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
    exists = cfile.check_output(out_path, resume)
    if spec.scheduler is not None and client is not None:
        raise InputError("scheduler: give either client or scheduler, not both")
    scenarios, entries = _load(spec)
    old = None
    if exists:  # refuse a foreign or different file before planning
        old = cfile.scan(out_path)
        cfile.check_header(out_path, old.header, _header(spec, entries), digests=False)
    infos, payload = _plan_all(spec, scenarios, entries)
    header = _header(spec, entries)
    tally = _Tally()
    skipped = 0
    if old is not None:
        cfile.check_header(out_path, old.header, header)
        old = cfile.scan(out_path, tally.add, record_validator(out_path))
        skipped = old.lines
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
        stream: Iterator[Trial] = _trial_stream(infos, spec.seed, spec.trials, spec.joints, spec.mode, skipped)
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


# ============================================================== verify
MSG_VERIFY_SAMPLE = "sample: must be an integer from 1 to {hi}, got {got!r}"


@dataclass(frozen=True)
class Difference:
    """The first field where a re-run trial differs from its recorded line."""

    line: int
    """1-based line number in the campaign file."""
    field: str
    recorded: Any
    rerun: Any


@dataclass(frozen=True)
class VerifyResult:
    """What :func:`verify_campaign` compared."""

    path: Path
    total: int
    """Trial lines in the file."""
    checked: int
    """Trials re-run and compared (up to and including the first difference)."""
    difference: Difference | None
    """The first difference, or None if every re-run line equals its recorded line."""


class _Mismatch(Exception):
    pass


def _comparable(rec: dict, timing: bool) -> dict:
    """A record as compared: without its checksum, and without ``wall_time_s`` in a timing file."""
    drop = {cfile.CHECKSUM_FIELD, "wall_time_s"} if timing else {cfile.CHECKSUM_FIELD}
    return {k: v for k, v in rec.items() if k not in drop}


def _first_difference(line: int, recorded: dict, rerun: dict) -> Difference:
    for key in list(recorded) + [k for k in rerun if k not in recorded]:
        a, b = recorded.get(key, "<absent>"), rerun.get(key, "<absent>")
        if cfile.digest(a) != cfile.digest(b):
            return Difference(line, key, a, b)
    return Difference(line, "<field order>", list(recorded), list(rerun))


def verify_campaign(path: str | Path, sample: int | None = None, seed: int = 0, workers: int = 1,
                    progress: bool = False) -> VerifyResult:
    """Re-run recorded trials of the campaign file ``path`` and compare them byte for byte.

    The file is first read whole with every check of a resume (checksums, header, records
    against the draw); its scenarios are loaded from the header's paths and re-planned, and
    must give the header's scenario and plan digests (InputError naming the field otherwise).
    ``sample``: re-run that many trials, chosen with ``default_rng(seed)`` (None: all). A
    timing file's ``wall_time_s`` is left out of the comparison (it is wall-clock time).
    """
    path = Path(path)
    header = cfile.read_header(path)
    total = sum(1 for _ in cfile.iter_lines(path, record_validator(path)))
    if sample is not None and (isinstance(sample, bool) or not isinstance(sample, (int, np.integer))
                               or not 1 <= int(sample) <= MAX_TRIALS):
        raise InputError(MSG_VERIFY_SAMPLE.format(hi=MAX_TRIALS, got=sample))
    chosen: set[int] | None = None
    if sample is not None and int(sample) < total:
        chosen = {int(i) for i in np.random.default_rng(int(seed)).choice(total, int(sample), replace=False)}
    try:
        spec = CampaignSpec(scenario_paths=tuple(str(e["path"]) for e in header["scenarios"]),
                            trials=header["trials"], seed=header["seed"], joints=header["joints"],
                            mode=header["mode"], workers=workers, timing=bool(header["timing"]))
    except (KeyError, TypeError) as exc:
        raise InputError(cfile.MSG_BAD_LINE.format(path=str(path), line=1, why=f"the header lacks {exc}")) from None
    scenarios, entries = _load(spec)
    cfile.check_header(path, header, _header(spec, entries), digests=False)
    infos, payload = _plan_all(spec, scenarios, entries)
    cfile.check_header(path, header, _header(spec, entries))
    index = {name: si for si, (name, _, _) in enumerate(infos)}
    lines: deque[tuple[int, dict]] = deque()  # FIFO of the recorded lines in flight (chunks finish in order)

    def trials() -> Iterator[Trial]:
        for i, (line, _, rec) in enumerate(cfile.iter_lines(path, record_validator(path))):
            if chosen is not None and i not in chosen:
                continue
            lines.append((line, rec))
            yield Trial(rec["scenario"], index[rec["scenario"]], rec["trial"], spec.seed, spec.mode, rec["joint"],
                        rec["time_s"], bool(rec["expected_tolerant"]))

    todo = total if chosen is None else len(chosen)
    if workers == 1 or todo <= 1:
        executor: Executor = InlineExecutor(payload)
        size = 1
    else:
        executor, size = PoolExecutor(payload, workers), spec.chunk_size
    checked = 0
    found: list[Difference] = []

    def compare(recs: list[dict]) -> None:
        nonlocal checked
        for r in recs:
            line, rec = lines.popleft()
            if found:
                continue
            checked += 1
            a, b = _comparable(rec, spec.timing), _comparable(cfile.seal(r), spec.timing)
            if cfile.sealed_line(a) != cfile.sealed_line(b):
                found.append(_first_difference(line, a, b))
                raise _Mismatch

    bar = tqdm(total=todo, desc="verify", unit="trial", disable=not progress, file=sys.stderr)
    try:
        _drive(executor, _chunks(trials(), size), compare, bar)
    except _Mismatch:
        pass
    finally:
        bar.close()
        executor.close(cancel=True)
    return VerifyResult(path=path, total=total, checked=checked, difference=found[0] if found else None)


def _load(spec: CampaignSpec) -> tuple[list[Scenario], list[dict]]:
    """The scenarios (unique names) and their header entries (plan digest and draw still missing)."""
    scenarios = [load_scenario(p) for p in spec.scenario_paths]
    names = [s.name for s in scenarios]
    if len(set(names)) != len(names):
        raise InputError(f"scenarios: names must be unique, got {names}")
    entries = [{"name": s.name, "path": str(s.path), "scenario_digest": scenario_digest(s)} for s in scenarios]
    return scenarios, entries


def _header(spec: CampaignSpec, entries: list[dict]) -> dict:
    return cfile.make_header(__version__, spec.seed, spec.joints, spec.mode, spec.trials, entries, spec.timing)


def _plan_all(spec: CampaignSpec, scenarios: list[Scenario], entries: list[dict]) -> tuple[list, Payload]:
    """Plan every scenario once (filling the entries' plan digests and draws): the trial
    stream's (name, plan, nominal duration) per scenario, and the workers' payload."""
    infos, plan_dicts = [], []
    for s, e in zip(scenarios, entries):
        p = make_plan(s)
        d = p.to_dict()
        if spec.joints == "tolerant" and not p.tolerant_joints:
            raise InputError(MSG_NO_TOLERANT.format(name=s.name))
        duration = nominal_duration(p)
        e.update(plan_digest=cfile.plan_digest(d), draw_joints=list(joint_pool(p, spec.joints)),
                 tolerant_joints=[int(j) for j in p.tolerant_joints], nominal_duration_s=float(duration))
        plan_dicts.append(d)
        infos.append((s.name, p, duration))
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

    On any exception (Ctrl-C, SIGTERM, a dead pool) stop submitting, write the chunks that
    finished and continue the written prefix (a chunk after a gap is dropped: the file stays a
    prefix of the trial order, so a resume makes it byte-identical to an uninterrupted run),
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
        # stop submitting; keep the trials that finished and continue the prefix, then re-raise
        for fut, (s, chunk) in list(pending.items()):
            if executor.finished(fut):
                try:
                    ready[s] = executor.result(fut, chunk)
                except BaseException:  # noqa: BLE001
                    continue
        while next_write in ready:
            write(ready.pop(next_write))
            next_write += 1
        ready.clear()
        raise


__all__ = [
    "run_campaign",
    "verify_campaign",
    "VerifyResult",
    "Difference",
    "record_validator",
    "checked_records",
    "trial_draw",
    "MAX_TRIALS",
    "MAX_SEED",
    "MAX_WORKERS",
    "MAX_BATCH",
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
