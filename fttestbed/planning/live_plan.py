"""The live plan: a :class:`~.plan_record.PlanRecord` plus the robot and scene it is for.

``Plan`` is what the planner returns and the simulator executes: the record's data (θ_s,
γ_g, the certified failure surface) together with the loaded ``Robot`` and the ``Scene``
rebuilt from the record (obstacles, margin, flags), and the runtime escape on the surface
(``escape_path(joint, q_now)``, :mod:`.escape`). It sits above the record/codec,
:mod:`.binding` and :mod:`.recertify`, so none of those imports it.

``surface_certified`` is never taken from a digest: a plan read from a dict or file
(:meth:`Plan.from_dict`, :meth:`Plan.load`) is re-certified in the scene rebuilt from it and
:meth:`Plan.bound` re-certifies it in the scenario's (:mod:`.recertify`, memoized per
content); only the planner's own plan skips that (it was certified while built).

``Plan.from_record`` loads the record's robot (``robot_spec``) and rebuilds its scene; the
simulator runs a plan loaded with ``--plan`` in the scenario's own robot and scene instead
(``cli.sim.load_or_plan``), never in a world the file describes.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any
from collections.abc import Mapping

import numpy as np

from ..collision.scene import Scene
from ..errors import InputError
from ..kinematics.robot import Robot
from . import binding
from .binding import check_record, field_digests
from .escape import LevelSetWalk, escape_path
from .plan_record import MSG_PLAN_DOF, PlanRecord
from .recertify import certification_failure, scene_digest, world_digest
from .surface import LevelSetTracer

if TYPE_CHECKING:
    from ..scenario.format import Scenario


@dataclass(frozen=True, kw_only=True, eq=False)
class Plan(PlanRecord):
    """A failure-tolerant plan with the live robot and scene: θ_s, γ_g, the certified failure
    surface, and runtime escapes (``escape_path``)."""

    robot: Robot
    scene: Scene
    surface_certified: bool = False
    """The failure surface is known to be certified in ``scene`` with ``margin_m``: a plan made
    by the planner, or one whose content was re-certified in ``scene`` (:mod:`.recertify`).
    Escapes may then skip runtime checks that the surface already implies
    (:func:`~fttestbed.planning.escape.escape_path`); False (the default, e.g. a Plan built by
    hand or run with ``--force``) keeps every check."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.scene.robot is not self.robot or self.robot.name != self.robot_name or self.robot.dof != self.dof:
            raise InputError(f"plan: scene/robot do not match the record (robot {self.robot_name!r}, "
                             f"{self.dof} joints)")

    @classmethod
    def from_record(cls, record: PlanRecord, where: str = "plan", surface_certified: bool = False) -> Plan:
        """The live plan of a record: loads its robot and rebuilds its scene
        (``surface_certified``: see the field)."""
        name = record.robot_name
        robot = record.robot_spec.load()
        if robot.dof != record.dof:
            raise InputError(MSG_PLAN_DOF.format(where=where, robot=name, dof=robot.dof, plan_dof=record.dof))
        scene = Scene(robot, record.obstacles, margin=record.margin_m, self_collision=record.self_collision,
                      floor=record.floor)
        return cls(**{f.name: getattr(record, f.name) for f in fields(PlanRecord)}, robot=robot, scene=scene,
                   surface_certified=bool(surface_certified))

    def bound(self, scenario: Scenario, planner_seed: int | None = None) -> Plan:
        """This plan recording the input digests of ``scenario`` (see binding.py) and the seed.

        InputError (one line) if the plan's record differs from the scenario, or if its content
        does not re-certify in the scenario's scene (skipped when this plan is already
        certified in an equal world, e.g. the planner's plan of ``scenario``)."""
        check_record(self.record, scenario)
        mine = scene_digest(self.scene, self.goal_pose)
        theirs = world_digest(scenario.robot, scenario.obstacles, scenario.planner.margin_m, scenario.self_collision,
                              scenario.floor, scenario.goal_pose)
        if not (self.surface_certified and mine == theirs):
            why = certification_failure(self.record, scenario.scene(), scenario.goal_pose,
                                        world=f"scenario {scenario.name!r}")
            if why is not None:
                raise InputError(why)
        return replace(self, inputs=field_digests(scenario), planner_seed=planner_seed)

    @property
    def record(self) -> PlanRecord:
        """The data of this plan, without robot and scene."""
        return PlanRecord(**{f.name: getattr(self, f.name) for f in fields(PlanRecord)})

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str = "plan", force: bool = False) -> Plan:
        """The live plan of a plan.json dict, its content re-certified in the scene rebuilt from
        it (:func:`~.recertify.certification_failure`, memoized): InputError naming what failed,
        or with ``force`` a plan with ``surface_certified`` False (every runtime check kept)."""
        record = PlanRecord.from_dict(d, where)
        plan = cls.from_record(record, where)
        why = certification_failure(record, plan.scene, record.goal_pose, where)
        if why is not None and not force:
            raise InputError(why)
        return replace(plan, surface_certified=why is None)

    @classmethod
    def load(cls, path: str | Path, force: bool = False) -> Plan:
        """Read and re-certify a plan.json file (see :meth:`from_dict`)."""
        return cls.from_dict(PlanRecord.read_json(path), str(Path(path)), force=force)

    @cached_property
    def tracer(self) -> LevelSetTracer:
        """Level sets of the triangulated surface (built on first use)."""
        return LevelSetTracer(self.surface_paths)

    @cached_property
    def walk(self) -> LevelSetWalk:
        """The tracer's mesh in array form, for fast escapes (built on first use, once per plan)."""
        return LevelSetWalk(self.tracer)

    def escape_path(self, joint: int, q_now: np.ndarray) -> np.ndarray:
        """(N, dof) on-surface path keeping ``joint`` (1-based) at q_now's value, ending on M_g.

        See :func:`fttestbed.planning.escape.escape_path`.
        """
        return escape_path(self, joint, q_now)


