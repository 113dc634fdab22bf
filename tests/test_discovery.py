"""Complete discovery of self-motion manifolds and termination of every trace (issues 9, 11).

Independent counts for the PA-10 (an S-R-S arm): the wrist centre w = p - 0.30 m z_tool and
the shoulder s = (0, 0, 0.315) m fix the elbow angle by the law of cosines,
|w - s|^2 = 0.45^2 + 0.50^2 + 2 (0.45)(0.50) cos θ4, so a generic pose has exactly 8 loops:
4 with θ4 = +θ4* and 4 with θ4 = -θ4* (2 shoulder x 2 wrist branches each). Dense IK from
1500 uniform seeds must land only on the discovered manifolds and hit all of them.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

import fttestbed as ft
from fttestbed.kinematics.ik import random_configuration, solve_ik
from fttestbed.planning.manifolds import branch_flips, self_motion_manifolds, trace_manifold
from fttestbed.kinematics.batch import BatchKinematics
from fttestbed.kinematics.ik import solve_ik_batch

DATA = Path(__file__).parent / "data"
GAP = 0.02
SLACK = 1e-9


def _theta4_star(pose: ft.Pose) -> float:
    w = pose.position - 0.30 * pose.rotation[:, 2]
    d = np.linalg.norm(w - np.array([0.0, 0.0, 0.315]))
    return float(np.arccos(np.clip((d * d - 0.45**2 - 0.50**2) / (2 * 0.45 * 0.50), -1.0, 1.0)))


def _pose_cases(pa10):
    """(label, pose): near the shoulder (|w - s| 0.2, 0.3 m), the workspace boundary (elbow almost
    straight), the wrist singularity (θ6 = 0.05 rad) and the shoulder singularity (w near the
    joint-1 axis)."""
    base = np.array([0.3, 0.6, -0.4, 0.0, 0.7, 1.1, -0.5])
    out = []
    for label, d in (("shoulder 0.20 m", 0.20), ("shoulder 0.30 m", 0.30), ("boundary", 0.945)):
        q = base.copy()
        q[3] = np.arccos((d * d - 0.45**2 - 0.50**2) / (2 * 0.45 * 0.50))
        out.append((label, pa10.forward(q)))
    q = base.copy()
    q[3], q[5] = 1.2, 0.05
    out.append(("wrist singular", pa10.forward(q)))
    q = np.array([0.4, 0.5, 0.0, -1.0, 0.3, 0.9, 0.2])  # θ4 = -2 θ2 puts w near the z axis
    q[3] = -np.arcsin(0.45 * np.sin(0.5) / 0.5) - 0.5 + 0.02
    out.append(("shoulder axis", pa10.forward(q)))
    return out


def test_batch_kinematics_matches_mujoco(pa10, planar3r):
    robots = [pa10, planar3r, ft.load_robot("panda"),
              ft.load_robot(str(DATA / "iiwa14.xml"), tool_site="attachment_site")]
    for robot in robots:
        kin = BatchKinematics(robot)
        Q = random_configuration(robot, np.random.default_rng(0), 40) * 1.5
        tgt = robot.forward(random_configuration(robot, np.random.default_rng(1)))
        E, J = kin.error_jacobian(Q, tgt.position, tgt.rotation)
        for k, q in enumerate(Q):
            e, j = robot.task_error_and_jacobian(q, tgt)
            assert np.abs(e - E[k]).max() < 1e-12, robot.name
            assert np.abs(j - J[k]).max() < 1e-12, robot.name


def test_batch_ik_matches_solve_ik(pa10):
    pose = pa10.forward(np.array([0.3, 0.6, -0.4, 1.0, 0.7, 1.1, -0.5]))
    seeds = random_configuration(pa10, np.random.default_rng(3), 6)
    Q, ok, res = solve_ik_batch(BatchKinematics(pa10), pose, seeds)
    for k, s in enumerate(seeds):
        ref = solve_ik(pa10, pose, s)
        assert ok[k] == ref.success
        if ok[k]:
            assert np.abs(pa10.wrap_delta(Q[k] - ref.q)).max() < 1e-6


def test_pa10_flips(pa10):
    exact = [np.flatnonzero(sh).tolist() for sg, sh, ex in branch_flips(pa10) if ex]
    assert exact == [[0, 2], [2, 4], [4, 6]]  # shoulder, elbow, wrist


@pytest.mark.parametrize("case", range(5))
def test_pa10_analytic_count(pa10, case, capsys):
    label, pose = _pose_cases(pa10)[case]
    ms = self_motion_manifolds(pa10, pose, np.random.default_rng(case))
    t4 = _theta4_star(pose)
    th4 = np.array([m.configs[0, 3] for m in ms])
    with capsys.disabled():
        print(f"\n{label}: {len(ms)} manifolds, θ4* = {t4:.4f} rad")
    assert len(ms) == 8, (label, len(ms))
    for m in ms:
        assert m.closed
        assert np.ptp(m.configs[:, 3]) < 1e-8  # joint 4 is constant on each loop
        assert abs(abs(m.configs[0, 3]) - t4) < 1e-7  # the analytic elbow angle, either branch
        steps = np.abs(np.diff(m.loop(), axis=0)).max(axis=1)
        assert steps.max() <= GAP + SLACK
        for q in m.configs[:: max(1, len(m.configs) // 20)]:
            p, o = pa10.pose_errors(q, pose)
            assert p < 1e-9 and o < 1e-9
    assert np.sum(th4 > 0) == 4 and np.sum(th4 < 0) == 4


@pytest.mark.parametrize("case", [0, 3])
def test_dense_ik_finds_nothing_else(pa10, case):
    _, pose = _pose_cases(pa10)[case]
    ms = self_motion_manifolds(pa10, pose, np.random.default_rng(7))
    seeds = random_configuration(pa10, np.random.default_rng(11), 1500)
    Q, ok, _ = solve_ik_batch(BatchKinematics(pa10), pose, seeds)
    sols = Q[ok]
    assert len(sols) > 1000
    hit = set()
    for q in sols:
        d = [m.distance_to(pa10, q) for m in ms]
        assert min(d) <= GAP + SLACK, min(d)
        hit.add(int(np.argmin(d)))
    assert hit == set(range(len(ms)))


def test_discovery_deterministic(pa10):
    _, pose = _pose_cases(pa10)[0]
    a = self_motion_manifolds(pa10, pose, np.random.default_rng(5))
    b = self_motion_manifolds(pa10, pose, np.random.default_rng(5))
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert np.array_equal(x.configs, y.configs) and np.array_equal(x.wrap, y.wrap)


@pytest.mark.parametrize("which", ["iiwa", "panda"])
def test_limits_not_enforced_terminates_in_seconds(which):
    """Issue 9: a limited-range MJCF loaded with joint_limits=False: every hinge wraps, each
    pose's manifolds are loops, found in seconds."""
    if which == "iiwa":
        robot = ft.load_robot(str(DATA / "iiwa14.xml"), tool_site="attachment_site", joint_limits=False)
    else:
        robot = ft.load_robot("panda", joint_limits=False)
    assert robot.wraps.all() and not robot.enforced.any()
    rng = np.random.default_rng(4)
    for k in range(2):
        q = random_configuration(robot, rng)
        pose = robot.forward(q)
        t = time.perf_counter()
        ms = self_motion_manifolds(robot, pose, np.random.default_rng(k))
        assert time.perf_counter() - t < 20.0
        assert min(m.distance_to(robot, q) for m in ms) <= GAP + SLACK
        for m in ms:
            assert "samples" not in m.end_reasons
            assert np.abs(np.diff(m.loop(), axis=0)).max() <= GAP + SLACK


