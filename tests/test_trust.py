"""Issue 10: results scripts can trust -- plans bound to their inputs, exit codes, all-or-nothing
outputs, input checks, byte-identical plans, relative paths through ./run.

Every test runs the CLI in-process (``cli.main``) as a script would, reading exit codes and files.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from fttestbed import cli
from fttestbed.cli.common import EXIT_ERROR, EXIT_FAILED, EXIT_OK, trial_exit
from fttestbed.io import staged_outputs
from fttestbed.planning import binding
from fttestbed.planning.plan_record import INPUT_FIELDS, content_digest
from fttestbed.resources import SCENARIOS_DIR
from fttestbed.errors import ScenarioError
from fttestbed.scenario import validate
from fttestbed.scenario.format import load_scenario

REPO = Path(__file__).resolve().parents[1]
PAPER_A = str(SCENARIOS_DIR / "paper_a.toml")
PAPER_B = str(SCENARIOS_DIR / "paper_b.toml")


def run(argv, capsys):
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def one_line_error(code, err, needle: str) -> None:
    lines = err.strip().splitlines()
    assert code == EXIT_ERROR, err
    assert len(lines) == 1 and lines[0].startswith("fttestbed: error: ") and "Traceback" not in err, err
    assert needle in lines[0], lines[0]


@pytest.fixture(scope="module")
def plans(tmp_path_factory):
    """Plans of paper_a and paper_b made by the CLI (about 1 s each)."""
    d = tmp_path_factory.mktemp("plans")
    out = {}
    for name, scen in (("a", PAPER_A), ("b", PAPER_B)):
        path = d / f"{name}.json"
        assert cli.main(["plan", scen, "-o", str(path)]) == EXIT_OK
        out[name] = path
    return out


def edited(plan_path: Path, tmp_path: Path, edit, rehash: bool) -> Path:
    """A copy of a plan with ``edit(dict)`` applied; with ``rehash`` its content digest recomputed
    (an attacker who knows the format), else left stale."""
    d = json.loads(plan_path.read_text())
    edit(d)
    if rehash:
        d["content_digest"] = content_digest(d)  # (NaN/inf content cannot be re-hashed: left stale)
    p = tmp_path / "edited.json"
    p.write_text(json.dumps(d))
    return p


SIM = ["--fail-joint", "2", "--fail-time", "0.5", "--mode", "kinematic"]


# ------------------------------------------------------------- 1. plans bound to inputs
def test_plan_records_digests(plans):
    d = json.loads(plans["a"].read_text())
    assert d["inputs_digest"].startswith("sha256:") and list(d["inputs"]) == list(INPUT_FIELDS)
    assert d["content_digest"] == content_digest(d)
    assert d["inputs"] == binding.field_digests(load_scenario(PAPER_A))
    assert "timing_s" not in d
    assert json.loads(plans["a"].with_name("a.timing.json").read_text())["timing_s"]["total"] > 0


def test_good_plan_runs_exit_0(plans, capsys):
    code, out, err = run(["simulate", PAPER_A, "--plan", plans["a"], *SIM], capsys)
    assert code == EXIT_OK and "REACHED" in out and err == "", err


def test_mismatched_plan_refused(plans, capsys):
    """Finding 1: the plan of paper_b with scenario paper_a used to simulate paper_b's world."""
    for cmd in (["simulate", PAPER_A, "--plan", plans["b"], *SIM],
                ["render", PAPER_A, "--plan", plans["b"], "-o", "never.mp4"]):
        code, out, err = run(cmd, capsys)
        one_line_error(code, err, "first differing field 'start'")
        assert out == "" and not Path("never.mp4").exists()


def test_altered_plan_refused_and_force(plans, tmp_path, capsys):
    # any edit of the content without re-hashing: refused; --force runs it with a warning
    p = edited(plans["a"], tmp_path, lambda d: d.update(pairs_tried=d["pairs_tried"] + 1), rehash=False)
    code, out, err = run(["simulate", PAPER_A, "--plan", p, *SIM], capsys)
    one_line_error(code, err, "content was altered")
    code, out, err = run(["simulate", PAPER_A, "--plan", p, "--force", *SIM], capsys)
    assert code == EXIT_OK and "REACHED" in out
    assert err.startswith("fttestbed: warning: ") and "content was altered" in err and len(err.splitlines()) == 1


