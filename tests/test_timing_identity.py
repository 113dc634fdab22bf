"""Time scaling (fttestbed.sim.timing) after its speed-up: limits hold, endpoints are exact, a
locked coordinate stays constant, the sampling paths agree bit for bit, near-duplicate vertices
merge without a trace, and fixed inputs keep the durations of the reference implementation
(commit 26a7d42; outcome identity on whole campaigns is checked outside the test suite)."""

import numpy as np
import pytest

from fttestbed.sim.timing import MERGE_TOL, time_parameterize

PER_JOINT_V = np.array([1.0, 1.0, 2.0, 2.0, 3.0, 3.0, 3.0])
FIELDS = ("path", "vmax", "amax", "_knots", "_coef", "_s", "_knot_of", "_t", "_sdot", "_sddot")


def _walk(seed: int, n: int = 41, dof: int = 7) -> np.ndarray:
    """(n, dof) [rad] a random walk drifting away from 0 (a curvy planner-like polyline)."""
    rng = np.random.default_rng(seed)
    steps = rng.normal(0.0, 0.05, (n - 1, dof)).cumsum(axis=0) + np.linspace(0.0, 0.8, n - 1)[:, None]
    return np.vstack([np.zeros(dof), steps])


def _bits(a: np.ndarray) -> bytes:
    a = np.asarray(a)
    return a.dtype.str.encode() + str(a.shape).encode() + a.tobytes()


def _same_trajectory(a, b) -> bool:
    scalars = (a.duration, a.start_speed, a.length) == (b.duration, b.start_speed, b.length)
    return scalars and all(_bits(getattr(a, f)) == _bits(getattr(b, f)) for f in FIELDS)


def _locked_walk() -> tuple[np.ndarray, np.ndarray]:
    P = _walk(7)
    P[:, 4] = -0.3
    d0 = P[1] - P[0]
    return P, 0.4 * d0 / np.linalg.norm(d0) + np.array([0.05, -0.05, 0.0, 0.0, 0.0, 0.0, 0.0])


# durations [s], start speeds [rad/s] and grid sizes of the reference implementation
FIXED = {
    "line": (2.5000161521253785, 0.0, 233),
    "walk_locked_start_velocity": (19.16893921846904, 0.2464888123093688, 470),
    "walk_per_joint_limits": (16.564718068189563, 0.0, 470),
    "planar_corner": (3.6820819248162304, 0.0, 152),
}


def _fixed_case(name: str):
    P, sv = _locked_walk()
    if name == "line":
        return time_parameterize(np.array([[0.0] * 7, [1.0, -0.5, 0.3, 0.2, 0.0, 0.1, 2.0]]), 1.0, 2.0)
    if name == "walk_locked_start_velocity":
        return time_parameterize(P, 1.0, 2.0, start_velocity=sv)
    if name == "walk_per_joint_limits":
        return time_parameterize(P, PER_JOINT_V, 2.0 * PER_JOINT_V)
    corner = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.1], [0.5, 0.5, 0.2], [1.0, 0.5, 0.2]])
    return time_parameterize(corner, 1.0, 2.0)


@pytest.mark.parametrize("name", sorted(FIXED))
def test_fixed_inputs_keep_reference_durations(name):
    tr = _fixed_case(name)
    duration, start_speed, grid = FIXED[name]
    assert tr.duration == pytest.approx(duration, abs=1e-12)
    assert tr.start_speed == pytest.approx(start_speed, abs=1e-12)
    assert len(tr._s) - 1 == grid


@pytest.mark.parametrize("seed", range(4))
def test_limits_exact_endpoints_locked_coordinate_and_time_optimal(seed):
    P = _walk(seed)
    P[:, 4] = -0.3  # the locked joint of an escape: must stay exactly constant
    uniform = seed % 2 == 1
    vmax = 1.0 if uniform else PER_JOINT_V
    amax = 2.0 if uniform else 2.0 * PER_JOINT_V
    sv = 0.3 * (P[1] - P[0]) / np.linalg.norm(P[1] - P[0]) if seed >= 2 else None
    tr = time_parameterize(P, vmax, amax, start_velocity=sv)
    t = np.concatenate([np.linspace(0.0, tr.duration, 4001), tr._t])  # the grid: where qdd jumps
    q, qd, qdd = tr.sample(t)
    assert np.all(np.abs(qd) <= np.asarray(vmax) * (1 + 1e-9))
    assert np.all(np.abs(qdd) <= np.asarray(amax) * (1 + 1e-9))
    # time-optimal, not merely safe: some limit is nearly reached
    assert max((np.abs(qd) / vmax).max(), (np.abs(qdd) / amax).max()) > 0.9
    assert np.array_equal(q[0], P[0]) and np.array_equal(q[4000], P[-1]) and not qd[4000].any()
    assert np.all(q[:, 4] == -0.3) and not qd[:, 4].any() and not qdd[:, 4].any()
    if sv is not None:
        assert tr.start_speed > 0.0 and np.allclose(qd[0], tr.start_speed * tr._coef[2, 0])


def test_sample_steps_rows_are_the_scalar_samples_bit_for_bit():
    """simulate reads the nominal state at the lock from sample_steps rows; they must be the
    numbers sample(k dt) gives, and positions must not depend on ``derivatives``."""
    P, sv = _locked_walk()
    tr = time_parameterize(P, 1.0, 2.0, start_velocity=sv)
    dt = 0.002
    n = int(np.ceil(tr.duration / dt)) + 5  # past the end too
    Q, V, A = tr.sample_steps(dt, n)
    Q2, V2, A2 = tr.sample(np.arange(n) * dt)
    assert _bits(Q) == _bits(Q2) and _bits(V) == _bits(V2) and _bits(A) == _bits(A2)
    assert _bits(tr.sample_steps(dt, n, derivatives=False)[0]) == _bits(Q)
    for k in (0, 1, n // 3, n - 6, n - 1):
        q, v, a = tr.sample(k * dt)
        assert _bits(q) == _bits(Q[k]) and _bits(v) == _bits(V[k]) and _bits(a) == _bits(A[k])
    assert np.array_equal(Q[-1], P[-1]) and not V[-1].any() and not A[-1].any()


def test_duplicate_and_near_duplicate_vertices_merge_without_a_trace():
    P, sv = _locked_walk()
    ref = time_parameterize(P, 1.0, 2.0, start_velocity=sv)
    dup = np.insert(P, [3, 3, 20, 35], P[[3, 3, 20, 35]], axis=0)  # exact repeats
    near = np.insert(P, [4, 21], P[[3, 20]] + 0.1 * MERGE_TOL, axis=0)  # within MERGE_TOL of the previous
    for Q in (dup, near):
        assert _same_trajectory(time_parameterize(Q, 1.0, 2.0, start_velocity=sv), ref)
    # a vertex MERGE_TOL away is a real vertex: it stays (and the path still ends exactly)
    far = np.insert(P, 4, P[3] + 2.0 * MERGE_TOL, axis=0)
    tr = time_parameterize(far, 1.0, 2.0)
    assert len(tr.path) == len(P) + 1 and np.array_equal(tr(tr.duration), P[-1])
