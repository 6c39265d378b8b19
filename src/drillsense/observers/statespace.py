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
# parameter block: the order, then A (MAX_N x MAX_N), B (MAX_N x 2), C (2 x MAX_N), D (2 x 2),
# and for continuous control B_END (MAX_N): the angle's weight at the step's end (a first-order
# hold on the angle; B's angle column then weighs its start)
P_N_STATES = 0
P_A = 1
P_B = P_A + MAX_N * MAX_N
P_C = P_B + 2 * MAX_N
P_D = P_C + 2 * MAX_N
P_B_END = P_D + 4
P_SIZE = P_B_END + MAX_N
# state block: x, then as much scratch space
S_X = 0
S_SIZE = 2 * MAX_N


def pack(params: np.ndarray, A, B, C, D, b_end=None) -> None:
    """Write a discrete system (n <= MAX_N states, 2 inputs, 2 outputs) into block ``params``;
    ``b_end``: the angle's weight at the end of the step (continuous control)."""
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
    if b_end is not None:
        params[P_B_END : P_B_END + n] = np.ravel(b_end)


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


def steady_state_foh(A, B, b_end, te0: float, omega0: float, h: float) -> np.ndarray:
    """The steady state of x[k+1] = A x + B (T_e, theta_k) + b_end theta_(k+1) for T_e = te0
    and theta_k = omega0 k h (continuous control's update): x_k = a + b k with
    b = (I - A)^-1 (B_theta + b_end) omega0 h and a = (I - A)^-1 (B_Te te0 + b_end omega0 h - b).
    """
    m = np.eye(A.shape[0]) - A
    b = np.linalg.solve(m, (B[:, 1] + b_end) * omega0 * h)
    return np.linalg.solve(m, B[:, 0] * te0 + b_end * omega0 * h - b)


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


def foh(A, B, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sampling with the inputs linear over each step: x1 = Ad x0 + B0 u0 + B1 u1, from the
    exponential of [[A, B, 0], [0, 0, I], [0, 0, 0]] h (Franklin, Powell & Workman)."""
    from scipy.linalg import expm  # here: the PID observer in discrete control needs no scipy

    n, m = A.shape[0], B.shape[1]
    aug = np.zeros((n + 2 * m, n + 2 * m))
    aug[:n, :n] = A
    aug[:n, n : n + m] = B
    aug[n : n + m, n + m :] = np.eye(m)
    e = expm(h * aug)
    gamma0, gamma1 = e[:n, n : n + m], e[:n, n + m :] / h
    return e[:n, :n], gamma0 - gamma1, gamma1


def zoh(A, B, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation: the exponential of the augmented matrix [[A, B], [0, 0]]
    (what scipy's cont2discrete and python-control's sample_system compute)."""
    from scipy.linalg import expm  # here: the PID observer in discrete control needs no scipy

    n, m = A.shape[0], B.shape[1]
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = A
    aug[:n, n:] = B
    e = expm(h * aug)
    return e[:n, :n], e[:n, n:]


# continuous control updates the observer at every step: there its state and matrices live in
# local tuples of six (unused states are zeros), which LLVM keeps in registers, rather than in
# the state vector, whose loads and stores it cannot reorder past the plant's arrays


@njit(cache=True, inline="always")
def _six(params, at: int):
    return (params[at], params[at + 1], params[at + 2], params[at + 3], params[at + 4],
            params[at + 5])  # fmt: skip


@njit(cache=True, inline="always")
def _column(params, at: int, stride: int):
    return (params[at], params[at + stride], params[at + 2 * stride], params[at + 3 * stride],
            params[at + 4 * stride], params[at + 5 * stride])  # fmt: skip


@njit(cache=True, inline="always")
def matrices(params):
    """(A's rows, B's torque column, B's angle column, the angle's end weight, C's T_hat row,
    D's T_hat row) of the block, as tuples for :func:`advance_local`. Continuous control:
    the torque is held at the step's mean, the angle linear from the step's start to its end
    (``B_END``), exact for a ramp."""
    A = (_six(params, P_A), _six(params, P_A + MAX_N), _six(params, P_A + 2 * MAX_N),
         _six(params, P_A + 3 * MAX_N), _six(params, P_A + 4 * MAX_N),
         _six(params, P_A + 5 * MAX_N))  # fmt: skip
    return (A, _column(params, P_B, 2), _column(params, P_B + 1, 2), _six(params, P_B_END),
            _six(params, P_C), (params[P_D], params[P_D + 1]))  # fmt: skip


@njit(cache=True, inline="always")
def load_local(state):
    return _six(state, S_X)


@njit(cache=True, inline="always")
def store_local(state, x) -> None:
    state[S_X], state[S_X + 1], state[S_X + 2] = x[0], x[1], x[2]
    state[S_X + 3], state[S_X + 4], state[S_X + 5] = x[3], x[4], x[5]


@njit(cache=True, inline="always")
def _dot(a, x) -> float:
    return a[0] * x[0] + a[1] * x[1] + a[2] * x[2] + a[3] * x[3] + a[4] * x[4] + a[5] * x[5]


@njit(cache=True, inline="always")
def advance_local(mats, x, T_e: float, theta_start: float, theta_end: float):
    """:func:`advance` on local tuples: returns (the new x, T_hat)."""
    A, b_te, b_th, b_end, c, d = mats
    u = (T_e, theta_start, theta_end)
    x = (_row(A[0], x, b_te[0], b_th[0], b_end[0], u), _row(A[1], x, b_te[1], b_th[1], b_end[1], u),
         _row(A[2], x, b_te[2], b_th[2], b_end[2], u), _row(A[3], x, b_te[3], b_th[3], b_end[3], u),
         _row(A[4], x, b_te[4], b_th[4], b_end[4], u),
         _row(A[5], x, b_te[5], b_th[5], b_end[5], u))  # fmt: skip
    return x, _dot(c, x) + d[0] * T_e + d[1] * theta_end


@njit(cache=True, inline="always")
def _row(a, x, b_te: float, b_th: float, b_end: float, u) -> float:
    return _dot(a, x) + b_te * u[0] + b_th * u[1] + b_end * u[2]
