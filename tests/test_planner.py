"""Failure-tolerant planner: monotonic families, shipped and random plans, escapes, errors.

Every shipped scenario is planned once per session (module-scoped fixture); the surfaces
are then re-checked independently of the planner's certification: margin 0, paths and
triangles densified 10x, plain collision checks (Scene.in_collision_many).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import fttestbed as ft
from fttestbed.planning import monotonic as mono
from fttestbed.planning.planner import MSG_NO_FREE_GOAL, Plan, plan
from fttestbed.scenario.format import load_scenario, scenario_from_dict
from fttestbed.scenario.random import random_scenario
from fttestbed.collision.scene import Scene
from fttestbed.planning.surface import grid_triangles

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
SHIPPED = ["paper_a", "paper_b", "paper_c", "planar3r_a", "planar3r_b"]
#: random_scenario seeds tried; seeds that raise PlanningError are skipped, >= 1 must plan.
RANDOM_SEEDS = [9, 30]
DENSITY = 10


# ----------------------------------------------------------------------------- helpers
def _plan_or_none(seed: int):
    try:
        return plan(random_scenario(seed))
    except ft.PlanningError:
        return None


@pytest.fixture(scope="module")
def shipped_plans() -> dict[str, Plan]:
    return {name: plan(load_scenario(SCENARIOS / f"{name}.toml")) for name in SHIPPED}


@pytest.fixture(scope="module")
def random_plans() -> dict[str, Plan]:
    out = {f"random_{s}": _plan_or_none(s) for s in RANDOM_SEEDS}
    out = {k: v for k, v in out.items() if v is not None}
    assert out, f"none of random_scenario({RANDOM_SEEDS}) planned"
    return out


@pytest.fixture(scope="module")
def all_plans(shipped_plans, random_plans) -> dict[str, Plan]:
    return {**shipped_plans, **random_plans}


def zero_margin_scene(p: Plan) -> Scene:
    s = p.scene
    return Scene(p.robot, s.obstacles, margin=0.0, self_collision=s.self_collision, floor=s.floor)


def densify_polyline(P: np.ndarray, n: int = DENSITY) -> np.ndarray:
    """(n (N-1) + 1, dof) linear interpolation with n pieces per segment."""
    s = np.arange(n) / n
    seg = P[:-1, None, :] + s[None, :, None] * (P[1:] - P[:-1])[:, None, :]
    return np.vstack([seg.reshape(-1, P.shape[1]), P[-1:]])


def barycentric_samples(V: np.ndarray, tris: np.ndarray, n: int = DENSITY) -> np.ndarray:
    """Samples a + (i/n)(b - a) + (j/n)(c - a), i + j <= n, of every triangle."""
    ij = np.array([(i, j) for i in range(n + 1) for j in range(n + 1 - i)], dtype=float) / n
    A, B, C = V[tris[:, 0]], V[tris[:, 1]], V[tris[:, 2]]
    S = A[:, None] + ij[None, :, :1] * (B - A)[:, None] + ij[None, :, 1:] * (C - A)[:, None]
    return S.reshape(-1, V.shape[1])


def interp_gamma(p: Plan, u: float) -> np.ndarray:
    return np.array([np.interp(u, p.gamma_u, p.gamma_g[:, i]) for i in range(p.dof)])


def surface_points(p: Plan, rng: np.random.Generator, n: int) -> list[np.ndarray]:
    """Random points on paths (random t) and on connections between neighbouring paths."""
    P = p.surface_paths
    K, T, _ = P.shape
    out = []
    for m in range(n):
        k = int(rng.integers(0, K))
        j = int(rng.integers(1, T - 1))
        s = float(rng.uniform())
        if m % 2 == 0 or K < 2:  # on a path, between samples j and j + 1
            out.append(P[k, j] + s * (P[k, j + 1] - P[k, j]))
        else:  # on the straight connection between paths k and k + 1 at sample j
            k = min(k, K - 2)
            out.append(P[k, j] + s * (P[k + 1, j] - P[k, j]))
    return out


def surface_edge_bound(p: Plan) -> float:
    """Longest ∞-norm edge of the surface's triangles (along, across, diagonal)."""
    P = p.surface_paths
    return float(max(np.abs(np.diff(P, axis=1)).max(), np.abs(np.diff(P, axis=0)).max(),
                     np.abs(P[1:, 1:] - P[:-1, :-1]).max()))


