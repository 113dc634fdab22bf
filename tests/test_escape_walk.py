"""planning.escape's fast paths give what the direct formulas give, bit for bit: the level-set
walk vs LevelSetTracer on meshes with ties and closed level sets, nearest_first vs nearest,
Newton projections vs the plain loop, and the runtime check's clearance bounds vs the
evaluated clearances."""

from __future__ import annotations

import functools

import mujoco
import numpy as np
import pytest

import fttestbed as ft
from fttestbed.errors import InputError
from fttestbed.kinematics.ik import MAX_STEP, MSG_FIXED, newton_project
from fttestbed.kinematics.newton import newton_step
from fttestbed.kinematics.task import TaskKind
from fttestbed.planning.escape import SURFACE_SLACK_M, LevelSetWalk
from fttestbed.planning.surface import LevelSetTracer, grid_triangles
from fttestbed.resources import SCENARIOS_DIR


class _Robot:
    """joint_distance / lipschitz of a robot, for nearest on synthetic points."""

    def __init__(self, R: np.ndarray):
        self.lipschitz = R

    def joint_distance(self, a, b):
        return np.abs(np.asarray(a) - np.asarray(b)) @ self.lipschitz


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.tobytes() == b.tobytes()  # bits, signed zeros included


@pytest.mark.parametrize("seed", range(2))
def test_walk_is_the_tracer_on_rough_meshes(seed):
    """Quantized random grids (ties, vertex-exact levels, closed loops): the same crossings,
    walks, reached flags and nearest starts as LevelSetTracer."""
    rng = np.random.default_rng(seed)
    K, T, dof = 7, 9, 3
    paths = np.round(rng.uniform(-1.0, 1.0, (K, T, dof)) * 4) / 4  # values on a 0.25 grid
    paths[:, 0] = paths[0, 0]  # the θ_s row: one point
    tracer, walk = LevelSetTracer(paths), LevelSetWalk(LevelSetTracer(paths))
    robot = _Robot(rng.uniform(0.2, 1.0, dof))
    loops = n = 0
    for i in range(dof):
        for c in np.concatenate([np.unique(paths[..., i]), rng.uniform(-1, 1, 4)]):
            old = tracer.start_points(i, float(c))
            ids, pts = walk.start_points(i, float(c))
            assert [e for e, _ in old] == list(zip(walk.E0[ids].tolist(), walk.E1[ids].tolist()))
            assert all(_same(a, b) for (_, a), b in zip(old, pts))
            q = rng.uniform(-1, 1, dof)
            q[i] = c
            near = sorted(range(len(old)), key=lambda k: float(robot.joint_distance(old[k][1], q)))
            assert walk.nearest(robot, ids, pts, q, 4) == [int(ids[k]) for k in near[:4]]
            assert walk.nearest_first(robot, ids, pts, q) == (int(ids[near[0]]) if near else None)
            level = walk.level_set(i, float(c))
            for (edge, _), e in zip(old, ids.tolist()):
                a, b = tracer.trace(i, float(c), edge), walk.trace(i, float(c), e, level)
                assert len(a) == len(b)
                for (pa, fa), (pb, rb) in zip(a, b):
                    assert _same(np.array(pa), pb) and (fa is not None) == rb
                    loops += len(pb) > walk.max_steps  # a closed level set, walked max_steps times
                    n += 1
    assert n > 100 and loops > 10


def test_nearest_first_with_ties():
    """Duplicate crossings at the smallest distance: the first in edge order, as nearest."""
    rng = np.random.default_rng(1)
    robot = _Robot(np.array([0.3, 0.7, 0.2, 0.5]))
    for _ in range(200):
        pts = np.round(rng.uniform(-1, 1, (12, 4)) * 2) / 2
        pts[rng.integers(12, size=4)] = pts[rng.integers(12)]
        ids = np.sort(rng.choice(1000, 12, replace=False))
        q = np.round(rng.uniform(-1, 1, 4) * 2) / 2
        assert LevelSetWalk.nearest_first(robot, ids, pts, q) == LevelSetWalk.nearest(robot, ids, pts, q, 6)[0]


