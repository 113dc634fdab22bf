"""Scene collision checks and clearance against an analytic capsule/cylinder-sphere distance."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

import fttestbed as ft
from fttestbed.collision.scene import BATCH_SIZE, SMALL_QUERY, batch_threads
from fttestbed.errors import InputError

OBSTACLE_RADIUS = 0.254 / 2  # the paper's 10 in spheres
#: Box the obstacle centres are drawn from, per robot [m].
WORKSPACE = {"pa10": ([-1, -1, 0], [1, 1, 1.6]), "planar3r": ([-2.4, -2.4, 0.0], [2.4, 2.4, 0.2])}
#: Analytic and MuJoCo answers may disagree this close to a threshold [m].
EDGE = 1e-6


def random_spheres(name: str, rng: np.random.Generator, n: int = 10, clear_base: bool = False) -> list[ft.Sphere]:
    """n paper-sized spheres uniform in the workspace box.

    With ``clear_base``, none within 0.4 m of the PA-10's base/link1 column (z < 0.45 m),
    which every configuration occupies: a sphere there makes every query a collision.
    """
    lo, hi = WORKSPACE[name]
    out = []
    while len(out) < n:
        c = rng.uniform(lo, hi)
        if not (clear_base and np.hypot(c[0], c[1]) < 0.4 and c[2] < 0.45):
            out.append(ft.Sphere(tuple(c), OBSTACLE_RADIUS))
    return out


def capsule_sphere(a: np.ndarray, b: np.ndarray, r: float, c: np.ndarray, rs: float) -> float:
    """Signed distance between the capsule (segment a-b, radius r) and a sphere (c, rs)."""
    ab = b - a
    t = np.clip((c - a) @ ab / (ab @ ab), 0.0, 1.0)
    return float(np.linalg.norm(c - (a + t * ab)) - r - rs)


def cylinder_sphere(p: np.ndarray, R: np.ndarray, r: float, h: float, c: np.ndarray, rs: float) -> float:
    """Signed distance between a cylinder (centre p, axis R[:, 2], radius r, half-height h) and a sphere."""
    loc = R.T @ (c - p)
    dr, dz = np.hypot(loc[0], loc[1]) - r, abs(loc[2]) - h
    outside = np.hypot(max(dr, 0.0), max(dz, 0.0))
    return float((outside if outside > 0 else max(dr, dz)) - rs)


class Analytic:
    """Min signed distance robot-obstacles from the robot model's capsules (and cylinders)."""

    def __init__(self, robot: ft.Robot, spheres: list[ft.Sphere]):
        self.m = robot.model
        self.d = mujoco.MjData(self.m)
        self.geoms = [g for g in range(self.m.ngeom) if self.m.geom_contype[g] or self.m.geom_conaffinity[g]]
        assert self.geoms, "robot has no collision geoms"
        self.spheres = [(np.array(s.center), s.radius) for s in spheres]

    def distance(self, q: np.ndarray) -> float:
        m, d = self.m, self.d
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        best = np.inf
        for g in self.geoms:
            p, R, (r, h, _) = d.geom_xpos[g], d.geom_xmat[g].reshape(3, 3), m.geom_size[g]
            for c, rs in self.spheres:
                if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE:
                    dist = capsule_sphere(p - h * R[:, 2], p + h * R[:, 2], r, c, rs)
                elif m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CYLINDER:
                    dist = cylinder_sphere(p, R, r, h, c, rs)
                else:
                    raise AssertionError(f"no analytic distance for geom type {m.geom_type[g]}")
                best = min(best, dist)
        return best


@pytest.mark.parametrize("name,seed", [("pa10", 10), ("pa10", 11), ("planar3r", 12)])
def test_clearance_and_collision_match_analytic(name, seed):
    """clearance = min analytic distance (1e-6 m); in_collision = (distance < margin).

    Checked for margin 0 and the 0.03 m safety margin (the check model inflates the
    obstacles by the margin), and for the per-call margin override.
    """
    rng = np.random.default_rng(seed)
    robot = ft.load_robot(name)
    spheres = random_spheres(name, rng)
    ref = Analytic(robot, spheres)
    scenes = {mg: ft.Scene(robot, spheres, margin=mg) for mg in (0.0, 0.03)}
    counts = {mg: [0, 0] for mg in scenes}
    for q in rng.uniform(-np.pi, np.pi, (300, robot.dof)):
        dist = ref.distance(q)
        clear = scenes[0.0].clearance(q)
        assert abs(clear - dist) < 1e-6, (q, clear, dist)  # exact at every distance (no cap)
        for mg, scene in scenes.items():
            if abs(dist - mg) < EDGE:
                continue
            expected = dist < mg
            assert scene.in_collision(q) == expected, (mg, q, dist)
            assert scenes[0.0].in_collision(q, margin=mg) == expected, (mg, q, dist)
            counts[mg][expected] += 1
    for mg, (free, hit) in counts.items():  # both outcomes were exercised
        assert free >= 10 and hit >= 10, (mg, free, hit)


