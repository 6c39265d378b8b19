"""What a drilling run achieved: each transition's detection in time and depth, the false
events, the stop, and the plunge past the far cortex.

The true transitions are where the tip crosses a layer boundary (:func:`.layers.transitions`),
timed from the logged depth. A detected event matches the first true transition of its kind
that it follows (from a tolerance ``EARLY_MM`` before it: the estimate is causal, but the tip's
depth is logged at ``sim.log_dt``) and that the next transition has not yet replaced. Any
other event is false. The plunge is the deepest the tip went past the far cortex's exit
surface (from the kernel's running maximum, not the decimated log); the breakthrough is
complete when the full diameter went through, the tip a tip's length past the exit.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .layers import bounds, far_cortex, transitions

# an event may precede its transition by this much depth and still match it: the tip's depth
# is logged at sim.log_dt (1 ms: 1 um at 1 mm/s; a hand's lunge moves 50 um in under a ms)
EARLY_MM = 0.05


def _time_at(t: np.ndarray, depth: np.ndarray, z: float) -> float | None:
    """The first logged time the tip reaches depth z (linear between rows), None if never."""
    above = np.nonzero(depth >= z)[0]
    if len(above) == 0:
        return None
    k = int(above[0])
    if k == 0:
        return float(t[0])
    z0, z1 = depth[k - 1], depth[k]
    w = (z - z0) / (z1 - z0) if z1 > z0 else 1.0
    return float(t[k - 1] + w * (t[k] - t[k - 1]))


def _depth_at(t: np.ndarray, depth: np.ndarray, when: float) -> float:
    return float(np.interp(when, t, depth))


Truth = list[tuple[float, str, float | None]]
"""The true transitions: each boundary's depth (m), its kind and when the tip reached it."""


def match_events(true: Truth, t: np.ndarray, depth: np.ndarray,
                 events: list[dict]) -> tuple[list[dict], list[bool]]:  # fmt: skip
    """Each true transition (depth z in m, kind, the time the tip reached it or None) with the
    event that detects it (see the module's docstring); returns the rows and, for each event,
    whether it matched (an unmatched event is false). Also used offline, over a campaign's
    stored estimates (:mod:`drillsense.campaign.sweep`)."""
    used = [False] * len(events)
    rows = []
    for n, (z, kind, t_true) in enumerate(true):
        # the next transition deeper than this one replaces it (a start inside the layers
        # puts the cortex it starts in first, at the start, before boundaries it spans)
        z_next = min((later[0] for later in true[n + 1 :] if later[0] > z), default=math.inf)
        row: dict[str, Any] = {"kind": kind, "depth_mm": 1e3 * z, "t_true": t_true,
                               "t_event": None, "latency_ms": None, "latency_mm": None,
                               "path_mm": None, "next_mm": None}  # fmt: skip
        if math.isfinite(z_next):  # where the next transition replaces this one
            row["next_mm"] = 1e3 * z_next
        # path_mm is latency_mm under the name a time-profile scenario's row uses (its
        # latency times the feed), so the tables and compare read one key for both
        for j, ev in enumerate(events):
            if used[j] or ev["kind"] != kind or t_true is None:
                continue
            z_ev = _depth_at(t, depth, ev["t"])
            if z - 1e-3 * EARLY_MM <= z_ev < z_next:
                used[j] = True
                row.update(t_event=ev["t"], latency_ms=1e3 * (ev["t"] - t_true),
                           latency_mm=1e3 * (z_ev - z), path_mm=1e3 * (z_ev - z))  # fmt: skip
                break
        rows.append(row)
    return rows, used


def mark_undecided(rows: list[dict], z_max: float, through: bool, stopped: bool,
                   events: list[dict]) -> None:  # fmt: skip
    """Mark as ``undecided`` the transitions reached and not detected whose detection was still
    possible when the record ended: no stop, no breakthrough event (after one the detector
    watches nothing more), and the tip short of the next transition (for the exit, the bit
    not through), so the event could still have come (a newcomer's review: a cortex entered
    30 ms before sim.t_end was counted missed, detection 66.67 % over four runs). Such a
    transition is neither reached nor missed in the figures. ``through``: the last
    transition's window closed (the full diameter a tip's length past it)."""
    if stopped or first_breakthrough(events) is not None:
        return
    for r in rows:
        if r["t_true"] is None or r["t_event"] is not None:
            continue
        # closed once the tip reached the next transition, the last (the exit) once through
        closed = 1e3 * z_max >= r["next_mm"] if r["next_mm"] is not None else through
        if not closed:
            r["undecided"] = True


def first_breakthrough(events: list[dict]) -> float | None:
    """When the detector first read a breakthrough (s; None: never), the event a stop is
    scheduled on; after it the detector watches nothing more."""
    return next((ev["t"] for ev in events if ev["kind"] == "breakthrough"), None)