def test_plan_through_a_sphere_refused(plans, tmp_path, capsys):
    """Finding 1: a plan edited to pass through a sphere printed "REACHED ... contact steps 1041"."""
    s = load_scenario(PAPER_A)
    scene = s.scene()
    o = s.obstacles[0]
    rng = np.random.default_rng(0)
    Q = rng.uniform(-np.pi, np.pi, size=(4000, 7))
    c = scene.clearance_many(Q)
    bad = Q[int(np.argmin(c))]
    assert c.min() < 0  # a configuration inside an obstacle

    def through(d):
        k = d["nominal_index"]
        P = np.array(d["surface_paths"][k])
        P[5:-5] = bad
        d["surface_paths"][k] = P.tolist()
        d["nominal_path"] = P.tolist()

    for rehash, force in ((False, False), (True, False), (True, True)):
        p = edited(plans["a"], tmp_path, through, rehash=rehash)
        code, out, err = run(["simulate", PAPER_A, "--plan", p, *SIM, *(["--force"] if force else [])], capsys)
        needle = "content was altered" if not rehash else "nominal path touches an obstacle"
        assert "REACHED" not in out
        assert code == EXIT_ERROR and needle in err.strip().splitlines()[-1], err
    # the same edit plus obstacles: [] in the plan: the plan's world is not the scenario's
    def emptied(d):
        through(d)
        d["obstacles"] = []
    p = edited(plans["a"], tmp_path, emptied, rehash=True)
    code, out, err = run(["simulate", PAPER_A, "--plan", p, *SIM], capsys)
    one_line_error(code, err, "obstacles differ from scenario 'paper_a'")
    code, out, err = run(["simulate", PAPER_A, "--plan", p, "--force", *SIM], capsys)
    assert code == EXIT_ERROR and "REACHED" not in out and "nominal path touches an obstacle" in err
    assert o.radius > 0


def test_joint4_tolerant_refused(plans, tmp_path, capsys):
    """Finding 1: a plan edited to list joint 4 (PA-10: excursion 0 on M_g) as tolerant was believed."""
    def tolerant4(d):
        d["critical_joints"] = []
        d["tolerant_joints"] = [1, 2, 3, 4, 5, 6, 7]
        d["hyperplane_hits"][3] = 0.5
    p = edited(plans["a"], tmp_path, tolerant4, rehash=True)
    code, out, err = run(["simulate", PAPER_A, "--plan", p, "--force", "--fail-joint", "4"], capsys)
    one_line_error(code, err, "tolerant_joints lists joint 4, but its goal excursion")
    # measures edited too: the necessary condition (eq. 6) on gamma_g still catches it
    def also_measures(d):
        tolerant4(d)
        d["measures"]["goal"]["excursion_rad"][3] = 1.0
    p = edited(plans["a"], tmp_path, also_measures, rehash=True)
    code, out, err = run(["simulate", PAPER_A, "--plan", p, "--force", "--fail-joint", "4"], capsys)
    assert code == EXIT_ERROR and "H_4(theta_s) does not cross gamma_g" in err


@pytest.mark.parametrize("edit, needle", [
    (lambda d: d.update(nominal_index=99), "nominal_index: must be in 0.."),
    (lambda d: d.update(nominal_index="x"), "nominal_index: expected an integer"),
    (lambda d: d.update(theta_s=d["theta_s"][:3]), "surface_paths: expected shape"),
    (lambda d: d.update(tolerant_joints=[0, 9]), "tolerant_joints: expected 1-based joints in 1..7"),
    (lambda d: d["gamma_g"][0].__setitem__(2, float("nan")), "gamma_g: must be finite"),
    (lambda d: d["obstacles"][0].update(radius=-1), "obstacles: radius must be a number > 0"),
    (lambda d: d.pop("goal_pose"), "missing field 'goal_pose'"),
    (lambda d: d.update(theta_s=[d["theta_s"][0] + 0.1] + d["theta_s"][1:]), "theta_s is not on the scenario's start"),
    (lambda d: d["surface_paths"][1][0].__setitem__(0, d["theta_s"][0] + 0.1),
     "surface_paths[1] does not start at theta_s"),
    (lambda d: d["surface_paths"][2][-1].__setitem__(0, d["theta_s"][0] + 0.1),
     "surface_paths[2] ends off the goal pose"),
])
def test_malformed_plan_one_line(plans, tmp_path, capsys, edit, needle):
    p = edited(plans["a"], tmp_path, edit, rehash=True)
    code, out, err = run(["simulate", PAPER_A, "--plan", p, "--force", *SIM], capsys)
    one_line_error(code, err, needle)
    assert "REACHED" not in out


