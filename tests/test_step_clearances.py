"""certify.step_clearances against evaluating every row, and the bounds it rests on.

step_clearances skips rows (and, in its last pass, robot-obstacle pairs) whose clearance a
lower bound keeps above the running minimum; its result must still be exactly, bit for bit,
the one of evaluating every row. The sequences are random walks and smooth paths at step
sizes from 1e-5 to 5e-2 rad, in scenes with spheres around the arm (contacts), a floor, and
no obstacles, with known minima below, inside and above the rows' own.
"""

from __future__ import annotations

import numpy as np
import pytest

import fttestbed as ft
from fttestbed.collision.certify import _Rows, _sphere_pair_motion, step_clearances
from fttestbed.errors import InputError


def _spheres(rng, n, centre, spread):
    return [ft.Sphere(tuple(c), float(r)) for c, r in
            zip(rng.normal(centre, spread, (n, 3)), rng.uniform(0.03, 0.15, n))]


@pytest.fixture(scope="module")
def scenes(pa10, planar3r):
    rng = np.random.default_rng(21)
    out = {
        "near": ft.Scene(pa10, _spheres(rng, 6, [0.3, 0.0, 0.6], 0.25)),
        "far": ft.Scene(pa10, _spheres(rng, 4, [0.0, 0.0, 0.5], 0.8)),
        "floor": ft.Scene(pa10, _spheres(rng, 2, [0.3, 0.0, 0.6], 0.25), floor=True),
        "floor_only": ft.Scene(pa10, [], floor=True),
        "empty": ft.Scene(pa10, []),
        "planar": ft.Scene(planar3r, _spheres(rng, 4, [1.0, 0.5, 0.1], [0.8, 0.8, 0.0])),
    }
    yield out
    for s in out.values():
        s.close()


def _sequence(rng, scene, n, step):
    """(n, dof) rows from a random start, half of the time one close to or in contact."""
    dof = scene.robot.dof
    start = rng.uniform(-np.pi, np.pi, (64, dof))
    start = start[np.argmin(scene.clearance_many(start))] if rng.random() < 0.5 else start[0]
    if rng.random() < 0.5:  # a random walk
        return start + np.cumsum(rng.normal(scale=step, size=(n, dof)), axis=0)
    v = np.cumsum(rng.normal(size=(n, dof)), axis=0)  # a smooth path, slowly turning
    v /= np.linalg.norm(v, axis=1, keepdims=True) + 1e-12
    return start + step * np.cumsum(v, axis=0)


@pytest.mark.parametrize("name", ["near", "far", "floor", "floor_only", "empty", "planar"])
def test_step_clearances_equals_every_row(scenes, name):
    scene = scenes[name]
    rng = np.random.default_rng(len(name))
    contacts = 0
    for trial in range(10):
        n = int(rng.choice([1, 2, 3, 5, 17, 40, 150, 400]))
        Q = _sequence(rng, scene, n, float(rng.choice([1e-5, 1e-3, 3e-3, 1e-2, 5e-2])))
        c = scene.clearance_many(Q)
        contacts += int(np.count_nonzero(c < 0))
        fin = c[np.isfinite(c)]
        known = [np.inf, -0.01, 0.0] + ([fin.min() - 0.05, float(np.median(fin)), fin.max() + 1.0, float(fin.min())]
                                         if len(fin) else [])
        for km in known:
            for stride in (1, 3, 16, 31, 1000):
                got = step_clearances(scene, Q, stride, km)
                assert got == (min(km, float(c.min())), int(np.count_nonzero(c < 0)), float(c[-1])), (n, stride, km)
    if name in ("near", "planar"):
        assert contacts > 0  # the sequences do go through obstacles


def test_step_clearances_rejects_no_rows(scenes):
    with pytest.raises(InputError, match="^Q: expected at least one configuration row, got none$"):
        step_clearances(scenes["near"], np.zeros((0, 7)))


