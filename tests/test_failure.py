"""The Failure seam (fttestbed.sim.failure): JSON form and kinds, the draw, and one injection path.

A kind defined only in this file (a lock detected some steps late) is registered and injected
through ``ft.simulate``: a new failure kind needs no change outside its module.
"""

from __future__ import annotations

import dataclasses
import functools
import json
from typing import Any, ClassVar
from collections.abc import Iterator, Mapping

import numpy as np
import pytest

import fttestbed as ft
from fttestbed.experiments import campaign, trials
from fttestbed.resources import SCENARIOS_DIR
from fttestbed.sim import failure as fmod
from fttestbed.sim.failure import (
    FAILURE_KINDS,
    Failure,
    FixedJoint,
    LockedJointFailure,
    draw_failure,
    failure_from_dict,
    register,
    resolve_failure,
)
from fttestbed.sim.simulator import Simulator
from fttestbed.sim.timing import nominal_duration, steps_for
from fttestbed.sim.trial import NOTE_UNDETECTED, simulate

PLANAR = SCENARIOS_DIR / "planar3r_a.toml"


@functools.cache
def _plan():
    return ft.plan(ft.load_scenario(PLANAR))


# ---------------------------------------------------------------- JSON form and kinds
def test_lock_is_a_failure_with_a_kind_and_round_trips():
    f = LockedJointFailure(2, 0.25)
    assert isinstance(f, Failure) and f.kind == "lock" and FAILURE_KINDS["lock"].make is LockedJointFailure
    d = f.to_dict()
    assert d == {"kind": "lock", "joint": 2, "time_s": 0.25}
    assert failure_from_dict(json.loads(json.dumps(d))) == f


def test_records_without_kind_read_as_locks():
    # the failure part of a campaign line and a failure dict written before kinds existed
    old_line = {"scenario": "paper_a", "trial": 3, "seed": 0, "mode": "dynamic", "joint": 5, "time_s": 1.25}
    assert failure_from_dict({k: old_line[k] for k in ("joint", "time_s")}) == LockedJointFailure(5, 1.25)
    assert failure_from_dict({"joint": 1, "time": 0.0}) == LockedJointFailure(1, 0.0)
    # the campaign writes the Failure's JSON form into its lines and reads lines without kind
    t = trials.Trial("paper_a", 0, 3, 0, "dynamic", 5, 1.25)
    rec = trials._base_record(t, "p.toml")
    assert (rec["kind"], rec["joint"], rec["time_s"]) == ("lock", 5, 1.25)
    assert trials._failure(t) == LockedJointFailure(5, 1.25)


@pytest.mark.parametrize("d, message", [
    ({"kind": "melt", "joint": 1, "time": 0.1}, "failure.kind: unknown 'melt'; valid: lock"),
    ({"kind": 3, "joint": 1, "time": 0.1}, "failure.kind: unknown 3; valid: lock"),
    ({"joint": 1}, "failure: needs keys joint and time"),
    ({"joint": 1, "time": 0.1, "speed": 2}, "failure: unknown key 'speed'; valid: kind, joint, time"),
    ({"joint": 0, "time": 0.1}, "failure.joint: expected a 1-based joint number"),
    ({"joint": 1, "time": -1.0}, "failure.time: must be >= 0 [s]"),
])
def test_bad_failure_records_one_line_errors(d, message):
    with pytest.raises(ft.InputError) as err:
        failure_from_dict(d)
    assert str(err.value).startswith(message) and "\n" not in str(err.value)


def test_resolve_failure_accepts_every_form():
    plan = _plan()
    T = nominal_duration(plan)
    f = LockedJointFailure(1, 0.5)
    assert resolve_failure(None, plan, 0, T) is None and resolve_failure("none", plan, 0, T) is None
    assert resolve_failure(f, plan, 0, T) is f
    assert resolve_failure({"kind": "lock", "joint": 1, "time": 0.5}, plan, 0, T) == f
    assert resolve_failure("random", plan, 7, T) == LockedJointFailure.random(plan, 7, T)
    with pytest.raises(ft.InputError, match="failure: unknown 'sometimes'; valid: None, 'none', 'random'"):
        resolve_failure("sometimes", plan, 0, T)
    with pytest.raises(ft.InputError, match="failure: expected None, 'random', a Failure"):
        resolve_failure(3.5, plan, 0, T)


# ---------------------------------------------------------------- the draw
def test_draw_is_joint_then_time_bit_for_bit():
    """The draw's contract (joint first, then time) with the very numbers of numpy's Generator."""
    pool = (1, 3, 5, 6, 7)
    for seed in range(20):
        rng = np.random.default_rng(seed)
        ref = np.random.default_rng(seed)
        f = draw_failure(rng, pool, 2.5)
        joint = pool[int(ref.integers(len(pool)))]
        assert f == LockedJointFailure(joint, float(ref.uniform(0.0, 2.5)))
        assert rng.bit_generator.state == ref.bit_generator.state
    with pytest.raises(ft.InputError, match="failure.kind: unknown 'melt'; valid: lock"):
        draw_failure(np.random.default_rng(0), pool, 1.0, "melt")
    with pytest.raises(ft.SimulationError, match="no tolerant joints"):
        draw_failure(np.random.default_rng(0), (), 1.0)


