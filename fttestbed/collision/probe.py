"""The one clearance engine for arbitrary spheres: ``mujoco.mj_geomDistance``.

``SphereProbe`` measures the signed distance between the robot's collision geoms at a
configuration and any sphere, without recompiling: the sphere is one extra world geom of
a copy of the robot model that is moved and resized per query. Random obstacle placement
uses it for candidate spheres, and ``Scene`` for the geoms fixed to the world (the base),
whose distance to the obstacles does not depend on the configuration.
"""

from __future__ import annotations

from typing import Sequence

import mujoco
import numpy as np

from ..kinematics.robot import Robot

#: Distances are computed up to this bound [m] (larger ones read as the bound).
PROBE_DISTMAX = 10.0
PROBE_GEOM = "fttestbed_probe"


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
        mujoco.mj_kinematics(m, self.data)

    def set_config(self, q: np.ndarray) -> None:
        """Place the robot at ``q`` (dof,) [rad]."""
        self.data.qpos[:] = q
        mujoco.mj_kinematics(self.model, self.data)

    def clearance(self, center: Sequence[float], radius: float, geoms: Sequence[int] | None = None) -> float:
        """Smallest signed distance [m] of the robot (at the last ``set_config``) to the sphere.

        ``center`` (3,) [m], ``radius`` [m]; ``geoms`` restricts the robot geoms measured
        (default: all of ``self.geoms``). At most PROBE_DISTMAX.
        """
        m, d, p = self.model, self.data, self.probe
        m.geom_size[p, 0] = radius
        m.geom_rbound[p] = radius
        d.geom_xpos[p] = center
        d.geom_xmat[p] = np.eye(3).ravel()
        best = PROBE_DISTMAX
        for g in self.geoms if geoms is None else geoms:
            best = min(best, mujoco.mj_geomDistance(m, d, g, p, PROBE_DISTMAX, self._fromto))
        return float(best)


__all__ = ["SphereProbe", "fixed_to_world", "PROBE_DISTMAX"]
