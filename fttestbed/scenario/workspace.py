"""The reachable workspace of an arm: where random obstacles may be placed.

:func:`workspace` returns a :class:`Workspace`: the shoulder point (the last joint anchor, in
chain order, that no joint moves), the reach (a triangle-inequality bound on the tool's
distance from it along the kinematic chain, exact for arms that stretch straight) and, for
a planar ``xy`` arm, the plane of motion (``plane_z``). :mod:`.obstacles` draws spheres in
the shell (or annulus) between
``RANDOM_INNER_RADIUS`` and the reach.

Why: random scenarios (paper Section VI: ten spheres in the workspace) must put obstacles
where the arm can actually meet them, for any arm MJCF, without per-robot constants. The
numbers are printed by ``fttestbed info``.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ..kinematics.ik import random_configuration
from ..kinematics.robot import Robot
from ..kinematics.task import TaskKind


@dataclass(frozen=True)
class Workspace:
    """Where an arm can reach: a ball (or, for ``xy`` arms, a disc) around the shoulder."""

    shoulder: np.ndarray
    """(3,) shoulder point [m]: the last joint anchor (in chain order) that no joint moves."""
    reach: float
    """Upper bound [m] on the distance from the shoulder to the tool (link-length bound)."""
    plane_z: float | None
    """For ``xy`` arms the height [m] of the plane of motion (tool z at home), else None."""


def workspace(robot: Robot) -> Workspace:
    """Shoulder point and reach bound of an arm (see ``Workspace``).

    The shoulder is the last joint anchor, in chain order, that stays fixed over a set of
    (deterministic) random configurations. The reach is the triangle-inequality bound along
    the kinematic chain from that anchor to the tool site (body offsets, twice every joint
    anchor offset, limited slide ranges), which is exact for arms that can stretch straight
    (the PA-10: 1.25 m, planar3r: 2.4 m).
    """
    m = robot.model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(12345)
    configs = [robot.qpos0, robot.home] + list(random_configuration(robot, rng, 8))
    frames = []
    for q in configs:
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        frames.append(d.xanchor.copy())
    anchors = np.array(frames)  # (configs, njnt, 3)
    fixed = np.abs(anchors - anchors[:1]).max(axis=(0, 2)) < 1e-9
    shoulder_joint = -1
    for j in range(m.njnt):
        if not fixed[j]:
            break
        shoulder_joint = j
    if shoulder_joint >= 0:
        shoulder = anchors[0, shoulder_joint].copy()
        stop_body = int(m.jnt_bodyid[shoulder_joint])
        reach = float(np.linalg.norm(m.jnt_pos[shoulder_joint]))
    else:  # no fixed anchor: measure from the first joint's body origin at qpos0
        stop_body = int(m.jnt_bodyid[0])
        d.qpos[:] = robot.qpos0
        mujoco.mj_kinematics(m, d)
        shoulder = d.xpos[stop_body].copy()
        reach = 0.0
    b = int(m.site_bodyid[robot.site_id])
    reach += float(np.linalg.norm(m.site_pos[robot.site_id]))
    bounded = True
    while b != stop_body and b != 0:
        for k in range(m.body_jntnum[b]):
            j = m.body_jntadr[b] + k
            if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE:
                if m.jnt_limited[j]:
                    reach += float(np.abs(m.jnt_range[j]).max())
                else:
                    bounded = False
            else:
                reach += 2.0 * float(np.linalg.norm(m.jnt_pos[j]))
        reach += float(np.linalg.norm(m.body_pos[b]))
        b = int(m.body_parentid[b])
    if not bounded:  # unlimited slide joint: fall back to the largest sampled distance
        sample = random_configuration(robot, rng, 4096)
        reach = max(float(np.linalg.norm(robot.site_frame(q)[0] - shoulder)) for q in sample)
    plane_z = None
    if robot.task == TaskKind.XY:
        plane_z = float(robot.site_frame(robot.home)[0][2])
    return Workspace(shoulder, reach, plane_z)


__all__ = ["Workspace", "workspace"]
