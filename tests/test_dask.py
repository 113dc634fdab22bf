"""Campaigns on Dask (issue 13): the same file as the local pool, and nothing lost when a worker dies.

The reference is a local-pool run; a LocalCluster of 2 worker processes and a real
``dask scheduler`` + two ``dask worker`` processes (one SIGKILLed mid-run) must write the
same bytes: every trial exactly once, in order, with the same numbers.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

distributed = pytest.importorskip("distributed")

from fttestbed.experiments.campaign import run_campaign  # noqa: E402
from fttestbed.resources import SCENARIOS_DIR  # noqa: E402

SCEN = str(SCENARIOS_DIR / "planar3r_a.toml")
TRIALS, SEED = 160, 5


def _campaign(path: Path, **kw):
    return run_campaign([SCEN], TRIALS, SEED, path, mode="dynamic", progress=False, **kw)


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> bytes:
    p = tmp_path_factory.mktemp("ref") / "pool.jsonl"
    _campaign(p, workers=2)
    return p.read_bytes()


def _check_file(data: bytes) -> list[dict]:
    assert data.endswith(b"\n")
    lines = [json.loads(x) for x in data.splitlines()]
    assert lines[0]["format"] == "fttestbed.campaign/2"
    recs = lines[1:]
    assert sorted(r["trial"] for r in recs) == list(range(TRIALS))  # each trial exactly once
    return recs


def test_local_cluster_writes_the_pool_file(tmp_path, reference):
    p = tmp_path / "local.jsonl"
    r = _campaign(p, scheduler="local", workers=2)
    assert r.written == TRIALS and r.n_errors == 0
    assert p.read_bytes() == reference
    _check_file(reference)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _dask_cmd(*args: str) -> list[str]:
    exe = Path(sys.executable).with_name("dask")
    if exe.exists():
        return [str(exe), *args]
    module = {"scheduler": "distributed.cli.dask_scheduler", "worker": "distributed.cli.dask_worker"}[args[0]]
    return [sys.executable, "-m", module, *args[1:]]


@pytest.fixture
def cluster(tmp_path):
    """A scheduler and two single-threaded workers on 127.0.0.1, each in its own process group."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs: list[subprocess.Popen] = []
    logs = []

    def start(name: str, *args: str) -> subprocess.Popen:
        log = open(tmp_path / f"{name}.log", "wb")
        logs.append(log)
        p = subprocess.Popen(_dask_cmd(*args), stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                             cwd=tmp_path)
        procs.append(p)
        return p

    try:
        start("scheduler", "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard",
              "--dashboard-address", "127.0.0.1:0")
        workers = [start(f"worker{i}", "worker", address, "--nthreads", "1", "--nworkers", "1", "--no-dashboard",
                         "--host", "127.0.0.1", "--death-timeout", "30") for i in range(2)]
        with distributed.Client(address, timeout=60) as c:
            c.wait_for_workers(2, timeout=90)
        yield address, workers
    finally:
        for p in procs:
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            p.wait(timeout=30)
        for log in logs:
            log.close()


def test_worker_killed_mid_campaign_loses_nothing(tmp_path, reference, cluster):
    address, workers = cluster
    p = tmp_path / "remote.jsonl"
    box: dict = {}

    def run() -> None:
        try:
            box["result"] = _campaign(p, scheduler=address, batch=2)
        except BaseException as exc:  # noqa: BLE001 - reported below
            box["error"] = exc

    th = threading.Thread(target=run)
    th.start()
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and th.is_alive() and (not p.exists() or p.read_bytes().count(b"\n") < 21):
        time.sleep(0.01)
    lines_at_kill = p.read_bytes().count(b"\n") - 1 if p.exists() else 0
    os.killpg(workers[1].pid, signal.SIGKILL)  # the worker (and its nanny) die at once
    th.join(timeout=180)
    assert not th.is_alive()
    assert "error" not in box, repr(box.get("error"))
    assert 20 <= lines_at_kill < TRIALS, f"the worker must die while the campaign runs ({lines_at_kill} lines)"
    assert workers[1].wait(timeout=10) == -signal.SIGKILL
    r = box["result"]
    assert r.written == TRIALS and r.n_errors == 0, [x["error"] for x in r if x["error"]][:3]
    data = p.read_bytes()
    _check_file(data)
    assert data == reference  # same numbers, same order, whichever worker ran a trial


def test_unreachable_scheduler_is_a_one_line_error(tmp_path):
    from fttestbed.errors import InputError

    p = tmp_path / "x.jsonl"
    address = f"tcp://127.0.0.1:{_free_port()}"
    from fttestbed.experiments import dask_backend

    old = dask_backend.CONNECT_TIMEOUT_S
    dask_backend.CONNECT_TIMEOUT_S = 2
    try:
        with pytest.raises(InputError, match=r"^scheduler: cannot connect to 'tcp://127\.0\.0\.1:\d+': "):
            run_campaign([SCEN], 2, 0, p, mode="kinematic", scheduler=address, progress=False)
    finally:
        dask_backend.CONNECT_TIMEOUT_S = old
    assert not p.exists()


def test_ctrl_c_on_a_local_cluster_exits_130_with_a_valid_file(tmp_path):
    """SIGINT to the process group (a terminal's Ctrl-C): finished trials kept, workers quiet."""
    p = tmp_path / "int.jsonl"
    cmd = [sys.executable, "-m", "fttestbed.cli.main", "campaign", SCEN, "--trials", "100000000", "--mode",
           "kinematic", "--scheduler", "local", "--workers", "2", "--no-progress", "-o", str(p)]
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and proc.poll() is None and (
                not p.exists() or p.read_bytes().count(b"\n") < 11):
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    text = err.decode()
    assert proc.returncode == 130, text[-600:]
    assert "Traceback" not in text and text.rstrip().endswith("fttestbed: interrupted")
    data = p.read_bytes()
    assert data.endswith(b"\n")
    trials = [json.loads(x)["trial"] for x in data.splitlines()[1:]]
    # each once, nothing torn; the contiguous prefix first, then the chunks that had finished
    # out of order when Ctrl-C came (a resume runs exactly the missing ones)
    assert len(trials) >= 10 and len(set(trials)) == len(trials)
    assert trials[:10] == list(range(10))
