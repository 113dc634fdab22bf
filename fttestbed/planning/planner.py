"""Failure-tolerant planner (paper Sections III-IV, algorithm steps 1-4).

1. M_s, M_g: self-motion manifolds of the start and goal poses (or a pinned θ_s).
2. Candidates: obstacle-free θ_s on M_s and obstacle-free arcs of M_g. Joint space wraps,
   so each arc is shifted per joint by the 2 pi multiple that puts θ_si inside its range.
3. Necessary condition (eq. 6): every non-critical H_i(θ_s) crosses the arc. γ_g is the
   shortest stretch of the arc holding one hit of every such joint; it runs from the first
   (H^0, u = 0) to the last (H^1, u = 1) bounding hyperplane, u by joint-space arc length.
4. Sufficient condition: monotonic paths (linear, then quadratic eq. 7, then cubic eqs. 8-9)
   from θ_s to points of γ_g (every exact hyperplane hit among them), each certified
   collision free, joined by straight-line connections into a triangulated surface whose
   every triangle is certified (see surface.py). The next pair is tried when one fails.

Certification bound: clearance is 1-Lipschitz in the weighted joint distance
``w = sum_i R_i |Δθ_i|`` (Robot.lipschitz), so a segment a-b with clearances c_a, c_b keeps the
margin m if c_a + c_b - w(a, b) >= 2 m, and a triangle if one corner's clearance exceeds m
by its w-distance to the other corners. Nothing between checked samples can touch.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError, PlanningError, UnreachableError
from ..collision.certify import certified_polyline
from ..kinematics.ik import newton_project
from .manifolds import self_motion_manifolds, trace_manifold
from .measures import CRITICAL_EXCURSION, tolerance_measures
from .monotonic import evaluate
from ..kinematics.pose import Pose
from ..kinematics.robot import TWO_PI, Robot, load_robot
from ..collision.scene import Scene, Sphere
from .surface import LevelSetTracer, certify_triangles, grid_triangles

#: Tolerance for θ_si = γ_gi on a critical joint (the coincident-projection exception) [rad].
COINCIDENT_TOL = 1e-9
#: Newton tolerance of exact hit / escape end points (task error max-norm).
EXACT_TOL = 1e-12

MSG_START_COLLIDES = "start: θ_s touches an obstacle (clearance {c:.4f} m < margin {m} m)"
MSG_NO_FREE_GOAL = "goal: no obstacle-free arc on any goal self-motion manifold (obstacles block all of M_g)"
MSG_NO_FREE_START = "start: no obstacle-free configuration on any start self-motion manifold"
MSG_NECESSARY = "necessary condition (eq. 6) fails: H_{joint}(θ_s) crosses no obstacle-free arc of M_g for any θ_s candidate"
MSG_SUFFICIENT = "sufficient condition fails: no collision-free failure surface after {pairs} (θ_s, γ_g) pairs ({detail})"


# ----------------------------------------------------------------------------- shapes
def _shape_linear(dof: int) -> np.ndarray:
    S = np.zeros((dof, 4))
    S[:, 1] = 1.0
    return S


def _shape_quadratic(rng: np.random.Generator, dof: int) -> np.ndarray:
    g = rng.uniform(-1.0, 1.0, dof)  # eq. 7 with α = g Δ, |g| <= 1
    S = np.zeros((dof, 4))
    S[:, 1] = 1.0 + g
    S[:, 2] = -g
    return S


def _shape_cubic(rng: np.random.Generator, dof: int) -> np.ndarray:
    from .monotonic import random_cubic

    return random_cubic(np.zeros(dof), np.ones(dof), rng)


def _path_from_shape(ts: np.ndarray, tg: np.ndarray, S: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(T, dof) samples of θ_s + Δ ⊙ ŝ(t): monotonic for every Δ since ŝ is."""
    C = S * (tg - ts)[:, None]
    C[:, 0] += ts
    P = evaluate(C, t)
    P[0] = ts
    P[-1] = tg
    return P


