"""A reused Simulator skips re-checking only what cannot have changed; kinematic records stay exact.

simulate() on a Simulator remembers a frozen Plan it validated (its nominal path, theta_s and their
start gap); these tests change each of those through every route left open (another Plan object,
arrays made writeable again, a mutable duck-typed plan) and require the one-line error each time.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import fttestbed as ft
from fttestbed.resources import SCENARIOS_DIR
from fttestbed.sim import LockedJointFailure, nominal_duration
from fttestbed.sim.simulator import Simulator

import fttestbed.sim.trial as SIM  # noqa: E402  (the trial module: its private helpers are under test)
MSG_START = "plan.nominal_path: does not start at plan.theta_s"


@pytest.fixture(scope="module")
def plan_a():
    return ft.plan(ft.load_scenario(SCENARIOS_DIR / "paper_a.toml"))


class _Mutable:
    """A duck-typed plan: ``plan_a``'s attributes, ``theta_s`` its own (and settable)."""

    def __init__(self, plan):
        self._plan = plan
        self.theta_s = np.array(plan.theta_s)

    def __getattr__(self, name):
        return getattr(self._plan, name)


def _same(a, b) -> None:
    assert json.dumps(a.to_dict()) == json.dumps(b.to_dict())
    assert a.qpos.tobytes() == b.qpos.tobytes() and a.time.tobytes() == b.time.tobytes()
    assert a.final_qpos.tobytes() == b.final_qpos.tobytes()


def test_reused_simulator_rechecks_what_can_change(plan_a):
    T = nominal_duration(plan_a)
    f = LockedJointFailure(plan_a.tolerant_joints[0], 0.3 * T)
    with Simulator(plan_a.scene, sensors=False) as sim:
        first = ft.simulate(sim, plan_a, failure=f, mode="kinematic")
        again = ft.simulate(sim, plan_a, failure=f, mode="kinematic")  # checks remembered
        _same(first, again)
        _same(first, ft.simulate(plan_a.scene, plan_a, failure=f, mode="kinematic"))  # fresh
        # another Plan object with the same nominal path (the memo is not reset) is checked
        moved = dataclasses.replace(plan_a, theta_s=plan_a.theta_s + 0.01)
        with pytest.raises(ft.SimulationError, match=MSG_START):
            ft.simulate(sim, moved, failure=f, mode="kinematic")
        # the same object after its array was made writeable and changed is checked again
        copy = dataclasses.replace(plan_a)
        _same(first, ft.simulate(sim, copy, failure=f, mode="kinematic"))
        copy.theta_s.flags.writeable = True
        copy.theta_s[0] += 0.01
        with pytest.raises(ft.SimulationError, match=MSG_START):
            ft.simulate(sim, copy, failure=f, mode="kinematic")
        # a mutable duck-typed plan is checked on every trial
        duck = _Mutable(plan_a)
        _same(first, ft.simulate(sim, duck, failure=f, mode="kinematic"))
        duck.theta_s = plan_a.theta_s + 0.01
        with pytest.raises(ft.SimulationError, match=MSG_START):
            ft.simulate(sim, duck, failure=f, mode="kinematic")
        # other limits: a new nominal trajectory, checked, and the outcome of a fresh Simulator
        slow = ft.simulate(sim, plan_a, failure=f, mode="kinematic", vmax=0.5)
        _same(slow, ft.simulate(plan_a.scene, plan_a, failure=f, mode="kinematic", vmax=0.5))
        assert slow.nominal_duration_s > first.nominal_duration_s
        _same(first, ft.simulate(sim, plan_a, failure=f, mode="kinematic"))


def test_recorded_rows_are_every_stride_th_step():
    """_recorded picks rows 0, s, 2s, ... of the stacked pieces and held rows, then the final
    point: the same bytes as stacking everything and indexing."""
    rng = np.random.default_rng(7)
    for _ in range(500):
        dof, stride, held = int(rng.integers(1, 8)), int(rng.integers(1, 9)), int(rng.integers(0, 40))
        pieces = tuple(rng.standard_normal((int(rng.integers(0, 30)), dof)) for _ in range(int(rng.integers(1, 4))))
        final = rng.standard_normal(dof)
        Q = np.vstack([*pieces, np.broadcast_to(final, (held, dof))])
        want = np.vstack([Q[np.arange(0, len(Q), stride)], final[None]])
        got = SIM._recorded(pieces, final, stride, len(range(0, len(Q), stride)))
        assert got.shape == want.shape and got.tobytes() == want.tobytes()


def test_to_dict_without_final_qpos_is_the_same_record_less_that_key(plan_a):
    out = ft.simulate(plan_a.scene, plan_a, failure=LockedJointFailure(plan_a.tolerant_joints[-1], 0.1),
                      mode="kinematic")
    for timing in (False, True):
        full = out.to_dict(timing=timing)
        full.pop("final_qpos")
        short = out.to_dict(timing=timing, final_qpos=False)
        assert list(short) == list(full) and json.dumps(short) == json.dumps(full)