def test_theta_s_off_start_refused(plans, tmp_path, capsys):
    """A plan whose every path is shifted consistently still has θ_s off the start pose."""
    def shift(d):
        d["theta_s"] = (np.array(d["theta_s"]) + 0.05).tolist()
        d["surface_paths"] = (np.array(d["surface_paths"]) + 0.05).tolist()
    p = edited(plans["a"], tmp_path, shift, rehash=True)
    code, out, err = run(["simulate", PAPER_A, "--plan", p, "--force", *SIM], capsys)
    one_line_error(code, err, "theta_s is not on the scenario's start")


# -------------------------------------------------------------------- 2. exit codes
def test_exit_codes_negative_control(plans, capsys):
    """Finding 2: simulate exited 0 for "NOT reached" (joint 4 locked)."""
    code, out, err = run(["simulate", PAPER_A, "--plan", plans["a"], "--fail-joint", "4", "--fail-time", "0.5",
                          "--mode", "kinematic"], capsys)
    assert code == EXIT_FAILED and "NOT reached" in out
    assert "(expected: joint 4 is critical, a negative control)" in out.splitlines()[-1]
    code, out, err = run(["simulate", PAPER_A, "--plan", plans["a"], "--fail-joint", "none", "--mode", "kinematic"],
                         capsys)
    assert code == EXIT_OK and "REACHED" in out


def test_trial_exit_contact_is_failure():
    class Out:  # the two fields trial_exit reads
        reached, obstacle_contact_steps = True, 3
    assert trial_exit(Out()) == EXIT_FAILED
    Out.obstacle_contact_steps = 0
    assert trial_exit(Out()) == EXIT_OK
    Out.reached = False
    assert trial_exit(Out()) == EXIT_FAILED


# -------------------------------------------------------------- 4. no partial outputs
def test_no_partial_outputs(plans, tmp_path, capsys):
    """Finding 4: simulate --json ok --trajectory ok --video <unwritable> left json and npz."""
    blocker = tmp_path / "file"
    blocker.write_text("x")
    ok_json, ok_npz = tmp_path / "ok.json", tmp_path / "ok.npz"
    code, out, err = run(["simulate", PAPER_A, "--plan", plans["a"], *SIM, "--json", ok_json, "--trajectory", ok_npz,
                          "--video", blocker / "x.mp4"], capsys)
    one_line_error(code, err, "x.mp4")
    assert out == ""  # refused before any work
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]
    code, out, err = run(["render", PAPER_A, "--plan", plans["a"], "-o", blocker / "v.mp4"], capsys)
    one_line_error(code, err, "v.mp4")
    assert "ffmpeg" not in err and "Broken pipe" not in err
    if os.geteuid() != 0:  # root writes into read-only directories
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o555)
        code, out, err = run(["render", PAPER_A, "--plan", plans["a"], "-o", ro / "v.mp4"], capsys)
        one_line_error(code, err, "Permission denied")
    # a successful simulate writes all three outputs, and no temporaries
    code, out, err = run(["simulate", PAPER_A, "--plan", plans["a"], *SIM, "--json", ok_json, "--trajectory",
                          tmp_path / "new" / "ok.npz"], capsys)
    assert code == EXIT_OK and json.loads(ok_json.read_text())["reached"] is True
    assert (tmp_path / "new" / "ok.npz").is_file() and not list(tmp_path.glob("**/.fttestbed-stage*"))


def test_demo_bad_seed_before_any_work(tmp_path, capsys):
    """Finding 4: demo --seed -1 failed after writing the plan and the Fig.-4 png."""
    out_dir = tmp_path / "renders"
    code, out, err = run(["demo", "--seed", "-1", "--out", out_dir], capsys)
    one_line_error(code, err, "--seed")
    assert out == "" and not out_dir.exists()


