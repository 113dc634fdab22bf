"""The nominal phase of a dynamic trial is certified at run time (sim.trial, Certified execution).

Every reference row of the phase before the lock (or of the whole nominal motion and settle
without a failure) must keep ``tracking_margin_m`` from the obstacles: its clearance minus half
the largest row step. The cheap test bounds each reference row by its executed row's clearance
minus the ``joint_distance`` between them; when that bound is too weak the rows' exact clearances
decide. The close cases put one more sphere into the plan's scene, sized so that the nominal
reference's smallest clearance is a chosen value (sphere-capsule distances are exact, so the
radius sets it to rounding).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import fttestbed as ft
from fttestbed.resources import SCENARIOS_DIR
from fttestbed.sim import LockedJointFailure, nominal_duration, steps_for
from fttestbed.sim.simulator import Simulator

import fttestbed.sim.trial as SIM  # noqa: E402  (the trial module: its private helpers are under test)


@pytest.fixture(scope="module")
def plan_a():
    return ft.plan(ft.load_scenario(SCENARIOS_DIR / "paper_a.toml"))


@pytest.fixture(scope="module")
def reference(plan_a):
    """(rows (n, dof) [rad] of the nominal motion + settle reference, timestep [s])."""
    with Simulator(plan_a.scene, sensors=False) as sim:
        traj = sim.nominal_trajectory(plan_a)
        dt = float(sim.model.opt.timestep)
    n = steps_for(traj.duration, dt) + steps_for(SIM.SETTLE_TIME_S, dt)
    return traj.sample_steps(dt, n)[0], dt


def _largest_step(robot, rows):
    return float(robot.joint_distance(rows[1:], rows[:-1]).max())


def _scene_with_sphere(plan, rows, clearance, near):
    """The plan's scene plus a sphere beside the tool at reference row ``near``, sized so that
    the smallest clearance over ``rows`` is ``clearance`` [m]."""
    p = plan.robot.forward(rows[near]).position
    out = np.array([p[0], p[1], 0.0]) / np.hypot(p[0], p[1])
    center = tuple(float(x) for x in p + 0.15 * out)

    def scene(radius):
        obstacles = (*plan.scene.obstacles, ft.Sphere(center, radius))
        return ft.Scene(plan.robot, obstacles, margin=plan.scene.margin)

    r = 0.05
    r += float(scene(r).clearance_many(rows).min()) - clearance
    s = scene(r)
    assert float(s.clearance_many(rows).min()) == pytest.approx(clearance, abs=1e-12)
    return s


def _same(a, b):
    assert json.dumps(a.to_dict(timing=False)) == json.dumps(b.to_dict(timing=False))
    assert a.qpos.tobytes() == b.qpos.tobytes() and a.final_qpos.tobytes() == b.final_qpos.tobytes()


def _spy(monkeypatch):
    """Record the exact fallback's calls (``_NominalReference.min_clearance``): (rows, whether
    the clearances were evaluated by this call)."""
    calls = []
    exact = SIM._NominalReference.min_clearance

    def counted(self, k):
        calls.append((k, self._low is None))
        return exact(self, k)

    monkeypatch.setattr(SIM._NominalReference, "min_clearance", counted)
    return calls


def test_clear_nominal_is_certified_by_the_cheap_bound(plan_a, reference, monkeypatch):
    rows, dt = reference
    calls = _spy(monkeypatch)
    T = nominal_duration(plan_a)
    with Simulator(plan_a.scene, sensors=False) as sim:
        for f in (None, LockedJointFailure(plan_a.tolerant_joints[0], 0.6 * T)):
            out = ft.simulate(sim, plan_a, failure=f)
            assert out.execution_certified and out.execution_note is None
            assert 0.0 < out.tracking_margin_m < out.certified_margin_m
    # paper_a's nominal stays > 0.3 m from its obstacles: the executed rows decide, no exact evaluation
    assert float(plan_a.scene.clearance_many(rows).min()) > 0.3
    assert calls == []


def test_nominal_within_the_tracking_margin_is_not_certified(plan_a, reference):
    rows, dt = reference
    step = _largest_step(plan_a.robot, rows)
    healthy = ft.simulate(plan_a.scene, plan_a)  # the no-failure tracking margin (scene-independent)
    margin = healthy.tracking_margin_m
    want = 0.5 * margin  # reference clearance minus half a step: less than the tracking margin
    scene = _scene_with_sphere(plan_a, rows, want + 0.5 * step, near=len(rows) // 4)
    out = ft.simulate(scene, plan_a)
    assert out.tracking_margin_m == margin and margin <= out.certified_margin_m
    assert not out.execution_certified
    assert out.execution_note == SIM.NOTE_NOMINAL_CLEARANCE.format(clearance=want, margin=margin)
    assert out.min_clearance_m > 0.0 and out.obstacle_contact_steps == 0  # no contact: the margin is what fails
    # the same with a lock after the close row (the nominal run simulated once, resumed at the lock)
    T = nominal_duration(plan_a)
    f = LockedJointFailure(plan_a.tolerant_joints[0], 0.8 * T)
    L = steps_for(f.time, dt)
    step = _largest_step(plan_a.robot, rows[:L])
    scene = _scene_with_sphere(plan_a, rows[:L], want + 0.5 * step, near=len(rows) // 4)
    with Simulator(scene, sensors=False) as sim:
        locked = ft.simulate(sim, plan_a, failure=f)
        _same(locked, ft.simulate(sim, plan_a, failure=f))
    _same(locked, ft.simulate(scene, plan_a, failure=f))  # fresh Simulator
    assert locked.failure.recovery == "escape_path" and locked.saturated_steps == 0
    assert locked.tracking_margin_m >= margin
    assert not locked.execution_certified
    assert locked.execution_note == SIM.NOTE_NOMINAL_CLEARANCE.format(
        clearance=want, margin=locked.tracking_margin_m)
    # kinematic trials execute the rows exactly (tracking margin 0): still certified
    kin = ft.simulate(scene, plan_a, failure=f, mode="kinematic")
    assert kin.tracking_margin_m == 0.0 and kin.execution_certified


def test_exact_clearances_certify_when_the_cheap_bound_fails(plan_a, reference, monkeypatch):
    rows, dt = reference
    step = _largest_step(plan_a.robot, rows)
    margin = ft.simulate(plan_a.scene, plan_a).tracking_margin_m
    slack = 1e-6  # [m] the exact clearance keeps the margin by this; the executed rows' bound cannot
    scene = _scene_with_sphere(plan_a, rows, margin + 0.5 * step + slack, near=len(rows) // 4)
    calls = _spy(monkeypatch)
    with Simulator(scene, sensors=False) as sim:
        out = ft.simulate(sim, plan_a)
        _same(out, ft.simulate(sim, plan_a))
    _same(out, ft.simulate(scene, plan_a))  # fresh Simulator
    # the cheap bound failed in each trial and the exact rows decided, evaluated once per Simulator
    assert calls == [(len(rows), True), (len(rows), False), (len(rows), True)]
    assert out.tracking_margin_m == margin
    assert out.execution_certified and out.execution_note is None
    # and a hair closer is not certified: the exact test is the one deciding
    closer = _scene_with_sphere(plan_a, rows, margin + 0.5 * step - slack, near=len(rows) // 4)
    out = ft.simulate(closer, plan_a)
    assert not out.execution_certified
    assert out.execution_note == SIM.NOTE_NOMINAL_CLEARANCE.format(clearance=margin - slack, margin=margin)