def test_step_clearances_rejects_bad_rows(scenes):
    Q = np.zeros((5, 7))
    Q[3, 2] = np.nan
    with pytest.raises(InputError, match=r"^Q: must be finite \(found NaN or inf\)$"):
        step_clearances(scenes["near"], Q)
    with pytest.raises(InputError, match=r"^Q: expected shape \(N, 7\), got \(5, 6\)$"):
        step_clearances(scenes["near"], np.zeros((5, 6)))


@pytest.mark.parametrize("name", ["near", "planar"])
def test_sphere_pair_motion_bounds_every_pair(scenes, name):
    """c_gk(q + d) >= c_gk(q) - B for every sphere-capsule pair, and B is first-order tight:
    for small steps the actual drop reaches > 99 % of B (a missing term would break the first
    assertion, a loose one the second)."""
    scene = scenes[name]
    rng = np.random.default_rng(3)
    dof = scene.robot.dof
    G, K = scene.pair_geometry.segment.shape
    assert scene.pair_geometry.segment.all()
    for scale in (1e-4, 1e-2, 0.3):
        N = 150
        Qs = rng.uniform(-np.pi, np.pi, (N, dof))
        D = rng.normal(scale=scale, size=(N, dof)) * (rng.random((N, dof)) < 0.7)
        rows = _Rows(scene, np.vstack([Qs, Qs + D]))
        rows.evaluate(np.arange(2 * N))
        s = np.repeat(np.arange(N), G * K)
        g = np.tile(np.repeat(np.arange(G), K), N)
        k = np.tile(np.arange(K), N * G)
        B = _sphere_pair_motion(rows, D[s], s, g, k)
        P = rows.pairs.reshape(2 * N, G, K)
        before, after = P[s, g, k], P[N + s, g, k]
        assert np.all(after >= before - B)
        if scale == 1e-4:
            moving = B > 1e-8
            assert np.max((before - after)[moving] / B[moving]) > 0.99


def test_clearance_frames_and_pairs_match_the_sensors(scenes):
    scene = scenes["floor"]
    rng = np.random.default_rng(8)
    Q = rng.uniform(-np.pi, np.pi, (40, 7))
    f = scene.clearance_frames(Q)
    np.testing.assert_array_equal(f.geoms, scene.clearance_geoms(Q))
    G, K = f.pairs.shape[1:]
    row = np.repeat(np.arange(len(Q)), G * K)
    before = (scene.partial_checks, scene.pair_checks)
    got = scene._pair_clearances(Q, row, np.tile(np.repeat(np.arange(G), K), len(Q)), np.tile(np.arange(K), len(Q) * G))
    np.testing.assert_array_equal(got, f.pairs.reshape(-1))
    assert (scene.partial_checks - before[0], scene.pair_checks - before[1]) == (len(Q), len(row))


def test_step_clearances_with_a_sphere_on_a_capsule_axis(pa10):
    """Deep contact: a sphere centred on the tool capsule's axis (no usable normal, the pair
    bound falls back to the Lipschitz one) still gives the every-row result."""
    rng = np.random.default_rng(9)
    q0 = rng.uniform(-np.pi, np.pi, 7)
    probe = ft.Scene(pa10, [ft.Sphere((9.0, 9.0, 9.0), 0.01)])
    centre = probe.clearance_frames(q0[None]).center[0, -1]  # the tool capsule's centre
    with ft.Scene(pa10, [ft.Sphere(tuple(centre), 0.05)]) as scene:
        for step in (1e-6, 1e-4, 1e-2):
            Q = q0 + np.cumsum(rng.normal(scale=step, size=(60, 7)), axis=0)
            Q[0] = q0
            c = scene.clearance_many(Q)
            assert c[0] < 0
            for stride in (1, 16, 64):
                got = step_clearances(scene, Q, stride)
                assert got == (float(c.min()), int(np.count_nonzero(c < 0)), float(c[-1]))
