"""Joint-space computed-torque control: the torque law of dynamic-mode trials.

::

    tau = M(q) (qdd_d + Kp (q_d - q) + Kd (qd_d - qd)) + qfrc_bias - qfrc_passive

``M(q) v`` comes from ``mj_mulM``; the bias (Coriolis, centrifugal, gravity) and passive
(damping) forces are those ``mj_step1`` evaluated at the current state, before the control is
applied. ``Kp = wn^2``, ``Kd = 2 wn`` give critically damped error dynamics per joint with
natural frequency ``wn`` [rad/s] (:data:`NATURAL_FREQUENCY` = 50 rad/s, ``wn dt = 0.1`` at
the PA-10's 2 ms step, well inside the discrete-time stability range; an error decays like
``(1 + wn t) exp(-wn t)``, by ~1e-9 within the 0.5 s settle time). The largest tracking error
comes right after a lock, when the escape leaves in another direction than the arm was
moving: a velocity jump ``dv`` gives a peak error of about ``dv / (e wn)`` (7e-3 rad for
1 rad/s). Higher gains shrink it but ask for more torque at the lock (``2 wn dv`` rad/s^2);
with 50 rad/s the PA-10's motors did not saturate in any trial measured.

A locked joint gets zero gains and zero torque (its motor is off, the lock equality holds it),
so the law drives the remaining joints with the constrained (reduced) dynamics.

Tracking-error bound
--------------------
With the model the controller uses equal to the simulated one, the error ``e = q_d - q`` of
every driven joint obeys ``e'' + 2 wn e' + wn^2 e = -d`` where ``d`` collects what the law
cannot see. :func:`tracking_error_bound` adds up three terms per joint ``i`` [rad]:

1. **Discretization** (:func:`discretization_error_bound`). The integrator advances
   ``v += dt qacc; q += dt v``: with ``qacc = qdd_d`` exactly, ``q`` runs ahead of ``q_d`` by
   ``qdd_d dt^2 / 2`` per step, a velocity-like bias ``b = qdd_d dt / 2`` with
   ``|b| <= amax dt / 2``. It enters as ``d = 2 wn b + b'``; with the impulse response
   ``h(t) = t exp(-wn t)`` (``int h = 1/wn^2``, ``int |h'| = 2 max h = 2/(e wn)``) its effect is at
   most ``|b|max (2/wn + 2/(e wn))`` = ``(1 + 1/e) amax dt / wn``. The reference
   acceleration also jumps (by at most ``2 amax``) at the time scaling's grid points; a step
   whose sample misses a jump carries a velocity defect ``<= 2 amax dt``, whose response peaks
   at ``2 amax dt / (e wn)``. Sum: ``E_d = (1 + 3/e) amax_i dt / wn`` (1.7e-4 rad for the
   defaults: 2 rad/s^2, 2 ms, 50 rad/s; measured without a failure: <= 8.2e-5 rad).
2. **Lock transient** (:func:`lock_velocity_jump`). The lock brakes joint ``j`` from ``v_j``
   to 0 within a few steps; the constraint force acts on row ``j`` of ``M qacc = ...`` only, so
   the driven joints ``r`` pick up ``dqacc_r = -M_rr^-1 M_rj qacc_j``: a velocity jump
   ``M_rr^-1 M_rj v_j``. Were the brake monotone (one sign of ``qacc_j``), its response would be
   bounded by that of an impulse; the lock's time constant is only 2 steps, so the discrete
   brake overshoots (the joint's velocity briefly reverses) and the coupling's total variation
   is up to ``(1 + 2 k) |M_rr^-1 M_rj v_j|`` with the allowance :data:`BRAKE_OVERSHOOT` ``k``
   (a measured constant, not derived: without it the bound was exceeded by 0.3% in one of 60
   paper_b joint-2 locks).
3. **Escape start.** The escape reference starts at ``q_now`` (no position error) with the
   velocity of its time scaling, ``sdot0 q'(0)`` (the current velocity projected onto the
   escape tangent): the velocity error right after the lock is
   ``dv = qd_d(0+) - (v_r + M_rr^-1 M_rj v_j)``. The response of the error dynamics to an
   initial velocity error ``dv`` is ``dv t exp(-wn t)``, largest at ``t = 1/wn``:
   ``|dv_i| / (e wn)``.

Phase 1 (nominal motion) bound: ``E_d`` above (and the saturation term below if a torque
clipped). Terms 2 and 3 above describe the old escape start (kept as
:func:`tracking_error_bound` / :func:`lock_velocity_jump` for callers); dynamic trials now
start the escape as follows, which removes both.

Escape start (blend) and phase-2 bound
--------------------------------------
At the lock the reference restarts at the actual state: position ``q_now`` and the predicted
post-brake velocity ``v+ = v + M_rr^-1 M_rj v_j`` (:func:`lock_velocity_jump`, M at q_now;
measured within ~1e-3 rad/s after one step). The escape is time-scaled from ``v+`` projected on
its tangent; the off-tangent rest ``dv`` is decayed by the blend
``q_d(t) = q_esc(t) + dv phi(t)``, ``phi = t (1 - t/tau)^3`` (:func:`blend_profile`:
``phi'(0) = 1``, C2 at ``tau``, ``|dv phi''| <= a_b``), ``tau = 6 |dv|_inf / a_b`` with
``a_b <= BLEND_ACCEL`` lowered by :func:`blend_accel` until the start torque
``(M + dt D)(qdd_esc(0) - a_b dv/|dv|) + bias`` is within ``BLEND_TORQUE_FRACTION`` of every
motor's limit. The reference is fed discretely (:func:`discrete_reference`: velocities and
accelerations that the semi-implicit Euler step reproduces exactly) and the implicit
integrators' damping is compensated (``(M + dt D) acc``, :meth:`compensate_implicit_damping`),
so with the simulated model equal to the controller's, the phase-2 error has one source, the
lock: the driven joints get ``-G q_j''`` with ``G = M_rr^-1 M_rj``, of which the ideal stop
(``-G v_j delta``) is in the reference. With ``w(t) = q_j(t) - q_now_j`` (the drift, ``w(0) =
w'(0-) = 0``) the rest of the error is ``G (w + int h''(t-s) w(s) ds)`` (two integrations by
parts), so ``|e_r| <= (2 + 2 e^-2) |G_r| max|w|`` (:func:`brake_error_bound`, times
:data:`BRAKE_SAFETY` = 2 for M varying along the escape and the discrete-time response; the
drift is measured, the lock requires it < 1e-3 rad). Torque saturation adds the clipped
torque as a disturbance, ``|e| <= |M^-1| max|clipped| / wn^2`` (``int h = 1/wn^2``; times
:data:`SATURATION_SAFETY`). The bound reported is ``max(phase 1, phase 2)`` per driven joint
(the restart resets the error) and the drift on the locked joint.

Through the Lipschitz radii ``R`` (``Robot.lipschitz``), no robot point leaves its reference
position by more than ``sum_i R_i bound_i`` [m] (the tracking margin). An execution is
certified when the recovery is the plan's escape, no torque saturated, the tracking margin is
within the plan's certified margin, and every reference row fed to the controller keeps the
tracking margin: per phase, the smallest row clearance minus half the largest step between
consecutive rows (``joint_distance``) is at least the tracking margin. The phases are the
nominal one (rows 0..L-1 before a lock at step L; the whole motion and settle without a
failure) and the one after the lock (blend, runtime escape pieces and all). The nominal rows
need their own check: they sample the PCHIP time scaling of the plan's polyline
(:mod:`.timing`), which stays inside each segment's joint-space box but can leave the straight
segments the planner certified (a segment certified whole covers its box, ``w`` being additive
inside it; one certified only after bisection does not). Clearance is 1-Lipschitz in
``joint_distance`` (:mod:`fttestbed.collision.certify`), so a reference row keeps at least its
executed row's clearance minus the ``joint_distance`` between the two; that cheap bound is
tried first (for the nominal rows its prefix minimum is kept with the nominal run, once per
Simulator), and where it falls short the reference rows' exact clearances decide
(``certify.step_clearances`` after the lock; ``Scene.clearance_many`` of the nominal rows,
evaluated once per Simulator and nominal trajectory, or per trial if the nominal run went
unstable and was not kept). Otherwise the outcome's
``execution_note`` says which failed. Kinematic trials execute the rows exactly (tracking
margin 0) and count contacts row by row; they have no such check.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

#: Natural frequency of the computed-torque error dynamics [rad/s] (Kp = wn^2, Kd = 2 wn).
NATURAL_FREQUENCY = 50.0
#: Allowance k for the lock brake's velocity overshoot (fraction of the braked velocity) of the
#: velocity-jump form of the brake term (:func:`tracking_error_bound`; kept for callers).
BRAKE_OVERSHOOT = 0.25
#: Largest acceleration [rad/s^2] (infinity norm) of the escape-start blend (module docstring).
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
#: ``int |h| + max|h|`` of the brake's drift response (module docstring): 2 + 2 e^-2.
BRAKE_GAIN = 2.0 + 2.0 * math.exp(-2.0)


class ComputedTorqueController:
    """Computed-torque tracking of a desired joint trajectory (module docstring).

    Usage per step, after ``mj_step1``: ``controller.torque(model, data, ff[k], tau)`` with
    ``ff = controller.feedforward(Qd, Vd, Ad)`` computed once per trajectory segment.
    """

    def __init__(self, dof: int, natural_frequency: float = NATURAL_FREQUENCY):
        wn = float(natural_frequency)
        self.natural_frequency = wn
        """wn [rad/s]."""
        self.kp = np.full(dof, wn * wn)
        """(dof,) position gains [1/s^2] (0 on a locked joint)."""
        self.kd = np.full(dof, 2.0 * wn)
        """(dof,) velocity gains [1/s] (0 on a locked joint)."""
        self.mask = np.ones(dof)
        """(dof,) 1 for a driven joint, 0 for a locked one (its torque is 0)."""
        self.implicit_damping: np.ndarray | None = None
        """(dof,) ``dt * damping`` [kg m^2/s... per step] added as ``dt D acc`` to the torque (the
        implicit integrators' damping term, :meth:`compensate_implicit_damping`), or None."""
        self._acc = np.empty(dof)
        self._tmp = np.empty(dof)

    def lock(self, joint0: int) -> None:
        """Stop driving joint ``joint0`` (0-based): zero gains and zero torque."""
        self.mask[joint0] = 0.0
        self.kp[joint0] = 0.0
        self.kd[joint0] = 0.0

    def compensate_implicit_damping(self, model: mujoco.MjModel) -> None:
        """From now on command ``(M + dt D) acc`` instead of ``M acc``: MuJoCo's implicit and
        implicitfast integrators advance the velocity with ``(M + dt D)^-1`` (joint damping
        ``D``), so the commanded acceleration is then realized exactly (module docstring)."""
        if model.opt.integrator in (mujoco.mjtIntegrator.mjINT_EULER, mujoco.mjtIntegrator.mjINT_IMPLICIT,
                                    mujoco.mjtIntegrator.mjINT_IMPLICITFAST):
            hd = float(model.opt.timestep) * np.asarray(model.dof_damping, dtype=float)
            self.implicit_damping = hd if np.any(hd) else None

    def feedforward(self, Qd: np.ndarray, Vd: np.ndarray, Ad: np.ndarray) -> np.ndarray:
        """(n, dof) ``qdd_d + Kp q_d + Kd qd_d`` [rad/s^2] of desired positions ``Qd`` [rad],
        velocities ``Vd`` [rad/s] and accelerations ``Ad`` [rad/s^2], each (n, dof)."""
        return Ad + self.kp * Qd + self.kd * Vd

    def torque(self, model: mujoco.MjModel, data: mujoco.MjData, ff: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Write the joint torques [N m] (dof,) for feedforward row ``ff`` into ``out``.

        Call after ``mj_step1`` (which evaluates ``qfrc_bias`` and ``qfrc_passive``).
        """
        acc, tmp = self._acc, self._tmp
        np.multiply(data.qpos, self.kp, out=acc)
        np.multiply(data.qvel, self.kd, out=tmp)
        acc += tmp
        np.subtract(ff, acc, out=acc)  # qdd_d + Kp (q_d - q) + Kd (qd_d - qd)
        mujoco.mj_mulM(model, data, out, acc)
        if self.implicit_damping is not None:
            np.multiply(acc, self.implicit_damping, out=tmp)
            out += tmp
        out += data.qfrc_bias
        out -= data.qfrc_passive
        out *= self.mask
        return out


def discretization_error_bound(amax: object, dt: float, natural_frequency: float) -> np.ndarray:
    """Per-joint bound [rad] on the tracking error from the time discretization (module
    docstring, term 1): ``(1 + 3/e) amax dt / wn`` for acceleration limits ``amax``
    [rad/s^2] (scalar or (dof,)), timestep ``dt`` [s] and natural frequency ``wn`` [rad/s]."""
    return (1.0 + 3.0 / math.e) * np.asarray(amax, dtype=float) * float(dt) / float(natural_frequency)


def lock_velocity_jump(M: np.ndarray, joint0: int, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Joint velocities [rad/s] (dof,) right after joint ``joint0`` (0-based) is braked from
    ``qvel`` (dof,) to rest, for the joint-space mass matrix ``M`` (dof, dof), and the jump
    (dof,) [rad/s] the brake gives the driven joints, ``M_rr^-1 M_rj v_j`` (module docstring,
    term 2; the locked joint's entries are 0)."""
    v = np.array(qvel, dtype=float)
    r = np.arange(len(v)) != joint0
    jump = np.zeros_like(v)
    jump[r] = np.linalg.solve(M[np.ix_(r, r)], M[r, joint0]) * v[joint0]
    v += jump
    v[joint0] = 0.0
    return v, jump


def tracking_error_bound(disc: np.ndarray, dv: np.ndarray | None, natural_frequency: float,
                         brake_jump: np.ndarray | None = None) -> np.ndarray:
    """(dof,) per-joint tracking-error bound [rad] (module docstring):
    ``disc + (|dv| + 2 BRAKE_OVERSHOOT |brake_jump|) / (e wn)`` for the discretization bound
    ``disc`` (dof,) [rad], the velocity error ``dv`` (dof,) [rad/s] right after a lock and the
    brake's velocity jump ``brake_jump`` (dof,) [rad/s] (both None without a failure)."""
    b = np.array(np.broadcast_to(disc, np.shape(disc)), dtype=float)
    if dv is not None:
        extra = 0.0 if brake_jump is None else 2.0 * BRAKE_OVERSHOOT * np.abs(brake_jump)
        b = b + (np.abs(dv) + extra) / (math.e * float(natural_frequency))
    return b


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
    """(dof,) bound [rad] on the driven joints' error from the lock (module docstring, term 2):
    ``BRAKE_SAFETY BRAKE_GAIN |coupling| drift`` for the coupling ``M_rr^-1 M_rj`` (dof,) and
    the locked joint's largest drift ``drift`` [rad] from its locked value."""
    return BRAKE_SAFETY * BRAKE_GAIN * np.abs(np.asarray(coupling, dtype=float)) * float(drift)


def saturation_error_bound(Minv: np.ndarray, clipped: np.ndarray, natural_frequency: float) -> np.ndarray:
    """(dof,) bound [rad] on the error caused by torque saturation (module docstring, term 3):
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
    no discretization error (module docstring, term 1)."""
    V = np.empty_like(Qd)
    V[0] = v0
    V[1:] = np.diff(Qd, axis=0) / dt
    A = np.zeros_like(Qd)
    A[:-1] = np.diff(V, axis=0) / dt
    return V, A


__all__ = [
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
    "BRAKE_OVERSHOOT",
    "discretization_error_bound",
    "lock_velocity_jump",
    "tracking_error_bound",
]
