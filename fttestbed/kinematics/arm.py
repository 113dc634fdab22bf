"""The arm of an MJCF that carries more (a gripper, a hand): which joints are planned, and the rest held.

Published arm files often come with their gripper: the xArm 7 file has 13 hinges, 7 on the
chain from the world to the tool site and 6 in the gripper. The planner needs r = 1, so the
*arm joints* are the joints on that chain (or the ones a scenario names with ``[robot]
arm_joints``, each on the chain); every other joint is *held* at its value in the ``home``
keyframe (else qpos0).

:func:`hold_non_arm_joints` makes that exact by editing the MjSpec before it compiles: each
held joint is removed and its body fixed to its parent at the held value (the body's frame
relative to its parent, as MuJoCo's kinematics puts it there), so planning, collision (the
held bodies' geoms stay in the model) and dynamics (a held joint is a weld) all see the same
rigid gripper. What referred to a held joint goes with it: fixed tendons over it, actuators
on it or on such a tendon, joint/tendon equalities on it, connect/weld equalities between two
bodies that are now rigidly attached to each other, sensors on any of those; keyframes keep the
arm joints' qpos/qvel and the kept actuators' ctrl. A file whose joints all lie on the chain
(and no ``arm_joints``) is not touched.
"""

from __future__ import annotations

from dataclasses import dataclass
from collections.abc import Sequence

import mujoco
import numpy as np

from ..errors import RobotError

MSG_ARM_JOINT = "robot {name!r}: arm_joints: {joint!r} is not a joint on the chain to the tool site; valid: {valid}"
MSG_ARM_SHARED = ("robot {name!r}: held joint {joint!r} shares body {body!r} with an arm joint; "
                  "name it in arm_joints or move it to a body of its own")


@dataclass(frozen=True)
class HeldJoints:
    """The joints removed from planning and held fixed (a Robot's ``held``)."""

    names: tuple[str, ...]
    """Held joint names, in model order."""
    values: tuple[float, ...]
    """Their held values [rad or m] (``home`` keyframe, else qpos0; first qpos entry of each)."""


NONE_HELD = HeldJoints((), ())


def _jname(m: mujoco.MjModel, j: int) -> str:
    return m.joint(j).name or f"joint{j + 1}"


def chain_joints(m: mujoco.MjModel, site: int) -> list[int]:
    """Joint ids on the kinematic chain from the world to site ``site``, in model order."""
    out: list[int] = []
    b = int(m.site_bodyid[site])
    while b != 0:
        adr, n = int(m.body_jntadr[b]), int(m.body_jntnum[b])
        out += list(range(adr, adr + n))
        b = int(m.body_parentid[b])
    return sorted(out)


MSG_COUPLING = ("robot {name!r}: equality constraint {eq} ({kind}) couples the arm's joints ({joints}); "
                "coupled arms are not supported (remove it, or make it act only off the arm)")


