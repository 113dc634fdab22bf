"""Escapes on the failure surface: the level set θ_i = c of a locked joint i (paper Section IV).

When joint i locks at c = q_now[i], the arm can still reach M_g along the level set
θ_i = c of the triangulated failure surface: every vertex of that polyline has θ_i = c
exactly, so the straight pieces do too, and every triangle is certified, so the escape
keeps the margin. The level set is followed from its crossing nearest to q_now to the γ_g
edge; its end is moved onto the goal pose by a Newton correction of the other joints. The
two pieces not on the surface (q_now to the surface, and the correction) are certified at
runtime with zero margin.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..collision.certify import certified_polyline
from ..errors import PlanningError
from ..kinematics.ik import newton_project
from .options import EXACT_TOL

if TYPE_CHECKING:
    from .plan import Plan
    from .surface import LevelSetTracer

#: Nearest level-set start crossings tried before giving up on the surface.
START_CANDIDATES = 6
MSG_ESCAPE_CRITICAL = "joint: {joint} is critical for this plan (no escape exists); tolerant joints: {tolerant}"
MSG_ESCAPE_CORRECTION = "escape for joint {joint}: 6-DOF correction onto the goal failed (residual {res:.2g})"
MSG_ESCAPE_OUTSIDE = ("escape for joint {joint}: locked value {c:.6f} rad is outside the failure surface "
                      "(θ_s{joint} = {ts:.6f} rad)")
MSG_ESCAPE_BLOCKED = ("escape for joint {joint}: the piece joining the arm to the surface is not "
                      "collision free (clearance {c:.4f} m)")


def escape_path(plan: "Plan", joint: int, q_now: np.ndarray) -> np.ndarray:
    """(N, dof) on-surface path keeping ``joint`` (1-based) at q_now's value, ending on M_g.

    Row 0 is ``q_now``; the last row reaches the goal pose (task residual <= 1e-9).
    PlanningError if the joint is critical or no certified escape exists.
    """
    robot = plan.robot
    i = robot.check_joint(joint)
    q_now = robot.check_q(q_now, "q_now")
    if joint not in plan.tolerant_joints:
        raise PlanningError(MSG_ESCAPE_CRITICAL.format(joint=joint, tolerant=", ".join(map(str, plan.tolerant_joints))))
    c = float(q_now[i])
    walk = plan.walk
    best = None
    edges, points = walk.start_points(i, c)
    crossed = set(edges.tolist())  # the edges θ_i = c crosses (what trace would recompute)
    for e in walk.nearest(robot, edges, points, q_now, START_CANDIDATES):
        for pts, reached in walk.trace(i, c, e, crossed):
            if not reached:
                continue
            line = np.vstack([q_now[None], pts])
            length = robot.path_length(line)
            if best is None or length < best[0]:
                best = (length, line)
        if best is not None:
            break
    if best is None:
        best = (0.0, _hit_path_escape(plan, i, c, q_now))
    line = best[1]
    end, res, _ = newton_project(robot, line[-1], plan.goal_pose, tol=EXACT_TOL, max_iter=30, fixed=i)
    if res > 1e-9:
        raise PlanningError(MSG_ESCAPE_CORRECTION.format(joint=joint, res=res))
    end[i] = c
    line = np.vstack([line, end[None]])
    line[:, i] = c
    # drop repeated points
    keep = np.concatenate([[True], np.abs(np.diff(line, axis=0)).max(axis=1) > 1e-15])
    keep[-1] = True
    line = line[keep]
    _check_ends(plan, line, joint)
    return line


def _hit_path_escape(plan: "Plan", i: int, c: float, q_now: np.ndarray) -> np.ndarray:
    """Escape when c lies (numerically) outside the surface's θ_i range: the hit path."""
    F = plan.surface_paths[:, :, i]
    flat = np.flatnonzero(np.abs(F - F[:, :1]).max(axis=1) < 1e-9)
    if len(flat) == 0 or abs(c - plan.theta_s[i]) > 1e-3:
        raise PlanningError(MSG_ESCAPE_OUTSIDE.format(joint=i + 1, c=c, ts=plan.theta_s[i]))
    P = plan.surface_paths[flat[0]].copy()
    d = plan.robot.joint_distance(P, q_now)
    P = P[int(np.argmin(d)) :]
    P[:, i] = c
    return np.vstack([q_now[None], P])


def _check_ends(plan: "Plan", line: np.ndarray, joint: int) -> None:
    """Certify the runtime pieces (q_now -> surface, correction) with zero margin (their four
    end points evaluated in one batch)."""
    ends = np.vstack([line[:2], line[-2:]])
    clear = plan.scene.clearance_geoms(ends)
    for seg, cl in ((ends[:2], clear[:2]), (ends[2:], clear[2:])):
        _, ok, cmin = certified_polyline(plan.scene, seg, 0.0, max_depth=12, clear=cl)
        if len(ok) and not ok.all():
            raise PlanningError(MSG_ESCAPE_BLOCKED.format(joint=joint, c=cmin.min()))


