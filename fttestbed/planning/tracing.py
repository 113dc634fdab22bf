"""Batched kinematics, IK and lockstep manifold continuation for many configurations at once.

``BatchKinematics`` evaluates the tool pose, the task error and the task Jacobian of B
configurations with a handful of vectorized numpy operations per joint: the same recursion
as MuJoCo's ``mj_kinematics`` (body offset and orientation, then each joint's rotation about
its anchor, angles measured from ``qpos0``) and ``mj_jacSite`` (hinge column
``[a x (p - anchor); a]``, slide column ``[a; 0]``), checked against MuJoCo to 1e-12 in
tests/test_discovery.py. One call costs a few MuJoCo calls' worth of Python overhead for all
B lanes, which is what makes the tracer's per-sample cost close to one raw
mj_kinematics + mj_comPos + mj_jacSite + SVD step (bench/manifolds.py).

``trace_stitched`` runs the predictor-corrector of :mod:`.manifolds` on 2 lanes per start
(both directions of the null vector) in lockstep. Lanes that meet (tips within ``gap``, each
heading towards the other) are stitched into one curve, so a manifold seeded with k starts
is traced in about 1/(2k) of its length in lockstep iterations; a loop closes where the last
two lanes meet (wrap-aware). A lane waits when a facing lane of lower index is within a few
gaps, so the two cannot step past each other. Every lane ends by meeting another, an
enforced joint limit, a singularity (step below ``gap * 1e-4``) or its budget:
``max_samples`` samples or a travel of ``dof * 2 pi * TRAVEL_TURNS`` [rad] (∞-norm steps
summed), whichever comes first.
"""

from __future__ import annotations

from dataclasses import dataclass
from collections.abc import Callable

import mujoco
import numpy as np
from scipy.spatial import cKDTree

from ..kinematics.angles import TWO_PI, wrap_to_pi
from ..kinematics.newton import PINV_RCOND, SINGULAR_RESIDUAL
from ..kinematics.robot import Robot

#: Max angle between consecutive null vectors [rad].
MAX_TURN = 0.15
#: Corrector tolerance on the task error (max-norm, [m] and [rad]).
TRACE_TOL = 1e-12
#: Newton iterations of the corrector after the predictor.
CORRECT_ITER = 6
#: Travel budget of one lane, in joint-space turns per joint: a lane stops (EndReason SAMPLES)
#: after travelling dof * 2 pi * TRAVEL_TURNS [rad] (sum of ∞-norm steps).
TRAVEL_TURNS = 4.0
#: Coarse jumps each way along a manifold that give trace_many extra lane starts (jump_starts).
JUMPS = 16
#: ∞-norm length of one jump [rad].
JUMP_RAD = 0.3
#: Lockstep iterations between two k-d tree searches for lane pairs in trace_stitched.
PAIR_REFRESH = 4
#: End codes of a lane (``manifolds.EndReason`` names them).
ACTIVE, CLOSED, SINGULAR, LIMIT, SAMPLES, KILLED = 0, 1, 2, 3, 4, 5


#: The other two column indices of a rotation about coordinate axis k, in right-handed order.
_OTHER = ((1, 2), (2, 0), (0, 1))


def _mat(quat: np.ndarray) -> np.ndarray:
    out = np.empty(9)
    mujoco.mju_quat2Mat(out, np.asarray(quat, dtype=float))
    return out.reshape(3, 3)


def _skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def _lane_first(R: np.ndarray) -> np.ndarray:
    """(B, 3, 3) contiguous copy of lane-last rotations R (3, 3, B)."""
    return np.ascontiguousarray(R.transpose(2, 0, 1))


def _lane_last(R: np.ndarray) -> np.ndarray:
    """(3, 3, B) contiguous copy of lane-first rotations R (B, 3, 3)."""
    return np.ascontiguousarray(R.transpose(1, 2, 0))


