"""Failure-tolerant planner (paper Sections III-IV, algorithm steps 1-4).

1. M_s, M_g: the self-motion manifolds of the start and goal poses (or a pinned θ_s).
2. Candidates: the obstacle-free arcs of M_s and M_g (certified, collision/certify.py).
3. Necessary condition (eq. 6), solved exactly for θ_s: the feasible θ_s of each goal arc
   (necessary.py), paired with windows γ_g of the arc holding one hit of every tolerated
   joint, tried best estimated score first (``_PairQueue``); with ``planner.fallback`` the
   joints that cannot be met are dropped instead of failing.
4. Sufficient condition: a certified triangulated surface of monotonic paths from θ_s to
   γ_g (builder.py, surface.py); the next pair is tried when one fails.

Why this shape: steps 2-4 run inside one time budget (``planner.time_budget_s``): ``plan``
does step 1 and hands a frozen ``SearchContext`` (the inputs) and a ``SearchProgress`` (stage,
what was tried, timing, dropped joints) to ``_search``; long certifications call
``progress.check`` through ``certify.budget_check``, so a PlanningError names the stage and
what was tried. Progress goes to stderr (tqdm) when a plan runs over a second in a terminal.
The result is a Plan (plan.py), whose escapes are in escape.py. The full description of
each step is in docs/planning.md.
"""

from __future__ import annotations

import heapq
import os
import sys
import time
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np
from tqdm import tqdm

from ..collision.scene import Scene
from ..errors import InputError, PlanningError, UnreachableError
from ..kinematics.angles import TWO_PI
from ..kinematics.ik import newton_project
from ..kinematics.robot import Robot
from ..collision.certify import budget_check
from ..kinematics.pose import Pose
from .builder import SurfaceBuilder
from .manifolds import SelfMotionManifold, free_arcs_many, self_motion_manifolds_many, trace_manifold
from .measures import ToleranceMeasures, tolerance_measures
from .necessary import (
    Shortfall,
    coincident_joints,
    crossings,
    joint_ranges,
    shift_multiples,
    start_candidates,
    CandidatePair,
    window_pair,
    window_score,
    windows,
    WINDOWS_PER_ARC,
)
from .live_plan import Plan
from .options import EXACT_TOL, Deadline, PlannerOptions

if TYPE_CHECKING:
    from ..scenario.format import Scenario

MSG_START_COLLIDES = "start: θ_s touches an obstacle (clearance {c:.4f} m < margin {m} m)"
MSG_NO_FREE_GOAL = "goal: no obstacle-free arc on any goal self-motion manifold (obstacles block all of M_g)"
MSG_NO_FREE_START = "start: no obstacle-free configuration on any start self-motion manifold"
#: ``{detail}``: each joint violated at the closest θ_s, e.g. "θ_s2 is 3.10° outside the arc's θ_2 range".
MSG_NECESSARY = ("necessary condition (eq. 6) fails: H_{joint}(θ_s) crosses no obstacle-free arc of M_g "
                 "for any θ_s on M_s (closest: {detail})")
MSG_SUFFICIENT = ("sufficient condition fails: no collision-free failure surface after {pairs} (θ_s, γ_g) pairs "
                  "({detail})")
#: planner.tolerate names a critical joint and planner.fallback is false.
MSG_TOLERATE_CRITICAL = ("planner.tolerate: joint {joint} is critical (its self-motion excursion is too small "
                         "to cross any H_{joint}); remove it or set planner.fallback = true")
#: Every requested joint is critical (or was dropped): nothing is left to tolerate.
MSG_NONE_TOLERABLE = ("planner.tolerate: no requested joint can be tolerated (requested: {requested}; critical: "
                      "{critical}); request other joints or use tolerate = \"all\"")
#: Reason recorded for a requested critical joint that was dropped.
WHY_CRITICAL = "critical: its self-motion excursion on M_g/M_s is below the critical threshold"
#: Reason recorded for a joint dropped by the fallback (eq. 6 has no room for its hyperplane).
WHY_NECESSARY = ("necessary condition (eq. 6): no θ_s on M_s has H_{joint}(θ_s) cross an obstacle-free goal arc "
                 "together with the other tolerated joints (closest: {deg:.2f}° outside the arc's θ_{joint} range)")
#: A plan runs this long [s] before a progress bar appears on stderr (terminals only).
PROGRESS_DELAY_S = 1.0
#: (goal arc, θ_s) combinations expanded into windows at a time, nearest first (_PairQueue).
EXPAND_BATCH = 16
#: Every PROXY_STRIDE-th arc sample is used for the θ_s-to-arc distance that ranks them.
PROXY_STRIDE = 4


