"""A plan bound to its inputs: digests, and the checks a plan passes before it is executed.

A plan depends on a scenario's robot (name, tool site, task, joint limits and the MJCF file's
*content*), start, goal, obstacles, margin, flags, planner options and the fttestbed version.
:func:`scenario_inputs` gives each as canonical JSON data, :func:`field_digests` one sha256 per
field (``plan_record.INPUT_FIELDS`` order); plan.json records them (``inputs``, with
``inputs_digest`` over them and ``content_digest`` over the plan itself, both computed by the
codec in :mod:`.plan_record`). The planner seed is recorded but not bound: any seed plans the
same problem.

:func:`verify_plan` is what ``simulate``/``render``/``audit`` run on a ``--plan``: (1) the
recorded field digests equal the scenario's (else InputError naming the first differing field)
and the content digest matches; (2) the record itself against the scenario (robot, obstacles,
margin, flags, goal: catches a plan re-hashed after an edit); (3) :func:`check_consistency`:
θ_s on the start, every surface path from θ_s to the goal pose, γ_g on it, each tolerant joint
with a goal excursion >= CRITICAL_EXCURSION and H_i(θ_s) crossing γ_g (eq. 6), and the nominal
path clear of the obstacles; (4) the plan's content re-certified in the scenario's scene
(:func:`.recertify.certification_failure`: a digest proves nothing about the content, issue 20).
``force=True`` turns (1), (2) and (4) into returned warnings (the plan's surface then counts as
not certified); (3) always raises: a corrupted plan is an error, never a "REACHED".
``live_plan.bind_plan`` is the one binding the CLI's ``--plan``, ``ft.simulate`` with a Scenario
and ``fttestbed.env.load`` run: it calls :func:`verify_plan` and returns the plan in the
scenario's robot and scene.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any
from collections.abc import Mapping

import numpy as np

from ..digest import file_sha256, sha256_of
from ..errors import InputError
from ..version import __version__
from .measures import CRITICAL_EXCURSION
from .plan_record import INPUT_FIELDS, PlanRecord, content_digest, inputs_digest
from .recertify import CONFIG_TOL, POSE_TOL, certification_failure

if TYPE_CHECKING:
    from ..scenario.format import Scenario


MSG_ROBOT = ("{where}: the plan is for robot {plan_robot!r} ({plan_dof} joints), scenario {scenario!r} for "
             "{robot!r} ({dof} joints)")
MSG_UNBOUND = "{where}: the plan records no inputs digest (made by an older fttestbed?); re-plan it or pass --force"
MSG_INPUTS_DIFFER = ("{where}: the plan was made for other inputs than scenario {scenario!r}: "
                     "first differing field {field!r}")
MSG_CONTENT = "{where}: the plan's content was altered (content_digest does not match); re-plan it or pass --force"
MSG_RECORD_DIFFERS = "{where}: the plan's {field} differ from scenario {scenario!r}"
MSG_THETA_S = "{where}: theta_s is not on the scenario's start ({what})"
MSG_SURFACE_PATH_START = "{where}: surface_paths[{k}] does not start at theta_s (off by {err:.3g} rad)"
MSG_SURFACE_PATH_GOAL = ("{where}: surface_paths[{k}] ends off the goal pose (position error {pos:.3g} m, "
                         "orientation error {rot:.3g} rad)")
MSG_GAMMA_GOAL = ("{where}: gamma_g[{k}] is off the goal pose (position error {pos:.3g} m, "
                  "orientation error {rot:.3g} rad)")
MSG_TOLERANT_EXCURSION = (
    "{where}: tolerant_joints lists joint {joint}, but its goal excursion {ex:.3g} rad is < {crit:g} rad "
    "(a critical joint)"
)
MSG_TOLERANT_HIT = "{where}: tolerant_joints lists joint {joint}, but H_{joint}(theta_s) does not cross gamma_g (eq. 6)"
MSG_NOMINAL_CONTACT = (
    "{where}: the nominal path touches an obstacle of scenario {scenario!r} (clearance {clearance:.4f} m at row {row})"
)


def _pose(p) -> dict:
    return {"position": np.asarray(p.position, dtype=float).tolist(),
            "rotation": np.asarray(p.rotation, dtype=float).tolist()}


def scenario_inputs(scenario: Scenario) -> dict[str, Any]:
    """The canonical data of each :data:`INPUT_FIELDS` entry of ``scenario``."""

    r = scenario.robot
    planner = scenario.planner.to_dict()
    planner.pop("seed", None)  # recorded as planner_seed; not part of the binding
    planner.pop("margin_m", None)  # its own field
    planner.pop("time_budget_s", None)  # how long the search may run does not change what a plan is
    start = ({"configuration_rad": np.asarray(scenario.start_config, dtype=float).tolist()}
             if scenario.start_config is not None else {"pose": _pose(scenario.start_pose)})
    return {
        "robot": {"name": r.name, "dof": int(r.dof), "task": r.task, "tool_site": r.tool_site,
                  "joint_limits": bool(r.enforced.any()), "limits_rad": np.asarray(r.limits).tolist(),
                  "limited": np.asarray(r.enforced).tolist(), "wraps": np.asarray(r.wraps).tolist()},
        "model": file_sha256(r.path),
        "start": start,
        "goal": {"pose": _pose(scenario.goal_pose)},
        "obstacles": [o.to_dict() for o in scenario.obstacles],
        "margin": float(scenario.planner.margin_m),
        "self_collision": bool(scenario.self_collision),
        "floor": bool(scenario.floor),
        "planner": planner,
        "version": __version__,
    }


def field_digests(scenario: Scenario) -> dict[str, str]:
    """One sha256 per :data:`INPUT_FIELDS` entry (insertion order = INPUT_FIELDS)."""
    data = scenario_inputs(scenario)
    return {name: sha256_of(data[name]) for name in INPUT_FIELDS}


def scenario_digest(scenario: Scenario) -> str:
    """The one digest of a scenario's inputs (:func:`inputs_digest` of its :func:`field_digests`):
    what campaign headers and audit files record."""
    return inputs_digest(field_digests(scenario))


# ------------------------------------------------------------------ checks
def first_record_difference(record: PlanRecord, scenario: Scenario) -> str | None:
    """The first field of the record itself that differs from the scenario, or None."""
    r = scenario.robot
    spec = record.robot_spec
    # a plan from before robot_spec records the enforced-limits flag, a new one the mode
    if (record.robot_name != r.name or record.dof != r.dof
            or spec.joint_limits not in (r.robot_spec.joint_limits, bool(r.enforced.any()))):
        return "robot"
    obs = [o.to_dict() for o in scenario.obstacles]
    if [o.to_dict() for o in record.obstacles] != obs:
        return "obstacles"
    if record.margin_m != scenario.planner.margin_m:
        return "margin"
    if record.self_collision != scenario.self_collision:
        return "self_collision"
    if record.floor != scenario.floor:
        return "floor"
    g = scenario.goal_pose
    if (np.abs(record.goal_pose.position - g.position).max() > POSE_TOL
            or np.abs(record.goal_pose.rotation - g.rotation).max() > POSE_TOL):
        return "goal pose"
    return None


def check_record(record: PlanRecord, scenario: Scenario, where: str = "plan") -> None:
    """InputError (``MSG_RECORD_DIFFERS``) if the record itself differs from ``scenario``
    (robot, obstacles, margin, flags, goal pose: module docstring, step 2)."""
    field = first_record_difference(record, scenario)
    if field is not None:
        raise InputError(MSG_RECORD_DIFFERS.format(where=where, field=field, scenario=scenario.name))


def check_consistency(record: PlanRecord, scenario: Scenario, where: str = "plan") -> None:
    """The cheap re-checks of what the simulator relies on (module docstring, step 3)."""
    robot = scenario.robot
    ts = record.theta_s
    if record.gamma_g.ndim != 2 or record.gamma_g.shape[1] != robot.dof:
        raise InputError(f"{where}: gamma_g: expected shape (M, {robot.dof}), got {record.gamma_g.shape}")
    if scenario.start_config is not None:
        err = float(np.abs(robot.wrap_delta(ts - scenario.start_config)).max())
        if err > CONFIG_TOL:
            raise InputError(MSG_THETA_S.format(where=where, what=f"off the pinned configuration by {err:.3g} rad"))
    else:
        pos, rot = robot.pose_errors(ts, scenario.start_tool_pose())  # the start pose (no pinned start)
        if pos > POSE_TOL or rot > POSE_TOL:
            what = f"position error {pos:.3g} m, orientation error {rot:.3g} rad"
            raise InputError(MSG_THETA_S.format(where=where, what=what))
    goal = scenario.goal_pose
    starts = np.abs(record.surface_paths[:, 0, :] - ts).max(axis=1)
    for k, err in enumerate(starts):
        if err > CONFIG_TOL:
            raise InputError(MSG_SURFACE_PATH_START.format(where=where, k=k, err=err))
    for k, q in enumerate(record.surface_paths[:, -1, :]):
        pos, rot = robot.pose_errors(q, goal)
        if pos > POSE_TOL or rot > POSE_TOL:
            raise InputError(MSG_SURFACE_PATH_GOAL.format(where=where, k=k, pos=pos, rot=rot))
    for k in (0, len(record.gamma_g) - 1):
        pos, rot = robot.pose_errors(record.gamma_g[k], goal)
        if pos > POSE_TOL or rot > POSE_TOL:
            raise InputError(MSG_GAMMA_GOAL.format(where=where, k=k, pos=pos, rot=rot))
    goal_ex = record.measures.get("goal", {}).get("excursion_rad") if isinstance(record.measures, Mapping) else None
    coincident = set(record.coincident_joints)
    lo, hi = record.gamma_g.min(axis=0), record.gamma_g.max(axis=0)
    for j in record.tolerant_joints:
        i = j - 1
        if goal_ex is not None and i < len(goal_ex) and j not in coincident:
            ex = float(goal_ex[i])
            if not math.isfinite(ex) or ex < CRITICAL_EXCURSION:
                raise InputError(MSG_TOLERANT_EXCURSION.format(where=where, joint=j, ex=ex, crit=CRITICAL_EXCURSION))
        if j not in coincident and not (lo[i] - POSE_TOL <= ts[i] <= hi[i] + POSE_TOL):
            raise InputError(MSG_TOLERANT_HIT.format(where=where, joint=j))
    if scenario.obstacles:
        scene = scenario.scene()
        c = scene.clearance_many(record.nominal_path)
        row = int(np.argmin(c))
        if c[row] < 0:
            raise InputError(MSG_NOMINAL_CONTACT.format(where=where, scenario=scenario.name,
                                                        clearance=float(c[row]), row=row))


def verify_plan(record: PlanRecord, plan_dict: Mapping[str, Any], scenario: Scenario, where: str = "plan",
                force: bool = False) -> list[str]:
    """Check a loaded plan against ``scenario`` (module docstring); return the warnings.

    Raises InputError (one line) on a binding mismatch or content that does not re-certify
    (unless ``force``: then the message is returned as a warning) and always on an
    inconsistent plan.
    """
    warnings: list[str] = []

    def refuse(msg: str) -> None:
        if not force:
            raise InputError(msg)
        warnings.append(msg)

    recorded = plan_dict.get("inputs")
    if not isinstance(recorded, Mapping) or not isinstance(plan_dict.get("inputs_digest"), str):
        refuse(MSG_UNBOUND.format(where=where))
    else:
        mine = field_digests(scenario)
        differing = [k for k in INPUT_FIELDS if recorded.get(k) != mine[k]]
        if differing:
            refuse(MSG_INPUTS_DIFFER.format(where=where, scenario=scenario.name, field=differing[0]))
        elif plan_dict.get("inputs_digest") != inputs_digest(recorded):
            refuse(MSG_CONTENT.format(where=where))
    if plan_dict.get("content_digest") != content_digest(plan_dict) and not any("content" in w for w in warnings):
        refuse(MSG_CONTENT.format(where=where))
    field = first_record_difference(record, scenario)
    if field is not None:
        refuse(MSG_RECORD_DIFFERS.format(where=where, field=field, scenario=scenario.name))
    check_consistency(record, scenario, where)
    why = certification_failure(record, scenario.scene(), scenario.goal_pose, where,
                                world=f"scenario {scenario.name!r}")
    if why is not None:
        refuse(why)
    return warnings


__all__ = ["check_consistency", "check_record", "field_digests", "scenario_digest", "scenario_inputs", "verify_plan",
           "MSG_RECORD_DIFFERS", "POSE_TOL", "CONFIG_TOL"]
