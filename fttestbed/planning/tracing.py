"""Lockstep manifold continuation: many self-motion lanes traced at once, stitched into curves.

The batched kinematics (``kinematics.batch.BatchKinematics``), the Newton step
(``kinematics.newton.newton_steps``) and the batched IK (``kinematics.ik.solve_ik_batch``)
live in kinematics/; this module is the continuation on top of them: the batched corrector
(``correct_batch``), null vectors, wrap-aware neighbour search (periodic k-d trees) and the
stitching of lanes into connected components.

``trace_stitched`` runs the predictor-corrector of :mod:`.manifolds` on 2 lanes per start
(both directions of the null vector) in lockstep. Lanes that meet (tips within ``gap``, each
heading towards the other) are stitched into one curve, so a manifold seeded with k starts
is traced in about 1/(2k) of its length in lockstep iterations; a loop closes where the last
two lanes meet (wrap-aware). A lane waits when a facing lane of lower index is within a few
gaps, so the two cannot step past each other. Every lane ends by meeting another, an
enforced joint limit, a singularity (step below ``gap * 1e-4``) or its budget:
``max_samples`` samples or a travel of ``dof * 2 pi * TRAVEL_TURNS`` [rad] (∞-norm steps
summed), whichever comes first.
"""

from __future__ import annotations

from dataclasses import dataclass
from collections.abc import Callable

import numpy as np
from scipy.spatial import cKDTree

from ..kinematics.angles import TWO_PI, wrap_distance, wrap_to_pi
from ..kinematics.batch import BatchKinematics
from ..kinematics.newton import PINV_RCOND, newton_steps

#: Max angle between consecutive null vectors [rad].
MAX_TURN = 0.15
#: Corrector tolerance on the task error (max-norm, [m] and [rad]).
TRACE_TOL = 1e-12
#: Newton iterations of the corrector after the predictor.
CORRECT_ITER = 6
#: Travel budget of one lane, in joint-space turns per joint: a lane stops (EndReason SAMPLES)
#: after travelling dof * 2 pi * TRAVEL_TURNS [rad] (sum of ∞-norm steps).
TRAVEL_TURNS = 4.0
#: Coarse jumps each way along a manifold that give trace_many extra lane starts (jump_starts).
JUMPS = 16
#: ∞-norm length of one jump [rad].
JUMP_RAD = 0.3
#: Lockstep iterations between two k-d tree searches for lane pairs in trace_stitched.
PAIR_REFRESH = 4
#: End codes of a lane (``manifolds.EndReason`` names them).
ACTIVE, CLOSED, SINGULAR, LIMIT, SAMPLES, KILLED = 0, 1, 2, 3, 4, 5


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


def _torus_embed(P: np.ndarray, wraps: np.ndarray, lo: np.ndarray, box: np.ndarray) -> np.ndarray:
    X = np.array(P, dtype=float)
    X[:, wraps] = np.mod(X[:, wraps], TWO_PI)
    X[:, ~wraps] -= lo[~wraps]
    return np.minimum(X, np.nextafter(box, 0.0))  # mod can round up to the box edge


