"""The paper's disturbance observer (after Lee & Ahn): a nominal model tracked by a PID.

A nominal mechanical model J_n d(omega_n)/dt = T_e - B_n omega_n - T_hat is driven by the
electrical torque T_e computed from the measured phase currents and rotor angle (eq 14). A
PID in parallel form with a first-order derivative filter acts on the position error
e = g (theta_n - theta_m), g = P/2 for an error in electrical radians or 1 in mechanical
radians; its output is the disturbance-torque estimate T_hat, fed back into the nominal model.

Linear loop (docs/PHYSICS.md), exact when J_n = J and B_n = B::

    T_hat / T_d = g C(s) / (J s^2 + B s + g C(s)),   C(s) = K_p + K_i/s + K_d N s/(s + N)

where T_d = T_L + (B_plant - B_n) omega is the total disturbance.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .estimates import nominal
from .kind import ENGINE_PID, ObserverKind

# its own slots, after the shared ones (estimates.py) in the observer's blocks
P_KP, P_KI, P_KD, P_N, P_GAIN, P_J_N, P_B_N, P_AD = range(8)
P_SIZE = 8
S_THETA_N, S_OMEGA_N, S_XI, S_XD = range(4)
S_SIZE = 4


def error_gain(sc) -> float:
    """g: the position error's unit, electrical (P/2) or mechanical (1) radians."""
    return float(sc.motor.pole_pairs) if sc.observer.error_angle == "electrical" else 1.0


def pack_gains(params, sc, h: float) -> None:
    """Write the PID observer's parameters for sample period h."""
    o = sc.observer
    J_n, B_n = nominal(sc)
    params[P_KP], params[P_KI], params[P_KD], params[P_N], params[P_GAIN] = (
        o.kp,
        o.ki,
        o.kd,
        o.N,
        error_gain(sc),
    )
    params[P_J_N], params[P_B_N] = J_n, B_n
    params[P_AD] = 1.0 - math.exp(-o.N * h)


def pack(sc, params, state, h: float, omega0: float) -> None:
    """The gains; the nominal model starts on the measured rotor, nothing estimated."""
    pack_gains(params, sc, h)
    state[S_THETA_N], state[S_OMEGA_N], state[S_XI], state[S_XD] = (
        0.0,
        omega0,
        0.0,
        0.0,
    )


@njit(cache=True, inline="always")
def step(params, state, T_e: float, theta_m: float, h: float) -> float:
    """One sample of the observer: update the estimate, then advance the nominal model by h.

    Returns T_hat (N*m).
    """
    e = params[P_GAIN] * (state[S_THETA_N] - theta_m)
    kd_n = params[P_KD] * params[P_N]
    t_hat = params[P_KP] * e + params[P_KI] * state[S_XI] + kd_n * (e - state[S_XD])
    state[S_XI] += e * h
    state[S_XD] += params[P_AD] * (e - state[S_XD])
    w_n = state[S_OMEGA_N]
    w_new = w_n + h * (T_e - params[P_B_N] * w_n - t_hat) / params[P_J_N]
    state[S_THETA_N] += 0.5 * h * (w_n + w_new)
    state[S_OMEGA_N] = w_new
    return t_hat


def own_dynamics(sc, h: float) -> np.ndarray:
    """The matrix of the observer's discrete dynamics, read off the compiled step itself by
    probing it with unit states, so the check covers the very update the kernel runs."""
    params = np.zeros(P_SIZE)
    pack_gains(params, sc, h)
    # without integral action the integrator state feeds nothing back: leave it out, or its
    # eigenvalue of exactly 1 would read as marginal stability
    idx = (
        (S_THETA_N, S_OMEGA_N, S_XD)
        if sc.observer.ki == 0.0
        else (S_THETA_N, S_OMEGA_N, S_XI, S_XD)
    )
    A = np.zeros((len(idx), len(idx)))
    for c, k in enumerate(idx):
        state = np.zeros(S_SIZE)
        state[k] = 1.0
        step(params, state, 0.0, 0.0, h)
        A[:, c] = [state[j] for j in idx]
    return A


def continuous(sc) -> tuple:
    """The observer in continuous time, (A, B, C, D) from (T_e, theta_m) to (T_hat, omega_n),
    states (theta_n, omega_n, xi, xd) (without xi when K_i = 0: it would feed nothing back):

        e = g (theta_n - theta_m),  T_hat = K_p e + K_i xi + K_d N (e - xd)
        theta_n' = omega_n,  J_n omega_n' = T_e - B_n omega_n - T_hat,  xi' = e,
        xd' = N (e - xd)
    """
    o = sc.observer
    J, B = nominal(sc)
    g, n, kd_n = error_gain(sc), o.N, o.kd * o.N
    k = o.kp + kd_n  # T_hat per unit of e
    A = np.array([
        [0.0, 1.0, 0.0, 0.0],
        [-k * g / J, -B / J, -o.ki / J, kd_n / J],
        [g, 0.0, 0.0, 0.0],
        [n * g, 0.0, 0.0, -n],
    ])  # fmt: skip
    Bm = np.array([[0.0, 0.0], [1.0 / J, k * g / J], [0.0, -g], [0.0, -n * g]])
    C = np.array([[k * g, 0.0, o.ki, -kd_n], [0.0, 1.0, 0.0, 0.0]])
    D = np.array([[0.0, -k * g], [0.0, 0.0]])
    if o.ki == 0.0:
        keep = [0, 1, 3]
        return A[np.ix_(keep, keep)], Bm[keep], C[:, keep], D
    return A, Bm, C, D


def closed_loop(J: float, B: float, kp: float, ki: float, kd: float, n: float, gain: float):
    """T_hat / T_d of the loop for a nominal model J, B, as a python-control TransferFunction."""
    import control  # the analysis tools need it, a simulation does not

    s = control.tf("s")
    c = gain * (kp + ki / s + kd * n * s / (s + n))
    plant = 1 / (J * s**2 + B * s)
    return control.minreal(c * plant / (1 + c * plant), verbose=False)


def loop_tf(sc, h: float | None = None):
    """T_hat / T_d of the scenario's observer loop (continuous)."""
    o = sc.observer
    J_n, B_n = nominal(sc)
    return closed_loop(J_n, B_n, o.kp, o.ki, o.kd, o.N, error_gain(sc))


def gains_for_pole(J: float, B: float, w0: float, g: float) -> dict:
    """PID gains and derivative filter placing all four poles of the loop at -w0.

    With the filter, the loop's characteristic polynomial is
    J s^4 + (J N + B) s^3 + (B N + g K_p + g K_d N) s^2 + g (K_p N + K_i) s + g K_i N;
    matching J (s + w0)^4 term by term gives N, K_i, K_p, K_d in turn.
    """
    N = 4.0 * w0 - B / J
    ki = J * w0**4 / (g * N)
    kp = (4.0 * J * w0**3 - g * ki) / (g * N)
    kd = (6.0 * J * w0**2 - B * N - g * kp) / (g * N)
    return {"kp": kp, "ki": ki, "kd": kd, "N": N}


def _with_pole(sc, w0: float) -> dict:
    J_n, B_n = nominal(sc)
    return gains_for_pole(J_n, B_n, w0, error_gain(sc))


KIND = ObserverKind(
    name="pid",
    engine=ENGINE_PID,
    settings=("kp", "ki", "kd", "N", "error_angle"),
    knob="pole",
    knob_range=(1.0, 5e3),
    with_knob=_with_pole,
    pack=pack,
    own_dynamics=own_dynamics,
    loop_tf=loop_tf,
    continuous=continuous,
)
