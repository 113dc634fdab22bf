"""The task: its kind (pose, position, xy) and the one home of the task/pose error.

A task fixes what part of the tool frame the goal constrains: ``pose`` (6-D: position and
orientation), ``position`` (3-D) or ``xy`` (2-D, planar arms). :class:`TaskKind` names them;
as a ``StrEnum`` it compares equal to, hashes like and serializes as its string value, so
plan JSON and scenario TOML keep their bytes.

The error of a tool frame (p, R) w.r.t. a target (p*, R*) is the position difference
``p* - p`` [m] and the world-frame rotation vector taking R to R* [rad] (MuJoCo's
``mju_mat2Quat`` + ``mju_quat2Vel``). Three shapes of it live here: the task-dimension
vector of one frame (``task_error``: the Newton/IK residual of Robot), the same for a batch
(``task_errors``, with the batched ``rotation_vectors``: the vectorized tracer) and the
full (3,) + (3,) pair (``pose_error``: what the dm_env task observes). Every caller
(kinematics.robot, planning.tracing, env.task) uses these, so that the planner, the
simulator and the environment agree on what "at the goal" means.
"""

from __future__ import annotations

from enum import StrEnum

import mujoco
import numpy as np


class TaskKind(StrEnum):
    """What the goal constrains: the full pose, the position, or the planar (x, y) position."""

    POSE = "pose"
    POSITION = "position"
    XY = "xy"

    @property
    def dim(self) -> int:
        """Task dimension: 6, 3 or 2."""
        return TASKS[self]

    def __repr__(self) -> str:
        """As its value (``'xy'``), so messages written with ``{task!r}`` read as before."""
        return repr(self.value)


#: Valid task kinds and their dimension.
TASKS: dict[TaskKind, int] = {TaskKind.POSE: 6, TaskKind.POSITION: 3, TaskKind.XY: 2}


def rotation_vector(target: np.ndarray, current: np.ndarray, out: np.ndarray | None = None,
                    quat: np.ndarray | None = None) -> np.ndarray:
    """(3,) world-frame rotation vector [rad] from ``current`` to ``target`` (3x3 matrices),
    written to ``out`` (a contiguous (3,) array) if given; ``quat``: a (4,) scratch array."""
    if quat is None:
        quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, (target @ current.T).ravel())
    vel = np.empty(3) if out is None else out
    mujoco.mju_quat2Vel(vel, quat, 1.0)
    return vel


def task_error(kind: TaskKind, target_p: np.ndarray, target_R: np.ndarray, p: np.ndarray, R: np.ndarray,
               quat: np.ndarray | None = None) -> np.ndarray:
    """(task_dim,) error of the tool frame (p (3,) [m], R (3, 3)) w.r.t. the target, a new array:
    position rows [m], then (pose) the rotation vector [rad]; J dq = e moves towards the target."""
    if kind == TaskKind.POSE:
        err = np.empty(6)
        np.subtract(target_p, p, out=err[:3])
        rotation_vector(target_R, R, out=err[3:], quat=quat)
        return err
    if kind == TaskKind.POSITION:
        return target_p - p
    return target_p[:2] - p[:2]


def pose_error(kind: TaskKind, target_p: np.ndarray, target_R: np.ndarray, p: np.ndarray,
               R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(position error (3,) [m], orientation error (3,) [rad]) of the tool frame w.r.t. the
    target, zero where the task does not constrain it (z for ``xy``, orientation unless ``pose``)."""
    ep = np.array(target_p, dtype=float) - p
    eo = np.zeros(3)
    if kind == TaskKind.POSE:
        rotation_vector(target_R, R, out=eo)
    elif kind == TaskKind.XY:
        ep[2] = 0.0
    return ep, eo


def rotation_vectors(M: np.ndarray) -> np.ndarray:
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


def task_errors(kind: TaskKind, target_p: np.ndarray, target_R: np.ndarray, P: np.ndarray,
                R: np.ndarray) -> np.ndarray:
    """(B, task_dim) ``task_error`` of B tool frames (P (B, 3) [m], R (B, 3, 3)); targets
    broadcast ((3,)/(3, 3) or per frame (B, 3)/(B, 3, 3)). The orientation rows come from
    ``rotation_vectors`` (the same rotation vector as ``rotation_vector``, to rounding)."""
    ep = target_p - P
    if kind == TaskKind.POSE:
        E = np.empty((len(P), 6))
        E[:, :3] = ep
        E[:, 3:] = rotation_vectors(target_R @ R.transpose(0, 2, 1))
        return E
    if kind == TaskKind.POSITION:
        return ep
    return ep[:, :2]


__all__ = ["TaskKind", "TASKS", "rotation_vector", "rotation_vectors", "task_error", "task_errors",
           "pose_error"]
