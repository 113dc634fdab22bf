"""Campaign files (issue 10 item 3, 7): header, resume checks, torn lines, lazy trials, bytes.

All on the planar 3R scenario (planning ~0.1 s, a trial ~5-20 ms) so the file stays fast.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import pytest

from fttestbed.errors import InputError
from fttestbed.experiments import campaign as cmod
from fttestbed.experiments import campaign_file as cfile
from fttestbed.experiments import trials as tmod
from fttestbed.experiments.campaign import run_campaign
from fttestbed.resources import SCENARIOS_DIR

SCEN = str(SCENARIOS_DIR / "planar3r_a.toml")
SCEN_B = str(SCENARIOS_DIR / "planar3r_b.toml")
ROOT = Path(__file__).resolve().parent.parent


def _lines(path: Path) -> list[dict]:
    return [json.loads(x) for x in path.read_bytes().splitlines()]


def _run(path: Path, trials: int = 6, **kw) -> cmod.CampaignResult:
    kw.setdefault("mode", "kinematic")
    kw.setdefault("workers", 1)
    return run_campaign([SCEN], trials, 7, path, progress=False, **kw)


def test_header_and_byte_identical_reruns(tmp_path):
    """Same seed -> same bytes, for the in-process run and for a 2-process pool."""
    a, b = tmp_path / "a.jsonl", tmp_path / "b.jsonl"
    ra = run_campaign([SCEN, SCEN_B], 5, 11, a, mode="dynamic", workers=1, progress=False)
    run_campaign([SCEN, SCEN_B], 5, 11, b, mode="dynamic", workers=2, progress=False)
    assert a.read_bytes() == b.read_bytes()
    lines = _lines(a)
    head = lines[0]
    assert head["format"] == cfile.CAMPAIGN_FORMAT and head["seed"] == 11 and head["trials"] == 5
    assert head["mode"] == "dynamic" and head["joints"] == "tolerant"
    assert [s["name"] for s in head["scenarios"]] == ["planar3r_a", "planar3r_b"]
    assert all(s["plan_digest"].startswith("sha256:") and s["scenario_digest"].startswith("sha256:")
               for s in head["scenarios"])
    recs = lines[1:]
    assert len(recs) == 10 and ra.written == 10 and ra.total == 10
    # trial-major order: trial k of every scenario before trial k + 1
    want = [(k, s) for k in range(5) for s in ("planar3r_a", "planar3r_b")]
    assert [(r["trial"], r["scenario"]) for r in recs] == want
    assert not any("wall_time_s" in r for r in recs)
    assert all(r["error"] is None and r["reached"] for r in recs)
    # the draw of trial k is default_rng([seed, scenario_index, k])
    assert len({(r["joint"], r["time_s"]) for r in recs}) == 10


def test_timing_flag_keeps_wall_time(tmp_path):
    r = _run(tmp_path / "t.jsonl", trials=2, timing=True)
    recs = list(r)
    assert len(recs) == 2 and all(x["wall_time_s"] > 0 for x in recs)


@pytest.mark.parametrize("tail,why", [(b'{"scenario": "planar3r_a", "tri', "no final newline"),
                                      (b'{"scenario": "planar3r_a", "tri\n', "not a valid JSON record")])
def test_torn_last_line_is_reported_and_truncated(tmp_path, capsys, tail, why):
    full, part = tmp_path / "full.jsonl", tmp_path / "part.jsonl"
    _run(full)
    r1 = _run(part, limit=3)
    assert r1.written == 3
    with open(part, "ab") as fh:
        fh.write(tail)
    capsys.readouterr()
    r2 = _run(part, resume=True)
    err = capsys.readouterr().err
    assert cfile.MSG_TORN.format(path=part, nbytes=len(tail), why=why) in err
    assert r2.torn_bytes == len(tail) and r2.skipped == 3 and r2.written == 3 and r2.total == 6
    assert part.read_bytes() == full.read_bytes()  # every trial once, in order, nothing of the fragment
    r3 = _run(part, resume=True)  # a further resume has nothing to do and changes nothing
    assert r3.written == 0 and r3.torn_bytes == 0 and part.read_bytes() == full.read_bytes()


def test_broken_middle_line_is_refused(tmp_path):
    p = tmp_path / "c.jsonl"
    _run(p, trials=3)
    lines = p.read_bytes().splitlines(keepends=True)
    p.write_bytes(lines[0] + lines[1] + b"garbage\n" + lines[2] + lines[3])
    before = p.read_bytes()
    with pytest.raises(InputError) as e:
        _run(p, trials=3, resume=True)
    assert str(e.value) == cfile.MSG_BAD_LINE.format(path=str(p), line=3, why="not a trial record")
    assert p.read_bytes() == before


@pytest.mark.parametrize("field,kw,old,new", [
    ("seed", {"seed": 8}, 7, 8),
    ("joints", {"joints": "all"}, "tolerant", "all"),
    ("mode", {"mode": "dynamic"}, "kinematic", "dynamic"),
    ("trials", {"trials": 9}, 6, 9),
])
def test_resume_refuses_a_different_campaign(tmp_path, field, kw, old, new):
    p = tmp_path / "c.jsonl"
    _run(p, limit=2)
    before = p.read_bytes()
    args = dict(trials=6, seed=7, mode="kinematic", joints="tolerant")
    args.update(kw)
    with pytest.raises(InputError) as e:
        run_campaign([SCEN], args["trials"], args["seed"], p, joints=args["joints"], mode=args["mode"],
                     workers=1, resume=True, progress=False)
    assert str(e.value) == cfile.MSG_HEADER_MISMATCH.format(path=str(p), field=field, old=old, new=new)
    assert p.read_bytes() == before


def test_resume_refuses_other_scenarios(tmp_path):
    p = tmp_path / "c.jsonl"
    _run(p, limit=2)
    with pytest.raises(InputError, match=r"header field 'scenarios\[0\]\.name' is 'planar3r_a' in the file but "
                                         r"'planar3r_b'"):
        run_campaign([SCEN_B], 6, 7, p, mode="kinematic", workers=1, resume=True, progress=False)
    # a changed plan (same scenario name and content, other fttestbed planner) is named too
    head = _lines(p)[0]
    new = json.loads(json.dumps(head))
    new["scenarios"][0]["plan_digest"] = "sha256:0"
    with pytest.raises(InputError, match=r"'scenarios\[0\]\.plan_digest'"):
        cfile.check_header(p, head, new)


@pytest.mark.parametrize("content,why", [
    (json.dumps({"format": "fttestbed.plan/1", "theta_s": [0.0, 1.0]}) + "\n",
     f'first line has no "format": "{cfile.CAMPAIGN_FORMAT}"'),
    ("not json at all\n", "first line is not JSON"),
    ("", "empty file"),
])
def test_resume_refuses_a_non_campaign_file(tmp_path, content, why):
    p = tmp_path / "plan.json"
    p.write_text(content)
    with pytest.raises(InputError) as e:
        _run(p, resume=True)
    assert str(e.value) == cfile.MSG_NOT_CAMPAIGN.format(path=str(p), why=why)
    assert p.read_text() == content  # not a byte appended


def test_existing_output_without_resume_is_refused(tmp_path):
    p = tmp_path / "c.jsonl"
    p.write_text("keep me\n")
    with pytest.raises(InputError) as e:
        _run(p)
    assert str(e.value) == cfile.MSG_EXISTS.format(path=str(p))
    assert p.read_text() == "keep me\n"


def test_huge_trials_stream_at_once_in_bounded_memory(tmp_path):
    """--trials 10**8: trials are generated lazily, so the first lines come at once."""
    p = tmp_path / "huge.jsonl"
    tracemalloc.start()
    t0 = time.perf_counter()
    r = _run(p, trials=10**8, limit=40)
    wall = time.perf_counter() - t0
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert r.written == 40 and wall < 30.0
    assert peak < 40e6, f"client peak {peak / 1e6:.1f} MB"
    r2 = _run(p, trials=10**8, limit=10, resume=True)  # the resume bitmap is trials / 8 bytes
    assert r2.skipped == 40 and r2.written == 10
    assert [x["trial"] for x in _lines(p)[1:]] == list(range(50))


def test_a_trial_that_raises_is_a_failed_record(tmp_path, monkeypatch):
    real = tmod._run_trial

    def flaky(plan, sim, t, path, timing):
        if t.trial == 2:
            raise RuntimeError("solver blew up")
        return real(plan, sim, t, path, timing)

    monkeypatch.setattr(tmod, "_run_trial", flaky)
    r = _run(tmp_path / "e.jsonl", trials=4)
    recs = list(r)
    bad = [x for x in recs if x["error"] is not None]
    assert len(recs) == 4 and len(bad) == 1
    assert bad[0]["trial"] == 2 and bad[0]["error"] == "RuntimeError: solver blew up" and bad[0]["reached"] is False
    assert bad[0]["replay"].startswith(f"fttestbed simulate {SCEN} --fail-joint {bad[0]['joint']} ")
    assert r.n_errors == 1 and r.n_failed_tolerant == 1 and r.failed_tolerant[0]["trial"] == 2
    assert "(1 raised)" in r.table


def test_bad_arguments_are_one_line_errors(tmp_path):
    for kw, msg in (({"trials": 0}, "trials: must be an integer >= 1, got 0"),
                    ({"workers": 0}, "workers: must be an integer >= 1, got 0"),
                    ({"seed": -1}, "seed: must be an integer >= 0, got -1"),
                    ({"batch": 0}, "batch: must be an integer >= 1, got 0"),
                    ({"mode": "fast"}, "mode: unknown 'fast'; valid: dynamic, kinematic")):
        args = dict(trials=3, seed=0, workers=1, mode="kinematic")
        args.update(kw)
        with pytest.raises(InputError) as e:
            run_campaign([SCEN], args.pop("trials"), args.pop("seed"), tmp_path / "x.jsonl", progress=False, **args)
        assert str(e.value) == msg
    assert not (tmp_path / "x.jsonl").exists()


def test_ctrl_c_writes_finished_trials_and_exits_130(tmp_path):
    """SIGINT to the process group (what a terminal's Ctrl-C does) of a pooled campaign."""
    p = tmp_path / "int.jsonl"
    cmd = [sys.executable, "-m", "fttestbed.cli.main", "campaign", SCEN, "--trials", "100000000", "--mode", "kinematic",
           "--workers", "2", "-o", str(p)]
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and (not p.exists() or p.read_bytes().count(b"\n") < 6):
            time.sleep(0.05)
        assert p.exists() and p.read_bytes().count(b"\n") >= 6, proc.stderr.read1().decode() if proc.poll() else ""
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130, err.decode()[-400:]
    data = p.read_bytes()
    assert data.endswith(b"\n")
    recs = [json.loads(x) for x in data.splitlines()[1:]]
    keys = [r["trial"] for r in recs]
    assert len(keys) == len(set(keys)) >= 5


def test_cli_campaign_plot(tmp_path, capsys):
    """--plot draws the whole file's picture; a bad picture name fails before any trial runs."""
    from fttestbed import cli

    out, png = tmp_path / "c.jsonl", tmp_path / "c.png"
    code = cli.main(["campaign", SCEN, "--trials", "6", "--mode", "kinematic", "--workers", "1", "--no-progress",
                     "-o", str(out), "--plot", str(png)])
    assert code == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    bad = tmp_path / "d.jsonl"
    code = cli.main(["campaign", SCEN, "--trials", "6", "--mode", "kinematic", "--workers", "1", "--no-progress",
                     "-o", str(bad), "--plot", str(tmp_path / "d.txt")])
    assert code == 2 and not bad.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.jsonl", "c.png"]


def test_workers_reuse_one_simulator_per_scenario_with_fresh_outcomes():
    """run_chunk compiles one Simulator per scenario per worker thread and reuses it for every
    trial and chunk; the records equal those of a Simulator compiled for each trial."""
    from fttestbed.planning.planner import plan as make_plan
    from fttestbed.scenario.format import load_scenario
    from fttestbed.sim import LockedJointFailure, nominal_duration, simulate

    plans = [make_plan(load_scenario(p)) for p in (SCEN, SCEN_B)]
    payload = tmod.Payload(token="reuse-test", plans=tuple(p.to_dict() for p in plans), paths=(SCEN, SCEN_B))
    trials = []
    for k in range(3):
        for si, p in enumerate(plans):
            j, t = cmod.trial_failure(p, 5, si, k, "tolerant", nominal_duration(p))
            for mode in cmod.MODES:
                trials.append(tmod.Trial(f"s{si}", si, k, 5, mode, j, t))
    first = tmod.run_chunk(payload, trials[:4])
    _, sims = tmod._plans(payload)
    assert all(s is not None for s in sims) and sims[0] is not sims[1]
    rest = tmod.run_chunk(payload, trials[4:])
    assert tmod._plans(payload)[1] == sims  # the same objects: nothing recompiled
    for t, rec in zip(trials, first + rest):
        live = tmod._plans(payload)[0][t.scenario_index]
        out = simulate(live.scene, live, failure=LockedJointFailure(t.joint, t.time), mode=t.mode)
        want = out.to_dict()
        want.pop("final_qpos", None)
        assert rec["error"] is None and {k: rec[k] for k in want} == want


class _ReversedExecutor:
    """A toy executor (the Executor protocol): finishes the submitted chunks newest first."""

    slots = 2

    def __init__(self, payload):
        self.payload, self.todo, self.closed = payload, [], False

    def submit(self, chunk):
        from concurrent.futures import Future

        fut = Future()
        self.todo.append((fut, chunk))
        return fut

    def next_done(self):
        fut, chunk = self.todo.pop()  # newest first: the campaign must still write in trial order
        fut.set_result(tmod.run_chunk(self.payload, chunk))
        return fut

    def result(self, fut, chunk):
        return fut.result()

    def finished(self, fut):
        return fut.done()

    def close(self, cancel=False):
        self.closed = True


def test_campaign_spec_validates_and_any_executor_gives_the_same_bytes(tmp_path):
    """CampaignSpec refuses bad fields with the one-line errors; run_spec on an Executor that
    finishes chunks out of order writes the same bytes as the in-process run."""
    from fttestbed.experiments.executors import Executor, InlineExecutor

    with pytest.raises(InputError, match=r"^mode: unknown 'fast'; valid: dynamic, kinematic$"):
        cmod.CampaignSpec((SCEN,), 3, 0, mode="fast")
    with pytest.raises(InputError, match=r"^limit: must be an integer >= 0, got -1$"):
        cmod.CampaignSpec((SCEN,), 3, 0, limit=-1)
    spec = cmod.CampaignSpec([Path(SCEN), SCEN_B], 3, 7, mode="kinematic", workers=1, batch=1)
    assert spec.scenario_paths == (SCEN, SCEN_B) and spec.chunk_size == 1
    with pytest.raises(AttributeError):
        spec.trials = 4  # frozen
    a, b = tmp_path / "a.jsonl", tmp_path / "b.jsonl"
    cmod.run_spec(spec, a, progress=False)
    scenarios, entries = cmod._load(spec)
    _, payload = cmod._plan_all(spec, scenarios, entries)
    toy = _ReversedExecutor(payload)
    assert isinstance(toy, Executor) and isinstance(InlineExecutor(payload), Executor)
    r = cmod.run_spec(spec, b, progress=False, executor=toy)
    assert toy.closed and r.written == 6
    assert a.read_bytes() == b.read_bytes()


def test_bench_campaign_reads_only_public_attributes():
    """bench/campaign.py measures through public API only (it read ``scene._dist_model``; the
    clearance model is ``Scene.distance_model``)."""
    import ast

    import mujoco

    from fttestbed.collision.scene import Scene
    from fttestbed.kinematics.robot import load_robot

    tree = ast.parse((ROOT / "bench" / "campaign.py").read_text())
    private = [f"line {n.lineno}: .{n.attr}" for n in ast.walk(tree)
               if isinstance(n, ast.Attribute) and n.attr.startswith("_") and not n.attr.startswith("__")]
    assert not private, private
    scene = Scene(load_robot("planar3r"), [], margin=0.01)
    dm = scene.distance_model
    assert isinstance(dm, mujoco.MjModel) and dm.nsensor == scene.nsensor
