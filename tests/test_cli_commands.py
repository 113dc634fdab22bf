"""CLI commands manifolds, measure, plan and plot (in-process ``main([...])``)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fttestbed import cli

SCENARIO = """\
name = "cli_small"
robot = "planar3r"
[start]
position = [0.5, 0.3]
[goal]
position = [-0.3, 0.5]
[[obstacles]]
center = [0.6, -0.5, 0.1]
radius = 0.1
"""

PA10_POSE = ["--robot", "pa10", "--position", "0.4", "-0.5", "0.6", "--euler-zxz", "-63.4", "126.9", "63.4"]


def run(argv, capsys):
    code = cli.main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(code, out, err):
    assert code == cli.EXIT_ERROR
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("fttestbed: error: "), err
    assert "Traceback" not in err


def test_manifolds_pa10_json(tmp_path, capsys):
    out_json = tmp_path / "m.json"
    code, out, err = run(["manifolds", *PA10_POSE, "--seed", "0", "-o", str(out_json)], capsys)
    assert code == 0, err
    assert "manifolds: 8" in out
    assert "critical joints (1-based): 4" in out
    d = json.loads(out_json.read_text())
    assert d["robot"] == "pa10" and len(d["manifolds"]) == 8
    for m in d["manifolds"]:
        q = np.array(m["configs"])
        assert q.ndim == 2 and q.shape[1] == 7 and m["closed"] is True
        assert len(m["wrap"]) == 7 and m["excursion_rad"][3] < 1e-9
    assert d["measures"]["critical_joints"] == [4]
    assert d["measures"]["tau_min"] < 1e-9
    np.testing.assert_allclose(d["pose"]["position"], [0.4, -0.5, 0.6])


def test_manifolds_planar_plot(tmp_path, capsys):
    png = tmp_path / "m.png"
    code, out, err = run(["manifolds", "--robot", "planar3r", "--position", "0.5", "0.3", "--plot", str(png)], capsys)
    assert code == 0, err
    n = int(out.split("manifolds: ")[1].split()[0])
    assert n in (1, 2)
    assert "critical joints (1-based): none" in out
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_measure(tmp_path, capsys):
    out_json = tmp_path / "meas.json"
    code, out, err = run(["measure", "--robot", "pa10", "--samples", "3", "--seed", "1", "-o", str(out_json)], capsys)
    assert code == 0, err
    assert "samples: 3" in out and "critical joints (1-based): 4" in out
    d = json.loads(out_json.read_text())
    assert d["samples"] == 3 and d["critical_joints"] == [4]


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory):
    d = tmp_path_factory.mktemp("plan")
    scen = d / "small.toml"
    scen.write_text(SCENARIO)
    out = d / "plan.json"
    code = cli.main(["plan", str(scen), "-o", str(out), "--seed", "0"])
    assert code == 0
    return out


def test_plan(tmp_path, capsys):
    scen = tmp_path / "small.toml"
    scen.write_text(SCENARIO)
    out = tmp_path / "plan.json"
    code, text, err = run(["plan", str(scen), "-o", str(out), "--seed", "0"], capsys)
    assert code == 0, err
    assert "θs1" in text and "H3" in text and "timing [s]" in text and "surface paths:" in text
    d = json.loads(out.read_text())
    assert d["format"] == "fttestbed.plan/1" and d["dof"] == 3


def test_plot_from_plan(plan_file, tmp_path, capsys):
    png = tmp_path / "fig.png"
    code, out, err = run(["plot", str(plan_file), "-o", str(png)], capsys)
    assert code == 0, err
    assert png.read_bytes()[:4] == b"\x89PNG"
    png2 = tmp_path / "fig2.png"
    code, out, err = run(["plot", str(plan_file), "-o", str(png2), "--pairs", "1,2", "2,3"], capsys)
    assert code == 0, err
    assert png2.is_file()


def test_plan_failure_no_file(tmp_path, capsys):
    # an obstacle on the goal tool point: since issue 10 refused when the scenario is loaded
    # (naming the obstacle), before planning; still one line, exit 2, no file
    scen = tmp_path / "blocked.toml"
    scen.write_text(SCENARIO.replace("center = [0.6, -0.5, 0.1]", "center = [-0.3, 0.5, 0.1]"))
    out = tmp_path / "plan.json"
    code, text, err = run(["plan", str(scen), "-o", str(out)], capsys)
    assert_one_line_error(code, text, err)
    assert "goal: the tool point" in err and "inside obstacle 0" in err
    assert not out.exists() and not out.with_name("plan.timing.json").exists()


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["manifolds", "--robot", "nosuch", "--position", "0.4", "0", "0.5", "--euler-zxz", "0", "0", "0"], "unknown"),
        (["manifolds", "--robot", "pa10", "--position", "nan", "0", "0.5", "--euler-zxz", "0", "0", "0"], "finite"),
        (["manifolds", "--robot", "pa10", "--position", "3", "0", "0.5", "--euler-zxz", "0", "0", "0"], "unreachable"),
        (["manifolds", "--robot", "pa10", "--position", "0.4", "0", "0.5"], "euler"),
        (["manifolds", "--robot", "planar3r", "--position", "0.4", "0", "--euler-zxz", "0", "0", "0"], "position-only"),
        (["measure", "--robot", "nosuch", "--samples", "2"], "unknown"),
        (["plan", "MISSING.toml"], "cannot read"),
        (["plot", "MISSING.json"], "no such file"),
    ],
)
def test_errors_one_line_no_output(argv, needle, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    out_file = tmp_path / ("out.png" if argv[0] == "plot" else "out.json")
    code, out, err = run([*argv, "-o", str(out_file)], capsys)
    assert_one_line_error(code, out, err)
    assert needle in err
    assert not out_file.exists()
    assert not [p for p in tmp_path.iterdir() if p.name != "out.json"]  # no temporaries either
