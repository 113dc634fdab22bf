"""The bundled MJCF models: structure, numerical health under load, PA-10 data from MHI."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import fttestbed as ft
from fttestbed.kinematics.robot import ROBOTS
from fttestbed.resources import MODELS_DIR

DOF = {"pa10": 7, "panda": 7, "planar3r": 3}
PA10_RANGE_DEG = [177, 94, 174, 137, 255, 165, 255]
PA10_MASS_KG = {"base": 3.04, "link1": 9.78, "link2": 8.41, "link3": 3.52,
                "link4": 4.31, "link5": 3.45, "link6": 1.46, "link7": 0.24}


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_model_structure(name):
    """Every bundled arm has the names the rest of the testbed relies on.

    joint1..N / link1..N (1-based user-facing numbering), a ``home`` keyframe, the ``tool``
    site (the task point), and the ``visual`` / ``collision`` default classes (Scene picks
    collision geoms, the renderer visual ones).
    """
    n = DOF[name]
    spec = mujoco.MjSpec.from_file(str(MODELS_DIR / ROBOTS[name]))
    for cls in ("visual", "collision"):
        assert spec.find_default(cls) is not None, f"{name}: no default class {cls!r}"
    m = spec.compile()
    assert m.njnt == n and m.nu == n
    for i in range(1, n + 1):
        assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"joint{i}") >= 0
        assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"link{i}") >= 0
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home") >= 0
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tool") >= 0
    robot = ft.load_robot(name)
    assert robot.dof == n and robot.joint_names == tuple(f"joint{i}" for i in range(1, n + 1))
    assert robot.redundancy == 1


@pytest.mark.parametrize("name,joint_limits", [("pa10", False), ("pa10", True), ("planar3r", False)])
def test_random_torques_are_numerically_healthy(name, joint_limits):
    """3 s of random saturating torques from ``home`` raise no MuJoCo warning at all.

    Catches bad inertias, too-stiff joints for the timestep, and limit constraints that blow
    up: MuJoCo would flag BADQACC / BADQPOS / INERTIA / CONTACTFULL ... and reset silently.
    """
    rng = np.random.default_rng(1234)
    m = ft.load_robot(name, joint_limits=joint_limits).model
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home"))
    hold = int(round(0.05 / m.opt.timestep))
    lo, hi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
    for k in range(int(round(3.0 / m.opt.timestep))):
        if k % hold == 0:
            d.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(m, d)
    warnings = {w.name: int(d.warning[int(w)].number) for w in mujoco.mjtWarning.__members__.values()
                if w.name != "mjNWARNING"}
    assert not any(warnings.values()), f"{name}: MuJoCo warnings {warnings}"
    assert np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))
    assert d.time == pytest.approx(3.0, abs=m.opt.timestep)


def test_pa10_joint_ranges_recorded_not_enforced():
    """PA-10 ranges are the real arm's (±177, ±94, ±174, ±137, ±255, ±165, ±255 deg).

    The paper ignores joint limits, so they are off by default; joint_limits=True turns
    them on in the compiled model (and Robot.wraps then treats no joint as periodic).
    """
    free = ft.load_robot("pa10")
    np.testing.assert_allclose(np.degrees(free.model.jnt_range[:, 1]), PA10_RANGE_DEG, atol=0.01)
    np.testing.assert_allclose(np.degrees(free.model.jnt_range[:, 0]), -np.array(PA10_RANGE_DEG), atol=0.01)
    assert not free.model.jnt_limited.any() and free.wraps.all()
    limited = ft.load_robot("pa10", joint_limits=True)
    assert limited.model.jnt_limited.all() and limited.enforced.all() and not limited.wraps.any()
    np.testing.assert_allclose(limited.limits, free.limits, atol=0)


def test_pa10_masses():
    """Body masses are MHI's PA-10 data [kg] (the base and the seven links)."""
    m = ft.load_robot("pa10").model
    for body, mass in PA10_MASS_KG.items():
        assert m.body(body).mass[0] == pytest.approx(mass, abs=1e-9), body
