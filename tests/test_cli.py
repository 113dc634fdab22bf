"""The command-line interface: exit codes, one-line errors, atomic outputs, determinism."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

import fttestbed.cli.scenario as cli_scenario
import fttestbed.scenario.format as S
from fttestbed.scenario.random import random_scenario
from fttestbed import cli
from fttestbed.io import atomic_write

from conftest import ROBOT_HINT
from conftest import SCENARIO_TOML as GOOD

REPO = Path(__file__).resolve().parent.parent


def run(argv, capsys):
    code = cli.main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def one_error_line(err: str) -> str:
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("fttestbed: error: ")
    assert "Traceback" not in err
    return lines[0].removeprefix("fttestbed: error: ")


def test_info(capsys):
    code, out, err = run(["info"], capsys)
    assert code == 0 and err == ""
    assert "robot: pa10" in out and "dof: 7, task: pose" in out
    assert "[-177.0, 177.0] off" in out  # recorded limits in degrees
    assert "Lipschitz bound R [m/rad]: [1.448, 1.25, 1.05, 0.8, 0.6, 0.3, 0.22]" in out
    assert "reach bound: 1.2500 m" in out
    assert f"MUJOCO_GL: {os.environ.get('MUJOCO_GL', '(unset)')}" in out
    code, out, _ = run(["info", "--robot", "planar3r"], capsys)
    assert code == 0 and "dof: 3, task: xy (2-D)" in out


def test_unknown_robot_is_one_line(capsys):
    code, out, err = run(["info", "--robot", "nope"], capsys)
    assert code == 2 and out == ""
    assert one_error_line(err) == f"robot: unknown 'nope'; {ROBOT_HINT}"


@pytest.mark.parametrize(
    "argv, fragment",
    [
        ([], "the following arguments are required: COMMAND"),
        (["frobnicate"], "invalid choice: 'frobnicate'"),
        (["scenario"], "the following arguments are required: ACTION"),
        (["scenario", "random"], "the following arguments are required: --seed"),
        (["scenario", "random", "--seed", "-3"],
         "argument --seed: expected a seed (integer in 0..9223372036854775807), got '-3'"),
        (["scenario", "check"], "the following arguments are required: FILE"),
    ],
)
def test_usage_errors_are_one_line(capsys, argv, fragment):
    code, out, err = run(argv, capsys)
    assert code == 2 and out == ""
    assert fragment in one_error_line(err)


def test_help_exits_zero(capsys):
    code, out, _ = run(["scenario", "random", "-h"], capsys)
    assert code == 0 and "--seed" in out


def test_scenario_check_good(tmp_path, capsys):
    p = tmp_path / "good.toml"
    p.write_text(GOOD)
    code, out, err = run(["scenario", "check", str(p)], capsys)
    assert code == 0 and err == ""
    assert f"{p}: ok" in out
    assert "robot: pa10 (7 joints, task pose" in out
    assert "start: position [0.4000, -0.5000, 0.6000] m, euler_zxz_deg [-63.40, 126.90, 63.40]" in out
    assert "obstacles: 11 (1 explicit, 10 random: diameter 0.254 m, seed 3)" in out


@pytest.mark.parametrize(
    "text, expected",
    [
        ('robot = "pa10"\n[start\n', lambda w: S.MSG_TOML.format(
            where=w, error="Expected ']' at the end of a table declaration (at line 2, column 7)")),
        (GOOD.replace('"pa10"', '"pa11"'), lambda w: f"{w}: robot: unknown 'pa11'; {ROBOT_HINT}"),
        (GOOD.replace("[0.4, -0.5, 0.6]", "[0.4, nan, 0.6]"),
         lambda w: f"{w}: start.position[1]: must be finite, got nan"),
        (GOOD.replace("radius = 0.127", "radius = -0.127"),
         lambda w: f"{w}: obstacles[0].radius: must be > 0 [m], got -0.127"),
    ],
    ids=["syntax", "unknown robot", "nan", "negative radius"],
)
def test_scenario_check_errors(tmp_path, capsys, text, expected):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    code, out, err = run(["scenario", "check", str(p)], capsys)
    assert code == 2 and out == ""
    assert one_error_line(err) == expected(str(p))


def test_scenario_check_unreachable_goal(tmp_path, capsys):
    p = tmp_path / "far.toml"
    p.write_text(GOOD.replace("[0.5, 0.4, 0.3]", "[3.0, 0.0, 0.3]"))
    code, out, err = run(["scenario", "check", str(p)], capsys)
    assert code == 2
    assert one_error_line(err).startswith(f"{p}: goal: position [3.0, 0.0, 0.3] [m] is unreachable by robot 'pa10'")


def test_scenario_check_many_files(tmp_path, capsys):
    good, bad = tmp_path / "good.toml", tmp_path / "bad.toml"
    good.write_text(GOOD)
    bad.write_text("robot = 3\n")
    code, out, err = run(["scenario", "check", str(bad), str(good), str(tmp_path / "missing.toml")], capsys)
    assert code == 2
    assert f"{good}: ok" in out
    lines = err.splitlines()
    assert lines == [
        f"fttestbed: error: {bad}: robot: expected a non-empty string, got 3",
        f"fttestbed: error: {tmp_path / 'missing.toml'}: cannot read scenario file: No such file or directory",
    ]


def test_scenario_random_deterministic(tmp_path, capsys):
    a, b, c = tmp_path / "a.toml", tmp_path / "b.toml", tmp_path / "c.toml"
    for path, seed in ((a, 5), (b, 5), (c, 6)):
        code, out, err = run(["scenario", "random", "--seed", str(seed), "-o", str(path)], capsys)
        assert code == 0 and err == ""
        assert out == f"wrote {path}: random_{seed} (pa10, 10 obstacles)\n"
    assert a.read_bytes() == b.read_bytes()
    assert a.read_bytes() != c.read_bytes()
    s = S.load_scenario(a)
    assert s.isclose(random_scenario(5))
    code, out, _ = run(["scenario", "random", "--seed", "5"], capsys)  # stdout
    assert code == 0 and out == a.read_text()
    assert sorted(os.listdir(tmp_path)) == ["a.toml", "b.toml", "c.toml"]  # no temporary files


def test_failed_command_leaves_no_output(tmp_path, capsys):
    out_file = tmp_path / "x.toml"
    code, _, err = run(["scenario", "random", "--seed", "1", "--robot", "nope", "-o", str(out_file)], capsys)
    assert code == 2 and one_error_line(err).startswith("robot: unknown 'nope'")
    assert os.listdir(tmp_path) == []
    missing_dir = tmp_path / "no" / "x.toml"
    code, _, err = run(["scenario", "random", "--seed", "1", "-o", str(missing_dir)], capsys)
    assert code == 2 and one_error_line(err) == f"{missing_dir}: No such file or directory"
    assert os.listdir(tmp_path) == []


def test_atomic_write_failure_keeps_old_file(tmp_path, monkeypatch):
    target = tmp_path / "out.txt"
    atomic_write(target, "old")
    assert target.read_text() == "old" and (target.stat().st_mode & 0o777) == 0o666 & ~_umask()

    def boom(*_a, **_k):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(KeyboardInterrupt):
        atomic_write(target, b"new")
    assert target.read_text() == "old"
    assert os.listdir(tmp_path) == ["out.txt"]


def _umask() -> int:
    old = os.umask(0)
    os.umask(old)
    return old


def test_interrupt_and_value_error(monkeypatch, capsys):
    def interrupted(*_a, **_k):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli_scenario, "random_scenario", interrupted)
    code, _, err = run(["scenario", "random", "--seed", "1"], capsys)
    assert code == 130 and err == "fttestbed: interrupted\n"

    def bad_value(*_a, **_k):
        raise ValueError("could not convert string to float: 'x'\nsecond line")

    monkeypatch.setattr(cli_scenario, "random_scenario", bad_value)
    code, _, err = run(["scenario", "random", "--seed", "1"], capsys)
    assert code == 2
    assert one_error_line(err) == "could not convert string to float: 'x'; second line"


def test_subprocess_one_line_error(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(GOOD.replace("[0.4, -0.5, 0.6]", "[0.4, -0.5]"))
    env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    proc = subprocess.run([sys.executable, "-m", "fttestbed", "scenario", "check", str(bad)],
                          capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr == (f"fttestbed: error: {bad}: start.position: expected 3 numbers, "
                           "got 2: [0.4, -0.5]\n")
