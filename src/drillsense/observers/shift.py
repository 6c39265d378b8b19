"""The observers' state under a common shift of the angle: the C export keeps its angles
within a turn by it, and the streaming observer bridges a log's gap by it."""

from __future__ import annotations

import numpy as np

from ..errors import DrillsenseError
from . import dispatch, estimates, pid, statespace
from .kind import ENGINE_PID


def angle_shift(op: np.ndarray, h: float) -> np.ndarray:
    """The state change v that a shift of the angle by one radian makes, so that the C can
    keep its angles within a turn: the step from (x + v, theta + 1) is the step from (x, theta)
    shifted by v, with the same output. Solved from the engine's own linear step (probed as
    the stability check probes it) and checked."""
    p = op[estimates.P_HEAD :]
    n = dispatch.S_SIZE - estimates.S_HEAD

    def step(x, theta):
        s = np.array(x, float)
        if op[estimates.P_ENGINE] == ENGINE_PID:
            y = pid.step(p, s, 0.0, theta, h)
        else:
            y = statespace.step(p, s, 0.0, theta)
        return s, y

    base, y0 = step(np.zeros(n), 0.0)
    cols = [step(np.eye(n)[j], 0.0) for j in range(n)]
    M = np.column_stack([c[0] - base for c in cols])
    C = np.array([c[1] - y0 for c in cols])
    b_theta, d_theta = step(np.zeros(n), 1.0)
    lhs = np.vstack([M - np.eye(n), C[None, :]])
    rhs = -np.concatenate([b_theta - base, [d_theta - y0]])
    v, *_ = np.linalg.lstsq(lhs, rhs, rcond=None)
    if np.max(np.abs(lhs @ v - rhs)) > 1e-9 * max(1.0, np.max(np.abs(rhs))):
        raise DrillsenseError(
            "this observer changes under a shift of the angle (its C cannot keep its angles "
            "within a turn, nor can a log's gap be bridged)"
        )
    shift = np.zeros(dispatch.S_SIZE)
    shift[estimates.S_HEAD :] = v
    shift[estimates.S_THETA_PREV] = 1.0
    return shift
