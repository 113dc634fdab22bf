"""The exhaustive audit (fttestbed.experiments.audit): consistency with the planner, every
returned escape re-verified independently, no_goal cells against fixed-joint IK, errors."""

from __future__ import annotations

import importlib
import json

import numpy as np
import pytest

import fttestbed as ft
from fttestbed.collision.certify import certified_polyline
from fttestbed.kinematics.ik import ik_solutions, newton_project, random_configuration
from fttestbed.resources import SCENARIOS_DIR

from fttestbed.experiments import audit_ompl as ao
from fttestbed.experiments import audit_paths as ap
from fttestbed.experiments.audit_result import AuditResult
from fttestbed.viz.audit_plot import plot_audit

# the module (fttestbed.experiments.audit is also the name of its main function, re-exported)
au = importlib.import_module("fttestbed.experiments.audit")

#: Max joint step [rad] between rows of a returned path (OUTPUT_STEP_RAD) plus rounding.
STEP = ao.OUTPUT_STEP_RAD + 1e-12
#: Resolution [rad] at which escape paths are re-checked for clearance.
FINE = 0.005


def verify_escape(scene, goal: ft.Pose, q_k: np.ndarray, i: int, P: np.ndarray) -> None:
    """Independent check of one escape path: row 0 = q_k exactly, joint i constant, the other
    joints continuous, last row on the goal pose (< 1e-6), margin kept at fine resolution."""
    robot = scene.robot
    assert P.ndim == 2 and P.shape[1] == robot.dof and len(P) >= 2
    assert np.array_equal(P[0], q_k)
    assert np.all(P[:, i] == q_k[i])
    assert np.abs(np.diff(P, axis=0)).max() <= STEP
    assert max(robot.pose_errors(P[-1], goal)) < 1e-6
    if robot.enforced.any():
        lim = robot.enforced
        assert np.all(P[:, lim] >= robot.limits[lim, 0] - 1e-12) and np.all(P[:, lim] <= robot.limits[lim, 1] + 1e-12)
    pts = [P[:1]]
    for a, b in zip(P[:-1], P[1:]):
        n = max(1, int(np.ceil(np.abs(b - a).max() / FINE)))
        pts.append(a + (np.arange(1, n + 1)[:, None] / n) * (b - a))
    fine = np.vstack(pts)
    assert scene.clearance_many(fine).min() >= scene.margin - 1e-9


def verify_all(result: AuditResult, scenario) -> int:
    scene = scenario.scene()
    for (joint, k), P in result.paths.items():
        assert result.status[result.joints.index(joint)][k] == "reachable"
        verify_escape(scene, scenario.goal_pose, result.configs[k], joint - 1, P)
    assert len(result.paths) == len(result.cells("reachable"))
    return len(result.paths)


@pytest.fixture(scope="module")
def paper_a():
    scenario = ft.load_scenario(SCENARIOS_DIR / "paper_a.toml")
    plan = ft.plan(scenario)
    result = au.audit(scenario, plan, instants=12, time_limit=2.0, rng=np.random.default_rng(0))
    return scenario, plan, result


@pytest.fixture(scope="module")
def planar():
    scenario = ft.load_scenario(SCENARIOS_DIR / "planar3r_a.toml")
    plan = ft.plan(scenario)
    return scenario, plan


def _timeouts(result: AuditResult, joints) -> list[tuple[int, int]]:
    """not_found cells of ``joints``; each must have used its whole OMPL budget."""
    cells = [(j, k) for j, k in result.cells("not_found") if j in joints]
    for j, k in cells:
        assert result.cell_time_s[result.joints.index(j), k] >= result.time_limit_s
    return cells