def bind_plan(plan: PlanRecord, scenario: Scenario, where: str = "plan", force: bool = False,
              plan_dict: Mapping[str, Any] | None = None) -> tuple[Plan, list[str]]:
    """``plan`` bound to ``scenario``: (the plan in the scenario's robot and scene, warnings).

    The one plan-to-scenario binding (:mod:`.binding` docstring): a plan whose ``plan_dict`` (its
    plan.json; default :meth:`~.plan.PlanRecord.to_dict` when it records input digests) is
    checked by :func:`~.binding.verify_plan`; a plan made in this process by ``ft.plan`` records no
    digests and is checked by its record and :func:`~.binding.check_consistency`. Raises the one-line
    InputError of the CLI (robot mismatch always; other inputs unless ``force``, then returned
    as warnings and the plan's surface counts as not certified).
    """
    robot = scenario.robot
    if plan.robot_name != robot.name or plan.dof != robot.dof:
        raise InputError(binding.MSG_ROBOT.format(where=where, plan_robot=plan.robot_name, plan_dof=plan.dof,
                                          scenario=scenario.name, robot=robot.name, dof=robot.dof))
    live = plan if isinstance(plan, Plan) else None
    record = live.record if live is not None else plan
    if plan_dict is None and record.inputs is None:  # made by ft.plan in this process: no digests
        warnings: list[str] = []
        field = binding.first_record_difference(record, scenario)
        if field is not None:
            msg = binding.MSG_RECORD_DIFFERS.format(where=where, field=field, scenario=scenario.name)
            if not force:
                raise InputError(msg)
            warnings.append(msg)
        binding.check_consistency(record, scenario, where)
        certified = live is not None and live.surface_certified and not warnings
    else:
        warnings = binding.verify_plan(record, record.to_dict() if plan_dict is None else plan_dict, scenario, where,
                               force=force)
        certified = not warnings if plan_dict is not None else (live is not None and live.surface_certified
                                                                and not warnings)
    if live is not None and live.robot is robot and not warnings:
        return live, warnings  # already in the scenario's robot (and an equal scene): keep its caches
    data = {f.name: getattr(record, f.name) for f in fields(PlanRecord)}
    data["robot_spec"] = scenario.robot.robot_spec
    return Plan(**data, robot=robot, scene=scenario.scene(), surface_certified=certified), warnings


__all__ = ["Plan", "bind_plan"]
