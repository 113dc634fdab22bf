"""The controller seam: the :class:`Controller` protocol and joint-space computed torque.

A controller turns the measured state and a reference into joint torques, and states the
tracking-error bound of what it executed together with the assumptions the bound rests on
(:class:`TrackingBound`). :func:`make_controller` is the one place controllers are built.

The controller computes with its own model of the arm (:class:`ArmModel`: an MjModel and
MjData of its own, a copy of the simulated plant's at build time) and never with the plant's:
today the two are equal, so its mass matrix and bias forces are those the plant's
``mj_step1`` evaluated and are read there; a plant that differs from the model only has to
build the ArmModel from another spec.

:class:`ComputedTorqueController`: ``tau = M (qdd_d + Kp e + Kd e') + bias - passive``,
``Kp = wn^2``, ``Kd = 2 wn`` (critically damped, :data:`NATURAL_FREQUENCY` = 50 rad/s); its
bound (discretization, the lock's drift through the mass coupling, torque saturation, and the
disturbances the model declares: joint friction, the implicit damping step) and the
escape-start blend are derived in ``docs/controller_bound.md``.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import mujoco
import numpy as np

#: Natural frequency of the computed-torque error dynamics [rad/s] (Kp = wn^2, Kd = 2 wn).
NATURAL_FREQUENCY = 50.0
#: Largest acceleration [rad/s^2] (infinity norm) of the escape-start blend (docs/controller_bound.md).
BLEND_ACCEL = 20.0
#: Smallest blend acceleration [rad/s^2] when the torque check allows less.
BLEND_ACCEL_MIN = 2.0
#: Fraction of each motor's torque limit the blend may ask for at its start.
BLEND_TORQUE_FRACTION = 0.8
#: Safety factor on the brake term (M taken at the lock; continuous-time impulse response).
BRAKE_SAFETY = 2.0
#: Safety factor on the saturation term (M taken at the phase's start).
SATURATION_SAFETY = 2.0
#: Allowance [rad] for rounding in the discrete reference (differences of samples divided by dt).
REFERENCE_ROUNDING_RAD = 1e-9
#: Safety factor on the disturbance term (|M^-1| taken at sampled configurations of each phase).
DISTURBANCE_SAFETY = 1.25
#: Largest number of configurations of the recovery reference at which |M_rr^-1| is sampled.
DISTURBANCE_SAMPLES = 64
#: ``int |h| + max|h|`` of the brake's drift response (docs/controller_bound.md): 2 + 2 e^-2.
BRAKE_GAIN = 2.0 + 2.0 * math.exp(-2.0)


#: What every :class:`TrackingBound` of :class:`ComputedTorqueController` assumes.
ASSUMPTION_MODEL = "the controller's model of the arm equals the simulated plant"
#: ... on a model with joint armature (compensated: it is in the model's mass matrix).
ASSUMPTION_ARMATURE = "joint armature is in the model's mass matrix (compensated)"
#: ... on a model with joint damping (compensated; the implicit integrator's step as a disturbance).
ASSUMPTION_DAMPING = ("joint damping is compensated (qfrc_passive); before the failure the implicit "
                      "integrator's dt D qacc term is a disturbance torque, qacc bounded by the measured peak "
                      "commanded acceleration and the friction's")
#: ... on a model with joint frictionloss (a bounded disturbance: it cannot be cancelled exactly).
ASSUMPTION_FRICTION = "joint friction is a disturbance torque of at most the model's frictionloss_i on joint i"
#: ... whenever a disturbance term is part of the bound.
ASSUMPTION_INERTIA = ("|M^-1| along each phase is within DISTURBANCE_SAFETY of its largest value at the sampled "
                      "reference configurations")
ASSUMPTION_AMAX = "reference accelerations within the time scaling's amax; the recovery reference fed discretely"
#: ... when a torque saturated (the clipped torque as a disturbance).
ASSUMPTION_SATURATION = "saturated torques act as a disturbance of the measured clipped size"
#: ... after a failure (the fixed joint's drift is measured).
ASSUMPTION_DRIFT = "the fixed joint drifts at most the measured drift after the failure"


class ArmModel:
    """The controller's model of the arm: an MjModel and MjData of its own (module docstring).

    ``plant_equal`` says the model is a copy of the simulated plant's, so the mass matrix and
    bias forces the plant's ``mj_step1`` evaluated at the measured state are this model's too
    and :meth:`ComputedTorqueController.torque` reads them there instead of recomputing them.
    """

    def __init__(self, model: mujoco.MjModel, *, plant_equal: bool):
        self.model: mujoco.MjModel = model
        """The model (not the plant's object)."""
        self.data: mujoco.MjData = mujoco.MjData(model)
        """Its scratch state (mass matrix, bias forces)."""
        self.plant_equal = bool(plant_equal)
        """The model is a copy of the plant's (module docstring)."""
        lim = np.where(model.actuator_ctrllimited[:, None].astype(bool), model.actuator_ctrlrange,
                       [-np.inf, np.inf])
        self.torque_limit = np.minimum(-lim[:, 0], lim[:, 1])
        """(nu,) symmetric torque bound of each motor [N m] (the smaller side of its ctrlrange)."""
        self.friction = np.array(model.dof_frictionloss, dtype=float)
        """(dof,) joint frictionloss [N m]: the largest friction torque of each joint."""
        implicit = model.opt.integrator in (mujoco.mjtIntegrator.mjINT_EULER, mujoco.mjtIntegrator.mjINT_IMPLICIT,
                                            mujoco.mjtIntegrator.mjINT_IMPLICITFAST)
        self.implicit_damping = (float(model.opt.timestep) * np.array(model.dof_damping, dtype=float) if implicit
                                 else np.zeros(model.nv))
        """(dof,) ``dt D`` [kg m^2/s per step] of the integrators that treat joint damping
        implicitly (Euler, implicit, implicitfast; zeros for RK4)."""

    @classmethod
    def copy_of(cls, plant_model: mujoco.MjModel) -> ArmModel:
        """A model equal to the plant's (a copy: later changes to either do not reach the other)."""
        return cls(copy.copy(plant_model), plant_equal=True)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """(dof, dof) joint-space mass matrix [kg m^2] at ``q`` (dof,) [rad]."""
        m, d = self.model, self.data
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_makeM(m, d)
        M = np.empty((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        return M

    def inverse_mass_envelope(self, Q: np.ndarray, fixed0: int | None = None) -> np.ndarray:
        """(dof, dof) elementwise largest ``|M(q)^-1|`` [1/(kg m^2)] over the rows ``q`` of ``Q``
        (n, dof) [rad]; with ``fixed0`` (0-based joint) of the reduced ``|M_rr^-1|`` of the other
        joints (row and column ``fixed0`` zero): the inertia a disturbance torque acts through."""
        dof = int(self.model.nv)
        out = np.zeros((dof, dof))
        r = np.arange(dof) != fixed0 if fixed0 is not None else np.ones(dof, dtype=bool)
        idx = np.ix_(r, r)
        for q in np.atleast_2d(Q):
            M = self.mass_matrix(q)
            out[idx] = np.maximum(out[idx], np.abs(np.linalg.inv(M[idx])))
        return out

    def evaluate(self, state: mujoco.MjData) -> mujoco.MjData:
        """The data holding ``M``, ``qfrc_bias`` and ``qfrc_passive`` at ``state``'s ``qpos``,
        ``qvel``: ``state`` itself when :attr:`plant_equal` (its ``mj_step1`` evaluated them),
        else this model's data after ``mj_fwdPosition`` / ``mj_fwdVelocity``."""
        if self.plant_equal:
            return state
        m, d = self.model, self.data
        d.qpos[:] = state.qpos
        d.qvel[:] = state.qvel
        mujoco.mj_fwdPosition(m, d)
        mujoco.mj_fwdVelocity(m, d)
        return d


@dataclass(frozen=True, eq=False)
class TrackingBound:
    """A controller's bound on its tracking error over one trial, and what it rests on."""

    per_joint: np.ndarray
    """(dof,) bound on ``max_k |q_d - q|`` of each joint [rad]."""
    assumptions: tuple[str, ...]
    """The conditions under which the bound holds (``ASSUMPTION_*``)."""


class PhaseTracking(NamedTuple):
    """What one tracked phase measured that a bound needs."""

    clipped: np.ndarray | None
    """(dof,) largest clipped-off torque per motor [N m] if the phase saturated, else None."""
    q0: np.ndarray
    """(dof,) configuration at the phase's start [rad] (the saturation term's mass matrix)."""
    minv: np.ndarray | None = None
    """(dof, dof) :meth:`ArmModel.inverse_mass_envelope` of the phase's reference (the
    disturbance term), or None when the model declares no disturbance
    (:meth:`ComputedTorqueController.disturbed`)."""
    accel: np.ndarray | None = None
    """(dof,) largest commanded ``|qacc|`` [rad/s^2] of the phase (:attr:`Controller.accel_peak`),
    or None: then ``2 amax`` plus the friction's response is assumed (docs/controller_bound.md)."""


class RecoveryTracking(NamedTuple):
    """The phase after a failure, as :meth:`ComputedTorqueController.tracking_bound` needs it."""

    joint0: int
    """0-based fixed joint."""
    drift: float
    """Its largest measured drift from the fixed value [rad]."""
    coupling: np.ndarray
    """(dof,) ``M_rr^-1 M_rj`` at the failure [-]."""
    mass: np.ndarray
    """(dof, dof) mass matrix at the failure [kg m^2]."""
    clipped: np.ndarray | None
    """(dof,) largest clipped-off torque per motor [N m] if the phase saturated, else None."""
    minv: np.ndarray | None = None
    """(dof, dof) reduced :meth:`ArmModel.inverse_mass_envelope` of the recovery reference
    (fixed joint excluded), or None when the model declares no friction."""


class Controller(Protocol):
    """Torque from the measured state and a reference; its tracking-error bound."""

    @property
    def arm(self) -> ArmModel:
        """The controller's model of the arm (never the plant's object)."""
        ...

    @property
    def accel_peak(self) -> np.ndarray | None:
        """(dof,) largest ``|commanded acceleration|`` [rad/s^2] per joint before the recovery,
        kept when the bound needs it (implicit damping), else None."""
        ...

    def observe(self, ff: np.ndarray, Q: np.ndarray, v0: np.ndarray, dt: float) -> None:
        """Take note of a tracked segment (feedforward rows ``ff``, measured positions ``Q``,
        each (n, dof), start velocity ``v0`` (dof,) [rad/s], timestep ``dt`` [s]): what the
        bound needs from it (:attr:`accel_peak`); called by the plant after each segment."""
        ...

    def drive(self, driven: np.ndarray) -> None:
        """From now on drive only the joints where ``driven`` (dof,) bool is True (a failure's
        :meth:`~.failure.Failure.driven`); the others get zero torque."""
        ...

    def start_recovery(self) -> None:
        """Switch to the recovery feed (the reference after a failure is fed discretely)."""
        ...

    def feedforward(self, Qd: np.ndarray, Vd: np.ndarray, Ad: np.ndarray) -> np.ndarray:
        """(n, dof) per-row precomputation of a reference segment (each (n, dof))."""
        ...

    def torque(self, state: mujoco.MjData, ff: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Joint torques [N m] (dof,) into ``out`` for feedforward row ``ff`` at the measured
        ``state`` (after the plant's ``mj_step1``)."""
        ...

    def blend_accel(self, mass: np.ndarray, a_esc: np.ndarray, bias: np.ndarray, direction: np.ndarray,
                    driven: np.ndarray) -> float:
        """Largest blend acceleration [rad/s^2] whose start torque fits the motors (docs)."""
        ...

    def tracking_bound(self, amax: np.ndarray, dt: float, nominal: PhaseTracking,
                       recovery: RecoveryTracking | None) -> TrackingBound:
        """The bound of a trial's tracking error and its assumptions."""
        ...

    def disturbed(self, phase: str) -> bool:
        """The model declares a disturbance the bound of ``phase`` (``"nominal"`` or
        ``"recovery"``) must cover: then the trial passes the phase's inverse-mass envelope."""
        ...


class ComputedTorqueController:
    """Computed-torque tracking of a desired joint trajectory (module docstring).

    Usage per step, after ``mj_step1``: ``controller.torque(data, ff[k], tau)`` with
    ``ff = controller.feedforward(Qd, Vd, Ad)`` computed once per trajectory segment.
    Build it with :func:`make_controller`.
    """

    def __init__(self, arm: ArmModel, natural_frequency: float = NATURAL_FREQUENCY):
        dof = int(arm.model.nv)
        wn = float(natural_frequency)
        self.arm = arm
        """The controller's model of the arm."""
        self.natural_frequency = wn
        """wn [rad/s]."""
        self.kp = np.full(dof, wn * wn)
        """(dof,) position gains [1/s^2] (0 on an undriven joint)."""
        self.kd = np.full(dof, 2.0 * wn)
        """(dof,) velocity gains [1/s] (0 on an undriven joint)."""
        self.mask = np.ones(dof)
        """(dof,) 1 for a driven joint, 0 for an undriven one (its torque is 0)."""
        self.implicit_damping: np.ndarray | None = None
        """(dof,) ``dt * damping`` [kg m^2/s per step] added as ``dt D acc`` to the torque (the
        implicit integrators' damping term, :meth:`start_recovery`), or None."""
        self._acc = np.empty(dof)
        self._tmp = np.empty(dof)
        self._peak: np.ndarray | None = np.zeros(dof) if np.any(arm.implicit_damping > 0.0) else None
        self._peak_live = self._peak  # updated by observe until start_recovery (phase 1 only)

    @property
    def accel_peak(self) -> np.ndarray | None:
        """(dof,) largest ``|qdd_d + Kp e + Kd e'|`` [rad/s^2] commanded per joint before
        :meth:`start_recovery` (the phase whose bound has the damping term), kept on a model
        with implicitly integrated damping, else None."""
        return self._peak

    def observe(self, ff: np.ndarray, Q: np.ndarray, v0: np.ndarray, dt: float) -> None:
        """Update :attr:`accel_peak` with the accelerations commanded over a tracked segment
        (before :meth:`start_recovery`; else nothing): feedforward rows ``ff`` (n, dof), measured
        positions ``Q`` (n, dof) [rad] at each step, velocity ``v0`` (dof,) [rad/s] at its first
        step and the timestep ``dt`` [s]. The velocity at step k >= 1 is ``(Q[k] - Q[k-1]) / dt``
        (the integrator's position update of a hinge), so the peak is that of the torque law's
        ``qdd_d + Kp e + Kd e'`` up to rounding, evaluated once per segment, not per step."""
        peak = self._peak_live
        if peak is None or not len(Q):
            return
        V = np.empty_like(Q)
        V[0] = v0
        np.subtract(Q[1:], Q[:-1], out=V[1:])
        V[1:] /= dt
        A = ff - self.kp * Q - self.kd * V
        np.maximum(peak, np.abs(A).max(axis=0), out=peak)

    def drive(self, driven: np.ndarray) -> None:
        """Zero gains and zero torque on the joints where ``driven`` (dof,) bool is False."""
        off = ~np.asarray(driven, dtype=bool)
        self.mask[off] = 0.0
        self.kp[off] = 0.0
        self.kd[off] = 0.0

    def start_recovery(self) -> None:
        """From now on command ``(M + dt D) acc`` instead of ``M acc``: MuJoCo's implicit and
        implicitfast integrators advance the velocity with ``(M + dt D)^-1`` (joint damping
        ``D``), so the commanded acceleration is then realized exactly (docs/controller_bound.md)."""
        self._peak_live = None  # the phase-1 peak is kept; the recovery compensates the damping
        hd = self.arm.implicit_damping
        self.implicit_damping = hd if np.any(hd) else None

    def feedforward(self, Qd: np.ndarray, Vd: np.ndarray, Ad: np.ndarray) -> np.ndarray:
        """(n, dof) ``qdd_d + Kp q_d + Kd qd_d`` [rad/s^2] of desired positions ``Qd`` [rad],
        velocities ``Vd`` [rad/s] and accelerations ``Ad`` [rad/s^2], each (n, dof)."""
        return Ad + self.kp * Qd + self.kd * Vd

    def torque(self, state: mujoco.MjData, ff: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Write the joint torques [N m] (dof,) for feedforward row ``ff`` into ``out``.

        Call after the plant's ``mj_step1``; ``M``, bias and passive forces come from the
        controller's model at the measured ``qpos``, ``qvel`` (:meth:`ArmModel.evaluate`).
        """
        acc, tmp = self._acc, self._tmp
        d = self.arm.evaluate(state)
        np.multiply(state.qpos, self.kp, out=acc)
        np.multiply(state.qvel, self.kd, out=tmp)
        acc += tmp
        np.subtract(ff, acc, out=acc)  # qdd_d + Kp (q_d - q) + Kd (qd_d - qd)
        mujoco.mj_mulM(self.arm.model, d, out, acc)
        if self.implicit_damping is not None:
            np.multiply(acc, self.implicit_damping, out=tmp)
            out += tmp
        out += d.qfrc_bias
        out -= d.qfrc_passive
        out *= self.mask
        return out

    def blend_accel(self, mass: np.ndarray, a_esc: np.ndarray, bias: np.ndarray, direction: np.ndarray,
                    driven: np.ndarray) -> float:
        """:func:`blend_accel` of the start torque ``H a_esc + bias - a H direction`` with
        ``H = M + diag(dt D)`` (the implicit-damping term when compensated) against the
        model's motor limits, for the mass matrix ``mass`` (dof, dof) [kg m^2], the escape's
        start acceleration ``a_esc`` (dof,) [rad/s^2], ``bias`` (dof,) [N m], the unit blend
        ``direction`` (dof,) and the ``driven`` joints (dof,) bool."""
        H = mass + np.diag(self.implicit_damping) if self.implicit_damping is not None else mass
        return blend_accel(H @ a_esc + bias, H @ direction, self.arm.torque_limit, driven)

    def disturbed(self, phase: str) -> bool:
        """Friction (both phases) or implicitly integrated damping (before the failure: after it
        the damping term is compensated, :meth:`start_recovery`) declared by the model."""
        arm = self.arm
        return bool(np.any(arm.friction > 0.0) or (phase == "nominal" and np.any(arm.implicit_damping > 0.0)))

    def tracking_bound(self, amax: np.ndarray, dt: float, nominal: PhaseTracking,
                       recovery: RecoveryTracking | None) -> TrackingBound:
        """Per-joint bound [rad] of a trial (docs/controller_bound.md): phase 1's discretization
        term for the time scaling's ``amax`` (dof,) [rad/s^2] and the step ``dt`` [s] plus its
        disturbance term (friction, implicit damping); after a failure the larger of that and
        phase 2's brake and disturbance terms per driven joint, and the measured drift on the
        fixed joint; plus each phase's saturation term when it saturated."""
        wn = self.natural_frequency
        arm = self.arm
        disc = discretization_error_bound(amax, dt, wn)
        assumptions = [ASSUMPTION_MODEL, ASSUMPTION_AMAX]
        if np.any(arm.model.dof_armature > 0.0):
            assumptions.append(ASSUMPTION_ARMATURE)
        disturbed = False
        if nominal.minv is not None:  # friction and the implicit damping step, through |M^-1|
            minv, hd = nominal.minv, arm.implicit_damping
            w_fric = minv @ arm.friction
            if nominal.accel is not None:
                a = nominal.accel
            else:
                a = 2.0 * np.broadcast_to(np.asarray(amax, dtype=float), w_fric.shape) + (1.0 + 4.0 / math.e) * w_fric
            # realized |qacc| <= a + w_fric + |M^-1| dt D |qacc|  (docs/controller_bound.md)
            rho = float((minv @ hd).max())
            qacc = a + w_fric + (rho / (1.0 - rho) * float((a + w_fric).max()) if rho < 1.0 else math.inf)
            w = w_fric + minv @ (hd * qacc) if np.any(hd) else w_fric
            disc = disc + disturbance_error_bound(w, wn)
            disturbed = True
        bound = np.array(np.broadcast_to(disc, np.shape(disc)), dtype=float)
        if recovery is not None:
            j = recovery.joint0
            b2 = brake_error_bound(recovery.coupling, recovery.drift) + REFERENCE_ROUNDING_RAD
            if recovery.minv is not None:
                b2 = b2 + disturbance_error_bound(recovery.minv @ arm.friction, wn)
                disturbed = True
            if recovery.clipped is not None:
                b2 = b2 + SATURATION_SAFETY * saturation_error_bound(np.linalg.inv(recovery.mass),
                                                                      recovery.clipped[None], wn)
            bound = np.maximum(bound, b2)
            bound[j] = max(float(disc[j]), recovery.drift)  # the lock's drift, not the controller's
            assumptions.append(ASSUMPTION_DRIFT)
        if nominal.clipped is not None:  # the nominal phase saturated: its error through the clipping
            Minv0 = np.linalg.inv(self.arm.mass_matrix(nominal.q0))
            sat = SATURATION_SAFETY * saturation_error_bound(Minv0, nominal.clipped[None], wn)
            if recovery is not None:
                keep = bound[recovery.joint0]
                bound = np.maximum(bound, disc + sat)
                bound[recovery.joint0] = keep
            else:
                bound = disc + sat
        if nominal.clipped is not None or (recovery is not None and recovery.clipped is not None):
            assumptions.append(ASSUMPTION_SATURATION)
        if np.any(arm.model.dof_damping > 0.0):
            assumptions.append(ASSUMPTION_DAMPING)
        if np.any(arm.friction > 0.0):
            assumptions.append(ASSUMPTION_FRICTION)
        if disturbed:
            assumptions.append(ASSUMPTION_INERTIA)
        return TrackingBound(bound, tuple(assumptions))


def make_controller(plant_model: mujoco.MjModel, natural_frequency: float = NATURAL_FREQUENCY,
                    arm: ArmModel | None = None) -> ComputedTorqueController:
    """The one place controllers are built: computed torque with natural frequency ``wn``
    [rad/s] on ``arm`` (default: a copy of ``plant_model``, :meth:`ArmModel.copy_of`)."""
    return ComputedTorqueController(ArmModel.copy_of(plant_model) if arm is None else arm, natural_frequency)


def discretization_error_bound(amax: object, dt: float, natural_frequency: float) -> np.ndarray:
    """Per-joint bound [rad] on the tracking error from the time discretization (module
    docstring): ``(1 + 3/e) amax dt / wn`` for acceleration limits ``amax``
    [rad/s^2] (scalar or (dof,)), timestep ``dt`` [s] and natural frequency ``wn`` [rad/s]."""
    return (1.0 + 3.0 / math.e) * np.asarray(amax, dtype=float) * float(dt) / float(natural_frequency)


def disturbance_error_bound(w: np.ndarray, natural_frequency: float) -> np.ndarray:
    """(dof,) bound [rad] on the error a disturbance acceleration of at most ``w`` (dof,)
    [rad/s^2] per joint leaves (docs/controller_bound.md, disturbances):
    ``DISTURBANCE_SAFETY w / wn^2`` (``int h = 1/wn^2``)."""
    return DISTURBANCE_SAFETY * np.asarray(w, dtype=float) / float(natural_frequency) ** 2


def lock_velocity_jump(M: np.ndarray, joint0: int, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Joint velocities [rad/s] (dof,) right after joint ``joint0`` (0-based) is braked from
    ``qvel`` (dof,) to rest, for the joint-space mass matrix ``M`` (dof, dof), and the jump
    (dof,) [rad/s] the brake gives the driven joints, ``M_rr^-1 M_rj v_j`` (docs/controller_bound.md;
    the locked joint's entries are 0)."""
    v = np.array(qvel, dtype=float)
    r = np.arange(len(v)) != joint0
    jump = np.zeros_like(v)
    jump[r] = np.linalg.solve(M[np.ix_(r, r)], M[r, joint0]) * v[joint0]
    v += jump
    v[joint0] = 0.0
    return v, jump


def blend_profile(t: np.ndarray, duration: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``phi(t) = t (1 - t/tau)^3`` on ``[0, tau]`` (0 after) and its first two derivatives,
    each (n,), for times ``t`` (n,) [s] and ``tau = duration`` [s]: ``phi(0) = 0``,
    ``phi'(0) = 1``, and ``phi``, ``phi'``, ``phi''`` vanish at ``tau``; ``|phi''| <= 6/tau``
    (at t = 0), ``max phi = 27 tau / 256``."""
    t = np.asarray(t, dtype=float)
    if duration <= 0.0:
        z = np.zeros_like(t)
        return z, z.copy(), z.copy()
    s = np.clip(t / duration, 0.0, 1.0)
    r = 1.0 - s
    phi = t * r ** 3
    dphi = r * r * (1.0 - 4.0 * s)
    ddphi = r * (12.0 * s - 6.0) / duration
    on = t < duration
    return np.where(on, phi, 0.0), np.where(on, dphi, 0.0), np.where(on, ddphi, 0.0)


def blend_accel(c: np.ndarray, g: np.ndarray, limit: np.ndarray, driven: np.ndarray,
                accel: float = BLEND_ACCEL) -> float:
    """Largest blend acceleration ``a`` in ``[BLEND_ACCEL_MIN, accel]`` [rad/s^2] whose start
    torque ``c - a g`` [N m] (dof,) keeps ``|tau_i| <= BLEND_TORQUE_FRACTION limit_i`` on the
    ``driven`` joints (bool (dof,)); ``BLEND_ACCEL_MIN`` when even that does not fit (the run
    then reports any saturation)."""
    hi = float(accel)
    L = BLEND_TORQUE_FRACTION * np.asarray(limit, dtype=float)
    for i in np.flatnonzero(driven):
        if g[i] == 0.0:
            continue
        # -L <= c - a g <= L  <=>  (c - L)/g <= a <= (c + L)/g  for g > 0 (reversed for g < 0)
        a1, a2 = (c[i] - L[i]) / g[i], (c[i] + L[i]) / g[i]
        hi = min(hi, max(a1, a2))
    return float(max(hi, BLEND_ACCEL_MIN))


def brake_error_bound(coupling: np.ndarray, drift: float) -> np.ndarray:
    """(dof,) bound [rad] on the driven joints' error from the lock (docs/controller_bound.md, phase 2):
    ``BRAKE_SAFETY BRAKE_GAIN |coupling| drift`` for the coupling ``M_rr^-1 M_rj`` (dof,) and
    the locked joint's largest drift ``drift`` [rad] from its locked value."""
    return BRAKE_SAFETY * BRAKE_GAIN * np.abs(np.asarray(coupling, dtype=float)) * float(drift)


def saturation_error_bound(Minv: np.ndarray, clipped: np.ndarray, natural_frequency: float) -> np.ndarray:
    """(dof,) bound [rad] on the error caused by torque saturation (docs/controller_bound.md, phase 2):
    ``|M^-1| max_k |clipped_k| / wn^2`` for the clipped-off torques ``clipped`` (n, dof) [N m]
    (commanded minus applied) and the inverse mass matrix ``Minv`` (dof, dof)."""
    if len(clipped) == 0:
        return np.zeros(len(Minv))
    return np.abs(Minv) @ np.abs(clipped).max(axis=0) / float(natural_frequency) ** 2


def discrete_reference(Qd: np.ndarray, v0: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Velocities and accelerations (each (n, dof)) that make the semi-implicit Euler step
    ``v += dt a; q += dt v`` reproduce the samples ``Qd`` (n, dof) [rad] exactly from velocity
    ``v0`` (dof,) [rad/s] at row 0: ``V[k] = (Qd[k] - Qd[k-1]) / dt`` (``V[0] = v0``),
    ``A[k] = (V[k+1] - V[k]) / dt`` (``A[-1] = 0``). Fed to the controller, the reference leaves
    no discretization error (docs/controller_bound.md, phase 1)."""
    V = np.empty_like(Qd)
    V[0] = v0
    V[1:] = np.diff(Qd, axis=0) / dt
    A = np.zeros_like(Qd)
    A[:-1] = np.diff(V, axis=0) / dt
    return V, A


__all__ = [
    "ASSUMPTION_AMAX",
    "ASSUMPTION_ARMATURE",
    "ASSUMPTION_DAMPING",
    "ASSUMPTION_DRIFT",
    "ASSUMPTION_FRICTION",
    "ASSUMPTION_INERTIA",
    "ASSUMPTION_MODEL",
    "ASSUMPTION_SATURATION",
    "DISTURBANCE_SAFETY",
    "DISTURBANCE_SAMPLES",
    "disturbance_error_bound",
    "ArmModel",
    "Controller",
    "PhaseTracking",
    "RecoveryTracking",
    "TrackingBound",
    "make_controller",
    "BLEND_ACCEL",
    "BLEND_ACCEL_MIN",
    "BLEND_TORQUE_FRACTION",
    "BRAKE_GAIN",
    "BRAKE_SAFETY",
    "REFERENCE_ROUNDING_RAD",
    "SATURATION_SAFETY",
    "blend_accel",
    "blend_profile",
    "brake_error_bound",
    "discrete_reference",
    "saturation_error_bound",
    "ComputedTorqueController",
    "NATURAL_FREQUENCY",
    "discretization_error_bound",
    "lock_velocity_jump",
]
