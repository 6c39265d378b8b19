"""Discrete linear observers in state-space form, as the kernel runs them.

The disturbance observer, the extended state observer and the Kalman filter are all linear
systems from the measured (T_e, theta_m) to the estimates (T_hat, omega_hat):
x[k+1] = A x[k] + B u[k], y[k] = C x[k] + D u[k]. Each observer module builds its matrices;
this module packs them into the kernel's parameter block and steps them.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from scipy.linalg import expm

MAX_N = 6
# parameter block: the order, then A (MAX_N x MAX_N), B (MAX_N x 2), C (2 x MAX_N), D (2 x 2)
P_N_STATES = 0
P_A = 1
P_B = P_A + MAX_N * MAX_N
P_C = P_B + 2 * MAX_N
P_D = P_C + 2 * MAX_N
P_SIZE = P_D + 4
# state block: x, then as much scratch space
S_X = 0
S_SIZE = 2 * MAX_N


def pack(params: np.ndarray, A, B, C, D) -> None:
    """Write a discrete system (n <= MAX_N states, 2 inputs, 2 outputs) into block ``params``."""
    A, B, C, D = (np.atleast_2d(np.asarray(m, float)) for m in (A, B, C, D))
    n = A.shape[0]
    if n > MAX_N or B.shape != (n, 2) or C.shape != (2, n) or D.shape != (2, 2):
        raise ValueError(f"observer system of order {n} with shapes {B.shape}, {C.shape}")
    params[:P_SIZE] = 0.0
    params[P_N_STATES] = n
    for r in range(n):
        params[P_A + r * MAX_N : P_A + r * MAX_N + n] = A[r]
        params[P_B + 2 * r : P_B + 2 * r + 2] = B[r]
    params[P_C : P_C + n] = C[0]
    params[P_C + MAX_N : P_C + MAX_N + n] = C[1]
    params[P_D : P_D + 4] = D.ravel()


def steady_state(A, B, te0: float, theta0: float, omega0: float, h: float) -> np.ndarray:
    """The state that the observer would hold after a long steady run: inputs T_e = te0 and
    theta = theta0 + omega0 * t, so that it starts with nothing to correct.

    For x[k+1] = A x + B (u0 + u1 k h) the trajectory is x_k = a + b k with
    b = (I - A)^-1 B u1 h and a = (I - A)^-1 (B u0 - b).
    """
    n = A.shape[0]
    m = np.eye(n) - A
    b = np.linalg.solve(m, B @ np.array([0.0, omega0]) * h)
    return np.linalg.solve(m, B @ np.array([te0, theta0]) - b)


def init_state(state: np.ndarray, x0: np.ndarray) -> None:
    state[:S_SIZE] = 0.0
    state[S_X : S_X + len(x0)] = x0


@njit(cache=True, inline="always")
def step(params, state, T_e: float, theta_m: float) -> float:
    """One sample: T_hat from the current state (the first output), then x <- A x + B u."""
    n = int(params[P_N_STATES])
    y0 = params[P_D] * T_e + params[P_D + 1] * theta_m
    for c in range(n):
        y0 += params[P_C + c] * state[S_X + c]
    for r in range(n):
        acc = params[P_B + 2 * r] * T_e + params[P_B + 2 * r + 1] * theta_m
        for c in range(n):
            acc += params[P_A + r * MAX_N + c] * state[S_X + c]
        state[S_X + MAX_N + r] = acc
    for r in range(n):
        state[S_X + r] = state[S_X + MAX_N + r]
    return y0


def spectral_radius(A) -> tuple[float, complex]:
    """Largest eigenvalue magnitude of A and that eigenvalue."""
    ev = np.linalg.eigvals(np.atleast_2d(A))
    k = int(np.argmax(np.abs(ev)))
    return float(abs(ev[k])), complex(ev[k])


def zoh(A, B, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation: the exponential of the augmented matrix [[A, B], [0, 0]]
    (what scipy's cont2discrete and python-control's sample_system compute)."""
    n, m = A.shape[0], B.shape[1]
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = A
    aug[:n, n:] = B
    e = expm(h * aug)
    return e[:n, :n], e[:n, n:]