def _reference_step(J, e, active=None, damping=0.0, max_step=None):
    """newton_step's formula written plainly (fancy-indexed columns, |e| recomputed)."""
    Ja = J if active is None else J[:, active]
    A = Ja @ Ja.T
    if damping:
        A = A + damping * damping * np.eye(len(e))
    try:
        da = Ja.T @ np.linalg.solve(A, e)
        singular = not damping and np.abs(Ja @ da - e).max() > 1e-6 * np.abs(e).max()
    except np.linalg.LinAlgError:
        singular = True
    if singular:
        da = np.linalg.lstsq(Ja, e, rcond=1e-10)[0]
    if max_step is not None and np.abs(da).max() > max_step:
        da *= max_step / np.abs(da).max()
    if active is None:
        return da
    dq = np.zeros(J.shape[1])
    dq[active] = da
    return dq


def test_newton_step_bit_for_bit():
    """Every way of naming the active joints, damped or not, singular or not."""
    robot = ft.load_robot("pa10")
    rng = np.random.default_rng(3)
    for k in range(300):
        q = rng.uniform(-2, 2, 7)
        if k % 5 == 0:
            q[[1, 3, 5]] = 0.0  # a singular arm: the lstsq fallback
        e, J = robot.task_error_and_jacobian(q, robot.forward(q + rng.normal(0, 0.1, 7)))
        j = int(rng.integers(7))
        mask = np.arange(7) != j
        for active in (None, mask, np.flatnonzero(mask), [n for n in range(7) if n != j]):
            for damping, max_step in ((0.0, 0.5), (0.0, None), (0.05, 0.02)):
                a = newton_step(J, e, active, damping=damping, max_step=max_step)
                b = _reference_step(J, e, active, damping=damping, max_step=max_step)
                assert _same(a, b)
                if not damping:
                    assert _same(newton_step(J, e, active, max_step=max_step, e_max=float(np.abs(e).max())), b)


def _plain_newton(robot, q, target, tol, max_iter, fixed):
    """newton_project as a plain loop over task_error_and_jacobian and newton_step."""
    q = np.array(q, dtype=float)
    cols = None if fixed is None else np.delete(np.arange(robot.dof), fixed)
    for it in range(max_iter):
        e, J = robot.task_error_and_jacobian(q, target)
        res = float(np.abs(e).max())
        if res < tol:
            return q, res, it
        q += newton_step(J, e, active=cols, max_step=MAX_STEP)
    e, _ = robot.task_error_and_jacobian(q, target)
    return q, float(np.abs(e).max()), max_iter


def _task_reference(robot, q, target):
    """Task error and Jacobian from MuJoCo directly (position rows, then a rotation vector)."""
    m, d = robot.model, mujoco.MjData(robot.model)
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    jp, jr = np.zeros((3, robot.dof)), np.zeros((3, robot.dof))
    mujoco.mj_jacSite(m, d, jp, jr, robot.site_id)
    pos, rot = d.site_xpos[robot.site_id], d.site_xmat[robot.site_id].reshape(3, 3)
    quat, vel = np.empty(4), np.empty(3)
    mujoco.mju_mat2Quat(quat, (target.rotation @ rot.T).ravel())
    mujoco.mju_quat2Vel(vel, quat, 1.0)
    if robot.task == TaskKind.POSE:
        return np.concatenate([target.position - pos, vel]), np.vstack([jp, jr])
    if robot.task == TaskKind.POSITION:
        return target.position - pos, jp
    return target.position[:2] - pos[:2], jp[:2]