# ----------------------------------------------------------------------------- plan
@dataclass
class Plan:
    """A failure-tolerant plan: θ_s, γ_g, the certified failure surface, and escapes."""

    robot: Robot
    scene: Scene
    scenario_name: str
    start_pose: Pose
    goal_pose: Pose
    theta_s: np.ndarray
    """(dof,) start configuration [rad]."""
    gamma_g: np.ndarray
    """(M, dof) obstacle-free goal arc [rad], in the surface's (unwrapped) coordinates."""
    gamma_u: np.ndarray
    """(M,) parameter of each γ_g sample in [0, 1]."""
    hyperplane_hits: list
    """(dof,) u in [0, 1] where H_i(θ_s) crosses γ_g, None for "n.a." (critical joints)."""
    hits_all: list
    """(dof,) every u where H_i(θ_s) crosses γ_g."""
    critical_joints: tuple[int, ...]
    tolerant_joints: tuple[int, ...]
    coincident_joints: tuple[int, ...]
    surface_u: np.ndarray
    """(K,) u of each surface path's end point."""
    surface_paths: np.ndarray
    """(K, T, dof) monotonic paths [rad] from θ_s (row 0) to γ_g(u_k) (row T-1)."""
    path_kinds: list
    """(K,) "linear", "quadratic", "cubic" or "shared" (a neighbour's shape)."""
    nominal_index: int
    margin_m: float
    resolution_rad: float
    collision_checks: int
    timing_s: dict
    measures: dict
    manifold_start: list = field(default_factory=list)
    manifold_goal: list = field(default_factory=list)
    pairs_tried: int = 1

    @property
    def dof(self) -> int:
        return self.robot.dof

    @property
    def nominal_path(self) -> np.ndarray:
        """(T, dof) the no-failure motion: the shortest surface path [rad]."""
        return self.surface_paths[self.nominal_index]

    def _tracer(self) -> LevelSetTracer:
        if not hasattr(self, "_tracer_cache"):
            self._tracer_cache = LevelSetTracer(self.surface_paths)
        return self._tracer_cache

    # ------------------------------------------------------------------ escapes
    def escape_path(self, joint: int, q_now: np.ndarray) -> np.ndarray:
        """(N, dof) on-surface path keeping ``joint`` (1-based) at q_now's value, ending on M_g.

        Construction: the level set θ_i = c (c = q_now[i]) of the triangulated surface is
        followed from its crossing nearest to q_now to the γ_g edge; every vertex has θ_i = c
        exactly, so the straight pieces do too. The end point is then moved onto the goal
        pose by a 6-DOF Newton correction of the other joints. The first piece (q_now to the
        surface) and the correction are certified at runtime with zero margin.
        """
        i = self.robot.check_joint(joint)
        q_now = self.robot.check_q(q_now, "q_now")
        if joint not in self.tolerant_joints:
            raise PlanningError(
                f"joint: {joint} is critical for this plan (no escape exists); tolerant joints: "
                f"{', '.join(map(str, self.tolerant_joints))}"
            )
        c = float(q_now[i])
        tracer = self._tracer()
        W = self.robot.lipschitz
        best = None
        starts = tracer.start_points(i, c)
        starts.sort(key=lambda e: float(np.abs(e[1] - q_now) @ W))
        for edge, p0 in starts[:6]:
            for pts, final in tracer.trace(i, c, edge):
                if final is None:
                    continue
                line = np.vstack([q_now[None], np.array(pts)])
                length = float(np.sum(np.abs(np.diff(line, axis=0)) @ W))
                if best is None or length < best[0]:
                    best = (length, line)
            if best is not None:
                break
        if best is None:
            best = (0.0, self._hit_path_escape(i, c, q_now))
        line = best[1]
        end, res, _ = newton_project(self.robot, line[-1], self.goal_pose, tol=EXACT_TOL, max_iter=30, fixed=i)
        if res > 1e-9:
            raise PlanningError(f"escape for joint {joint}: 6-DOF correction onto the goal failed (residual {res:.2g})")
        end[i] = c
        line = np.vstack([line, end[None]])
        line[:, i] = c
        # drop repeated points
        keep = np.concatenate([[True], np.abs(np.diff(line, axis=0)).max(axis=1) > 1e-15])
        keep[-1] = True
        line = line[keep]
        self._check_escape_ends(line, joint)
        return line

    def _hit_path_escape(self, i: int, c: float, q_now: np.ndarray) -> np.ndarray:
        """Escape when c lies (numerically) outside the surface's θ_i range: the hit path."""
        F = self.surface_paths[:, :, i]
        flat = np.flatnonzero(np.abs(F - F[:, :1]).max(axis=1) < 1e-9)
        if len(flat) == 0 or abs(c - self.theta_s[i]) > 1e-3:
            raise PlanningError(
                f"escape for joint {i + 1}: locked value {c:.6f} rad is outside the failure surface "
                f"(θ_s{i + 1} = {self.theta_s[i]:.6f} rad)"
            )
        P = self.surface_paths[flat[0]].copy()
        d = np.abs(P - q_now) @ self.robot.lipschitz
        P = P[int(np.argmin(d)) :]
        P[:, i] = c
        return np.vstack([q_now[None], P])

    def _check_escape_ends(self, line: np.ndarray, joint: int) -> None:
        """Certify the runtime pieces (q_now -> surface, correction) with zero margin."""
        for seg in (line[:2], line[-2:]):
            _, ok, cl = certified_polyline(self.scene, seg, 0.0, max_depth=12)
            if len(ok) and not ok.all():
                raise PlanningError(
                    f"escape for joint {joint}: the piece joining the arm to the surface is not "
                    f"collision free (clearance {cl.min():.4f} m)"
                )

    # ------------------------------------------------------------------ I/O
    def to_dict(self) -> dict:
        return {
            "format": "fttestbed.plan/1",
            "scenario": self.scenario_name,
            "robot": self.robot.name,
            "robot_path": self.robot.path,
            "joint_limits": self.robot.joint_limits,
            "dof": self.dof,
            "start_pose": {"position": self.start_pose.position.tolist(), "rotation": self.start_pose.rotation.tolist()},
            "goal_pose": {"position": self.goal_pose.position.tolist(), "rotation": self.goal_pose.rotation.tolist()},
            "obstacles": [o.to_dict() for o in self.scene.obstacles],
            "self_collision": self.scene.self_collision,
            "floor": self.scene.floor,
            "theta_s": self.theta_s.tolist(),
            "theta_s_deg": np.degrees(self.theta_s).tolist(),
            "gamma_g": self.gamma_g.tolist(),
            "gamma_u": self.gamma_u.tolist(),
            "hyperplane_hits": self.hyperplane_hits,
            "hyperplane_hits_all": self.hits_all,
            "critical_joints": list(self.critical_joints),
            "tolerant_joints": list(self.tolerant_joints),
            "coincident_joints": list(self.coincident_joints),
            "surface_u": self.surface_u.tolist(),
            "surface_paths": self.surface_paths.tolist(),
            "path_kinds": list(self.path_kinds),
            "nominal_index": self.nominal_index,
            "nominal_path": self.nominal_path.tolist(),
            "margin_m": self.margin_m,
            "resolution_rad": self.resolution_rad,
            "collision_checks": self.collision_checks,
            "timing_s": self.timing_s,
            "measures": self.measures,
            "manifold_start": [m.tolist() for m in self.manifold_start],
            "manifold_goal": [m.tolist() for m in self.manifold_goal],
            "pairs_tried": self.pairs_tried,
        }

    def save(self, path: str | Path) -> None:
        """Write plan.json atomically."""
        from ..io import atomic_write

        atomic_write(path, json.dumps(self.to_dict()))

    @classmethod
    def from_dict(cls, d: dict, where: str = "plan") -> "Plan":
        try:
            robot_ref = d["robot"]
            robot = load_robot(robot_ref if robot_ref in ("pa10", "planar3r") else d.get("robot_path", robot_ref),
                               joint_limits=bool(d.get("joint_limits", False)))
            obstacles = [Sphere(tuple(o["center"]), o["radius"]) for o in d["obstacles"]]
            scene = Scene(robot, obstacles, margin=float(d["margin_m"]), self_collision=bool(d.get("self_collision")),
                          floor=bool(d.get("floor")))
            pose = lambda p: Pose(np.array(p["position"]), np.array(p["rotation"]))  # noqa: E731
            paths = np.array(d["surface_paths"], dtype=float)
            if paths.ndim != 3 or paths.shape[2] != robot.dof:
                raise InputError(f"{where}: surface_paths: expected shape (K, T, {robot.dof}), got {paths.shape}")
            return cls(
                robot=robot,
                scene=scene,
                scenario_name=str(d.get("scenario", "")),
                start_pose=pose(d["start_pose"]),
                goal_pose=pose(d["goal_pose"]),
                theta_s=np.array(d["theta_s"], dtype=float),
                gamma_g=np.array(d["gamma_g"], dtype=float),
                gamma_u=np.array(d["gamma_u"], dtype=float),
                hyperplane_hits=list(d["hyperplane_hits"]),
                hits_all=list(d.get("hyperplane_hits_all", [])),
                critical_joints=tuple(d["critical_joints"]),
                tolerant_joints=tuple(d["tolerant_joints"]),
                coincident_joints=tuple(d.get("coincident_joints", ())),
                surface_u=np.array(d["surface_u"], dtype=float),
                surface_paths=paths,
                path_kinds=list(d.get("path_kinds", [])),
                nominal_index=int(d["nominal_index"]),
                margin_m=float(d["margin_m"]),
                resolution_rad=float(d["resolution_rad"]),
                collision_checks=int(d["collision_checks"]),
                timing_s=dict(d["timing_s"]),
                measures=dict(d["measures"]),
                manifold_start=[np.array(m) for m in d.get("manifold_start", [])],
                manifold_goal=[np.array(m) for m in d.get("manifold_goal", [])],
                pairs_tried=int(d.get("pairs_tried", 1)),
            )
        except KeyError as exc:
            raise InputError(f"{where}: missing field {exc.args[0]!r}") from None

    @classmethod
    def load(cls, path: str | Path) -> "Plan":
        p = Path(path)
        try:
            d = json.loads(p.read_text())
        except FileNotFoundError:
            raise InputError(f"plan: no such file {str(p)!r}") from None
        except json.JSONDecodeError as exc:
            raise InputError(f"{p}: not a plan JSON file ({exc.msg} at line {exc.lineno})") from None
        if not isinstance(d, dict) or d.get("format") != "fttestbed.plan/1":
            raise InputError(f"{p}: not a fttestbed plan (format field missing or wrong)")
        return cls.from_dict(d, str(p))

    def table(self) -> str:
        """Table-I-style text: θ_s [deg] and where each H_i(θ_s) crosses γ_g (n.a. if critical)."""
        n = self.dof
        head = " ".join(f"{'θs' + str(i + 1):>7}" for i in range(n)) + " |" + " ".join(f"{'H' + str(i + 1):>5}" for i in range(n))
        vals = " ".join(f"{v:7.1f}" for v in np.degrees(self.theta_s))
        hits = " ".join(f"{'n.a.':>5}" if h is None else f"{h:5.2f}" for h in self.hyperplane_hits)
        return f"{head}\n{vals} |{hits}"