def test_batched_queries_equal_single_queries():
    """in_collision_many / clearance_many are row-wise the single queries.

    N = 1237 is not a multiple of the batch size, so the partial last batch is covered.
    """
    rng = np.random.default_rng(20)
    robot = ft.load_robot("pa10")
    scene = ft.Scene(robot, random_spheres("pa10", rng, clear_base=True), margin=0.03)
    Q = rng.uniform(-np.pi, np.pi, (1237, 7))
    assert len(Q) % BATCH_SIZE != 0
    hits = scene.in_collision_many(Q)
    assert hits.dtype == bool and hits.shape == (len(Q),)
    np.testing.assert_array_equal(hits, [scene.in_collision(q) for q in Q])
    assert 0 < hits.sum() < len(Q)
    np.testing.assert_allclose(scene.clearance_many(Q), [scene.clearance(q) for q in Q], rtol=0, atol=1e-12)
    assert scene.in_collision_many(np.zeros((0, 7))).shape == (0,)


def test_small_queries_and_thread_counts_give_the_same_numbers():
    """Queries below SMALL_QUERY rows (one MjData loop) and batches on 1 or 2 threads give the
    batched per-geom clearances bit for bit; a thread count below 1 is refused."""
    rng = np.random.default_rng(21)
    scene = ft.Scene(ft.load_robot("pa10"), random_spheres("pa10", rng, clear_base=True))
    Q = rng.uniform(-np.pi, np.pi, (600, 7))
    full = scene.clearance_geoms(Q)  # batched (600 >= SMALL_QUERY), default threads
    assert np.all(np.isfinite(full))
    for n in (1, 2, SMALL_QUERY - 1):
        np.testing.assert_array_equal(scene.clearance_geoms(Q[:n]), full[:n])
        np.testing.assert_array_equal(scene.clearance_many(Q[:n]), full[:n].min(axis=1))
    assert scene.clearance_geoms(Q[:0]).shape == (0, full.shape[1])
    with batch_threads(1):
        np.testing.assert_array_equal(scene.clearance_geoms(Q), full)
        np.testing.assert_array_equal(scene.in_collision_many(Q[:40]), [scene.in_collision(q) for q in Q[:40]])
    np.testing.assert_array_equal([scene.clearance(q) for q in Q[:SMALL_QUERY]], full[:SMALL_QUERY].min(axis=1))
    with pytest.raises(InputError, match="batch_threads: must be >= 1, got 0"):
        with batch_threads(0):
            pass
    scene.close()


def test_self_collision_and_floor():
    """Self-contacts and the floor count only when switched on (both off in the paper)."""
    robot = ft.load_robot("pa10")
    folded = [np.array([0, 0.3, 0, s * 2.8, 0, 0, 0]) for s in (1, -1)]
    down = np.array([0, 2.0, 0, 1.0, 0, 0, 0])
    plain = ft.Scene(robot)
    selfc = ft.Scene(robot, self_collision=True)
    floor = ft.Scene(robot, floor=True)
    for q in folded:
        assert selfc.in_collision(q) and not plain.in_collision(q)
    for q in (robot.home, np.zeros(7)):  # adjacent links (base/link1, wrist) never count
        assert not selfc.in_collision(q)
    assert floor.in_collision(down) and not plain.in_collision(down)
    assert not floor.in_collision(robot.home)
    np.testing.assert_array_equal(floor.in_collision_many([robot.home, down]), [False, True])
    np.testing.assert_array_equal(selfc.in_collision_many(folded + [robot.home]), [True, True, False])


