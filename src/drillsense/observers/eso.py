"""Linear extended state observer after Gao, parameterised by its bandwidth w_o.

The plant theta'' = b0 (T_e - B_n theta') + f with b0 = 1/J_n and the total disturbance
f = -T_d / J_n is observed with the extended state z = (theta, omega, f):

    z1' = z2 + beta1 (theta - z1)
    z2' = z3 + b0 (T_e - B_n z2) + beta2 (theta - z1)
    z3' = beta3 (theta - z1)

With a = B_n/J_n the error dynamics have the characteristic polynomial
s^3 + (a + beta1) s^2 + (a beta1 + beta2) s + beta3; the gains beta1 = 3 w_o - a,
beta2 = 3 w_o^2 - a beta1, beta3 = w_o^3 place all three poles at -w_o (Gao's bandwidth
parameterisation). Then T_hat = -J_n z3 and T_hat / T_d = w_o^3 / (s + w_o)^3 exactly.
"""

from __future__ import annotations

import math

import numpy as np

from .estimates import nominal
from .kind import state_space_kind


def gains(J_n: float, B_n: float, bandwidth_hz: float) -> tuple[float, float, float]:
    w = 2.0 * math.pi * bandwidth_hz
    a = B_n / J_n
    b1 = 3.0 * w - a
    b2 = 3.0 * w * w - a * b1
    return b1, b2, w**3


def continuous(J_n: float, B_n: float, bandwidth_hz: float):
    """(A, B, C, D) of the ESO from (T_e, theta_m) to (T_hat, omega_hat)."""
    b1, b2, b3 = gains(J_n, B_n, bandwidth_hz)
    b0 = 1.0 / J_n
    A = np.array([[-b1, 1.0, 0.0], [-b2, -b0 * B_n, 1.0], [-b3, 0.0, 0.0]])
    B = np.array([[0.0, b1], [b0, b2], [0.0, b3]])
    C = np.array([[0.0, 0.0, -J_n], [0.0, 1.0, 0.0]])
    return A, B, C, np.zeros((2, 2))


def closed_loop(bandwidth_hz: float):
    """T_hat / T_d of the ESO's linear loop: w_o^3 / (s + w_o)^3."""
    import control

    w = 2.0 * math.pi * bandwidth_hz
    return control.tf([w**3], np.poly([-w] * 3).tolist())


def system(sc):
    """The scenario's ESO, continuous."""
    J_n, B_n = nominal(sc)
    return continuous(J_n, B_n, sc.observer.bandwidth_hz)


KIND = state_space_kind(
    "eso",
    ("bandwidth_hz",),
    "bandwidth_hz",
    (0.05, 2e3),
    lambda sc, h: closed_loop(sc.observer.bandwidth_hz),
    continuous=system,
)
