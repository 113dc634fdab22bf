"""Self-motion manifolds f^-1(x) of an r = 1 arm (paper eq. 1, Section V): tracing and discovery.

A manifold is traced by predictor-corrector continuation along the Jacobian null vector
(predict ``q + h n``, correct back onto the pose with min-norm Newton steps, adapt h), with
consecutive samples never more than ``gap`` [rad] apart in the ∞-norm and the null vector
turning by less than ``MAX_TURN`` between them. Joint space is a torus on hinges whose limits
are not enforced (``Robot.wraps``), so a curve that comes back modulo 2 pi is closed; with
limits enforced a curve ends where it would leave them. Tracing is batched and stitched
(:mod:`.tracing`); every trace ends by closure, a limit, a singularity or its budget.

Discovery (``self_motion_manifolds``, ``self_motion_manifolds_many`` for several poses in
lockstep) finds every disjoint manifold of a pose: batched IK from seeds, exact branch flips
(symmetries of S-R-S wrist/shoulder/elbow groups) as further starts, and confirmation rounds
of fresh uniform seeds until nothing new appears (at most ``MAX_SEEDS`` IK solves), each pose
from its own seed stream. With limits enforced it runs on the arm's unlimited twin (closed
loops, every exact flip usable) and ``clip_to_limits`` cuts the loops to the limits.
``free_arcs`` / ``free_arcs_many`` cut the obstacle-free arcs with the certification bound.

Why: the manifolds are the candidates of the whole planner and the source of the tolerance
measures; missing one could miss a plan. Completeness and the rounds: docs/planning.md.
"""

from __future__ import annotations

import itertools
import weakref
from dataclasses import dataclass, field
from enum import StrEnum
from collections.abc import Callable, Sequence

import mujoco
import numpy as np

from ..collision.certify import certified_polyline, segment_certified, segment_weights, stretches_certified
from ..collision.scene import Scene
from ..errors import FTError, InputError, UnreachableError
from ..kinematics.angles import TWO_PI, wrap_to_pi
from ..kinematics.batch import BatchKinematics
from ..kinematics.ik import random_configuration, solve_ik_batch
from ..kinematics.newton import newton_step
from ..kinematics.pose import Pose
from ..kinematics.robot import Robot
from .tracing import (CLOSED, LIMIT, MAX_TURN, SAMPLES, SINGULAR, TRACE_TOL, TRAVEL_TURNS,
                      Component, correct_batch, jump_starts, nearest_distance, spread, trace_stitched)

#: Default max ∞-norm joint gap between consecutive samples [rad].
DEFAULT_GAP = 0.02
#: Uniform IK seeds of every discovery round after the first (step 3); discovery stops after a
#: round in which all of them (and the flip seeds) converged to known manifolds (or failed).
CONFIRM = 64
#: Most IK solves of one discovery.
MAX_SEEDS = 2048
#: Samples of a new manifold to which the inexact branch flips are applied (discovery step 2).
FLIP_SAMPLES = 2
#: Most lane starts of one discovery round (IK solutions and their flip images, 2 gap apart).
MAX_STARTS = 256
#: Sample budget of one trace direction.
MAX_SAMPLES = 200_000


class EndReason(StrEnum):
    """Why one end of a traced manifold stopped (the JSON/text value is the string)."""

    CLOSED = "closed"
    """The curve came back to its first sample (mod 2 pi): a loop."""
    SINGULAR = "singular"
    """The step size fell below its minimum (a singularity or a fold of the curve)."""
    LIMIT = "limit"
    """A joint limit was crossed (only with joint limits enforced)."""
    SAMPLES = "samples"
    """The budget ran out: ``max_samples`` samples or a travel of dof * 2 pi * TRAVEL_TURNS [rad]."""