def stop_cause(sc, events: list[dict], stop_t: float | None) -> str | None:
    """What stopped the drill: ``detector`` (a breakthrough event, the stop ``delay_ms`` after
    it), ``depth`` (the tip reached ``stop.at_depth_mm`` first: a planned stop, no false one)
    or None (no stop within the run)."""
    if stop_t is None:
        return None
    if sc.stop.at_depth_mm <= 0:
        return "detector"
    first = first_breakthrough(events)
    # the stop is scheduled once, by whichever came first; half a microsecond absorbs the
    # rounding of t + delay
    on_event = first is not None and first + 1e-3 * sc.stop.delay_ms <= stop_t + 5e-7
    return "detector" if on_event else "depth"


def true_transitions(sc, t: np.ndarray, depth: np.ndarray) -> Truth:
    """The layer boundaries on the tip's path (m), their kinds and when the tip reached each
    (see :func:`on_path`; the path starts where the depth does)."""
    return _timed(on_path(sc, float(depth[0]))[1], t, depth)


def _timed(path: list[tuple[float, str]], t: np.ndarray, depth: np.ndarray) -> Truth:
    return [(z, kind, _time_at(t, depth, z)) for z, kind in path]


def on_path(sc, start: float) -> tuple[int, list[tuple[float, str]]]:
    """How many boundaries lie behind the bit at its start (m), and the transitions ahead.

    A start inside the layers (a pilot hole; a recorded log that begins mid-bone) leaves off
    the path the boundaries the whole lip has passed, those more than a tip's length behind
    the tip (a review: they were scored as reached at t = 0, then missed); one the lip still
    spans is reached at the start. A cortex the lip is in whose entry is off the path is
    entered at the start, where the bit engages it, and comes first."""
    back = start - sc.bit.tip_length + 1e-12  # the lip's outer corner
    every = transitions(sc.layers)
    ahead = [(z, kind) for z, kind in every if z > back]
    behind = len(every) - len(ahead)
    if any(top <= back < bottom and layer.law().kind == "cortical"
           for (top, bottom), layer in zip(bounds(sc.layers), sc.layers, strict=True)):  # fmt: skip
        ahead.insert(0, (start, "enter_cortical"))
    return behind, ahead


def outcome(sc, t: np.ndarray, depth: np.ndarray, events: list[dict], z_max: float,
            stop_t: float | None) -> dict[str, Any]:  # fmt: skip
    """The drilling figures of a run (see the module's docstring); depths in mm."""
    if stop_t is not None and stop_t > sc.sim.t_end:  # scheduled after the run's end: no stop
        stop_t = None
    cause = stop_cause(sc, events, stop_t)
    if stop_t is not None:  # after the stop the drill was braking or backing out, not cutting
        # (a review: a depth stop's braking torque read as the canal, a false event)
        events = [ev for ev in events if ev["t"] <= stop_t]
    behind, path = on_path(sc, float(depth[0]))
    rows, used = match_events(_timed(path, t, depth), t, depth, events)
    far = far_cortex(sc.layers)
    tip = sc.bit.tip_length
    last = max((r["depth_mm"] for r in rows), default=0.0)
    mark_undecided(rows, z_max, 1e3 * z_max >= last + 1e3 * tip, stop_t is not None, events)
    reached = [r for r in rows if r["t_true"] is not None and not r.get("undecided")]
    out: dict[str, Any] = {
        "transitions": rows,
        "detected": sum(r["t_event"] is not None for r in reached),
        "reached": len(reached),
        "undecided": sum(bool(r.get("undecided")) for r in rows),
        "behind_start": behind,
        "missed": sum(r["t_event"] is None for r in reached),
        "false_events": sum(not u for u in used),
        "false": [ev for ev, u in zip(events, used, strict=True) if not u],
        "tip_length_mm": 1e3 * tip,
        "max_depth_mm": 1e3 * z_max,
        "stop_t": stop_t,
        "stop_cause": cause,
        "stop_depth_mm": None if stop_t is None else 1e3 * _depth_at(t, depth, stop_t),
    }
    if far is None:
        out.update(plunge_mm=None, breakthrough_complete=None, cortex_left_at_stop_mm=None)
        return out
    exit_z = far[1]
    out["exit_depth_mm"] = 1e3 * exit_z
    out["plunge_mm"] = 1e3 * max(0.0, z_max - exit_z)
    out["breakthrough_complete"] = bool(z_max >= exit_z + tip)
    # the run ended (sim.t_end) before its outcome: no stop, no breakthrough read, the bit not
    # through (the run's warning; a campaign's summary says it of its rows)
    out["ended_undecided"] = (stop_t is None and not out["breakthrough_complete"]
                              and first_breakthrough(events) is None)  # fmt: skip
    # how much of the far cortex the full diameter had still to cut when the drill stopped
    # (0 once the full diameter is through: a review found it negative beside a complete one)
    out["cortex_left_at_stop_mm"] = (
        None if stop_t is None else 1e3 * max(0.0, exit_z + tip - _depth_at(t, depth, stop_t))
    )
    return out
