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
    tracer = plan.tracer
    best = None
    starts = tracer.start_points(i, c)
    starts.sort(key=lambda e: float(robot.joint_distance(e[1], q_now)))
    for edge, p0 in starts[:START_CANDIDATES]:
        for pts, final in tracer.trace(i, c, edge):
            if final is None:
                continue
            line = np.vstack([q_now[None], np.array(pts)])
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
    """Certify the runtime pieces (q_now -> surface, correction) with zero margin."""
    for seg in (line[:2], line[-2:]):
        _, ok, cl = certified_polyline(plan.scene, seg, 0.0, max_depth=12)
        if len(ok) and not ok.all():
            raise PlanningError(MSG_ESCAPE_BLOCKED.format(joint=joint, c=cl.min()))


__all__ = ["escape_path", "START_CANDIDATES"]