def test_enforced_limits_end_arcs_at_limits():
    robot = ft.load_robot(str(DATA / "iiwa14.xml"), tool_site="attachment_site")
    assert robot.enforced.all()
    q = np.array([0.3, 0.8, -0.4, -1.2, 0.5, 0.9, 0.1])
    ms = self_motion_manifolds(robot, robot.forward(q), np.random.default_rng(0))
    lo, hi = robot.limits[:, 0], robot.limits[:, 1]
    assert any("limit" in m.end_reasons for m in ms)
    for m in ms:
        assert np.all(m.configs >= lo - 1e-12) and np.all(m.configs <= hi + 1e-12)
        assert not m.closed or "limit" not in m.end_reasons


def test_sample_budget_ends_trace(pa10):
    q = np.array([0.3, 0.6, -0.4, 1.0, 0.7, 1.1, -0.5])
    m = trace_manifold(pa10, pa10.forward(q), q, max_samples=30)
    assert m.end_reasons == ("samples", "samples") and not m.closed
    assert len(m.configs) == 61


def _same_manifolds(a, b) -> bool:
    return len(a) == len(b) and all(
        np.array_equal(x.configs, y.configs) and np.array_equal(x.wrap, y.wrap) and x.end_reasons == y.end_reasons
        for x, y in zip(a, b))