def test_staged_outputs_all_or_nothing(tmp_path):
    with pytest.raises(KeyboardInterrupt):
        with staged_outputs() as stage:
            stage(tmp_path / "a.txt").write_text("a")
            stage(tmp_path / "sub" / "b.txt").write_text("b")
            raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []
    with staged_outputs() as stage:
        stage(tmp_path / "a.txt").write_text("a")
        stage(tmp_path / "sub" / "b.txt").write_text("b")
        assert not (tmp_path / "a.txt").exists()
    assert (tmp_path / "a.txt").read_text() == "a" and (tmp_path / "sub" / "b.txt").read_text() == "b"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "sub"]


# ------------------------------------------------------------------ 6. input checks
SCEN = Path(PAPER_A).read_text()
#: The format docstring's example task, without random obstacles.
SMALL = """\
name = "small"
robot = "pa10"
[start]
position = [0.4, -0.5, 0.6]
euler_zxz_deg = [-63.4, 126.9, 63.4]
[goal]
position = [0.5, 0.4, 0.3]
euler_zxz_deg = [0.0, 180.0, 0.0]
"""


@pytest.mark.parametrize("edit, needle", [
    # the start tool point of paper_a (0.4, -0.5, 0.6) inside a sphere
    (lambda t: t + "\n[[obstacles]]\ncenter = [0.4, -0.5, 0.62]\nradius = 0.05\n",
     "start: the tool point [0.400, -0.500, 0.600] m is inside obstacle"),
    (lambda t: t + "\n[[obstacles]]\ncenter = [0.5, 0.4, 0.3]\nradius = 0.05\n", "goal: the tool point"),
    # one sphere enclosing the whole arm
    (lambda t: t + "\n[[obstacles]]\ncenter = [0.0, 0.0, 0.5]\nradius = 3.0\n", "contains the robot base"),
    (lambda t: t.replace("euler_zxz_deg = [-63.4", "euler_zxz_deg = [1e300", 1),
     "start.euler_zxz_deg[0]: |angle| must be <= 10000 deg, got 1e+300"),
    (lambda t: t + "\n[obstacles_random]\ncount = 1000000000\n", "obstacles_random.count: must be <= 100"),
    (lambda t: t.replace("[goal]", "[goal]\nconfiguration_deg = [0, 30, 0, -1e300, 0, 30, 0]").replace(
        "position = [0.5, 0.4, 0.3]\neuler_zxz_deg = [0.0, 180.0, 0.0]\n", ""),
     "goal.configuration_deg[3]: |angle| must be <= 10000 deg, got -1e+300"),
])
def test_scenario_check_cases(tmp_path, capsys, edit, needle):
    """Finding 6: scenario check said ok to these (and count = 1e9 took 42 s)."""
    text = edit(SMALL)
    assert text != SMALL
    p = tmp_path / "bad.toml"
    p.write_text(text)
    t0 = time.perf_counter()
    code, out, err = run(["scenario", "check", p], capsys)
    assert code == EXIT_ERROR and needle in err, err
    assert len(err.splitlines()) == 1 and time.perf_counter() - t0 < 5.0
    p.write_text(SMALL)
    assert run(["scenario", "check", p], capsys)[0] == EXIT_OK  # the unedited task is fine


def test_configuration_angle_range(tmp_path):
    t = SCEN.split("[start]")[0] + "[start]\nconfiguration_deg = [0, 30, 0, 1e300, 0, 30, 0]\n" + \
        "[goal]" + SCEN.split("[goal]")[1]
    p = tmp_path / "cfg.toml"
    p.write_text(t)
    with pytest.raises(ScenarioError) as exc:
        load_scenario(p)
    assert str(exc.value) == validate.MSG_ANGLE_RANGE.format(where=str(p), key="start.configuration_deg[3]",
                                                        max=validate.MAX_ANGLE_DEG, value=1e300)


# --------------------------------------------------------------- 7. reproducible bytes
def test_plan_bytes_identical_across_runs(tmp_path, plans):
    """Finding 7: plan.json differed between identical runs only by timing_s."""
    again = tmp_path / "a.json"
    assert cli.main(["plan", PAPER_A, "-o", str(again)]) == EXIT_OK
    assert again.read_bytes() == plans["a"].read_bytes()
    assert again.with_name("a.timing.json").is_file()


