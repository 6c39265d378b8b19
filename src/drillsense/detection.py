"""Online tissue-change detection on the disturbance estimate.

The detector keeps a baseline: the level of the current tissue layer, followed by an
exponential average while the estimate stays within ``threshold`` of it. A departure beyond
the threshold is a transition: upward means the bit enters cortical bone; downward means it
leaves a cortex, into cancellous bone while fewer than ``cortices`` cortices have been entered,
else through the far cortex (breakthrough). After an event the detector holds for ``hold_s``
while the estimate settles, tracking it as the new baseline, and emits nothing.

It is causal by construction: the decision at sample t uses only samples up to t. The same
compiled step runs inside the simulation kernel and over a recorded log
(:func:`detect_offline`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .params import nonnegative, one_of, param, positive, positive_int

EVENT_KINDS = ("none", "enter_cortical", "enter_cancellous", "breakthrough")
SIGNALS = ("torque", "friction")

SIGNAL_TORQUE, SIGNAL_FRICTION = range(2)

# the detector's slots in the kernel's parameter and state vectors
P_THRESHOLD, P_HOLD, P_ALPHA, P_CORTICES, P_ARM, P_SIGNAL = range(6)
P_SIZE = 6
S_BASE, S_HOLD_UNTIL, S_N_CORTEX, S_STARTED = range(4)
S_SIZE = 4


@dataclass(frozen=True)
class DetectorParams:
    """Tissue-change detector on T_hat (torque) or B_hat (friction)."""

    signal: str = param(
        "torque", "-", "estimate watched: torque (T_hat) or friction (B_hat)", one_of(*SIGNALS)
    )
    threshold: float = param(
        0.4, "N*m or N*m*s/rad", "departure from the layer's level that is a transition", positive
    )
    hold_s: float = param(
        0.3, "s", "time after an event with no new event while the estimate settles", nonnegative
    )
    baseline_tau_s: float = param(
        0.1, "s", "time constant of the baseline's exponential average", positive
    )
    cortices: int = param(
        2, "-", "cortices on the path (bicortical: 2); the last exit is breakthrough", positive_int
    )
    arm_s: float = param(0.0, "s", "no event before this time (start-up)", nonnegative)


def pack(dp, d: DetectorParams, h: float) -> None:
    """Write the detector's parameters into the kernel's block ``dp`` for sample period h."""
    dp[P_THRESHOLD] = d.threshold
    dp[P_HOLD] = d.hold_s
    dp[P_ALPHA] = 1.0 - math.exp(-h / d.baseline_tau_s)
    dp[P_CORTICES] = d.cortices
    dp[P_ARM] = d.arm_s
    dp[P_SIGNAL] = SIGNALS.index(d.signal)


def init_state(block) -> None:
    """Not started: the first sample sets the baseline."""
    block[:] = 0.0


@njit(cache=True, inline="always")
def step(dp, ds, t: float, x: float) -> int:
    """One detector sample at time t with estimate x; returns an event code (0 = none)."""
    if ds[S_STARTED] == 0.0:
        ds[S_BASE] = x
        ds[S_STARTED] = 1.0
        ds[S_HOLD_UNTIL] = dp[P_ARM]
        return 0
    if t < ds[S_HOLD_UNTIL]:
        ds[S_BASE] = x
        return 0
    d = x - ds[S_BASE]
    code = 0
    if d > dp[P_THRESHOLD]:
        ds[S_N_CORTEX] += 1.0
        code = 1
    elif d < -dp[P_THRESHOLD]:
        code = 3 if ds[S_N_CORTEX] >= dp[P_CORTICES] else 2
    if code != 0:
        ds[S_HOLD_UNTIL] = t + dp[P_HOLD]
        ds[S_BASE] = x
    else:
        ds[S_BASE] += dp[P_ALPHA] * d
    return code


@njit(cache=True, inline="always")
def watch(dp, ds, t: float, t_hat: float, b_hat: float, ev, n_ev: int) -> int:
    """One detector sample on the estimate it watches; an event goes into row ``n_ev`` of
    ``ev`` (time, code, value) while there is room. Returns the new event count."""
    x = t_hat if dp[P_SIGNAL] == SIGNAL_TORQUE else b_hat
    code = step(dp, ds, t, x)
    if code != 0 and n_ev < ev.shape[0]:
        ev[n_ev, 0] = t
        ev[n_ev, 1] = code
        ev[n_ev, 2] = x
        n_ev += 1
    return n_ev


@njit(cache=True)
def _run(dp, t, x):
    ds = np.zeros(S_SIZE)
    out = np.zeros((len(t), 3))
    n = 0
    for k in range(len(t)):
        code = step(dp, ds, t[k], x[k])
        if code != 0:
            out[n, 0], out[n, 1], out[n, 2] = t[k], code, x[k]
            n += 1
    return out[:n]


def detect_offline(t: np.ndarray, x: np.ndarray, params: DetectorParams) -> list[dict]:
    """Run the detector over a recorded estimate x(t) sample by sample (uniform t)."""
    t = np.ascontiguousarray(t, float)
    x = np.ascontiguousarray(x, float)
    h = float(t[1] - t[0]) if len(t) > 1 else 1.0
    dp = np.zeros(P_SIZE)
    pack(dp, params, h)
    return events_from_array(_run(dp, t, x))


def events_from_array(ev: np.ndarray) -> list[dict]:
    return [{"t": float(r[0]), "kind": EVENT_KINDS[int(r[1])], "value": float(r[2])} for r in ev]