@pytest.mark.parametrize("which", ["pa10", "iiwa", "panda"])
def test_lockstep_discovery_equals_serial(pa10, which):
    """self_motion_manifolds_many: the manifolds of each pose bit for bit as discovered one pose
    after the other, and the generator left in the same state (its next draws equal)."""
    if which == "pa10":
        robot, poses = pa10, [p for _, p in _pose_cases(pa10)]
    else:
        robot = (ft.load_robot(str(DATA / "iiwa14.xml"), tool_site="attachment_site") if which == "iiwa"
                 else ft.load_robot("panda", joint_limits=False))
        poses = [robot.forward(q) for q in random_configuration(robot, np.random.default_rng(2), 2)]
    rng_a, rng_b = np.random.default_rng(11), np.random.default_rng(11)
    many = ft.planning.self_motion_manifolds_many(robot, poses, rng_a)
    serial = [self_motion_manifolds(robot, p, rng_b) for p in poses]
    assert all(_same_manifolds(a, b) for a, b in zip(many, serial))
    assert rng_a.uniform() == rng_b.uniform()


def test_lockstep_discovery_names_unreachable_pose(pa10):
    ok = pa10.forward(np.array([0.3, 0.6, -0.4, 1.0, 0.7, 1.1, -0.5]))
    far = ft.Pose(np.array([3.0, 0.0, 0.5]))
    with pytest.raises(ft.UnreachableError, match=r"^start: position \[3\.0, 0\.0, 0\.5\] \[m\] is unreachable"):
        ft.planning.self_motion_manifolds_many(pa10, [ok, far], np.random.default_rng(0), names=["goal", "start"])


def test_batch_ik_is_solve_ik_lane_for_lane():
    """One algorithm: the batched solver takes the same iterations as ``solve_ik`` on every
    lane (same constants, step and success rule), on a limited and an unlimited arm."""
    for name in ("pa10", "panda"):
        robot = ft.load_robot(name)
        rng = np.random.default_rng(11)
        pose = robot.forward(random_configuration(robot, rng))
        seeds = random_configuration(robot, rng, 8)
        Q, ok, res = solve_ik_batch(BatchKinematics(robot), pose, seeds)
        for k, s in enumerate(seeds):
            ref = solve_ik(robot, pose, s)
            assert ok[k] == ref.success and abs(res[k] - ref.residual) < 1e-12
            if ok[k]:
                assert np.abs(robot.wrap_delta(Q[k] - ref.q)).max() < 1e-9


def _iiwa_wide_joint1(lo: float, hi: float) -> ft.Robot:
    """The iiwa 14 with joint 1's enforced range set to [lo, hi] [rad] (the xArm's is +-2 pi)."""
    import mujoco
    from fttestbed.kinematics.robot import Robot
    spec = mujoco.MjSpec.from_file(str(DATA / "iiwa14.xml"))
    spec.joints[0].range = [lo, hi]
    return Robot(spec, "iiwa14", str(DATA / "iiwa14.xml"), tool_site="attachment_site")