def _mulv(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(3, B) R @ v for lane-last rotations R (3, 3, B) and v (3,), as lane-first ``R @ v`` bit for bit."""
    nz = np.flatnonzero(v)
    if len(nz) == 0:
        return np.zeros((3, R.shape[2]))
    if len(nz) == 1:
        return R[:, nz[0]] * v[nz[0]]  # the other products are exact zeros
    return (_lane_first(R) @ v).T


class BatchKinematics:
    """Tool frame, task error and task Jacobian of B configurations (B, dof), vectorized."""

    def __init__(self, robot: Robot):
        m = robot.model
        self.robot = robot
        self.dof = robot.dof
        self.task = robot.task
        self.task_dim = robot.task_dim
        body = int(m.site_bodyid[robot.site_id])
        path = []
        while body != 0:
            path.append(body)
            body = int(m.body_parentid[body])
        #: per body on the world -> site path: (pos (3,), rot (3,3) or None, joints)
        self.chain = []
        for b in reversed(path):
            rot = _mat(m.body_quat[b])
            joints = []
            for k in range(int(m.body_jntnum[b])):
                j = int(m.body_jntadr[b]) + k
                axis = np.array(m.jnt_axis[j], dtype=float)
                hinge = int(m.jnt_type[j]) == mujoco.mjtJoint.mjJNT_HINGE
                K = _skew(axis)
                k_ax = np.flatnonzero(axis)
                k, sgn = (int(k_ax[0]), float(np.sign(axis[k_ax[0]]))) if len(k_ax) == 1 and abs(
                    abs(axis[k_ax[0]]) - 1.0) == 0.0 else (-1, 1.0)
                jpos = np.array(m.jnt_pos[j], dtype=float)
                joints.append((int(m.jnt_qposadr[j]), hinge, jpos, axis, K, K @ K,
                               float(m.qpos0[int(m.jnt_qposadr[j])]), k, sgn, not jpos.any()))
            ident = np.allclose(rot, np.eye(3), atol=0.0)
            self.chain.append((np.array(m.body_pos[b], dtype=float), None if ident else rot, joints))
        self.site_pos = np.array(m.site_pos[robot.site_id], dtype=float)
        srot = _mat(m.site_quat[robot.site_id])
        self.site_rot = None if np.allclose(srot, np.eye(3), atol=0.0) else srot

    def frames(self, Q: np.ndarray):
        """(tool position (B, 3) [m], tool rotation (B, 3, 3), joint axes (B, dof, 3), anchors (B, dof, 3)).

        Computed lane-last ((3, B) positions, (3, 3, B) rotations: contiguous rows for every
        elementwise step); a product with an offset vector of one nonzero component is a
        scaled column (exact), other products go through ``matmul`` in the lane-first layout,
        so the results are those of the lane-first recursion bit for bit."""
        B = len(Q)
        p = np.zeros((3, B))
        R = np.zeros((3, 3, B))
        R[0, 0] = R[1, 1] = R[2, 2] = 1.0
        axes = np.empty((B, self.dof, 3))
        anchors = np.empty((B, self.dof, 3))
        QT = Q.T
        for pos, rot, joints in self.chain:
            p = p + _mulv(R, pos)
            if rot is not None:
                R = _lane_last(_lane_first(R) @ rot)
            for adr, hinge, jpos, axis, K, K2, q0, k, sgn, zero_pos in joints:
                anc = p if zero_pos else p + _mulv(R, jpos)
                ax = sgn * R[:, k] if k >= 0 else _mulv(R, axis)
                axes[:, adr] = ax.T
                anchors[:, adr] = anc.T
                t = QT[adr] - q0
                if hinge:
                    s, c = np.sin(t), np.cos(t)
                    if k >= 0:  # rotation about a coordinate axis: mix the other two columns
                        i, j = _OTHER[k]
                        s = sgn * s
                        Ri, Rj = R[:, i].copy(), R[:, j]
                        R[:, i] = c * Ri + s * Rj
                        R[:, j] = c * Rj - s * Ri
                    else:
                        Rf = _lane_first(R)
                        R = _lane_last(Rf + s[:, None, None] * (Rf @ K) + (1.0 - c)[:, None, None] * (Rf @ K2))
                    p = anc if zero_pos else anc - _mulv(R, jpos)
                else:
                    p = p + ax * t
        tool_p = (p + _mulv(R, self.site_pos)).T
        tool_R = _lane_first(R)
        if self.site_rot is not None:
            tool_R = tool_R @ self.site_rot
        return tool_p, tool_R, axes, anchors

    def error_jacobian(self, Q: np.ndarray, target_p: np.ndarray, target_R: np.ndarray):
        """Task error E (B, task_dim) with J dq = E reaching the target, and J (B, task_dim, dof).

        Targets broadcast: (3,)/(3, 3) or per lane (B, 3)/(B, 3, 3). Position rows [m], then a
        world-frame rotation vector from the tool to the target [rad] (as Robot.task_error).
        """
        p, R, axes, anchors = self.frames(Q)
        B, dof = len(Q), self.dof
        d = p[:, None, :] - anchors
        a0, a1, a2 = axes[:, :, 0], axes[:, :, 1], axes[:, :, 2]
        d0, d1, d2 = d[:, :, 0], d[:, :, 1], d[:, :, 2]
        rows = 6 if self.task == "pose" else 3
        J = np.empty((B, rows, dof))
        J[:, 0] = a1 * d2 - a2 * d1  # hinge column a x (p - anchor)
        J[:, 1] = a2 * d0 - a0 * d2
        J[:, 2] = a0 * d1 - a1 * d0
        slide = ~self._hinge
        if slide.any():
            J[:, :3, slide] = axes[:, slide].transpose(0, 2, 1)
        ep = target_p - p
        if self.task == "pose":
            J[:, 3:] = axes.transpose(0, 2, 1)
            if slide.any():
                J[:, 3:, slide] = 0.0
            E = np.empty((B, 6))
            E[:, :3] = ep
            E[:, 3:] = rotvec(target_R @ R.transpose(0, 2, 1))
            return E, J
        if self.task == "position":
            return ep, J
        return ep[:, :2], J[:, :2]

    @property
    def _hinge(self) -> np.ndarray:
        h = getattr(self, "_hinge_mask", None)
        if h is None:
            m = self.robot.model
            h = np.array([int(m.jnt_type[j]) == mujoco.mjtJoint.mjJNT_HINGE for j in range(m.njnt)])
            self._hinge_mask = h
        return h


def rotvec(M: np.ndarray) -> np.ndarray:
    """(B, 3) rotation vectors [rad] of rotation matrices M (B, 3, 3), angle in [0, pi].

    Small and moderate angles from the skew part (exact to rounding near 0); angles above
    pi/2 take the axis from the symmetric part, signed by the skew part.
    """
    v = 0.5 * np.stack([M[:, 2, 1] - M[:, 1, 2], M[:, 0, 2] - M[:, 2, 0], M[:, 1, 0] - M[:, 0, 1]], axis=1)
    c = 0.5 * (M[:, 0, 0] + M[:, 1, 1] + M[:, 2, 2] - 1.0)
    s = np.linalg.norm(v, axis=1)
    ang = np.arctan2(s, c)
    scale = np.where(s > 1e-300, ang / np.where(s > 1e-300, s, 1.0), 1.0)
    out = v * scale[:, None]
    big = c < 0.0
    if np.any(big):
        Mb, cb, vb, ab = M[big], c[big], v[big], ang[big]
        S = 0.5 * (Mb + Mb.transpose(0, 2, 1)) - cb[:, None, None] * np.eye(3)  # (1 - c) a a^T
        k = np.argmax(np.abs(np.diagonal(S, axis1=1, axis2=2)), axis=1)
        col = S[np.arange(len(k)), :, k]
        a = col / np.linalg.norm(col, axis=1)[:, None]
        sign = np.where(np.einsum("ij,ij->i", a, vb) < 0.0, -1.0, 1.0)
        out[big] = a * (sign * ab)[:, None]
    return out


def newton_steps(J: np.ndarray, E: np.ndarray, damping: float = 0.0, max_step: float | None = None) -> np.ndarray:
    """Batched ``kinematics.newton.newton_step`` on all joints: (B, dof) steps for J (B, m, dof), E (B, m)."""
    A = J @ J.transpose(0, 2, 1)
    if damping:
        A = A + damping * damping * np.eye(J.shape[1])
    try:
        x = np.linalg.solve(A, E[:, :, None])[:, :, 0]
        bad = np.zeros(len(E), dtype=bool)
    except np.linalg.LinAlgError:
        x = np.zeros_like(E)
        bad = np.ones(len(E), dtype=bool)
    dq = np.einsum("bij,bi->bj", J, x)
    if not damping:
        lin = np.abs(np.einsum("bij,bj->bi", J, dq) - E).max(axis=1)
        bad |= ~(lin <= SINGULAR_RESIDUAL * np.abs(E).max(axis=1))
    for b in np.flatnonzero(bad):  # rank-deficient lanes: the pseudo-inverse step, as newton_step
        dq[b] = np.linalg.lstsq(J[b], E[b], rcond=PINV_RCOND)[0]
    if max_step is not None:
        step = np.abs(dq).max(axis=1)
        dq *= np.minimum(1.0, max_step / np.maximum(step, 1e-300))[:, None]
    return dq


def project_null(J: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(B, dof) unit vectors along the projection of v (B, dof) onto the null space of J (B, m, dof)."""
    A = J @ J.transpose(0, 2, 1)
    Jv = np.einsum("bij,bj->bi", J, v)
    try:
        x = np.linalg.solve(A, Jv[:, :, None])[:, :, 0]
    except np.linalg.LinAlgError:
        x = np.stack([np.linalg.lstsq(a, y, rcond=PINV_RCOND)[0] for a, y in zip(A, Jv)])
    n = v - np.einsum("bij,bi->bj", J, x)
    return n / np.maximum(np.linalg.norm(n, axis=1), 1e-300)[:, None]


def null_vectors(J: np.ndarray) -> np.ndarray:
    """(B, dof) unit null vectors (last right-singular vector), largest component > 0 (Robot.null_vector_of)."""
    n = np.linalg.svd(J)[2][:, -1, :]
    k = np.argmax(np.abs(n), axis=1)
    return n * np.where(n[np.arange(len(n)), k] < 0.0, -1.0, 1.0)[:, None]


def _targets(kin: BatchKinematics, poses) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(poses, (list, tuple)):
        return np.stack([p.position for p in poses]), np.stack([p.rotation for p in poses])
    return np.asarray(poses.position, dtype=float), np.asarray(poses.rotation, dtype=float)


def solve_ik_batch(kin: BatchKinematics, pose, seeds: np.ndarray, tol: float = 1e-12, max_iter: int = 200):
    """``ik.solve_ik`` on B seeds (B, dof) at once: DLS (λ = 1e-2, steps <= 0.5 rad) to 1e-6,
    then up to 20 Newton steps to ``tol``; enforced limits checked, wrapping joints wrapped.

    Returns (Q (B, dof) [rad], success (B,) bool, residual (B,) max-norm task error).
    """
    robot = kin.robot
    tp, tR = _targets(kin, pose)
    Q = np.array(seeds, dtype=float, copy=True).reshape(-1, kin.dof)
    B = len(Q)
    res = np.full(B, np.inf)
    todo = np.arange(B)
    per_lane = tp.ndim == 2
    for _ in range(max_iter):
        if len(todo) == 0:
            break
        E, J = kin.error_jacobian(Q[todo], tp[todo] if per_lane else tp, tR[todo] if per_lane else tR)
        r = np.abs(E).max(axis=1)
        res[todo] = r
        go = r >= 1e-6
        todo, E, J = todo[go], E[go], J[go]
        if len(todo):
            Q[todo] += newton_steps(J, E, damping=1e-2, max_step=0.5)
    todo = np.arange(B)
    for _ in range(21):
        if len(todo) == 0:
            break
        E, J = kin.error_jacobian(Q[todo], tp[todo] if per_lane else tp, tR[todo] if per_lane else tR)
        r = np.abs(E).max(axis=1)
        res[todo] = r
        go = r >= tol
        todo, E, J = todo[go], E[go], J[go]
        if len(todo) and _ < 20:
            Q[todo] += newton_steps(J, E, max_step=0.5)
        elif len(todo):
            break
    ok = res < max(tol, 1e-10)
    if robot.enforced.any():
        lo, hi = robot.limits[:, 0], robot.limits[:, 1]
        en = robot.enforced
        ok &= np.all(((Q >= lo - 1e-12) & (Q <= hi + 1e-12)) | ~en, axis=1)
    return wrap_to_pi(Q, robot.wraps), ok, res


def correct_batch(kin: BatchKinematics, Q: np.ndarray, tp, tR, max_iter: int = CORRECT_ITER):
    """Newton (min-norm) correction of Q (B, dof) onto the targets. Returns (Q, residual (B,), J (B, m, dof))."""
    Q = np.array(Q, dtype=float, copy=True)
    B = len(Q)
    res = np.full(B, np.inf)
    J_out = np.zeros((B, kin.task_dim, kin.dof))
    todo = np.arange(B)
    per_lane = np.ndim(tp) == 2
    for it in range(max_iter + 1):
        E, J = kin.error_jacobian(Q[todo], tp[todo] if per_lane else tp, tR[todo] if per_lane else tR)
        r = np.abs(E).max(axis=1)
        res[todo] = r
        J_out[todo] = J
        go = r >= TRACE_TOL
        if it == max_iter or not go.any():
            break
        todo, E, J = todo[go], E[go], J[go]
        Q[todo] += newton_steps(J, E)
    return Q, res, J_out


def _torus_embed(P: np.ndarray, wraps: np.ndarray, lo: np.ndarray, box: np.ndarray) -> np.ndarray:
    X = np.array(P, dtype=float)
    X[:, wraps] = np.mod(X[:, wraps], TWO_PI)
    X[:, ~wraps] -= lo[~wraps]
    return np.minimum(X, np.nextafter(box, 0.0))  # mod can round up to the box edge


def _torus_box(P: np.ndarray, wraps: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
    """(lo, box) of a periodic k-d tree: 2 pi on wrapping joints; on the others the data's span
    plus margins wider than r, so no distance up to r is measured across the box edge."""
    lo = np.zeros(P.shape[1])
    box = np.full(P.shape[1], TWO_PI)
    nw = ~wraps
    if nw.any():
        lo[nw] = P[:, nw].min(axis=0) - r - 1.0
        box[nw] = P[:, nw].max(axis=0) - lo[nw] + 2 * r + 2.0
    return lo, box


def near_pairs(P: np.ndarray, r: float, wraps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i < j) of rows of P (N, dof) within ``r`` of each other (wrap-aware ∞-norm).

    Brute force for small N, else a periodic k-d tree (scipy.spatial.cKDTree).
    """
    N = len(P)
    if N < 2:
        return np.zeros(0, dtype=int), np.zeros(0, dtype=int)
    if N <= 48:
        i, j = np.triu_indices(N, 1)
        d = np.abs(P[j] - P[i])
        if wraps.any():
            dw = d[:, wraps] % TWO_PI
            d[:, wraps] = np.minimum(dw, TWO_PI - dw)
        keep = d.max(axis=1) <= r
        return i[keep], j[keep]
    lo, box = _torus_box(P, wraps, r)
    pairs = cKDTree(_torus_embed(P, wraps, lo, box), boxsize=box).query_pairs(
        r * (1 + 1e-12), p=np.inf, output_type="ndarray")
    return pairs[:, 0], pairs[:, 1]


def nearest_distance(P: np.ndarray, C: np.ndarray, wraps: np.ndarray, bound: float) -> np.ndarray:
    """(len(P),) wrap-aware ∞-norm distance [rad] from each row of P to the nearest row of C,
    exact up to ``bound``; inf where no row of C is that close (periodic k-d tree)."""
    if len(C) == 0 or len(P) == 0:
        return np.full(len(P), np.inf)
    lo, box = _torus_box(np.vstack([P, C]), wraps, bound)
    tree = cKDTree(_torus_embed(C, wraps, lo, box), boxsize=box)
    d, _ = tree.query(_torus_embed(P, wraps, lo, box), p=np.inf, distance_upper_bound=bound * (1 + 1e-12))
    return d


def spread(P: np.ndarray, r: float, wraps: np.ndarray, group: np.ndarray | None = None) -> np.ndarray:
    """Indices of rows of P kept greedily in order, so that no two kept rows of the same group are within r."""
    i, j = near_pairs(P, r, wraps)
    if group is not None and len(i):
        same = group[i] == group[j]
        i, j = i[same], j[same]
    keep = np.ones(len(P), dtype=bool)
    if len(i):
        order = np.argsort(j, kind="stable")
        for x, y in zip(i[order].tolist(), j[order].tolist()):
            if keep[x]:
                keep[y] = False
    return np.flatnonzero(keep)


def jump_starts(kin: BatchKinematics, Q0: np.ndarray, J0: np.ndarray, tp: np.ndarray, tR: np.ndarray,
                jumps: int = JUMPS, length: float = JUMP_RAD) -> tuple[np.ndarray, np.ndarray]:
    """Extra lane starts along the manifolds through the rows of Q0 (M, dof): ``jumps`` coarse
    predictor-corrector steps of ∞-norm ``length`` [rad] each way (no gap bound; a direction
    stops where a correction fails). Returns (starts (K, dof) on their rows' poses, row (K,) int).

    A jump may land on another manifold of the pose; its lanes then trace that one, which
    ``trace_stitched`` keeps apart, so only the speed depends on where the starts land."""
    M = len(Q0)
    q = np.repeat(Q0, 2, axis=0)
    n = np.repeat(null_vectors(J0), 2, axis=0)
    n[1::2] *= -1.0
    row = np.repeat(np.arange(M), 2)
    alive = np.arange(2 * M)
    out, out_row = [], []
    for _ in range(jumps):
        if len(alive) == 0:
            break
        qa, na = q[alive], n[alive]
        pred = qa + (length / np.maximum(np.abs(na).max(axis=1), 1e-12))[:, None] * na
        qn, res, J = correct_batch(kin, pred, tp[row[alive]], tR[row[alive]], max_iter=8)
        ok = res < 1e-10
        nn = project_null(J, na)
        alive, qn, nn = alive[ok], qn[ok], nn[ok]
        q[alive], n[alive] = qn, nn
        out.append(qn)
        out_row.append(row[alive])
    if not out:
        return np.zeros((0, Q0.shape[1])), np.zeros(0, dtype=int)
    return np.vstack(out), np.concatenate(out_row)


@dataclass
class Component:
    """One connected curve assembled from lanes: samples (N, dof) [rad] continuous (unwrapped),
    closed loop or open arc, wrap (dof,) int of a loop, end codes (backward end, forward end),
    and the start rows it passes through (the first one is ``configs[0]`` of a loop)."""

    configs: np.ndarray
    closed: bool
    wrap: np.ndarray
    ends: tuple[int, int]
    starts: list[int]


def trace_stitched(
    kin: BatchKinematics,
    starts: np.ndarray,
    J0: np.ndarray,
    tp: np.ndarray,
    tR: np.ndarray,
    group: np.ndarray,
    gap: float,
    max_samples: int,
    check: Callable[[], None] | None = None,
) -> list[Component]:
    """Trace from starts (S, dof) (on their poses, Jacobians J0 (S, m, dof)) in lockstep, stitching lanes.

    Lane 2k leaves start k along its SVD null vector, lane 2k+1 against it. Targets are per
    start (S, 3)/(S, 3, 3); ``group`` (S,) int: lanes meet only lanes of the same group (one
    pose). Two lanes *meet* when their tips are within ``gap`` (wrap-aware ∞-norm), each tip is
    ahead of the other lane (null vector pointing towards it; a lane's own partner only after
    both have moved) and both are unmatched: the curve runs from one start through the first
    lane, across the meeting (a step <= gap) and back along the other lane to its start. A lane
    that is within 4 gap of a facing lane with a lower index waits, so the two cannot step past
    each other (the other one approaches by steps <= 0.95 gap). A lane stuck at a singularity
    can still be met. Starts must be > 2 gap apart (else two lanes may run in parallel).

    Returns the connected components in order of their first start: a loop starts at that
    start; an arc runs from its backward end to its forward end. Every lane ends by meeting,
    an enforced limit, a singularity or its budget (``max_samples`` samples or a travel of
    dof * 2 pi * TRAVEL_TURNS [rad]). ``check`` is called once per lockstep iteration (a time
    budget raises from it).
    """
    robot = kin.robot
    S, dof = starts.shape
    L = 2 * S
    n0 = null_vectors(J0)
    q = np.repeat(starts, 2, axis=0)
    n = np.repeat(n0, 2, axis=0)
    n[1::2] *= -1.0
    man = np.repeat(np.arange(S), 2)
    grp = np.asarray(group)[man]
    ltp, ltR = tp[man], tR[man]
    h = np.full(L, gap)
    h_min = gap * 1e-4
    travelled = np.zeros(L)
    count = np.zeros(L, dtype=int)
    end = np.zeros(L, dtype=int)
    partner = np.full(L, -1)
    shift = np.zeros((L, dof), dtype=int)  # partner's samples + 2 pi shift continue this lane
    cap = 64
    buf = np.empty((L, cap, dof))
    wraps = robot.wraps
    en = robot.enforced
    lo, hi = robot.limits[:, 0], robot.limits[:, 1]
    has_limits = bool(en.any())
    travel_budget = dof * TWO_PI * TRAVEL_TURNS
    cos_turn = np.cos(MAX_TURN)
    it = 0
    near_a = near_b = np.zeros(0, dtype=int)
    while True:
        act = end == ACTIVE
        if not act.any():
            break
        if check is not None:
            check()
        wait = np.zeros(L, dtype=bool)
        is_cand = act | ((end == SINGULAR) & (partner < 0))
        if it % PAIR_REFRESH == 0:
            # lane pairs within 4 gap for the next PAIR_REFRESH iterations: each lane moves at most
            # gap (1 + 1e-9) per iteration and the candidates only drop out, so they are among
            # the pairs within 4 gap + 2 (PAIR_REFRESH - 1) gap (1 + 1e-6) now
            cand = np.flatnonzero(is_cand)
            ia, ib = near_pairs(q[cand], (4 + 2 * (PAIR_REFRESH - 1) * (1 + 1e-6)) * gap, wraps)
            near_a, near_b = cand[ia], cand[ib]
        it += 1
        keep = is_cand[near_a] & is_cand[near_b]
        a, b = near_a[keep], near_b[keep]
        d = np.abs(q[b] - q[a])
        if wraps.any():
            dw = d[:, wraps] % TWO_PI
            d[:, wraps] = np.minimum(dw, TWO_PI - dw)
        keep = d.max(axis=1) <= 4 * gap * (1 + 1e-12)
        a, b = a[keep], b[keep]  # a < b, within 4 gap (wrap-aware ∞-norm)
        if len(a):
            same = man[a] == man[b]
            ok = (grp[a] == grp[b]) & (act[a] | act[b])
            ok &= ~same | ((travelled[a] + travelled[b] > 3 * gap) & (count[a] + count[b] > 4))
            a, b = a[ok], b[ok]
            dw = wrap_to_pi(q[b] - q[a], wraps)
            facing = (np.einsum("ij,ij->i", dw, n[a]) > 0.0) & (np.einsum("ij,ij->i", dw, n[b]) < 0.0)
            a, b, dw = a[facing], b[facing], dw[facing]
            dist = np.abs(dw).max(axis=1)
            wait[b[act[a] & act[b]]] = True
            met = np.flatnonzero(dist <= gap)
            for k in met[np.argsort(dist[met], kind="stable")]:
                x, y = a[k], b[k]
                if partner[x] >= 0 or partner[y] >= 0:
                    continue
                partner[x], partner[y] = y, x
                end[x] = end[y] = CLOSED
                s = np.round((q[x] + dw[k] - q[y]) / TWO_PI).astype(int)
                shift[x], shift[y] = s, -s
                wait[x] = wait[y] = False
        idx = np.flatnonzero((end == ACTIVE) & ~wait)
        if len(idx) == 0:
            continue
        qi, ni = q[idx], n[idx]
        hi_ = np.minimum(h[idx], 0.95 * gap / np.maximum(np.abs(ni).max(axis=1), 1e-12))
        h[idx] = hi_
        q_new, res, J = correct_batch(kin, qi + hi_[:, None] * ni, ltp[idx], ltR[idx])
        step = np.abs(q_new - qi).max(axis=1)
        ok = (res < TRACE_TOL) & (step <= gap * (1 + 1e-9))
        n_new = project_null(J, ni)
        ok &= np.einsum("ij,ij->i", n_new, ni) > cos_turn
        bad = idx[~ok]
        h[bad] *= 0.5
        end[bad[h[bad] < h_min]] = SINGULAR
        good = np.flatnonzero(ok)
        if has_limits and len(good):
            out = np.any(en & ((q_new[good] < lo) | (q_new[good] > hi)), axis=1)
            end[idx[good[out]]] = LIMIT
            good = good[~out]
        g = idx[good]
        if len(g):
            if count[g].max() >= cap:
                cap *= 2
                nb = np.empty((L, cap, dof))
                nb[:, : buf.shape[1]] = buf
                buf = nb
            buf[g, count[g]] = q_new[good]
            count[g] += 1
            travelled[g] += step[good]
            q[g] = q_new[good]
            n[g] = n_new[good]
            h[g] *= 1.6
            over = (count[g] >= max_samples) | (travelled[g] > travel_budget)
            end[g[over]] = SAMPLES
    return _assemble(starts, buf, count, end, partner, shift)


def _walk(lane: int, origin: int, starts, buf, count, end, partner, shift):
    """Follow ``lane`` from its start across meetings. Returns (pieces after the start,
    final 2 pi shift (dof,), end code, starts passed); end CLOSED when it came back to ``origin``."""
    dof = starts.shape[1]
    cur = np.zeros(dof, dtype=int)
    pieces, passed = [], []
    while True:
        pieces.append(buf[lane, : count[lane]] + TWO_PI * cur)
        p = partner[lane]
        if p < 0:
            return pieces, cur, int(end[lane]), passed
        cur = cur + shift[lane]
        pieces.append(buf[p, : count[p]][::-1] + TWO_PI * cur)
        k = p // 2
        if k == origin:
            return pieces, cur, CLOSED, passed
        pieces.append(starts[k][None] + TWO_PI * cur)
        passed.append(k)
        lane = p ^ 1


def _assemble(starts, buf, count, end, partner, shift) -> list[Component]:
    S, dof = starts.shape
    seen = np.zeros(S, dtype=bool)
    out = []
    for i in range(S):
        if seen[i]:
            continue
        seen[i] = True
        fwd, wrap, fend, passed = _walk(2 * i, i, starts, buf, count, end, partner, shift)
        seen[passed] = True
        if fend == CLOSED:
            out.append(Component(np.vstack([starts[i][None]] + fwd), True, wrap, (CLOSED, CLOSED), [i] + passed))
            continue
        bwd, _, bend, bpassed = _walk(2 * i + 1, i, starts, buf, count, end, partner, shift)
        seen[bpassed] = True
        back = np.vstack([starts[i][None]] + bwd)[::-1]
        out.append(Component(np.vstack([back] + fwd), False, np.zeros(dof, dtype=int), (bend, fend),
                             bpassed[::-1] + [i] + passed))
    return out


__all__ = ["BatchKinematics", "rotvec", "newton_steps", "project_null", "null_vectors", "solve_ik_batch",
           "correct_batch", "trace_stitched", "near_pairs", "spread", "jump_starts", "nearest_distance",
           "Component", "MAX_TURN", "TRACE_TOL",
           "TRAVEL_TURNS"]
