"""Batched kinematics, IK and lockstep manifold continuation for many configurations at once.

``BatchKinematics`` evaluates the tool pose, the task error and the task Jacobian of B
configurations with a handful of vectorized numpy operations per joint: the same recursion
as MuJoCo's ``mj_kinematics`` (body offset and orientation, then each joint's rotation about
its anchor, angles measured from ``qpos0``) and ``mj_jacSite`` (hinge column
``[a x (p - anchor); a]``, slide column ``[a; 0]``), checked against MuJoCo to 1e-12 in
tests/test_discovery.py. One call costs a few MuJoCo calls' worth of Python overhead for all
B lanes, which is what makes the tracer's per-sample cost close to one raw
mj_kinematics + mj_comPos + mj_jacSite + SVD step (bench/manifolds.py).

``trace_lanes`` runs the predictor-corrector of :mod:`.manifolds` on L lanes in lockstep:
each manifold is traced from its start in both directions at once (two lanes) and is closed
when the forward lane reaches the backward lane's current sample (wrap-aware, within
``gap`` ahead); the backward lane waits once the forward one is within a few gaps of it.
Every lane ends by closure, an enforced joint limit, a singularity (step below ``gap * 1e-4``)
or its budget: ``max_samples`` samples or a travel of ``dof * 2 pi * TRAVEL_TURNS`` [rad]
(∞-norm steps summed), whichever comes first.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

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
#: End codes of a lane (``manifolds.EndReason`` names them).
ACTIVE, CLOSED, SINGULAR, LIMIT, SAMPLES, KILLED = 0, 1, 2, 3, 4, 5


def _mat(quat: np.ndarray) -> np.ndarray:
    out = np.empty(9)
    mujoco.mju_quat2Mat(out, np.asarray(quat, dtype=float))
    return out.reshape(3, 3)


def _skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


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
                joints.append((int(m.jnt_qposadr[j]), hinge, np.array(m.jnt_pos[j], dtype=float), axis,
                               K, K @ K, float(m.qpos0[int(m.jnt_qposadr[j])])))
            ident = np.allclose(rot, np.eye(3), atol=0.0)
            self.chain.append((np.array(m.body_pos[b], dtype=float), None if ident else rot, joints))
        self.site_pos = np.array(m.site_pos[robot.site_id], dtype=float)
        srot = _mat(m.site_quat[robot.site_id])
        self.site_rot = None if np.allclose(srot, np.eye(3), atol=0.0) else srot

    def frames(self, Q: np.ndarray):
        """(tool position (B, 3) [m], tool rotation (B, 3, 3), joint axes (B, dof, 3), anchors (B, dof, 3))."""
        B = len(Q)
        p = np.zeros((B, 3))
        R = np.broadcast_to(np.eye(3), (B, 3, 3)).copy()
        axes = np.zeros((B, self.dof, 3))
        anchors = np.zeros((B, self.dof, 3))
        for pos, rot, joints in self.chain:
            p = p + R @ pos
            if rot is not None:
                R = R @ rot
            for adr, hinge, jpos, axis, K, K2, q0 in joints:
                ax = R @ axis
                anc = p + R @ jpos
                axes[:, adr] = ax
                anchors[:, adr] = anc
                t = Q[:, adr] - q0
                if hinge:
                    s, c = np.sin(t), np.cos(t)
                    R = R + s[:, None, None] * (R @ K) + (1.0 - c)[:, None, None] * (R @ K2)
                    p = anc - R @ jpos
                else:
                    p = p + ax * t[:, None]
        tool_p = p + R @ self.site_pos
        tool_R = R if self.site_rot is None else R @ self.site_rot
        return tool_p, tool_R, axes, anchors

    def error_jacobian(self, Q: np.ndarray, target_p: np.ndarray, target_R: np.ndarray):
        """Task error E (B, task_dim) with J dq = E reaching the target, and J (B, task_dim, dof).

        Targets broadcast: (3,)/(3, 3) or per lane (B, 3)/(B, 3, 3). Position rows [m], then a
        world-frame rotation vector from the tool to the target [rad] (as Robot.task_error).
        """
        p, R, axes, anchors = self.frames(Q)
        hinge_cols = np.cross(axes, p[:, None, :] - anchors)
        jp = np.where(self._hinge[None, :, None], hinge_cols, axes).transpose(0, 2, 1)
        ep = target_p - p
        if self.task == "pose":
            jr = np.where(self._hinge[None, :, None], axes, 0.0).transpose(0, 2, 1)
            J = np.concatenate([jp, jr], axis=1)
            E = np.concatenate([ep, rotvec(target_R @ R.transpose(0, 2, 1))], axis=1)
            return E, J
        if self.task == "position":
            return ep, jp
        return ep[:, :2], jp[:, :2]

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


@dataclass
class LaneResult:
    """One lane's samples after its start (K, dof) [rad], end code, and (closed lanes) partner/wrap."""

    samples: np.ndarray
    end: int


