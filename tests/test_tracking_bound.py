"""The controller's tracking-error bound (fttestbed.sim.controller.tracking_error_bound) holds.

Every dynamic outcome states ``tracking_error_bound_rad`` next to the measured
``max_tracking_error_rad``; over random tolerant-joint failures on the bundled scenarios the
measured error must not exceed the bound in any trial (saturated or not: the bound carries a
saturation term), a saturated or uncovered trial must not claim ``execution_certified``, and
an uncertified trial says why (``execution_note``). The long campaign runs with ``-m campaign``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from fttestbed.planning.planner import plan as make_plan
from fttestbed.scenario.format import load_scenario
from fttestbed.sim.controller import (
    ASSUMPTION_DRIFT,
    ASSUMPTION_SATURATION,
    BRAKE_GAIN,
    BRAKE_SAFETY,
    REFERENCE_ROUNDING_RAD,
    SATURATION_SAFETY,
    ArmModel,
    PhaseTracking,
    RecoveryTracking,
    discretization_error_bound,
    make_controller,
)
from fttestbed.sim.failure import LockedJointFailure
from fttestbed.sim.trial import simulate
from fttestbed.sim.simulator import Simulator

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
NAMES = ["paper_a", "paper_b", "paper_c", "planar3r_a"]
SEED = 424242


@pytest.fixture(scope="module")
def plans():
    return {n: (SCENARIOS / f"{n}.toml", make_plan(load_scenario(SCENARIOS / f"{n}.toml"))) for n in NAMES}


def _check(path, plan, sim, f):
    out = simulate(sim, plan, failure=f, mode="dynamic")
    why = f"fttestbed simulate {path} --fail-joint {f.joint} --fail-time {f.time!r}"
    b, e = out.tracking_error_bound_rad, out.max_tracking_error_rad
    assert 0.0 < e and math.isfinite(b), why
    assert out.tracking_margin_m >= b * plan.robot.lipschitz.min()  # sum_i R_i b_i >= R_min max_i b_i
    assert e <= b, f"measured {e:.4g} rad > bound {b:.4g} rad; {why}"  # saturated or not
    if out.saturated_steps or out.tracking_margin_m > out.certified_margin_m:
        assert not out.execution_certified, why
    assert out.execution_certified == (out.execution_note is None), why
    f = out.failure
    if f is not None and f.recovery == "escape_path":
        assert f.blend_duration_s >= 0.0 and (f.blend_duration_s == 0.0 or f.blend_accel_rad_s2 > 0.0), why
    return out


def _campaign(plans, name, trials, seed):
    path, plan = plans[name]
    rng = np.random.default_rng([seed, NAMES.index(name)])
    with Simulator(plan.scene) as sim:
        return [_check(path, plan, sim, LockedJointFailure.random(plan, rng)) for _ in range(trials)]


@pytest.mark.parametrize("name", NAMES)
def test_measured_tracking_error_within_bound(plans, name):
    outs = _campaign(plans, name, 12, SEED)
    # the bound is not vacuous: within 3x of the worst measured error
    worst = max(o.max_tracking_error_rad / o.tracking_error_bound_rad for o in outs)
    assert worst > 1 / 3
    # the blended escape start keeps the torques within the motors' limits and the margin covered
    assert sum(o.saturated_steps for o in outs) == 0
    assert all(o.execution_certified for o in outs), [o.execution_note for o in outs]


def test_bound_without_failure_and_kinematic(plans, monkeypatch):
    path, plan = plans["paper_a"]
    out = simulate(plan.scene, plan, failure=None)
    disc = discretization_error_bound(2.0, out.timestep_s, 50.0)
    # the PA-10's damping (2 N m s, implicitfast) adds the implicit step's term (docs/controller_bound.md)
    assert float(disc) < out.tracking_error_bound_rad < 1.5 * float(disc)
    assert 0.0 < out.max_tracking_error_rad <= out.tracking_error_bound_rad
    assert out.tracking_margin_m <= out.tracking_error_bound_rad * plan.robot.lipschitz.sum()
    assert out.execution_certified
    # without that term the bound is the discretization term alone
    from fttestbed.sim import controller

    init = controller.ArmModel.__init__

    def explicit_damping(self, model, *, plant_equal):
        init(self, model, plant_equal=plant_equal)
        self.implicit_damping = np.zeros_like(self.implicit_damping)

    monkeypatch.setattr(controller.ArmModel, "__init__", explicit_damping)
    out = simulate(plan.scene, plan, failure=None)
    assert out.tracking_error_bound_rad == pytest.approx(float(disc))
    assert out.tracking_margin_m == pytest.approx(float(disc) * plan.robot.lipschitz.sum())
    monkeypatch.undo()
    k = simulate(plan.scene, plan, failure=LockedJointFailure(3, 0.5), mode="kinematic")
    assert k.max_tracking_error_rad == k.tracking_error_bound_rad == k.tracking_margin_m == 0.0
    assert k.execution_certified


def test_blend_profile_and_discrete_reference():
    from fttestbed.sim.controller import blend_profile, discrete_reference

    tau, dt = 0.2, 1e-4
    t = np.arange(0.0, 0.3, dt)
    phi, dphi, ddphi = blend_profile(t, tau)
    assert phi[0] == 0.0 and dphi[0] == 1.0 and abs(ddphi[0] + 6.0 / tau) < 1e-12
    assert np.abs(np.gradient(phi, dt) - dphi)[2:-2].max() < 1e-3
    assert np.abs(ddphi).max() <= 6.0 / tau + 1e-12 and phi.max() <= 27 * tau / 256 + 1e-12
    assert np.all(phi[t >= tau] == 0.0) and np.all(dphi[t >= tau] == 0.0)
    # semi-implicit Euler driven by the discrete reference reproduces the samples exactly
    Q = np.stack([np.sin(3 * t), t * t], axis=1)
    V, A = discrete_reference(Q, np.array([3.0, 0.0]), dt)
    q, v = Q[0].copy(), V[0].copy()
    for k in range(len(t) - 1):
        v += dt * A[k]
        q += dt * v
        assert np.abs(q - Q[k + 1]).max() < 1e-9


def test_bound_formula(plans):
    """ComputedTorqueController.tracking_bound composes the documented terms (docs/controller_bound.md)."""
    plan = plans["paper_a"][1]
    with Simulator(plan.scene, sensors=False) as sim:
        c = make_controller(sim.model, 50.0)
    dof, dt = plan.dof, 0.002
    amax = np.full(dof, 2.0)
    disc = discretization_error_bound(amax, dt, 50.0)
    assert np.allclose(disc, (1.0 + 3.0 / math.e) * 2.0 * dt / 50.0)
    q0 = np.asarray(plan.theta_s, dtype=float)
    plain = c.tracking_bound(amax, dt, PhaseTracking(None, q0), None)
    assert np.array_equal(plain.per_joint, disc) and ASSUMPTION_DRIFT not in plain.assumptions
    coupling = np.linspace(-0.5, 0.5, dof)
    coupling[2] = 0.0
    drift = 4e-4
    M = c.arm.mass_matrix(q0)
    rec = c.tracking_bound(amax, dt, PhaseTracking(None, q0), RecoveryTracking(2, drift, coupling, M, None))
    want = np.maximum(disc, BRAKE_SAFETY * BRAKE_GAIN * np.abs(coupling) * drift + REFERENCE_ROUNDING_RAD)
    want[2] = max(disc[2], drift)
    assert np.allclose(rec.per_joint, want, rtol=0, atol=1e-15) and ASSUMPTION_DRIFT in rec.assumptions
    clipped = np.zeros(dof)
    clipped[0] = 5.0
    sat = c.tracking_bound(amax, dt, PhaseTracking(clipped, q0), None)
    term = SATURATION_SAFETY * np.abs(np.linalg.inv(M)) @ clipped / 50.0 ** 2
    assert np.allclose(sat.per_joint, disc + term, rtol=1e-12) and ASSUMPTION_SATURATION in sat.assumptions
    assert isinstance(c.arm, ArmModel)
    # the critically damped impulse response t exp(-wn t) peaks at 1 / (e wn) (the 2/(e wn) of int |h'|)
    t = np.linspace(0.0, 1.0, 100001)
    assert np.abs(1.0 * t * np.exp(-50.0 * t)).max() == pytest.approx(1.0 / (math.e * 50.0), rel=1e-6)


@pytest.mark.campaign
@pytest.mark.parametrize("name", NAMES)
def test_long_campaign_within_bound(plans, name):
    outs = _campaign(plans, name, 500, SEED + 1)
    assert sum(o.execution_certified for o in outs) >= 0.99 * len(outs)
