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

# parameter block
THRESHOLD, HOLD, ALPHA, CORTICES, ARM = range(5)
# state block
BASE, HOLD_UNTIL, N_CORTEX, STARTED = range(4)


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
    dp[THRESHOLD] = d.threshold
    dp[HOLD] = d.hold_s
    dp[ALPHA] = 1.0 - math.exp(-h / d.baseline_tau_s)
    dp[CORTICES] = d.cortices
    dp[ARM] = d.arm_s


@njit(cache=True, inline="always")
def step(dp, ds, t: float, x: float) -> int:
    """One detector sample at time t with estimate x; returns an event code (0 = none)."""
    if ds[STARTED] == 0.0:
        ds[BASE] = x
        ds[STARTED] = 1.0
        ds[HOLD_UNTIL] = dp[ARM]
        return 0
    if t < ds[HOLD_UNTIL]:
        ds[BASE] = x
        return 0
    d = x - ds[BASE]
    code = 0
    if d > dp[THRESHOLD]:
        ds[N_CORTEX] += 1.0
        code = 1
    elif d < -dp[THRESHOLD]:
        code = 3 if ds[N_CORTEX] >= dp[CORTICES] else 2
    if code != 0:
        ds[HOLD_UNTIL] = t + dp[HOLD]
        ds[BASE] = x
    else:
        ds[BASE] += dp[ALPHA] * d
    return code


@njit(cache=True)
def _run(dp, t, x):
    ds = np.zeros(8)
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
    dp = np.zeros(8)
    pack(dp, params, h)
    return events_from_array(_run(dp, t, x))


def events_from_array(ev: np.ndarray) -> list[dict]:
    return [{"t": float(r[0]), "kind": EVENT_KINDS[int(r[1])], "value": float(r[2])} for r in ev]
