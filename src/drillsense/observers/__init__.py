"""Disturbance observers: one interface that the compiled kernel runs.

Every observer reads the measured electrical torque T_e (eq 14 from measured currents and
angle) and the measured rotor angle theta_m at the observer's sample rate, and keeps its
estimates T_hat (N*m) and B_hat (N*m*s/rad) in the state slots ``SLOT_T_HAT`` and
``SLOT_B_HAT``. ``pid`` (the paper's) has its own compiled step; ``dob``, ``eso`` and
``kalman`` are linear systems run by :mod:`.lti`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..errors import ScenarioError
from . import dob, eso, kalman, lti, pid
from .config import KINDS

KIND_CODE = {name: code for code, name in enumerate(KINDS)}
P_BLOCK = 72  # slots of an observer's parameter block in the kernel's parameter vector
S_BLOCK = 24  # slots of its state block
SLOT_T_HAT = pid.T_HAT
SLOT_B_HAT = pid.B_HAT
assert lti.T_HAT == SLOT_T_HAT and lti.B_HAT == SLOT_B_HAT
assert lti.SIZE <= P_BLOCK and lti.STATE_SIZE <= S_BLOCK


@njit(cache=True, inline="always")
def observer_step(kind: int, op, os, T_e: float, theta_m: float, h: float) -> float:
    """Advance the selected observer by one sample; returns T_hat (N*m)."""
    if kind == 0:
        return pid.step(op, os, T_e, theta_m, h)
    return lti.step(op, os, T_e, theta_m)


def nominal(sc) -> tuple[float, float]:
    """J_n, B_n of the observer's nominal model."""
    o, m = sc.observer, sc.motor
    J_n = m.J if o.J_nominal == "motor" else float(o.J_nominal)
    B_n = m.B if o.B_nominal == "motor" else float(o.B_nominal)
    return J_n, B_n


def pid_gain(sc) -> float:
    return float(sc.motor.pole_pairs) if sc.observer.error_angle == "electrical" else 1.0


def measurement_noise(sc) -> float:
    o = sc.observer
    return o.measurement_noise or sc.sensors.angle_variance(sc.motor.pole_pairs)


def torque_noise(sc) -> float:
    """Std of the measured T_e's error per sample (N*m) that the Kalman filter assumes: two
    phases of current noise through eq 14, (k_e/2) sqrt(2) sigma_i (1 mA if ideal)."""
    sigma = sc.sensors.current_noise_std or 1e-3
    return sc.motor.k_e * sigma / math.sqrt(2.0)


def discrete_system(sc, h: float):
    """(A, B, C, D) of a linear observer at sample period h, inputs (T_e, theta_m)."""
    o = sc.observer
    J_n, B_n = nominal(sc)
    if o.kind == "kalman":
        return kalman.discrete(
            J_n, B_n, h, o.process_noise, measurement_noise(sc), torque_noise(sc)
        )
    if o.kind == "dob":
        A, B, C, D = dob.continuous(J_n, B_n, o.q_order, o.cutoff_hz)
    elif o.kind == "eso":
        A, B, C, D = eso.continuous(J_n, B_n, o.bandwidth_hz)
    else:
        raise ValueError(o.kind)
    Ad, Bd = lti.zoh(A, B, h)
    return Ad, Bd, C, D


def pack(sc, op: np.ndarray, os: np.ndarray, h: float, omega0: float) -> None:
    """Write the observer's parameters and its initial state (steady, nothing estimated)."""
    o = sc.observer
    J_n, B_n = nominal(sc)
    if o.kind == "pid":
        pid.pack(op, o.kp, o.ki, o.kd, o.N, pid_gain(sc), J_n, B_n, h)
        pid.init_state(os, 0.0, omega0)
        return
    A, B, C, D = discrete_system(sc, h)
    lti.pack(op, A, B, C, D)
    lti.init_state(os, lti.steady_state(A, B, B_n * omega0, 0.0, omega0, h))