def trace_lanes(
    kin: BatchKinematics,
    starts: np.ndarray,
    J0: np.ndarray,
    tp: np.ndarray,
    tR: np.ndarray,
    gap: float,
    max_samples: int,
    kill_duplicates: bool = False,
):
    """Trace M manifolds from starts (M, dof) (on their poses, Jacobians J0 (M, m, dof)) in lockstep.

    Lane 2k runs manifold k forward (along its SVD null vector), lane 2k+1 backward. Targets
    are per manifold (M, 3)/(M, 3, 3). With ``kill_duplicates``, a manifold whose lanes pass
    within 2 gap of the start of another live manifold (or whose start another's lanes pass)
    is dropped, the one with the higher index (both trace the same curve).

    Returns (per lane: samples (K, dof) after the start, end code), per manifold: wrap (dof,)
    int of a closed loop (forward lane's last sample + delta = backward lane's last + 2 pi wrap).
    """
    robot = kin.robot
    M, dof = starts.shape
    L = 2 * M
    n0 = null_vectors(J0)
    q = np.repeat(starts, 2, axis=0)
    n = np.repeat(n0, 2, axis=0)
    n[1::2] *= -1.0
    man = np.repeat(np.arange(M), 2)
    ltp, ltR = tp[man], tR[man]
    h = np.full(L, gap)
    h_min = gap * 1e-4
    travelled = np.zeros(L)
    count = np.zeros(L, dtype=int)
    end = np.zeros(L, dtype=int)
    wait = np.zeros(L, dtype=bool)
    cap = 256
    buf = np.empty((L, cap, dof))
    wraps = robot.wraps
    en = robot.enforced
    lo, hi = robot.limits[:, 0], robot.limits[:, 1]
    has_limits = bool(en.any())
    travel_budget = dof * TWO_PI * TRAVEL_TURNS
    wrap_out = np.zeros((M, dof), dtype=int)
    cos_turn = np.cos(MAX_TURN)
    dead = np.zeros(M, dtype=bool)
    while True:
        act = end == ACTIVE
        if not act.any():
            break
        # closure: forward lane meets its backward partner (both active), wrap-aware
        f = np.flatnonzero(act[0::2] & act[1::2])
        wait[:] = False
        if len(f):
            lf, lb = 2 * f, 2 * f + 1
            dw = wrap_to_pi(q[lb] - q[lf], wraps)
            dist = np.abs(dw).max(axis=1)
            ahead = np.einsum("ij,ij->i", dw, n[lf]) > 0.0
            far_enough = (travelled[lf] + travelled[lb] > 3 * gap) & (count[lf] + count[lb] > 4)
            near = ahead & far_enough
            wait[lb] = near & (dist <= 4 * gap)
            met = near & (dist <= gap)
            for k in np.flatnonzero(met):
                a, b = lf[k], lb[k]
                end[a] = end[b] = CLOSED
                wrap_out[f[k]] = np.round((q[a] + dw[k] - q[b]) / TWO_PI).astype(int)
        if kill_duplicates and M > 1:
            live = np.flatnonzero(end == ACTIVE)
            if len(live):
                d = np.zeros((len(live), M))
                for j in range(dof):
                    dj = np.abs(q[live, None, j] - starts[None, :, j])
                    if wraps[j]:
                        dj %= TWO_PI
                        np.minimum(dj, TWO_PI - dj, out=dj)
                    np.maximum(d, dj, out=d)
                own = man[live]
                d[np.arange(len(live)), own] = np.inf
                d[:, dead] = np.inf
                hit_l, hit_m = np.nonzero(d < 2 * gap)
                for li, mb in zip(hit_l, hit_m):
                    ma = own[li]
                    if dead[ma] or dead[mb]:
                        continue
                    loser = max(ma, mb)
                    dead[loser] = True
                    end[2 * loser] = end[2 * loser + 1] = KILLED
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
    lanes = [LaneResult(buf[i, : count[i]].copy(), int(end[i])) for i in range(L)]
    return lanes, wrap_out


__all__ = ["BatchKinematics", "rotvec", "newton_steps", "project_null", "null_vectors", "solve_ik_batch",
           "correct_batch", "trace_lanes", "MAX_TURN", "TRACE_TOL", "TRAVEL_TURNS"]
