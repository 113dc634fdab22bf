"""Escapes on the failure surface: the level set θ_i = c of a locked joint i (paper Section IV).

When joint i locks at c = q_now[i], the arm can still reach M_g along the level set
θ_i = c of the triangulated failure surface: every vertex of that polyline has θ_i = c
exactly, so the straight pieces do too, and every triangle is certified, so the escape
keeps the margin. The level set is followed from its crossing nearest to q_now to the γ_g
edge; its end is moved onto the goal pose by a Newton correction of the other joints. The
two pieces not on the surface (q_now to the surface, and the correction) are certified at
runtime with zero margin.

For a plan whose surface is known to be certified in ``plan.scene``
(``Plan.surface_certified``: made by the planner, or an intact plan.json), every point of the
surface keeps the plan's margin ``margin_m`` per geom (``surface.certify_triangles``). From this and the
clearances of the nominal path's samples (evaluated once per plan), lower bounds of the
clearances at the pieces' ends follow (clearance is 1-Lipschitz, ``collision.certify``); when
they already pass the check's test, its evaluated clearances (at least as large) pass too,
and the check is skipped. Otherwise the exact check runs (the ends evaluated,
``certified_polyline``), so the decision and the error are always those of the exact check.
"""

from __future__ import annotations

from array import array
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ..collision.certify import certified_polyline
from ..errors import PlanningError
from ..kinematics.ik import newton_project
from .options import EXACT_TOL

if TYPE_CHECKING:
    from ..collision.scene import Scene
    from ..kinematics.robot import Robot
    from .live_plan import Plan
    from .surface import LevelSetTracer

#: Nearest level-set start crossings tried before giving up on the surface.
START_CANDIDATES = 6
#: [m] taken off every clearance bound of the runtime check (``_check_ends``): 10x the
#: tolerance of MuJoCo's convex distances (ccd_tolerance 1e-6 m; capsule and sphere distances
#: are analytic), so that an evaluated clearance is never below the bound assumed for it.
SURFACE_SLACK_M = 1e-5
MSG_ESCAPE_CRITICAL = "joint: {joint} is critical for this plan (no escape exists); tolerant joints: {tolerant}"
MSG_ESCAPE_CORRECTION = "escape for joint {joint}: 6-DOF correction onto the goal failed (residual {res:.2g})"
MSG_ESCAPE_OUTSIDE = ("escape for joint {joint}: locked value {c:.6f} rad is outside the failure surface "
                      "(θ_s{joint} = {ts:.6f} rad)")
MSG_ESCAPE_BLOCKED = ("escape for joint {joint}: the piece joining the arm to the surface is not "
                      "collision free (clearance {c:.4f} m)")


def escape_path(plan: Plan, joint: int, q_now: np.ndarray) -> np.ndarray:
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
    level = walk.level_set(i, c)
    line = None
    first = walk.nearest_first(robot, level.ids, level.points, q_now)
    if first is not None:
        line = _best_walk(walk, robot, level, first, q_now)
        if line is None:  # the other nearest starts, in order (the first of them is ``first``)
            for e in walk.nearest(robot, level.ids, level.points, q_now, START_CANDIDATES)[1:]:
                line = _best_walk(walk, robot, level, e, q_now)
                if line is not None:
                    break
    walked = line is not None  # rows 1..N-2 on the surface; else the hit path, moved to θ_i = c
    if line is None:
        line = _hit_path_escape(plan, i, c, q_now)
        line = np.vstack([line, line[-1:]])  # a last row for the corrected end
    end, res, _ = newton_project(robot, line[-2], plan.goal_pose, tol=EXACT_TOL, max_iter=30, fixed=i)
    if res > 1e-9:
        raise PlanningError(MSG_ESCAPE_CORRECTION.format(joint=joint, res=res))
    end[i] = c
    line[-1] = end  # every row now has θ_i = c exactly
    # drop repeated points
    step = line[1:] - line[:-1]
    keep = np.empty(len(line), dtype=bool)
    keep[0] = True
    keep[1:] = np.abs(step, out=step).max(axis=1) > 1e-15
    keep[-1] = True
    line = line[keep]
    _check_ends(plan, line, joint, walked)
    return line


def _best_walk(walk: LevelSetWalk, robot: Robot, level: LevelSet, e: int, q_now: np.ndarray) -> np.ndarray | None:
    """(n + 2, dof): q_now, the walk from edge ``e`` that reaches γ_g (of two, the shorter by
    ``robot.path_length`` with q_now, the first on ties), and a row for the corrected end (a
    copy of q_now until set); None if no walk reaches."""
    lines = [np.concatenate([q_now[None], level.points.take(walk.rows(level, edges), axis=0), q_now[None]])
             for edges, reached in walk.walk_edges(level, e) if reached]
    if len(lines) > 1 and robot.path_length(lines[1][:-1]) < robot.path_length(lines[0][:-1]):
        return lines[1]
    return lines[0] if lines else None