def _check_exact_in_limits(robot: ft.Robot, ms) -> None:
    kin = BatchKinematics(robot)
    for m in ms:
        assert robot.within_limits(m.configs, tol=0.0).all()
        p = np.broadcast_to(m.pose.position, (len(m.configs), 3))
        R = np.broadcast_to(m.pose.rotation, (len(m.configs), 3, 3))
        E, _ = kin.error_jacobian(m.configs, p, R)
        assert np.abs(E).max() < 1e-10
        steps = np.abs(np.diff(m.loop(), axis=0)).max(axis=1) if len(m.configs) > 1 else np.zeros(0)
        assert np.all(steps <= GAP * (1 + 1e-9))


def test_clipped_discovery_covers_limited_tracing_iiwa():
    """Discovery with limits off, clipped (issue 22 item 4, S2): every sample exact and inside the
    limits, and every sample that limited tracing from dense in-limit IK solutions reaches lies
    within 2 gaps of a discovered sample (nothing the limited search finds is missed)."""
    robot = ft.load_robot(str(DATA / "iiwa14.xml"), tool_site="attachment_site")
    q = np.array([0.3, 0.8, -0.4, 1.2, 0.5, 0.9, 0.1])
    pose = robot.forward(q)
    ms = self_motion_manifolds(robot, pose, np.random.default_rng(0))
    _check_exact_in_limits(robot, ms)
    assert any("limit" in m.end_reasons for m in ms)
    found = np.vstack([m.configs for m in ms])
    kin = BatchKinematics(robot)
    Q, ok, _ = solve_ik_batch(kin, pose, random_configuration(robot, np.random.default_rng(5), 400))
    sols = Q[ok]
    assert len(sols) > 20
    from fttestbed.planning.manifolds import trace_many
    traced = np.vstack([m.configs for m in trace_many(robot, pose, sols[:40])])
    d = np.abs(traced[:, None, :] - found[None, :, :]).max(axis=2).min(axis=1)
    assert d.max() <= 2 * GAP, d.max()


def test_clip_keeps_two_pi_shifted_copies():
    """A joint whose enforced range is wider than 2 pi: every in-limit 2 pi shift of every sample
    of the unlimited loops is a sample of some clipped arc, and the clipped arcs hold nothing else."""
    from fttestbed.planning.manifolds import clip_to_limits, unlimited_twin
    robot = _iiwa_wide_joint1(-TWO_PI_WIDE, TWO_PI_WIDE)
    twin = unlimited_twin(robot)
    assert twin is not None and not twin.enforced.any() and unlimited_twin(robot) is twin
    pose = robot.forward(np.array([0.3, 0.8, -0.4, 1.2, 0.5, 0.9, 0.1]))
    loops = self_motion_manifolds(twin, pose, np.random.default_rng(1))
    arcs = [a for m in loops for a in clip_to_limits(m, robot)]
    _check_exact_in_limits(robot, arcs)
    clipped = np.vstack([a.configs for a in arcs])
    want = []
    for m in loops:
        for k in range(-3, 4):
            Y = m.configs.copy()
            Y[:, 0] += 2 * np.pi * k
            inside = np.asarray(robot.within_limits(Y, tol=0.0))
            want.append(Y[inside])
    want = np.vstack(want)
    shifted = np.abs(np.abs(want[:, 0]) - np.pi) < np.pi  # θ1 in (-2 pi, 2 pi): copies at two shifts exist
    assert shifted.sum() > 0
    # nearest clipped sample of each wanted one (∞-norm, unwrapped only on joint 1: others wrap on the twin)
    tree_d = np.array([np.abs(robot.wrap_delta(clipped - w)).max(axis=1).min() for w in want[::7]])
    assert tree_d.max() <= GAP, tree_d.max()
    # joint 1 values both below -pi and above +pi appear: the +-2 pi copies
    assert clipped[:, 0].min() < -np.pi and clipped[:, 0].max() > np.pi


TWO_PI_WIDE = 2 * np.pi - 1e-3
