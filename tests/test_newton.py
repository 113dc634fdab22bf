"""kinematics.newton.newton_step: the one (damped) least-squares step, checked against a
finite-difference Jacobian and against the formulas it replaced."""

from __future__ import annotations

import numpy as np
import pytest

from fttestbed.kinematics.ik import newton_project, solve_ik
from fttestbed.kinematics.newton import newton_step
from fttestbed.kinematics.pose import Pose


def _fd_jacobian(robot, q, target, h=1e-6):
    """(task_dim, dof) d(-e)/dq by central differences (all joints are hinges: q + h e_i)."""
    cols = []
    for i in range(robot.dof):
        dq = np.zeros(robot.dof)
        dq[i] = h
        cols.append(-(robot.task_error(q + dq, target) - robot.task_error(q - dq, target)) / (2 * h))
    return np.array(cols).T


@pytest.fixture(scope="module")
def cases(pa10):
    """[(q, target)] with target = FK of a configuration 0.05 rad (∞-norm) away."""
    rng = np.random.default_rng(0)
    out = []
    for _ in range(8):
        q = rng.uniform(-np.pi, np.pi, pa10.dof)
        out.append((q, pa10.forward(q + rng.uniform(-0.05, 0.05, pa10.dof))))
    return out


def test_step_solves_the_linearisation_with_the_fd_jacobian(pa10, cases):
    for q, target in cases:
        e = pa10.task_error(q, target)
        J = _fd_jacobian(pa10, q, target)
        dq = newton_step(pa10.jacobian(q), e)
        assert np.abs(J @ dq - e).max() < 1e-7 * max(1.0, np.abs(dq).max())
        # minimum norm: orthogonal to the null vector
        assert abs(pa10.null_vector(q) @ dq) < 1e-10 * np.linalg.norm(dq) + 1e-14
        # one Newton step squares the error (quadratic convergence)
        e1 = pa10.task_error(q + dq, target)
        assert np.abs(e1).max() < 10 * np.abs(e).max() ** 2


def test_active_joints_mask_and_index_agree_and_hold_the_rest(pa10, cases):
    q, target = cases[0]
    e, J = pa10.task_error_and_jacobian(q, target)
    cols = np.delete(np.arange(pa10.dof), 3)
    mask = np.ones(pa10.dof, dtype=bool)
    mask[3] = False
    a = newton_step(J, e, active=cols)
    b = newton_step(J, e, active=mask)
    np.testing.assert_array_equal(a, b)
    assert a[3] == 0.0
    # without joint 4 (the PA-10's elbow) J_a is rank 5: the least-squares min-norm step
    np.testing.assert_allclose(a[cols], np.linalg.lstsq(J[:, cols], e, rcond=1e-10)[0], atol=1e-9)
    assert np.abs(a).max() < 1.0
    cols = np.delete(np.arange(pa10.dof), 2)
    dq = newton_step(J, e, active=cols)
    assert dq[2] == 0.0
    Jfd = _fd_jacobian(pa10, q, target)
    assert np.abs(Jfd @ dq - e).max() < 1e-7 * max(1.0, np.abs(dq).max())  # 6 x 6 full rank: exact


def test_damping_and_max_step(pa10, cases):
    q, target = cases[1]
    e, J = pa10.task_error_and_jacobian(q, target)
    lam = 0.3
    dq = newton_step(J, e, damping=lam)
    # normal equations of the damped problem: (J^T J + lam^2 I) dq = J^T e
    np.testing.assert_allclose((J.T @ J + lam**2 * np.eye(pa10.dof)) @ dq, J.T @ e, atol=1e-12)
    capped = newton_step(J, e, damping=lam, max_step=0.1 * np.abs(dq).max())
    assert np.abs(capped).max() == pytest.approx(0.1 * np.abs(dq).max(), rel=1e-12)
    np.testing.assert_allclose(capped, 0.1 * dq, rtol=1e-12)
    assert np.array_equal(newton_step(J, e, max_step=1e9), newton_step(J, e))


def test_matches_the_replaced_formulas(pa10, cases):
    for q, target in cases:
        e, J = pa10.task_error_and_jacobian(q, target)
        # manifolds._correct: J^T (J J^T)^-1 e, bit for bit
        np.testing.assert_array_equal(newton_step(J, e), J.T @ np.linalg.solve(J @ J.T, e))
        # solve_ik / best_effort_path: damped, bit for bit
        lam = 1e-2
        np.testing.assert_array_equal(
            newton_step(J, e, damping=lam), J.T @ np.linalg.solve(J @ J.T + lam * lam * np.eye(len(e)), e)
        )
        # newton_project used lstsq on the 6 held-joint columns: same step to rounding
        cols = np.delete(np.arange(pa10.dof), 2)
        old = np.linalg.lstsq(J[:, cols], e, rcond=1e-10)[0]
        new = newton_step(J, e, active=cols)[cols]
        assert np.abs(new - old).max() <= 1e-9 * max(1.0, np.abs(old).max())


def test_singular_falls_back_to_pseudo_inverse():
    J = np.array([[1.0, 0.0, 0.0], [2.0, 0.0, 0.0]])  # rank 1: J J^T singular
    e = np.array([1.0, 2.0])
    dq = newton_step(J, e)
    np.testing.assert_allclose(dq, [1.0, 0.0, 0.0], atol=1e-12)


def test_ik_and_projection_still_converge(pa10, cases):
    for q, target in cases:
        r = solve_ik(pa10, target, q)
        assert r.success and r.residual < 1e-10
        p, res, _ = newton_project(pa10, q, target, fixed=0)
        assert res < 1e-10 and p[0] == q[0]
    assert isinstance(target, Pose)