def _hit_path_escape(plan: Plan, i: int, c: float, q_now: np.ndarray) -> np.ndarray:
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


def _check_ends(plan: Plan, line: np.ndarray, joint: int, walked: bool) -> None:
    """Certify the runtime pieces q_now -> surface (rows 0, 1) and the correction (rows -2, -1)
    of ``line`` (N, dof) with zero margin; PlanningError (MSG_ESCAPE_BLOCKED) if one is not.
    ``walked``: rows 1..N-2 lie on the surface (a level-set walk, not the hit path). Only for a
    plan with ``surface_certified`` may the bounds below skip the exact check.

    The exact check (:func:`_check_ends_exact`) tests each piece a-b per geom g by
    ``c_a >= 0, c_b >= 0, c_a + c_b - w_g(a, b) >= 0`` (``segment_certified``, zero margin)
    before refining it. It is skipped when lower bounds of those clearances pass that test:
    the evaluated clearances, at least as large, pass it too. Per geom, with
    s = margin_m - SURFACE_SLACK_M: s at a surface point (module docstring); at the corrected
    end, s - w_g(surface end, end); at q_now, the larger of s - w_g(q_now, first crossing) and
    max_k c_g(P_k) - w_g(P_k, q_now) - SURFACE_SLACK_M over the nominal path's samples P_k.
    """
    n = len(line)
    s = plan.margin_m - SURFACE_SLACK_M
    if walked and n >= 3 and s >= 0.0 and getattr(plan, "surface_certified", False):
        scene = plan.scene
        P = plan.nominal_path
        T = len(P)
        C = plan.walk.path_clearances(scene, plan.nominal_index)  # (T, G)
        # weighted lengths per geom, one product: P_k - q_now (T rows), the two pieces
        X = np.empty((T + 2, P.shape[1]))
        np.subtract(P, line[0], out=X[:T])
        np.subtract(line[1], line[0], out=X[T])
        np.subtract(line[-1], line[-2], out=X[T + 1])
        w = np.abs(X, out=X) @ scene.geom_lipschitz.T  # (T + 2, G)
        near = s - w[T]  # bound at q_now from the first crossing
        lo = np.maximum((C - w[:T]).max(axis=0) - SURFACE_SLACK_M, near)
        # q_now piece: lo >= 0 and lo + s - w[T] >= 0; end piece: s - w[T+1] >= 0 (then 2 (s - w[T+1]) >= 0)
        if lo.min() >= 0.0 and (lo + near).min() >= 0.0 and w[T + 1].max() <= s:
            return
    _check_ends_exact(plan, line, joint)


def _check_ends_exact(plan: Plan, line: np.ndarray, joint: int) -> None:
    """The runtime pieces certified from their evaluated end clearances (the four end points
    in one batch), each refined by ``certified_polyline``; PlanningError if one is blocked."""
    ends = np.vstack([line[:2], line[-2:]])
    clear = plan.scene.clearance_geoms(ends)
    for seg, cl in ((ends[:2], clear[:2]), (ends[2:], clear[2:])):
        _, ok, cmin = certified_polyline(plan.scene, seg, 0.0, max_depth=12, clear=cl)
        if len(ok) and not ok.all():
            raise PlanningError(MSG_ESCAPE_BLOCKED.format(joint=joint, c=cmin.min()))


class LevelSet(NamedTuple):
    """The crossings of a level set θ_i = c with the surface mesh's edges."""

    ids: np.ndarray
    """(n,) ids of the edges θ_i = c crosses, increasing (the tracer's edge order)."""
    points: np.ndarray
    """(n, dof) the crossing points [rad] (θ_i exactly c), row k on edge ids[k]."""
    crossed: set[int]
    """The ids, as a set."""