def check_couplings(m: mujoco.MjModel, name: str, site: int) -> None:
    """RobotError naming the first active ``<equality>`` that constrains the arm's joints.

    The arm is the chain of joints from the world to the tool ``site``'s body; a body "moves
    with" the arm joints on its own path to the world. A constraint between two things
    constrains the arm exactly when they move with different sets of arm joints (a joint
    equality: when it names an arm joint; a tendon: when a joint in it is an arm joint or its
    sites/geoms move with different arm joints). So a gripper's finger coupling (joints off
    the chain, both fingers on the hand) is allowed, and welding the hand to the world is not.
    Inactive constraints (``active="false"``) do nothing in the simulation and are skipped.
    """
    def chain(body: int) -> frozenset[int]:
        joints: set[int] = set()
        while body > 0:
            joints.update(range(m.body_jntadr[body], m.body_jntadr[body] + m.body_jntnum[body]))
            body = int(m.body_parentid[body])
        return frozenset(joints)

    arm = chain(int(m.site_bodyid[site]))

    def moves(body: int) -> frozenset[int]:
        return chain(body) & arm

    def tendon_joints(t: int) -> set[int]:
        """The arm joints that change tendon ``t``'s length."""
        joints: set[int] = set()
        bodies: list[frozenset[int]] = []
        for w in range(m.tendon_adr[t], m.tendon_adr[t] + m.tendon_num[t]):
            obj, kind = int(m.wrap_objid[w]), mujoco.mjtWrap(int(m.wrap_type[w]))
            if kind == mujoco.mjtWrap.mjWRAP_JOINT and obj in arm:
                joints.add(obj)
            elif kind == mujoco.mjtWrap.mjWRAP_SITE:
                bodies.append(moves(int(m.site_bodyid[obj])))
            elif kind in (mujoco.mjtWrap.mjWRAP_SPHERE, mujoco.mjtWrap.mjWRAP_CYLINDER):
                bodies.append(moves(int(m.geom_bodyid[obj])))
        if len(set(bodies)) > 1:
            joints |= frozenset.union(*bodies) - frozenset.intersection(*bodies)
        return joints

    eq = mujoco.mjtEq
    for i in range(m.neq):
        if not m.eq_active0[i]:
            continue
        kind, a, b = eq(int(m.eq_type[i])), int(m.eq_obj1id[i]), int(m.eq_obj2id[i])
        if kind == eq.mjEQ_JOINT:
            coupled = {j for j in (a, b) if j >= 0 and j in arm}
        elif kind == eq.mjEQ_TENDON:
            coupled = set().union(*(tendon_joints(t) for t in (a, b) if t >= 0))
        elif kind in (eq.mjEQ_CONNECT, eq.mjEQ_WELD):
            site = int(m.eq_objtype[i]) == int(mujoco.mjtObj.mjOBJ_SITE)
            body_a = int(m.site_bodyid[a]) if site else a
            body_b = (int(m.site_bodyid[b]) if site else b) if b >= 0 else 0
            coupled = set(moves(body_a) ^ moves(body_b))
        else:
            continue
        if coupled:
            label = repr(m.eq(i).name) if m.eq(i).name else f"#{i + 1}"
            text = ", ".join(m.joint(j).name or f"joint {j + 1}" for j in sorted(coupled))
            raise RobotError(MSG_COUPLING.format(name=name, eq=label, kind=kind.name[5:].lower(), joints=text))



