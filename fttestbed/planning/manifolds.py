"""Self-motion manifolds f^-1(x) of an r = 1 arm (paper eq. 1, Section V).

A manifold is traced by predictor-corrector continuation along the Jacobian null vector:
predict ``q + h n``, correct back onto the pose with Gauss-Newton min-norm steps
``dq = J^+ e`` (orthogonal to n), adapt h. The sampling bound: consecutive samples are
never more than ``gap`` [rad] apart in the ∞-norm (default 0.02 rad), and the null vector
turns by less than ``MAX_TURN`` between them. Joint space is a torus for hinges whose limits
are not enforced (``Robot.wraps``), so a curve that comes back to itself modulo 2 pi is
closed; ``wrap`` records the 2 pi multiples per joint. With limits enforced (``Robot.enforced``)
a curve ends where it would leave them. The tracing is batched (:mod:`.tracing`): every
manifold of a pose is traced from its start in both directions at once, all lanes in
lockstep, and a loop closes where its two lanes meet. Every trace ends by closure, an
enforced limit, a singularity or its budget (``max_samples`` per direction, or a travel of
``dof * 2 pi * TRAVEL_TURNS`` [rad]): no trace runs unbounded, on any arm.

Discovery (``self_motion_manifolds``) of every disjoint manifold of a pose:

1. IK (batched ``solve_ik``) from the given seeds and ``n_seeds`` uniform ones (the passed
   Generator); each solution that is not within 2 gap of a known manifold is traced.
2. Branch flips: from samples of each new manifold, the arm's branch flips are IK seeds:
   every triple of consecutive hinges (i, i+1, i+2) mapped to (q_i + pi, -q_i+1, q_i+2 + pi)
   (for a z-y-z joint triple with intersecting axes, as the PA-10's and iiwa's shoulder,
   elbow and wrist, this is an exact symmetry of the forward kinematics: the other branch of
   that spherical joint group) and each hinge shifted by pi. Repeat 1-2 until no new manifold.
3. Confirmation: ``CONFIRM`` more uniform seeds must all converge to known manifolds (or
   fail); if one does not, its manifold is traced and 2-3 repeat. At most ``MAX_SEEDS`` IK
   solves in all.

Why this stops with every manifold for S-R-S arms (PA-10, iiwa): a generic pose has 2 elbow
branches x 2 shoulder x 2 wrist = 8 loops, and the three exact flips map any one of them
onto all others, so step 2 finds all 8 from the first; step 3 checks with uniform seeds that
IK converges nowhere else. For arms without exact flips (offsets: Panda), the flips are seeds
near the other branches and the confirmation round is the check. tests/test_discovery.py
compares the count with the analytic PA-10 count (elbow angle from the law of cosines on
both branches) and with dense IK from thousands of seeds.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import Sequence

import mujoco
import numpy as np

from ..errors import InputError, UnreachableError
from ..kinematics.ik import random_configuration
from ..kinematics.pose import Pose
from ..kinematics.angles import TWO_PI, wrap_to_pi
from ..kinematics.newton import newton_step
from ..kinematics.robot import Robot
from .tracing import (ACTIVE, CLOSED, KILLED, LIMIT, MAX_TURN, SAMPLES, SINGULAR, TRACE_TOL, TRAVEL_TURNS,
                      BatchKinematics, correct_batch, solve_ik_batch, trace_lanes)

#: Default max ∞-norm joint gap between consecutive samples [rad].
DEFAULT_GAP = 0.02
#: Uniform IK seeds of a confirmation round (discovery step 3), all of which must converge to
#: known manifolds (or fail) for discovery to stop.
CONFIRM = 64
#: Most IK solves of one discovery.
MAX_SEEDS = 2048
#: Samples of a new manifold to which the inexact branch flips are applied (discovery step 2).
FLIP_SAMPLES = 2
#: Largest task residual of a flipped manifold's samples (else the image is not used).
IMAGE_TOL = 1e-11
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

    def free_arcs(self, scene, max_depth: int = 8) -> list[np.ndarray]:
        """Maximal continuous obstacle-free arcs [(K, dof) arrays], with the scene's margin.

        The chords between samples are certified, not only the samples: a chord a-b is free
        when ``c_a + c_b - w(a, b) >= 2 margin`` (clearance c is 1-Lipschitz in the weighted
        joint distance w, see Robot.lipschitz); otherwise the curve is refined there with a
        new manifold sample (the projected chord midpoint), up to ``max_depth`` halvings.
        For a closed loop, the arcs that meet at the seam are joined; a loop free all around
        comes back as one array ending with its closing point.
        """
        from ..collision.certify import certified_polyline

        pts = self.loop()
        refined, free_seg, clear = certified_polyline(
            scene, pts, scene.margin, project=lambda q: _project(scene.robot, q, self.pose), max_depth=max_depth
        )
        arcs: list[list[int]] = []
        cur: list[int] = []
        for k in range(len(refined)):
            if clear[k] < scene.margin:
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
        if self.closed and len(arcs) >= 1:
            whole = len(arcs) == 1 and arcs[0][0] == 0 and arcs[0][-1] == len(refined) - 1
            if not whole and len(arcs) >= 2 and arcs[0][0] == 0 and arcs[-1][-1] == len(refined) - 1:
                # join the arc through the seam: last arc + first arc shifted by 2 pi wrap
                first = refined[arcs[0]] + TWO_PI * self.wrap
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


def trace_many(
    robot: Robot,
    poses: Pose | Sequence[Pose],
    Q0: np.ndarray,
    gap: float = DEFAULT_GAP,
    max_samples: int = MAX_SAMPLES,
    kill_duplicates: bool = False,
    kin: BatchKinematics | None = None,
) -> list[SelfMotionManifold | None]:
    """Trace the manifolds through the rows of Q0 (M, dof) [rad] in lockstep (batched).

    ``poses``: one Pose for all rows or one per row. Rows are projected onto their pose first
    (UnreachableError if one is not on it). With ``kill_duplicates`` a row whose manifold is
    the same as an earlier row's comes back as None (tracing.trace_lanes).
    """
    if robot.redundancy != 1:
        raise InputError(f"robot {robot.name!r}: self-motion tracing needs r = 1, robot has r = {robot.redundancy}")
    if not (np.isfinite(gap) and gap > 0):
        raise InputError(f"gap: must be > 0 [rad], got {gap!r}")
    kin = kin or BatchKinematics(robot)
    Q0 = np.array(Q0, dtype=float).reshape(-1, robot.dof)
    M = len(Q0)
    plist = [poses] * M if isinstance(poses, Pose) else list(poses)
    tp = np.stack([p.position for p in plist])
    tR = np.stack([p.rotation for p in plist])
    Q0, res, J0 = correct_batch(kin, Q0, tp, tR, max_iter=30)
    if np.any(res > 1e-9):
        raise UnreachableError(f"q0: not on the pose (task residual {res.max():.3g}); solve IK first")
    lanes, wrap = trace_lanes(kin, Q0, J0, tp, tR, gap, max_samples, kill_duplicates=kill_duplicates)
    out: list[SelfMotionManifold | None] = []
    for k in range(M):
        fwd, bwd = lanes[2 * k], lanes[2 * k + 1]
        if fwd.end == KILLED:
            out.append(None)
        elif fwd.end == CLOSED:
            configs = np.vstack([Q0[k][None], fwd.samples, bwd.samples[::-1] + TWO_PI * wrap[k]])
            out.append(SelfMotionManifold(configs, True, wrap[k].copy(), (EndReason.CLOSED, EndReason.CLOSED),
                                          gap, plist[k]))
        else:
            configs = np.vstack([bwd.samples[::-1], Q0[k][None], fwd.samples])
            out.append(SelfMotionManifold(configs, False, np.zeros(robot.dof, dtype=int),
                                          (_REASONS[bwd.end], _REASONS[fwd.end]), gap, plist[k]))
    return out


def trace_manifold(
    robot: Robot, pose: Pose, q0: np.ndarray, gap: float = DEFAULT_GAP, max_samples: int = MAX_SAMPLES
) -> SelfMotionManifold:
    """Trace the self-motion manifold of ``pose`` through ``q0`` (dof,) [rad] (projected first)."""
    if robot.redundancy != 1:
        raise InputError(f"robot {robot.name!r}: self-motion tracing needs r = 1, robot has r = {robot.redundancy}")
    if not (np.isfinite(gap) and gap > 0):
        raise InputError(f"gap: must be > 0 [rad], got {gap!r}")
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
    cands = []
    for i in range(dof - 2):
        if hinge[i : i + 3].all():
            sign, shift = np.ones(dof), np.zeros(dof)
            sign[i + 1] = -1.0
            shift[i] = shift[i + 2] = np.pi
            cands.append((sign, shift))
    for i in np.flatnonzero(hinge):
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


def _distance_to_samples(robot: Robot, P: np.ndarray, C: np.ndarray) -> np.ndarray:
    """(len(P),) wrap-aware ∞-norm distance from each row of P to the nearest row of C [rad]."""
    if len(C) == 0 or len(P) == 0:
        return np.full(len(P), np.inf)
    out = np.empty(len(P))
    for s in range(0, len(P), 64):
        d = np.zeros((min(64, len(P) - s), len(C)))
        for j in range(robot.dof):
            dj = np.abs(C[None, :, j] - P[s : s + 64, None, j])
            if robot.wraps[j]:
                dj %= TWO_PI
                np.minimum(dj, TWO_PI - dj, out=dj)
            np.maximum(d, dj, out=d)
        out[s : s + 64] = d.min(axis=1)
    return out


def _flip_images(robot: Robot, kin: BatchKinematics, m: SelfMotionManifold, flips) -> list[SelfMotionManifold]:
    """Images of ``m`` under the exact branch flips and their compositions (the flip group's orbit).

    An exact flip q -> sign * q + shift keeps the tool pose and the ∞-norm of joint differences,
    so it maps the traced curve onto another manifold of the same pose with the same gap bound,
    closure (wrap -> sign * wrap) and end reasons. Used only where no flipped joint has enforced
    limits; every image sample is checked on the pose (residual < IMAGE_TOL) or the image is dropped.
    """
    exact = [(sg, sh) for sg, sh, ex in flips if ex and not np.any(robot.enforced & ((sg < 0) | (sh != 0)))]
    if not exact:
        return []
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
    out = []
    for sg, sh in images[1:]:
        C = m.configs * sg + sh
        first = wrap_to_pi(C[:1], robot.wraps)
        C = C + (first - C[:1])  # start inside [-pi, pi) on wrapping joints, curve unchanged
        E, _ = kin.error_jacobian(C, m.pose.position, m.pose.rotation)
        if np.abs(E).max() >= IMAGE_TOL:
            continue
        wrap = (m.wrap * sg).astype(int)
        out.append(SelfMotionManifold(C, m.closed, wrap, m.end_reasons, m.gap, m.pose))
    return out


def _flip_seeds(m: SelfMotionManifold, flips) -> np.ndarray:
    """IK seeds from a new manifold: exact flips of its first sample, other flips of FLIP_SAMPLES samples."""
    C = m.configs
    picks = C[np.linspace(0, len(C) - 1, FLIP_SAMPLES, endpoint=False).astype(int)]
    seeds = []
    for sign, shift, exact in flips:
        for q in (C[:1] if exact else picks):
            seeds.append(q * sign + shift)
    return np.array(seeds).reshape(-1, C.shape[1])


def self_motion_manifolds(
    robot: Robot,
    pose: Pose,
    rng: np.random.Generator,
    scene=None,
    n_seeds: int = 32,
    gap: float = DEFAULT_GAP,
    seeds: np.ndarray | None = None,
) -> list[SelfMotionManifold]:
    """All disjoint self-motion manifolds of ``pose`` (paper eq. 1): discovery in the module docstring.

    ``scene`` is accepted for symmetry with the planner; obstacle-free parts come from
    ``SelfMotionManifold.free_arcs(scene)``. ``seeds`` (k, dof) are tried before random ones.
    Deterministic for a given ``rng`` state. Raises UnreachableError if no seed reaches the pose.
    """
    if not isinstance(rng, np.random.Generator):
        raise InputError(f"rng: expected numpy.random.Generator, got {type(rng).__name__}")
    kin = BatchKinematics(robot)
    flips = branch_flips(robot, kin)
    manifolds: list[SelfMotionManifold] = []
    samples = np.zeros((0, robot.dof))
    pending = [] if seeds is None else [np.atleast_2d(np.asarray(seeds, dtype=float))]
    pending.append(random_configuration(robot, rng, int(n_seeds)))
    tried, best_res, confirming = 0, np.inf, False
    while tried < MAX_SEEDS:
        if not pending:
            if confirming:
                break
            pending, confirming = [random_configuration(robot, rng, CONFIRM)], True
        S = np.vstack(pending)[: MAX_SEEDS - tried]
        pending = []
        tried += len(S)
        Q, ok, res = solve_ik_batch(kin, pose, S)
        best_res = min(best_res, float(res.min()))
        sols = Q[ok]
        sols = sols[_distance_to_samples(robot, sols, samples) >= 2 * gap]
        keep: list[int] = []  # distinct among themselves (in seed order)
        for i in range(len(sols)):
            if not keep or _distance_to_samples(robot, sols[i : i + 1], sols[keep])[0] >= 2 * gap:
                keep.append(i)
        if not keep:
            continue
        confirming = False
        traced = [m for m in trace_many(robot, pose, sols[keep], gap, kill_duplicates=True, kin=kin) if m is not None]
        # traced manifolds first (in seed order), then the new images under the exact flips
        samples = np.vstack([samples] + [m.configs for m in traced])
        images = []
        for m in traced:
            for x in _flip_images(robot, kin, m, flips):
                if _distance_to_samples(robot, x.configs[:1], samples)[0] >= 2 * gap:
                    images.append(x)
                    samples = np.vstack([samples, x.configs])
            pending.append(_flip_seeds(m, [f for f in flips if not f[2]]))
        manifolds += traced + images
    if not manifolds:
        pos = np.round(pose.position, 4).tolist()
        raise UnreachableError(
            f"pose: position {pos} [m] is unreachable by robot {robot.name!r} "
            f"(best task residual {best_res:.3g} after {tried} IK seeds)"
        )
    return manifolds


__all__ = ["EndReason", "SelfMotionManifold", "trace_manifold", "trace_many", "self_motion_manifolds", "branch_flips",
           "DEFAULT_GAP", "MAX_TURN", "TRACE_TOL", "CONFIRM", "MAX_SEEDS", "MAX_SAMPLES", "TRAVEL_TURNS"]
