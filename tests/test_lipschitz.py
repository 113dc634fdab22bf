"""The chain bounds Robot.lipschitz and Scene.geom_lipschitz hold on every model shape.

They bound the distance from joint i's anchor to any point of a geom the joint carries (the
Lipschitz certificate and the per-pair bound of ``step_clearances`` rest on it). Checked at
random configurations on the bundled arms and on a model with several hinge joints per body,
anchors off the body origins, where an earlier joint's anchor also sees the later joints'
frame shifts.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

import fttestbed as ft
from fttestbed.errors import RobotError
from fttestbed.kinematics.robot import MSG_SLIDE_TRAVEL

DATA = Path(__file__).parent / "data"
MODELS = [DATA / "multi_joint_bodies.xml", "pa10", "panda", "planar3r"]


def _robot(ref) -> ft.Robot:
    task = "position" if isinstance(ref, Path) else None
    return ft.load_robot(str(ref), task=task) if task else ft.load_robot(ref)


@pytest.mark.parametrize("ref", MODELS, ids=lambda r: Path(str(r)).stem)
def test_anchor_to_geom_distance_within_bound(ref) -> None:
    robot = _robot(ref)
    scene = ft.Scene(robot, [ft.Sphere((9.0, 9.0, 9.0), 0.01)])
    m, d = scene._dist_model, scene._dist_data
    W = scene.geom_lipschitz  # (G + 1, dof), last row: the geoms fixed to the world
    R = robot.lipschitz
    geoms = scene._dist_geom_ids
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(300):
        d.qpos[:] = rng.uniform(-np.pi, np.pi, robot.dof)
        mujoco.mj_kinematics(m, d)
        for row, g in enumerate(geoms):
            reach = np.linalg.norm(d.geom_xpos[g] - d.xanchor[: robot.dof], axis=1) + m.geom_rbound[g]
            carried = W[row] > 0
            assert np.all(reach[carried] <= W[row, carried] + 1e-12)
            assert np.all(reach[carried] <= R[carried] + 1e-12)
            worst = max(worst, float((reach[carried] / W[row, carried]).max()))
    assert worst > 0.5  # the bound is not vacuous


def test_multi_joint_body_step_clearances_exact() -> None:
    """The reviewer's case: joint 3 of a three-hinge body sweeps a capsule toward a sphere; the
    smallest clearance and the contact count equal those of evaluating every row."""
    from fttestbed.collision.certify import step_clearances

    robot = _robot(DATA / "multi_joint_bodies.xml")
    q = np.array([0.3, -1.2, 2.0, 0.7, -0.4])
    probe = ft.Scene(robot, [ft.Sphere((9.0, 9.0, 9.0), 0.01)])
    m, d = probe._dist_model, probe._dist_data
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    g = probe._dist_geom_ids[1]
    x, z = d.geom_xpos[g], d.geom_xmat[g].reshape(3, 3)[:, 2]
    tip = x + m.geom_size[g, 1] * z
    vel = np.cross(d.xaxis[2], tip - d.xanchor[2])  # where joint 3 moves the capsule tip
    n = vel / np.linalg.norm(vel)
    centre = tip + n * (m.geom_size[g, 0] + 0.005 + 0.05)
    with ft.Scene(robot, [ft.Sphere(tuple(centre), 0.05)]) as scene:
        Q = q + np.outer(np.linspace(0.0, 0.05, 400), np.eye(robot.dof)[2])
        every = scene.clearance_many(Q)
        got = step_clearances(scene, Q)
        assert int((every < 0).sum()) > 0  # the sweep does reach the sphere
        assert got == (float(every.min()), int((every < 0).sum()), float(every[-1]))


def test_unlimited_slide_below_a_hinge_is_refused(tmp_path: Path) -> None:
    xml = tmp_path / "slide.xml"
    xml.write_text("""<mujoco model="slide">
  <worldbody>
    <body name="b1"><joint name="j1" axis="0 0 1" limited="false"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03"/>
      <body name="b2" pos="0.3 0 0"><joint name="j2" type="slide" axis="1 0 0" limited="false"/>
        <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03"/>
        <body name="b3" pos="0.3 0 0"><joint name="j3" axis="0 0 1" limited="false"/>
          <geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.03"/><site name="tool" pos="0.2 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>""")
    with pytest.raises(RobotError) as err:
        ft.load_robot(str(xml), task="xy")
    assert str(err.value) == MSG_SLIDE_TRAVEL.format(name="slide", joint="j2")


def _per_joint_chain_sum(m: mujoco.MjModel) -> np.ndarray:
    """Independent reference: for each hinge j, the largest chain length from j's anchor to any
    geom it carries, summed joint by joint (the former Robot._lipschitz walk); slides 1."""
    from fttestbed.kinematics.robot import joint_shift

    R = np.zeros(m.nv)
    for j in range(m.njnt):
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE:
            R[j] = 1.0
            continue
        jb = int(m.jnt_bodyid[j])
        for g in range(m.ngeom):
            b = int(m.geom_bodyid[g])
            length = np.linalg.norm(m.geom_pos[g]) + m.geom_rbound[g]
            while True:
                adr = m.body_jntadr[b]
                for k in range(m.body_jntnum[b]):
                    if b != jb or adr + k > j:
                        length += joint_shift(m, adr + k)
                if b == jb:
                    R[j] = max(R[j], length + np.linalg.norm(m.jnt_pos[j]))
                    break
                if b == 0:
                    break
                length += np.linalg.norm(m.body_pos[b])
                b = int(m.body_parentid[b])
    return R


@pytest.mark.parametrize("ref", MODELS, ids=lambda r: Path(str(r)).stem)
def test_one_chain_walk_gives_all_three_bounds(ref) -> None:
    """Robot.lipschitz, Scene.geom_lipschitz and carried_by come from one walk (chain_reach):
    the robot bound is the max of the per-geom rows, carried_by is where the walk passed, and
    the robot bound equals the per-joint chain sum exactly (bit for bit)."""
    from fttestbed.collision.scene import carried_by, geom_lipschitz
    from fttestbed.kinematics.robot import chain_reach

    robot = _robot(ref)
    m = robot.model
    W = geom_lipschitz(m, list(range(m.ngeom)))
    carry = carried_by(m, list(range(m.ngeom)))
    assert np.array_equal(robot.lipschitz, np.maximum(W.max(axis=0), 0.0))
    assert np.array_equal(robot.lipschitz, _per_joint_chain_sum(m))
    for g in range(m.ngeom):
        c, r = chain_reach(m, g)
        assert np.array_equal(c, carry[g]) and np.array_equal(r, W[g])
        assert not np.any(r[~c])  # no reach off the chain
        b = int(m.geom_bodyid[g])
        chain = set()
        while b != 0:
            chain |= {int(m.jnt_dofadr[j]) for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b])}
            b = int(m.body_parentid[b])
        assert set(np.flatnonzero(c).tolist()) == chain
