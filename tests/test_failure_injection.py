"""Randomized failure-injection regression tests: plans executed in MuJoCo dynamics.

Every tolerant-joint lock (at t = 0, at the end of the motion, and at random times) must
reach the goal with zero obstacle-contact steps and a locked-joint drift < 1e-3 rad; PA-10
joint-4 locks (the critical joint) must miss the goal. Failing trials print the CLI command
that replays them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fttestbed.planning.planner import plan as make_plan
from fttestbed.scenario.format import load_scenario
from fttestbed.sim.failure import LockedJointFailure
from fttestbed.sim.timing import nominal_duration
from fttestbed.sim.trial import simulate

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
PAPER = ["paper_a", "paper_b", "paper_c"]
RANDOM_TRIALS = 8
SEED = 20261214
DRIFT_TOL = 1e-3


@pytest.fixture(scope="module")
def plans():
    out = {}
    for name in PAPER + ["planar3r_a"]:
        path = SCENARIOS / f"{name}.toml"
        out[name] = (path, make_plan(load_scenario(path)))
    return out


def _replay(path: Path, f: LockedJointFailure, mode: str = "dynamic") -> str:
    return f"fttestbed simulate {path} --fail-joint {f.joint} --fail-time {f.time!r} --mode {mode}"


def _failures(plan, rng: np.random.Generator) -> list[LockedJointFailure]:
    T = nominal_duration(plan)
    out = []
    for j in plan.tolerant_joints:
        out += [LockedJointFailure(j, 0.0), LockedJointFailure(j, T)]
    for _ in range(RANDOM_TRIALS):
        out.append(LockedJointFailure.random(plan, rng, T))
    return out


@pytest.mark.parametrize("name", PAPER + ["planar3r_a"])
def test_tolerant_failures_reach_goal_without_contact(plans, name):
    path, plan = plans[name]
    rng = np.random.default_rng([SEED, PAPER.index(name) if name in PAPER else 9])
    for f in _failures(plan, rng):
        out = simulate(plan.scene, plan, failure=f, mode="dynamic")
        why = f"replay: {_replay(path, f)}"
        assert out.reached, f"goal missed (pos {out.position_error_m:.2e} m); {why}"
        assert out.obstacle_contact_steps == 0, f"{out.obstacle_contact_steps} contact steps; {why}"
        assert out.min_clearance_m > 0.0, why
        assert out.failure.max_drift_rad < DRIFT_TOL, f"drift {out.failure.max_drift_rad:.2e}; {why}"
        assert out.expected_tolerant


@pytest.mark.parametrize("name", PAPER)
def test_no_failure_reaches_goal(plans, name):
    path, plan = plans[name]
    for mode in ("dynamic", "kinematic"):
        out = simulate(plan.scene, plan, failure=None, mode=mode)
        assert out.reached and out.obstacle_contact_steps == 0, f"{mode}: fttestbed simulate {path} --fail-joint none"
        assert out.position_error_m < 2e-3


@pytest.mark.parametrize("name", PAPER)
def test_joint4_lock_misses_goal(plans, name):
    """Negative control: the PA-10 is intolerant to a joint-4 failure (paper eq. 14)."""
    path, plan = plans[name]
    assert 4 in plan.critical_joints and 4 not in plan.tolerant_joints
    T = nominal_duration(plan)
    for t in (0.0, 0.3 * T, 0.6 * T):
        f = LockedJointFailure(4, t)
        out = simulate(plan.scene, plan, failure=f, mode="dynamic")
        assert not out.expected_tolerant
        assert not out.reached, f"joint-4 lock reached the goal?; replay: {_replay(path, f)}"
        assert out.position_error_m > 5e-3


@pytest.mark.parametrize("name", PAPER)
def test_kinematic_mode_agrees(plans, name):
    path, plan = plans[name]
    rng = np.random.default_rng([SEED, 77])
    for _ in range(4):
        f = LockedJointFailure.random(plan, rng)
        d = simulate(plan.scene, plan, failure=f, mode="dynamic")
        k = simulate(plan.scene, plan, failure=f, mode="kinematic")
        assert d.reached and k.reached, _replay(path, f)
        assert k.obstacle_contact_steps == 0 and d.obstacle_contact_steps == 0


@pytest.mark.campaign
@pytest.mark.parametrize("name", PAPER)
def test_long_campaign(plans, name):
    path, plan = plans[name]
    rng = np.random.default_rng([SEED, 1000])
    for _ in range(200):
        f = LockedJointFailure.random(plan, rng)
        out = simulate(plan.scene, plan, failure=f, mode="dynamic")
        assert out.reached and out.obstacle_contact_steps == 0, _replay(path, f)
