"""Building the certified failure surface for one (θ_s, γ_g) pair (paper Section IV, step 4).

Monotonic paths (linear, then quadratic eq. 7, then cubic eqs. 8-9) run from θ_s to
points of γ_g (every exact hyperplane hit among them), each certified collision free as a
polyline; neighbouring paths are joined by straight-line connections into a triangulated
surface whose every triangle is certified (surface.py, certify.py). All paths first share
one shape ŝ (so they vary smoothly along γ_g); failing that, each path gets its own,
starting from its neighbour's, and blocked strips are repaired with a neighbour's shape.

Why a builder object: the planner tries pairs one after the other, and the builder keeps
what they share (scene, options, the Generator, the time budget) and reports why a pair
failed (``SurfaceBuilder.build`` returns the surface or the reason).
"""

from __future__ import annotations

from typing import NamedTuple
from collections.abc import Sequence

import numpy as np

from ..collision.certify import certified_polyline, segment_certified, segment_weights
from ..collision.scene import Scene
from .monotonic import evaluate, random_cubic
from .necessary import CandidatePair
from .options import Deadline, PlannerOptions
from .surface import certify_triangles, grid_triangles


def shape_linear(dof: int) -> np.ndarray:
    """(dof, 4) cubic coefficients of the straight line ŝ(t) = t."""
    S = np.zeros((dof, 4))
    S[:, 1] = 1.0
    return S


def shape_quadratic(rng: np.random.Generator, dof: int) -> np.ndarray:
    """(dof, 4) a random monotonic quadratic ŝ(t) = (1 + g) t - g t^2, |g| <= 1 (eq. 7)."""
    g = rng.uniform(-1.0, 1.0, dof)  # eq. 7 with α = g Δ, |g| <= 1
    S = np.zeros((dof, 4))
    S[:, 1] = 1.0 + g
    S[:, 2] = -g
    return S


def shape_cubic(rng: np.random.Generator, dof: int) -> np.ndarray:
    """(dof, 4) a random monotonic cubic from 0 to 1 (eqs. 8-9)."""
    return random_cubic(np.zeros(dof), np.ones(dof), rng)


