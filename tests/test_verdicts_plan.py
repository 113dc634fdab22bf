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
    (lambda d: d["measures"]["goal"]["excursion_rad"].__setitem__(0, "abc"), "measures: malformed"),
    (lambda d: d["surface_paths"][1][0].__setitem__(0, d["surface_paths"][1][0][0] + 0.01), "start at theta_s"),
])
def test_edited_content_is_refused_even_rehashed(paper_a, edit, needle):
    """γ_g's interior off the goal pose, a critical joint listed as tolerant, measures edited
    (or of the wrong type), a surface path not from θ_s: each refused with one line (never a
    traceback) although its content digest was recomputed."""
    _, _, d = paper_a
    e = json.loads(json.dumps(d))
    edit(e)
    e.pop("content_digest")
    e["content_digest"] = content_digest(e)
    with pytest.raises(InputError, match=needle):
        Plan.from_dict(e)


# ------------------------------------------------------------------ item 5: the audit
@pytest.fixture(scope="module")
def blocked(paper_a, tmp_path_factory):
    """paper_a with a sphere on the straight joint-space line from theta_s to the plan's goal
    configuration (the start and the goal configuration keep the margin): (scenario path,
    scenario, line start, line end)."""
    scenario, _, d = paper_a
    rec = PlanRecord.from_dict(d)
    a, b = rec.theta_s, rec.nominal_path[-1]
    mid = 0.5 * (a + b)
    robot = scenario.robot
    tmp = tmp_path_factory.mktemp("blocked")
    radius = 0.06
    while True:
        spath = with_sphere(scenario, tmp, Sphere(tuple(float(x) for x in tool_position(robot, mid)), radius), "b")
        s = load_scenario(spath)
        scene = s.scene()
        if min(scene.clearance(a), scene.clearance(b)) >= scene.margin:
            break
        radius *= 0.7
    assert scene.clearance(mid) < 0
    return spath, s, a, b


def test_audit_two_row_path_into_an_obstacle_is_path_collides(blocked, tmp_path, capsys):
    """A 2-row path whose one segment goes into an obstacle: every cell is path_collides (not
    reachable), and the summary line says the path is not collision free."""
    spath, s, a, b = blocked
    Q = np.array([a, b])
    r = ft.audit(s, Q, joints=[3, 5], time_limit=0.5, rng=np.random.default_rng(0))
    assert r.status == (("path_collides",) * 2,) * 2 and not r.cells("reachable"), r.table()
    assert r.colliding_segments == (0,) and not r.path_collision_free and r.path_clearance_m < 0
    assert "NOT collision free" in r.summary() and r.summary() in r.table()
    np.savez(tmp_path / "p.npz", qpos=Q)
    out, png = tmp_path / "a.json", tmp_path / "a.png"
    code, text, _ = run(["audit", spath, "--path", tmp_path / "p.npz", "--joints", "3,5", "--time-limit", "0.5",
                         "-o", out, "--plot", png], capsys)
    assert code == EXIT_OK and "NOT collision free" in text and "!" in text.splitlines()[2], text
    back = json.loads(out.read_text())
    assert back["status"] == [["path_collides"] * 2] * 2 and back["colliding_segments"] == [0]
    from fttestbed.experiments.audit_result import AuditResult

    assert AuditResult.from_dict(back).colliding_segments == (0,)
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_audit_49_rows_colliding_instants_are_path_collides(blocked):
    """The same line in 49 rows: exactly the instants on segments that come closer than the
    margin (checked densely here, independently of the certification) are path_collides;
    none of them is not_found, and the instants far from the obstacle are audited as usual."""
    _, s, a, b = blocked
    Q = a + np.linspace(0.0, 1.0, 49)[:, None] * (b - a)
    r = ft.audit(s, Q, joints=[3, 5], time_limit=0.1, rng=np.random.default_rng(0))
    scene = s.scene()
    fine = np.linspace(0.0, 1.0, 21)[:, None]
    close = np.array([scene.clearance_many(Q[j] + fine * (Q[j + 1] - Q[j])).min() < scene.margin for j in range(48)])
    assert close.any() and not close.all()
    on_close = np.array([(k > 0 and close[k - 1]) or (k < 48 and close[k]) for k in range(49)])
    for row in r.status:
        hit = np.array([x == "path_collides" for x in row])
        assert np.all(hit[on_close]), r.table()  # every instant on a close segment
        assert hit.sum() < 49 and "not_found" not in [x for x, h in zip(row, hit) if h]
    assert set(r.colliding_segments) >= set(np.flatnonzero(close).tolist())
    assert "NOT collision free" in r.table()


def test_audit_plan_runs_the_binding_of_simulate(paper_a, tmp_path, capsys):
    """audit --plan with a plan of another scenario, an unbound plan or a re-hashed edited
    plan: exit 2 with one line (as simulate --plan), no output written."""
    scenario, path, d = paper_a
    out = tmp_path / "a.json"
    other = tmp_path / "b.json"
    assert cli.main(["plan", str(SCENARIOS_DIR / "paper_b.toml"), "-o", str(other)]) == EXIT_OK
    capsys.readouterr()
    code, _, err = run(["audit", PAPER_A, "--plan", other, "--instants", "2", "-o", out], capsys)
    one_line_error(code, err, "made for other inputs")
    unbound = tmp_path / "u.json"
    ft.plan(scenario).save(unbound)
    code, _, err = run(["audit", PAPER_A, "--plan", unbound, "--instants", "2", "-o", out], capsys)
    one_line_error(code, err, "no inputs digest")
    e = json.loads(json.dumps(d))
    e["measures"]["goal"]["critical_joints"] = []
    e.pop("content_digest")
    e["content_digest"] = content_digest(e)
    edited = tmp_path / "e.json"
    edited.write_text(json.dumps(e))
    code, _, err = run(["audit", PAPER_A, "--plan", edited, "--instants", "2", "-o", out], capsys)
    one_line_error(code, err, "not certified")
    assert not out.exists()
    # the API: a plan record of another scenario is refused too
    with pytest.raises(InputError, match="differ"):
        ft.audit(load_scenario(SCENARIOS_DIR / "paper_b.toml"), PlanRecord.from_dict(d), instants=2)