# ----------------------------------------------------------------------------- planning
@dataclass
class _Pair:
    theta_s: np.ndarray
    window: np.ndarray  # (M, dof) γ_g samples, exact hits included
    u: np.ndarray  # (M,)
    is_hit: list  # per sample: list of 0-based joints hit there
    hits: list  # per joint: list of u
    score: float


def _shift_arc(robot: Robot, arc: np.ndarray, ts: np.ndarray, critical: set[int]) -> np.ndarray | None:
    """Shift each wrapping joint of ``arc`` by 2 pi m so that θ_si falls inside its range."""
    out = arc.copy()
    for i in range(robot.dof):
        lo, hi = arc[:, i].min(), arc[:, i].max()
        if not robot.wraps[i]:
            continue
        if i in critical:
            m = np.round((ts[i] - arc[0, i]) / TWO_PI)
        else:
            ms = np.arange(np.ceil((ts[i] - hi) / TWO_PI - 1e-12), np.floor((ts[i] - lo) / TWO_PI + 1e-12) + 1)
            if len(ms) == 0:
                m = np.round((ts[i] - 0.5 * (lo + hi)) / TWO_PI)
            else:
                m = ms[np.argmin(np.abs(0.5 * (lo + hi) + TWO_PI * ms - ts[i]))]
        out[:, i] += TWO_PI * m
    return out


