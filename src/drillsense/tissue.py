"""Load and tissue along the drilling path: piecewise profiles and the true transitions.

A profile is piecewise linear through its points (t, value); two points at the same time make
a step. Before the first point the profile holds its first value, after the last its last. The
load torque T_L(t) (N*m) and the bone's viscous friction B_bone(t) (N*m*s/rad, added to the
motor's B) are such profiles. The tissue path lists the true transitions (time and kind) that
detection is scored against.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from .params import number_list, param, string_list

TRANSITION_KINDS = ("enter_cortical", "enter_cancellous", "breakthrough")


@dataclass(frozen=True)
class Profile:
    """Piecewise-linear profile through points (t[k], value[k]); repeated times make steps."""

    t: list[float] = param([0.0], "s", "breakpoint times, non-decreasing", number_list)
    value: list[float] = param([0.0], "(see section)", "values at the breakpoints", number_list)

    def __call__(self, t: np.ndarray | float) -> np.ndarray:
        """Evaluate at times t (right-continuous at steps)."""
        tt = np.asarray(self.t, float)
        vv = np.asarray(self.value, float)
        t = np.asarray(t, float)
        out = np.interp(t, tt, vv)
        # np.interp takes the left value at a repeated time; a step applies from its time on.
        for k in range(len(tt) - 1):
            if tt[k] == tt[k + 1]:
                out = np.where(t == tt[k], vv[k + 1], out)
        return out

    def segments(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Breakpoints, values and slopes of each segment, with a flat start at t = 0.

        The kernel evaluates segment k as value[k] + slope[k] * (t - t[k]); a step is a
        segment of zero length and the last segment is flat.
        """
        tt = [float(x) for x in self.t]
        vv = [float(x) for x in self.value]
        if tt[0] > 0.0:
            tt.insert(0, 0.0)
            vv.insert(0, vv[0])
        slope = [
            (vv[k + 1] - vv[k]) / (tt[k + 1] - tt[k]) if tt[k + 1] > tt[k] else 0.0
            for k in range(len(tt) - 1)
        ] + [0.0]
        return np.array(tt), np.array(vv), np.array(slope)

    def jumps(self) -> list[tuple[float, float, float]]:
        """Steps of the profile as (time, value before, value after)."""
        out = []
        for k in range(len(self.t) - 1):
            if self.t[k] == self.t[k + 1] and self.value[k] != self.value[k + 1]:
                out.append((float(self.t[k]), float(self.value[k]), float(self.value[k + 1])))
        return out


@dataclass(frozen=True)
class TissuePath:
    """The true tissue transitions along the path (what detection is scored against)."""

    t: list[float] = param([], "s", "times of the true transitions", number_list)
    kind: list[str] = param([], "-", "kind of each transition", string_list(TRANSITION_KINDS))


@njit(cache=True, inline="always")
def segment_value(pt, pv, ps, n: int, idx: int, t: float) -> tuple[float, int]:
    """A profile from :meth:`Profile.segments` at time t, with a moving segment index.

    The index only moves forward (t never decreases within a run), so a step costs a
    comparison. Returns the value and the index of the segment that holds t.
    """
    while idx + 1 < n and pt[idx + 1] <= t:
        idx += 1
    return pv[idx] + ps[idx] * (t - pt[idx]), idx