def _torus_box(P: np.ndarray, wraps: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
    """(lo, box) of a periodic k-d tree: 2 pi on wrapping joints; on the others the data's span
    plus margins wider than r, so no distance up to r is measured across the box edge."""
    lo = np.zeros(P.shape[1])
    box = np.full(P.shape[1], TWO_PI)
    nw = ~wraps
    if nw.any():
        lo[nw] = P[:, nw].min(axis=0) - r - 1.0
        box[nw] = P[:, nw].max(axis=0) - lo[nw] + 2 * r + 2.0
    return lo, box


def near_pairs(P: np.ndarray, r: float, wraps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i < j) of rows of P (N, dof) within ``r`` of each other (wrap-aware ∞-norm).

    Brute force for small N, else a periodic k-d tree (scipy.spatial.cKDTree).
    """
    N = len(P)
    if N < 2:
        return np.zeros(0, dtype=int), np.zeros(0, dtype=int)
    if N <= 48:
        i, j = np.triu_indices(N, 1)
        d = wrap_distance(P[j] - P[i], wraps)
        keep = d.max(axis=1) <= r
        return i[keep], j[keep]
    lo, box = _torus_box(P, wraps, r)
    pairs = cKDTree(_torus_embed(P, wraps, lo, box), boxsize=box).query_pairs(
        r * (1 + 1e-12), p=np.inf, output_type="ndarray")
    return pairs[:, 0], pairs[:, 1]


def nearest_distance(P: np.ndarray, C: np.ndarray, wraps: np.ndarray, bound: float) -> np.ndarray:
    """(len(P),) wrap-aware ∞-norm distance [rad] from each row of P to the nearest row of C,
    exact up to ``bound``; inf where no row of C is that close (periodic k-d tree)."""
    if len(C) == 0 or len(P) == 0:
        return np.full(len(P), np.inf)
    lo, box = _torus_box(np.vstack([P, C]), wraps, bound)
    tree = cKDTree(_torus_embed(C, wraps, lo, box), boxsize=box)
    d, _ = tree.query(_torus_embed(P, wraps, lo, box), p=np.inf, distance_upper_bound=bound * (1 + 1e-12))
    return d


def spread(P: np.ndarray, r: float, wraps: np.ndarray, group: np.ndarray | None = None) -> np.ndarray:
    """Indices of rows of P kept greedily in order, so that no two kept rows of the same group are within r."""
    i, j = near_pairs(P, r, wraps)
    if group is not None and len(i):
        same = group[i] == group[j]
        i, j = i[same], j[same]
    keep = np.ones(len(P), dtype=bool)
    if len(i):
        order = np.argsort(j, kind="stable")
        for x, y in zip(i[order].tolist(), j[order].tolist()):
            if keep[x]:
                keep[y] = False
    return np.flatnonzero(keep)


def jump_starts(kin: BatchKinematics, Q0: np.ndarray, J0: np.ndarray, tp: np.ndarray, tR: np.ndarray,
                jumps: int = JUMPS, length: float = JUMP_RAD) -> tuple[np.ndarray, np.ndarray]:
    """Extra lane starts along the manifolds through the rows of Q0 (M, dof): ``jumps`` coarse
    predictor-corrector steps of ∞-norm ``length`` [rad] each way (no gap bound; a direction
    stops where a correction fails). Returns (starts (K, dof) on their rows' poses, row (K,) int).

    A jump may land on another manifold of the pose; its lanes then trace that one, which
    ``trace_stitched`` keeps apart, so only the speed depends on where the starts land."""
    M = len(Q0)
    q = np.repeat(Q0, 2, axis=0)
    n = np.repeat(null_vectors(J0), 2, axis=0)
    n[1::2] *= -1.0
    row = np.repeat(np.arange(M), 2)
    alive = np.arange(2 * M)
    out, out_row = [], []
    for _ in range(jumps):
        if len(alive) == 0:
            break
        qa, na = q[alive], n[alive]
        pred = qa + (length / np.maximum(np.abs(na).max(axis=1), 1e-12))[:, None] * na
        qn, res, J = correct_batch(kin, pred, tp[row[alive]], tR[row[alive]], max_iter=8)
        ok = res < 1e-10
        nn = project_null(J, na)
        alive, qn, nn = alive[ok], qn[ok], nn[ok]
        q[alive], n[alive] = qn, nn
        out.append(qn)
        out_row.append(row[alive])
    if not out:
        return np.zeros((0, Q0.shape[1])), np.zeros(0, dtype=int)
    return np.vstack(out), np.concatenate(out_row)


@dataclass
class Component:
    """One connected curve assembled from lanes: samples (N, dof) [rad] continuous (unwrapped),
    closed loop or open arc, wrap (dof,) int of a loop, end codes (backward end, forward end),
    and the start rows it passes through (the first one is ``configs[0]`` of a loop)."""

    configs: np.ndarray
    closed: bool
    wrap: np.ndarray
    ends: tuple[int, int]
    starts: list[int]


def trace_stitched(
    kin: BatchKinematics,
    starts: np.ndarray,
    J0: np.ndarray,
    tp: np.ndarray,
    tR: np.ndarray,
    group: np.ndarray,
    gap: float,
    max_samples: int,
    check: Callable[[], None] | None = None,
) -> list[Component]:
    """Trace from starts (S, dof) (on their poses, Jacobians J0 (S, m, dof)) in lockstep, stitching lanes.

    Lane 2k leaves start k along its SVD null vector, lane 2k+1 against it. Targets are per
    start (S, 3)/(S, 3, 3); ``group`` (S,) int: lanes meet only lanes of the same group (one
    pose). Two lanes *meet* when their tips are within ``gap`` (wrap-aware ∞-norm), each tip is
    ahead of the other lane (null vector pointing towards it; a lane's own partner only after
    both have moved) and both are unmatched: the curve runs from one start through the first
    lane, across the meeting (a step <= gap) and back along the other lane to its start. A lane
    that is within 4 gap of a facing lane with a lower index waits, so the two cannot step past
    each other (the other one approaches by steps <= 0.95 gap). A lane stuck at a singularity
    can still be met. Starts must be > 2 gap apart (else two lanes may run in parallel).

    Returns the connected components in order of their first start: a loop starts at that
    start; an arc runs from its backward end to its forward end. Every lane ends by meeting,
    an enforced limit, a singularity or its budget (``max_samples`` samples or a travel of
    dof * 2 pi * TRAVEL_TURNS [rad]). ``check`` is called once per lockstep iteration (a time
    budget raises from it).
    """
    robot = kin.robot
    S, dof = starts.shape
    L = 2 * S
    n0 = null_vectors(J0)
    q = np.repeat(starts, 2, axis=0)
    n = np.repeat(n0, 2, axis=0)
    n[1::2] *= -1.0
    man = np.repeat(np.arange(S), 2)
    grp = np.asarray(group)[man]
    ltp, ltR = tp[man], tR[man]
    h = np.full(L, gap)
    h_min = gap * 1e-4
    travelled = np.zeros(L)
    count = np.zeros(L, dtype=int)
    end = np.zeros(L, dtype=int)
    partner = np.full(L, -1)
    shift = np.zeros((L, dof), dtype=int)  # partner's samples + 2 pi shift continue this lane
    cap = 64
    buf = np.empty((L, cap, dof))
    wraps = robot.wraps
    has_limits = bool(robot.enforced.any())
    travel_budget = dof * TWO_PI * TRAVEL_TURNS
    cos_turn = np.cos(MAX_TURN)
    it = 0
    near_a = near_b = np.zeros(0, dtype=int)
    while True:
        act = end == ACTIVE
        if not act.any():
            break
        if check is not None:
            check()
        wait = np.zeros(L, dtype=bool)
        is_cand = act | ((end == SINGULAR) & (partner < 0))
        if it % PAIR_REFRESH == 0:
            # lane pairs within 4 gap for the next PAIR_REFRESH iterations: each lane moves at most
            # gap (1 + 1e-9) per iteration and the candidates only drop out, so they are among
            # the pairs within 4 gap + 2 (PAIR_REFRESH - 1) gap (1 + 1e-6) now
            cand = np.flatnonzero(is_cand)
            ia, ib = near_pairs(q[cand], (4 + 2 * (PAIR_REFRESH - 1) * (1 + 1e-6)) * gap, wraps)
            near_a, near_b = cand[ia], cand[ib]
        it += 1
        keep = is_cand[near_a] & is_cand[near_b]
        a, b = near_a[keep], near_b[keep]
        d = wrap_distance(q[b] - q[a], wraps)
        keep = d.max(axis=1) <= 4 * gap * (1 + 1e-12)
        a, b = a[keep], b[keep]  # a < b, within 4 gap (wrap-aware ∞-norm)
        if len(a):
            same = man[a] == man[b]
            ok = (grp[a] == grp[b]) & (act[a] | act[b])
            ok &= ~same | ((travelled[a] + travelled[b] > 3 * gap) & (count[a] + count[b] > 4))
            a, b = a[ok], b[ok]
            dw = wrap_to_pi(q[b] - q[a], wraps)
            facing = (np.einsum("ij,ij->i", dw, n[a]) > 0.0) & (np.einsum("ij,ij->i", dw, n[b]) < 0.0)
            a, b, dw = a[facing], b[facing], dw[facing]
            dist = np.abs(dw).max(axis=1)
            wait[b[act[a] & act[b]]] = True
            met = np.flatnonzero(dist <= gap)
            for k in met[np.argsort(dist[met], kind="stable")]:
                x, y = a[k], b[k]
                if partner[x] >= 0 or partner[y] >= 0:
                    continue
                partner[x], partner[y] = y, x
                end[x] = end[y] = CLOSED
                s = np.round((q[x] + dw[k] - q[y]) / TWO_PI).astype(int)
                shift[x], shift[y] = s, -s
                wait[x] = wait[y] = False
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
            out = ~robot.within_limits(q_new[good], tol=0.0)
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
    return _assemble(starts, buf, count, end, partner, shift)


def _walk(lane: int, origin: int, starts, buf, count, end, partner, shift):
    """Follow ``lane`` from its start across meetings. Returns (pieces after the start,
    final 2 pi shift (dof,), end code, starts passed); end CLOSED when it came back to ``origin``."""
    dof = starts.shape[1]
    cur = np.zeros(dof, dtype=int)
    pieces: list[np.ndarray] = []
    passed: list[int] = []
    while True:
        pieces.append(buf[lane, : count[lane]] + TWO_PI * cur)
        p = partner[lane]
        if p < 0:
            return pieces, cur, int(end[lane]), passed
        cur = cur + shift[lane]
        pieces.append(buf[p, : count[p]][::-1] + TWO_PI * cur)
        k = p // 2
        if k == origin:
            return pieces, cur, CLOSED, passed
        pieces.append(starts[k][None] + TWO_PI * cur)
        passed.append(k)
        lane = p ^ 1


def _assemble(starts, buf, count, end, partner, shift) -> list[Component]:
    S, dof = starts.shape
    seen = np.zeros(S, dtype=bool)
    out = []
    for i in range(S):
        if seen[i]:
            continue
        seen[i] = True
        fwd, wrap, fend, passed = _walk(2 * i, i, starts, buf, count, end, partner, shift)
        seen[passed] = True
        if fend == CLOSED:
            out.append(Component(np.vstack([starts[i][None]] + fwd), True, wrap, (CLOSED, CLOSED), [i] + passed))
            continue
        bwd, _, bend, bpassed = _walk(2 * i + 1, i, starts, buf, count, end, partner, shift)
        seen[bpassed] = True
        back = np.vstack([starts[i][None]] + bwd)[::-1]
        out.append(Component(np.vstack([back] + fwd), False, np.zeros(dof, dtype=int), (bend, fend),
                             bpassed[::-1] + [i] + passed))
    return out


__all__ = ["project_null", "null_vectors", "correct_batch", "trace_stitched", "near_pairs", "spread", "jump_starts",
           "nearest_distance",
           "Component", "MAX_TURN", "TRACE_TOL",
           "TRAVEL_TURNS"]