@dataclass(frozen=True)
class SelfMotionManifold:
    """One connected self-motion manifold (a 1-D curve) of a pose."""

    configs: np.ndarray
    """(N, dof) samples [rad], continuous (unwrapped) along the curve; consecutive samples
    at most ``gap`` apart (∞-norm)."""
    closed: bool
    """True if the curve is a loop: the sample after the last is ``configs[0] + 2 pi wrap``."""
    wrap: np.ndarray
    """(dof,) int: 2 pi multiples per joint picked up going once around a closed loop."""
    end_reasons: tuple[EndReason, EndReason]
    """Why each end stopped (backward end, forward end)."""
    gap: float
    """The sampling bound [rad] (∞-norm between consecutive samples)."""
    pose: Pose = field(repr=False)

    @property
    def excursion(self) -> np.ndarray:
        """(dof,) range of each joint over the manifold [rad] (2 pi for a joint that winds)."""
        rng = self.configs.max(axis=0) - self.configs.min(axis=0)
        rng = np.where(self.wrap != 0, TWO_PI, np.minimum(rng, TWO_PI))
        return rng

    def closure_point(self) -> np.ndarray:
        """(dof,) the point after the last sample of a closed loop: configs[0] + 2 pi wrap."""
        return self.configs[0] + TWO_PI * self.wrap

    def loop(self) -> np.ndarray:
        """(N+1, dof) samples including the closing point (closed) or the samples (open)."""
        if self.closed:
            return np.vstack([self.configs, self.closure_point()[None]])
        return self.configs

    def distance_to(self, robot: Robot, q: np.ndarray) -> float:
        """Wrap-aware ∞-norm distance from ``q`` (dof,) to the nearest sample [rad]."""
        d = robot.wrap_delta(self.configs - q)
        return float(np.abs(d).max(axis=1).min())

    def free_arcs(self, scene: Scene, max_depth: int = 8) -> list[np.ndarray]:
        """Maximal continuous obstacle-free arcs [(K, dof) arrays], with the scene's margin.

        The chords between samples are certified, not only the samples: a chord a-b is free
        when ``c_a + c_b - w(a, b) >= 2 margin`` (clearance c is 1-Lipschitz in the weighted
        joint distance w, see Robot.lipschitz); otherwise the curve is refined there with a
        new manifold sample (the projected chord midpoint), up to ``max_depth`` halvings.
        For a closed loop, the arcs that meet at the seam are joined; a loop free all around
        comes back as one array ending with its closing point.
        """
        return free_arcs_many([self], scene, max_depth)[0]


#: Samples per stretch of a manifold whose interior samples free_arcs_many may skip (every
#: STRETCH-th sample's clearance is evaluated first).
STRETCH = 4


def free_arcs_many(manifolds: Sequence[SelfMotionManifold], scene: Scene,
                   max_depth: int = 8) -> list[list[np.ndarray]]:
    """``SelfMotionManifold.free_arcs`` of each manifold, with batched clearance evaluations.

    Only every STRETCH-th sample's per-geom clearance is evaluated first (one batch for all
    manifolds); a stretch between two of them whose every chord is certified by an end's
    clearance and the per-geom Lipschitz bound (``certify.stretches_certified``) needs no more, the other
    samples are evaluated in a second batch. The certification then runs as on all samples
    (``certified_polyline``, the skipped samples given clearance +inf, which certifies their
    chords, as their true clearances do): the same refined samples and arcs.
    """
    m = scene.margin
    W = scene.geom_lipschitz
    s = STRETCH
    loops = [mf.loop() for mf in manifolds]
    anchors = [np.unique(np.append(np.arange(0, len(P), s), len(P) - 1)) for P in loops]
    CA = scene.clearance_geoms(np.vstack([P[i] for P, i in zip(loops, anchors)]))
    splits = np.cumsum([len(i) for i in anchors])[:-1]
    clears, rest = [], []
    for P, idx, Ca in zip(loops, anchors, np.split(CA, splits)):
        clear = np.full((len(P), CA.shape[1]), np.inf)
        clear[idx] = Ca
        todo = np.zeros(len(P), dtype=bool)
        if len(P) > 1:
            free = stretches_certified(P, Ca, W, m, s)
            for t in np.flatnonzero(~free):
                todo[t * s + 1 : min(t * s + s, len(P) - 1)] = True
        clears.append(clear)
        rest.append(np.flatnonzero(todo))
    if any(len(r) for r in rest):
        CR = scene.clearance_geoms(np.vstack([P[r] for P, r in zip(loops, rest)]))
        for clear, r, Cr in zip(clears, rest, np.split(CR, np.cumsum([len(r) for r in rest])[:-1])):
            clear[r] = Cr
    out = []
    for mf, pts, clear in zip(manifolds, loops, clears):
        out.append(_arcs(mf, *_certify(scene, mf.pose, pts, clear, m, max_depth), m))
    return out


