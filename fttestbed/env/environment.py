"""``load(scenario, ...)``: a scenario as a ``dm_env.Environment`` with failure injection.

The environment is a ``dm_control.rl.control.Environment`` whose physics
(:class:`~fttestbed.env.task.FailurePhysics`) wraps the MjData of the scenario's simulation
model built by :mod:`fttestbed.sim` (the model ``ft.simulate`` runs, the environment's own
instance of it) and whose task is :class:`~fttestbed.env.task.FailureTask`. Each episode's
failure is a :class:`~fttestbed.sim.failure.Failure`: fixed, none, or drawn at every reset
with the environment's seeded Generator by :func:`~fttestbed.sim.failure.draw_failure` from a
pool of :data:`~fttestbed.sim.failure.JOINT_POOLS` (the draw of the library, the CLI and
campaigns). The scenario is planned once, at load (``ft.plan(scenario)``), unless a plan is
passed: then it is bound to the scenario as the CLI's ``--plan`` is
(:func:`~fttestbed.planning.live_plan.bind_plan`), and episodes are judged against the
scenario's goal among its obstacles.
"""

from __future__ import annotations

import math
import numbers
from pathlib import Path
from typing import Any
from collections.abc import Callable

import numpy as np
from dm_control.mujoco import wrapper
from dm_control.rl import control

from ..errors import InputError
from ..planning.live_plan import bind_plan
from ..planning.plan_record import PlanRecord
from ..sim.failure import JOINT_POOLS, Failure, draw_failure, joint_pool
from ..sim.trial import SETTLE_TIME_S
from ..sim.simulator import Simulator
from ..sim.timing import nominal_duration
from .task import ACTIONS, FailurePhysics, FailureTask

#: Default time limit = this factor x (nominal duration + settle time) [s].
TIME_LIMIT_FACTOR = 3.0

ERR_FAILURE = ("failure: expected 'random', None or a Failure (e.g. a LockedJointFailure), got {value!r}")
ERR_FAILURE_JOINT = "failure.joint: {joint} is not a joint of {robot!r}; valid: 1..{dof}"
ERR_JOINTS = "joints: unknown {value!r}; valid: " + ", ".join(JOINT_POOLS)
ERR_ACTION = "action: unknown {value!r}; valid: " + ", ".join(ACTIONS)
ERR_NO_TOLERANT = ("joints: the plan has no tolerant joints to draw a random failure from; "
                   "valid: joints='all' or failure=None / a Failure")
ERR_CONTROL_TIMESTEP = ("control_timestep: {value!r} s is not a positive multiple of the physics "
                        "timestep {dt:g} s")
ERR_TIME_LIMIT = "time_limit: expected None or a finite number of seconds > 0, got {value!r}"
ERR_SEED = "seed: expected None, an int or a numpy.random.Generator, got {value!r}"
ERR_SCENARIO = "scenario: expected a scenario file path or a fttestbed.Scenario, got {type}"
ERR_FORCE = "force: expected True or False, got {value!r}"
ERR_PLAN_TYPE = "plan: expected a fttestbed.Plan of the scenario (ft.plan or Plan.load), got {type}"


def _positive(value: Any) -> bool:
    return (not isinstance(value, bool) and isinstance(value, numbers.Real) and math.isfinite(float(value))
            and float(value) > 0)


