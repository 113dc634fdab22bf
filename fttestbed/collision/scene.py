"""A robot among sphere obstacles: collision checks and clearance from MuJoCo.

Obstacles are added to a copy of the robot's MjSpec; three models are compiled from it: the
simulation/render ``model`` (obstacle margin 0), a check model whose obstacles carry the
safety margin (any contact means "closer than ``margin``": ``in_collision``) and a distance
model with contacts disabled whose ``geomdist`` sensors give the signed distance of every
moving robot collision geom to every obstacle (``clearance``, ``clearance_geoms``). The geoms
fixed to the world (the base) are measured once, with ``SphereProbe``.

Clearances are exact, never capped: the sensors' cutoff exceeds every distance possible in
the scene (``probe.model_reach``); a scene without obstacles has clearance +inf. Batched
queries run ``mujoco.batch`` on ``BATCH_THREADS`` threads (``batch_threads(n)`` within a
block); queries of fewer than ``SMALL_QUERY`` rows loop over one MjData (the same numbers,
without the ~15-20 us thread hand-off). ``clearance_frames`` and ``_pair_clearances`` give
per-pair values with the frames of the same kinematics, for ``certify.step_clearances``.

Why: every clearance the planner certifies and the simulator reports comes from here, and
``geom_lipschitz`` / ``carried_by`` (the chain walk ``kinematics.robot.chain_reach``) are
the weights of the per-geom certification bound (docs/certification.md).
"""

from __future__ import annotations

import math
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass
from typing import NamedTuple
from collections.abc import Iterable, Iterator, Sequence

import mujoco
import mujoco.batch
import numpy as np
from numpy.typing import ArrayLike

from ..errors import InputError
from ..kinematics.pose import as_vector
from ..kinematics.robot import Robot, chain_reach
from .probe import CUTOFF_SLACK, SphereProbe, fixed_to_world, model_reach

#: Upper clip [m] of the clearance *observation* of the dm_env task (env/task.py), whose spec
#: must be bounded. Never used by Scene, the planner or the simulator: their clearances are exact.
CLEARANCE_CAP = 1.0
#: Configurations per batched call.
BATCH_SIZE = 512
#: Default threads of a batched call (``batch_threads`` overrides it within a block).
BATCH_THREADS = 2
#: Clearance queries with fewer rows than this (or any, on one thread) loop over one MjData
#: instead of a batch: a batched call costs ~15-20 us of thread hand-off, more than such a
#: query's kinematics.
SMALL_QUERY = 16

_THREADS: ContextVar[int] = ContextVar("fttestbed_batch_threads", default=BATCH_THREADS)


@contextmanager
def batch_threads(n: int) -> Iterator[None]:
    """Within the block (this thread/context), batched scene queries run on ``n`` >= 1 threads.

    Campaign workers use 1: each worker already occupies a core, and extra batch threads only
    contend with the other workers. Results do not depend on the thread count."""
    n = int(n)
    if n < 1:
        raise InputError(f"batch_threads: must be >= 1, got {n!r}")
    token = _THREADS.set(n)
    try:
        yield
    finally:
        _THREADS.reset(token)
OBSTACLE_RGBA = (0.85, 0.35, 0.2, 0.9)
ROBOT_BIT = 1
OBSTACLE_BIT = 1
SELF_BIT = 2


@dataclass(frozen=True)
class Sphere:
    """A static sphere obstacle."""

    center: tuple[float, float, float]
    """(3,) centre in the world frame [m]."""
    radius: float
    """Radius [m] (> 0)."""

    def __post_init__(self) -> None:
        c = as_vector(self.center, 3, "sphere.center")
        r = float(self.radius)
        if not np.isfinite(r) or r <= 0:
            raise InputError(f"sphere.radius: must be a positive number [m], got {self.radius!r}")
        object.__setattr__(self, "center", tuple(float(x) for x in c))
        object.__setattr__(self, "radius", r)

    def to_dict(self) -> dict:
        return {"center": list(self.center), "radius": self.radius}


