"""Robot kinematics: FK against independent models, Jacobian, null vector, Lipschitz bound."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import fttestbed as ft



def rot_angle(a: np.ndarray, b: np.ndarray) -> float:
    """Angle of the rotation a b^T [rad], from |a - b|_F = 2 sqrt(2) sin(angle / 2).

    (The trace formula loses half the digits near 0: arccos(1 - 1e-16) ~ 1.5e-8.)
    """
    return float(2.0 * np.arcsin(min(1.0, np.linalg.norm(a - b) / (2.0 * np.sqrt(2.0)))))


# ----------------------------------------------------------------------------- FK
def _rodrigues(axis: np.ndarray, theta: float) -> np.ndarray:
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(theta) * k + (1 - np.cos(theta)) * k @ k


Z, Y = np.array([0.0, 0, 1]), np.array([0.0, 1, 0])
#: PA-10 screw axes (unit axis, point on the axis) at q = 0, from MHI's dimensions.
PA10_SCREWS = [(Z, [0, 0, 0.117]), (Y, [0, 0, 0.315]), (Z, [0, 0, 0.315]), (Y, [0, 0, 0.765]),
               (Z, [0, 0, 0.765]), (Y, [0, 0, 1.265]), (Z, [0, 0, 1.265])]
PA10_TOOL_HOME = np.array([0, 0, 1.565])


def pa10_poe(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tool (position, rotation) by the product of exponentials: no MuJoCo involved."""
    R, p = np.eye(3), np.zeros(3)
    for (axis, point), th in zip(PA10_SCREWS, q):
        Ri = _rodrigues(axis, th)
        pi = np.asarray(point) - Ri @ point  # rotation about a line through `point`
        R, p = R @ Ri, R @ pi + p
    return R @ PA10_TOOL_HOME + p, R


def test_pa10_fk_matches_product_of_exponentials(pa10):
    """MJCF body offsets/axes reproduce the PA-10 geometry (0.315, 0.45, 0.50, 0.30 m).

    The tool frame is identity at q = 0 and every random configuration agrees to 1e-9.
    """
    rng = np.random.default_rng(0)
    for q in np.vstack([np.zeros(7), rng.uniform(-np.pi, np.pi, (250, 7))]):
        pose = pa10.forward(q)
        p, R = pa10_poe(q)
        assert np.linalg.norm(pose.position - p) < 1e-9
        assert rot_angle(pose.rotation, R) < 1e-9


def test_planar3r_fk_closed_form(planar3r):
    """Planar 3R tool = sum of link vectors 1.0, 0.8, 0.6 m in the plane z = 0.1."""
    rng = np.random.default_rng(1)
    for q in rng.uniform(-np.pi, np.pi, (200, 3)):
        c = np.cumsum(q)
        x = 1.0 * np.cos(c[0]) + 0.8 * np.cos(c[1]) + 0.6 * np.cos(c[2])
        y = 1.0 * np.sin(c[0]) + 0.8 * np.sin(c[1]) + 0.6 * np.sin(c[2])
        pose = planar3r.forward(q)
        np.testing.assert_allclose(pose.position, [x, y, 0.1], atol=1e-12)
        assert rot_angle(pose.rotation, Rotation.from_rotvec([0, 0, c[2]]).as_matrix()) < 1e-9


