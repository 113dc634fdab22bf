"""The Controller seam (fttestbed.sim.controller): one factory, a model of its own, no side effects.

The controller's model of the arm (ArmModel) is a separate MjModel/MjData from the simulated
plant's; while it is a copy, reading the plant's ``mj_step1`` quantities is exact, and a model
that differs from the plant changes the torque (what issue 21's plant/model mismatch needs).
"""

from __future__ import annotations

import copy
import functools

import mujoco
import numpy as np
import pytest

import fttestbed as ft
from fttestbed.resources import SCENARIOS_DIR
from fttestbed.sim.controller import (
    ArmModel,
    ComputedTorqueController,
    Controller,
    blend_accel,
    make_controller,
)
from fttestbed.sim.failure import LockedJointFailure
from fttestbed.sim.reference import ReferenceContext, post_lock_reference
from fttestbed.sim.simulator import Simulator

PA10 = SCENARIOS_DIR / "paper_a.toml"


@functools.cache
def _plan():
    return ft.plan(ft.load_scenario(PA10))


def _stepped(sim: Simulator, q: np.ndarray, v: np.ndarray) -> mujoco.MjData:
    d = sim.reset()
    d.qpos[:] = q
    d.qvel[:] = v
    mujoco.mj_step1(sim.model, d)
    return d


def test_model_is_its_own_object_and_a_copy():
    plan = _plan()
    with Simulator(plan.scene, sensors=False) as sim:
        c = make_controller(sim.model, 50.0)
        controller: Controller = c  # the protocol (checked by mypy)
        assert isinstance(c, ComputedTorqueController) and controller.arm is c.arm
        assert c.arm.model is not sim.model and c.arm.data is not sim.data and c.arm.plant_equal
        assert np.array_equal(c.arm.model.body_mass, sim.model.body_mass)
        before = float(c.arm.model.body_mass[2])
        sim.model.body_mass[2] *= 2.0  # a change to the plant does not reach the model
        assert c.arm.model.body_mass[2] == before
        sim.model.body_mass[2] /= 2.0
        lim = np.minimum(-sim.ctrl_lo, sim.ctrl_hi)
        assert np.array_equal(c.arm.torque_limit, lim)


def test_reading_the_plant_equals_evaluating_the_model():
    """plant_equal reads M and the bias of the plant's mj_step1; an ArmModel that evaluates its
    own copy gives the same torques bit for bit, and a heavier model another torque."""
    plan = _plan()
    rng = np.random.default_rng(3)
    with Simulator(plan.scene, sensors=False) as sim:
        shortcut = make_controller(sim.model)
        own = make_controller(sim.model, arm=ArmModel(copy.copy(sim.model), plant_equal=False))
        heavy_model = copy.copy(sim.model)
        heavy_model.body_mass[1:] *= 1.2
        heavy_model.body_inertia[1:] *= 1.2
        heavy = make_controller(sim.model, arm=ArmModel(heavy_model, plant_equal=False))
        dof = plan.dof
        for _ in range(5):
            q = rng.uniform(-1.0, 1.0, dof)
            v = rng.uniform(-0.5, 0.5, dof)
            d = _stepped(sim, q, v)
            ff = shortcut.feedforward(q[None] + 0.01, v[None], rng.uniform(-1, 1, (1, dof)))[0]
            a, b, h = (c.torque(d, ff, np.empty(dof)) for c in (shortcut, own, heavy))
            assert np.array_equal(a, b)
            assert np.abs(h - a).max() > 1e-3 * np.abs(a).max()
            assert np.array_equal(d.qpos, q)  # the measured state is only read


def test_drive_and_recovery_feed():
    plan = _plan()
    with Simulator(plan.scene, sensors=False) as sim:
        c = make_controller(sim.model, 40.0)
        f = LockedJointFailure(3, 0.2)
        c.drive(f.driven(plan.dof))
        assert c.mask.tolist() == [1, 1, 0, 1, 1, 1, 1] and c.kp[2] == c.kd[2] == 0.0
        assert c.kp[0] == 1600.0 and c.kd[0] == 80.0
        c.start_recovery()
        dtD = sim.model.opt.timestep * sim.model.dof_damping
        if np.any(dtD):
            assert np.array_equal(c.implicit_damping, dtD)
        d = _stepped(sim, np.asarray(plan.theta_s), np.zeros(plan.dof))
        tau = c.torque(d, np.ones(plan.dof), np.empty(plan.dof))
        assert tau[2] == 0.0
        # the blend's torque check is the free rule on the controller's H and motor limits
        M = c.arm.mass_matrix(np.asarray(plan.theta_s))
        H = M + np.diag(c.implicit_damping) if c.implicit_damping is not None else M
        a_esc, bias = np.full(plan.dof, 0.5), np.full(plan.dof, 3.0)
        direction = np.zeros(plan.dof)
        direction[0] = 1.0
        driven = f.driven(plan.dof)
        assert c.blend_accel(M, a_esc, bias, direction, driven) == blend_accel(
            H @ a_esc + bias, H @ direction, c.arm.torque_limit, driven)


def test_post_lock_reference_has_no_side_effects():
    """The reference after a failure only computes: the plant stays unlocked and the
    controller keeps its gains (issue 19: it used to lock both)."""
    plan = _plan()
    with Simulator(plan.scene, sensors=False) as sim:
        c = make_controller(sim.model)
        kp, mask = c.kp.copy(), c.mask.copy()
        d = _stepped(sim, np.asarray(plan.theta_s), np.zeros(plan.dof))
        qpos = d.qpos.copy()
        f = LockedJointFailure(plan.tolerant_joints[0], 0.0)
        ctx = ReferenceContext(plan, sim.dt, 10)
        ref = post_lock_reference(ctx, f.fixed_joint(qpos), qpos, np.zeros(plan.dof), controller=c,
                                  bias=np.zeros(plan.dof))
        assert not d.eq_active.any() and np.array_equal(c.kp, kp) and np.array_equal(c.mask, mask)
        assert np.array_equal(d.qpos, qpos)
        j = f.joint - 1
        assert np.all(ref.q[:, j] == qpos[j]) and ref.joint == f.joint and ref.locked_value_rad == qpos[j]
        kin = post_lock_reference(ctx, f.fixed_joint(qpos), qpos, np.zeros(plan.dof), derivatives=False)
        assert kin.qd is None and np.all(kin.q[:, j] == qpos[j])
        with pytest.raises(TypeError, match="needs bias"):
            post_lock_reference(ctx, f.fixed_joint(qpos), qpos, np.zeros(plan.dof), controller=c)
