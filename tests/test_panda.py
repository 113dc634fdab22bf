"""The bundled Franka Emika Panda (models/panda.xml) against Franka's published data.

FK is checked against an independent implementation of Franka's modified-DH table, the
Jacobian against finite differences of that FK, and the model's limits, torque bounds and
masses against the published numbers. A simulation test catches numerically bad inertias.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import fttestbed as ft
from fttestbed.resources import MODELS_DIR

PANDA_XML = MODELS_DIR / "panda.xml"

#: Franka's modified-DH table (Craig convention): a [m], d [m], alpha [rad]; flange d [m].
DH_A = (0.0, 0.0, 0.0, 0.0825, -0.0825, 0.0, 0.088)
DH_D = (0.333, 0.0, 0.316, 0.0, 0.384, 0.0, 0.0)
DH_ALPHA = tuple(np.radians((0.0, -90.0, 90.0, 90.0, -90.0, 90.0, 90.0)))
FLANGE_D = 0.107
#: Franka's published joint limits [rad] (documentation values) and their degrees.
LIMITS_RAD = np.array([[-2.8973, 2.8973], [-1.7628, 1.7628], [-2.8973, 2.8973], [-3.0718, -0.0698],
                       [-2.8973, 2.8973], [-0.0175, 3.7525], [-2.8973, 2.8973]])
LIMITS_DEG = np.array([[-166, 166], [-101, 101], [-166, 166], [-176, -4],
                       [-166, 166], [-1, 215], [-166, 166]], dtype=float)
TORQUE_LIMITS_NM = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)
#: Gaz et al. 2019 identified masses [kg] (franka_description inertial.yaml), link0..link7.
MASSES_KG = {"base": 0.629769, "link1": 4.970684, "link2": 0.646926, "link3": 3.228604,
             "link4": 3.587895, "link5": 1.225946, "link6": 1.666555, "link7": 0.735522}


def _rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0, 0.0], [0.0, c, -s, 0.0], [0.0, s, c, 0.0], [0.0, 0.0, 0.0, 1.0]])


def _rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0, 0.0], [s, c, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])


def _trans(x: float = 0.0, z: float = 0.0) -> np.ndarray:
    T = np.eye(4)
    T[0, 3], T[2, 3] = x, z
    return T


def dh_flange(q: np.ndarray) -> np.ndarray:
    """(4, 4) base-to-flange transform from the modified-DH table (independent of MuJoCo)."""
    T = np.eye(4)
    for i in range(7):
        T = T @ _rot_x(DH_ALPHA[i]) @ _trans(x=DH_A[i]) @ _rot_z(q[i]) @ _trans(z=DH_D[i])
    return T @ _trans(z=FLANGE_D)


def _rotvec(R: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) [rad] of a rotation matrix (angle < pi)."""
    angle = np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0))
    axis = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if angle < 1e-12:
        return 0.5 * axis
    return angle / (2.0 * np.sin(angle)) * axis


@pytest.fixture(scope="module")
def panda() -> ft.Robot:
    return ft.load_robot(str(PANDA_XML))


def test_fk_matches_modified_dh_table(panda):
    """Tool pose = DH flange frame to < 1e-9 m and < 1e-9 in every rotation entry.

    500 configurations drawn over +-pi on every joint (FK does not care about limits),
    plus the zero and home configurations.
    """
    rng = np.random.default_rng(20190901)
    Q = np.vstack([np.zeros(7), panda.home, rng.uniform(-np.pi, np.pi, (500, 7))])
    for q in Q:
        pose = panda.forward(q)
        T = dh_flange(q)
        assert np.abs(pose.position - T[:3, 3]).max() < 1e-9, q
        assert np.abs(pose.rotation - T[:3, :3]).max() < 1e-9, q


def test_ready_pose_flange_position(panda):
    """Franka's ready pose (0, -45, 0, -135, 0, 90, 45 deg) puts the flange at (0.3069, 0, 0.5903) m."""
    np.testing.assert_allclose(np.degrees(panda.home), [0, -45, 0, -135, 0, 90, 45], atol=1e-4)
    np.testing.assert_allclose(panda.forward(panda.home).position, [0.306891, 0.0, 0.590282], atol=1e-6)


def test_jacobian_matches_finite_differences(panda):
    """mj_jacSite rows = central differences of the DH FK: linear [m/rad] and angular [rad/rad]."""
    rng = np.random.default_rng(7)
    h = 1e-6
    for q in rng.uniform(panda.limits[:, 0], panda.limits[:, 1], (30, 7)):
        J = panda.jacobian(q)
        R0 = dh_flange(q)[:3, :3]
        num = np.empty((6, 7))
        for i in range(7):
            dq = np.zeros(7)
            dq[i] = h
            Tp, Tm = dh_flange(q + dq), dh_flange(q - dq)
            num[:3, i] = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
            num[3:, i] = (_rotvec(Tp[:3, :3] @ R0.T) - _rotvec(Tm[:3, :3] @ R0.T)) / (2 * h)
        assert np.abs(J - num).max() < 1e-7, q


