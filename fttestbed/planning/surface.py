"""The failure surface as a triangulated web of monotonic paths, and its level sets.

Paths P_k (k = 0..K-1, ordered by u along γ_g) are polylines of T samples from θ_s
(row 0) to γ_g(u_k) (row T-1). Neighbouring paths are joined by straight-line
connections: each quad (k, j) of the grid is split into two triangles, so the surface is
piecewise linear. A locked joint i at value c confines the arm to the level set θ_i = c of
this surface; on a triangle θ_i is linear, so the level set is a straight segment along
which θ_i is exactly c, and the escape path is the polyline of those segments.

Every triangle is certified collision free with the hull bound (``certify.hull_certified``),
subdivided into four until it passes, so every escape path on the surface keeps the margin.
"""

from __future__ import annotations

import numpy as np

from ..collision.certify import hull_certified, tick
from ..collision.scene import Scene


def grid_triangles(K: int, T: int) -> np.ndarray:
    """(2 (K-1)(T-1), 3) vertex ids (k T + j) of the triangulated path grid."""
    k, j = np.meshgrid(np.arange(K - 1), np.arange(T - 1), indexing="ij")
    a = (k * T + j).ravel()
    b = ((k + 1) * T + j).ravel()
    c = ((k + 1) * T + j + 1).ravel()
    d = (k * T + j + 1).ravel()
    return np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


def certify_triangles(
    scene: Scene,
    V: np.ndarray,
    clear: np.ndarray,
    tris: np.ndarray,
    margin: float,
    max_depth: int = 5,
    stop_on_fail: bool = True,
) -> tuple[bool, np.ndarray, int]:
    """Certify triangles (n, 3) of vertices V (N, dof) with clearances ``clear`` (N,).

    Returns (all certified, (n,) bool per triangle, clearance evaluations spent).
    Uncertified triangles are split into four (edge midpoints), level by level and batched,
    down to ``max_depth``; a triangle fails as soon as a point of it is closer than margin.
    ``clear`` (N, G) per-geom clearances (``scene.clearance_geoms``) use the per-geom bound
    (``scene.geom_lipschitz``); (N,) clearances the whole-robot one (Robot.lipschitz).
    """
    per_geom = np.ndim(clear) == 2
    W = scene.geom_lipschitz if per_geom else scene.robot.lipschitz
    evaluate = scene.clearance_geoms if per_geom else scene.clearance_many
    P = V[tris]
    C = clear[tris]  # (n, 3) or (n, 3, G)
    good = hull_certified(P, C, W, margin)
    corner_ok = np.all(C.min(axis=-1) >= margin, axis=1) if per_geom else np.all(C >= margin, axis=1)
    failed = ~good & ~corner_ok
    root = np.flatnonzero(~good & ~failed)
    P, C = P[root], C[root]
    spent = 0
    for depth in range(max_depth):
        if len(root) == 0 or (stop_on_fail and failed.any()):
            break
        tick()
        M = np.stack([(P[:, 0] + P[:, 1]) / 2, (P[:, 1] + P[:, 2]) / 2, (P[:, 2] + P[:, 0]) / 2], axis=1)
        cm = evaluate(M.reshape(-1, M.shape[-1])).reshape((-1, 3) + C.shape[2:])
        spent += len(M) * 3
        low = cm.min(axis=-1) if per_geom else cm
        hit = np.any(low < margin, axis=1)
        failed[root[hit]] = True
        a, b, c = P[:, 0], P[:, 1], P[:, 2]
        ab, bc, ca = M[:, 0], M[:, 1], M[:, 2]
        kids = np.stack(
            [np.stack(x, axis=1) for x in ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))], axis=1
        )  # (n, 4, 3, dof)
        ca_, cb_, cc_ = C[:, 0], C[:, 1], C[:, 2]
        mab, mbc, mca = cm[:, 0], cm[:, 1], cm[:, 2]
        kc = np.stack(
            [np.stack(x, axis=1) for x in ((ca_, mab, mca), (mab, cb_, mbc), (mca, mbc, cc_), (mab, mbc, mca))], axis=1
        )  # (n, 4, 3) or (n, 4, 3, G)
        kroot = np.repeat(root, 4)
        kids = kids.reshape(-1, 3, kids.shape[-1])
        kc = kc.reshape((-1, 3) + C.shape[2:])
        ok = hull_certified(kids, kc, W, margin)
        alive = ~ok & ~failed[kroot]
        if depth == max_depth - 1:
            failed[kroot[alive]] = True
            break
        root, P, C = kroot[alive], kids[alive], kc[alive]
    status = ~failed
    return bool(status.all()), status, spent