def test_plan_audit_agrees_with_planner_pa10(paper_a):
    scenario, plan, r = paper_a
    assert r.joints == tuple(range(1, 8)) and r.configs.shape == (12, 7)
    np.testing.assert_array_equal(r.configs[0], plan.nominal_path[0])
    np.testing.assert_array_equal(r.configs[-1], plan.nominal_path[-1])
    tolerant = set(plan.tolerant_joints)
    assert 4 not in tolerant
    assert not [c for c in r.cells("no_goal") if c[0] in tolerant]
    timeouts = _timeouts(r, tolerant)
    print(f"paper_a: {len(timeouts)} of {12 * len(tolerant)} tolerant cells not_found (OMPL time limit)")
    assert len(r.cells("reachable")) >= 12 * len(tolerant) - len(timeouts)
    assert verify_all(r, scenario) >= 12 * len(tolerant) - len(timeouts)


def test_pa10_joint4_no_goal_unless_at_goal_value(paper_a):
    """Eq. 14: θ_4 is the same on every goal manifold (up to sign), so locking it elsewhere
    strands the arm. Goal θ_4 values from independent IK solutions of the goal pose."""
    scenario, _, r = paper_a
    robot = scenario.robot
    sols = ik_solutions(robot, scenario.goal_pose, np.random.default_rng(5), n_seeds=24)
    g4 = np.array([s.q[3] for s in sols])
    assert len(g4) and np.ptp(np.abs(g4)) < 1e-6
    row = r.status[r.joints.index(4)]
    for k, q in enumerate(r.configs):
        at_goal = np.abs(robot.wrap_delta(np.array([[q[3] - g] + [0.0] * 6 for g in g4]))[:, 0]).min() < 1e-6
        assert row[k] == ("reachable" if at_goal else "no_goal"), (k, q[3])
    assert row[-1] == "reachable" and row.count("no_goal") == 11


def test_straight_line_shows_non_tolerant_cells(paper_a):
    """A certified straight joint-space line from θ_s to a configuration on another goal
    manifold: some tolerant joints of the plan lose the goal along it. Each no_goal cell is
    confirmed by fixed-joint IK from random seeds (independent of the manifolds): no goal
    solution with that joint locked keeps the margin clearly."""
    scenario, plan, _ = paper_a
    robot, scene = scenario.robot, scenario.scene()
    ts = plan.theta_s
    sols = ik_solutions(robot, scenario.goal_pose, np.random.default_rng(3), n_seeds=32)
    # the goal solution farthest from θ_s in joint 1 whose straight line is certified free
    sols.sort(key=lambda s: -abs(robot.wrap_delta(s.q - ts)[0]))
    line = None
    for s in sols:
        g = ts + robot.wrap_delta(s.q - ts)
        cand = ts + np.linspace(0.0, 1.0, 25)[:, None] * (g - ts)
        if certified_polyline(scene, cand, scene.margin)[1].all():
            line = cand
            break
    assert line is not None
    r = au.audit(scenario, line, instants=9, joints=[1, 2, 5, 6], time_limit=1.0, rng=np.random.default_rng(0))
    lost = r.cells("no_goal")
    assert lost, r.table()
    assert r.cells("reachable") and not _timeouts(r, r.joints)
    verify_all(r, scenario)
    rng = np.random.default_rng(11)
    for j, k in lost:
        i = j - 1
        c = r.configs[k, i]
        for seed in random_configuration(robot, rng, 12):
            seed[i] = c
            q, res, _ = newton_project(robot, seed, scenario.goal_pose, tol=1e-12, max_iter=60, fixed=i)
            if res < 1e-9:
                assert scene.clearance(q) < scene.margin + 0.005, (j, k, q)


def test_planar3r_plan_all_reachable(planar):
    scenario, plan = planar
    r = au.audit(scenario, plan, time_limit=1.0, rng=np.random.default_rng(1))
    assert len(r.instants) == len(plan.nominal_path)
    assert not r.cells("no_goal")
    timeouts = _timeouts(r, plan.tolerant_joints)
    assert len(r.cells("reachable")) == 3 * len(r.instants) - len(timeouts)
    verify_all(r, scenario)


