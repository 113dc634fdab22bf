"""Failure-tolerant planner (paper Sections III-IV, algorithm steps 1-4).

1. M_s, M_g: self-motion manifolds of the start and goal poses (or a pinned θ_s).
2. Candidates: obstacle-free θ_s on M_s and obstacle-free arcs of M_g. Joint space wraps,
   so each arc is shifted per joint by the 2 pi multiple that puts θ_si inside its range.
3. Necessary condition (eq. 6): every non-critical H_i(θ_s) crosses the arc. γ_g is the
   shortest stretch of the arc holding one hit of every such joint; it runs from the first
   (H^0, u = 0) to the last (H^1, u = 1) bounding hyperplane, u by joint-space arc length.
4. Sufficient condition: monotonic paths (linear, then quadratic eq. 7, then cubic eqs. 8-9)
   from θ_s to points of γ_g (every exact hyperplane hit among them), each certified
   collision free, joined by straight-line connections into a triangulated surface whose
   every triangle is certified (see surface.py). The next pair is tried when one fails.

Each step lives in its own module: manifolds.py (1), necessary.py (2-3: arc shifts,
crossings, windows, exact hits), builder.py and surface.py (4), and the certification bound
(clearance is 1-Lipschitz in w = sum_i R_i |Δθ_i|) only in collision/certify.py. The result
is a Plan (plan.py), whose escapes are in escape.py.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np

from ..collision.scene import Scene
from ..errors import InputError, PlanningError, UnreachableError
from ..kinematics.pose import Pose
from ..kinematics.robot import Robot
from .builder import SurfaceBuilder
from .manifolds import SelfMotionManifold, self_motion_manifolds, trace_manifold
from .measures import tolerance_measures
from .necessary import candidate_pairs
from .options import COINCIDENT_TOL, EXACT_TOL  # noqa: F401  (re-exported)
from .plan import Plan

if TYPE_CHECKING:
    from ..scenario.format import Scenario

MSG_START_COLLIDES = "start: θ_s touches an obstacle (clearance {c:.4f} m < margin {m} m)"
MSG_NO_FREE_GOAL = "goal: no obstacle-free arc on any goal self-motion manifold (obstacles block all of M_g)"
MSG_NO_FREE_START = "start: no obstacle-free configuration on any start self-motion manifold"
MSG_NECESSARY = "necessary condition (eq. 6) fails: H_{joint}(θ_s) crosses no obstacle-free arc of M_g for any θ_s candidate"
MSG_SUFFICIENT = "sufficient condition fails: no collision-free failure surface after {pairs} (θ_s, γ_g) pairs ({detail})"


def _start_candidates(ms_free: list[np.ndarray], n: int) -> list[np.ndarray]:
    """About ``n`` start candidates spread evenly over the obstacle-free start arcs."""
    pts = [a[j] for a in ms_free for j in range(0, len(a), max(1, len(a) // max(1, n // max(1, len(ms_free)))))]
    if len(pts) <= n:
        return pts
    sel = np.linspace(0, len(pts) - 1, n).round().astype(int)
    return [pts[k] for k in sel]



def _manifolds_named(
    robot: Robot, pose: Pose, rng: np.random.Generator, n_seeds: int, gap: float, what: str
) -> list[SelfMotionManifold]:
    """self_motion_manifolds, with an UnreachableError naming ``what`` ("goal: position ...")."""
    try:
        return self_motion_manifolds(robot, pose, rng, n_seeds=n_seeds, gap=gap)
    except UnreachableError as exc:
        msg = str(exc)
        raise UnreachableError(f"{what}: {msg.removeprefix('pose: ')}") from None


def plan(scenario: "Scenario", rng: np.random.Generator | None = None) -> Plan:
    """Plan a failure-tolerant motion for a scenario (see module docstring); PlanningError if none."""
    opts = scenario.planner
    seeded = rng is None  # the plan's rng comes from its options: the seed is recorded
    rng = np.random.default_rng(opts.seed) if rng is None else rng
    if not isinstance(rng, np.random.Generator):
        raise InputError(f"rng: expected numpy.random.Generator, got {type(rng).__name__}")
    robot: Robot = scenario.robot
    scene: Scene = scenario.scene()
    checks0 = scene.checks
    timing = {}
    t0 = time.perf_counter()
    gap = opts.manifold_gap_rad
    goal = scenario.goal_pose
    # step 1: manifolds
    mg = _manifolds_named(robot, goal, rng, opts.ik_seeds, gap, "goal")
    if scenario.start_config is not None:
        ts = robot.check_q(scenario.start_config, "start.configuration")
        start_pose = robot.forward(ts)
        ms = [trace_manifold(robot, start_pose, ts, gap)]  # only θ_s's own manifold is needed
    else:
        start_pose = scenario.start_pose
        ms = _manifolds_named(robot, start_pose, rng, opts.ik_seeds, gap, "start")
    timing["manifolds"] = time.perf_counter() - t0
    meas_g = tolerance_measures(mg)
    meas_s = tolerance_measures(ms)
    critical_all = set(i - 1 for i in meas_g.critical_joints) | set(i - 1 for i in meas_s.critical_joints)
    # step 2: candidates
    t1 = time.perf_counter()
    goal_free = [a for m in mg for a in m.free_arcs(scene)]
    if scenario.start_config is not None:
        c = scene.clearance(ts)
        if c < scene.margin:
            raise PlanningError(MSG_START_COLLIDES.format(c=c, m=scene.margin))
        starts = [ts]
        start_free = [m.configs for m in ms]
    else:
        start_free = [a for m in ms for a in m.free_arcs(scene)]
        if not start_free:
            raise PlanningError(MSG_NO_FREE_START)
        starts = _start_candidates(start_free, opts.start_candidates)
    if not goal_free:
        raise PlanningError(MSG_NO_FREE_GOAL)
    # a closed loop free all around: allow windows across its seam
    arcs = []
    for a in goal_free:
        closes = len(a) > 2 and np.abs(robot.wrap_delta(a[-1] - a[0])).max() < 1e-9
        arcs.append(np.vstack([a, a[1:] + (a[-1] - a[0])]) if closes else a)
    timing["candidates"] = time.perf_counter() - t1
    # step 3: necessary condition
    t2 = time.perf_counter()
    pairs, miss_count = candidate_pairs(robot, goal, starts, arcs, critical_all)
    timing["necessary"] = time.perf_counter() - t2
    if not pairs:
        worst = int(np.argmax(miss_count)) + 1
        raise PlanningError(MSG_NECESSARY.format(joint=worst))
    # step 4: failure surface
    t3 = time.perf_counter()
    builder = SurfaceBuilder(scene, opts, rng)
    reasons = []
    for n_try, pair in enumerate(pairs[: opts.max_pairs], start=1):
        built, why = builder.build(pair)
        if built is None:
            reasons.append(why)
            continue
        paths, kinds, us = built
        timing["surface"] = time.perf_counter() - t3
        timing["total"] = time.perf_counter() - t0
        lengths = [robot.path_length(P) for P in paths]
        coinc = pair.coincident
        critical = tuple(sorted(i + 1 for i in critical_all - coinc))
        tolerant = tuple(i + 1 for i in range(robot.dof) if i + 1 not in critical)
        hits = []
        for i in range(robot.dof):
            if i + 1 in critical:
                hits.append(None)
            elif i in coinc:
                hits.append(0.0)
            else:
                hits.append(float(min(pair.hits[i])) if pair.hits[i] else None)
        result = Plan(
            robot=robot,
            scene=scene,
            robot_name=robot.name,
            robot_path=robot.path,
            joint_limits=robot.joint_limits,
            obstacles=scene.obstacles,
            self_collision=scene.self_collision,
            floor=scene.floor,
            scenario_name=getattr(scenario, "name", ""),
            start_pose=start_pose,
            goal_pose=goal,
            theta_s=pair.theta_s.copy(),
            gamma_g=pair.window,
            gamma_u=pair.u,
            hyperplane_hits=hits,
            hits_all=[list(h) for h in pair.hits],
            critical_joints=critical,
            tolerant_joints=tolerant,
            coincident_joints=tuple(sorted(i + 1 for i in coinc)),
            surface_u=us,
            surface_paths=paths,
            path_kinds=kinds,
            nominal_index=int(np.argmin(lengths)),
            margin_m=scene.margin,
            resolution_rad=float(np.abs(np.diff(paths, axis=1)).max()),
            collision_checks=int(scene.checks - checks0),
            timing_s=timing,
            measures={"goal": meas_g.to_dict(), "start": meas_s.to_dict()},
            manifold_start=start_free,
            manifold_goal=goal_free,
            pairs_tried=n_try,
        )
        # bound to its inputs (planning/binding.py), so `--plan` accepts what ft.plan() saved
        return result.bound(scenario, opts.seed if seeded else None) if _is_scenario(scenario) else result
    detail = reasons[0] if reasons else "no pair"
    raise PlanningError(MSG_SUFFICIENT.format(pairs=min(len(pairs), opts.max_pairs), detail=detail))


def _is_scenario(obj: object) -> bool:
    from ..scenario import Scenario

    return isinstance(obj, Scenario)


__all__ = ["Plan", "plan"]
