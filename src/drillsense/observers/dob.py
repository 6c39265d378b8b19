"""Disturbance observer after Ohnishi: the nominal inverse model behind a low-pass Q filter.

T_hat = Q(s) [T_e - (J_n s^2 + B_n s) theta_m],  Q(s) = (w_c / (s + w_c))^n, n >= 2

so that Q (J_n s^2 + B_n s) is proper and no derivative of the measured angle is taken. With a
nominal model equal to the plant the linear loop is exactly T_hat / T_d = Q(s). The speed
estimate is omega_hat = s Q(s) theta_m.

Realisation (states in physical units): a chain of n first-order lags on T_e (x_1..x_n,
x_n = Q T_e) and one on theta_m (y_1..y_n, y_n = Q theta_m); then
s y_n = w_c (y_{n-1} - y_n) and s^2 y_n = w_c^2 (y_{n-2} - 2 y_{n-1} + y_n), y_0 = theta_m.
"""

from __future__ import annotations

import math

import numpy as np

from .estimates import nominal
from .kind import state_space_kind


def continuous(J_n: float, B_n: float, order: int, cutoff_hz: float):
    """(A, B, C, D) of the DOB from (T_e, theta_m) to (T_hat, omega_hat)."""
    n = order
    w = 2.0 * math.pi * cutoff_hz
    A = np.zeros((2 * n, 2 * n))
    B = np.zeros((2 * n, 2))
    for k in range(n):
        A[k, k] = -w
        A[n + k, n + k] = -w
        if k == 0:
            B[0, 0] = w
            B[n, 1] = w
        else:
            A[k, k - 1] = w
            A[n + k, n + k - 1] = w
    C = np.zeros((2, 2 * n))
    D = np.zeros((2, 2))

    def y(idx: int, row: np.ndarray, d: np.ndarray, gain: float) -> None:
        # add gain * y_idx (y_0 is the input theta) to an output row
        if idx == 0:
            d[1] += gain
        else:
            row[n + idx - 1] += gain

    # s y_n and s^2 y_n in terms of states and input
    sy = np.zeros(2 * n)
    sy_d = np.zeros(2)
    y(n - 1, sy, sy_d, w)
    y(n, sy, sy_d, -w)
    s2y = np.zeros(2 * n)
    s2y_d = np.zeros(2)
    y(n - 2, s2y, s2y_d, w * w)
    y(n - 1, s2y, s2y_d, -2.0 * w * w)
    y(n, s2y, s2y_d, w * w)
    C[0, n - 1] = 1.0  # Q T_e
    C[0] -= J_n * s2y + B_n * sy
    D[0] -= J_n * s2y_d + B_n * sy_d
    C[1] = sy
    D[1] = sy_d
    return A, B, C, D


def q_filter(order: int, cutoff_hz: float):
    """Q(s) = (w_c / (s + w_c))^n as a python-control TransferFunction."""
    import control

    w = 2.0 * math.pi * cutoff_hz
    return control.tf([w**order], np.poly([-w] * order).tolist())


def system(sc):
    """The scenario's DOB, continuous."""
    J_n, B_n = nominal(sc)
    return continuous(J_n, B_n, sc.observer.q_order, sc.observer.cutoff_hz)


KIND = state_space_kind(
    "dob",
    ("q_order", "cutoff_hz"),
    "cutoff_hz",
    (0.05, 2e3),
    # with a nominal model equal to the plant, T_hat / T_d = Q(s) exactly
    lambda sc, h: q_filter(sc.observer.q_order, sc.observer.cutoff_hz),
    continuous=system,
)