def _best_shortfall(shorts: list[Shortfall]) -> Shortfall:
    """The goal arc closest to meeting eq. 6: fewest violated joints, then smallest deficit."""
    return min(shorts, key=lambda sf: (len(sf.violated), sf.deficit))


class _PairQueue:
    """(θ_s, γ_g) windows, tried best estimated score (``necessary.window_score``) first within
    batches of θ_s candidates: the (goal arc, θ_s) combinations are ranked by the weighted,
    wrap-aware distance from θ_s to the arc (a lower bound of their windows' scores) and
    expanded into windows EXPAND_BATCH at a time, when the windows expanded so far are used up.
    Each window is made exact (``window_pair``) only when popped."""

    def __init__(self, robot: Robot, arcs: list[np.ndarray], per_arc: list, tolerant: list[int],
                 critical_all: set[int], requested: frozenset[int]):
        self.robot, self.tolerant, self.critical_all, self.requested = robot, tolerant, critical_all, requested
        self.heap: list = []
        self.count = 0
        #: windows handed out so far
        self.popped = 0
        todo = []
        for ia, (a, cands) in enumerate(zip(arcs, per_arc)):
            if not cands:
                continue
            C = np.array([c.theta_s for c in cands])
            sub = a[::PROXY_STRIDE]
            D = np.abs(robot.wrap_delta(C[:, None, :] - sub[None])) @ robot.lipschitz
            todo += [(float(d), ia, k) for k, d in enumerate(D.min(axis=1))]
        todo.sort()
        ranges = {ia: joint_ranges(robot, arcs[ia]) for ia in {e[1] for e in todo}}
        self.todo = [(arcs[ia], per_arc[ia][k].theta_s, ranges[ia]) for _, ia, k in todo]

    def _expand(self) -> None:
        robot = self.robot
        batch, self.todo = self.todo[:EXPAND_BATCH], self.todo[EXPAND_BATCH:]
        for a, th, r in batch:
            coinc = coincident_joints(robot, th, a, self.critical_all) & self.requested
            shifted = a + TWO_PI * shift_multiples(robot, r, th, self.critical_all - coinc, a[0])[0]
            hits = {i: crossings(shifted, th, i) for i in self.tolerant}
            if any(not h for h in hits.values()):
                continue
            for win in windows(hits, WINDOWS_PER_ARC):
                heapq.heappush(self.heap, (window_score(robot, th, shifted, win), self.count,
                                           (th, shifted, hits, win, coinc)))
                self.count += 1

    def pop(self) -> tuple | None:
        """The next (θ_s, shifted arc, hits, window, coincident joints), or None when exhausted."""
        while not self.heap and self.todo:
            self._expand()
        if not self.heap:
            return None
        self.popped += 1
        return heapq.heappop(self.heap)[2]


class _Progress:
    """A tqdm bar on stderr that appears only after PROGRESS_DELAY_S, and only in a terminal."""

    def __init__(self, total: int, desc: str):
        self.bar = None
        try:
            if sys.stderr.isatty():
                self.bar = tqdm(total=total, desc=desc, unit="pair", file=sys.stderr, delay=PROGRESS_DELAY_S,
                                leave=False)
        except Exception:  # pragma: no cover - progress is cosmetic
            self.bar = None

    def update(self) -> None:
        if self.bar is not None:
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


@dataclass(frozen=True)
class SearchContext:
    """The inputs of steps 2-4 (``_search``), fixed once step 1 is done."""

    scenario: Scenario
    opts: PlannerOptions
    """The planner options (with the run's time budget)."""
    rng: np.random.Generator
    """The plan's Generator (the surface builder draws from it)."""
    robot: Robot
    scene: Scene
    checks0: int
    """``scene.checks`` before planning (the plan records the difference)."""
    goal: Pose
    start_pose: Pose
    theta_s: np.ndarray | None
    """(dof,) the pinned θ_s [rad], or None (θ_s is searched on M_s)."""
    mg: list[SelfMotionManifold]
    """Goal self-motion manifolds."""
    ms: list[SelfMotionManifold]
    """Start self-motion manifolds (θ_s's own one when pinned)."""
    requested: frozenset[int]
    """0-based joints the options ask to tolerate."""
    critical_all: frozenset[int]
    """0-based joints critical on M_g or M_s."""
    meas_g: ToleranceMeasures
    meas_s: ToleranceMeasures
    t0: float
    """Start of the plan [s] (perf_counter)."""