def assert_free_polyline(scene0: Scene, line: np.ndarray, what: str, n: int = DENSITY) -> None:
    D = densify_polyline(line, n)
    hit = scene0.in_collision_many(D)
    assert not hit.any(), f"{what}: {int(hit.sum())} of {len(D)} densified points collide"


# ----------------------------------------------------------------------------- monotonic
def _derivative(C: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(T, dof) p'(t)."""
    return C[None, :, 1] + 2 * C[None, :, 2] * t[:, None] + 3 * C[None, :, 3] * t[:, None] ** 2


T_FINE = np.linspace(0.0, 1.0, 2001)


def _check_family(C, ts, tg):
    P = mono.evaluate(C, np.array([0.0, 1.0]))
    np.testing.assert_allclose(P[0], ts, atol=1e-12)
    np.testing.assert_allclose(P[1], tg, atol=1e-12)
    assert mono.is_monotonic(C).all()
    d = _derivative(C, T_FINE) * np.sign(tg - ts)[None]
    assert (d >= -1e-9).all()


def test_monotonic_families_inside_ranges():
    rng = np.random.default_rng(1)
    for _ in range(200):
        n = 7
        ts, tg = rng.uniform(-3, 3, n), rng.uniform(-3, 3, n)
        d = np.abs(tg - ts)
        _check_family(mono.linear_coeffs(ts, tg), ts, tg)
        _check_family(mono.quadratic_coeffs(ts, tg, rng.uniform(-1, 1, n) * d), ts, tg)
        _check_family(mono.quadratic_coeffs(ts, tg, np.where(rng.uniform(size=n) < 0.5, d, -d)), ts, tg)
        a = np.tan(rng.uniform(-np.pi / 2 + 0.05, np.pi / 2 - 0.05, n))
        b = np.tan(rng.uniform(0, np.pi / 2 - 0.05, n))
        _check_family(mono.cubic1_coeffs(ts, tg, a, b), ts, tg)
        for t1, t2 in ((-rng.exponential(1, n), -rng.exponential(1, n)),
                       (-rng.exponential(1, n), 1 + rng.exponential(1, n)),
                       (1 + rng.exponential(1, n), 1 + rng.exponential(1, n))):
            _check_family(mono.cubic2_coeffs(ts, tg, t1, t2), ts, tg)
        _check_family(mono.random_quadratic(ts, tg, rng), ts, tg)
        _check_family(mono.random_cubic(ts, tg, rng), ts, tg)


def _sign_change(C: np.ndarray) -> np.ndarray:
    d = _derivative(C, T_FINE[1:-1])
    return (d > 1e-9).any(axis=0) & (d < -1e-9).any(axis=0)


def test_monotonic_families_outside_ranges():
    rng = np.random.default_rng(2)
    for _ in range(200):
        n = 7
        ts = rng.uniform(-3, 3, n)
        tg = ts + rng.choice([-1, 1], n) * rng.uniform(0.1, 3, n)
        d = np.abs(tg - ts)
        # quadratic: |α| > |Δ|
        alpha = rng.choice([-1, 1], n) * d * rng.uniform(1.05, 4.0, n)
        C = mono.quadratic_coeffs(ts, tg, alpha)
        assert not mono.is_monotonic(C).any()
        assert _sign_change(C).all()
        # cubic eq. 9 with a root t1 inside (0, 1), the other outside
        t1 = rng.uniform(0.05, 0.95, n)
        t2 = np.where(rng.uniform(size=n) < 0.5, -rng.exponential(1, n) - 0.01, 1.01 + rng.exponential(1, n))
        C = mono.cubic2_coeffs(ts, tg, t1, t2)
        np.testing.assert_allclose(mono.evaluate(C, np.array([0.0, 1.0])), np.stack([ts, tg]), atol=1e-9)
        assert not mono.is_monotonic(C).any()
        assert _sign_change(C).all()


# ----------------------------------------------------------------------------- plans
def test_shipped_and_random_plans_exist(all_plans):
    assert set(SHIPPED) <= set(all_plans)
    for name, p in all_plans.items():
        assert p.surface_paths.ndim == 3 and p.surface_paths.shape[0] >= 2, name


def test_theta_s_on_start_and_pinned(all_plans):
    for name, p in all_plans.items():
        pe, oe = p.robot.pose_errors(p.theta_s, p.start_pose)
        assert pe < 1e-8 and oe < 1e-8, (name, pe, oe)
    for name in SHIPPED:
        p = all_plans[name]
        sc = load_scenario(SCENARIOS / f"{name}.toml")
        d = p.robot.wrap_delta(p.theta_s - sc.start_config)
        assert np.abs(d).max() < 1e-12, name


def test_gamma_g_on_goal(all_plans):
    for name, p in all_plans.items():
        errs = np.array([p.robot.pose_errors(q, p.goal_pose) for q in p.gamma_g])
        assert errs.max() < 1e-8, (name, errs.max(axis=0))
        assert p.gamma_u[0] == 0.0 and p.gamma_u[-1] == 1.0, name
        assert (np.diff(p.gamma_u) > 0).all(), name


def test_paths_monotonic_and_end_points(all_plans):
    for name, p in all_plans.items():
        P = p.surface_paths
        for k in range(len(P)):
            d = np.diff(P[k], axis=0)
            for i in range(p.dof):
                assert (d[:, i] >= -1e-12).all() or (d[:, i] <= 1e-12).all(), (name, k, i)
            np.testing.assert_array_equal(P[k, 0], p.theta_s)
            np.testing.assert_allclose(P[k, -1], interp_gamma(p, p.surface_u[k]), atol=1e-9, err_msg=name)
            pe, oe = p.robot.pose_errors(P[k, -1], p.goal_pose)
            assert pe < 1e-8 and oe < 1e-8, (name, k)


def test_hyperplane_hits_consistent(all_plans):
    for name, p in all_plans.items():
        for j in p.critical_joints:
            assert p.hyperplane_hits[j - 1] is None, (name, j)
        tol_hits = []
        for j in p.tolerant_joints:
            h = p.hyperplane_hits[j - 1]
            assert h is not None and 0.0 <= h <= 1.0, (name, j, h)
            tol_hits.append(h)
            if j in p.coincident_joints:
                continue
            th = np.interp(h, p.gamma_u, p.gamma_g[:, j - 1])
            assert abs(th - p.theta_s[j - 1]) < 1e-6, (name, j, th, p.theta_s[j - 1])
        assert min(tol_hits) == 0.0 and max(tol_hits) == 1.0, (name, tol_hits)
        if p.robot.name == "pa10":
            assert 4 in p.critical_joints, name
            assert p.hyperplane_hits[3] is None


@pytest.mark.parametrize("name", SHIPPED + [f"random_{s}" for s in RANDOM_SEEDS])
def test_surface_collision_free_independent(name, all_plans):
    if name not in all_plans:
        pytest.skip(f"{name} did not plan")
    p = all_plans[name]
    scene0 = zero_margin_scene(p)
    P = p.surface_paths
    K, T, dof = P.shape
    paths = np.vstack([densify_polyline(P[k]) for k in range(K)])
    tris = barycentric_samples(P.reshape(K * T, dof), grid_triangles(K, T))
    Q = np.vstack([paths, tris])
    hit = scene0.in_collision_many(Q)
    assert not hit.any(), f"{name}: {int(hit.sum())} of {len(Q)} surface samples collide"


# ----------------------------------------------------------------------------- escapes
def _check_escape(p: Plan, scene0: Scene, joint: int, q: np.ndarray, what: str) -> np.ndarray:
    i = joint - 1
    E = p.escape_path(joint, q)
    assert np.abs(E[:, i] - q[i]).max() < 1e-9, what
    np.testing.assert_allclose(E[0], q, atol=1e-12, err_msg=what)
    pe, oe = p.robot.pose_errors(E[-1], p.goal_pose)
    assert pe < 1e-6 and oe < 1e-6, (what, pe, oe)
    steps = np.abs(np.diff(E, axis=0)).max(axis=1)
    # on-surface pieces cross one triangle each: no longer than the surface's longest edge
    assert len(steps) == 0 or steps[1:-1].max(initial=0.0) <= surface_edge_bound(p) + 1e-9, (what, steps.max())
    # the runtime pieces (arm -> surface, 6-DOF goal correction): short now that escapes start at the nearest
    # crossing on any mesh edge
    assert steps.max(initial=0.0) < 0.05, (what, steps.max())
    assert_free_polyline(scene0, E, what, n=max(DENSITY, int(np.ceil(steps.max(initial=0.0) / 0.005))))
    return E


@pytest.mark.parametrize("name", SHIPPED)
def test_escape_paths(name, all_plans):
    p = all_plans[name]
    scene0 = zero_margin_scene(p)
    rng = np.random.default_rng(3)
    pts = surface_points(p, rng, 8)
    for n, q in enumerate(pts):
        joint = int(rng.choice(p.tolerant_joints))
        _check_escape(p, scene0, joint, q, f"{name} point {n} joint {joint}")


def test_escape_at_theta_s_reaches_hit(all_plans):
    for name in ("paper_a", "paper_b", "planar3r_a"):
        p = all_plans[name]
        scene0 = zero_margin_scene(p)
        for joint in p.tolerant_joints:
            E = _check_escape(p, scene0, joint, p.theta_s.copy(), f"{name} θ_s joint {joint}")
            assert abs(E[-1, joint - 1] - p.theta_s[joint - 1]) < 1e-9
            # it is the hit path: it ends at γ_g(u) with u = the hyperplane hit
            hit = interp_gamma(p, p.hyperplane_hits[joint - 1])
            np.testing.assert_allclose(E[-1], hit, atol=1e-6, err_msg=f"{name} joint {joint}")


def test_escape_critical_joint_raises(all_plans):
    p = all_plans["paper_a"]
    with pytest.raises(ft.PlanningError, match="critical"):
        p.escape_path(4, p.theta_s)


# ----------------------------------------------------------------------------- I/O
def test_save_load_round_trip(all_plans, tmp_path):
    p = all_plans["paper_c"]
    f = tmp_path / "plan.json"
    p.save(f)
    q = Plan.load(f)
    for attr in ("theta_s", "gamma_g", "gamma_u", "surface_u", "surface_paths"):
        np.testing.assert_array_equal(getattr(q, attr), getattr(p, attr), err_msg=attr)
    assert q.hyperplane_hits == p.hyperplane_hits
    assert q.critical_joints == p.critical_joints and q.tolerant_joints == p.tolerant_joints
    assert q.nominal_index == p.nominal_index
    assert np.allclose(q.goal_pose.position, p.goal_pose.position, atol=0)
    rng = np.random.default_rng(5)
    for qq in surface_points(p, rng, 2):
        j = int(rng.choice(p.tolerant_joints))
        np.testing.assert_array_equal(q.escape_path(j, qq), p.escape_path(j, qq))


# ----------------------------------------------------------------------------- errors
def _pa10_dict(**kw) -> dict:
    d = {
        "name": "t",
        "robot": "pa10",
        "start": {"configuration_deg": [-11.5, 75.1, 43.8, -49.2, 46.8, -117.9, 27.4]},
        "goal": {"position": [0.3, -0.4, 0.45], "euler_zxz_deg": [-120.0, 160.0, 10.0]},
    }
    d.update(kw)
    return d


def _write(tmp_path: Path, text: str) -> Path:
    f = tmp_path / "s.toml"
    f.write_text(text)
    return f


def test_unreachable_goal(tmp_path):
    f = _write(tmp_path, """robot = "pa10"
[start]
configuration_deg = [-11.5, 75.1, 43.8, -49.2, 46.8, -117.9, 27.4]
[goal]
position = [3, 0, 0.5]
euler_zxz_deg = [0, 180, 0]
""")
    with pytest.raises((ft.UnreachableError, ft.PlanningError)) as ei:
        plan(load_scenario(f))
    assert "goal" in str(ei.value)


def test_obstacle_blocks_all_of_goal_manifold(tmp_path):
    # a sphere 5 mm below the goal tool point (a sphere containing it is refused at load):
    # every configuration on M_g has its last link closer than the 0.02 m margin
    f = _write(tmp_path, """robot = "pa10"
[start]
configuration_deg = [-11.5, 75.1, 43.8, -49.2, 46.8, -117.9, 27.4]
[goal]
position = [-0.3, 0.4, 0.5]
euler_zxz_deg = [0, 180, 0]
[[obstacles]]
center = [-0.3, 0.4, 0.415]
radius = 0.08
[planner]
margin_m = 0.02
""")
    with pytest.raises(ft.PlanningError) as ei:
        plan(load_scenario(f))
    assert str(ei.value) == f"{f}: {MSG_NO_FREE_GOAL}"  # a file scenario's errors start with its path


def test_pinned_start_touching_obstacle(tmp_path):
    sc = load_scenario(SCENARIOS / "planar3r_a.toml")
    tool = sc.robot.forward(sc.start_config).position
    touching = ft.Sphere(tuple(tool), 0.1)
    d = {"robot": "planar3r", "start": {"configuration_deg": np.degrees(sc.start_config).tolist()},
         "goal": {"position": sc.goal_pose.position[:2].tolist()},
         "obstacles": [{"center": list(touching.center), "radius": 0.1}]}
    with pytest.raises(ft.ScenarioError, match="start"):
        scenario_from_dict(d)
    # bypassing the loader, the planner itself refuses
    bad = dataclasses.replace(sc, obstacles=sc.obstacles + (touching,))
    with pytest.raises(ft.PlanningError, match="start"):
        plan(bad)


# ----------------------------------------------------------------------------- determinism
def test_deterministic(shipped_plans):
    a = shipped_plans["planar3r_b"]
    b = plan(load_scenario(SCENARIOS / "planar3r_b.toml"))
    np.testing.assert_array_equal(a.theta_s, b.theta_s)
    np.testing.assert_array_equal(a.surface_paths, b.surface_paths)
    c = plan(load_scenario(SCENARIOS / "paper_c.toml"))
    np.testing.assert_array_equal(shipped_plans["paper_c"].theta_s, c.theta_s)
    np.testing.assert_array_equal(shipped_plans["paper_c"].surface_paths, c.surface_paths)


def test_default_scenario_is_paper_a():
    a = load_scenario(SCENARIOS / "paper_a.toml")
    d = load_scenario(SCENARIOS / "default.toml")
    assert dataclasses.replace(d, name=a.name, path=a.path).isclose(a)


def test_no_obstacles_large_margin_plans_quickly():
    """Issue 10 item 5: with no obstacles, clearance is +inf, so even margin_m = 1.0 plans
    (v0.1.0 capped clearance at 1 m and answered "obstacles block all of M_g" after 37 s)."""
    import time

    sc = load_scenario(SCENARIOS / "paper_a.toml")
    d = sc.to_dict()
    d.pop("obstacles_random", None)
    d["obstacles"] = []
    d["planner"] = {**d.get("planner", {}), "margin_m": 1.0}
    sc1 = scenario_from_dict(d, where="no_obstacles")
    assert sc1.scene().clearance(sc1.start_config) == np.inf
    t0 = time.perf_counter()
    p = plan(sc1)
    assert time.perf_counter() - t0 < 10.0
    assert p.margin_m == 1.0 and len(p.obstacles) == 0
    assert p.tolerant_joints == (1, 2, 3, 5, 6, 7)