class LevelSetWalk:
    """Array form of a :class:`~fttestbed.planning.surface.LevelSetTracer`'s mesh for walking
    level sets: edge ids of each triangle, the triangles of each edge, the γ_g (top-row) edges.

    Its :meth:`start_points` and :meth:`trace` give the tracer's crossings and walks (the same
    points, bit for bit: the same formula per crossing, evaluated for all crossings at once);
    only the triangle-to-triangle walk is a loop, over integers.
    """

    def __init__(self, tracer: "LevelSetTracer"):
        E = tracer.edges
        self.V = tracer.V
        self.E0, self.E1 = E[:, 0], E[:, 1]
        nv = len(tracer.V)
        code = E[:, 0] * nv + E[:, 1]  # sorted, as tracer.edges is

        def edge_id(a: np.ndarray, b: np.ndarray) -> np.ndarray:
            return np.searchsorted(code, np.minimum(a, b) * nv + np.maximum(a, b))

        t = tracer.tris
        # the tracer's edge order within a triangle: (a, b), (b, c), (c, a)
        self.tri_edges = np.stack([edge_id(t[:, 0], t[:, 1]), edge_id(t[:, 1], t[:, 2]),
                                   edge_id(t[:, 2], t[:, 0])], axis=1).tolist()
        adj = [[-1, -1] for _ in range(len(E))]
        for n, (e0, e1, e2) in enumerate(self.tri_edges):  # increasing n: the tracer's list order
            for e in (e0, e1, e2):
                row = adj[e]
                row[0 if row[0] < 0 else 1] = n
        self.edge_tris = adj
        T = tracer.T
        self.top = ((E[:, 0] % T == T - 1) & (E[:, 1] % T == T - 1)).tolist()
        self.max_steps = len(t) + 1

    def crossings(self, ids: np.ndarray, i: int, c: float) -> np.ndarray:
        """(n, dof) points where θ_i = c crosses edges ``ids`` (LevelSetTracer._crossing)."""
        a, b = self.E0[ids], self.E1[ids]
        F = self.V[:, i]
        fa, fb = F[a], F[b]
        same = fb == fa
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (c - fa) / np.where(same, 1.0, fb - fa)
        s = np.where(s > 0.0, s, 0.0)  # max(0.0, s)
        s = np.where(s < 1.0, s, 1.0)  # min(1.0, s)
        s = np.where(same, 0.0, s)
        Va = self.V[a]
        P = Va + s[:, None] * (self.V[b] - Va)
        P[:, i] = c
        return P

    def start_points(self, i: int, c: float) -> tuple[np.ndarray, np.ndarray]:
        """(edge ids (n,), crossing points (n, dof)) of θ_i = c on every mesh edge, in the
        tracer's edge order."""
        pos = self.V[:, i] >= c
        ids = np.flatnonzero(pos[self.E0] != pos[self.E1])
        return ids, self.crossings(ids, i, c)

    @staticmethod
    def nearest(robot, ids: np.ndarray, points: np.ndarray, q_now: np.ndarray, k: int) -> list[int]:
        """The ``k`` edge ids whose crossing is nearest to ``q_now`` by ``robot.joint_distance``,
        nearest first (ties in edge order): the tracer's sort of its start points. The distances
        of all points screen the candidates; the order is that of the row-by-row distances."""
        if len(ids) == 0:
            return []
        d = robot.joint_distance(points, q_now)
        if len(ids) > k:
            cut = float(np.partition(d, k - 1)[k - 1])
            cand = np.flatnonzero(d <= cut * (1.0 + 1e-9) + 1e-12)
        else:
            cand = np.arange(len(ids))
        keyed = sorted(cand.tolist(), key=lambda n: float(robot.joint_distance(points[n], q_now)))
        return [int(ids[n]) for n in keyed[:k]]

    def trace(self, i: int, c: float, e0: int, crossed: "set[int] | None" = None) -> list[tuple[np.ndarray, bool]]:
        """Follow θ_i = c from edge ``e0`` into each adjacent triangle (LevelSetTracer.trace):
        per direction, (crossing points (n, dof), reached the γ_g edge). ``crossed``: the ids of
        the edges θ_i = c crosses (``start_points(i, c)[0]``), computed here if not given."""
        if crossed is None:
            crossed = set(self.start_points(i, c)[0].tolist())
        tri_edges, edge_tris, top = self.tri_edges, self.edge_tris, self.top
        out = []
        for tri0 in edge_tris[e0]:
            if tri0 < 0:
                continue
            seq = [e0]
            tri, key = tri0, e0
            reached = False
            for _ in range(self.max_steps):
                nxt = -1
                for e in tri_edges[tri]:
                    if e != key and e in crossed:
                        nxt = e
                        break
                if nxt < 0:
                    break
                seq.append(nxt)
                if top[nxt]:
                    reached = True
                    break
                t0, t1 = edge_tris[nxt]
                other = t1 if t0 == tri else t0
                if other < 0:
                    break  # a side boundary or the θ_s row
                tri, key = other, nxt
            out.append((self.crossings(np.array(seq), i, c), reached))
        return out


__all__ = ["escape_path", "LevelSetWalk", "START_CANDIDATES"]