@pytest.mark.parametrize("name", ["pa10", "panda", "planar3r"])
def test_newton_and_task_terms_bit_for_bit(name):
    robot = ft.load_robot(name)
    rng = np.random.default_rng(7)
    target = robot.forward(rng.uniform(-1, 1, robot.dof))
    for k in range(40):
        q = rng.uniform(-1.5, 1.5, robot.dof)
        e, J = robot.task_error_and_jacobian(q, target)
        e0, J0 = _task_reference(robot, q, target)
        assert _same(e, e0) and _same(J, J0) and _same(robot.task_error(q, target), e0)
        near = robot.forward(q + rng.normal(0, 0.05, robot.dof))
        fixed = None if k % 3 == 0 else int(rng.integers(robot.dof))
        a = newton_project(robot, q, near, tol=1e-12, max_iter=30, fixed=fixed)
        b = _plain_newton(robot, q, near, 1e-12, 30, fixed)
        assert _same(a[0], b[0]) and a[1:] == b[1:]
    with pytest.raises(InputError) as err:
        newton_project(robot, q, target, fixed=robot.dof)
    assert str(err.value) == MSG_FIXED.format(fixed=robot.dof, name=robot.name, last=robot.dof - 1)


@functools.cache
def _plan(name: str) -> ft.Plan:
    return ft.plan(ft.load_scenario(SCENARIOS_DIR / f"{name}.toml"))


@pytest.fixture(scope="module", params=["paper_a", "panda_a"])
def plan(request):
    return _plan(request.param)


def test_check_bounds_hold(plan):
    """The runtime check's assumptions, evaluated: every sampled surface point keeps
    margin_m - SURFACE_SLACK_M per geom, and the nominal-path bound never exceeds the
    evaluated clearance of configurations near the nominal path."""
    rng = np.random.default_rng(2)
    scene, W = plan.scene, plan.scene.geom_lipschitz
    K, T, dof = plan.surface_paths.shape
    V = plan.surface_paths.reshape(K * T, dof)
    tri = grid_triangles(K, T)[rng.integers(2 * (K - 1) * (T - 1), size=400)]
    b = rng.dirichlet(np.ones(3), size=400)
    S = np.einsum("nk,nkd->nd", b, V[tri])
    assert scene.clearance_geoms(S).min() >= plan.margin_m - SURFACE_SLACK_M
    C = plan.walk.path_clearances(scene, plan.nominal_index)
    P = plan.nominal_path
    Q = P[rng.integers(T, size=200)] + rng.normal(0, 0.02, (200, dof))
    lo = (C[None] - np.abs(P[None] - Q[:, None]) @ W.T).max(axis=1)  # (200, G)
    assert (scene.clearance_geoms(Q) >= lo - 1e-12).all()


def _outcomes(plan, cases):
    out = []
    for j, q in cases:
        try:
            out.append(plan.escape_path(j, q))
        except ft.PlanningError as exc:
            out.append(str(exc))
    return out


def _exact_only(monkeypatch):
    import fttestbed.planning.escape as esc

    exact = esc._check_ends_exact
    monkeypatch.setattr(esc, "_check_ends", lambda plan, line, joint, walked: exact(plan, line, joint))


def test_check_skips_only_what_passes(plan, monkeypatch):
    """Escapes from random configurations near the nominal path (some outside the surface)
    are the same arrays or errors with the exact check always run; whenever the bounds skip
    it, it passes."""
    import fttestbed.planning.escape as esc

    exact = esc._check_ends_exact
    ran = []
    monkeypatch.setattr(esc, "_check_ends_exact", lambda *a: (ran.append(1), exact(*a))[1])
    rng = np.random.default_rng(4)
    T = len(plan.nominal_path)
    cases = [(int(rng.choice(plan.tolerant_joints)),
              plan.nominal_path[rng.integers(T)] + rng.normal(0, 0.01 if n % 2 else 0.1, plan.dof))
             for n in range(80)]
    skipped = 0
    for j, q in cases:
        n0 = len(ran)
        try:
            E = plan.escape_path(j, q)
        except ft.PlanningError:
            continue
        if len(ran) == n0:
            skipped += 1
            exact(plan, E, j)  # raises if the skipped check would have failed
    fast = _outcomes(plan, cases)
    _exact_only(monkeypatch)
    for a, b in zip(fast, _outcomes(plan, cases)):
        assert a == b if isinstance(a, str) else _same(a, b)
    assert skipped > 20 and len(ran) > 0, (skipped, len(ran))


