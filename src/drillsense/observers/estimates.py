"""What every observer shares: its nominal model, and the estimates T_hat and B_hat.

Every observer reads the measured electrical torque T_e (eq 14 from measured currents and
angle) and the measured rotor angle theta_m at the observer's sample rate, and returns its
disturbance estimate T_hat (N*m). The friction estimate is the same for all of them:
B_hat = B_n + T_hat / omega_m, with omega_m the speed from the measured angle, low-passed,
and held below a minimum speed (where dividing by the speed means nothing).

The observer's blocks in the kernel's vectors start with the shared slots below; the kind's
own slots follow (:mod:`.dispatch` gives the sizes).
"""

from __future__ import annotations

import math

from numba import njit

P_ENGINE, P_B_N, P_OMEGA_MIN, P_SPEED_ALPHA = range(4)
P_HEAD = 4
S_T_HAT, S_B_HAT, S_OMEGA_F, S_THETA_PREV = range(4)
S_HEAD = 4


def nominal(sc) -> tuple[float, float]:
    """J_n, B_n of the observer's nominal model ("motor": the rotor's J with the bit and chuck
    through the gearbox, :attr:`Scenario.inertia`)."""
    o, m = sc.observer, sc.motor
    J_n = sc.inertia if o.J_nominal == "motor" else float(o.J_nominal)
    B_n = m.B if o.B_nominal == "motor" else float(o.B_nominal)
    return J_n, B_n


def pack_head(sc, params, state, engine: int, h: float, omega0: float) -> None:
    """The shared slots: the engine, B_n, the minimum speed, the speed filter; steady state."""
    params[P_ENGINE] = engine
    params[P_B_N] = nominal(sc)[1]
    params[P_OMEGA_MIN] = sc.observer.omega_min_rpm * math.pi / 30.0
    params[P_SPEED_ALPHA] = 1.0 - math.exp(-2.0 * math.pi * sc.sensors.speed_filter_hz * h)
    state[S_T_HAT] = state[S_B_HAT] = state[S_THETA_PREV] = 0.0
    state[S_OMEGA_F] = omega0


@njit(cache=True, inline="always")
def friction_step(params, state, t_hat: float, theta_m: float, h: float) -> float:
    """One sample of B_hat = B_n + T_hat / omega_m, omega_m from the measured angle (filtered);
    held below the minimum speed. Stores T_hat and B_hat; returns B_hat."""
    state[S_OMEGA_F] += params[P_SPEED_ALPHA] * (
        (theta_m - state[S_THETA_PREV]) / h - state[S_OMEGA_F]
    )
    state[S_THETA_PREV] = theta_m
    w = state[S_OMEGA_F]
    if abs(w) >= params[P_OMEGA_MIN] and w != 0.0:
        state[S_B_HAT] = params[P_B_N] + t_hat / w
    state[S_T_HAT] = t_hat
    return state[S_B_HAT]
