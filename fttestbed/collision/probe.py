"""The one clearance engine for arbitrary spheres: ``mujoco.mj_geomDistance``.

``SphereProbe`` measures the signed distance between the robot's collision geoms at a
configuration and any sphere, without recompiling: the sphere is one extra world geom of
a copy of the robot model that is moved and resized per query. Random obstacle placement
uses it for candidate spheres, and ``Scene`` for the geoms fixed to the world (the base),
whose distance to the obstacles does not depend on the configuration.

Why: a Scene compiles its obstacles into the model, which is right for thousands of
queries against the same spheres but far too slow for trying candidate spheres one by one.
``model_reach`` bounds how far any robot geom can get from the world origin (the sensors'
cutoff), ``fixed_to_world`` names the geoms no joint moves.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from ..kinematics.robot import Robot

#: Slack [m] added to the scene-extent bound used as the distance cutoff: every distance the
#: MuJoCo calls can return is then below the cutoff, hence exact (never clipped).
CUTOFF_SLACK = 1.0
PROBE_GEOM = "fttestbed_probe"


def model_reach(model: mujoco.MjModel) -> float:
    """An upper bound [m] on the distance from the world origin of any point of any geom of
    ``model`` in any configuration: along each body chain, the norms of the body offsets
    (plus twice each joint anchor offset: a rotation about the anchor moves the body origin
    within that radius), then the geom offset and its bounding radius (``geom_rbound``;
    a plane, rbound 0, is skipped)."""
    nb = model.nbody
    chain = np.zeros(nb)
    for b in range(1, nb):  # parents come before children in MuJoCo's body order
        jnt = sum(2.0 * float(np.linalg.norm(model.jnt_pos[j]))
                  for j in range(model.body_jntadr[b], model.body_jntadr[b] + model.body_jntnum[b]))
        chain[b] = chain[model.body_parentid[b]] + float(np.linalg.norm(model.body_pos[b])) + jnt
    best = 0.0
    for g in range(model.ngeom):
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE:
            continue
        b = int(model.geom_bodyid[g])
        best = max(best, chain[b] + float(np.linalg.norm(model.geom_pos[g])) + float(model.geom_rbound[g]))
    return best


def fixed_to_world(model: mujoco.MjModel, geom: int) -> bool:
    """True if no joint moves geom ``geom`` of ``model`` (its body chain to the world has no joint)."""
    b = int(model.geom_bodyid[geom])
    while b != 0:
        if model.body_jntnum[b] > 0:
            return False
        b = int(model.body_parentid[b])
    return True


class SphereProbe:
    """Signed distance [m] between the robot's collision geoms at a configuration and any sphere.

    Uses ``mujoco.mj_geomDistance`` on a copy of the robot model with one extra world sphere
    that is moved and resized per query (the same geoms ``Scene.clearance`` measures: those
    with contype or conaffinity set, except the floor).
    """

    def __init__(self, robot: Robot):
        spec = robot.spec.copy()
        g = spec.worldbody.add_geom()
        g.name = PROBE_GEOM
        g.type = mujoco.mjtGeom.mjGEOM_SPHERE
        g.size = [0.1, 0.0, 0.0]
        g.contype = 0
        g.conaffinity = 0
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.probe = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, PROBE_GEOM)
        #: ids of the robot collision geoms measured
        self.geoms = [
            i for i in range(m.ngeom)
            if i != self.probe and (m.geom_contype[i] or m.geom_conaffinity[i]) and m.geom(i).name != "floor"
        ]
        #: the subset of ``geoms`` that no joint moves (e.g. the base)
        self.fixed_geoms = [i for i in self.geoms if fixed_to_world(m, i)]
        self._fromto = np.zeros(6)
        #: bound on the distance of any robot point from the world origin [m] (model_reach)
        self.reach = model_reach(m)
        mujoco.mj_kinematics(m, self.data)

    def set_config(self, q: np.ndarray) -> None:
        """Place the robot at ``q`` (dof,) [rad]."""
        self.data.qpos[:] = q
        mujoco.mj_kinematics(self.model, self.data)

    def clearance(self, center: Sequence[float], radius: float, geoms: Sequence[int] | None = None) -> float:
        """Smallest signed distance [m] of the robot (at the last ``set_config``) to the sphere.

        ``center`` (3,) [m], ``radius`` [m]; ``geoms`` restricts the robot geoms measured
        (default: all of ``self.geoms``). Exact: the cutoff passed to ``mj_geomDistance`` exceeds
        every possible robot-sphere distance (``reach + |center| + radius + CUTOFF_SLACK``);
        +inf when no geom is measured.
        """
        m, d, p = self.model, self.data, self.probe
        m.geom_size[p, 0] = radius
        m.geom_rbound[p] = radius
        d.geom_xpos[p] = center
        d.geom_xmat[p] = np.eye(3).ravel()
        distmax = self.reach + float(np.linalg.norm(center)) + float(radius) + CUTOFF_SLACK
        best = math.inf
        for g in self.geoms if geoms is None else geoms:
            best = min(best, mujoco.mj_geomDistance(m, d, g, p, distmax, self._fromto))
        return float(best)


__all__ = ["SphereProbe", "fixed_to_world", "model_reach", "CUTOFF_SLACK"]