# ------------------------------------------------------------------- 8. ./run paths
def test_run_script_relative_path_from_other_cwd(tmp_path):
    """Finding 8: ``./run scenario check my.toml`` from another directory must find my.toml."""
    installed = REPO / ".venv" / ".installed"
    if (not (REPO / "run").is_file() or not installed.is_file()
            or (REPO / "pyproject.toml").stat().st_mtime > installed.stat().st_mtime):
        pytest.skip("./run would (re)install the repository's .venv first")
    (tmp_path / "my.toml").write_text(SCEN)
    env = {**os.environ, "MUJOCO_GL": "egl"}
    proc = subprocess.run([str(REPO / "run"), "scenario", "check", "my.toml"], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "name: paper_a" in proc.stdout
    proc = subprocess.run([str(REPO / "run"), "scenario", "check", "missing.toml"], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "missing.toml" in proc.stderr


def test_every_command_and_option_has_help():
    import argparse

    missing = []

    def walk(p, name):
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                for n, sp in a.choices.items():
                    if not sp.description:
                        missing.append(f"{name} {n}: description")
                    walk(sp, f"{name} {n}")
            elif not a.help and a.dest != "help":
                missing.append(f"{name} {a.option_strings or a.dest}")

    walk(cli.build_parser(), "fttestbed")
    assert missing == []
    assert sys.executable


def test_interrupted_simulate_exit_130_no_outputs(plans, tmp_path, capsys, monkeypatch):
    import fttestbed.cli.sim as sim_mod  # the command module: patch the simulate it calls

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(sim_mod, "simulate", interrupted)
    code, out, err = run(["simulate", PAPER_A, "--plan", plans["a"], *SIM, "--json", tmp_path / "o.json",
                          "--trajectory", tmp_path / "o.npz"], capsys)
    assert code == 130 and err.strip() == "fttestbed: interrupted"
    assert list(tmp_path.iterdir()) == []


def test_binding_ignores_the_time_budget_but_not_the_tool_site(tmp_path):
    """A plan stays valid whatever budget found it; another tool site is another problem."""
    import dataclasses

    s = load_scenario(SCENARIOS_DIR / "paper_a.toml")
    longer = dataclasses.replace(s, planner=dataclasses.replace(s.planner, time_budget_s=5.0))
    assert binding.field_digests(longer) == binding.field_digests(s)
    other = tmp_path / "other.toml"
    other.write_text((SCENARIOS_DIR / "paper_a.toml").read_text().replace(
        'robot = "pa10"', '[robot]\nname = "pa10"\ntool_site = "tool"', 1))
    assert binding.field_digests(load_scenario(other)) == binding.field_digests(s)
    assert binding.scenario_inputs(s)["robot"]["tool_site"] == "tool"


def test_plan_json_has_no_legacy_robot_fields_and_old_plans_still_load(plans, tmp_path):
    """plan.json records the robot once (``robot_spec``); a plan written before it was recorded
    (``robot``, ``robot_path``, ``joint_limits`` instead) still loads, as the same robot."""
    from fttestbed.planning.live_plan import Plan
    from fttestbed.planning.plan_record import PlanRecord

    d = json.loads(plans["a"].read_text())
    assert not {"robot", "robot_path", "joint_limits"} & set(d)
    assert d["robot_spec"] == {"ref": "pa10", "tool_site": "tool", "task": None, "joint_limits": False}
    new = PlanRecord.from_dict(d)
    old = {k: v for k, v in d.items() if k != "robot_spec"}
    old.update(robot="pa10", robot_path="/elsewhere/pa10.xml", joint_limits=False)
    rec = PlanRecord.from_dict(old)
    assert rec.robot_spec == new.robot_spec and rec.robot_name == "pa10"
    live = Plan.from_record(rec)
    assert live.robot.name == "pa10" and live.robot.dof == 7 and not live.robot.enforced.any()
    assert np.array_equal(live.theta_s, new.theta_s)
    # an MJCF robot of an old plan is loaded from its robot_path
    old.update(robot="arm", robot_path="/models/arm.xml", joint_limits=True)
    spec = PlanRecord.from_dict(old).robot_spec
    assert (spec.ref, spec.tool_site, spec.task, spec.joint_limits) == ("/models/arm.xml", "tool", None, True)
    assert PlanRecord.from_dict(old).robot_name == "arm"
