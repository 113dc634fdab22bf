"""``fttestbed info``: a robot model's summary and the rendering backend.

Prints the robot's joints (names, limits recorded in the model and whether they are
enforced), its task and redundancy, link lengths, masses, the Lipschitz bound of the tool
and the reachable workspace (:mod:`fttestbed.scenario.workspace`), plus the ``MUJOCO_GL``
value the renderer will use. ``--robot`` takes a bundled name or an MJCF path,
``--tool-site`` the site that is the tool point (Menagerie arms: ``attachment_site``).

Why: the first thing to check when bringing a new arm: that fttestbed reads its joints,
tool site and limits as intended, before writing a scenario for it. Exit 0, or 2 on a
model it cannot use (one line naming the problem).
"""

from __future__ import annotations

import argparse
import os

import mujoco
import numpy as np

from ..kinematics.robot import ROBOTS, TOOL_SITE, load_robot
from .common import EXIT_OK
from ..scenario.workspace import workspace


def _setup_info(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("info", help="summary of a robot model and of the rendering backend",
                       description="Print a robot model's joints, task, link lengths, joint limits "
                                   "[deg], masses and Lipschitz bound, and the MUJOCO_GL value.")
    p.add_argument("--robot", default="pa10",
                   help=f"bundled robot ({', '.join(ROBOTS)}) or path to an MJCF .xml (default: pa10)")
    p.add_argument("--tool-site", default=TOOL_SITE, metavar="SITE",
                   help="the MJCF site that is the tool point (default: tool; Menagerie arms: attachment_site)")
    p.set_defaults(func=_cmd_info)


def _cmd_info(args: argparse.Namespace) -> int:
    robot = load_robot(args.robot, tool_site=args.tool_site)
    m = robot.model
    ws = workspace(robot)
    tool = robot.forward(robot.home)
    out = [
        f"robot: {robot.name} ({robot.path})",
        f"dof: {robot.dof}, task: {robot.task} ({robot.task_dim}-D), redundancy r = {robot.redundancy}",
        "joints (limits [deg, m] recorded in the model: on = enforced, off = recorded only):",
        f"  {'#':>2} {'name':<10} {'type':<6} {'axis':<16} {'limits':<20} {'R_i [m/rad]':>11}",
    ]
    for j in range(robot.dof):
        jtype = mujoco.mjtJoint(m.jnt_type[j]).name.removeprefix("mjJNT_").lower()
        axis = "[" + " ".join(f"{a:g}" for a in m.jnt_axis[j]) + "]"
        lo, hi = np.degrees(robot.limits[j]) if jtype == "hinge" else robot.limits[j]
        lim = f"[{lo:.1f}, {hi:.1f}]" if lo < hi else "none"
        if lo < hi:
            lim += " on" if robot.enforced[j] else " off"
        out.append(f"  {j + 1:>2} {robot.joint_names[j]:<10} {jtype:<6} {axis:<16} {lim:<20} "
                   f"{robot.lipschitz[j]:>11.3f}")
    out.append("links (offset from the parent body [m], mass [kg]):")
    total = 0.0
    for b in range(1, m.nbody):
        total += float(m.body_mass[b])
        out.append(f"  {m.body(b).name or f'body{b}':<10} {np.linalg.norm(m.body_pos[b]):>7.3f} "
                   f"{m.body_mass[b]:>8.3f}")
    out.append(f"  {'tool site':<10} {np.linalg.norm(m.site_pos[robot.site_id]):>7.3f}   (offset in "
               f"{m.body(int(m.site_bodyid[robot.site_id])).name})")
    out += [
        f"total mass: {total:.3f} kg",
        f"Lipschitz bound R [m/rad]: {np.round(robot.lipschitz, 4).tolist()}",
        f"shoulder point: {np.round(ws.shoulder, 4).tolist()} m, reach bound: {ws.reach:.4f} m",
        f"home [deg]: {np.round(np.degrees(robot.home), 2).tolist()}, tool at home: "
        f"{np.round(tool.position, 4).tolist()} m",
        f"MUJOCO_GL: {os.environ.get('MUJOCO_GL', '(unset)')}",
    ]
    print("\n".join(out))
    return EXIT_OK


COMMANDS = [_setup_info]
