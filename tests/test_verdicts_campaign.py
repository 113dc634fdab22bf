"""Campaign files that vouch for nothing but what was checked (issue 20 item 4, campaign and signal parts).

Each test first reproduces what was wrong (an edited or mixed file accepted, an interrupted
file out of order, a traceback, an endless read, a worker outliving its campaign) and then
asserts the honest behaviour: a refusal naming the line (exit 2, one line), a byte-identical
file, a bounded read, exit 143 with the same cleanup as Ctrl-C, no process left behind.
All on the planar 3R scenario (planning ~0.1 s, a kinematic trial ~2 ms).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import Future
from pathlib import Path

import psutil
import pytest

from fttestbed import cli
from fttestbed.errors import InputError
from fttestbed.experiments import campaign as cmod
from fttestbed.experiments import campaign_file as cfile
from fttestbed.experiments import trials as tmod
from fttestbed.experiments.campaign import run_campaign, verify_campaign
from fttestbed.resources import SCENARIOS_DIR
from fttestbed.viz import campaign_plot

SCEN = str(SCENARIOS_DIR / "planar3r_a.toml")
SCEN_B = str(SCENARIOS_DIR / "planar3r_b.toml")
PAPER = str(SCENARIOS_DIR / "paper_a.toml")


def _run(path: Path, trials: int = 6, seed: int = 7, **kw) -> cmod.CampaignResult:
    kw.setdefault("mode", "kinematic")
    kw.setdefault("workers", 1)
    return run_campaign([SCEN], trials, seed, path, progress=False, **kw)


def _cli(capsys, *argv: str) -> tuple[int, str, str]:
    capsys.readouterr()
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("fttestbed: error: "), err
    assert "Traceback" not in err
    return lines[0]


def _edit(path: Path, line: int, **changes) -> None:
    """Change fields of line ``line`` (1-based) the way a hand edit would: checksum left as it was."""
    lines = path.read_bytes().splitlines(keepends=True)
    rec = json.loads(lines[line - 1])
    rec.update(changes)
    lines[line - 1] = (json.dumps(rec) + "\n").encode()
    path.write_bytes(b"".join(lines))


# ============================================================== item 4: the file vouches for itself
def test_every_line_is_sealed_and_the_header_records_the_draw(tmp_path):
    p = tmp_path / "c.jsonl"
    _run(p, trials=3)
    lines = [json.loads(x) for x in p.read_bytes().splitlines()]
    assert all(cfile.is_sealed(x) and list(x)[-1] == cfile.CHECKSUM_FIELD for x in lines)
    head = lines[0]
    assert head["format"] == cfile.CAMPAIGN_FORMAT and head["timing"] is False
    (entry,) = head["scenarios"]
    for k, rec in enumerate(lines[1:]):  # the header alone gives each record's draw
        assert (rec["joint"], rec["time_s"]) == cmod.trial_draw(entry["draw_joints"], entry["nominal_duration_s"],
                                                                7, 0, k)
        assert rec["expected_tolerant"] == (rec["joint"] in entry["tolerant_joints"])


def test_a_record_flipped_to_reached_is_refused_by_its_line_everywhere(tmp_path, capsys, monkeypatch):
    """Flipping a miss to "reached": true used to turn exit 1 into exit 0 and a green picture."""
    real = tmod._run_trial

    def missing(plan, sim, t, path, timing):  # trial 2 misses: the campaign exits 1
        rec = real(plan, sim, t, path, timing)
        if t.trial == 2:
            rec["reached"] = False
        return rec

    monkeypatch.setattr(tmod, "_run_trial", missing)
    p = tmp_path / "c.jsonl"
    code, _, _ = _cli(capsys, "campaign", SCEN, "--trials", "4", "--seed", "7", "--mode", "kinematic", "--workers",
                      "1", "--no-progress", "-o", str(p), "--limit", "3")
    assert code == 1
    assert json.loads(p.read_bytes().splitlines()[3])["reached"] is False
    _edit(p, 4, reached=True)
    before = p.read_bytes()
    want = cfile.MSG_BAD_LINE.format(path=str(p), line=4, why=cfile.MSG_CHECKSUM)
    code, _, err = _cli(capsys, "campaign", SCEN, "--trials", "4", "--seed", "7", "--mode", "kinematic",
                        "--workers", "1", "--no-progress", "-o", str(p), "--resume")
    assert code == 2 and _one_error_line(err) == f"fttestbed: error: {want}"
    assert p.read_bytes() == before
    with pytest.raises(InputError) as e:  # the picture
        campaign_plot.plot_campaign(p, tmp_path / "c.png")
    assert str(e.value) == want and not (tmp_path / "c.png").exists()
    with pytest.raises(InputError, match="line 4: its sha256"):  # summaries read through the same check
        cmod.summarize(cmod.checked_records(p))
    code, _, err = _cli(capsys, "campaign", "verify", str(p), "--no-progress")
    assert code == 2 and want in err


def test_a_seed_0_header_in_front_of_seed_1_records_is_refused_on_resume(tmp_path):
    a, b = tmp_path / "seed0.jsonl", tmp_path / "seed1.jsonl"
    _run(a, seed=0, limit=3)
    _run(b, seed=1, limit=3)
    mixed = tmp_path / "mixed.jsonl"
    mixed.write_bytes(b"".join(a.read_bytes().splitlines(keepends=True)[:1]
                               + b.read_bytes().splitlines(keepends=True)[1:]))
    before = mixed.read_bytes()
    with pytest.raises(InputError) as e:
        _run(mixed, seed=0, resume=True)
    assert str(e.value).startswith(f"campaign: {str(mixed)!r} line 2: seed is 1 but trial 0 of this campaign has 0")
    assert mixed.read_bytes() == before
    with pytest.raises(InputError, match="line 2: seed is 1"):
        campaign_plot.read_records(mixed)


def test_records_out_of_order_or_of_another_draw_are_refused(tmp_path):
    p = tmp_path / "c.jsonl"
    _run(p, trials=4)
    lines = p.read_bytes().splitlines(keepends=True)
    swapped = tmp_path / "swapped.jsonl"
    swapped.write_bytes(lines[0] + lines[2] + lines[1] + b"".join(lines[3:]))
    with pytest.raises(InputError, match=r"line 2: trial is 1 but trial 0 of this campaign has 0"):
        _run(swapped, trials=4, resume=True)
    # a resealed line with another failure time: every checksum matches, the draw does not
    rec = json.loads(lines[2])
    rec["time_s"] = 0.5
    drawn = tmp_path / "drawn.jsonl"
    drawn.write_bytes(lines[0] + lines[1] + cfile.sealed_line(rec) + b"".join(lines[3:]))
    with pytest.raises(InputError, match=r"line 3: time_s is 0\.5 but trial 1"):
        campaign_plot.read_records(drawn)
    extra = tmp_path / "extra.jsonl"  # a header claiming fewer trials than the lines hold
    head = json.loads(lines[0])
    head["trials"] = 2
    extra.write_bytes(cfile.sealed_line(head) + b"".join(lines[1:]))
    with pytest.raises(InputError, match=r"line 4: more trial lines than the header's 2 trials per scenario"):
        campaign_plot.read_records(extra)


def test_an_old_file_without_checksums_is_refused_with_how_to_rerun(tmp_path, capsys):
    p = tmp_path / "old.jsonl"
    _run(p, trials=2)
    lines = [json.loads(x) for x in p.read_bytes().splitlines()]
    lines[0]["format"] = "fttestbed.campaign/1"
    p.write_text("".join(json.dumps({k: v for k, v in x.items() if k != "sha256"}) + "\n" for x in lines))
    want = cfile.MSG_OLD_FORMAT.format(path=str(p), fmt="fttestbed.campaign/1")
    assert "run the campaign again into a new file" in want
    for argv in (["campaign", SCEN, "--trials", "2", "--seed", "7", "--mode", "kinematic", "--workers", "1",
                  "--no-progress", "-o", str(p), "--resume"], ["campaign", "verify", str(p)]):
        code, _, err = _cli(capsys, *argv)
        assert code == 2 and _one_error_line(err) == f"fttestbed: error: {want}"
    with pytest.raises(InputError, match="without line checksums"):
        campaign_plot.read_records(p)


def test_verify_reruns_and_compares_byte_for_byte(tmp_path, capsys):
    p = tmp_path / "c.jsonl"
    run_campaign([SCEN, SCEN_B], 4, 3, p, mode="kinematic", workers=1, progress=False)
    code, out, _ = _cli(capsys, "campaign", "verify", str(p), "--no-progress")
    assert code == 0 and "8 of 8 trials re-run, every line equal byte for byte" in out
    r = verify_campaign(p, sample=3, seed=1, workers=2)
    assert r.difference is None and r.checked == 3 and r.total == 8
    # a forged line: content changed AND its checksum recomputed, so every read check passes;
    # only a re-run shows it
    lines = p.read_bytes().splitlines(keepends=True)
    rec = json.loads(lines[5])
    recorded = rec["position_error_m"]
    rec["position_error_m"] = 0.25
    lines[5] = cfile.sealed_line(rec)
    p.write_bytes(b"".join(lines))
    assert len(campaign_plot.read_records(p)) == 8  # accepted by the reader: a checksum is no proof
    code, out, _ = _cli(capsys, "campaign", "verify", str(p), "--no-progress")
    assert code == 1
    assert out.strip() == (f"campaign verify: {p} line 6: field 'position_error_m' is 0.25 in the file but "
                           f"{recorded!r} when re-run (5 of 8 trials compared)")
    r = verify_campaign(p)
    assert r.difference == cmod.Difference(6, "position_error_m", 0.25, recorded)
    # a sample that misses line 6 passes; the sample is seeded, so that is reproducible
    picks = [verify_campaign(p, sample=2, seed=s).difference for s in range(6)]
    assert any(d is None for d in picks) and any(d is not None for d in picks)
    with pytest.raises(InputError, match=r"^sample: must be an integer from 1 to"):
        verify_campaign(p, sample=0)


def test_verify_refuses_a_changed_scenario(tmp_path, capsys):
    scen = tmp_path / "s.toml"
    scen.write_text(Path(SCEN).read_text())
    p = tmp_path / "c.jsonl"
    run_campaign([str(scen)], 2, 0, p, mode="kinematic", workers=1, progress=False)
    assert verify_campaign(p).difference is None
    scen.write_text(Path(SCEN).read_text().replace("radius = 0.15", "radius = 0.14", 1))
    code, _, err = _cli(capsys, "campaign", "verify", str(p), "--no-progress")
    line = _one_error_line(err)
    assert code == 2 and "header field 'scenarios[0].scenario_digest'" in line


# ============================================================== campaign files
class _InterruptingExecutor:
    """Finishes chunks newest first and raises KeyboardInterrupt on the ``stop``-th result:
    chunks after a gap have finished when the interrupt comes."""

    slots = 2

    def __init__(self, payload, stop: int) -> None:
        self.payload, self.todo, self.stop, self.calls = payload, [], stop, 0

    def submit(self, chunk):
        fut: Future = Future()
        self.todo.append((fut, chunk))
        return fut

    def next_done(self):
        self.calls += 1
        if self.calls == self.stop:
            # the oldest chunk is still running; every newer one has finished
            for fut, chunk in self.todo[1:]:
                fut.set_result(tmod.run_chunk(self.payload, chunk))
            raise KeyboardInterrupt
        fut, chunk = self.todo.pop(0)
        fut.set_result(tmod.run_chunk(self.payload, chunk))
        return fut

    def result(self, fut, chunk):
        return fut.result()

    def finished(self, fut):
        return fut.done()

    def close(self, cancel=False):
        pass


def test_interrupt_then_resume_is_byte_identical_to_an_uninterrupted_run(tmp_path):
    """An interrupt wrote trial 425 but not 424; now only the contiguous prefix is written."""
    spec = cmod.CampaignSpec((SCEN, SCEN_B), 6, 4, mode="kinematic", workers=1, batch=1)
    full, cut = tmp_path / "full.jsonl", tmp_path / "cut.jsonl"
    cmod.run_spec(spec, full, progress=False)
    scenarios, entries = cmod._load(spec)
    _, payload = cmod._plan_all(spec, scenarios, entries)
    ex = _InterruptingExecutor(payload, stop=4)
    with pytest.raises(KeyboardInterrupt):
        cmod.run_spec(spec, cut, progress=False, executor=ex)
    recs = [json.loads(x) for x in cut.read_bytes().splitlines()[1:]]
    assert [(r["trial"], r["scenario"]) for r in recs] == [(0, "planar3r_a"), (0, "planar3r_b"), (1, "planar3r_a")]
    assert full.read_bytes().startswith(cut.read_bytes())
    r = cmod.run_spec(spec, cut, resume=True, progress=False)
    assert r.skipped == 3 and r.written == 9
    assert cut.read_bytes() == full.read_bytes()


def test_resume_with_other_timing_is_refused(tmp_path):
    p = tmp_path / "c.jsonl"
    _run(p, limit=2)
    before = p.read_bytes()
    with pytest.raises(InputError) as e:
        _run(p, resume=True, timing=True)
    assert str(e.value) == cfile.MSG_HEADER_MISMATCH.format(path=str(p), field="timing", old=False, new=True)
    assert p.read_bytes() == before
    t = tmp_path / "t.jsonl"
    _run(t, limit=2, timing=True)
    r = _run(t, resume=True, timing=True)  # a timing file resumes with timing
    assert r.written == 4 and all(x["wall_time_s"] > 0 for x in r)
    assert verify_campaign(t).difference is None  # compared without the wall-clock times


def test_a_dangling_symlink_output_is_one_correct_error(tmp_path, capsys):
    link = tmp_path / "out.jsonl"
    link.symlink_to(tmp_path / "nowhere" / "x.jsonl")
    want = cfile.MSG_DANGLING.format(path=str(link), target=str(tmp_path / "nowhere" / "x.jsonl"))
    for extra in ([], ["--resume"]):
        code, _, err = _cli(capsys, "campaign", SCEN, "--trials", "2", "--mode", "kinematic", "--workers", "1",
                            "--no-progress", "-o", str(link), *extra)
        assert code == 2 and _one_error_line(err) == f"fttestbed: error: {want}"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["out.jsonl"] and link.is_symlink()


@pytest.mark.parametrize("resume", [False, True])
def test_huge_integer_options_are_bounded_one_line_errors(tmp_path, capsys, resume):
    p = tmp_path / "c.jsonl"
    if resume:
        _run(p, trials=3, limit=1)
    for opt, value in (("--trials", "100000000000000000000"), ("--seed", str(2**64)), ("--workers", "100000"),
                       ("--batch", "10000000"), ("--limit", "100000000000000000000")):
        argv = {"--trials": "3", "--seed": "7", "--workers": "1"}
        argv[opt] = value
        flat = [x for kv in argv.items() for x in kv]
        t0 = time.perf_counter()
        code, _, err = _cli(capsys, "campaign", SCEN, *flat, "--mode", "kinematic", "--no-progress", "-o", str(p),
                            *(["--resume"] if resume else []))
        assert time.perf_counter() - t0 < 5.0
        line = _one_error_line(err)
        assert code == 2 and f"argument {opt}: expected " in line and value in line, line
    with pytest.raises(InputError, match=rf"^trials: must be at most {cmod.MAX_TRIALS}, got 100000000000000000000$"):
        cmod.CampaignSpec((SCEN,), 10**20, 0)
    # the largest allowed campaign resumes at once: no per-trial table is allocated
    q = tmp_path / "max.jsonl"
    _run(q, trials=cmod.MAX_TRIALS, limit=4)
    t0 = time.perf_counter()
    r = _run(q, trials=cmod.MAX_TRIALS, limit=4, resume=True)
    assert r.skipped == 4 and r.written == 4 and time.perf_counter() - t0 < 10.0


@pytest.mark.parametrize("device", ["/dev/full", "/dev/zero", "/dev/null"])
def test_device_outputs_and_inputs_are_refused(tmp_path, capsys, device):
    if not os.path.exists(device):
        pytest.skip(f"no {device}")
    for extra in ([], ["--resume"]):
        t0 = time.perf_counter()
        code, _, err = _cli(capsys, "campaign", SCEN, "--trials", "2", "--mode", "kinematic", "--workers", "1",
                            "--no-progress", "-o", device, *extra)
        assert time.perf_counter() - t0 < 5.0
        assert code == 2 and _one_error_line(err) == f"fttestbed: error: campaign: {device!r} is not a regular file"
    for read in (campaign_plot.read_records, verify_campaign, cfile.scan):
        with pytest.raises(InputError, match="is not a regular file"):
            read(device)


def test_every_read_is_size_capped(tmp_path, monkeypatch):
    p = tmp_path / "c.jsonl"
    _run(p, trials=2)
    data = p.read_bytes()
    lines = data.splitlines(keepends=True)
    long = tmp_path / "long.jsonl"  # a line longer than the cap, followed by more lines
    long.write_bytes(lines[0] + b'{"scenario": "' + b"x" * (cfile.MAX_LINE_BYTES + 10) + b'"}\n' + lines[1])
    with pytest.raises(InputError, match="line 2: not a trial record"):
        campaign_plot.read_records(long)
    monkeypatch.setattr(cfile, "MAX_FILE_BYTES", len(data) - 1)
    with pytest.raises(InputError, match=r"is larger than \d+ bytes \(the cap of a campaign file\)"):
        _run(p, trials=2, resume=True)


# ============================================================== signals
def _spawn(argv: list[str], cwd: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "fttestbed", *argv], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True)


def _wait_for(cond, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.02)
    return False


def _tree(pid: int) -> list[psutil.Process]:
    try:
        return psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []


def _lines_in(p: Path) -> int:
    return p.read_bytes().count(b"\n") if p.exists() else 0


def test_sigterm_of_a_campaign_exits_143_like_ctrl_c(tmp_path):
    out = tmp_path / "runs"
    p = out / "c.jsonl"
    proc = _spawn(["campaign", SCEN, "--trials", "100000000", "--mode", "kinematic", "--workers", "2",
                   "--no-progress", "-o", str(p), "--plot", str(out / "c.png")], tmp_path)
    try:
        assert _wait_for(lambda: _lines_in(p) >= 8, 60), proc.stderr.read1().decode() if proc.poll() else ""
        workers = _tree(proc.pid)
        assert workers
        os.kill(proc.pid, signal.SIGTERM)  # the campaign process only (as `kill PID` does)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    text = err.decode()
    assert proc.returncode == 143, text[-600:]
    assert "Traceback" not in text and text.strip().splitlines()[-1] == "fttestbed: terminated"
    data = p.read_bytes()
    assert data.endswith(b"\n")
    trials = [json.loads(x)["trial"] for x in data.splitlines()[1:]]
    assert trials == list(range(len(trials)))  # the contiguous prefix, nothing torn
    assert sorted(x.name for x in out.iterdir()) == ["c.jsonl"]  # no picture, no .fttestbed-stage.*
    assert _wait_for(lambda: not any(w.is_running() and w.status() != psutil.STATUS_ZOMBIE for w in workers), 10)


def test_sigterm_during_plan_leaves_no_stage_and_no_new_folder(tmp_path):
    out = tmp_path / "new" / "deeper"
    proc = _spawn(["plan", PAPER, "-o", str(out / "plan.json")], tmp_path)
    try:
        staged = _wait_for(lambda: out.exists() and any(x.name.startswith(".fttestbed-stage.")
                                                        for x in out.iterdir()), 60)
        assert staged, proc.stderr.read1().decode() if proc.poll() is not None else "no stage folder"
        os.kill(proc.pid, signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 143, err.decode()[-600:]
    assert err.decode().strip().splitlines()[-1] == "fttestbed: terminated"
    assert not (tmp_path / "new").exists()


def test_sigterm_handler_is_restored_after_main(capsys):
    before = signal.getsignal(signal.SIGTERM)
    assert cli.main(["info"]) in (0, 1)
    assert signal.getsignal(signal.SIGTERM) == before


def test_kill_9_of_a_campaign_takes_its_workers_and_closes_the_pipe(tmp_path):
    p = tmp_path / "c.jsonl"
    proc = _spawn(["campaign", SCEN, "--trials", "100000000", "--mode", "kinematic", "--workers", "2",
                   "--no-progress", "-o", str(p)], tmp_path)
    eof = threading.Event()

    def drain() -> None:
        proc.stdout.read()  # returns at EOF: when no process holds the pipe any more
        eof.set()

    threading.Thread(target=drain, daemon=True).start()
    family: list[psutil.Process] = []
    try:
        assert _wait_for(lambda: _lines_in(p) >= 8, 60), proc.stderr.read1().decode() if proc.poll() else ""
        family = _tree(proc.pid)
        assert len(family) >= 3  # the forkserver and two workers
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        alive = lambda: [w for w in family if w.is_running() and w.status() != psutil.STATUS_ZOMBIE]  # noqa: E731
        assert _wait_for(lambda: not alive(), 5.0), [w.pid for w in alive()]
        assert eof.wait(5.0), "stdout still held open"
    finally:
        for w in family + _tree(proc.pid):  # on failure, leave no process behind
            try:
                w.kill()
            except psutil.NoSuchProcess:
                pass
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
