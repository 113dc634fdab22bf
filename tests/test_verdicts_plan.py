"""Issue 20, items 2 and 5: a plan's and a path's verdicts come from what was checked.

Item 2 ("a digest is taken as proof"): a plan.json edited and re-hashed the way binding.py
hashes (obstacles, inputs, inputs_digest, content_digest recomputed) must not be accepted as
certified: its content is re-certified in the scenario's scene (planning/recertify.py), so
(a) an obstacle the surface crosses and (b) a nominal path at 7 mm with a 10 mm margin are
refused with one line (exit 2), and with --force run uncertified.

Item 5 ("the audit trusts its input"): ``audit --plan`` runs simulate's binding, and the audit
certifies the audited path at the margin first (``path_collides``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import fttestbed as ft
from fttestbed import cli
from fttestbed.cli.common import EXIT_ERROR, EXIT_OK
from fttestbed.collision.scene import Sphere
from fttestbed.errors import InputError
from fttestbed.planning.binding import field_digests, verify_plan
from fttestbed.planning.live_plan import Plan
from fttestbed.planning.plan_record import PlanRecord, content_digest, inputs_digest
from fttestbed.resources import SCENARIOS_DIR
from fttestbed.scenario.format import load_scenario

PAPER_A = SCENARIOS_DIR / "paper_a.toml"


def run(argv, capsys):
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def one_line_error(code, err, needle: str) -> str:
    lines = err.strip().splitlines()
    assert code == EXIT_ERROR, err
    assert len(lines) == 1 and lines[0].startswith("fttestbed: error: ") and "Traceback" not in err, err
    assert needle in lines[0], lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def paper_a(tmp_path_factory):
    """(scenario, plan.json path, plan dict) of paper_a, planned by the CLI."""
    d = tmp_path_factory.mktemp("plan")
    path = d / "a.json"
    assert cli.main(["plan", str(PAPER_A), "-o", str(path)]) == EXIT_OK
    return load_scenario(PAPER_A), path, json.loads(path.read_text())


def with_sphere(scenario, tmp_path: Path, sphere: Sphere, name: str) -> Path:
    """paper_a with one more explicit sphere, as a TOML file."""
    text = scenario.to_toml() + (f"\n[[obstacles]]\ncenter = {list(sphere.center)}\nradius = {sphere.radius}\n")
    p = tmp_path / f"{name}.toml"
    p.write_text(text)
    return p


def forged(plan_dict: dict, scenario_path: Path, tmp_path: Path) -> Path:
    """The plan with the new scenario's obstacles and all digests recomputed as binding.py does."""
    s = load_scenario(scenario_path)
    d = dict(plan_dict, obstacles=[o.to_dict() for o in s.obstacles])
    d["inputs"] = field_digests(s)
    d["inputs_digest"] = inputs_digest(d["inputs"])
    d.pop("content_digest")
    d["content_digest"] = content_digest(d)
    p = tmp_path / "forged.json"
    p.write_text(json.dumps(d))
    return p


def tool_position(robot, q) -> np.ndarray:
    return np.asarray(robot.forward(q).position, dtype=float)


def test_added_obstacle_the_surface_crosses_is_refused(paper_a, tmp_path, capsys):
    """Attack (a): a sphere on a surface path that the nominal path does not touch; digests recomputed.
    The old checks (digests, record, nominal path contact) all pass; the re-certification
    refuses it, naming the surface path and its clearance vs the margin."""
    scenario, _, d = paper_a
    rec = PlanRecord.from_dict(d)
    robot = scenario.robot
    K, T, _ = rec.surface_paths.shape
    nominal_tool = np.array([tool_position(robot, q) for q in rec.nominal_path])
    far = sorted(((float(np.linalg.norm(nominal_tool - tool_position(robot, rec.surface_paths[k, j]), axis=1).min()),
                   k, j) for k in range(K) for j in range(1, T - 1)), reverse=True)
    dist, k, j = far[0]
    q = rec.surface_paths[k, j]
    radius = 0.5 * dist
    while True:  # the largest sphere (halving) that the nominal path does not touch
        sphere = Sphere(tuple(float(x) for x in tool_position(robot, q)), radius)
        spath = with_sphere(scenario, tmp_path, sphere, "crossed")
        s2 = load_scenario(spath)
        if s2.scene().clearance_many(rec.nominal_path).min() > 0 or radius < 0.005:
            break
        radius *= 0.5
    assert s2.scene().clearance(q) < 0  # the surface goes into it
    assert s2.scene().clearance_many(rec.nominal_path).min() > 0  # the nominal path does not touch it
    plan = forged(d, spath, tmp_path)
    code, _, err = run(["simulate", spath, "--plan", plan, "--fail-joint", "none"], capsys)
    line = one_line_error(code, err, "not certified")
    assert "surface_paths[" in line and "< margin 0.0100 m" in line, line
    # --force: a warning, and the surface is not trusted (every end check runs)
    from argparse import Namespace

    from fttestbed.cli.sim import load_or_plan

    _, p = load_or_plan(Namespace(scenario=str(spath), plan=str(plan), force=True))
    assert not p.surface_certified
    # the API: Plan.load certifies in the scene rebuilt from the file, bound() in the scenario's
    with pytest.raises(InputError, match="not certified"):
        Plan.load(plan)
    assert not Plan.load(plan, force=True).surface_certified
    with pytest.raises(InputError, match="obstacles differ"):
        ft.plan(scenario).bound(s2)  # the record differs (obstacles): refused too


