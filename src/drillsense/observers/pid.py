"""The paper's disturbance observer (after Lee & Ahn): a nominal model tracked by a PID.

A nominal mechanical model J_n d(omega_n)/dt = T_e - B_n omega_n - T_hat is driven by the
electrical torque T_e computed from the measured phase currents and rotor angle (eq 14). A
PID in parallel form with a first-order derivative filter acts on the position error
e = g (theta_n - theta_m), g = P/2 for an error in electrical radians or 1 in mechanical
radians; its output is the disturbance-torque estimate T_hat, fed back into the nominal model.

Linear loop (REFERENCE.md section 3), exact when J_n = J and B_n = B::

    T_hat / T_d = g C(s) / (J s^2 + B s + g C(s)),   C(s) = K_p + K_i/s + K_d N s/(s + N)

where T_d = T_L + (B_plant - B_n) omega is the total disturbance.
"""

from __future__ import annotations

import math

from numba import njit

# parameter block of the observer inside the kernel's parameter vector
KP, KI, KD, N, GAIN, J_N, B_N, AD = range(8)
# state block (T_hat and B_hat sit in the slots every observer shares)
TH_N, W_N, XI, XD, T_HAT, B_HAT = range(6)


def pack(
    op,
    kp: float,
    ki: float,
    kd: float,
    n: float,
    gain: float,
    J_n: float,
    B_n: float,
    h: float,
) -> None:
    """Write the PID observer's parameters into the kernel's observer block ``op``."""
    op[KP], op[KI], op[KD], op[N], op[GAIN] = kp, ki, kd, n, gain
    op[J_N], op[B_N] = J_n, B_n
    op[AD] = 1.0 - math.exp(-n * h)


def init_state(os, theta_m: float, omega: float) -> None:
    """Start the nominal model on the measured rotor, with no disturbance estimated."""
    os[TH_N], os[W_N], os[XI], os[XD], os[T_HAT] = theta_m, omega, 0.0, 0.0, 0.0
    os[B_HAT] = 0.0


@njit(cache=True, inline="always")
def step(op, os, T_e: float, theta_m: float, h: float) -> float:
    """One sample of the observer: update the estimate, then advance the nominal model by h.

    Returns T_hat (N*m).
    """
    e = op[GAIN] * (os[TH_N] - theta_m)
    kd_n = op[KD] * op[N]
    t_hat = op[KP] * e + op[KI] * os[XI] + kd_n * (e - os[XD])
    os[XI] += e * h
    os[XD] += op[AD] * (e - os[XD])
    w_n = os[W_N]
    w_new = w_n + h * (T_e - op[B_N] * w_n - t_hat) / op[J_N]
    os[TH_N] += 0.5 * h * (w_n + w_new)
    os[W_N] = w_new
    os[T_HAT] = t_hat
    return t_hat


def loop_tf(J: float, B: float, kp: float, ki: float, kd: float, n: float, gain: float):
    """T_hat / T_d of the observer's linear loop as a python-control TransferFunction."""
    import control  # imported here: a plain simulation does not need it (start-up, memory)

    s = control.tf("s")
    c = gain * (kp + ki / s + kd * n * s / (s + n))
    plant = 1 / (J * s**2 + B * s)
    return control.minreal(c * plant / (1 + c * plant), verbose=False)