# ------------------------------------------------------------------------ Jacobian
def fd_jacobian(robot: ft.Robot, q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """Central differences of the task: positions, and rotation vectors of R+ R-^T."""
    m = robot.model
    cols = []
    for i in range(robot.dof):
        qs = []
        for sign in (1.0, -1.0):
            qq, v = q.copy(), np.zeros(m.nv)
            v[i] = sign * h
            mujoco.mj_integratePos(m, qq, v, 1.0)
            qs.append(robot.forward(qq))
        plus, minus = qs
        dp = (plus.position - minus.position) / (2 * h)
        dr = Rotation.from_matrix(plus.rotation @ minus.rotation.T).as_rotvec() / (2 * h)
        cols.append({"pose": np.r_[dp, dr], "position": dp, "xy": dp[:2]}[robot.task])
    return np.column_stack(cols)


@pytest.mark.parametrize("name", ["pa10", "planar3r"])
def test_jacobian_matches_finite_differences(name):
    """mj_jacSite rows (linear, then world angular) are the derivative of the task."""
    robot = ft.load_robot(name)
    rng = np.random.default_rng(2)
    for q in rng.uniform(-np.pi, np.pi, (40, robot.dof)):
        J = robot.jacobian(q)
        assert J.shape == (robot.task_dim, robot.dof)
        assert np.abs(J - fd_jacobian(robot, q)).max() < 1e-6


# ---------------------------------------------------------------------- null vector
@pytest.mark.parametrize("name", ["pa10", "planar3r"])
def test_null_vector(name):
    """n spans ker J (self-motion direction): J n = 0, |n| = 1, sign follows the reference."""
    robot = ft.load_robot(name)
    rng = np.random.default_rng(3)
    for q in rng.uniform(-np.pi, np.pi, (100, robot.dof)):
        ref = rng.normal(size=robot.dof)
        n = robot.null_vector(q, reference=ref)
        assert np.linalg.norm(robot.jacobian(q) @ n) < 1e-9
        assert abs(np.linalg.norm(n) - 1.0) < 1e-12
        assert n @ ref >= 0
        np.testing.assert_array_equal(robot.null_vector(q, reference=-ref), -n)
        free = robot.null_vector(q)
        assert free[np.argmax(np.abs(free))] > 0 and abs(abs(free @ n) - 1) < 1e-12


def test_pa10_joint4_never_self_moves(pa10):
    """Paper eq. 14: n_J4 = 0 everywhere (only joint 4 sets the shoulder-wrist distance).

    So the PA-10 is intolerant to a joint-4 failure, while the other six joints do move
    along the self-motion at almost every configuration.
    """
    rng = np.random.default_rng(4)
    N = np.array([pa10.null_vector(q) for q in rng.uniform(-np.pi, np.pi, (200, 7))])
    assert np.abs(N[:, 3]).max() < 1e-9
    moving = (np.abs(N) > 1e-3).mean(axis=0)
    assert np.all(np.delete(moving, 3) >= 0.9), moving


# ------------------------------------------------------------------ Lipschitz bound
@pytest.mark.parametrize("name", ["pa10", "planar3r"])
def test_lipschitz_bounds_every_collision_point(name):
    """|x(q') - x(q)| <= joint_distance(q, q') for points on every collision capsule.

    This is the bound the planner uses to certify a whole segment from sampled clearances,
    so it must hold for surface points (centre, segment ends +- radius), not just origins.
    """
    robot = ft.load_robot(name)
    m = robot.model
    d = mujoco.MjData(m)
    geoms = [g for g in range(m.ngeom) if (m.geom_contype[g] or m.geom_conaffinity[g])]
    rng = np.random.default_rng(5)
    # local points: centre, both segment ends, and random surface points of each capsule
    local = {}
    for g in geoms:
        r, h = m.geom_size[g][:2]
        dirs = rng.normal(size=(16, 3))
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        ends = np.array([[0, 0, -h], [0, 0, h]])
        local[g] = np.vstack([np.zeros(3), ends, ends[rng.integers(0, 2, 16)] + r * dirs])

    def points(q):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        return np.vstack([d.geom_xpos[g] + local[g] @ d.geom_xmat[g].reshape(3, 3).T for g in geoms])

    worst = 0.0
    for _ in range(300):
        q = rng.uniform(-np.pi, np.pi, robot.dof)
        q2 = q + rng.uniform(-0.1, 0.1, robot.dof)
        moved = np.linalg.norm(points(q2) - points(q), axis=1).max()
        bound = robot.joint_distance(q, q2)
        assert moved <= bound + 1e-12
        worst = max(worst, moved / bound)
    assert worst > 0.3  # the bound is not vacuous


# ----------------------------------------------------------------------------- one home per rule
def test_task_kind_is_a_str_enum_that_serializes_as_its_value():
    import json

    from fttestbed.kinematics.task import TASKS, TaskKind

    assert [k.value for k in TaskKind] == ["pose", "position", "xy"]
    assert {k: k.dim for k in TaskKind} == {"pose": 6, "position": 3, "xy": 2} == TASKS
    for name in ("pa10", "planar3r"):
        robot = ft.load_robot(name)
        assert isinstance(robot.task, TaskKind) and robot.task_dim == robot.task.dim
        assert json.dumps({"task": robot.task}) == json.dumps({"task": robot.task.value})
    with pytest.raises(ft.RobotError, match="valid: pose, position, xy"):
        ft.load_robot("pa10", task="orientation")


@pytest.mark.parametrize("name,task", [("pa10", "pose"), ("pa10", "position"), ("planar3r", "xy")])
def test_pose_error_and_task_error_agree(name, task):
    """The (3,) + (3,) pose error (the env's reading) holds the task error's rows, zero where
    the task does not constrain; the batched error equals the single one to rounding."""
    from fttestbed.kinematics.task import pose_error, task_error, task_errors

    robot = ft.load_robot(name, task=task)
    rng = np.random.default_rng(4)
    target = robot.forward(rng.uniform(-2, 2, robot.dof))
    Q = rng.uniform(-2, 2, (5, robot.dof))
    frames = [robot.site_frame(q) for q in Q]
    E = task_errors(robot.task, target.position, target.rotation, np.array([f[0] for f in frames]),
                    np.array([f[1] for f in frames]))
    for q, (p, R), e_batch in zip(Q, frames, E):
        e = task_error(robot.task, target.position, target.rotation, p, R)
        assert np.array_equal(e, robot.task_error(q, target))
        assert np.abs(e - e_batch).max() < 1e-12
        ep, eo = pose_error(robot.task, target.position, target.rotation, p, R)
        assert np.array_equal(np.concatenate([ep, eo])[: len(e)] if task == "pose" else ep[: len(e)], e)
        if task != "pose":
            assert not eo.any()
        if task == "xy":
            assert ep[2] == 0.0
        assert max(robot.pose_errors(q, target)) == pytest.approx(
            max(np.linalg.norm(ep), np.linalg.norm(eo)), abs=1e-15)


def test_wrap_distance_is_the_short_way_round():
    from fttestbed.kinematics.angles import wrap_delta, wrap_distance

    wraps = np.array([True, False, True])
    d = np.array([[3.5 * np.pi, 3.5 * np.pi, -0.2], [0.1, -7.0, 2 * np.pi + 0.3]])
    got = wrap_distance(d, wraps)
    assert np.allclose(got, [[0.5 * np.pi, 3.5 * np.pi, 0.2], [0.1, 7.0, 0.3]], atol=1e-12)
    assert np.allclose(got, np.abs(wrap_delta(d, wraps)), atol=1e-12)
    assert np.all(got[:, wraps] <= np.pi)


def test_within_limits_is_the_one_rule():
    robot = ft.load_robot("panda")  # all 7 limits enforced
    lo, hi = robot.limits[:, 0], robot.limits[:, 1]
    mid = 0.5 * (lo + hi)
    assert robot.within_limits(mid) is True
    assert robot.within_limits(lo) and robot.within_limits(hi)  # closed ranges
    q = mid.copy()
    q[3] = hi[3] + 1e-11
    assert robot.outside_limits(q).tolist() == [False] * 3 + [True] + [False] * 3
    assert robot.within_limits(q) is False and robot.within_limits(q, tol=1e-10) is True
    q[3] = np.nan
    assert robot.within_limits(q) is False
    assert robot.within_limits(np.vstack([mid, q])).tolist() == [True, False]
    free = ft.load_robot("pa10")  # none enforced: everything is inside
    assert free.within_limits(np.full(7, 100.0)) is True and not free.outside_limits(np.full(7, 100.0)).any()
    # IK success uses it: a solution outside the enforced range is not a success
    from fttestbed.kinematics.ik import _solved

    assert _solved(robot, mid, 0.0, 1e-12) and not _solved(robot, q, 0.0, 1e-12)


def test_task_kind_reads_as_its_value_in_messages():
    from fttestbed.kinematics.task import TaskKind

    assert f"{TaskKind.XY!r} {TaskKind.XY} {TaskKind.POSE:>6}" == "'xy' xy   pose"
    assert repr(ft.load_robot("planar3r")) == "Robot('planar3r', dof=3, task='xy')"