class LevelSetWalk:
    """Array form of a :class:`~fttestbed.planning.surface.LevelSetTracer`'s mesh for walking
    level sets: edge ids of each triangle, the triangles of each edge, the γ_g (top-row) edges,
    per edge its first vertex, vector and per-joint range, and the table of walk steps.

    Its :meth:`start_points` and :meth:`trace` give the tracer's crossings and walks (the same
    points, bit for bit: the same formula per crossing, evaluated for all crossings at once);
    only the triangle-to-triangle walk is a loop, over integers.
    """

    def __init__(self, tracer: LevelSetTracer):
        E = tracer.edges
        self.V = tracer.V
        self.T = tracer.T
        self.E0, self.E1 = E[:, 0], E[:, 1]
        nv = len(tracer.V)
        code = E[:, 0] * nv + E[:, 1]  # sorted, as tracer.edges is

        def edge_id(a: np.ndarray, b: np.ndarray) -> np.ndarray:
            return np.searchsorted(code, np.minimum(a, b) * nv + np.maximum(a, b))

        t = tracer.tris
        #: (n_tri, 3) edge ids of each triangle, in the tracer's order: (a, b), (b, c), (c, a)
        self.TE = np.stack([edge_id(t[:, 0], t[:, 1]), edge_id(t[:, 1], t[:, 2]), edge_id(t[:, 2], t[:, 0])], axis=1)
        self.tri_edges = [tuple(x) for x in self.TE.tolist()]
        adj = [[-1, -1] for _ in range(len(E))]
        for n, (e0, e1, e2) in enumerate(self.tri_edges):  # increasing n: the tracer's list order
            for e in (e0, e1, e2):
                row = adj[e]
                row[0 if row[0] < 0 else 1] = n
        #: (E, 2) the triangles of each edge, in the tracer's order (-1: none)
        self.ET = np.array(adj, dtype=int).reshape(len(E), 2)
        self.edge_tris = [tuple(r) for r in adj]
        T = tracer.T
        #: (E,) 1 where the edge is a γ_g (top-row) edge, else 0
        self.top = ((E[:, 0] % T == T - 1) & (E[:, 1] % T == T - 1)).astype(np.uint8).tobytes()
        self.max_steps = len(t) + 1
        #: the walk's step table, see :meth:`_steps`
        self.steps = self._steps()
        Va = self.V[self.E0]
        #: (E, 2 dof) per edge: its first vertex V[E0], then its vector V[E1] - V[E0] [rad]
        self.VD = np.concatenate([Va, self.V[self.E1] - Va], axis=1)
        #: (dof, E) per joint: the edge's θ_i range [lo, hi]; θ_i = c crosses the edge
        #: (θ_i >= c at one end only) iff lo < c <= hi
        Fa, Fb = self.V[self.E0].T, self.V[self.E1].T
        self.lo = np.ascontiguousarray(np.minimum(Fa, Fb))
        self.hi = np.ascontiguousarray(np.maximum(Fa, Fb))
        self._path_clear: dict[int, tuple[Scene, np.ndarray]] = {}

    def _steps(self) -> array:
        """The walk's step table, flat: per walk state n = 2 e + k (at edge e, entering its k-th
        triangle t; LevelSetTracer.trace), at offset 4 n: y1, o1, y2, o2, the other two edges of
        t in the tracer's order and the offset of the state after leaving t by each (entering
        that edge's other triangle; -1: there is none). The walk leaves t by the first of y1, y2
        the level set crosses. States without a triangle hold -1s. (A flat integer array: a
        walk touches few cache lines.)"""
        E = len(self.ET)
        tri = self.ET.ravel()
        live = np.flatnonzero(tri >= 0)
        t, e = tri[live], live // 2
        TE3 = self.TE[t]
        y = TE3[TE3 != e[:, None]].reshape(-1, 2)  # an edge is once in each of its triangles
        ty = self.ET[y]  # (m, 2, 2)
        came0 = ty[..., 0] == t[:, None]
        other = np.where(came0, ty[..., 1], ty[..., 0])
        nxt = np.where(other < 0, -1, 4 * (2 * y + came0))
        out = np.full((2 * E, 4), -1, dtype=np.int64)
        out[live] = np.stack([y[:, 0], nxt[:, 0], y[:, 1], nxt[:, 1]], axis=1)
        return array("q", out.tobytes())

    def crossings(self, ids: np.ndarray, i: int, c: float, crossed: bool = False) -> np.ndarray:
        """(n, dof) points where θ_i = c crosses edges ``ids`` (LevelSetTracer._crossing).
        ``crossed``: the level set crosses every edge of ``ids``, so none has fb == fa."""
        dof = self.V.shape[1]
        G = self.VD.take(ids, axis=0)
        fa, d = G[:, i], G[:, dof + i]  # θ_i at the first vertex, fb - fa
        same = np.zeros(len(d), dtype=bool) if crossed else d == 0.0  # fb == fa: the edge's first vertex
        flat = bool(same.any())
        s = (c - fa) / (np.where(same, 1.0, d) if flat else d)
        s = np.where(s > 0.0, np.minimum(s, 1.0), 0.0)  # min(1.0, max(0.0, s))
        if flat:
            s = np.where(same, 0.0, s)
        P = G[:, :dof] + s[:, None] * G[:, dof:]
        P[:, i] = c
        return P

    def start_points(self, i: int, c: float) -> tuple[np.ndarray, np.ndarray]:
        """(edge ids (n,), crossing points (n, dof)) of θ_i = c on every mesh edge, in the
        tracer's edge order."""
        ids = ((self.lo[i] < c) & (self.hi[i] >= c)).nonzero()[0]
        return ids, self.crossings(ids, i, c, crossed=True)

    def level_set(self, i: int, c: float) -> LevelSet:
        """The :class:`LevelSet` θ_i = c (``start_points``, and the ids as a set)."""
        ids, points = self.start_points(i, c)
        return LevelSet(ids, points, set(ids.tolist()))

    @staticmethod
    def rows(level: LevelSet, edges: list[int]) -> np.ndarray:
        """Rows of ``level.points`` of the crossed ``edges``."""
        return level.ids.searchsorted(edges)

    @staticmethod
    def _row_key(robot: Robot, points: np.ndarray, cand: np.ndarray, q_now: np.ndarray) -> list[float]:
        """``robot.joint_distance(points[n], q_now)`` of each candidate n: one dot product per
        row, as for a single point (the batched product may round differently)."""
        R = robot.lipschitz
        return [float(row @ R) for row in np.abs(points[cand] - q_now)]

    @staticmethod
    def nearest(robot: Robot, ids: np.ndarray, points: np.ndarray, q_now: np.ndarray, k: int) -> list[int]:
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
        key = LevelSetWalk._row_key(robot, points, cand, q_now)
        order = sorted(range(len(cand)), key=key.__getitem__)  # stable: ties in edge order
        sel = ids[cand].tolist()
        return [sel[n] for n in order[:k]]

    @staticmethod
    def nearest_first(robot: Robot, ids: np.ndarray, points: np.ndarray, q_now: np.ndarray) -> int | None:
        """``nearest(robot, ids, points, q_now, k)[0]`` for any k >= 1 (None if no crossing),
        screened as there: only points within the screen's tolerance of the smallest batched
        distance can hold the smallest row-by-row distance."""
        if len(ids) == 0:
            return None
        d = robot.joint_distance(points, q_now)
        cand = (d <= float(d.min()) * (1.0 + 1e-9) + 1e-12).nonzero()[0]
        if len(cand) == 1:
            return int(ids[cand[0]])
        key = LevelSetWalk._row_key(robot, points, cand, q_now)
        return int(ids[cand[key.index(min(key))]])

    def walk_edges(self, level: LevelSet, e0: int) -> list[tuple[list[int], bool]]:
        """Follow ``level`` from its crossed edge ``e0`` into each adjacent triangle: per
        direction, (the crossed edges in walk order, reached the γ_g edge)."""
        steps, top, crossed = self.steps, self.top, level.crossed
        out = []
        for k, tri0 in enumerate(self.edge_tris[e0]):
            if tri0 < 0:
                continue
            seq = [e0]
            at = 4 * (2 * e0 + k)  # the state's offset in the step table
            reached = False
            for _ in range(self.max_steps):
                y = steps[at]
                if y in crossed:
                    at = steps[at + 1]
                else:
                    y = steps[at + 2]
                    if y not in crossed:
                        break
                    at = steps[at + 3]
                seq.append(y)
                if top[y]:
                    reached = True
                    break
                if at < 0:
                    break  # a side boundary or the θ_s row
            out.append((seq, reached))
        return out

    def trace(self, i: int, c: float, e0: int, level: LevelSet | None = None) -> list[tuple[np.ndarray, bool]]:
        """Follow θ_i = c from edge ``e0`` into each adjacent triangle (LevelSetTracer.trace):
        per direction, (crossing points (n, dof), reached the γ_g edge). ``level``: the
        :meth:`level_set` (i, c), computed here if not given."""
        if level is None:
            level = self.level_set(i, c)
        return [(level.points.take(self.rows(level, edges), axis=0), reached)
                for edges, reached in self.walk_edges(level, e0)]

    def path_clearances(self, scene: Scene, k: int) -> np.ndarray:
        """(T, G) per-geom clearances [m] (``scene.clearance_geoms``) of surface path k's
        samples, evaluated on first use and kept (a walk belongs to one plan, one scene)."""
        hit = self._path_clear.get(k)
        if hit is None or hit[0] is not scene:
            T = self.T
            hit = (scene, scene.clearance_geoms(self.V[k * T : (k + 1) * T]))
            self._path_clear[k] = hit
        return hit[1]


__all__ = ["escape_path", "LevelSetWalk", "START_CANDIDATES", "LevelSet", "SURFACE_SLACK_M"]
