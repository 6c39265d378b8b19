"""Discrete Kalman filter with the disturbance torque as an augmented random-walk state.

Model, sampled with a zero-order hold at the observer's rate h: x = (theta, omega, T_d),
theta' = omega, J_n omega' = T_e - B_n omega - T_d, T_d' = white noise of intensity q
((N*m)^2/s, ``process_noise``). The measured T_e carries the current sensors' white error
(std k_e/sqrt(2) * current_noise_std per sample, a nominal 1 mA when the sensors are ideal),
which the filter treats as process noise on omega; measurement theta_m with variance r (rad^2,
``measurement_noise``; by default the encoder's quantisation variance (2 pi / counts)^2 / 12).
The steady-state predictor gain L comes from the discrete algebraic Riccati equation (scipy);
the filter is x[k+1] = A x + B T_e + L (theta_m - C x), T_hat = x3, omega_hat = x2.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_discrete_are

from .lti import zoh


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
    A, _, G, C = model(J_n, B_n, h)
    Q = process_covariance(G, h, q, torque_noise)
    R = np.array([[r]])
    P = solve_discrete_are(A.T, C.T, Q, R)
    return A @ P @ C.T @ np.linalg.inv(C @ P @ C.T + R)


def discrete(J_n: float, B_n: float, h: float, q: float, r: float, torque_noise: float):
    """(A, B, C, D) of the filter from (T_e, theta_m) to (T_hat, omega_hat), discrete."""
    A, B, _, C = model(J_n, B_n, h)
    L = gain(J_n, B_n, h, q, r, torque_noise)
    Ao = A - L @ C
    Bo = np.hstack([B, L])
    Co = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
    return Ao, Bo, Co, np.zeros((2, 2))