def test_joint_pools_have_one_home():
    import fttestbed.env as fenv

    assert campaign.JOINT_POOLS is fmod.JOINT_POOLS and fenv.JOINT_POOLS is fmod.JOINT_POOLS
    assert campaign.MODES is ft.sim.MODES == ("dynamic", "kinematic")
    plan = _plan()
    assert fmod.joint_pool(plan, "tolerant") == tuple(plan.tolerant_joints)
    assert fmod.joint_pool(plan, "all") == (1, 2, 3)
    with pytest.raises(ft.InputError, match="joints: unknown 'some'; valid: tolerant, all"):
        fmod.joint_pool(plan, "some")


# ---------------------------------------------------------------- the hooks
def test_lock_hooks_plant_controller_recovery():
    plan = _plan()
    f = LockedJointFailure(2, 0.101)
    with Simulator(plan.scene, sensors=False) as sim:
        dt = sim.dt
        assert f.event_steps(dt) == (steps_for(0.101, dt),)
        d = sim.reset()
        d.qpos[:] = [0.3, -0.7, 1.1]
        f.apply(sim, f.event_steps(dt)[0])
        eq = sim.eq_ids[1]
        assert d.eq_active[eq] == 1 and sum(d.eq_active) == 1
        assert sim.model.eq_data[eq, 0] == pytest.approx(-0.7 - sim.model.qpos0[1], abs=0.0)
    assert f.driven(3).tolist() == [True, False, True]
    assert f.fixed_joint(np.array([0.3, -0.7, 1.1])) == FixedJoint(1, -0.7)


# ---------------------------------------------------------------- a kind defined here
@dataclasses.dataclass(frozen=True)
class LateLock:
    """Test kind: the joint locks at ``time``; the controller learns of it ``delay_steps`` later."""

    kind: ClassVar[str] = "late_lock"
    kinematic: ClassVar[bool] = False
    joint: int
    time: float
    delay_steps: int = 5
    dt: float = 0.002  # the planar 3R's timestep (the onset step is where apply locks)

    def event_steps(self, dt: float) -> tuple[int, ...]:
        k = steps_for(self.time, dt)
        return (k,) if self.delay_steps == 0 else (k, k + self.delay_steps)

    def apply(self, plant: fmod.Plant, step: int) -> None:
        if step == self.event_steps(self.dt)[0]:  # the lock at onset; nothing at the detection
            plant.lock(self.joint - 1, float(plant.data.qpos[self.joint - 1]))

    def driven(self, dof: int) -> np.ndarray:
        return np.arange(dof) != self.joint - 1

    def fixed_joint(self, q: np.ndarray) -> FixedJoint:
        return FixedJoint(self.joint - 1, float(q[self.joint - 1]))

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "joint": self.joint, "time_s": self.time, "delay_steps": self.delay_steps}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> LateLock:
        return cls(d["joint"], d["time_s"], d.get("delay_steps", 5))


@pytest.fixture
def late_lock() -> Iterator[type[LateLock]]:
    register(LateLock.kind, LateLock, LateLock.from_dict)
    try:
        yield LateLock
    finally:
        del FAILURE_KINDS[LateLock.kind]


def test_a_new_kind_plugs_into_simulate(late_lock):
    plan = _plan()
    T = nominal_duration(plan)
    j = plan.tolerant_joints[0]
    f = failure_from_dict({"kind": "late_lock", "joint": j, "time_s": 0.4 * T, "delay_steps": 5})
    assert isinstance(f, LateLock) and isinstance(f, Failure)
    assert fmod.failure_kind("late_lock").make is LateLock
    with Simulator(plan.scene, sensors=False) as sim:
        assert sim.dt == f.dt
        late = simulate(sim, plan, failure=f)
        now = simulate(sim, plan, failure=LateLock(j, 0.4 * T, 0))
        lock = simulate(sim, plan, failure=LockedJointFailure(j, 0.4 * T))
        fresh = simulate(plan.scene, plan, failure=f)
    rec = late.to_dict()["failure"]
    assert rec["kind"] == "late_lock" and rec["delay_steps"] == 5 and rec["joint"] == j
    assert list(rec)[:5] == ["kind", "joint", "time_s", "requested_time_s", "delay_steps"]
    assert late.to_dict() == fresh.to_dict()  # a reused Simulator resumes the run exactly
    # the lock acted at onset: the joint is held from there (drift measured after the detection)
    assert late.failure.max_drift_rad < 1e-3 and late.reached
    assert late.execution_note == NOTE_UNDETECTED.format(steps=5) and not late.execution_certified
    # detected at onset it is the lock, bit for bit (its record names its own kind)
    a, b = now.to_dict(), lock.to_dict()
    assert a["failure"].pop("kind") == "late_lock" and a["failure"].pop("delay_steps") == 0
    b["failure"].pop("kind")
    assert a == b and np.array_equal(now.qpos, lock.qpos)
    with pytest.raises(ft.InputError, match="kind 'late_lock' cannot be executed kinematically"):
        simulate(plan.scene, plan, failure=f, mode="kinematic")