class LevelSetTracer:
    """Level sets θ_i = c on the triangulated surface grid (K, T, dof)."""

    def __init__(self, paths: np.ndarray):
        self.paths = np.asarray(paths, dtype=float)
        K, T, dof = self.paths.shape
        self.K, self.T = K, T
        self.V = self.paths.reshape(K * T, dof)
        self.tris = grid_triangles(K, T)
        self.edge_tris: dict[tuple[int, int], list[int]] = {}
        for n, (a, b, c) in enumerate(self.tris):
            for e in ((a, b), (b, c), (c, a)):
                self.edge_tris.setdefault((min(e), max(e)), []).append(n)
        #: (E, 2) every mesh edge (paths, rungs, diagonals), sorted
        self.edges = np.array(sorted(self.edge_tris), dtype=int)

    def _crossing(self, a: int, b: int, F: np.ndarray, c: float, i: int) -> np.ndarray:
        fa, fb = F[a], F[b]
        s = 0.0 if fb == fa else min(1.0, max(0.0, (c - fa) / (fb - fa)))
        p = self.V[a] + s * (self.V[b] - self.V[a])
        p[i] = c
        return p

    def start_points(self, i: int, c: float) -> list[tuple[tuple[int, int], np.ndarray]]:
        """Crossings of θ_i = c on every mesh edge (paths, rungs, diagonals): [((a, b), point)]."""
        E = self.edges
        F = self.V[:, i]
        pos = F >= c
        sel = np.flatnonzero(pos[E[:, 0]] != pos[E[:, 1]])
        return [((int(E[n, 0]), int(E[n, 1])), self._crossing(int(E[n, 0]), int(E[n, 1]), F, c, i)) for n in sel]

    def trace(self, i: int, c: float, edge: tuple[int, int]) -> list[tuple[list[np.ndarray], tuple[int, int] | None]]:
        """Follow θ_i = c from a crossed edge into each adjacent triangle.

        Returns, per direction, (points, final edge) where the final edge is a top-row edge
        (the γ_g chord) when the level set reached γ_g, else None.
        """
        F = self.V[:, i]
        pos = F >= c
        T = self.T
        results = []
        key0 = (min(edge), max(edge))
        for tri0 in self.edge_tris.get(key0, []):
            pts = [self._crossing(edge[0], edge[1], F, c, i)]
            tri, key = tri0, key0
            final = None
            for _ in range(len(self.tris) + 1):
                a, b, cc = (int(x) for x in self.tris[tri])
                nxt = None
                for e in ((a, b), (b, cc), (cc, a)):
                    k2 = (min(e), max(e))
                    if k2 != key and pos[e[0]] != pos[e[1]]:
                        nxt = k2
                        break
                if nxt is None:
                    break
                pts.append(self._crossing(nxt[0], nxt[1], F, c, i))
                if nxt[0] % T == T - 1 and nxt[1] % T == T - 1:
                    final = nxt
                    break
                others = [t for t in self.edge_tris[nxt] if t != tri]
                if not others:
                    break  # a side boundary or the θ_s row
                tri, key = others[0], nxt
            results.append((pts, final))
        return results


__all__ = ["grid_triangles", "certify_triangles", "LevelSetTracer"]
