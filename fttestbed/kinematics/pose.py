"""Task-space poses: position [m] + rotation matrix, with the paper's Euler "System I".

``Pose`` is a frozen, validated tool pose in the world frame: a (3,) position [m] and a
(3, 3) rotation matrix (columns = tool axes), both read-only. It is built from Euler angles
[deg] (``from_euler``; the default "ZXZ" is the paper's System I, intrinsic z, x', z''),
from a (w, x, y, z) quaternion or directly, and reads back as either.

Why a value type: start and goal poses travel through scenarios, plans, the planner, the
simulator and the environment; validating once (finite, orthonormal, right-handed) means no
consumer has to. ``position_error`` / ``orientation_error`` compare two poses (distance [m],
angle [rad]); the task error the planner and simulator converge on is kinematics.task.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from numpy.typing import ArrayLike

import numpy as np
from scipy.spatial.transform import Rotation

from ..errors import InputError
from .task import rotation_vector

#: Valid Euler conventions: scipy's, upper case = intrinsic. "ZXZ" is the paper's System I
#: (intrinsic z, x', z'' rotations).
EULER_CONVENTIONS = ("ZXZ", "ZYZ", "XYZ", "ZYX", "xyz", "zyx", "zxz")


def as_vector(value: object, size: int, name: str) -> np.ndarray:
    """Return ``value`` as a finite float array of shape ``(size,)`` or raise InputError."""
    arr = np.asarray(value, dtype=float)
    if arr.shape != (size,):
        raise InputError(f"{name}: expected shape ({size},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: must be finite, got {arr.tolist()}")
    return arr


@dataclass(frozen=True)
class Pose:
    """A tool pose in the world frame."""

    position: np.ndarray
    """(3,) tool position [m]."""
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    """(3, 3) rotation matrix of the tool frame (columns = tool axes in world)."""

    def __post_init__(self) -> None:
        p = as_vector(self.position, 3, "pose.position")
        r = np.asarray(self.rotation, dtype=float)
        if r.shape != (3, 3) or not np.all(np.isfinite(r)):
            raise InputError(f"pose.rotation: expected a finite (3, 3) matrix, got shape {r.shape}")
        if np.abs(r @ r.T - np.eye(3)).max() > 1e-6 or np.linalg.det(r) < 0:
            raise InputError("pose.rotation: not a rotation matrix (R R^T != I or det < 0)")
        p.flags.writeable = False
        r = r.copy()
        r.flags.writeable = False
        object.__setattr__(self, "position", p)
        object.__setattr__(self, "rotation", r)

    @classmethod
    def from_euler(
        cls, position: ArrayLike, angles_deg: ArrayLike, convention: str = "ZXZ"
    ) -> Pose:
        """Pose from Euler angles [deg]; the default "ZXZ" is the paper's System I."""
        if convention not in EULER_CONVENTIONS:
            raise InputError(
                f"convention: unknown {convention!r}; valid: {', '.join(EULER_CONVENTIONS)}"
            )
        a = as_vector(angles_deg, 3, "euler angles [deg]")
        rot = Rotation.from_euler(convention, a, degrees=True).as_matrix()
        return cls(as_vector(position, 3, "position"), rot)

    @classmethod
    def from_quaternion(cls, position: ArrayLike, quaternion_wxyz: ArrayLike) -> Pose:
        """Pose from a (w, x, y, z) unit quaternion (normalised here)."""
        q = as_vector(quaternion_wxyz, 4, "quaternion_wxyz")
        norm = np.linalg.norm(q)
        if norm < 1e-9:
            raise InputError(f"quaternion_wxyz: zero quaternion {q.tolist()}")
        rot = Rotation.from_quat(q[[1, 2, 3, 0]] / norm).as_matrix()
        return cls(as_vector(position, 3, "position"), rot)

    def euler(self, convention: str = "ZXZ") -> np.ndarray:
        """(3,) Euler angles [deg] of the rotation in ``convention`` (System I by default)."""
        return Rotation.from_matrix(self.rotation).as_euler(convention, degrees=True)

    def quaternion_wxyz(self) -> np.ndarray:
        """(4,) unit quaternion (w, x, y, z)."""
        x, y, z, w = Rotation.from_matrix(self.rotation).as_quat()
        return np.array([w, x, y, z])

    def position_error(self, other: Pose) -> float:
        """Distance between the two positions [m]."""
        return float(np.linalg.norm(self.position - other.position))

    def orientation_error(self, other: Pose) -> float:
        """Angle of the relative rotation between the two frames [rad]."""
        return float(np.linalg.norm(rotation_vector(other.rotation, self.rotation)))


__all__ = ["Pose", "EULER_CONVENTIONS", "as_vector"]
