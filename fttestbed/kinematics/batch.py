"""Batched kinematics: tool frame, task error and task Jacobian of B configurations at once.

``BatchKinematics`` evaluates the tool pose, the task error and the task Jacobian of B
configurations with a handful of vectorized numpy operations per joint: the same recursion
as MuJoCo's ``mj_kinematics`` (body offset and orientation, then each joint's rotation about
its anchor, angles measured from ``qpos0``) and ``mj_jacSite`` (hinge column
``[a x (p - anchor); a]``, slide column ``[a; 0]``), checked against MuJoCo to 1e-12 in
tests/test_discovery.py. The task error is :func:`.task.task_errors`, the one home of it.

Why: one call costs a few MuJoCo calls' worth of Python overhead for all B lanes, which is
what makes the manifold tracer's per-sample cost (planning/tracing.py) and the batched IK
(``ik.solve_ik_batch``) close to one raw mj_kinematics + mj_comPos + mj_jacSite call
(bench/manifolds.py).
"""

from __future__ import annotations

import mujoco
import numpy as np

from .robot import Robot
from .task import TaskKind, task_errors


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

    def frames(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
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

    def error_jacobian(self, Q: np.ndarray, target_p: np.ndarray,
                       target_R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Task error E (B, task_dim) with J dq = E reaching the target, and J (B, task_dim, dof).

        Targets broadcast: (3,)/(3, 3) or per lane (B, 3)/(B, 3, 3). Position rows [m], then a
        world-frame rotation vector from the tool to the target [rad] (as Robot.task_error).
        """
        p, R, axes, anchors = self.frames(Q)
        B, dof = len(Q), self.dof
        d = p[:, None, :] - anchors
        a0, a1, a2 = axes[:, :, 0], axes[:, :, 1], axes[:, :, 2]
        d0, d1, d2 = d[:, :, 0], d[:, :, 1], d[:, :, 2]
        rows = 6 if self.task == TaskKind.POSE else 3
        J = np.empty((B, rows, dof))
        J[:, 0] = a1 * d2 - a2 * d1  # hinge column a x (p - anchor)
        J[:, 1] = a2 * d0 - a0 * d2
        J[:, 2] = a0 * d1 - a1 * d0
        slide = ~self._hinge
        if slide.any():
            J[:, :3, slide] = axes[:, slide].transpose(0, 2, 1)
        if self.task == TaskKind.POSE:
            J[:, 3:] = axes.transpose(0, 2, 1)
            if slide.any():
                J[:, 3:, slide] = 0.0
        elif self.task == TaskKind.XY:
            J = J[:, :2]
        return task_errors(self.task, target_p, target_R, p, R), J

    @property
    def _hinge(self) -> np.ndarray:
        h = getattr(self, "_hinge_mask", None)
        if h is None:
            m = self.robot.model
            h = np.array([int(m.jnt_type[j]) == mujoco.mjtJoint.mjJNT_HINGE for j in range(m.njnt)])
            self._hinge_mask = h
        return h


__all__ = ["BatchKinematics"]
