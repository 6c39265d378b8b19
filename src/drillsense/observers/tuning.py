"""Tuning an observer for a target bandwidth or rise time, on the scenario's motor.

Each kind has one knob that sets how fast it is (its record's ``knob``): the PID's pole w_0
(all four poles of the loop with its derivative filter at -w_0, :func:`.pid.gains_for_pole`),
the DOB's Q cut-off, the ESO's bandwidth, the Kalman filter's process noise. The knob is found
by a root search (scipy's brentq, on its logarithm) so that the loop's -3 dB bandwidth
(python-control's ``bandwidth``) or its 10-90 % rise time meets the target, with every other
element of the loop (the derivative filter, the Q order, the sampling) included.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import brentq

from ..errors import ScenarioError
from .loop_figures import step_figures
from .registry import BY_NAME, check_continuous, loop_tf, own_dynamics
from .stability import check_resolved, check_stable


def with_knob(sc, kind: str, knob: float):
    """The scenario with the observer of ``kind`` set by its knob."""
    sc = replace(sc, observer=replace(sc.observer, kind=kind))
    return replace(sc, observer=replace(sc.observer, **BY_NAME[kind].with_knob(sc, knob)))


def magnitude(tf, f_hz: np.ndarray | float) -> np.ndarray:
    """|T_hat/T_d| at frequencies in Hz (on the unit circle for a discrete loop)."""
    w = 2.0 * math.pi * np.asarray(f_hz, float)
    x = np.exp(1j * w * tf.dt) if tf.dt else 1j * w
    return np.abs(np.asarray(tf(x)))


def bandwidth_hz(tf) -> float:
    """First frequency (Hz) where the loop falls 3 dB below its DC gain; continuous or discrete
    (python-control's ``bandwidth`` handles continuous systems only), Nyquist if never."""
    f_max = 0.4999 / tf.dt if tf.dt else 1e5
    f = np.logspace(-3, math.log10(f_max), 3000)
    # the low-frequency gain (the DC point itself is a cancelled pole-zero pair at s = 0)
    level = float(magnitude(tf, 1e-4)) * 10 ** (-3.0 / 20.0)
    below = np.nonzero(magnitude(tf, f) < level)[0]
    if len(below) == 0:
        return f_max
    k = int(below[0])
    if k == 0:
        return float(f[0])
    g = lambda lf: float(magnitude(tf, math.exp(lf))) - level  # noqa: E731
    return math.exp(brentq(g, math.log(f[k - 1]), math.log(f[k]), xtol=1e-10))


@dataclass
class Tuning:
    scenario: object
    kind: str
    knob: float
    bandwidth_hz: float
    figures: dict
    poles: np.ndarray

    def gains(self) -> dict:
        o = self.scenario.observer
        return {k: getattr(o, k) for k in BY_NAME[self.kind].settings}


def describe(sc) -> Tuning:
    """The loop figures of the scenario's observer as it is set; poles in the s-plane (rad/s),
    from the observer's own discrete dynamics at its sample rate."""
    h = sc.control_dt
    tf = loop_tf(sc)
    z = np.linalg.eigvals(own_dynamics(sc, h)).astype(complex)
    poles = np.sort_complex(np.log(z) / h)
    return Tuning(sc, sc.observer.kind, float("nan"), bandwidth_hz(tf), step_figures(tf), poles)


def tune(sc, kind: str, bandwidth: float | None = None, rise_ms: float | None = None) -> Tuning:
    """Set the observer of ``kind`` so that its loop has the asked bandwidth (Hz) or rise (ms)."""
    if (bandwidth is None) == (rise_ms is None):
        raise ScenarioError("tune: give exactly one of --bandwidth HZ or --rise-ms MS")
    target = bandwidth if bandwidth is not None else rise_ms
    if not (target and target > 0 and math.isfinite(target)):
        raise ScenarioError(f"tune: target {target!r} is not allowed; expected a number > 0")
    if sc.continuous:  # a review: a discrete filter's tuning ended in a TypeError
        check_continuous(kind, f"tune {kind}")
    sign = 1.0 if bandwidth is not None else -1.0  # the rise time falls as the knob rises
    what = f"--bandwidth {bandwidth:g}" if bandwidth is not None else f"--rise-ms {rise_ms:g}"

    def miss(log_knob: float) -> float:
        s = with_knob(sc, kind, math.exp(log_knob))
        tf = loop_tf(s)
        if bandwidth is not None:
            return math.log(bandwidth_hz(tf) / bandwidth)
        rise = step_figures(tf, t_end=max(1.0, 20 * rise_ms / 1e3))["rise_ms"]
        rise = rise if math.isfinite(rise) else 1e12  # too slow to rise within the window
        return math.log(min(rise, 1e12) / rise_ms)

    lo, hi = (math.log(x) for x in BY_NAME[kind].knob_range)
    f_lo, f_hi = sign * miss(lo), sign * miss(hi)
    if f_lo > 0 or f_hi < 0:
        raise ScenarioError(
            f"tune {kind}: {what} is out of reach for this motor and sample rate; allowed: "
            "a target that the observer meets within its knob's range"
        )
    log_knob = brentq(miss, lo, hi, xtol=1e-6)
    tuned = with_knob(sc, kind, math.exp(log_knob))
    try:  # as a scenario loads: a file `run` would refuse is not written (a review)
        check_stable(tuned, tuned.control_dt, f"tune {kind}")
        check_resolved(tuned, tuned.control_dt, f"tune {kind}")
    except ScenarioError as exc:
        why = str(exc).split("; allowed")[0].removeprefix(f"tune {kind}: ")
        raise ScenarioError(
            f"tune {kind}: {what} gives an observer this control rate cannot run ({why}); "
            "allowed: a slower target, or a faster drive.control_hz"
        ) from None
    result = describe(tuned)
    result.knob = math.exp(log_knob)
    return result