def test_published_joint_and_torque_limits(panda):
    """Ranges are Franka's (rad as documented, = the rounded degrees), limited in the MJCF;
    motors are direct torque motors (gear 1) bounded by 87 / 12 N m."""
    m = panda.model
    np.testing.assert_allclose(m.jnt_range, LIMITS_RAD, atol=0)
    np.testing.assert_allclose(np.degrees(m.jnt_range), LIMITS_DEG, atol=0.01)
    assert m.jnt_limited.all() and panda.enforced.all() and not panda.wraps.any()
    assert np.all(panda.home > LIMITS_RAD[:, 0]) and np.all(panda.home < LIMITS_RAD[:, 1])
    assert m.nu == 7
    for i in range(7):
        assert m.actuator_trntype[i] == mujoco.mjtTrn.mjTRN_JOINT and m.actuator_trnid[i, 0] == i
        assert m.actuator_gaintype[i] == mujoco.mjtGain.mjGAIN_FIXED and m.actuator_gainprm[i, 0] == 1.0
        assert m.actuator_biastype[i] == mujoco.mjtBias.mjBIAS_NONE and m.actuator_gear[i, 0] == 1.0
        assert m.actuator_ctrllimited[i]
    np.testing.assert_allclose(m.actuator_ctrlrange[:, 1], TORQUE_LIMITS_NM, atol=0)
    np.testing.assert_allclose(m.actuator_ctrlrange[:, 0], -np.array(TORQUE_LIMITS_NM), atol=0)


def test_model_structure_and_flange_sites(panda):
    """House names (joint1..7, link1..7, home, visual/collision classes), pose task, and
    the ``tool`` and ``attachment_site`` sites both at the flange frame."""
    spec = mujoco.MjSpec.from_file(str(PANDA_XML))
    for cls in ("visual", "collision"):
        assert spec.find_default(cls) is not None
    m = panda.model
    for i in range(1, 8):
        assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"joint{i}") >= 0
        assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"link{i}") >= 0
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home") >= 0
    assert panda.task == "pose" and panda.redundancy == 1
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    a = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "attachment_site")
    for q in rng.uniform(panda.limits[:, 0], panda.limits[:, 1], (10, 7)):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        np.testing.assert_allclose(d.site_xpos[a], d.site_xpos[panda.site_id], atol=1e-12)
        np.testing.assert_allclose(d.site_xmat[a], d.site_xmat[panda.site_id], atol=1e-12)


def test_masses_are_gaz_2019(panda):
    """Body masses are the identified values of Gaz et al. 2019 [kg]."""
    for body, mass in MASSES_KG.items():
        assert panda.model.body(body).mass[0] == pytest.approx(mass, abs=1e-9), body


def test_collision_capsules_clear_at_home(panda):
    """With self-collision on, the ready pose is collision-free (only always-touching pairs
    are excluded), and the robot's collision geoms are capsules/spheres with radii >= 3 cm."""
    scene = ft.Scene(panda, [], self_collision=True)
    assert not scene.in_collision(panda.home)
    m = panda.model
    col = [g for g in range(m.ngeom) if m.geom_group[g] == 3]
    assert len(col) >= 8
    assert all(m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE for g in col)
    assert min(m.geom_size[g, 0] for g in col) >= 0.03


def _warnings(d: mujoco.MjData) -> dict[str, int]:
    return {w.name: int(d.warning[int(w)].number) for w in mujoco.mjtWarning.__members__.values()
            if w.name != "mjNWARNING"}


@pytest.mark.parametrize("torques", ["zero", "random"])
def test_gravity_simulation_is_numerically_healthy(panda, torques):
    """3 s under gravity from ``home`` with zero or random saturating torques: no MuJoCo
    warning at all, finite state, and the joints stay within their limits (+ 0.05 rad of
    constraint softness)."""
    rng = np.random.default_rng(99)
    m = panda.model
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home"))
    hold = int(round(0.05 / m.opt.timestep))
    lo, hi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
    worst = 0.0
    for k in range(int(round(3.0 / m.opt.timestep))):
        if torques == "random" and k % hold == 0:
            d.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(m, d)
        worst = max(worst, float(np.max(m.jnt_range[:, 0] - d.qpos)), float(np.max(d.qpos - m.jnt_range[:, 1])))
    assert not any(_warnings(d).values()), _warnings(d)
    assert np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))
    assert worst < 0.05, worst
    assert d.time == pytest.approx(3.0, abs=m.opt.timestep)


# ------------------------------------------------------------------ scenarios
SCENARIOS = MODELS_DIR.parent / "scenarios"
PANDA_SCENARIOS = ["panda_a", "panda_b"]


@pytest.fixture(scope="module")
def panda_plans():
    from fttestbed.planning.planner import plan as make_plan
    from fttestbed.scenario.format import load_scenario

    return {name: make_plan(load_scenario(SCENARIOS / f"{name}.toml")) for name in PANDA_SCENARIOS}


@pytest.mark.parametrize("name", PANDA_SCENARIOS)
def test_panda_scenarios_tolerate_every_joint_in_dynamics(panda_plans, name):
    """The Panda scenarios plan with all seven joints tolerant (none is critical), and a lock
    of each joint at t = 0, mid-motion and a random time reaches the goal in MuJoCo dynamics
    with no obstacle contact and a locked-joint drift < 1e-3 rad."""
    from fttestbed.sim import LockedJointFailure, nominal_duration, simulate

    plan = panda_plans[name]
    assert plan.tolerant_joints == (1, 2, 3, 4, 5, 6, 7)
    assert np.all(plan.nominal_path >= plan.robot.limits[:, 0] - 1e-9)
    assert np.all(plan.nominal_path <= plan.robot.limits[:, 1] + 1e-9)
    T = nominal_duration(plan)
    rng = np.random.default_rng([20190901, PANDA_SCENARIOS.index(name)])
    for j in plan.tolerant_joints:
        for t in (0.0, 0.5 * T, float(rng.uniform(0.0, T))):
            f = LockedJointFailure(j, t)
            out = simulate(plan.scene, plan, failure=f, mode="dynamic")
            why = f"replay: fttestbed simulate scenarios/{name}.toml --fail-joint {j} --fail-time {t!r} --mode dynamic"
            assert out.reached, f"goal missed (pos {out.position_error_m:.2e} m); {why}"
            assert out.obstacle_contact_steps == 0, why
            assert out.failure.max_drift_rad < 1e-3, why