@dataclass
class SearchProgress:
    """What the search has reached, for the time budget's error and the plan record: the
    stage and what it tried (``check`` raises PlanningError naming them once the budget is
    spent), the timing per stage [s] and the joints dropped so far (0-based -> reason)."""

    deadline: Deadline
    stage: str = "manifolds"
    tried: str = ""
    timing: dict[str, float] = field(default_factory=dict)
    dropped: dict[int, str] = field(default_factory=dict)

    def at(self, stage: str, tried: str) -> None:
        """Enter ``stage``, having tried ``tried`` so far."""
        self.stage, self.tried = stage, tried

    def check(self) -> None:
        """``Deadline.check`` with the current stage and what it tried."""
        self.deadline.check(self.stage, self.tried)


def _check_scenario_arg(scenario: object) -> None:
    """InputError unless ``scenario`` is a Scenario (a path is named: load it first). Duck-typed:
    planning sits below the scenario package and must not import it."""
    if isinstance(scenario, (str, os.PathLike)):
        raise InputError(f"scenario: expected a Scenario, got the path {str(scenario)!r}; "
                         "load it first: ft.plan(ft.load_scenario(path))")
    if not all(hasattr(scenario, a) for a in ("planner", "robot", "scene", "goal_pose", "start_config")):
        raise InputError(f"scenario: expected a Scenario (ft.load_scenario or ft.random_scenario), "
                         f"got {type(scenario).__name__}")


def plan(scenario: Scenario, rng: np.random.Generator | None = None, time_budget_s: float | None = None) -> Plan:
    """Plan a failure-tolerant motion for a scenario (see module docstring); PlanningError if none.

    ``time_budget_s`` [s] overrides ``scenario.planner.time_budget_s`` (CLI ``--time-budget``);
    it bounds the search only, so it is not part of the plan's input binding. Planning and
    reachability errors of a scenario read from a file start with its path, as its other errors do."""
    _check_scenario_arg(scenario)
    try:
        return _plan(scenario, rng, time_budget_s)
    except (PlanningError, UnreachableError) as exc:
        where = getattr(scenario, "path", None)
        if not where or str(exc).startswith(f"{where}: "):
            raise
        raise type(exc)(f"{where}: {exc}") from None


def _plan(scenario: Scenario, rng: np.random.Generator | None, time_budget_s: float | None) -> Plan:
    opts = scenario.planner
    t0 = time.perf_counter()
    if time_budget_s is not None:
        opts = replace(opts, time_budget_s=time_budget_s)  # validated by PlannerOptions
    progress = SearchProgress(Deadline(opts.time_budget_s, t0))
    rng = np.random.default_rng(opts.seed) if rng is None else rng
    if not isinstance(rng, np.random.Generator):
        raise InputError(f"rng: expected numpy.random.Generator, got {type(rng).__name__}")
    robot: Robot = scenario.robot
    requested = set(opts.tolerated(robot.dof))
    scene: Scene = scenario.scene()
    checks0 = scene.checks
    gap = opts.manifold_gap_rad
    goal = scenario.goal_pose
    # step 1: manifolds (goal and start pose discovered in lockstep, as one after the other)
    ts = None
    pinned = scenario.start_config is not None
    if pinned:
        ts = robot.check_q(scenario.start_config, "start.configuration")
        start_pose = robot.forward(ts)
    elif scenario.start_pose is not None:
        start_pose = scenario.start_pose
    else:
        raise InputError("start: the scenario has neither a start pose nor a start configuration")
    progress.at("manifolds", f"discovering the {'goal manifolds' if pinned else 'goal and start manifolds'}")
    found = self_motion_manifolds_many(robot, [goal] if pinned else [goal, start_pose], rng, opts.ik_seeds, gap,
                                       names=["goal", "start"], check=progress.check)
    mg = found[0]
    progress.deadline.check("manifolds", f"{len(mg)} goal manifolds traced")
    # with θ_s pinned, only θ_s's own manifold is needed
    ms = [trace_manifold(robot, start_pose, ts, gap)] if ts is not None else found[1]
    progress.timing["manifolds"] = time.perf_counter() - t0
    progress.deadline.check("manifolds", f"{len(mg)} goal and {len(ms)} start manifolds traced")
    meas_g = tolerance_measures(mg)
    meas_s = tolerance_measures(ms)
    critical_all = set(i - 1 for i in meas_g.critical_joints) | set(i - 1 for i in meas_s.critical_joints)
    if opts.tolerate != "all":
        for i in sorted(requested & critical_all):
            if not opts.fallback:
                raise PlanningError(MSG_TOLERATE_CRITICAL.format(joint=i + 1))
            progress.dropped[i] = WHY_CRITICAL
    ctx = SearchContext(scenario, opts, rng, robot, scene, checks0, goal, start_pose, ts, mg, ms,
                        frozenset(requested), frozenset(critical_all), meas_g, meas_s, t0)
    # steps 2-4 (long certifications check the budget as they go: budget_check)
    progress.at("candidates", "")
    with budget_check(progress.check):
        return _search(ctx, progress)