def test_blocked_piece_same_error(monkeypatch):
    """q_now inside an obstacle: the piece to the surface is blocked, with the exact check's
    error (message and clearance) whether or not the bounds are tried first."""
    plan = _plan("panda_a")
    rng = np.random.default_rng(5)
    T = len(plan.nominal_path)
    cases = []
    while len(cases) < 3:
        q = plan.nominal_path[rng.integers(1, T - 1)].copy()
        j = int(rng.choice(plan.tolerant_joints))
        m = int(rng.choice([k for k in range(plan.dof) if k != j - 1]))
        q[m] += rng.uniform(-1.5, 1.5)
        if plan.scene.clearance(q) < 0.0:
            cases.append((j, q))
    fast = _outcomes(plan, cases)
    assert all(isinstance(a, str) and "is not collision free (clearance -" in a for a in fast), fast
    _exact_only(monkeypatch)
    assert _outcomes(plan, cases) == fast


def test_untrusted_surface_always_checked_exactly(monkeypatch, tmp_path):
    """Only a plan whose surface is known certified in its scene may skip the exact check: the
    planner's plan and a plan.json whose content re-certifies do; a plan.json whose surface is
    not certified (loaded with force), or a plan run with --force on another scenario's
    obstacles, run the exact check every time."""
    import dataclasses

    import fttestbed.planning.escape as esc
    from fttestbed.planning.live_plan import Plan

    p = _plan("paper_a")
    assert p.surface_certified
    d = p.to_dict()
    assert Plan.from_dict(d).surface_certified
    path = tmp_path / "plan.json"
    path.write_text(__import__("json").dumps(d))
    assert Plan.load(path).surface_certified
    # a digest proves nothing either way: the content is re-certified (issue 20, item 2)
    altered = dict(d, margin_m=d["margin_m"] * 0.5)  # digest broken, surface certified at half the margin
    assert Plan.from_dict(altered).surface_certified
    uncertified = __import__("json").loads(__import__("json").dumps(d))
    uncertified["measures"]["goal"]["critical_joints"] = []  # disagrees with the excursions: not certified
    with pytest.raises(InputError, match="not certified"):
        Plan.from_dict(uncertified)
    untrusted = Plan.from_dict(uncertified, force=True)
    assert not untrusted.surface_certified
    assert not dataclasses.replace(p, surface_certified=False).surface_certified
    exact = esc._check_ends_exact
    ran = []
    monkeypatch.setattr(esc, "_check_ends_exact", lambda *a: (ran.append(1), exact(*a))[1])
    q = p.nominal_path[len(p.nominal_path) // 2]
    j = p.tolerant_joints[0]
    p.escape_path(j, q)
    assert ran == []  # trusted: the bounds pass, the exact check is skipped
    untrusted.escape_path(j, q)
    assert ran == [1]


def test_forced_plan_on_other_obstacles_is_untrusted(tmp_path):
    """``simulate --plan P --force`` with a scenario whose obstacles differ from P's: the plan
    runs (with a warning) in the scenario's scene, and its surface is not trusted there."""
    import argparse
    import json

    from fttestbed.cli.sim import load_or_plan

    scenario = ft.load_scenario(SCENARIOS_DIR / "paper_a.toml")
    p = ft.plan(scenario).bound(scenario, planner_seed=0)  # what `fttestbed plan` writes
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(p.to_dict()))
    args = argparse.Namespace(scenario=str(SCENARIOS_DIR / "paper_a.toml"), plan=str(path), force=False)
    assert load_or_plan(args)[1].surface_certified
    other = tmp_path / "paper_a_other_spheres.toml"
    other.write_text((SCENARIOS_DIR / "paper_a.toml").read_text().replace("seed = 793", "seed = 794"))
    args.scenario = str(other)
    with pytest.raises(InputError):  # bound to other inputs: refused without --force
        load_or_plan(args)
    args.force = True
    scenario, forced = load_or_plan(args)
    assert scenario.obstacles != p.obstacles
    assert not forced.surface_certified
