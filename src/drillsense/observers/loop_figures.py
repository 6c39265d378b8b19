"""Step-response figures of an observer's linear loop, from python-control (the oracle)."""

from __future__ import annotations

import control
import numpy as np


def step_figures(tf, t_end: float = 5.0, n: int = 5001) -> dict:
    """rise (10-90 %), delay (50 %), first 98 %, 2 % settling (ms) and overshoot (%) of a loop."""
    t = np.arange(0.0, t_end, tf.dt) if tf.dt else np.linspace(0.0, t_end, n)
    _, y = control.step_response(tf, t)
    y = np.squeeze(y)
    try:
        info = control.step_info(y, t, yfinal=1.0)
    except IndexError:  # the response does not rise within t_end
        info = {"SettlingTime": float("nan"), "Overshoot": float("nan")}

    def first(level: float) -> float:
        above = np.nonzero(y >= level)[0]
        if len(above) == 0:
            return float("inf")  # not reached within t_end
        k = int(above[0])
        if k == 0:
            return float(t[0])
        return float(t[k - 1] + (t[k] - t[k - 1]) * (level - y[k - 1]) / (y[k] - y[k - 1]))

    return {
        "rise_ms": 1e3 * (first(0.9) - first(0.1)),
        "delay_ms": 1e3 * first(0.5),
        "first_98_ms": 1e3 * first(0.98),
        "settling_ms": 1e3 * float(info["SettlingTime"]),
        "overshoot_pct": float(info["Overshoot"]),
    }
