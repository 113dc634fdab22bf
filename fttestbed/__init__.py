"""fttestbed: a MuJoCo testbed for failure-tolerant path planning of redundant arms.

Data flows one way: scenario -> plan -> simulate -> render. The flat API below is the
public one; the subpackages hold one concept per module. They are layered: a module imports
only its own layer or the ones listed before it (tests/test_imports.py checks this, and
that the module-level import graph has no cycle):

0. the ground floor: ``version``, ``errors``, ``digest``, ``io``, ``resources``;
1. :mod:`fttestbed.kinematics` (robot, pose, angles, Newton step, IK);
2. :mod:`fttestbed.collision` (scene, probe, certification bound);
3. :mod:`fttestbed.planning` (options, manifolds, measures, surface, the plan and its binding);
4. :mod:`fttestbed.scenario` (file format, workspace, random scenarios; holds PlannerOptions);
5. :mod:`fttestbed.sim` (time scaling, failures, controller, simulator, outcome);
6. :mod:`fttestbed.env` (the dm_env task);
7. :mod:`fttestbed.experiments` (campaigns, the audit);
8. :mod:`fttestbed.viz` (renders, plots; reads campaign files);
9. :mod:`fttestbed.cli` (the ``fttestbed`` command), then this package's flat API.
"""

from __future__ import annotations

import os

# Off-screen rendering on CPU: MuJoCo reads MUJOCO_GL when it first creates a GL context.
os.environ.setdefault("MUJOCO_GL", "egl")

from .version import __version__  # noqa: E402

from .errors import (  # noqa: E402
    FTError,
    InputError,
    PlanningError,
    RobotError,
    ScenarioError,
    SimulationError,
    UnreachableError,
)
from .kinematics import Pose, Robot, load_robot  # noqa: E402
from .collision import Scene, Sphere  # noqa: E402
from .planning import (  # noqa: E402
    Plan,
    PlannerOptions,
    SelfMotionManifold,
    ToleranceMeasures,
    plan,
    self_motion_manifolds,
    tolerance_measures,
    trace_manifold,
)
from .scenario import Scenario, load_scenario, random_scenario  # noqa: E402
from .sim import LockedJointFailure, Outcome, Trajectory, simulate, time_parameterize  # noqa: E402
from .viz import plot_failure_surface, render_trajectory  # noqa: E402
from .experiments import AuditResult, audit, run_campaign  # noqa: E402

__all__ = [
    "__version__",
    # errors
    "FTError",
    "InputError",
    "PlanningError",
    "RobotError",
    "ScenarioError",
    "SimulationError",
    "UnreachableError",
    # kinematics and collision
    "Pose",
    "Robot",
    "load_robot",
    "Scene",
    "Sphere",
    # scenarios
    "Scenario",
    "load_scenario",
    "random_scenario",
    # planning
    "PlannerOptions",
    "plan",
    "Plan",
    "SelfMotionManifold",
    "self_motion_manifolds",
    "trace_manifold",
    "ToleranceMeasures",
    "tolerance_measures",
    # simulation
    "simulate",
    "LockedJointFailure",
    "Outcome",
    "Trajectory",
    "time_parameterize",
    # pictures and experiments
    "render_trajectory",
    "plot_failure_surface",
    "run_campaign",
    "audit",
    "AuditResult",
]
