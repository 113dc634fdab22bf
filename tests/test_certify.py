"""The certification bound (collision/certify.py) against brute-force densification.

Random PA-10 configurations among random spheres: wherever a certificate says "free with
margin m", densely sampled points of the segment / triangle must keep clearance >= m.
The cases are built right at the bound (weighted length close to what the end clearances
allow), so a wrong constant or a missing term would be caught.
"""

from __future__ import annotations

import numpy as np
import pytest

import fttestbed as ft
from fttestbed.collision.certify import certified_polyline, hull_certified, segment_certified, step_clearances
from fttestbed.planning.surface import certify_triangles

MARGIN = 0.02
DENSE = 64


@pytest.fixture(scope="module")
def scene(pa10):
    rng = np.random.default_rng(11)
    spheres = []
    while len(spheres) < 6:
        d = rng.normal(size=3)
        c = 0.55 * d / np.linalg.norm(d) + np.array([0.0, 0.0, 0.3])
        if c[2] > 0.15:
            spheres.append(ft.Sphere(tuple(c), float(rng.uniform(0.08, 0.14))))
    with ft.Scene(pa10, spheres, margin=MARGIN) as s:
        yield s


def _free_configs(scene, rng, n, slack=0.06):
    """(n, dof) configurations with clearance >= margin + slack, and their clearances."""
    out = []
    while len(out) < n:
        Q = rng.uniform(-np.pi, np.pi, (256, scene.robot.dof))
        c = scene.clearance_many(Q)
        out += list(Q[c >= MARGIN + slack])
    Q = np.array(out[:n])
    return Q, scene.clearance_many(Q)


def _toward(robot, a, budget, rng):
    """A point b with joint_distance(a, b) == budget in a random direction [m]."""
    d = rng.normal(size=robot.dof)
    return a + d * (budget / float(np.abs(d) @ robot.lipschitz))


def test_segment_certificate_holds_on_dense_samples(scene):
    robot = scene.robot
    rng = np.random.default_rng(0)
    A, CA = _free_configs(scene, rng, 60)
    certified = 0
    for a, ca in zip(A, CA):
        # the largest w the bound could accept if c_b were c_a: 2 (c_a - m); go to 0.6-1.0 of it
        b = _toward(robot, a, 2.0 * (ca - MARGIN) * rng.uniform(0.6, 1.0), rng)
        cb = scene.clearance(b)
        w = robot.joint_distance(a, b)
        ok = bool(segment_certified(np.array([w]), np.array([ca]), np.array([cb]), MARGIN)[0])
        assert ok == (ca >= MARGIN and cb >= MARGIN and ca + cb - w >= 2 * MARGIN)
        if ok:
            certified += 1
            s = np.linspace(0.0, 1.0, DENSE)[:, None]
            dense = scene.clearance_many(a + s * (b - a))
            assert dense.min() >= MARGIN, (dense.min(), ca, cb, w)
    assert certified >= 15  # not vacuous


def test_hull_certificate_holds_on_dense_triangle_samples(scene):
    robot = scene.robot
    rng = np.random.default_rng(1)
    A, CA = _free_configs(scene, rng, 40)
    tris, clears = [], []
    for a, ca in zip(A, CA):
        budget = (ca - MARGIN) * rng.uniform(0.7, 1.6)  # some beyond what the bound accepts
        tri = np.array([a, _toward(robot, a, budget, rng), _toward(robot, a, budget, rng)])
        tris.append(tri)
        clears.append(scene.clearance_many(tri))
    P, C = np.array(tris), np.array(clears)
    ok = hull_certified(P, C, robot.lipschitz, MARGIN)
    assert 10 <= ok.sum() < len(ok)
    # barycentric grid
    k = 12
    bary = np.array([(i, j, k - i - j) for i in range(k + 1) for j in range(k + 1 - i)], dtype=float) / k
    for n in np.flatnonzero(ok):
        dense = scene.clearance_many(bary @ P[n])
        assert dense.min() >= MARGIN, (n, dense.min(), C[n])
    # and what it certifies follows the rule: some corner covers the others
    D = np.abs(P[:, :, None] - P[:, None, :]) @ robot.lipschitz
    rule = (C >= MARGIN).all(axis=1) & (C - MARGIN >= D.max(axis=2)).any(axis=1)
    np.testing.assert_array_equal(ok, rule)


def test_certify_triangles_refinement_holds_on_dense_samples(scene):
    """Triangles too big for the bound at their corners get subdivided; what passes is free."""
    robot = scene.robot
    rng = np.random.default_rng(2)
    A, CA = _free_configs(scene, rng, 20)
    V, tris = [], []
    for a, ca in zip(A, CA):
        budget = 1.6 * (ca - MARGIN)  # too long for the corner test alone
        base = len(V)
        V += [a, _toward(robot, a, budget, rng), _toward(robot, a, budget, rng)]
        tris.append([base, base + 1, base + 2])
    V, tris = np.array(V), np.array(tris)
    C = scene.clearance_many(V)
    _, status, spent = certify_triangles(scene, V, C, tris, MARGIN, stop_on_fail=False)
    assert spent > 0 and status.sum() >= 5
    k = 16
    bary = np.array([(i, j, k - i - j) for i in range(k + 1) for j in range(k + 1 - i)], dtype=float) / k
    for n in np.flatnonzero(status):
        assert scene.clearance_many(bary @ V[tris[n]]).min() >= MARGIN


