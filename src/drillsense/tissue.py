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

# the load's slots in the kernel's state vector (the profiles themselves are separate arrays)
S_T_L, S_B_BONE, S_SEGMENT_LOAD, S_SEGMENT_FRICTION = range(4)
S_SIZE = 4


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


def profile_arrays(profiles: list[Profile]) -> tuple[np.ndarray, np.ndarray]:
    """The profiles' segments as the kernel reads them: an array (3, n_profiles, n) of
    breakpoints, values and slopes, and the number of segments of each."""
    segs = [p.segments() for p in profiles]
    n = max(len(g[0]) for g in segs)
    prof = np.zeros((3, len(segs), n))
    counts = np.zeros(len(segs), dtype=np.int64)
    for row, g in enumerate(segs):
        for j in range(3):
            prof[j, row, : len(g[0])] = g[j]
        counts[row] = len(g[0])
    return prof, counts


def init_state(block, load: Profile, friction: Profile) -> None:
    """The load and the bone friction at t = 0, from the first segments."""
    block[:] = 0.0
    block[S_T_L] = float(load(0.0))
    block[S_B_BONE] = float(friction(0.0))


@njit(cache=True, inline="always")
def segment_value(pt, pv, ps, n: int, idx: int, t: float) -> tuple[float, int]:
    """A profile from :meth:`Profile.segments` at time t, with a moving segment index.

    The index only moves forward (t never decreases within a run), so a step costs a
    comparison. Returns the value and the index of the segment that holds t.
    """
    while idx + 1 < n and pt[idx + 1] <= t:
        idx += 1
    return pv[idx] + ps[idx] * (t - pt[idx]), idx


@njit(cache=True, inline="always")
def load_at(prof_t, prof_v, prof_s, n_load: int, n_friction: int, idx_load: int,
            idx_friction: int, t: float):  # fmt: skip
    """The load torque T_L (N*m) and the bone friction (N*m*s/rad) at time t, with the moving
    segment indices; returns (T_L, B_bone, idx_load, idx_friction)."""
    T_L, idx_load = segment_value(prof_t[0], prof_v[0], prof_s[0], n_load, idx_load, t)
    b, idx_friction = segment_value(prof_t[1], prof_v[1], prof_s[1], n_friction, idx_friction, t)
    return T_L, b, idx_load, idx_friction
