"""Discrete Kalman filter with the disturbance torque as an augmented random-walk state.

Model, sampled with a zero-order hold at the observer's rate h: x = (theta, omega, T_d),
theta' = omega, J_n omega' = T_e - B_n omega - T_d, T_d' = white noise of intensity q
((N*m)^2/s, ``process_noise``). The measured T_e carries the current sensors' white error
(std (k_e/2) sqrt(7/3) current_noise_std per sample: both driven phases and the open one's
ramp; a nominal 1 mA when the sensors are ideal), which the filter treats as process noise on
omega; measurement theta_m with variance r (rad^2, ``measurement_noise``; by default the
encoder's quantisation variance (2 pi / counts)^2 / 12, a nominal 4096 counts if ideal).
The steady-state predictor gain L comes from the discrete algebraic Riccati equation (scipy);
the filter is x[k+1] = A x + B T_e + L (theta_m - C x), T_hat = x3, omega_hat = x2.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from ..errors import ScenarioError
from .estimates import nominal
from .kind import state_space_kind
from .statespace import zoh


def model(
    J_n: float, B_n: float, h: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The sampled model: A, B (input T_e), G (noise inputs: the measured torque's error,
    the disturbance walk), C."""
    Ac = np.array([[0.0, 1.0, 0.0], [0.0, -B_n / J_n, -1.0 / J_n], [0.0, 0.0, 0.0]])
    Bc = np.array([[0.0], [1.0 / J_n], [0.0]])
    A, B = zoh(Ac, Bc, h)
    G = np.hstack([B, np.array([[0.0], [0.0], [1.0]])])
    C = np.array([[1.0, 0.0, 0.0]])
    return A, B, G, C


def process_covariance(G: np.ndarray, h: float, q: float, torque_noise: float) -> np.ndarray:
    """Per-step covariance: the measured torque's white error (std ``torque_noise`` N*m per
    sample) enters like T_e; the disturbance walks with variance q h per step."""
    return G @ np.diag([torque_noise**2, q * h]) @ G.T


def gain(J_n: float, B_n: float, h: float, q: float, r: float, torque_noise: float) -> np.ndarray:
    """Steady-state predictor gain L (3 x 1) from the discrete algebraic Riccati equation."""
    from scipy.linalg import solve_discrete_are  # here: only the Kalman filter needs it

    A, _, G, C = model(J_n, B_n, h)
    Q = process_covariance(G, h, q, torque_noise)
    R = np.array([[r]])
    try:
        with np.errstate(all="ignore"), warnings.catch_warnings():
            # scipy's own warning on a degenerate equation is said below, in one line
            warnings.simplefilter("ignore", RuntimeWarning)
            P = solve_discrete_are(A.T, C.T, Q, R)
            L = A @ P @ C.T @ np.linalg.inv(C @ P @ C.T + R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ScenarioError(
            f"observer kalman: no steady-state gain for J_nominal = {J_n:g}, B_nominal = "
            f"{B_n:g}, process_noise = {q:g}, measurement noise {r:g} at h = {h:g} s "
            f"({exc}); allowed: settings whose Riccati equation has a finite solution"
        ) from None
    if not np.all(np.isfinite(L)):
        raise ScenarioError(
            f"observer kalman: the gain for process_noise = {q:g} is not finite; allowed: "
            "settings whose Riccati equation has a finite solution"
        )
    return L


def discrete(J_n: float, B_n: float, h: float, q: float, r: float, torque_noise: float):
    """(A, B, C, D) of the filter from (T_e, theta_m) to (T_hat, omega_hat), discrete."""
    A, B, _, C = model(J_n, B_n, h)
    L = gain(J_n, B_n, h, q, r, torque_noise)
    Ao = A - L @ C
    Bo = np.hstack([B, L])
    Co = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
    return Ao, Bo, Co, np.zeros((2, 2))


def measurement_noise(sc) -> float:
    """The angle variance the filter assumes (rad^2): the setting, else the quantisation's."""
    o = sc.observer
    return o.measurement_noise or sc.sensors.angle_variance(sc.motor.pole_pairs)


def torque_noise(sc) -> float:
    """Std of the measured T_e's error per sample (N*m) that the filter assumes: each phase's
    current noise through eq 14, (k_e/2) sigma_i sqrt(f_a^2 + f_b^2 + f_c^2), the driven
    phases at +-1 and the open one's ramp with a mean square of 1/3: (k_e/2) sigma_i
    sqrt(7/3). sigma_i is ``observer.current_noise``, else the sensors' (1 mA if ideal)."""
    sigma = sc.observer.current_noise or sc.sensors.current_noise_std or 1e-3
    return 0.5 * sc.motor.k_e * sigma * math.sqrt(7.0 / 3.0)


def scenario_gain(sc, h: float) -> np.ndarray:
    """The steady-state gain for the scenario's nominal model, noise settings and sensors."""
    J_n, B_n = nominal(sc)
    return gain(J_n, B_n, h, sc.observer.process_noise, measurement_noise(sc), torque_noise(sc))


def system(sc, h: float):
    """The filter at sample period h."""
    J_n, B_n = nominal(sc)
    q = sc.observer.process_noise
    return discrete(J_n, B_n, h, q, measurement_noise(sc), torque_noise(sc))


def loop_tf(sc, h: float):
    """T_hat / T_d of the filter's loop, discrete at h: the filter's response to theta times
    the plant's sampled response to T_d (kept in state-space form: a slow filter has poles too
    close to z = 1 for a transfer-function polynomial to hold them)."""
    import control

    J_n, B_n = nominal(sc)
    A, _, _, C = model(J_n, B_n, h)
    L = scenario_gain(sc, h)
    filt = control.ss(A - L @ C, L, np.array([[0.0, 0.0, 1.0]]), 0.0, h)
    plant = control.ss([[0.0, 1.0], [0.0, -B_n / J_n]], [[0.0], [-1.0 / J_n]], [[1.0, 0.0]], 0.0)
    return filt * control.sample_system(plant, h, "zoh")


KIND = state_space_kind(
    "kalman",
    ("process_noise", "measurement_noise", "current_noise"),
    "process_noise",
    (1e-14, 1e9),
    loop_tf,
    discrete=system,
)
