"""Global kinematic failure-tolerance measures from self-motion manifolds (paper Section V).

Per manifold, joint i's excursion Δθ_i is its range over the manifold. For a pose with
several disjoint manifolds, ``tolerance_measures`` takes each joint's largest excursion
over them (the best manifold per joint) and also reports the per-manifold values. A joint
whose excursion is below CRITICAL_EXCURSION is critical: no hyperplane H_i can cross the
goal's manifolds, so no failure of it can be tolerated (the planner drops it or refuses).

Why: the measures decide which joints the planner even tries to tolerate, and they are
the paper's numbers for an arm (τ_min, τ_ave, τ_ratio, τ_prod, eqs. 10-13:
``measures_from_excursion``; ``estimate_robot_measures`` samples poses for a whole arm).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from tqdm import tqdm

from ..errors import InputError
from ..kinematics.ik import random_configuration
from ..kinematics.robot import Robot
from .manifolds import DEFAULT_GAP, SelfMotionManifold, trace_many

#: Poses traced together in one lockstep batch by estimate_robot_measures.
BATCH_POSES = 64
#: Excursion below which a joint is critical (globally failure intolerant) [rad].
CRITICAL_EXCURSION = 1e-6


@dataclass(frozen=True)
class ToleranceMeasures:
    """Paper eqs. 10-13 from joint excursions."""

    tau_min: float
    """min_i |Δθ_i| [rad] (eq. 10): the worst-case measure."""
    tau_ave: float
    """sqrt(sum_i Δθ_i^2) [rad] (eq. 11)."""
    tau_ratio: float
    """min_i |Δθ_i| / max_i |Δθ_i| (eq. 12), dimensionless."""
    tau_prod: float
    """prod_i |Δθ_i| [rad^n] (eq. 13)."""
    excursion: np.ndarray
    """(dof,) Δθ_i [rad]."""
    critical_joints: tuple[int, ...]
    """1-based joints with excursion < CRITICAL_EXCURSION (intolerant to a locked failure)."""

    def to_dict(self) -> dict:
        return {
            "tau_min": self.tau_min,
            "tau_ave": self.tau_ave,
            "tau_ratio": self.tau_ratio,
            "tau_prod": self.tau_prod,
            "excursion_rad": self.excursion.tolist(),
            "critical_joints": list(self.critical_joints),
        }


def measures_from_excursion(excursion: np.ndarray) -> ToleranceMeasures:
    """Eqs. 10-13 from a (dof,) excursion vector [rad]."""
    ex = np.abs(np.asarray(excursion, dtype=float))
    if ex.ndim != 1 or ex.size == 0 or not np.all(np.isfinite(ex)):
        raise InputError(f"excursion: expected a finite (dof,) vector, got shape {ex.shape}")
    top = float(ex.max())
    critical = tuple(int(i) + 1 for i in np.flatnonzero(ex < CRITICAL_EXCURSION))
    return ToleranceMeasures(
        tau_min=float(ex.min()),
        tau_ave=float(np.sqrt(np.sum(ex**2))),
        tau_ratio=float(ex.min() / top) if top > 0 else 0.0,
        tau_prod=float(np.prod(ex)),
        excursion=ex,
        critical_joints=critical,
    )


def tolerance_measures(manifolds: list[SelfMotionManifold] | SelfMotionManifold) -> ToleranceMeasures:
    """Measures of a pose from its manifolds: each joint's largest excursion over them."""
    if isinstance(manifolds, SelfMotionManifold):
        manifolds = [manifolds]
    if not manifolds:
        raise InputError("manifolds: empty list")
    ex = np.max([m.excursion for m in manifolds], axis=0)
    return measures_from_excursion(ex)


def relative_manipulability(robot: Robot, q: np.ndarray) -> np.ndarray:
    """(dof,) |n_i| at ``q``: joint i's share of the self-motion (0 => intolerant to i here)."""
    return np.abs(robot.null_vector(q))


@dataclass(frozen=True)
class RobotMeasures:
    """Estimate of a robot's global measures over sampled poses."""

    samples: int
    mean: ToleranceMeasures
    """Measures of the mean excursion over the sampled manifolds."""
    excursion_min: np.ndarray
    """(dof,) smallest excursion of each joint over the samples [rad]."""
    excursion_max: np.ndarray
    """(dof,) largest excursion of each joint over the samples [rad]."""
    critical_joints: tuple[int, ...]
    """1-based joints whose excursion stayed < CRITICAL_EXCURSION on every sample."""
    tau_min_mean: float
    tau_ave_mean: float
    tau_ratio_mean: float
    tau_prod_mean: float

    def to_dict(self) -> dict:
        return {
            "samples": self.samples,
            "mean": self.mean.to_dict(),
            "excursion_min_rad": self.excursion_min.tolist(),
            "excursion_max_rad": self.excursion_max.tolist(),
            "critical_joints": list(self.critical_joints),
            "tau_min_mean": self.tau_min_mean,
            "tau_ave_mean": self.tau_ave_mean,
            "tau_ratio_mean": self.tau_ratio_mean,
            "tau_prod_mean": self.tau_prod_mean,
        }


def estimate_robot_measures(
    robot: Robot, samples: int, rng: np.random.Generator, gap: float = DEFAULT_GAP, progress: bool = True
) -> RobotMeasures:
    """Sample random configurations, trace the manifold through each, aggregate the measures."""
    if not isinstance(rng, np.random.Generator):
        raise InputError(f"rng: expected numpy.random.Generator, got {type(rng).__name__}")
    if int(samples) < 1:
        raise InputError(f"samples: must be >= 1, got {samples!r}")
    exs, per = [], []
    Q = random_configuration(robot, rng, int(samples))
    with tqdm(total=len(Q), desc="manifolds", disable=not progress, unit="pose") as bar:
        for s in range(0, len(Q), BATCH_POSES):  # one lockstep batch of traces per chunk of poses
            chunk = Q[s : s + BATCH_POSES]
            for m in trace_many(robot, [robot.forward(q) for q in chunk], chunk, gap):
                exs.append(m.excursion)
                per.append(measures_from_excursion(m.excursion))
            bar.update(len(chunk))
    E = np.array(exs)
    return RobotMeasures(
        samples=len(E),
        mean=measures_from_excursion(E.mean(axis=0)),
        excursion_min=E.min(axis=0),
        excursion_max=E.max(axis=0),
        critical_joints=tuple(int(i) + 1 for i in np.flatnonzero(E.max(axis=0) < CRITICAL_EXCURSION)),
        tau_min_mean=float(np.mean([p.tau_min for p in per])),
        tau_ave_mean=float(np.mean([p.tau_ave for p in per])),
        tau_ratio_mean=float(np.mean([p.tau_ratio for p in per])),
        tau_prod_mean=float(np.mean([p.tau_prod for p in per])),
    )


__all__ = [
    "ToleranceMeasures",
    "RobotMeasures",
    "tolerance_measures",
    "measures_from_excursion",
    "relative_manipulability",
    "estimate_robot_measures",
    "CRITICAL_EXCURSION",
]