def test_panda_plan_with_enforced_limits():
    scenario = ft.load_scenario(SCENARIOS_DIR / "panda_a.toml")
    assert scenario.robot.enforced.all()
    plan = ft.plan(scenario)
    r = au.audit(scenario, plan, instants=5, time_limit=1.0, rng=np.random.default_rng(2))
    tolerant = set(plan.tolerant_joints)
    assert not [c for c in r.cells("no_goal") if c[0] in tolerant]
    timeouts = _timeouts(r, tolerant)
    assert verify_all(r, scenario) >= 5 * len(tolerant) - len(timeouts)


def test_reproducible_and_independent_of_workers(planar, tmp_path):
    scenario, plan = planar
    kw = dict(instants=6, joints=[2, 3], time_limit=1.0)
    a = au.audit(scenario, plan, rng=np.random.default_rng(7), **kw)
    b = au.audit(scenario, plan, rng=np.random.default_rng(7), workers=2, **kw)
    assert a.status == b.status and a.paths.keys() == b.paths.keys()
    for key in a.paths:
        np.testing.assert_array_equal(a.paths[key], b.paths[key])
    # audit.json: exactly the fields, and it reads back
    d = a.to_dict()
    assert set(d) == {"format", "joints", "instants", "configs", "status", "paths", "time_s", "planner",
                      "time_limit_s", "scenario_digest", "path_digest", "colliding_segments", "path_clearance_m",
                      "margin_m"}
    assert d["colliding_segments"] == [] and d["path_clearance_m"] >= d["margin_m"] == scenario.planner.margin_m
    assert d["format"] == "fttestbed.audit/1" and d["joints"] == [2, 3] and d["planner"] == "RRTConnect"
    assert set(d["paths"]) == {f"{j},{k}" for j, k in a.cells("reachable")}
    assert np.shape(d["time_s"]["cells"]) == (2, 6) and d["time_s"]["total"] >= np.sum(d["time_s"]["cells"])
    assert d["path_digest"] == ap.path_digest(plan.nominal_path)
    out = tmp_path / "audit.json"
    a.save(out)
    back = AuditResult.from_dict(json.loads(out.read_text()))
    assert back.status == a.status and back.joints == a.joints
    for key in a.paths:
        np.testing.assert_array_equal(back.paths[key], a.paths[key])
    png = plot_audit(a, tmp_path / "map.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = a.table()
    assert "J2" in text and "J3" in text and "not a proof" in text and "path: collision free" in text


def test_path_files_npz_and_csv(planar, tmp_path):
    scenario, plan = planar
    Q = plan.nominal_path
    np.savez(tmp_path / "p.npz", qpos=Q)
    np.savetxt(tmp_path / "p.csv", Q, delimiter=",", header="q1,q2,q3", comments="")
    np.testing.assert_array_equal(ap.load_path(tmp_path / "p.npz", 3), Q)
    np.testing.assert_allclose(ap.load_path(tmp_path / "p.csv", 3), Q, rtol=0, atol=1e-15)
    r = au.audit(scenario, tmp_path / "p.npz", instants=3, joints=[1], time_limit=1.0, rng=np.random.default_rng(0))
    assert r.status == (("reachable",) * 3,)


def test_errors(planar, tmp_path):
    scenario, plan = planar
    Q = plan.nominal_path

    def fails(msg: str, path=Q, **kw) -> None:
        with pytest.raises(ft.InputError) as e:
            au.audit(scenario, path, time_limit=0.1, **kw)
        assert str(e.value) == msg

    fails(ap.MSG_PATH_SHAPE.format(where="path", dof=3, shape=(48, 4)), np.hstack([Q, Q[:, :1]]))
    fails(ap.MSG_PATH_SHAPE.format(where="path", dof=3, shape=(1, 3)), Q[:1])
    bad = Q.copy()
    bad[5, 1] = np.nan
    fails(ap.MSG_PATH_NOT_FINITE.format(where="path", row=5, values=bad[5].tolist()), bad)
    moved = Q + np.array([0.0, 0.0, 0.1])
    err0 = max(scenario.robot.pose_errors(moved[0], scenario.start_tool_pose()))
    fails(ap.MSG_PATH_START.format(where="path", error=err0, tol=ap.PATH_POSE_TOL), moved)
    short = Q[:-10]
    err1 = max(scenario.robot.pose_errors(short[-1], scenario.goal_pose))
    fails(ap.MSG_PATH_GOAL.format(where="path", row=len(short) - 1, error=err1, tol=ap.PATH_POSE_TOL), short)
    fails(au.MSG_JOINT.format(joint=4, robot="planar3r", dof=3), joints=[1, 4])
    fails(au.MSG_JOINT.format(joint=0, robot="planar3r", dof=3), joints=[0])
    fails(au.MSG_JOINTS_LIST.format(dof=3, value=[2, 2]), joints=[2, 2])
    fails(ap.MSG_INSTANTS.format(value=1), instants=1)
    fails(au.MSG_PLANNER.format(value="RRTx", valid=", ".join(ao.PLANNERS)), planner="RRTx")
    with pytest.raises(ft.InputError, match=r"^time_limit: must be > 0 \[s\], got 0$"):
        au.audit(scenario, Q, time_limit=0)
    # files
    np.savez(tmp_path / "x.npz", q=Q)
    fails(ap.MSG_PATH_NO_QPOS.format(where=str(tmp_path / "x.npz"), keys="q"), tmp_path / "x.npz")
    fails(ap.MSG_PATH_SUFFIX.format(where=str(tmp_path / "x.txt"), suffix=".txt"), tmp_path / "x.txt")
    fails(ap.MSG_PATH_MISSING.format(where=str(tmp_path / "no.csv")), tmp_path / "no.csv")
    np.savez(tmp_path / "w.npz", qpos=Q[:, :2])
    fails(ap.MSG_PATH_SHAPE.format(where=str(tmp_path / "w.npz"), dof=3, shape=(48, 2)), tmp_path / "w.npz")
    (tmp_path / "n.csv").write_text("0.1,0.2,0.3\n0.1,nan,0.3\n")
    fails(ap.MSG_PATH_NOT_FINITE.format(where=str(tmp_path / "n.csv"), row=1, values=[0.1, float("nan"), 0.3]),
          tmp_path / "n.csv")


def _cli(monkeypatch, argv: list[str]) -> int:
    """Run ``fttestbed ARGV`` with the audit command registered (until cli/main.py lists it)."""
    import importlib

    audit_cli = importlib.import_module("fttestbed.cli.audit")
    cli_main = importlib.import_module("fttestbed.cli.main")  # fttestbed.cli.main is also the function

    if audit_cli._setup_audit not in cli_main.COMMANDS:
        monkeypatch.setattr(cli_main, "COMMANDS", [*cli_main.COMMANDS, *audit_cli.COMMANDS])
    return cli_main.main(argv)


def test_cli_audit_plan_and_path(planar, tmp_path, monkeypatch, capsys):
    scenario, plan = planar
    scen = str(SCENARIOS_DIR / "planar3r_a.toml")
    plan.bound(scenario, scenario.planner.seed).save(tmp_path / "plan.json")  # as `fttestbed plan -o` writes it
    out, png = tmp_path / "a.json", tmp_path / "map.png"
    rc = _cli(monkeypatch, ["audit", scen, "--plan", str(tmp_path / "plan.json"), "--instants", "4",
                            "--joints", "1,3", "--time-limit", "1", "-o", str(out), "--plot", str(png)])
    text = capsys.readouterr().out
    assert rc == 0 and "J1" in text and "J3" in text and "J2 " not in text
    d = json.loads(out.read_text())
    assert d["format"] == "fttestbed.audit/1" and d["joints"] == [1, 3] and len(d["instants"]) == 4
    assert d["status"] == [["reachable"] * 4, ["reachable"] * 4]
    assert png.read_bytes()[:4] == b"\x89PNG"
    verify_all(AuditResult.from_dict(d), scenario)
    # a path file that does not end at the goal: one line, exit 2, no output file
    np.savez(tmp_path / "bad.npz", qpos=plan.nominal_path[:-5])
    out2 = tmp_path / "b.json"
    rc = _cli(monkeypatch, ["audit", scen, "--path", str(tmp_path / "bad.npz"), "-o", str(out2)])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("fttestbed: error: ") and "does not end at the goal pose" in err
    assert len(err.strip().splitlines()) == 1 and not out2.exists()
    rc = _cli(monkeypatch, ["audit", scen, "--path", str(tmp_path / "bad.npz"), "--joints", "1,9", "-o", str(out2)])
    err = capsys.readouterr().err
    assert rc == 2 and au.MSG_JOINT.format(joint=9, robot="planar3r", dof=3) in err


def test_audit_targets_agree_with_the_planners_hits(paper_a, planar):
    """The audit and the planner share the hyperplane rules (necessary.crossings / exact_hit /
    in_hyperplane): locking a tolerant joint at θ_s, the audit's goal targets on the plan's
    own goal arcs hold every exact hyperplane hit of the plan's γ_g."""
    from fttestbed.experiments.audit_targets import goal_targets

    for scenario, plan in ((paper_a[0], paper_a[1]), planar):
        robot, scene = scenario.robot, scenario.scene()
        n_hits = 0
        for j in plan.tolerant_joints:
            i = j - 1
            if j in plan.coincident_joints:
                continue
            targets = goal_targets(robot, scene, plan.manifold_goal, i, float(plan.theta_s[i]), scenario.goal_pose)
            hits = [plan.gamma_g[np.argmin(np.abs(plan.gamma_u - u))] for u in plan.hits_all[i]]
            assert hits, j
            for q in hits:
                assert abs(robot.wrap_delta(q - plan.theta_s)[i]) < 1e-9  # on H_i(θ_s)
                d = np.abs(robot.wrap_delta(targets - q)).max(axis=1)
                assert d.min() < 1e-8, (scenario.name, j, d.min())
                n_hits += 1
        assert n_hits >= len(plan.tolerant_joints) - len(plan.coincident_joints)


def test_audit_edges_use_the_planners_segment_test(paper_a, planar, monkeypatch):
    """The OMPL motion validator certifies edges with certify.segment_free (the planner's
    per-geom bound), which certifies every segment the former whole-robot bisection did at the
    same bisection depth, and more: the stronger bound (a fixed bug: the audit was weaker)."""
    from fttestbed.collision import certify
    from fttestbed.collision.certify import segment_certified, segment_free

    scenario = paper_a[0]
    scene, robot = scenario.scene(), scenario.robot
    R = robot.lipschitz
    depth_max = 1

    def whole_robot(a, b, depth=0):  # the audit's former certified(): whole-robot bound, bisection
        ca, cb = scene.clearance(a), scene.clearance(b)
        if ca < scene.margin or cb < scene.margin:
            return False
        if segment_certified(np.array(float(np.abs(b - a) @ R)), np.array(ca), np.array(cb), scene.margin):
            return True
        if depth >= depth_max:
            return False
        m = 0.5 * (a + b)
        return whole_robot(a, m, depth + 1) and whole_robot(m, b, depth + 1)

    rng = np.random.default_rng(2)
    stronger = 0
    for _ in range(60):
        a = random_configuration(robot, rng)
        b = a + rng.normal(0.0, 0.3, robot.dof)
        old = whole_robot(a, b)
        new = segment_free(scene, a, b, scene.margin, max_depth=depth_max)[0]
        assert new or not old  # never weaker
        stronger += new and not old
    assert stronger > 0  # and strictly stronger on some segments
    calls = []
    real = certify.segment_free

    def counting(*args, **kw):
        calls.append(1)
        return real(*args, **kw)

    monkeypatch.setattr(ao, "segment_free", counting)
    sc, plan = planar
    r = au.audit(sc, plan, instants=2, joints=[2], time_limit=1.0, rng=np.random.default_rng(0))
    assert calls and r.status[0].count("reachable") >= 1
