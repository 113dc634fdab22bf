"""Self-motion manifolds (paper eq. 1) and the failure-tolerance measures (eqs. 10-13)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import fttestbed as ft
from fttestbed.kinematics.ik import random_configuration
from fttestbed.planning.manifolds import DEFAULT_GAP, SelfMotionManifold, self_motion_manifolds, trace_manifold
from fttestbed.planning.measures import (
    CRITICAL_EXCURSION,
    estimate_robot_measures,
    measures_from_excursion,
    tolerance_measures,
)
from fttestbed.kinematics.angles import TWO_PI

POSE_TOL = 1e-8  # [m] and [rad]
SLACK = 1e-9
N_POSES = 3



@pytest.fixture(scope="module")
def pa10_cases(pa10):
    """[(q, pose, manifolds)] for seeded random reachable poses (FK of random configs)."""
    rng = np.random.default_rng(2024)
    out = []
    for k in range(N_POSES):
        q = random_configuration(pa10, rng)
        pose = pa10.forward(q)
        out.append((q, pose, self_motion_manifolds(pa10, pose, np.random.default_rng(100 + k))))
    return out


@pytest.fixture(scope="module")
def planar_cases(planar3r):
    rng = np.random.default_rng(7)
    out = []
    for k in range(3):
        q = random_configuration(planar3r, rng)
        pose = planar3r.forward(q)
        out.append((q, pose, self_motion_manifolds(planar3r, pose, np.random.default_rng(k))))
    return out


def _check_samples(robot, m: SelfMotionManifold, pose):
    for q in m.loop():
        p, o = robot.pose_errors(q, pose)
        assert p < POSE_TOL and o < POSE_TOL, (p, o)
    steps = np.abs(np.diff(m.loop(), axis=0)).max(axis=1)
    assert steps.max() <= m.gap + SLACK, steps.max()


def _no_backtracking(m: SelfMotionManifold):
    d = np.diff(m.loop(), axis=0)
    if m.closed:  # wrap around: last step followed by the first one
        d = np.vstack([d, d[:1]])
    dots = np.einsum("ij,ij->i", d[:-1], d[1:])
    assert np.all(dots > 0), dots.min()


def _manifold_distance(robot, a: SelfMotionManifold, b: SelfMotionManifold) -> float:
    """Wrap-aware ∞-norm distance between the sample sets of two manifolds [rad]."""
    dist = np.zeros((len(a.configs), len(b.configs)))
    for j in range(robot.dof):
        d = np.abs(b.configs[None, :, j] - a.configs[:, None, j])
        if robot.wraps[j]:
            d %= TWO_PI
            np.minimum(d, TWO_PI - d, out=d)
        np.maximum(dist, d, out=dist)
    return float(dist.min())


# ------------------------------------------------------------------------- PA-10
def test_pa10_samples_on_pose_and_closed(pa10, pa10_cases):
    for _, pose, ms in pa10_cases:
        assert ms
        for m in ms:
            assert m.closed and m.end_reasons == ("closed", "closed")
            assert m.gap == DEFAULT_GAP
            _check_samples(pa10, m, pose)
            _no_backtracking(m)


def test_pa10_joint4_critical(pa10, pa10_cases):
    for _, _, ms in pa10_cases:
        for m in ms:
            assert m.excursion[3] < 1e-9
        meas = tolerance_measures(ms)
        assert meas.tau_min < 1e-9
        assert 4 in meas.critical_joints and meas.critical_joints == (4,)
        others = np.delete(meas.excursion, 3)
        assert np.all(others > 1e-3), others


def test_pa10_eight_disjoint_manifolds(pa10, pa10_cases, capsys):
    counts = []
    for _, _, ms in pa10_cases:
        for a in range(len(ms)):
            for b in range(a + 1, len(ms)):
                gap = max(ms[a].gap, ms[b].gap)
                assert _manifold_distance(pa10, ms[a], ms[b]) > 2 * gap, (a, b)
        counts.append(len(ms))
    with capsys.disabled():
        print(f"\nPA-10 manifold counts per pose: {counts}")
    assert all(c == 8 for c in counts), counts


def test_manifold_through_known_configuration(pa10, pa10_cases):
    for q, _, ms in pa10_cases:
        d = min(m.distance_to(pa10, q) for m in ms)
        assert d <= DEFAULT_GAP + SLACK, d


def test_trace_through_q_contains_q(pa10, pa10_cases):
    q, pose, _ = pa10_cases[0]
    m = trace_manifold(pa10, pose, q)
    assert m.closed
    np.testing.assert_allclose(m.configs[0], q, atol=1e-9)  # q is on the pose: kept as-is
    _check_samples(pa10, m, pose)


def test_determinism(pa10, pa10_cases):
    _, pose, ms = pa10_cases[0]
    again = self_motion_manifolds(pa10, pose, np.random.default_rng(100))
    assert len(again) == len(ms)
    for a, b in zip(ms, again):
        assert np.array_equal(a.configs, b.configs)
        assert np.array_equal(a.wrap, b.wrap)


# ---------------------------------------------------------------------- planar3r
def test_planar3r_manifolds(planar3r, planar_cases):
    for _, pose, ms in planar_cases:
        assert 1 <= len(ms) <= 2, len(ms)
        for m in ms:
            assert m.closed
            _check_samples(planar3r, m, pose)
            _no_backtracking(m)
        for a in range(len(ms)):
            for b in range(a + 1, len(ms)):
                assert _manifold_distance(planar3r, ms[a], ms[b]) > 2 * DEFAULT_GAP


def test_planar3r_known_configuration(planar3r, planar_cases):
    for q, _, ms in planar_cases:
        assert min(m.distance_to(planar3r, q) for m in ms) <= DEFAULT_GAP + SLACK


# ---------------------------------------------------------------------- free arcs
def _body_point(robot, q, body: str) -> np.ndarray:
    d = mujoco.MjData(robot.model)
    d.qpos[:] = q
    mujoco.mj_kinematics(robot.model, d)
    return d.xpos[mujoco.mj_name2id(robot.model, mujoco.mjtObj.mjOBJ_BODY, body)].copy()


def _densify(a: np.ndarray, factor: int = 10) -> np.ndarray:
    t = np.linspace(0.0, 1.0, factor + 1)[:-1]
    pts = a[:-1, None, :] + t[None, :, None] * (a[1:] - a[:-1])[:, None, :]
    return np.vstack([pts.reshape(-1, a.shape[1]), a[-1:]])


def test_free_arcs_no_obstacles_one_arc(pa10, pa10_cases):
    _, _, ms = pa10_cases[0]
    m = ms[0]
    arcs = m.free_arcs(ft.Scene(pa10, [], margin=0.01))
    assert len(arcs) == 1
    np.testing.assert_allclose(arcs[0][0], m.configs[0], atol=1e-12)
    np.testing.assert_allclose(arcs[0][-1], m.closure_point(), atol=1e-12)
    assert len(arcs[0]) >= len(m.loop())


def test_free_arcs_with_obstacle(pa10, pa10_cases):
    _, pose, ms = pa10_cases[0]
    m = ms[0]
    k = len(m.configs) // 3
    centre = _body_point(pa10, m.configs[k], "link4")  # the elbow: it moves along the manifold
    scene = ft.Scene(pa10, [ft.Sphere(tuple(centre), 0.05)], margin=0.01)
    assert scene.clearance(m.configs[k]) < scene.margin  # the obstacle touches the arm there
    arcs = m.free_arcs(scene)
    assert arcs, "expected some free arc"
    total = sum(len(a) for a in arcs)
    assert total < len(m.loop())  # the blocked part is gone
    chord_scene = ft.Scene(pa10, scene.obstacles, margin=0.0)
    for arc in arcs:
        assert len(arc) >= 2
        assert scene.clearance_many(arc).min() >= scene.margin
        assert not chord_scene.in_collision_many(_densify(arc, 10)).any()
        for q in arc:  # refined samples are manifold points too (mod 2 pi)
            p, o = pa10.pose_errors(q, pose)
            assert p < POSE_TOL and o < POSE_TOL
        # no arc contains the blocked sample (wrap-aware)
        d = np.abs(pa10.wrap_delta(arc - m.configs[k])).max(axis=1).min()
        assert d > 0


# ----------------------------------------------------------------------- measures
def test_measures_exact():
    t = measures_from_excursion([1.0, -2.0, 2.0, 4.0])
    assert t.tau_min == 1.0
    assert t.tau_ave == 5.0
    assert t.tau_ratio == 0.25
    assert t.tau_prod == 16.0
    assert t.critical_joints == ()
    z = measures_from_excursion([3.0, 0.0, 4.0])
    assert (z.tau_min, z.tau_ave, z.tau_ratio, z.tau_prod) == (0.0, 5.0, 0.0, 0.0)
    assert z.critical_joints == (2,)
    assert measures_from_excursion([CRITICAL_EXCURSION / 2, 1.0]).critical_joints == (1,)
    with pytest.raises(ft.InputError):
        measures_from_excursion([np.nan, 1.0])


def test_estimate_robot_measures(pa10, planar3r):
    r = estimate_robot_measures(pa10, 5, np.random.default_rng(0), progress=False)
    assert r.samples == 5 and r.critical_joints == (4,)
    r3 = estimate_robot_measures(planar3r, 5, np.random.default_rng(0), progress=False)
    assert r3.samples == 5 and r3.critical_joints == ()


# ------------------------------------------------------------------------- errors
def test_unreachable_pose(pa10):
    with pytest.raises(ft.UnreachableError, match="unreachable"):
        self_motion_manifolds(pa10, ft.Pose(np.array([3.0, 0.0, 0.5])), np.random.default_rng(0))


def test_rng_must_be_generator(pa10, planar3r):
    pose = pa10.forward(pa10.home)
    with pytest.raises(ft.InputError, match="rng"):
        self_motion_manifolds(pa10, pose, 0)
    with pytest.raises(ft.InputError, match="rng"):
        estimate_robot_measures(planar3r, 2, np.random.RandomState(0), progress=False)


def test_free_arcs_many_equals_certification_of_every_sample(pa10):
    """free_arcs_many skips samples whose chords an anchor's clearance certifies; the arcs must be
    those of certified_polyline on all samples with their clearances (the unbatched definition)."""
    from fttestbed.collision.certify import certified_polyline
    from fttestbed.planning.manifolds import _arcs, _project, free_arcs_many

    compared = blocked = 0
    for seed in (1000, 1003, 1011):
        sc = ft.random_scenario(seed)
        ms = self_motion_manifolds(pa10, sc.goal_pose, np.random.default_rng(seed))
        # the scenario's spheres, and small ones on the elbow / wrist at samples of three manifolds
        near = [ft.Sphere(tuple(_body_point(pa10, ms[k].configs[len(ms[k].configs) // 3], body)), 0.05)
                for k, body in ((0, "link4"), (3, "link4"), (5, "link6"))]
        scene = ft.Scene(pa10, list(sc.obstacles) + near, margin=0.01)
        got = free_arcs_many(ms, scene)
        for m, arcs in zip(ms, got):
            P = m.loop()
            ref = _arcs(m, *certified_polyline(scene, P, scene.margin, project=lambda q: _project(pa10, q, m.pose),
                                               max_depth=8), scene.margin)
            assert len(arcs) == len(ref)
            for a, b in zip(arcs, ref):
                assert np.array_equal(a, b)
            compared += 1
            blocked += len(arcs) != 1 or len(arcs[0]) != len(P)  # cut by obstacles or refined
    assert compared >= 24 and blocked >= 3  # obstacles cut or refine some of the manifolds