def hold_non_arm_joints(spec: mujoco.MjSpec, name: str, tool_site: str,
                        arm_joints: Sequence[str] | None = None) -> HeldJoints:
    """Edit ``spec`` in place so that only the arm joints remain (module docstring); the held joints.

    Returns NONE_HELD (spec untouched) when the spec does not compile or has no such site (the
    Robot reports those) or when every joint is an arm joint. RobotError (MSG_ARM_JOINT) for an
    ``arm_joints`` name that is not on the chain, (MSG_ARM_SHARED) when a held joint's body
    also carries an arm joint.
    """
    try:
        m = spec.copy().compile()
    except Exception:  # the Robot compiles again and reports it
        return NONE_HELD
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, tool_site)
    if site < 0:
        return NONE_HELD
    # couplings are judged on the full model: an equality between an arm joint and a joint
    # about to be held would otherwise vanish with the held joint and fix the arm joint
    check_couplings(m, name, site)
    chain = chain_joints(m, site)
    if arm_joints is None:
        arm = chain
    else:
        names = {_jname(m, j): j for j in chain}
        for jn in arm_joints:
            if jn not in names:
                valid = ", ".join(_jname(m, j) for j in chain) or "none"
                raise RobotError(MSG_ARM_JOINT.format(name=name, joint=jn, valid=valid))
        arm = sorted({names[jn] for jn in arm_joints})
    held = [j for j in range(m.njnt) if j not in set(arm)]
    if not held:
        return NONE_HELD
    key = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home")
    qpos = np.array(m.key_qpos[key] if key >= 0 else m.qpos0, dtype=float)
    d = mujoco.MjData(m)
    d.qpos[:] = qpos
    mujoco.mj_kinematics(m, d)
    arm_set = set(arm)
    body_of = {j: int(m.jnt_bodyid[j]) for j in range(m.njnt)}
    for j in held:
        b = body_of[j]
        shared = [a for a in arm if body_of[a] == b]
        if shared:
            raise RobotError(MSG_ARM_SHARED.format(name=name, joint=_jname(m, j), body=m.body(b).name))

    def arm_anchor(b: int) -> int:
        """The nearest body at or above ``b`` moved by an arm joint (0: the world)."""
        while b != 0 and not any(body_of[j] == b for j in arm_set):
            b = int(m.body_parentid[b])
        return b

    # bodies of held joints: fixed to the parent at the held value
    for b in sorted({body_of[j] for j in held}):
        p = int(m.body_parentid[b])
        Rp = d.xmat[p].reshape(3, 3)
        pos = Rp.T @ (d.xpos[b] - d.xpos[p])
        qc = np.empty(4)
        mujoco.mju_negQuat(qc, d.xquat[p])
        quat = np.empty(4)
        mujoco.mju_mulQuat(quat, qc, d.xquat[b])
        sb = spec.bodies[b]  # spec.bodies lists the world first, in model order
        sb.pos, sb.quat = pos, quat
        sb.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
    held_set = set(held)
    gone_tendons = {t for t in range(m.ntendon)
                    if any(int(m.wrap_type[w]) == int(mujoco.mjtWrap.mjWRAP_JOINT) and int(m.wrap_objid[w]) in held_set
                           for w in range(m.tendon_adr[t], m.tendon_adr[t] + m.tendon_num[t]))}
    jtrn = (int(mujoco.mjtTrn.mjTRN_JOINT), int(mujoco.mjtTrn.mjTRN_JOINTINPARENT))
    TRN_TENDON = int(mujoco.mjtTrn.mjTRN_TENDON)
    gone_acts = {a for a in range(m.nu)
                 if (int(m.actuator_trntype[a]) in jtrn and int(m.actuator_trnid[a, 0]) in held_set)
                 or (int(m.actuator_trntype[a]) == TRN_TENDON and int(m.actuator_trnid[a, 0]) in gone_tendons)}

    def eq_body(e: int, k: int) -> int:
        obj = int(m.eq_obj1id[e] if k == 0 else m.eq_obj2id[e])
        return int(m.site_bodyid[obj]) if int(m.eq_objtype[e]) == int(mujoco.mjtObj.mjOBJ_SITE) else obj

    gone_eqs = set()
    for e in range(m.neq):
        t = int(m.eq_type[e])
        if t == int(mujoco.mjtEq.mjEQ_JOINT):
            if {int(m.eq_obj1id[e]), int(m.eq_obj2id[e])} & held_set:
                gone_eqs.add(e)
        elif t == int(mujoco.mjtEq.mjEQ_TENDON):
            if {int(m.eq_obj1id[e]), int(m.eq_obj2id[e])} & gone_tendons:
                gone_eqs.add(e)
        elif t in (int(mujoco.mjtEq.mjEQ_CONNECT), int(mujoco.mjtEq.mjEQ_WELD)):
            if arm_anchor(eq_body(e, 0)) == arm_anchor(eq_body(e, 1)):
                gone_eqs.add(e)
    on = {int(mujoco.mjtObj.mjOBJ_JOINT): held_set, int(mujoco.mjtObj.mjOBJ_TENDON): gone_tendons,
          int(mujoco.mjtObj.mjOBJ_ACTUATOR): gone_acts}
    gone_sensors = {s for s in range(m.nsensor) if int(m.sensor_objid[s]) in on.get(int(m.sensor_objtype[s]), set())}
    qadr = [int(m.jnt_qposadr[j]) for j in arm]
    vadr = [int(m.jnt_dofadr[j]) for j in arm]
    kept_acts = [a for a in range(m.nu) if a not in gone_acts]
    for k, sk in enumerate(spec.keys):
        sk.qpos = m.key_qpos[k][qadr].copy()
        sk.qvel = m.key_qvel[k][vadr].copy()
        sk.ctrl = m.key_ctrl[k][kept_acts].copy()
        sk.act = np.zeros(0)
    for objs, gone in ((spec.sensors, gone_sensors), (spec.actuators, gone_acts), (spec.equalities, gone_eqs),
                       (spec.tendons, gone_tendons), (spec.joints, held_set)):
        for obj in [o for i, o in enumerate(list(objs)) if i in gone]:
            spec.delete(obj)
    return HeldJoints(tuple(_jname(m, j) for j in held), tuple(float(qpos[m.jnt_qposadr[j]]) for j in held))


__all__ = ["HeldJoints", "NONE_HELD", "chain_joints", "check_couplings", "hold_non_arm_joints", "MSG_ARM_JOINT",
           "MSG_ARM_SHARED", "MSG_COUPLING"]