def own_dynamics(sc, h: float) -> np.ndarray:
    """The matrix of the observer's own discrete dynamics (inputs held at zero).

    For the PID it is read off the compiled step itself, probing it with unit states, so the
    check covers the very update the kernel runs.
    """
    if sc.observer.kind != "pid":
        return discrete_system(sc, h)[0]
    op = np.zeros(P_BLOCK)
    o = sc.observer
    J_n, B_n = nominal(sc)
    pid.pack(op, o.kp, o.ki, o.kd, o.N, pid_gain(sc), J_n, B_n, h)
    # without integral action the integrator state feeds nothing back: leave it out, or its
    # eigenvalue of exactly 1 would read as marginal stability
    idx = (pid.TH_N, pid.W_N, pid.XD) if o.ki == 0.0 else (pid.TH_N, pid.W_N, pid.XI, pid.XD)
    A = np.zeros((len(idx), len(idx)))
    for c, k in enumerate(idx):
        os = np.zeros(S_BLOCK)
        os[k] = 1.0
        pid.step(op, os, 0.0, 0.0, h)
        A[:, c] = [os[j] for j in idx]
    return A


def check_stable(sc, h: float, origin: str) -> None:
    """Refuse an observer whose discrete loop has a pole on or outside the unit circle."""
    rho, z = lti.spectral_radius(own_dynamics(sc, h))
    if rho < 1.0 - 1e-12 and np.all(np.isfinite(z)):
        return
    s = complex(np.log(z)) / h if z != 0 else complex("nan")
    o = sc.observer
    knobs = {
        "pid": f"kp={o.kp:g}, ki={o.ki:g}, kd={o.kd:g}, N={o.N:g}",
        "dob": f"q_order={o.q_order}, cutoff_hz={o.cutoff_hz:g}",
        "eso": f"bandwidth_hz={o.bandwidth_hz:g}",
        "kalman": f"process_noise={o.process_noise:g}, measurement_noise={o.measurement_noise:g}",
    }[o.kind]
    raise ScenarioError(
        f"{origin}: observer {o.kind} with {knobs} is unstable at {1 / h:g} Hz: pole at "
        f"|z| = {rho:.4g} (s = {s.real:.4g}{s.imag:+.4g}j rad/s); allowed: settings whose loop "
        f"has every pole inside the unit circle (try drillsense tune {o.kind} --bandwidth HZ)"
    )


def loop_tf(sc, h: float | None = None):
    """The analytic transfer function T_hat / T_d of the observer's linear loop.

    Continuous for pid (REFERENCE.md section 3), dob (Q) and eso (w_o^3/(s+w_o)^3); for the
    Kalman filter, discrete at the sample period h: the filter's response to theta times the
    plant's sampled response to T_d.
    """
    import control

    o = sc.observer
    J_n, B_n = nominal(sc)
    if o.kind == "pid":
        return pid.loop_tf(J_n, B_n, o.kp, o.ki, o.kd, o.N, pid_gain(sc))
    if o.kind == "dob":
        return dob.loop_tf(o.q_order, o.cutoff_hz)
    if o.kind == "eso":
        return eso.loop_tf(o.bandwidth_hz)
    if h is None:
        h = sc.control_dt
    A, B, _, C = kalman.model(J_n, B_n, h)
    L = kalman.gain(J_n, B_n, h, o.process_noise, measurement_noise(sc), torque_noise(sc))
    filt = control.ss(A - L @ C, L, np.array([[0.0, 0.0, 1.0]]), 0.0, h)
    # theta / T_d of the plant, sampled; kept in state-space form (a slow filter has poles
    # too close to z = 1 for a transfer-function polynomial to hold them)
    plant = control.ss([[0.0, 1.0], [0.0, -B_n / J_n]], [[0.0], [-1.0 / J_n]], [[1.0, 0.0]], 0.0)
    return filt * control.sample_system(plant, h, "zoh")
