"""Discrete linear observers in state-space form, as the kernel runs them.

The disturbance observer, the extended state observer and the Kalman filter are all linear
systems from the measured (T_e, theta_m) to the estimates (T_hat, omega_hat):
x[k+1] = A x[k] + B u[k], y[k] = C x[k] + D u[k]. Each observer module builds its matrices;
this module packs them into the kernel's parameter block and steps them.
"""

from __future__ import annotations

import numpy as np
from numba import njit

MAX_N = 6
N_STATES = 0
A0 = 1
B0 = A0 + MAX_N * MAX_N
C0 = B0 + 2 * MAX_N
D0 = C0 + 2 * MAX_N
SIZE = D0 + 4

T_HAT, B_HAT = 4, 5  # the state slots every observer shares
W_HAT = 3  # the observer's own speed estimate (kept for inspection)
X0 = 6  # the state vector, then as much scratch space
STATE_SIZE = X0 + 2 * MAX_N


def pack(op: np.ndarray, A, B, C, D) -> None:
    """Write a discrete system (n <= MAX_N states, 2 inputs, 2 outputs) into block ``op``."""
    A, B, C, D = (np.atleast_2d(np.asarray(m, float)) for m in (A, B, C, D))
    n = A.shape[0]
    if n > MAX_N or B.shape != (n, 2) or C.shape != (2, n) or D.shape != (2, 2):
        raise ValueError(f"observer system of order {n} with shapes {B.shape}, {C.shape}")
    op[:SIZE] = 0.0
    op[N_STATES] = n
    for r in range(n):
        op[A0 + r * MAX_N : A0 + r * MAX_N + n] = A[r]
        op[B0 + 2 * r : B0 + 2 * r + 2] = B[r]
    op[C0 : C0 + n] = C[0]
    op[C0 + MAX_N : C0 + MAX_N + n] = C[1]
    op[D0 : D0 + 4] = D.ravel()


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


def init_state(os: np.ndarray, x0: np.ndarray) -> None:
    os[:] = 0.0
    os[X0 : X0 + len(x0)] = x0


@njit(cache=True, inline="always")
def step(op, os, T_e: float, theta_m: float) -> float:
    """One sample: outputs from the current state, then x <- A x + B u. Returns T_hat."""
    n = int(op[N_STATES])
    y0 = op[D0] * T_e + op[D0 + 1] * theta_m
    y1 = op[D0 + 2] * T_e + op[D0 + 3] * theta_m
    for c in range(n):
        y0 += op[C0 + c] * os[X0 + c]
        y1 += op[C0 + MAX_N + c] * os[X0 + c]
    for r in range(n):
        acc = op[B0 + 2 * r] * T_e + op[B0 + 2 * r + 1] * theta_m
        for c in range(n):
            acc += op[A0 + r * MAX_N + c] * os[X0 + c]
        os[X0 + MAX_N + r] = acc
    for r in range(n):
        os[X0 + r] = os[X0 + MAX_N + r]
    os[T_HAT] = y0
    os[W_HAT] = y1
    return y0


def spectral_radius(A) -> tuple[float, complex]:
    """Largest eigenvalue magnitude of A and that eigenvalue."""
    ev = np.linalg.eigvals(np.atleast_2d(A))
    k = int(np.argmax(np.abs(ev)))
    return float(abs(ev[k])), complex(ev[k])


def zoh(A, B, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation (python-control's sample_system)."""
    import control

    n = A.shape[0]
    sysd = control.sample_system(control.ss(A, B, np.eye(n), np.zeros((n, B.shape[1]))), h, "zoh")
    return np.asarray(sysd.A), np.asarray(sysd.B)