def _search(ctx: SearchContext, progress: SearchProgress) -> Plan:
    """Steps 2-4 of ``plan`` (inside its time-budget scope)."""
    t1 = time.perf_counter()
    robot, scene, opts, goal, start_pose, ts = ctx.robot, ctx.scene, ctx.opts, ctx.goal, ctx.start_pose, ctx.theta_s
    mg, ms, critical_all, timing, dropped = ctx.mg, ctx.ms, set(ctx.critical_all), progress.timing, progress.dropped
    deadline = progress.deadline
    tolerant = sorted(ctx.requested - ctx.critical_all)
    if ts is not None:
        c = scene.clearance(ts)
        if c < scene.margin:
            raise PlanningError(MSG_START_COLLIDES.format(c=c, m=scene.margin))
    # the obstacle-free arcs of all goal (and start) manifolds, clearances evaluated in batches
    progress.tried = f"certifying the obstacle-free arcs of {len(mg)} goal" + (
        "" if ts is not None else f" and {len(ms)} start") + " manifolds"
    per_manifold = free_arcs_many(mg if ts is not None else mg + ms, scene)
    goal_free = [a for arcs in per_manifold[: len(mg)] for a in arcs]
    if ts is not None:
        start_free = [m.configs for m in ms]
        start_arcs = [ts[None]]
    else:
        start_free = [a for arcs in per_manifold[len(mg):] for a in arcs]
        if not start_free:
            raise PlanningError(MSG_NO_FREE_START)
        start_arcs = start_free
    deadline.check("candidates", f"obstacle-free arcs of {len(mg)} goal and {len(ms)} start manifolds")
    if not goal_free:
        raise PlanningError(MSG_NO_FREE_GOAL)
    # a closed loop free all around: allow windows across its seam
    arcs = []
    for a in goal_free:
        closes = len(a) > 2 and np.abs(robot.wrap_delta(a[-1] - a[0])).max() < 1e-9
        arcs.append(np.vstack([a, a[1:] + (a[-1] - a[0])]) if closes else a)
    timing["candidates"] = time.perf_counter() - t1
    # step 3: necessary condition, exact θ_s search per goal arc
    t2 = time.perf_counter()
    progress.at("necessary", f"θ_s feasible sets of {len(arcs)} goal arcs")

    def project(q: np.ndarray) -> np.ndarray | None:
        qp, res, _ = newton_project(robot, q, start_pose, tol=EXACT_TOL, max_iter=30)
        return qp if res <= 1e-10 else None

    def clear_ok(q: np.ndarray) -> bool:
        return bool(scene.clearance(q) >= scene.margin)

    while True:
        per_arc = []
        shorts = []
        for a in arcs:
            cands, sf = start_candidates(robot, project, start_arcs, a, tolerant, opts.start_candidates,
                                         opts.path_spacing_rad, clear_ok)
            per_arc.append(cands)
            if sf is not None:
                shorts.append(sf)
        deadline.check("necessary", f"θ_s feasible sets of {len(arcs)} goal arcs")
        if any(per_arc):
            break
        best = _best_shortfall(shorts)
        viol = sorted(best.violated, key=lambda i: -best.deficits[i])
        detail = ", ".join(f"θ_s{i + 1} is {np.degrees(best.deficits[i]):.2f}° outside the arc's θ_{i + 1} range"
                           for i in viol)
        if not viol:  # feasible only between samples of M_s, and the projection failed there
            raise PlanningError(MSG_NECESSARY.format(
                joint=best.joint + 1,
                detail="feasible θ_s only between samples of M_s, not projectable onto the start"))
        if not opts.fallback or len(viol) >= len(tolerant):
            raise PlanningError(MSG_NECESSARY.format(joint=viol[0] + 1, detail=detail))
        for i in viol:
            dropped[i] = WHY_NECESSARY.format(joint=i + 1, deg=float(np.degrees(best.deficits[i])))
        tolerant = [i for i in tolerant if i not in viol]
    # windows of the (candidate, arc) combinations, best estimated score first (lazily expanded)
    queue = _PairQueue(robot, arcs, per_arc, tolerant, critical_all, ctx.requested)
    timing["necessary"] = time.perf_counter() - t2
    # step 4: failure surface
    t3 = time.perf_counter()
    progress.stage = "surface"
    builder = SurfaceBuilder(scene, opts, ctx.rng, deadline=deadline)
    reasons: list[str] = []
    n_pairs = opts.max_pairs
    bar = _Progress(n_pairs, "surface")
    n_try = 0
    built = None
    chosen: CandidatePair | None = None
    try:
        while n_try < opts.max_pairs:
            item = queue.pop()
            if item is None:
                if queue.popped == 0 and not tolerant:  # every requested joint critical or dropped
                    raise PlanningError(MSG_NONE_TOLERABLE.format(
                        requested=", ".join(str(j + 1) for j in sorted(ctx.requested)) or "none",
                        critical=", ".join(str(j + 1) for j in sorted(ctx.critical_all)) or "none"))
                if queue.popped == 0:
                    raise PlanningError(MSG_NECESSARY.format(
                        joint=tolerant[0] + 1,
                        detail=f"{sum(map(len, per_arc))} feasible θ_s gave no usable window"))
                break
            th, shifted, hits, win, coinc = item
            pair = window_pair(robot, goal, th, shifted, hits, win, coinc)
            if pair is None:
                continue
            n_try += 1
            builder.tried = (f"{n_try - 1} of up to {n_pairs} (θ_s, γ_g) pairs tried"
                             + (f", last: {reasons[-1]}" if reasons else ""))
            progress.tried = builder.tried
            deadline.check("surface", builder.tried)
            built, why = builder.build(pair)
            bar.update()
            if built is None:
                reasons.append(why or "no surface")
                continue
            chosen = pair
            break
    finally:
        bar.close()
    if built is None or chosen is None:
        detail = reasons[0] if reasons else "no pair"
        raise PlanningError(MSG_SUFFICIENT.format(pairs=n_try, detail=detail))
    pair = chosen
    paths, kinds, us = built
    timing["surface"] = time.perf_counter() - t3
    timing["total"] = time.perf_counter() - ctx.t0
    lengths = [robot.path_length(P) for P in paths]
    coinc = pair.coincident
    for i in coinc:
        dropped.pop(i, None)
    critical = tuple(sorted(i + 1 for i in critical_all - coinc))
    tolerant_set = set(tolerant) | set(coinc)
    tolerant_1 = tuple(i + 1 for i in range(robot.dof) if i in tolerant_set)
    hits_out: list[float | None] = []
    for i in range(robot.dof):
        if i not in tolerant_set:
            hits_out.append(None)
        elif i in coinc:
            hits_out.append(0.0)
        else:
            hits_out.append(float(min(pair.hits[i])) if pair.hits[i] else None)
    return Plan(
        robot=robot,
        scene=scene,
        surface_certified=True,
        robot_spec=robot.robot_spec,
        obstacles=scene.obstacles,
        self_collision=scene.self_collision,
        floor=scene.floor,
        scenario_name=getattr(ctx.scenario, "name", ""),
        start_pose=start_pose,
        goal_pose=goal,
        theta_s=pair.theta_s.copy(),
        gamma_g=pair.window,
        gamma_u=pair.u,
        hyperplane_hits=tuple(hits_out),
        hits_all=tuple(tuple(h) for h in pair.hits),
        critical_joints=critical,
        tolerant_joints=tolerant_1,
        coincident_joints=tuple(sorted(i + 1 for i in coinc)),
        dropped_joints=tuple((i + 1, dropped[i]) for i in sorted(dropped)),
        surface_u=us,
        surface_paths=paths,
        path_kinds=tuple(kinds),
        nominal_index=int(np.argmin(lengths)),
        margin_m=scene.margin,
        resolution_rad=float(np.abs(np.diff(paths, axis=1)).max()),
        collision_checks=int(scene.checks - ctx.checks0),
        timing_s=timing,
        measures={"goal": ctx.meas_g.to_dict(), "start": ctx.meas_s.to_dict()},
        manifold_start=tuple(start_free),
        manifold_goal=tuple(goal_free),
        pairs_tried=n_try,
    )


__all__ = ["plan", "SearchContext", "SearchProgress"]