def geom_lipschitz(model: mujoco.MjModel, geoms: Sequence[int]) -> np.ndarray:
    """(len(geoms), nv) bound R_gi [m/rad] on the speed of any point of geom g per unit speed
    of joint i: the reach of :func:`~fttestbed.kinematics.robot.chain_reach` per geom (0 for
    joints that do not carry it, 1 for a slide joint that does)."""
    R = np.zeros((len(geoms), model.nv))
    for row, g in enumerate(geoms):
        R[row] = chain_reach(model, int(g))[1]
    return R


def carried_by(model: mujoco.MjModel, geoms: Sequence[int]) -> np.ndarray:
    """(len(geoms), nv) bool: dof i moves geom g (its joint lies on the chain from g's body to
    the world; :func:`~fttestbed.kinematics.robot.chain_reach`)."""
    out = np.zeros((len(geoms), model.nv), dtype=bool)
    for row, g in enumerate(geoms):
        out[row] = chain_reach(model, int(g))[0]
    return out


class PairGeometry(NamedTuple):
    """What a robot-obstacle distance sensor measures, for bounds finer than ``geom_lipschitz``
    (``certify.step_clearances``). G moving geoms (the ``clearance_geoms`` columns but the last),
    K obstacles (the spheres, then the floor if counted), dof joints."""

    carry: np.ndarray
    """(G, dof) bool: joint i moves geom g."""
    half: np.ndarray
    """(G,) half-length [m] of each geom's core segment (along its local z axis): a capsule's
    half-length, 0 for a sphere; NaN for other geom types."""
    centers: np.ndarray
    """(K, 3) obstacle sphere centres [m] (NaN for the floor)."""
    cross_centers: np.ndarray
    """(K, 3, 3) ``[c_k]x``: ``cross_centers[k] @ v = c_k x v``."""
    weights: np.ndarray
    """(G, 2 dof): ``carry`` (as 0/1) then ``Scene.geom_lipschitz`` [m/rad], per geom."""
    lipschitz_t: np.ndarray
    """(dof, G + 1) ``Scene.geom_lipschitz`` transposed, contiguous [m/rad]."""
    segment: np.ndarray
    """(G, K) bool: sensor (g, k) is ``|c_k - s_g| - r_g - r_k`` with s_g the closest point of
    geom g's core segment to sphere k's centre c_k (a sphere obstacle and a capsule or sphere
    geom), and every joint of the robot is a hinge (one dof each, ``xaxis`` / ``xanchor``
    index = dof index)."""


class ClearanceFrames(NamedTuple):
    """Per-pair clearances of configurations with the geometry that produced them
    (``Scene.clearance_frames``); N configurations, G moving geoms, K obstacles."""

    pairs: np.ndarray
    """(N, G, K) signed distance [m] of moving geom g to obstacle k (the geomdist sensors)."""
    geoms: np.ndarray
    """(N, G + 1) ``clearance_geoms`` [m]: per-geom minimum over obstacles, then the fixed geoms."""
    axis: np.ndarray
    """(N, njnt, 3) world joint axes (``xaxis``, unit vectors)."""
    anchor: np.ndarray
    """(N, njnt, 3) world joint anchors [m] (``xanchor``)."""
    center: np.ndarray
    """(N, G, 3) world centres of the moving geoms [m] (``geom_xpos``)."""
    zaxis: np.ndarray
    """(N, G, 3) world local z axes of the moving geoms (third column of ``geom_xmat``)."""


def _collision_geoms(spec: mujoco.MjSpec) -> list:
    """Robot geoms that take part in collisions (contype or conaffinity set)."""
    return [g for g in spec.geoms if (g.contype or g.conaffinity) and g.name != "floor"]