def _certify(scene: Scene, pose: Pose, P: np.ndarray, clear: np.ndarray, margin: float,
             max_depth: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``certified_polyline`` of P (N, dof) with per-geom clearances ``clear`` (N, G), called only
    on the runs of segments that ``segment_certified`` does not pass (it treats every segment on
    its own, so the result is the same). Returns (refined points, free per segment, clearance per point)."""
    low = clear.min(axis=1)
    if len(P) < 2:
        return P, np.zeros(0, dtype=bool), low
    ok = segment_certified(segment_weights(P[1:], P[:-1], scene.geom_lipschitz), clear[:-1], clear[1:], margin)
    if ok.all():
        return P, ok, low
    robot = scene.robot
    bad = np.flatnonzero(~ok)
    brk = np.flatnonzero(np.diff(bad) > 1)
    runs = zip(bad[np.r_[0, brk + 1]], bad[np.r_[brk, len(bad) - 1]])  # (first, last) bad segment
    q_parts, c_parts, ok_parts = [P[:1]], [low[:1]], []
    done = 0  # segments before ``done`` are assembled
    for i, j in runs:
        q_parts.append(P[done + 1 : i + 1])
        c_parts.append(low[done + 1 : i + 1])
        ok_parts.append(ok[done:i])
        rq, rok, rc = certified_polyline(scene, P[i : j + 2], margin, project=lambda q: _project(robot, q, pose),
                                         max_depth=max_depth, clear=clear[i : j + 2])
        q_parts.append(rq[1:])
        c_parts.append(rc[1:])
        ok_parts.append(rok)
        done = j + 1
    q_parts.append(P[done + 1 :])
    c_parts.append(low[done + 1 :])
    ok_parts.append(ok[done:])
    return np.vstack(q_parts), np.concatenate(ok_parts), np.concatenate(c_parts)


def _arcs(mf: SelfMotionManifold, refined: np.ndarray, free_seg: np.ndarray, clear: np.ndarray,
          margin: float) -> list[np.ndarray]:
    """The maximal free arcs of a certified polyline of ``mf`` (free_arcs)."""
    arcs: list[list[int]] = []
    cur: list[int] = []
    for k in range(len(refined)):
        if clear[k] < margin:
            if len(cur) > 1:
                arcs.append(cur)
            cur = []
            continue
        if not cur:
            cur = [k]
        elif free_seg[k - 1]:
            cur.append(k)
        else:
            if len(cur) > 1:
                arcs.append(cur)
            cur = [k]
    if len(cur) > 1:
        arcs.append(cur)
    out = [refined[a] for a in arcs]
    if mf.closed and len(arcs) >= 1:
        whole = len(arcs) == 1 and arcs[0][0] == 0 and arcs[0][-1] == len(refined) - 1
        if not whole and len(arcs) >= 2 and arcs[0][0] == 0 and arcs[-1][-1] == len(refined) - 1:
            # join the arc through the seam: last arc + first arc shifted by 2 pi wrap
            first = refined[arcs[0]] + TWO_PI * mf.wrap
            joined = np.vstack([refined[arcs[-1]], first[1:]])
            out = [joined] + out[1:-1]
    return out


def _project(robot: Robot, q: np.ndarray, pose: Pose) -> np.ndarray:
    q, _, _ = _correct(robot, q, pose, max_iter=12)
    return q


def _correct(robot: Robot, q: np.ndarray, pose: Pose, max_iter: int = 6):
    """Gauss-Newton min-norm correction onto the pose (newton_step). Returns (q, residual, J at q)."""
    q = np.array(q, dtype=float)
    for it in range(max_iter + 1):
        e, J = robot.task_error_and_jacobian(q, pose)
        res = float(np.abs(e).max())
        if res < TRACE_TOL or it == max_iter:
            return q, res, J
        q += newton_step(J, e)
    return q, res, J  # pragma: no cover


_REASONS = {CLOSED: EndReason.CLOSED, SINGULAR: EndReason.SINGULAR, LIMIT: EndReason.LIMIT,
            SAMPLES: EndReason.SAMPLES}


def _manifold(c: Component, gap: float, pose: Pose) -> SelfMotionManifold:
    return SelfMotionManifold(c.configs, c.closed, c.wrap, (_REASONS[c.ends[0]], _REASONS[c.ends[1]]), gap, pose)


def _check_trace_args(robot: Robot, gap: float) -> None:
    if robot.redundancy != 1:
        raise InputError(f"robot {robot.name!r}: self-motion tracing needs r = 1, robot has r = {robot.redundancy}")
    if not (np.isfinite(gap) and gap > 0):
        raise InputError(f"gap: must be > 0 [rad], got {gap!r}")


def trace_many(
    robot: Robot,
    poses: Pose | Sequence[Pose],
    Q0: np.ndarray,
    gap: float = DEFAULT_GAP,
    max_samples: int = MAX_SAMPLES,
    kin: BatchKinematics | None = None,
) -> list[SelfMotionManifold]:
    """Trace the manifold through each row of Q0 (M, dof) [rad] separately, all in lockstep (batched).

    ``poses``: one Pose for all rows or one per row. Rows are projected onto their pose first
    (UnreachableError if one is not on it). With the default budget, coarse jumps along each
    row's manifold (tracing.jump_starts) add lane starts, stitched with the row's own lanes.
    A loop starts at its row; an arc runs from its backward end through the row to its forward end.
    """
    _check_trace_args(robot, gap)
    kin = kin or BatchKinematics(robot)
    Q0 = np.array(Q0, dtype=float).reshape(-1, robot.dof)
    M = len(Q0)
    plist = [poses] * M if isinstance(poses, Pose) else list(poses)
    tp = np.stack([p.position for p in plist])
    tR = np.stack([p.rotation for p in plist])
    Q0, res, J0 = correct_batch(kin, Q0, tp, tR, max_iter=30)
    if np.any(res > 1e-9):
        raise UnreachableError(f"q0: not on the pose (task residual {res.max():.3g}); solve IK first")
    # more starts on each row's manifold (fewer lockstep iterations); with a smaller sample
    # budget each row is traced from itself only, so the budget counts samples per direction
    X, xrow = jump_starts(kin, Q0, J0, tp, tR) if max_samples >= MAX_SAMPLES else (Q0[:0], np.zeros(0, dtype=int))
    X, xrow = X[np.argsort(xrow, kind="stable")], np.sort(xrow, kind="stable")
    starts, group = np.vstack([Q0, X]), np.concatenate([np.arange(M), xrow])
    keep = spread(starts, 2 * gap, robot.wraps, group)  # rows come first: always kept
    starts, group = starts[keep], group[keep]
    _, _, J = correct_batch(kin, starts, tp[group], tR[group], max_iter=0)
    comps = trace_stitched(kin, starts, J, tp[group], tR[group], group, gap, max_samples)
    # a component belongs to the row it was assembled from: its smallest start (rows come first);
    # an open arc lists its starts from its backward end, so its first start may be a jump start
    return [_manifold(c, gap, plist[min(c.starts)]) for c in comps if min(c.starts) < M]


def trace_manifold(
    robot: Robot, pose: Pose, q0: np.ndarray, gap: float = DEFAULT_GAP, max_samples: int = MAX_SAMPLES
) -> SelfMotionManifold:
    """Trace the self-motion manifold of ``pose`` through ``q0`` (dof,) [rad] (projected first)."""
    _check_trace_args(robot, gap)
    q0 = robot.check_q(q0, "q0")
    return trace_many(robot, pose, q0[None], gap, max_samples)[0]


def branch_flips(robot: Robot, kin: BatchKinematics | None = None) -> list[tuple[np.ndarray, np.ndarray, bool]]:
    """The arm's branch flips q -> sign * q + shift, as (sign (dof,), shift (dof,) [rad], exact).

    Candidates: each triple of consecutive hinges (q_i + pi, -q_i+1, q_i+2 + pi), then each
    hinge + pi. ``exact``: the flip keeps the tool pose (checked at 4 fixed configurations to
    1e-9), i.e. it maps every manifold of every pose onto a manifold of the same pose.
    """
    kin = kin or BatchKinematics(robot)
    dof = robot.dof
    hinge = np.array([robot.model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE for j in range(dof)])
    cands: list[tuple[np.ndarray, np.ndarray]] = []
    for i in range(dof - 2):
        if hinge[i : i + 3].all():
            sign, shift = np.ones(dof), np.zeros(dof)
            sign[i + 1] = -1.0
            shift[i] = shift[i + 2] = np.pi
            cands.append((sign, shift))
    for i in np.flatnonzero(hinge).tolist():
        sign, shift = np.ones(dof), np.zeros(dof)
        shift[i] = np.pi
        cands.append((sign, shift))
    Q = np.random.default_rng(0).uniform(-np.pi, np.pi, (4, dof))  # fixed probe configurations
    p0, R0, _, _ = kin.frames(Q)
    out = []
    for sign, shift in cands:
        p, R, _, _ = kin.frames(Q * sign + shift)
        exact = bool(np.abs(p - p0).max() < 1e-9 and np.abs(R - R0).max() < 1e-9)
        out.append((sign, shift, exact))
    return out


def _distance_to_samples(robot: Robot, P: np.ndarray, C: np.ndarray, bound: float) -> np.ndarray:
    """(len(P),) wrap-aware ∞-norm distance from each row of P to the nearest row of C [rad],
    exact up to ``bound`` (inf beyond it)."""
    return nearest_distance(P, C, robot.wraps, bound)


def _flip_group(robot: Robot, flips) -> list[tuple[np.ndarray, np.ndarray]]:
    """The group generated by the exact branch flips, as (sign (dof,), shift (dof,) [rad]), identity first.

    An exact flip q -> sign * q + shift keeps the tool pose and the ∞-norm of joint differences,
    so it maps every manifold of a pose onto a manifold of the same pose. Only flips that touch
    no joint with enforced limits are used (they would leave the limits).
    """
    exact = [(sg, sh) for sg, sh, ex in flips if ex and not np.any(robot.enforced & ((sg < 0) | (sh != 0)))]
    images: list[tuple[np.ndarray, np.ndarray]] = [(np.ones(robot.dof), np.zeros(robot.dof))]
    frontier = list(images)
    while frontier:  # closure of the group generated by the exact flips (sign, shift mod 2 pi)
        nxt = []
        for sg, sh in frontier:
            for fg, fh in exact:
                g, hh = sg * fg, np.mod(sh * fg + fh, TWO_PI)
                if not any(np.array_equal(g, a) and np.allclose(hh, b) for a, b in images):
                    images.append((g, hh))
                    nxt.append((g, hh))
        frontier = nxt
    return images


def _flip_seeds(m: SelfMotionManifold, flips) -> np.ndarray:
    """IK seeds from a new manifold: the (inexact) flips applied to FLIP_SAMPLES of its samples."""
    C = m.configs
    picks = C[np.linspace(0, len(C) - 1, FLIP_SAMPLES, endpoint=False).astype(int)]
    seeds = [q * sign + shift for sign, shift, _ in flips for q in picks]
    return np.array(seeds).reshape(-1, C.shape[1])


def self_motion_manifolds(
    robot: Robot,
    pose: Pose,
    rng: np.random.Generator,
    n_seeds: int = 32,
    gap: float = DEFAULT_GAP,
    seeds: np.ndarray | None = None,
    check: Callable[[], None] | None = None,
) -> list[SelfMotionManifold]:
    """All disjoint self-motion manifolds of ``pose`` (paper eq. 1): discovery in the module docstring.

    Obstacle-free parts come from ``SelfMotionManifold.free_arcs(scene)``. ``seeds`` (k, dof)
    are tried before random ones.
    ``check``: called after every IK round and every tracing iteration (a time budget raises
    from it). Deterministic for a given ``rng`` state. Raises UnreachableError if no seed
    reaches the pose.
    """
    if not isinstance(robot, Robot):
        raise InputError(f"robot: expected fttestbed.Robot (ft.load_robot), got {type(robot).__name__}")
    if not isinstance(pose, Pose):
        raise InputError(f"pose: expected fttestbed.Pose (e.g. plan.goal_pose), got {type(pose).__name__}")
    if not isinstance(rng, np.random.Generator):
        raise InputError(f"rng: expected numpy.random.Generator, got {type(rng).__name__}")
    _check_trace_args(robot, gap)
    out = _discover_clipped(robot, [pose], rng, n_seeds, gap, [seeds], check)[0]
    if isinstance(out, UnreachableError):
        raise out
    return out


def _pose_streams(robot: Robot, rng: np.random.Generator, n: int) -> list[Callable[[int], np.ndarray]]:
    """Uniform IK seed draws of ``n`` pose discoveries, each from its own generator seeded by one
    draw from ``rng`` (in pose order): a pose's seeds do not depend on how many another pose takes,
    so discoveries in lockstep and one by one give the same manifolds and consume ``rng`` alike."""
    children = [np.random.default_rng(int(s)) for s in rng.integers(0, 2**63 - 1, size=n, dtype=np.int64)]

    def draw(g: np.random.Generator) -> Callable[[int], np.ndarray]:
        return lambda k: random_configuration(robot, g, k)

    return [draw(g) for g in children]


def self_motion_manifolds_many(
    robot: Robot,
    poses: Sequence[Pose],
    rng: np.random.Generator,
    n_seeds: int = 32,
    gap: float = DEFAULT_GAP,
    names: Sequence[str] | None = None,
    check: Callable[[], None] | None = None,
) -> list[list[SelfMotionManifold]]:
    """``self_motion_manifolds`` of each pose, discovered in lockstep: one batched IK solve and
    one stitched trace per round for all poses (the Python overhead of one discovery).

    The same manifolds, and the same draws from ``rng``, as calling ``self_motion_manifolds``
    on each pose in turn: each pose draws its uniform seeds from its own stream
    (``_pose_streams``), so no pose's discovery waits on or redoes another's. An unreachable
    pose raises UnreachableError for the first one in order, its message starting with
    ``names[k]`` (default ``pose``).
    """
    if not isinstance(rng, np.random.Generator):
        raise InputError(f"rng: expected numpy.random.Generator, got {type(rng).__name__}")
    _check_trace_args(robot, gap)
    poses = list(poses)
    names = ["pose"] * len(poses) if names is None else list(names)
    out = _discover_clipped(robot, poses, rng, n_seeds, gap, [None] * len(poses), check)
    found: list[list[SelfMotionManifold]] = []
    for name, res in zip(names, out):
        if isinstance(res, UnreachableError):
            raise UnreachableError(f"{name}: {str(res).removeprefix('pose: ')}")
        found.append(res)
    return found


_TWINS: weakref.WeakKeyDictionary[Robot, Robot | None] = weakref.WeakKeyDictionary()


def unlimited_twin(robot: Robot) -> Robot | None:
    """The same arm with no joint limits enforced (every hinge wraps), or None when ``robot``
    enforces none, or when such a twin cannot exist (an unlimited slide joint has no
    Lipschitz bound). Cached per robot. Discovery runs on it (``_discover_clipped``)."""
    if robot in _TWINS:
        return _TWINS[robot]
    twin: Robot | None = None
    if robot.enforced.any():
        try:
            twin = Robot(robot.spec.copy(), robot.name, robot.path, joint_limits=False,
                         tool_site=robot.tool_site, task=robot.task.value)
        except FTError:
            twin = None
    _TWINS[robot] = twin
    return twin


def _runs(ok: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs of True in ``ok`` (N,) as (first, last) indices."""
    d = np.diff(np.concatenate([[0], ok.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), (np.flatnonzero(d == -1) - 1).tolist()))


def clip_to_limits(m: SelfMotionManifold, robot: Robot) -> list[SelfMotionManifold]:
    """The maximal in-limit arcs of ``m`` (a manifold of ``robot``'s unlimited twin) for ``robot``.

    Every sample kept is a sample of ``m`` (an exact solution of the pose) shifted by 2 pi m_i
    on enforced hinges, so it stays exact; it lies inside every enforced range (tol 0). Each
    shift vector m with some in-limit sample gives its own arcs: a joint whose enforced range
    is wider than 2 pi (the xArm's +-2 pi) yields the 2 pi-shifted copies. A loop inside the
    limits all around stays a closed loop; a loop that winds an enforced joint is unrolled
    over enough turns to hold each arc whole once. An arc end cut by a limit is ``LIMIT``;
    an end of an open ``m`` keeps its reason. Arcs of one sample are dropped (shorter than a gap).
    """
    enf = robot.enforced
    if not enf.any():
        return [m]
    lo, hi = robot.limits[:, 0], robot.limits[:, 1]
    hinge = np.array([robot.model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE for j in range(robot.dof)])
    C, N = m.configs, len(m.configs)
    wind = m.closed and bool(np.any(m.wrap[enf] != 0))
    if wind:
        w = np.abs(m.wrap[enf])
        span = (hi - lo)[enf]
        turns = int(np.max(np.floor(span[w > 0] / (TWO_PI * w[w > 0])))) + 3
        X = np.vstack([C + TWO_PI * m.wrap * p for p in range(turns)])
    else:
        X = C
    choices = []
    for i in range(robot.dof):
        if enf[i] and hinge[i]:
            k_lo = int(np.ceil((lo[i] - X[:, i].max()) / TWO_PI))
            k_hi = int(np.floor((hi[i] - X[:, i].min()) / TWO_PI))
            choices.append(range(k_lo, k_hi + 1))
        else:
            choices.append(range(0, 1))
    out: list[SelfMotionManifold] = []
    seen: set[tuple[int, ...]] = set()
    for combo in itertools.product(*choices):
        Y = X + TWO_PI * np.array(combo, dtype=float)
        ok = np.asarray(robot.within_limits(Y, tol=0.0))
        if not ok.any():
            continue
        if m.closed and not wind and ok.all():
            out.append(SelfMotionManifold(Y, True, m.wrap.copy(), m.end_reasons, m.gap, m.pose))
            continue
        runs = _runs(ok)
        if m.closed and not wind and len(runs) >= 2 and ok[0] and ok[-1]:  # join through the seam
            (a0, b0), (a1, b1) = runs[0], runs[-1]
            runs = runs[1:-1]
            arc = np.vstack([Y[a1 : b1 + 1], Y[a0 : b0 + 1] + TWO_PI * m.wrap])
            out.append(SelfMotionManifold(arc, False, np.zeros_like(m.wrap), (EndReason.LIMIT, EndReason.LIMIT),
                                          m.gap, m.pose))
        for a, b in runs:
            if b == a:
                continue
            if wind:
                # the same arc as the run from a - N with shift combo + wrap: key it by its first turn
                key = (a % N, b - a, *(np.array(combo) + (a // N) * m.wrap).tolist())
                if a == 0 or b == len(X) - 1 or key in seen:
                    continue  # cut by the unrolling, or a copy some turns on
                seen.add(key)
            ends = (m.end_reasons[0] if (a == 0 and not m.closed) else EndReason.LIMIT,
                    m.end_reasons[1] if (b == N - 1 and not m.closed) else EndReason.LIMIT)
            out.append(SelfMotionManifold(Y[a : b + 1], False, np.zeros_like(m.wrap), ends, m.gap, m.pose))
    return out


def _discover_clipped(
    robot: Robot,
    poses: list[Pose],
    rng: np.random.Generator,
    n_seeds: int,
    gap: float,
    seeds: list[np.ndarray | None],
    check: Callable[[], None] | None,
) -> list[list[SelfMotionManifold] | UnreachableError]:
    """Discovery on ``robot``'s unlimited twin (closed loops, every exact branch flip usable),
    each manifold then clipped to the enforced limits (``clip_to_limits``); on a robot that
    enforces no limit (or has no twin), discovery itself. Seeds from ``_pose_streams``."""
    twin = unlimited_twin(robot)
    disc = robot if twin is None else twin
    out = _discover(disc, poses, _pose_streams(disc, rng, len(poses)), n_seeds, gap, seeds, check)
    if twin is None:
        return out
    clipped: list[list[SelfMotionManifold] | UnreachableError] = []
    for pose, res in zip(poses, out):
        if isinstance(res, UnreachableError):
            clipped.append(res)
            continue
        arcs = [a for mf in res for a in clip_to_limits(mf, robot)]
        if arcs:
            clipped.append(arcs)
            continue
        pos = np.round(pose.position, 4).tolist()
        clipped.append(UnreachableError(
            f"pose: position {pos} [m] is unreachable by robot {robot.name!r} within its enforced "
            f"joint limits ({len(res)} self-motion manifolds, none inside them)"))
    return clipped


def _discover(
    robot: Robot,
    poses: list[Pose],
    draws: list[Callable[[int], np.ndarray]],
    n_seeds: int,
    gap: float,
    seeds: list[np.ndarray | None],
    check: Callable[[], None] | None,
) -> list[list[SelfMotionManifold] | UnreachableError]:
    """Discovery (module docstring) of every pose at once; ``draws[k](n)``: n uniform seeds of pose k.

    Per pose the rounds are those of a discovery on its own: the IK solves of all poses' seeds
    are one batch (per-lane targets) and their new lane starts one ``trace_stitched`` (a group
    per pose, so lanes of different poses never meet); every lane's arithmetic is its own, so
    each pose gets the manifolds it gets alone."""
    kin = BatchKinematics(robot)
    flips = branch_flips(robot, kin)
    group = _flip_group(robot, flips)
    inexact = [f for f in flips if not f[2]]
    P, dof = len(poses), robot.dof
    found: list[list[SelfMotionManifold]] = [[] for _ in range(P)]
    samples = [np.zeros((0, dof)) for _ in range(P)]
    pending = [([] if s is None else [np.atleast_2d(np.asarray(s, dtype=float))]) + [draws[k](int(n_seeds))]
               for k, s in enumerate(seeds)]
    tried, best_res = [0] * P, [np.inf] * P
    confirming, done = [False] * P, [False] * P

    def next_round(k: int, flip_seeds: list[np.ndarray]) -> None:
        # every round after the first holds CONFIRM fresh uniform seeds (step 3); stop after a
        # confirming round that found nothing new, or when the seed budget is spent
        if tried[k] >= MAX_SEEDS:
            done[k] = True
            return
        pending[k] = flip_seeds + [draws[k](CONFIRM)]
        confirming[k] = True

    while not all(done):
        act = [k for k in range(P) if not done[k]]
        S_list = []
        for k in act:
            S = np.vstack(pending[k])[: MAX_SEEDS - tried[k]]
            pending[k] = []
            tried[k] += len(S)
            S_list.append(S)
        lane = np.concatenate([np.full(len(S), k) for k, S in zip(act, S_list)])
        target = poses[act[0]] if len(act) == 1 else [poses[k] for k in lane]
        Q, ok, res = solve_ik_batch(kin, target, np.vstack(S_list))
        if check is not None:
            check()
        new_starts, new_group = [], []
        for k in act:
            sel = lane == k
            if sel.any():
                best_res[k] = min(best_res[k], float(res[sel].min()))
            sols = Q[sel & ok]
            sols = sols[_distance_to_samples(robot, sols, samples[k], 2 * gap) >= 2 * gap]
            if not len(sols):
                if confirming[k]:
                    done[k] = True
                else:
                    next_round(k, [])
                continue
            # the new solutions and their flip-group images (identity first, in seed order) start the lanes
            starts = np.vstack([wrap_to_pi(sols * sg + sh, robot.wraps) for sg, sh in group])
            starts = starts[_distance_to_samples(robot, starts, samples[k], 2 * gap) >= 2 * gap]
            starts = starts[spread(starts, 2 * gap, robot.wraps)][:MAX_STARTS]
            new_starts.append(starts)
            new_group.append(np.full(len(starts), k))
        if not new_starts:
            continue
        starts, g = np.vstack(new_starts), np.concatenate(new_group)
        if len(new_starts) == 1:
            n, pose = len(starts), poses[int(g[0])]
            tp, tR = np.broadcast_to(pose.position, (n, 3)), np.broadcast_to(pose.rotation, (n, 3, 3))
        else:
            tp = np.stack([poses[k].position for k in g])
            tR = np.stack([poses[k].rotation for k in g])
        starts, res, J0 = correct_batch(kin, starts, tp, tR, max_iter=30)
        on = res <= 1e-9
        comps = trace_stitched(kin, starts[on], J0[on], tp[on], tR[on], g[on], gap, MAX_SAMPLES, check=check)
        traced: dict[int, list[SelfMotionManifold]] = {int(k): [] for k in np.unique(g)}
        for c in comps:
            k = int(g[on][c.starts[0]])
            traced[k].append(_manifold(c, gap, poses[k]))
        for k, ms in traced.items():
            samples[k] = np.vstack([samples[k]] + [m.configs for m in ms])
            found[k] += ms
            next_round(k, [_flip_seeds(m, inexact) for m in ms] if inexact else [])
    out: list[list[SelfMotionManifold] | UnreachableError] = []
    for k, pose in enumerate(poses):
        if found[k]:
            out.append(found[k])
            continue
        pos = np.round(pose.position, 4).tolist()
        out.append(UnreachableError(
            f"pose: position {pos} [m] is unreachable by robot {robot.name!r} "
            f"(best task residual {best_res[k]:.3g} after {tried[k]} IK seeds)"
        ))
    return out


__all__ = ["EndReason", "SelfMotionManifold", "trace_manifold", "trace_many", "self_motion_manifolds",
           "self_motion_manifolds_many", "free_arcs_many", "branch_flips", "clip_to_limits", "unlimited_twin",
           "DEFAULT_GAP", "MAX_TURN", "TRACE_TOL", "CONFIRM", "MAX_SEEDS", "MAX_SAMPLES", "TRAVEL_TURNS"]
