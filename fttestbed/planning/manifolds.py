"""Self-motion manifolds f^-1(x) of an r = 1 arm (paper eq. 1, Section V).

A manifold is traced by predictor-corrector continuation along the Jacobian null vector:
predict ``q + h n``, correct back onto the pose with Gauss-Newton min-norm steps
``dq = J^+ e`` (orthogonal to n), adapt h. The sampling bound: consecutive samples are
never more than ``gap`` [rad] apart in the ∞-norm (default 0.02 rad), and the null vector
turns by less than ``MAX_TURN`` between them. Joint space is a torus for unlimited hinges,
so a curve that comes back to its first sample modulo 2 pi is closed; ``wrap`` records the
2 pi multiples per joint.

Discovery of every disjoint manifold of a pose seeds IK from random configurations (the
passed Generator), traces each solution that is not on a known manifold (wrap-aware
distance < 2 gap to a sample) and stops once ``CONFIRM`` consecutive successful seeds
landed on known manifolds (after at least ``n_seeds`` seeds; at most ``MAX_SEEDS``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from ..errors import InputError, UnreachableError
from ..kinematics.ik import random_configuration, solve_ik
from ..kinematics.pose import Pose
from ..kinematics.angles import TWO_PI
from ..kinematics.newton import newton_step
from ..kinematics.robot import Robot

#: Default max ∞-norm joint gap between consecutive samples [rad].
DEFAULT_GAP = 0.02
#: Max angle between consecutive null vectors [rad].
MAX_TURN = 0.15
#: Corrector tolerance on the task error (max-norm, [m] and [rad]).
TRACE_TOL = 1e-12
#: Consecutive known-manifold seeds that end discovery.
CONFIRM = 24  # 12 missed one of the 8 PA-10 manifolds (seed 0, pose [0.4,-0.5,0.6] ZXZ [-63.4,126.9,63.4])
MAX_SEEDS = 256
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
    """The sample budget ran out."""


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


def _trace_direction(
    robot: Robot, pose: Pose, q0: np.ndarray, J0: np.ndarray, direction: float, gap: float, max_samples: int
) -> tuple[list[np.ndarray], EndReason, np.ndarray | None]:
    """Follow the curve from q0 along direction * n. Returns (samples after q0, end reason, wrap)."""
    n = robot.null_vector_of(J0)
    if direction < 0:
        n = -n
    n0 = n.copy()
    q = q0.copy()
    h = gap
    out: list[np.ndarray] = []
    travelled = 0.0
    limits = robot.joint_limits
    lo, hi = robot.limits[:, 0], robot.limits[:, 1]
    h_min = gap * 1e-4
    while len(out) < max_samples:
        # 0.95: room for the corrector step, so a full step is not rejected for exceeding gap
        h = min(h, 0.95 * gap / max(np.abs(n).max(), 1e-12))
        # closure: the start is within one step ahead of us (mod 2 pi)
        if travelled > 3 * gap and len(out) > 4:
            d = q0 - q
            dw = robot.wrap_delta(d)
            if np.abs(dw).max() <= gap and float(np.dot(dw, n)) > 0:
                wrap = np.round((q + dw - q0) / TWO_PI).astype(int)
                return out, EndReason.CLOSED, wrap
        q_pred = q + h * n
        q_new, res, J = _correct(robot, q_pred, pose)
        ok = res < TRACE_TOL and np.abs(q_new - q).max() <= gap * (1 + 1e-9)
        if ok:
            n_new = robot.null_vector_of(J, n)
            ok = float(np.dot(n_new, n)) > np.cos(MAX_TURN)
        if not ok:
            h *= 0.5
            if h < h_min:
                return out, EndReason.SINGULAR, None
            continue
        if limits and np.any(robot.limited & ((q_new < lo) | (q_new > hi))):
            return out, EndReason.LIMIT, None
        travelled += float(np.abs(q_new - q).max())
        out.append(q_new)
        q, n = q_new, n_new
        h *= 1.6
    return out, EndReason.SAMPLES, None


def trace_manifold(
    robot: Robot, pose: Pose, q0: np.ndarray, gap: float = DEFAULT_GAP, max_samples: int = MAX_SAMPLES
) -> SelfMotionManifold:
    """Trace the self-motion manifold of ``pose`` through ``q0`` (dof,) [rad] (projected first)."""
    if robot.redundancy != 1:
        raise InputError(f"robot {robot.name!r}: self-motion tracing needs r = 1, robot has r = {robot.redundancy}")
    if not (np.isfinite(gap) and gap > 0):
        raise InputError(f"gap: must be > 0 [rad], got {gap!r}")
    q0 = robot.check_q(q0, "q0")
    q0, res, J0 = _correct(robot, q0, pose, max_iter=30)
    if res > 1e-9:
        raise UnreachableError(f"q0: not on the pose (task residual {res:.3g}); solve IK first")
    fwd, reason_f, wrap = _trace_direction(robot, pose, q0, J0, +1.0, gap, max_samples)
    if reason_f is EndReason.CLOSED:
        configs = np.vstack([q0[None], np.array(fwd).reshape(-1, robot.dof)])
        return SelfMotionManifold(configs, True, wrap, (EndReason.CLOSED, EndReason.CLOSED), gap, pose)
    bwd, reason_b, _ = _trace_direction(robot, pose, q0, J0, -1.0, gap, max_samples)
    parts = [np.array(bwd[::-1]).reshape(-1, robot.dof), q0[None], np.array(fwd).reshape(-1, robot.dof)]
    configs = np.vstack(parts)
    return SelfMotionManifold(configs, False, np.zeros(robot.dof, dtype=int), (reason_b, reason_f), gap, pose)


def self_motion_manifolds(
    robot: Robot,
    pose: Pose,
    rng: np.random.Generator,
    scene=None,
    n_seeds: int = 32,
    gap: float = DEFAULT_GAP,
    seeds: np.ndarray | None = None,
) -> list[SelfMotionManifold]:
    """All disjoint self-motion manifolds of ``pose`` (paper eq. 1), found from IK seeds.

    ``scene`` is accepted for symmetry with the planner; obstacle-free parts come from
    ``SelfMotionManifold.free_arcs(scene)``. ``seeds`` (k, dof) are tried before random ones.
    Raises UnreachableError if no seed reaches the pose.
    """
    if not isinstance(rng, np.random.Generator):
        raise InputError(f"rng: expected numpy.random.Generator, got {type(rng).__name__}")
    manifolds: list[SelfMotionManifold] = []
    streak = 0
    tried = 0
    best_res = np.inf
    queue = [] if seeds is None else [np.asarray(s, dtype=float) for s in np.atleast_2d(seeds)]
    while tried < MAX_SEEDS:
        if not queue:
            if tried >= n_seeds and streak >= CONFIRM:
                break
            queue = list(random_configuration(robot, rng, 8))
        seed = queue.pop(0)
        tried += 1
        sol = solve_ik(robot, pose, seed)
        best_res = min(best_res, sol.residual)
        if not sol.success:
            continue
        if any(m.distance_to(robot, sol.q) < 2 * gap for m in manifolds):
            streak += 1
            continue
        manifolds.append(trace_manifold(robot, pose, sol.q, gap))
        streak = 0
    if not manifolds:
        pos = np.round(pose.position, 4).tolist()
        raise UnreachableError(
            f"pose: position {pos} [m] is unreachable by robot {robot.name!r} "
            f"(best task residual {best_res:.3g} after {tried} IK seeds)"
        )
    return manifolds


__all__ = ["EndReason", "SelfMotionManifold", "trace_manifold", "self_motion_manifolds", "DEFAULT_GAP"]