class Scene:
    """A robot with obstacles: collision checks with a safety margin, and clearance.

    Args:
      robot: the arm.
      obstacles: sphere obstacles.
      margin: safety margin [m]: ``in_collision`` is true when any robot geom is closer
        than this to an obstacle.
      self_collision: also count robot self-contacts (off in the paper).
      floor: also count contacts with the floor plane (off in the paper).
    """

    def __init__(
        self,
        robot: Robot,
        obstacles: Iterable[Sphere] = (),
        margin: float = 0.0,
        self_collision: bool = False,
        floor: bool = False,
    ):
        self.robot = robot
        self.obstacles = tuple(obstacles)
        for k, ob in enumerate(self.obstacles):
            if not isinstance(ob, Sphere):
                raise InputError(f"obstacles[{k}]: expected fttestbed.Sphere, got {type(ob).__name__}")
        margin = float(margin)
        if not np.isfinite(margin) or margin < 0:
            raise InputError(f"margin: must be >= 0 [m], got {margin!r}")
        self.margin = margin
        self.self_collision = bool(self_collision)
        self.floor = bool(floor)
        spec, robot_geoms, self._obstacle_names = self._spec(0.0)
        compiled = spec.compile()
        #: names of the robot collision geoms some joint moves (the others: ``_static``)
        self._moving_geoms = self._moving(compiled, robot_geoms)
        far = max((float(np.linalg.norm(ob.center)) + ob.radius for ob in self.obstacles), default=0.0)
        #: geomdist cutoff [m]: larger than any robot-obstacle (or robot-floor) distance in this
        #: scene, so every sensor value is the exact distance
        self.cutoff = model_reach(self.robot.model) + far + CUTOFF_SLACK
        #: (G, dof) per-geom Lipschitz weights [m/rad] of the ``clearance_geoms`` columns (the
        #: moving geoms, then a zero row for the geoms fixed to the world): no point of geom g
        #: moves farther than ``|Δq| @ geom_lipschitz[g]`` along a straight joint-space segment.
        #: Each row is <= Robot.lipschitz, so per-geom certificates are never weaker.
        self.geom_lipschitz = np.vstack([
            geom_lipschitz(compiled, [compiled.geom(n).id for n in self._moving_geoms]),
            np.zeros((1, self.robot.dof)),
        ])
        self.model = self._compile(obstacle_margin=0.0, sensors=True, contacts=True)
        self._check_model = self._compile(obstacle_margin=margin, sensors=False, contacts=True)
        self._dist_model = self._compile(obstacle_margin=0.0, sensors=True, contacts=False)
        self._check_data = mujoco.MjData(self._check_model)
        self._check_obstacle_ids = {
            mujoco.mj_name2id(self._check_model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in self._obstacle_names
        }
        self._dist_data = mujoco.MjData(self._dist_model)
        self._static = self._static_clearance()
        dm = self._dist_model
        self._dist_geom_ids = np.array([dm.geom(n).id for n in self._moving_geoms], dtype=int)
        self._dist_obstacle_ids = np.array([dm.geom(n).id for n in self._obstacle_names], dtype=int)
        #: the geomdist sensors' cutoff as the model stores it (``_pair_clearances`` passes it on)
        self._sensor_cutoff = float(dm.sensor_cutoff[0]) if dm.nsensor else self.cutoff
        self.pair_geometry = self._pair_geometry()
        self._batches: dict[tuple[str, int], mujoco.batch.Batch] = {}
        self.obstacle_geom_ids = np.array(
            [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, f"obstacle{k}")
             for k in range(len(self.obstacles))],
            dtype=int,
        )
        #: collision checks made so far (single + batched), for statistics: one per configuration
        #: with every check or distance sensor evaluated
        self.checks = 0
        #: configurations of which only some robot-obstacle distances were evaluated
        #: (``_pair_clearances``: one ``mj_kinematics`` each), for statistics
        self.partial_checks = 0
        #: single robot-obstacle distances evaluated by ``_pair_clearances`` (one
        #: ``mj_geomDistance`` each, the work of one geomdist sensor), for statistics
        self.pair_checks = 0

    # ------------------------------------------------------------ model building
    def _spec(self, obstacle_margin: float) -> tuple[mujoco.MjSpec, list[str], list[str]]:
        spec = self.robot.spec.copy()
        robot_geoms = _collision_geoms(spec)
        for k, g in enumerate(robot_geoms):
            if not g.name:  # sensors and geom lookups need names; same in every copy
                g.name = f"robotgeom{k}"
            g.contype = ROBOT_BIT | (SELF_BIT if self.self_collision else 0)
            g.conaffinity = SELF_BIT if self.self_collision else 0
            g.margin = 0.0
            g.gap = 0.0
        obstacle_names = []
        for k, ob in enumerate(self.obstacles):
            g = spec.worldbody.add_geom()
            g.name = f"obstacle{k}"
            g.type = mujoco.mjtGeom.mjGEOM_SPHERE
            g.size = [ob.radius, 0.0, 0.0]
            g.pos = list(ob.center)
            g.contype = 0
            g.conaffinity = OBSTACLE_BIT
            g.margin = obstacle_margin
            g.group = 1
            g.rgba = list(OBSTACLE_RGBA)
            obstacle_names.append(g.name)
        floor = [g for g in spec.geoms if g.name == "floor"]
        if self.floor and floor:
            floor[0].contype = 0
            floor[0].conaffinity = OBSTACLE_BIT
            floor[0].margin = obstacle_margin
            obstacle_names.append("floor")
            # the fixed base stands on the floor: never a collision
            for body in spec.worldbody.bodies:
                ex = spec.add_exclude()
                ex.bodyname1 = "world"
                ex.bodyname2 = body.name
        return spec, [g.name for g in robot_geoms], obstacle_names

    @staticmethod
    def _moving(model: mujoco.MjModel, names: list[str]) -> list[str]:
        """The robot geoms (by name) that some joint moves."""
        return [name for name in names if not fixed_to_world(model, model.geom(name).id)]

    def _build_spec(self, obstacle_margin: float, sensors: bool, contacts: bool) -> mujoco.MjSpec:
        spec, _, obstacle_names = self._spec(obstacle_margin)
        if sensors:
            for rg in self._moving_geoms:
                for og in obstacle_names:
                    s = spec.add_sensor()
                    s.type = mujoco.mjtSensor.mjSENS_GEOMDIST
                    s.objtype = mujoco.mjtObj.mjOBJ_GEOM
                    s.objname = rg
                    s.reftype = mujoco.mjtObj.mjOBJ_GEOM
                    s.refname = og
                    s.cutoff = self.cutoff
        if not contacts:
            spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
        return spec

    def _compile(self, obstacle_margin: float, sensors: bool, contacts: bool) -> mujoco.MjModel:
        return self._build_spec(obstacle_margin, sensors, contacts).compile()

    def simulation_spec(self) -> mujoco.MjSpec:
        """A fresh MjSpec that compiles to a copy of ``model`` (obstacles at margin 0, geomdist
        sensors, contacts on): the base for simulation models (e.g. with lock equalities added)."""
        return self._build_spec(obstacle_margin=0.0, sensors=True, contacts=True)

    @property
    def check_model(self) -> mujoco.MjModel:
        """The collision-check model: obstacle geoms carry the margin, so any contact means
        "closer than ``margin``" (read-only; do not modify)."""
        return self._check_model

    @property
    def distance_model(self) -> mujoco.MjModel:
        """The clearance model ``clearance``/``clearance_many`` evaluate: obstacles at margin 0,
        geomdist sensors, contacts off (read-only; do not modify)."""
        return self._dist_model

    def _static_clearance(self) -> float:
        """Exact distance of the robot geoms fixed to the world (e.g. the base) to the sphere
        obstacles [m]; +inf without obstacles or fixed geoms (the floor is not counted: the
        base stands on it)."""
        probe = SphereProbe(self.robot)
        best = math.inf
        if probe.fixed_geoms:
            for ob in self.obstacles:
                best = min(best, probe.clearance(ob.center, ob.radius, probe.fixed_geoms))
        return float(best)

    def _pair_geometry(self) -> PairGeometry:
        """The moving geoms' segments, the obstacle centres, which sensors are sphere-segment
        distances (for ``PairGeometry``)."""
        m, ids = self._dist_model, self._dist_geom_ids
        capsule, sphere = int(mujoco.mjtGeom.mjGEOM_CAPSULE), int(mujoco.mjtGeom.mjGEOM_SPHERE)
        types = m.geom_type[ids].astype(int)
        half = np.where(types == capsule, m.geom_size[ids, 1], np.where(types == sphere, 0.0, np.nan))
        centers = np.full((len(self._obstacle_names), 3), np.nan)
        centers[: len(self.obstacles)] = np.reshape([ob.center for ob in self.obstacles], (-1, 3))
        hinges = bool(np.all(m.jnt_type == mujoco.mjtJoint.mjJNT_HINGE)) and m.njnt == m.nv
        segment = np.zeros((len(ids), len(centers)), dtype=bool)
        if hinges:
            segment[:, : len(self.obstacles)] = np.isfinite(half)[:, None]
        cross = np.zeros((len(centers), 3, 3))
        cross[:, 0, 1], cross[:, 0, 2], cross[:, 1, 2] = -centers[:, 2], centers[:, 1], -centers[:, 0]
        cross -= cross.transpose(0, 2, 1)
        carry = carried_by(m, [int(g) for g in ids])
        weights = np.hstack([carry, self.geom_lipschitz[: len(ids)]])
        return PairGeometry(carry, half, centers, cross, weights, np.ascontiguousarray(self.geom_lipschitz.T), segment)

    @property
    def nsensor(self) -> int:
        return len(self._moving_geoms) * len(self._obstacle_names)

    # ------------------------------------------------------------------ queries
    def _check_many_shape(self, Q: object) -> np.ndarray:
        arr = np.asarray(Q, dtype=float)
        if arr.ndim != 2 or arr.shape[1] != self.robot.dof:
            raise InputError(f"Q: expected shape (N, {self.robot.dof}), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise InputError("Q: must be finite (found NaN or inf)")
        return arr

    def in_collision(self, q: ArrayLike, margin: float | None = None) -> bool:
        """True if the robot at ``q`` (dof,) [rad] is closer than the margin [m] to an obstacle.

        ``margin`` defaults to the scene's; another value is answered from ``clearance``
        (obstacles and floor), plus robot self-contacts if ``self_collision``.
        """
        qa = self.robot.check_q(q)
        override = margin is not None and float(margin) != self.margin
        if margin is not None and override:
            if self.clearance(qa) < float(margin):
                return True
            if not self.self_collision:
                return False
        m, d = self._check_model, self._check_data
        d.qpos[:] = qa
        mujoco.mj_kinematics(m, d)
        mujoco.mj_collision(m, d)
        self.checks += 1
        if override:  # obstacles/floor were decided at `margin` above: only self-contacts
            obs = self._check_obstacle_ids
            return any(int(c.geom1) not in obs and int(c.geom2) not in obs for c in d.contact[: d.ncon])
        return bool(d.ncon > 0)

    def _batch(self, kind: str) -> mujoco.batch.Batch:
        nthread = _THREADS.get()
        b = self._batches.get((kind, nthread))
        if b is None:
            model = self._check_model if kind == "check" else self._dist_model
            b = mujoco.batch.Batch(model, nsim=BATCH_SIZE, nthread=nthread)
            self._batches[(kind, nthread)] = b
        return b

    def _run_batch(self, kind: str, Q: np.ndarray, field: str) -> list[np.ndarray]:
        b = self._batch(kind)
        qpos = b.bind("qpos")
        out = b.bind(field)
        results = []
        for start in range(0, len(Q), BATCH_SIZE):
            chunk = Q[start : start + BATCH_SIZE]
            n = len(chunk)
            qpos[:n] = chunk
            ids = None if n == BATCH_SIZE else np.arange(n)
            b.forward(ids=ids, stage=mujoco.mjtStage.mjSTAGE_POS)
            results.append(np.array(out[:n]))
        self.checks += len(Q)
        return results

    def in_collision_many(self, Q: object) -> np.ndarray:
        """(N,) bool: ``in_collision`` of each row of ``Q`` (N, dof) [rad], batched."""
        Q = self._check_many_shape(Q)
        if len(Q) == 0:
            return np.zeros(0, dtype=bool)
        parts = self._run_batch("check", Q, "ncon")
        return np.concatenate([p.reshape(-1) for p in parts]) > 0

    def clearance(self, q: ArrayLike) -> float:
        """Smallest signed distance between the robot and any obstacle at ``q`` [m].

        Negative when penetrating; exact at any distance (no cap); +inf with no obstacles.
        """
        qa = self.robot.check_q(q)
        m, d = self._dist_model, self._dist_data
        d.qpos[:] = qa
        mujoco.mj_kinematics(m, d)
        mujoco.mj_sensorPos(m, d)
        self.checks += 1
        if m.nsensordata == 0:
            return self._static
        return float(min(self._static, d.sensordata.min()))

    def geom_clearances(self, q: ArrayLike) -> np.ndarray:
        """(G + 1,) clearance [m] of each moving robot collision geom at one configuration ``q``
        (dof,) [rad], the last entry the geoms fixed to the world: one row of
        ``clearance_geoms`` (the same numbers), without the batch's overhead; its minimum is
        ``clearance(q)``."""
        qa = self.robot.check_q(q)
        G = len(self._moving_geoms)
        out = np.empty(G + 1)
        out[G] = self._static
        m, d = self._dist_model, self._dist_data
        self.checks += 1
        if m.nsensordata == 0:
            out[:G] = math.inf
            return out
        d.qpos[:] = qa
        mujoco.mj_kinematics(m, d)
        mujoco.mj_sensorPos(m, d)
        out[:G] = d.sensordata.reshape(G, len(self._obstacle_names)).min(axis=1)
        return out

    def clearance_many(self, Q: object) -> np.ndarray:
        """(N,) ``clearance`` [m] of each row of ``Q`` (N, dof) [rad], batched."""
        return self.clearance_geoms(Q).min(axis=1)

    def clearance_geoms(self, Q: object) -> np.ndarray:
        """(N, G) clearance [m] of each moving robot collision geom (columns in the order of
        ``geom_lipschitz``; the last column: the geoms fixed to the world) at each row of ``Q``
        (N, dof) [rad], batched; +inf where there is no obstacle. Its row minimum is
        ``clearance_many``; column g is 1-Lipschitz in ``|Δq| @ geom_lipschitz[g]``."""
        Q = self._check_many_shape(Q)
        G = len(self._moving_geoms)
        out = np.empty((len(Q), G + 1))
        out[:, G] = self._static
        if len(Q) == 0:
            return out
        nob = len(self._obstacle_names)
        if self._dist_model.nsensordata == 0:
            self.checks += len(Q)
            out[:, :G] = math.inf
            return out
        if len(Q) < SMALL_QUERY or _THREADS.get() == 1:  # one MjData: ``clearance``'s calls, row by row
            m, d = self._dist_model, self._dist_data
            raw = np.empty((len(Q), m.nsensordata))
            for k, q in enumerate(Q):
                d.qpos[:] = q
                mujoco.mj_kinematics(m, d)
                mujoco.mj_sensorPos(m, d)
                raw[k] = d.sensordata
            self.checks += len(Q)
            out[:, :G] = raw.reshape(len(Q), G, nob).min(axis=2)
            return out
        parts = self._run_batch("dist", Q, "sensordata")
        out[:, :G] = np.concatenate([p.reshape(len(p), G, nob).min(axis=2) for p in parts])
        return out

    def clearance_frames(self, Q: object) -> ClearanceFrames:
        """``ClearanceFrames`` of each row of ``Q`` (N, dof) [rad]: per-pair clearances [m] (whose
        per-geom minimum is exactly ``clearance_geoms``) with the joint axes, anchors and geom
        frames of the same ``mj_kinematics`` call. One MjData, row by row; counts N checks."""
        return self._clearance_frames(self._check_many_shape(Q))

    def _clearance_frames(self, Q: np.ndarray) -> ClearanceFrames:
        """``clearance_frames`` of Q (N, dof) [rad] already checked (``_check_many_shape``)."""
        m, d = self._dist_model, self._dist_data
        N, G, K = len(Q), len(self._moving_geoms), len(self._obstacle_names)
        raw = np.empty((N, m.nsensordata))
        axis = np.empty((N, m.njnt, 3))
        anchor = np.empty((N, m.njnt, 3))
        xpos = np.empty((N, m.ngeom, 3))
        xmat = np.empty((N, m.ngeom, 9))
        qpos, sensordata, xaxis, xanchor = d.qpos, d.sensordata, d.xaxis, d.xanchor
        geom_xpos, geom_xmat = d.geom_xpos, d.geom_xmat
        for k in range(N):
            qpos[:] = Q[k]
            mujoco.mj_kinematics(m, d)
            mujoco.mj_sensorPos(m, d)
            raw[k] = sensordata
            axis[k] = xaxis
            anchor[k] = xanchor
            xpos[k] = geom_xpos
            xmat[k] = geom_xmat
        self.checks += N
        pairs = raw.reshape(N, G, K)
        geoms = np.empty((N, G + 1))
        geoms[:, G] = self._static
        geoms[:, :G] = pairs.min(axis=2) if K else math.inf
        ids = self._dist_geom_ids
        return ClearanceFrames(pairs, geoms, axis, anchor, xpos[:, ids], xmat[:, ids][:, :, 2::3])

    def _pair_clearances(self, Q: np.ndarray, row: np.ndarray, geom: np.ndarray, obstacle: np.ndarray) -> np.ndarray:
        """(F,) signed distance [m] of moving geom ``geom[f]`` (a ``clearance_geoms`` column) to
        obstacle ``obstacle[f]`` (index into the spheres, then the floor) at configuration
        ``Q[row[f]]`` (Q (R, dof) [rad], unchecked: the caller validated it), bit for bit the
        geomdist sensor's value (``mj_geomDistance`` with the sensor's cutoff). ``row`` must be
        sorted: one ``mj_kinematics`` per run of equal rows (counted in ``partial_checks``), one
        ``mj_geomDistance`` per pair (``pair_checks``)."""
        m, d = self._dist_model, self._dist_data
        out = np.empty(len(row))
        qpos, cutoff = d.qpos, self._sensor_cutoff
        g1 = self._dist_geom_ids[geom].tolist()
        g2 = self._dist_obstacle_ids[obstacle].tolist()
        prev, runs = -1, 0
        for f, r in enumerate(row.tolist()):
            if r != prev:
                qpos[:] = Q[r]
                mujoco.mj_kinematics(m, d)
                prev, runs = r, runs + 1
            out[f] = mujoco.mj_geomDistance(m, d, g1[f], g2[f], cutoff, None)
        self.partial_checks += runs
        self.pair_checks += len(out)
        return out

    def close(self) -> None:
        """Release the ``mujoco.batch`` thread pools (rebuilt if the scene is used again).

        ``mujoco.batch.Batch`` has no close(): its threads end when it is deallocated, so this
        drops the scene's only references to the batches.
        """
        self._batches.clear()

    def __enter__(self) -> Scene:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def contacts(self, data: mujoco.MjData) -> int:
        """Number of robot-obstacle contacts (dist < 0) in a simulation ``data`` of ``model``."""
        n = 0
        obs = set(int(i) for i in self.obstacle_geom_ids)
        for k in range(data.ncon):
            c = data.contact[k]
            if (int(c.geom1) in obs or int(c.geom2) in obs) and c.dist < 0:
                n += 1
        return n

    def __repr__(self) -> str:
        return f"Scene({self.robot.name!r}, {len(self.obstacles)} obstacles, margin={self.margin})"


__all__ = ["Sphere", "Scene", "CLEARANCE_CAP", "geom_lipschitz", "PairGeometry", "ClearanceFrames", "carried_by"]