def test_nominal_path_at_7mm_with_10mm_margin_is_refused(paper_a, tmp_path, capsys):
    """Attack (b): a sphere placed so the nominal path passes at 7 mm (margin 10 mm): it never
    touches, so the old nominal contact check passed; re-certification refuses it."""
    scenario, _, d = paper_a
    rec = PlanRecord.from_dict(d)
    robot = scenario.robot
    nominal = rec.nominal_path
    mid = nominal[len(nominal) // 2]
    tool = tool_position(robot, mid)
    for direction in ([0.0, 0.0, 1.0], tool / np.linalg.norm(tool), [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]):
        centre = tool + 0.25 * np.asarray(direction)
        probe = with_sphere(scenario, tmp_path, Sphere(tuple(float(x) for x in centre), 0.01), "probe")
        c0 = load_scenario(probe).scene().clearance_many(nominal).min()
        radius = 0.01 + c0 - 0.007  # sphere distances are exact: the nominal rows then pass at 7 mm
        if radius > 0.02:
            break
    spath = with_sphere(scenario, tmp_path, Sphere(tuple(float(x) for x in centre), float(radius)), "near")
    s2 = load_scenario(spath)
    c = s2.scene().clearance_many(nominal)
    assert abs(c.min() - 0.007) < 1e-6 and s2.planner.margin_m == pytest.approx(0.01)
    plan = forged(d, spath, tmp_path)
    code, out, err = run(["simulate", spath, "--plan", plan, "--fail-joint", "none", "--json", tmp_path / "o.json"],
                         capsys)
    line = one_line_error(code, err, "not certified")
    assert "< margin 0.0100 m" in line and not (tmp_path / "o.json").exists(), line
    record = PlanRecord.from_dict(json.loads(plan.read_text()))
    with pytest.raises(InputError, match="not certified"):
        verify_plan(record, json.loads(plan.read_text()), s2, "forged")
    assert any("not certified" in w for w in verify_plan(record, json.loads(plan.read_text()), s2, "forged",
                                                         force=True))


def test_intact_plan_recertifies_once_per_content(paper_a, monkeypatch):
    """An intact plan is certified, and its content is re-certified once per process and world
    (memoized): loading it again does not run the checks again."""
    from fttestbed.planning import recertify

    scenario, path, d = paper_a
    recertify.clear_memo()
    calls = []
    check = recertify._check
    monkeypatch.setattr(recertify, "_check", lambda *a: (calls.append(1), check(*a))[1])
    assert Plan.load(path).surface_certified
    assert Plan.load(path).surface_certified
    assert Plan.from_dict(d).bound(scenario).surface_certified  # same world: the memo again
    assert calls == [1]


@pytest.mark.parametrize("edit, needle", [
    (lambda d: d["gamma_g"][len(d["gamma_g"]) // 2].__setitem__(0, d["gamma_g"][len(d["gamma_g"]) // 2][0] + 0.05),
     "off the goal pose"),
    (lambda d: d.__setitem__("tolerant_joints", d["tolerant_joints"] + d["critical_joints"][:1])
     or d.__setitem__("critical_joints", d["critical_joints"][1:]), "critical"),
    (lambda d: d["measures"]["goal"].__setitem__("critical_joints", []), "measures"),
])
def test_edited_content_is_refused_even_rehashed(paper_a, edit, needle):
    """γ_g's interior off the goal pose, a critical joint listed as tolerant, measures edited:
    each refused although its content digest was recomputed."""
    _, _, d = paper_a
    e = json.loads(json.dumps(d))
    edit(e)
    e.pop("content_digest")
    e["content_digest"] = content_digest(e)
    with pytest.raises(InputError, match=needle):
        Plan.from_dict(e)