def test_certified_polyline_segments_hold_on_dense_samples(scene):
    robot = scene.robot
    rng = np.random.default_rng(3)
    A, CA = _free_configs(scene, rng, 4)
    for a, ca in zip(A, CA):
        pts = [a]
        for _ in range(5):
            pts.append(_toward(robot, pts[-1], 3.0 * (ca - MARGIN), rng))
        refined, ok, clear = certified_polyline(scene, np.array(pts), MARGIN, max_depth=6)
        assert len(refined) >= len(pts) and len(ok) == len(refined) - 1
        np.testing.assert_array_equal(clear, scene.clearance_many(refined))
        s = np.linspace(0.0, 1.0, 24)[:, None]
        for k in np.flatnonzero(ok):
            seg = refined[k] + s * (refined[k + 1] - refined[k])
            assert scene.clearance_many(seg).min() >= MARGIN


def test_step_clearances_equals_every_row(scene):
    robot = scene.robot
    rng = np.random.default_rng(4)
    a = rng.uniform(-np.pi, np.pi, robot.dof)
    Q = a + np.cumsum(rng.normal(scale=0.01, size=(300, robot.dof)), axis=0)
    c = scene.clearance_many(Q)
    for stride in (1, 8, 31):
        c_min, n_neg, c_last = step_clearances(scene, Q, stride)
        assert c_min == c.min() and n_neg == int((c < 0).sum()) and c_last == c[-1]


def test_per_geom_certificates_hold_and_dominate(scene):
    """Per-geom bound (Scene.clearance_geoms, Scene.geom_lipschitz): every geom's clearance
    column keeps the margin on dense samples of each segment / triangle it certifies, it
    certifies everything the whole-robot bound does, and strictly more at the bound."""
    robot = scene.robot
    W = scene.geom_lipschitz
    assert np.all(W <= robot.lipschitz[None] + 1e-12) and np.all(W[-1] == 0)
    rng = np.random.default_rng(5)
    A, _ = _free_configs(scene, rng, 60)
    CA = scene.clearance_geoms(A)
    np.testing.assert_array_equal(CA.min(axis=1), scene.clearance_many(A))
    extra = 0
    for a, ca in zip(A, CA):
        # 1-3x what the whole-robot bound could accept
        b = _toward(robot, a, 2.0 * (ca.min() - MARGIN) * rng.uniform(1.0, 3.0), rng)
        cb = scene.clearance_geoms(b[None])[0]
        w_g = np.abs(a - b) @ W.T
        ok = bool(segment_certified(w_g[None], ca[None], cb[None], MARGIN)[0])
        old = bool(segment_certified(np.array([robot.joint_distance(a, b)]), np.array([ca.min()]),
                                     np.array([cb.min()]), MARGIN)[0])
        assert ok or not old
        if ok:
            extra += not old
            s = np.linspace(0.0, 1.0, DENSE)[:, None]
            dense = scene.clearance_geoms(a + s * (b - a))
            assert dense.min() >= MARGIN
    assert extra >= 5  # the per-geom bound certifies segments the whole-robot one cannot
    # triangles
    n_ok = 0
    bary = np.array([(i, j) for i in range(9) for j in range(9 - i)], dtype=float) / 8
    bary = np.column_stack([1 - bary.sum(1), bary])
    for a, ca in zip(A[:30], CA[:30]):
        P = np.array([a] + [_toward(robot, a, (ca.min() - MARGIN) * rng.uniform(0.5, 2.0), rng) for _ in range(2)])
        C = scene.clearance_geoms(P)
        if hull_certified(P[None], C[None], W, MARGIN)[0]:
            n_ok += 1
            assert scene.clearance_many(bary @ P).min() >= MARGIN
    assert n_ok >= 5


@pytest.mark.parametrize("depth", [1, 4, 12])
def test_segment_free_is_certified_polylines_verdict(scene, depth):
    """segment_free (the audit's motion-edge test) gives certified_polyline's verdict on a
    two-point polyline (the same per-geom bound and bisection depth), and every segment it
    calls free keeps the margin at dense samples."""
    from fttestbed.collision.certify import segment_free

    rng = np.random.default_rng(5 + depth)
    Q, _ = _free_configs(scene, rng, 40, slack=0.0)
    free = 0
    for a in Q:
        b = a + rng.normal(0.0, 0.35, a.shape)
        got, mids = segment_free(scene, a, b, MARGIN, max_depth=depth)
        want = bool(certified_polyline(scene, np.vstack([a, b]), MARGIN, max_depth=depth)[1].all())
        assert got == want
        assert len(mids) <= 2**depth - 1
        if got:
            free += 1
            s = np.linspace(0.0, 1.0, DENSE)[:, None]
            assert scene.clearance_many(a + s * (b - a)).min() >= MARGIN - 1e-12
    assert 0 < free < len(Q)  # both verdicts occur