def path_from_shape(ts: np.ndarray, tg: np.ndarray, S: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(T, dof) samples of θ_s + Δ ⊙ ŝ(t): monotonic for every Δ since ŝ is."""
    C = S * (tg - ts)[:, None]
    C[:, 0] += ts
    P = evaluate(C, t)
    P[0] = ts
    P[-1] = tg
    return P


def select_targets(window: np.ndarray, is_hit: Sequence[Sequence[int]], spacing: float) -> list[int]:
    """Indices of γ_g samples that get a surface path: both ends, every hyperplane hit, and
    enough samples in between that consecutive targets are at most ``spacing`` [rad] apart."""
    keep = [0]
    for j in range(1, len(window) - 1):
        d = np.abs(window[j] - window[keep[-1]]).max()
        if d < 1e-6:
            continue  # the same point twice (two hyperplanes crossing together)
        if is_hit[j] or d >= spacing:
            keep.append(j)
    if np.abs(window[-1] - window[keep[-1]]).max() < 1e-6 and len(keep) > 1:
        keep.pop()
    keep.append(len(window) - 1)
    return keep


class BuiltSurface(NamedTuple):
    """A certified failure surface."""

    paths: np.ndarray
    """(K, T, dof) monotonic paths [rad] from θ_s to γ_g(u_k)."""
    kinds: list[str]
    """(K,) shape of each path: "linear", "quadratic", "cubic" or "shared"."""
    u: np.ndarray
    """(K,) γ_g parameter of each path's end point."""


class SurfaceBuilder:
    """Builds certified failure surfaces with the scene's margin, drawing shapes from ``rng``.

    With a ``deadline``, every shape tried first checks it (PlanningError, stage "surface",
    naming ``tried``: what the caller has tried so far)."""

    def __init__(self, scene: Scene, opts: PlannerOptions, rng: np.random.Generator,
                 deadline: Deadline | None = None):
        self.scene = scene
        self.robot = scene.robot
        self.opts = opts
        self.rng = rng
        self.t = np.linspace(0.0, 1.0, opts.path_samples)
        self.deadline = deadline
        #: what has been tried so far, for the time-budget error
        self.tried = "the first (θ_s, γ_g) pair"

    def _tick(self, what: str) -> None:
        if self.deadline is not None:
            self.deadline.check("surface", f"{self.tried}; in the current pair: {what}")

    def path(
        self, ts: np.ndarray, tg: np.ndarray, prev_shape: np.ndarray | None
    ) -> tuple[str, np.ndarray, np.ndarray, np.ndarray] | None:
        """First certified path θ_s -> tg: (kind, shape (dof, 4), path (T, dof), per-geom
        clearances (T, G)), or None."""
        dof = self.robot.dof
        m = self.scene.margin
        cands = []
        if prev_shape is not None:
            cands.append(("shared", prev_shape))
        cands.append(("linear", shape_linear(dof)))
        cands += [("quadratic", shape_quadratic(self.rng, dof)) for _ in range(self.opts.quadratic_tries)]
        cands += [("cubic", shape_cubic(self.rng, dof)) for _ in range(self.opts.cubic_tries)]
        for n, (kind, S) in enumerate(cands):
            self._tick(f"path shape {n + 1} of {len(cands)} to a γ_g point")
            P = path_from_shape(ts, tg, S, self.t)
            cl = self.scene.clearance_geoms(P)
            if np.any(cl < m):
                continue
            _, ok, _ = certified_polyline(self.scene, P, m, max_depth=8, clear=cl)
            if ok.all():
                return kind, S, P, cl
        return None

    def _paths_free(self, P: np.ndarray) -> tuple[bool, np.ndarray]:
        """Certify every path of P (K, T, dof) as a polyline; returns (ok, per-geom clearances (K, T, G))."""
        K, T, dof = P.shape
        m = self.scene.margin
        G = len(self.scene.geom_lipschitz)
        cl = np.empty((K, T, G))
        # coarse to fine: every 8th path first, so that a blocked shape is rejected cheaply
        coarse = np.zeros(K, dtype=bool)
        coarse[::8] = True
        coarse[-1] = True
        for sel in (coarse, ~coarse):
            if not sel.any():
                continue
            cl[sel] = self.scene.clearance_geoms(P[sel].reshape(-1, dof)).reshape(-1, T, G)
            if np.any(cl[sel] < m):
                return False, cl
        w = segment_weights(P[:, 1:], P[:, :-1], self.scene.geom_lipschitz)
        seg_ok = segment_certified(w.reshape(-1, G), cl[:, :-1].reshape(-1, G), cl[:, 1:].reshape(-1, G), m)
        for k in np.flatnonzero(~seg_ok.reshape(K, T - 1).all(axis=1)):
            if not certified_polyline(self.scene, P[k], m, max_depth=8, clear=cl[k])[1].all():
                return False, cl
        return True, cl

    def build(self, pair: CandidatePair) -> tuple[BuiltSurface | None, str | None]:
        """Surface for one (θ_s, γ_g) pair, or (None, reason).

        First one shape ŝ for every path (linear, then random quadratics, then cubics): the
        paths then vary smoothly along γ_g and the connections are short. Failing that,
        a shape per path, each starting from its neighbour's.
        """
        idx = select_targets(pair.window, pair.is_hit, self.opts.path_spacing_rad)
        targets = pair.window[idx]
        dof = self.robot.dof
        cands = [("linear", shape_linear(dof))]
        cands += [("quadratic", shape_quadratic(self.rng, dof)) for _ in range(self.opts.quadratic_tries)]
        cands += [("cubic", shape_cubic(self.rng, dof)) for _ in range(self.opts.cubic_tries)]
        for n, (kind, S) in enumerate(cands):
            self._tick(f"shared shape {n + 1} of {len(cands)}")
            P = np.array([path_from_shape(pair.theta_s, tg, S, self.t) for tg in targets])
            ok, cl = self._paths_free(P)
            if not ok:
                continue
            K, T, _ = P.shape
            ok_all, okt, _ = certify_triangles(self.scene, P.reshape(K * T, dof), cl.reshape(K * T, -1),
                                               grid_triangles(K, T), self.scene.margin)
            if ok_all:
                return BuiltSurface(P, [kind] * K, pair.u[idx]), None
        return self._build_per_path(pair, idx)

    def _build_per_path(self, pair: CandidatePair, idx: list[int]) -> tuple[BuiltSurface | None, str | None]:
        paths, kinds, shapes, clears, us = [], [], [], [], []
        prev = None
        for j in idx:
            r = self.path(pair.theta_s, pair.window[j], prev)
            if r is None:
                return None, f"no collision-free monotonic path from θ_s to γ_g(u={pair.u[j]:.2f})"
            kind, S, P, cl = r
            paths.append(P)
            kinds.append(kind)
            shapes.append(S)
            clears.append(cl)
            us.append(pair.u[j])
            prev = S
        paths_a = np.array(paths)
        K, T, dof = paths_a.shape
        V = paths_a.reshape(K * T, dof)
        C = np.concatenate(clears)
        tris = grid_triangles(K, T)
        ok_all, ok, _ = certify_triangles(self.scene, V, C, tris, self.scene.margin)
        if not ok_all:
            # repair: re-plan a path with its neighbour's shape where a strip failed
            bad_k = sorted(set(int(n % ((K - 1) * (T - 1)) // (T - 1)) for n in np.flatnonzero(~ok)))
            for k in bad_k:
                for src, dst in ((k, k + 1), (k + 1, k)):
                    P = path_from_shape(pair.theta_s, pair.window[idx[dst]], shapes[src], self.t)
                    cl = self.scene.clearance_geoms(P)
                    if (np.all(cl >= self.scene.margin)
                            and certified_polyline(self.scene, P, self.scene.margin, clear=cl)[1].all()):
                        paths_a[dst] = P
                        C[dst * T : (dst + 1) * T] = cl
                        shapes[dst] = shapes[src]
                        kinds[dst] = "shared"
                        break
            V = paths_a.reshape(K * T, dof)
            ok_all, ok, _ = certify_triangles(self.scene, V, C, tris, self.scene.margin)
            if not ok_all:
                n = int(np.flatnonzero(~ok)[0]) % ((K - 1) * (T - 1))
                k = n // (T - 1)
                return None, (f"straight-line connection between the paths to u={us[k]:.2f} and "
                              f"u={us[k + 1]:.2f} is blocked")
        return BuiltSurface(paths_a, kinds, np.array(us)), None


__all__ = ["SurfaceBuilder", "BuiltSurface", "path_from_shape", "select_targets", "shape_linear", "shape_quadratic",
           "shape_cubic"]