def load(
    scenario: Any,
    *,
    failure: Failure | str | None = "random",
    joints: str = "tolerant",
    action: str = "torque",
    control_timestep: float = 0.01,
    time_limit: float | None = None,
    seed: int | np.random.Generator | None = None,
    plan: Any = None,
    force: bool = False,
) -> control.Environment:
    """A ``dm_env.Environment`` of ``scenario`` where each episode is one failure trial.

    Args:
      scenario: a scenario TOML path or a :class:`fttestbed.Scenario`.
      failure: ``"random"`` (at every reset a joint from ``joints`` and a time uniform over
        the nominal duration, drawn with the environment's RNG: joint first, then time),
        ``None`` (no failure), or a :class:`~fttestbed.sim.failure.Failure` (e.g. a
        :class:`fttestbed.LockedJointFailure`) used in every episode.
      joints: the random failure's pool: ``"tolerant"`` (``plan.tolerant_joints``) or ``"all"``.
      action: ``"torque"`` [N m] or ``"position"`` targets [rad] (see :mod:`fttestbed.env.task`).
      control_timestep: agent step [s], a multiple of the model's timestep (2 ms for the PA-10).
      time_limit: episode length [s]; default TIME_LIMIT_FACTOR x (nominal duration + 0.5 s).
      seed: seed or Generator of the failure draws (no global seeding).
      plan: a plan of ``scenario`` (default: ``ft.plan(scenario)``, planned once here), bound
        to it by :func:`~fttestbed.planning.live_plan.bind_plan` (the CLI's ``--plan`` binding): a
        plan made for other inputs is refused with its one-line InputError unless ``force``.
      force: run a plan made for other inputs (the CLI's ``--force``); the episode is still
        judged against the scenario's goal and among its obstacles.

    Returns:
      a ``dm_control.rl.control.Environment``; ``env.task`` is the FailureTask (its ``plan``,
      this episode's ``failure``, ``contact_steps``, ``termination``), ``env.physics`` renders
      with ``physics.render(height, width, camera_id)`` (EGL off-screen).
    """
    from ..scenario import Scenario, load_scenario

    if isinstance(scenario, (str, Path)):
        scenario = load_scenario(scenario)
    elif not isinstance(scenario, Scenario):
        raise InputError(ERR_SCENARIO.format(type=type(scenario).__name__))
    if joints not in JOINT_POOLS:
        raise InputError(ERR_JOINTS.format(value=joints))
    if action not in ACTIONS:
        raise InputError(ERR_ACTION.format(value=action))
    if time_limit is not None and not _positive(time_limit):
        raise InputError(ERR_TIME_LIMIT.format(value=time_limit))
    if seed is not None and not isinstance(seed, np.random.Generator) and \
            (isinstance(seed, bool) or not isinstance(seed, numbers.Integral)):
        raise InputError(ERR_SEED.format(value=seed))
    if not isinstance(force, bool):
        raise InputError(ERR_FORCE.format(value=force))
    if not (failure is None or isinstance(failure, Failure) or (isinstance(failure, str) and failure == "random")):
        raise InputError(ERR_FAILURE.format(value=failure))
    robot = scenario.robot
    if isinstance(failure, Failure) and not 1 <= failure.joint <= robot.dof:
        raise InputError(ERR_FAILURE_JOINT.format(joint=failure.joint, robot=robot.name, dof=robot.dof))
    if plan is None:
        from ..planning import plan as make_plan

        plan = make_plan(scenario)
    elif not isinstance(plan, PlanRecord):
        raise InputError(ERR_PLAN_TYPE.format(type=type(plan).__name__))
    else:
        plan = bind_plan(plan, scenario, "plan", force=force)[0]
    # ft.simulate's Simulator, with the scene's geomdist sensors kept: they feed the clearance
    # observation and change nothing in the dynamics (tests/test_env.py: identical trials)
    sim = Simulator(plan.scene, sensors=True)
    dt = float(sim.model.opt.timestep)
    if not _positive(control_timestep) or float(control_timestep) < dt * (1 - 1e-9) or \
            abs(control_timestep / dt - round(control_timestep / dt)) > 1e-6:
        raise InputError(ERR_CONTROL_TIMESTEP.format(value=control_timestep, dt=dt))
    duration = nominal_duration(plan)
    if time_limit is None:
        time_limit = TIME_LIMIT_FACTOR * (duration + SETTLE_TIME_S)
    rng = np.random.default_rng(seed)
    failures = _failure_source(failure, joints, plan, robot.dof, duration, rng)
    task = FailureTask(plan, sim, failures, action, float(control_timestep), float(time_limit),
                       goal=scenario.goal_pose)
    physics = FailurePhysics(wrapper.MjData(sim.data))
    physics._hooks = task
    return control.Environment(physics, task, time_limit=float(time_limit),
                               n_sub_steps=int(round(control_timestep / dt)), legacy_step=True)


def _failure_source(failure: Any, joints: str, plan: Any, dof: int, duration: float,
                    rng: np.random.Generator) -> Callable[[], Failure | None]:
    if failure is None or isinstance(failure, Failure):
        return lambda: failure
    pool = joint_pool(plan, joints)
    if not pool:
        raise InputError(ERR_NO_TOLERANT)

    return lambda: draw_failure(rng, pool, duration)


__all__ = ["load", "JOINT_POOLS", "TIME_LIMIT_FACTOR"]  # JOINT_POOLS: re-exported from sim.failure