def test_floor_clearance_and_margin_override():
    """With floor=True the floor is an obstacle for clearance too, the base excepted.

    At ``home`` the lowest moving point is link1's capsule cap (0.117 - 0.09 m up). And a
    per-call margin applies to obstacles and floor alike, with self-contacts still counted.
    """
    robot = ft.load_robot("pa10")
    floor = ft.Scene(robot, floor=True)
    assert floor.clearance(robot.home) == pytest.approx(0.117 - 0.09, abs=1e-9)
    assert floor.clearance_many([robot.home])[0] == pytest.approx(0.117 - 0.09, abs=1e-9)
    rng = np.random.default_rng(30)
    spheres = random_spheres("pa10", rng, clear_base=True)
    wide = ft.Scene(robot, spheres, margin=0.05, self_collision=True, floor=True)
    exact = ft.Scene(robot, spheres, margin=0.0, self_collision=True, floor=True)
    Q = rng.uniform(-np.pi, np.pi, (300, 7))
    np.testing.assert_array_equal([wide.in_collision(q, margin=0.0) for q in Q], exact.in_collision_many(Q))
    assert 0 < exact.in_collision_many(Q).sum() < len(Q)


def test_unnamed_collision_geoms(tmp_path):
    """A user arm whose collision geoms have no names still gets clearance sensors."""
    link = '<geom type="capsule" fromto="0 0 0 1 0 0" size="0.05"/>'
    path = tmp_path / "arm.xml"
    path.write_text(f"""<mujoco><custom><text name="fttestbed.task" data="xy"/></custom><worldbody>
      <body name="link1"><joint name="joint1" axis="0 0 1"/>{link}
        <body name="link2" pos="1 0 0"><joint name="joint2" axis="0 0 1"/>{link}
          <body name="link3" pos="1 0 0"><joint name="joint3" axis="0 0 1"/>{link}
            <site name="tool" pos="1 0 0"/></body></body></body></worldbody></mujoco>""")
    scene = ft.Scene(ft.load_robot(path), [ft.Sphere((1.5, 0.0, 0.3), 0.1)])
    assert scene.nsensor == 3
    assert scene.clearance([0, 0, 0]) == pytest.approx(0.3 - 0.05 - 0.1, abs=1e-9)
    assert not scene.in_collision([0, 0, 0]) and scene.in_collision([0, 0, 0], margin=0.2)


def test_no_obstacles_clearance_is_infinite():
    """A scene without obstacles has clearance +inf (never a finite cap such as 1 m)."""
    robot = ft.load_robot("pa10")
    scene = ft.Scene(robot, [], margin=1.0)
    q = np.zeros(robot.dof)
    assert scene.clearance(q) == math.inf
    assert np.all(scene.clearance_many(np.zeros((3, robot.dof))) == math.inf)
    assert not scene.in_collision(q)


@pytest.mark.parametrize("far", [1.5, 4.0, 12.0])
def test_far_obstacle_clearance_exact(far):
    """Distances beyond 1 m (and beyond any fixed cutoff) are exact: the sensor cutoff is
    derived from the scene's extent. Checked against the analytic capsule distance."""
    robot = ft.load_robot("pa10")
    sphere = ft.Sphere((far, 0.3, 0.6), 0.127)
    ref = Analytic(robot, [sphere])
    scene = ft.Scene(robot, [sphere])
    rng = np.random.default_rng(3)
    Q = rng.uniform(-np.pi, np.pi, (20, robot.dof))
    want = np.array([ref.distance(q) for q in Q])
    assert want.max() > 1.0  # beyond the old 1 m cap
    np.testing.assert_allclose(scene.clearance_many(Q), want, atol=1e-6)
    assert scene.clearance(Q[0]) == pytest.approx(want[0], abs=1e-6)


def test_geom_clearances_is_one_row_of_clearance_geoms():
    """Scene.geom_clearances (one configuration, the audit's edge test) gives the numbers of
    clearance_geoms' row, bit for bit, and its minimum is clearance; a scene without obstacles
    gives +inf for every moving geom."""
    rng = np.random.default_rng(21)
    robot = ft.load_robot("pa10")
    scene = ft.Scene(robot, random_spheres("pa10", rng, clear_base=True), margin=0.03)
    Q = rng.uniform(-np.pi, np.pi, (40, 7))
    with batch_threads(1):
        rows = scene.clearance_geoms(Q)
    for q, row in zip(Q, rows):
        one = scene.geom_clearances(q)
        assert one.shape == (len(scene.geom_lipschitz),) and np.array_equal(one, row)
        assert one.min() == scene.clearance(q)
    empty = ft.Scene(robot, [])
    g = empty.geom_clearances(Q[0])
    assert np.all(np.isinf(g[:-1])) and g.min() == empty.clearance(Q[0])
    with pytest.raises(InputError):
        scene.geom_clearances(np.zeros(6))