def _crossings(arc: np.ndarray, ts: np.ndarray, i: int) -> list[float]:
    """Fractional sample indices where arc[:, i] crosses ts[i]."""
    f = arc[:, i] - ts[i]
    out = []
    for j in range(len(f) - 1):
        a, b = f[j], f[j + 1]
        if a == 0.0:
            out.append(float(j))
        elif a * b < 0:
            out.append(j + a / (a - b))
    if f[-1] == 0.0:
        out.append(float(len(f) - 1))
    return out


def _windows(hits: dict[int, list[float]], limit: int) -> list[tuple[float, float, dict[int, float]]]:
    """Shortest index windows holding one hit of every joint: [(lo, hi, chosen hit per joint)]."""
    events = sorted((h, i) for i, hs in hits.items() for h in hs)
    out = []
    for lo, _ in events:
        chosen = {}
        for i, hs in hits.items():
            later = [h for h in hs if h >= lo]
            if not later:
                chosen = None
                break
            chosen[i] = min(later)
        if chosen is None:
            continue
        hi = max(chosen.values())
        lo_eff = min(chosen.values())
        out.append((lo_eff, hi, chosen))
    out.sort(key=lambda w: w[1] - w[0])
    uniq, seen = [], set()
    for w in out:
        key = (round(w[0], 6), round(w[1], 6))
        if key not in seen:
            seen.add(key)
            uniq.append(w)
    return uniq[:limit]


def _exact_hit(robot: Robot, pose: Pose, arc: np.ndarray, x: float, i: int, value: float) -> np.ndarray | None:
    j = min(int(np.floor(x)), len(arc) - 2)
    s = x - j
    guess = arc[j] + s * (arc[j + 1] - arc[j])
    guess[i] = value
    q, res, _ = newton_project(robot, guess, pose, tol=EXACT_TOL, max_iter=30, fixed=i)
    if res > 1e-10 or np.abs(q - guess).max() > 0.1:
        return None
    q[i] = value
    return q


def _make_pair(robot, goal, ts, arc, tolerant, critical, gap) -> list[_Pair]:
    shifted = _shift_arc(robot, arc, ts, critical)
    hits = {i: _crossings(shifted, ts, i) for i in tolerant}
    missing = [i for i, h in hits.items() if not h]
    if missing:
        return [("missing", missing)]
    pairs = []
    W = robot.lipschitz
    for lo, hi, chosen in _windows(hits, 3):
        # exact points at every hit inside [lo, hi]
        inside = sorted((h, i) for i, hs in hits.items() for h in hs if lo - 1e-12 <= h <= hi + 1e-12)
        pts: list[tuple[float, np.ndarray, list[int]]] = []
        for h, i in inside:
            q = _exact_hit(robot, goal, shifted, h, i, ts[i])
            if q is None:
                break
            pts.append((h, q, [i]))
        else:
            j0, j1 = int(np.floor(lo)) + 1, int(np.ceil(hi))
            for j in range(j0, j1):
                if lo < j < hi:
                    pts.append((float(j), shifted[j], []))
            pts.sort(key=lambda e: e[0])
            merged: list[tuple[float, np.ndarray, list[int]]] = []
            for h, q, js in pts:
                if merged and abs(h - merged[-1][0]) < 1e-9:
                    merged[-1][2].extend(js)
                    continue
                merged.append((h, q, list(js)))
            window = np.array([m[1] for m in merged])
            if len(window) < 2:
                # every hit at one point: a degenerate arc; widen by one sample either side
                continue
            seg = np.linalg.norm(np.diff(window, axis=0), axis=1)
            L = seg.sum()
            if L <= 0:
                continue
            u = np.concatenate([[0.0], np.cumsum(seg) / L])
            u[-1] = 1.0  # exactly (cumsum / L may round to 1 + 1 ulp)
            hits_u = [[] for _ in range(robot.dof)]
            for uu, m in zip(u, merged):
                for i in m[2]:
                    hits_u[i].append(float(uu))
            score = float(np.sum(np.abs(np.diff(window, axis=0)) @ W)) + float(
                np.abs(window[len(window) // 2] - ts) @ W
            )
            pairs.append(_Pair(ts, window, u, [m[2] for m in merged], hits_u, score))
    return pairs


def _select_targets(window: np.ndarray, is_hit: list, spacing: float) -> list[int]:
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


class _SurfaceBuilder:
    def __init__(self, scene: Scene, opts, rng: np.random.Generator):
        self.scene = scene
        self.robot = scene.robot
        self.opts = opts
        self.rng = rng
        self.t = np.linspace(0.0, 1.0, opts.path_samples)

    def path(self, ts, tg, prev_shape):
        dof = self.robot.dof
        m = self.scene.margin
        cands = []
        if prev_shape is not None:
            cands.append(("shared", prev_shape))
        cands.append(("linear", _shape_linear(dof)))
        cands += [("quadratic", _shape_quadratic(self.rng, dof)) for _ in range(self.opts.quadratic_tries)]
        cands += [("cubic", _shape_cubic(self.rng, dof)) for _ in range(self.opts.cubic_tries)]
        for kind, S in cands:
            P = _path_from_shape(ts, tg, S, self.t)
            cl = self.scene.clearance_many(P)
            if np.any(cl < m):
                continue
            _, ok, _ = certified_polyline(self.scene, P, m, max_depth=8, clear=cl)
            if ok.all():
                return kind, S, P, cl
        return None

    def _paths_free(self, P: np.ndarray) -> tuple[bool, np.ndarray]:
        """Certify every path of P (K, T, dof) as a polyline; returns (ok, clearances (K, T))."""
        K, T, dof = P.shape
        m = self.scene.margin
        cl = np.empty((K, T))
        # coarse to fine: every 8th path first, so that a blocked shape is rejected cheaply
        coarse = np.zeros(K, dtype=bool)
        coarse[::8] = True
        coarse[-1] = True
        for sel in (coarse, ~coarse):
            if not sel.any():
                continue
            cl[sel] = self.scene.clearance_many(P[sel].reshape(-1, dof)).reshape(-1, T)
            if np.any(cl[sel] < m):
                return False, cl
        w = np.abs(np.diff(P, axis=1)) @ self.robot.lipschitz
        seg_ok = cl[:, :-1] + cl[:, 1:] - w >= 2 * m
        for k in np.flatnonzero(~seg_ok.all(axis=1)):
            if not certified_polyline(self.scene, P[k], m, max_depth=8, clear=cl[k])[1].all():
                return False, cl
        return True, cl

    def build(self, pair: _Pair):
        """Surface for one (θ_s, γ_g) pair, or (None, reason).

        First one shape ŝ for every path (linear, then random quadratics, then cubics): the
        paths then vary smoothly along γ_g and the connections are short. Failing that,
        a shape per path, each starting from its neighbour's.
        """
        idx = _select_targets(pair.window, pair.is_hit, self.opts.path_spacing_rad)
        targets = pair.window[idx]
        dof = self.robot.dof
        cands = [("linear", _shape_linear(dof))]
        cands += [("quadratic", _shape_quadratic(self.rng, dof)) for _ in range(self.opts.quadratic_tries)]
        cands += [("cubic", _shape_cubic(self.rng, dof)) for _ in range(self.opts.cubic_tries)]
        for kind, S in cands:
            P = np.array([_path_from_shape(pair.theta_s, tg, S, self.t) for tg in targets])
            ok, cl = self._paths_free(P)
            if not ok:
                continue
            K, T, _ = P.shape
            ok_all, okt, _ = certify_triangles(self.scene, P.reshape(K * T, dof), cl.reshape(-1), grid_triangles(K, T), self.scene.margin)
            if ok_all:
                return (P, [kind] * K, pair.u[idx]), None
        return self._build_per_path(pair, idx)

    def _build_per_path(self, pair: _Pair, idx: list):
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
                    P = _path_from_shape(pair.theta_s, pair.window[idx[dst]], shapes[src], self.t)
                    cl = self.scene.clearance_many(P)
                    if np.all(cl >= self.scene.margin) and certified_polyline(self.scene, P, self.scene.margin, clear=cl)[1].all():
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
                return None, f"straight-line connection between the paths to u={us[k]:.2f} and u={us[k + 1]:.2f} is blocked"
        return (paths_a, kinds, np.array(us)), None


def _start_candidates(ms_free: list[np.ndarray], n: int) -> list[np.ndarray]:
    pts = [a[j] for a in ms_free for j in range(0, len(a), max(1, len(a) // max(1, n // max(1, len(ms_free)))))]
    if len(pts) <= n:
        return pts
    sel = np.linspace(0, len(pts) - 1, n).round().astype(int)
    return [pts[k] for k in sel]


def _manifolds_named(robot, pose, rng, n_seeds, gap, what):
    """self_motion_manifolds, with an UnreachableError naming ``what`` ("goal: position ...")."""
    try:
        return self_motion_manifolds(robot, pose, rng, n_seeds=n_seeds, gap=gap)
    except UnreachableError as exc:
        msg = str(exc)
        raise UnreachableError(f"{what}: {msg.removeprefix('pose: ')}") from None


def plan(scenario, rng: np.random.Generator | None = None) -> Plan:
    """Plan a failure-tolerant motion for a scenario (see module docstring); PlanningError if none."""
    opts = scenario.planner
    rng = np.random.default_rng(opts.seed) if rng is None else rng
    if not isinstance(rng, np.random.Generator):
        raise InputError(f"rng: expected numpy.random.Generator, got {type(rng).__name__}")
    robot: Robot = scenario.robot
    scene: Scene = scenario.scene()
    checks0 = scene.checks
    timing = {}
    t0 = time.perf_counter()
    gap = opts.manifold_gap_rad
    goal = scenario.goal_pose
    # step 1: manifolds
    mg = _manifolds_named(robot, goal, rng, opts.ik_seeds, gap, "goal")
    if scenario.start_config is not None:
        ts = robot.check_q(scenario.start_config, "start.configuration")
        start_pose = robot.forward(ts)
        ms = [trace_manifold(robot, start_pose, ts, gap)]  # only θ_s's own manifold is needed
    else:
        start_pose = scenario.start_pose
        ms = _manifolds_named(robot, start_pose, rng, opts.ik_seeds, gap, "start")
    timing["manifolds"] = time.perf_counter() - t0
    meas_g = tolerance_measures(mg)
    meas_s = tolerance_measures(ms)
    critical_all = set(i - 1 for i in meas_g.critical_joints) | set(i - 1 for i in meas_s.critical_joints)
    # step 2: candidates
    t1 = time.perf_counter()
    goal_free = [a for m in mg for a in m.free_arcs(scene)]
    if scenario.start_config is not None:
        c = scene.clearance(ts)
        if c < scene.margin:
            raise PlanningError(MSG_START_COLLIDES.format(c=c, m=scene.margin))
        starts = [ts]
        start_free = [m.configs for m in ms]
    else:
        start_free = [a for m in ms for a in m.free_arcs(scene)]
        if not start_free:
            raise PlanningError(MSG_NO_FREE_START)
        starts = _start_candidates(start_free, opts.start_candidates)
    if not goal_free:
        raise PlanningError(MSG_NO_FREE_GOAL)
    # a closed loop free all around: allow windows across its seam
    arcs = []
    for a in goal_free:
        closes = len(a) > 2 and np.abs(robot.wrap_delta(a[-1] - a[0])).max() < 1e-9
        arcs.append(np.vstack([a, a[1:] + (a[-1] - a[0])]) if closes else a)
    timing["candidates"] = time.perf_counter() - t1
    # step 3: necessary condition
    t2 = time.perf_counter()
    pairs: list[_Pair] = []
    miss_count = np.zeros(robot.dof, dtype=int)
    coincident_for: dict[int, set[int]] = {}
    for si, ts_c in enumerate(starts):
        for a in arcs:
            coinc = set()
            for i in critical_all:
                d = robot.wrap_delta(np.array([ts_c - a[0]]))[0][i] if robot.wraps[i] else ts_c[i] - a[0, i]
                if abs(d) < COINCIDENT_TOL and np.ptp(a[:, i]) < CRITICAL_EXCURSION:
                    coinc.add(i)
            critical = critical_all - coinc
            tolerant = [i for i in range(robot.dof) if i not in critical_all]
            res = _make_pair(robot, goal, ts_c, a, tolerant, critical, gap)
            for p in res:
                if isinstance(p, tuple):
                    for i in p[1]:
                        miss_count[i] += 1
                else:
                    coincident_for[id(p)] = coinc
                    pairs.append(p)
    timing["necessary"] = time.perf_counter() - t2
    if not pairs:
        worst = int(np.argmax(miss_count)) + 1
        raise PlanningError(MSG_NECESSARY.format(joint=worst))
    pairs.sort(key=lambda p: p.score)
    # step 4: failure surface
    t3 = time.perf_counter()
    builder = _SurfaceBuilder(scene, opts, rng)
    reasons = []
    for n_try, pair in enumerate(pairs[: opts.max_pairs], start=1):
        built, why = builder.build(pair)
        if built is None:
            reasons.append(why)
            continue
        paths, kinds, us = built
        timing["surface"] = time.perf_counter() - t3
        timing["total"] = time.perf_counter() - t0
        W = robot.lipschitz
        lengths = [float(np.sum(np.abs(np.diff(P, axis=0)) @ W)) for P in paths]
        coinc = coincident_for.get(id(pair), set())
        critical = tuple(sorted(i + 1 for i in critical_all - coinc))
        tolerant = tuple(i + 1 for i in range(robot.dof) if i + 1 not in critical)
        hits = []
        for i in range(robot.dof):
            if i + 1 in critical:
                hits.append(None)
            elif i in coinc:
                hits.append(0.0)
            else:
                hits.append(float(min(pair.hits[i])) if pair.hits[i] else None)
        return Plan(
            robot=robot,
            scene=scene,
            scenario_name=getattr(scenario, "name", ""),
            start_pose=start_pose,
            goal_pose=goal,
            theta_s=pair.theta_s.copy(),
            gamma_g=pair.window,
            gamma_u=pair.u,
            hyperplane_hits=hits,
            hits_all=[list(h) for h in pair.hits],
            critical_joints=critical,
            tolerant_joints=tolerant,
            coincident_joints=tuple(sorted(i + 1 for i in coinc)),
            surface_u=us,
            surface_paths=paths,
            path_kinds=kinds,
            nominal_index=int(np.argmin(lengths)),
            margin_m=scene.margin,
            resolution_rad=float(np.abs(np.diff(paths, axis=1)).max()),
            collision_checks=int(scene.checks - checks0),
            timing_s=timing,
            measures={"goal": meas_g.to_dict(), "start": meas_s.to_dict()},
            manifold_start=start_free,
            manifold_goal=goal_free,
            pairs_tried=n_try,
        )
    detail = reasons[0] if reasons else "no pair"
    raise PlanningError(MSG_SUFFICIENT.format(pairs=min(len(pairs), opts.max_pairs), detail=detail))


__all__ = ["Plan", "plan"]
