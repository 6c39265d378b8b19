"""The threshold sweep: the detector re-scored offline over a campaign's stored estimates, for
the curve of detection rate against false stops, without simulating again.

Each run stored its watched estimate and the tip's depth at the log step, and where a depth
gauge read its exit the gauge's readings (:func:`.runs.trace_of`). For each value of the
swept parameter (``drift`` by default: the smaller, the earlier and the more often falsely it
stops) the same compiled detector runs over every trace (:func:`.detection.detect_offline`,
at the log step instead of the control step) and its events are matched to the true
transitions as a run's own are (:func:`.drilling.outcome.match_events`).

What it cannot know: the record is the run's own, stopped on the nominal detector's event. A
setting that stops the drill earlier is scored exactly (the record before the stop is the
same). A setting that has not stopped by the end of the record (events up to ``LATE_S`` after
the stop are scored: the offline detector, sampled at the log step, lags the run's own)
cannot be scored past it: the run is ``unscorable`` at that point, its exit counted as
reached and missed and no false stop counted, so where runs are unscorable both the
detection rate and the false-stop rate are lower bounds; each point says how many runs. That
is mostly the less sensitive side, but not only: under a hand the exit is mostly the surge
rule's, and a narrower band can come later to it (at seed 0, 16 runs of femur-variability,
``drift`` 0.08-0.15 left 2-3 hand runs unscorable, their breakthrough event 6-40 ms after
the recorded stop). The
sweep at the nominal value is checked against the runs' own detector, run by run (``check``).
A record that ran to its end with no stop, the bit not through and no breakthrough at a
setting is ``undecided`` there, as the summary counts such a run: left out of the false
stops, and its transitions still open when it ended (:func:`.drilling.outcome.mark_undecided`)
out of the rates, so that the nominal point's rates are the summary's (a review: they
differed, 2/8 against 2/5 false stops, while the check agreed run by run).
A campaign run with ``--set stop.action=none`` records every run to its end, and its sweep
is exact at every value.

What each setting costs in plunge: the plunge itself needs the stop's dynamics and is not
simulated again, but the tip's depth past the exit at the setting's first breakthrough event
(the exit's latency, ``exit_latency_mm``, over the runs whose first breakthrough event is
their exit's detection) is what the setting decides of it (README, "The threshold sweep": for
a robot it is the plunge; a hand travels on after the event). Where runs are undecided at the
end of their record, it is taken over the runs that decided, the quicker ones, so it reads
low there, as the rates do.
"""

from __future__ import annotations

import dataclasses
import json
from typing import NamedTuple

import numpy as np

from ..detection import DetectorParams, detect_offline
from ..drilling.outcome import first_breakthrough, mark_undecided, match_events
from .spec import KINDS
from .summary import undecided

LATE_S = 0.005
"""How long after the recorded stop an offline event is still scored: the offline detector
samples at the log step (1 ms) where the run's own sampled at the control step, so it crosses
its alarm a few ms later (2-3 ms measured on femur-variability); 5 ms keeps the braking, which
the observer sees within milliseconds, out of the score."""

FACTORS = (0.4, 0.5, 0.6, 0.75, 1.0, 1.25, 1.5, 2.0)
"""The default values: these multiples of the nominal one."""

PARAMETER_FACTORS = {
    "canal_drift": (2 / 3, 5 / 6, 1.0, 4 / 3, 5 / 3, 2.0),
    "lunge": (0.5, 0.625, 0.75, 1.0, 1.25, 1.5),
}
"""Where a parameter's own multiples differ: ``canal_drift``'s 0.2-0.6 about its 0.3 (below
the drift it is the drift's band, so the general factors' lower half would all score alike);
``lunge``'s 2-6 about its 4 (a lunge must stay above 1)."""

FROM_ZERO = (1.0, 2.0, 3.0, 4.0, 6.0)
"""The default values where the nominal one is 0 (``spread``, the adaptive band, off by
default): the band at these multiples of the cortices' own spread."""


class Score(NamedTuple):
    """One trace under one setting."""

    kinds: dict[str, tuple[int, int]]
    """Per transition kind, (reached, detected)."""
    false_stop: bool
    unscorable: bool
    """The record ended before the setting decided."""
    undecided: bool
    """The record ran to its end (no stop) with the bit not through and no breakthrough at
    this setting: left out of the false stops and its open transitions out of the rates, as
    the summary leaves out an undecided run's."""
    latency_mm: float | None
    """The exit's latency, where the setting's first breakthrough event is its detection."""
    depth_stop: bool = False
    """Stopped by the depth stop (stop.at_depth_mm) before the exit, at this setting."""


def detector_of(trace: dict) -> DetectorParams:
    """The detector a run was stored with. A record from before ``canal_drift`` (its key
    absent) had the canal's band at the drift: it is re-scored with that rule, as its own
    detector ran, not with the newer default."""
    d = json.loads(trace["trace:detector"])
    d.pop("gauge_step_m", None)  # a trace of layout 2 (gauge_of)
    d.pop("gauge_hz", None)
    if "canal_drift" not in d:
        d["canal_drift"] = min(d.get("drift", DetectorParams.drift), 0.99)
    return DetectorParams(**d)


def gauge_of(trace: dict, depth: np.ndarray) -> np.ndarray | None:
    """The depth gauge's readings of a run whose gauge read its exit (else None), as stored
    with its trace. A trace stored before them (a campaign folder of layout 2) is read as it
    was scored then: off the stored tip's depth ``depth``, in the gauge's steps, held between
    its samples, noise-free."""
    gauge = trace.get("trace:gauge")
    if gauge is not None:
        return np.frombuffer(gauge, np.float32).astype(float)
    d = json.loads(trace["trace:detector"])
    step = d.get("gauge_step_m")
    if step is None:
        return None
    hz = d.get("gauge_hz")
    every = max(1, round(1.0 / (hz * trace["trace:dt"]))) if hz else 1
    held = np.repeat(depth[::every], every)[: len(depth)]
    return np.floor(held / step) * step if step > 0 else held


def _score(trace: dict, params: DetectorParams) -> Score:
    """The :data:`Score` of one trace under the detector ``params``."""
    x = np.frombuffer(trace["trace:x"], np.float32).astype(float)
    depth = np.frombuffer(trace["trace:depth"], np.float32).astype(float)
    t = trace["trace:dt"] * np.arange(len(x))
    truth = [tuple(z) for z in json.loads(trace["trace:truth"])]
    events = detect_offline(t, x, params, bool(trace["trace:hand"]), gauge_of(trace, depth))
    stop_t = trace["trace:stop_t"]
    if stop_t is not None:  # after the recorded stop the drill was braking: not scorable
        events = [ev for ev in events if ev["t"] <= stop_t + LATE_S]
    rows, _ = match_events(truth, t, depth, events)
    complete = trace.get("complete", True)
    if stop_t is None:  # ran to its end: a transition it could still have seen is left out
        mark_undecided(rows, float(np.max(depth)), complete, False, events)
    kinds: dict[str, tuple[int, int]] = {}
    for r in rows:
        if r["t_true"] is not None and not r.get("undecided"):
            n, k = kinds.get(r["kind"], (0, 0))
            kinds[r["kind"]] = (n + 1, k + (r["t_event"] is not None))
    exit_row = next((r for r in reversed(rows) if r["kind"] == "breakthrough"), None)
    t_exit = None if exit_row is None else exit_row["t_true"]
    first_stop = first_breakthrough(events)
    depth_at = trace.get("trace:depth_stop_t")
    # the depth stop (stop.at_depth_mm) came first, so at this setting too (the same record
    # up to it): a planned stop, no false one, nothing left to score
    by_depth = depth_at is not None and (first_stop is None or first_stop >= depth_at)
    if by_depth:
        first_stop = None
    # a false stop is a first breakthrough event that is not the exit's detection (a review:
    # one up to EARLY_MM before the exit, matched to it, counted as both)
    at_exit = exit_row is not None and first_stop is not None and exit_row["t_event"] == first_stop
    false_stop = first_stop is not None and not at_exit and (t_exit is None or first_stop < t_exit)
    # the record ended (the run's own detector stopped the drill) before this setting
    # decided: its exit counts as reached and missed, so the rates are lower bounds
    unscorable = stop_t is not None and first_stop is None and not by_depth
    # or the record ran to its end, the bit not through, with no breakthrough at this setting:
    # undecided, left out as the summary leaves such a run out
    undecided = stop_t is None and first_stop is None and not complete and exit_row is not None
    unscorable |= undecided
    if unscorable and not undecided and exit_row is not None and exit_row["t_true"] is None:
        n, k = kinds.get("breakthrough", (0, 0))
        kinds["breakthrough"] = (n + 1, k)
    # the exit's own detection, by the first breakthrough event (the latency of a later one,
    # after a false stop, is no plunge the setting would give)
    stopped_at_exit = (exit_row is not None and not false_stop and first_stop is not None
                       and exit_row["t_event"] == first_stop)  # fmt: skip
    latency = exit_row["latency_mm"] if stopped_at_exit else None
    depth_stop = by_depth and t_exit is None
    return Score(kinds, false_stop, unscorable, undecided, latency, depth_stop)


def _point(scores: list[Score]) -> dict:
    """Detection rate (every transition, and per kind), false stops and the exit's latency
    over some runs."""
    by_kind: dict[str, list[int]] = {}
    for score in scores:
        for kind, (n, k) in score.kinds.items():
            tally = by_kind.setdefault(kind, [0, 0])
            tally[0], tally[1] = tally[0] + n, tally[1] + k
    reached, detected = sum(n for n, _ in by_kind.values()), sum(k for _, k in by_kind.values())
    false_stops = sum(s.false_stop for s in scores)
    decided = sum(not s.undecided for s in scores)  # the false stops' runs, as the summary's
    latency = [s.latency_mm for s in scores if s.latency_mm is not None]
    depth_stops = sum(s.depth_stop for s in scores)
    return {**({"depth_stops": depth_stops} if depth_stops else {}),
            "detection_rate": detected / reached if reached else None,
            "unscorable": sum(s.unscorable for s in scores),
            "exit_latency_mm": {"p50": float(np.percentile(latency, 50)),
                                "p99": float(np.percentile(latency, 99)),
                                "runs": len(latency)} if latency else None,
            "false_stop_rate": false_stops / decided if decided else None,
            "runs_with_false_stops": false_stops, "runs": len(scores),
            "undecided": len(scores) - decided,
            "by_kind": {kind: k / n if n else None
                        for kind, (n, k) in by_kind.items()}}  # fmt: skip


def sweep(traces: list[dict], parameter: str = "drift", values: list[float] | None = None,
          factors: tuple[float, ...] | None = None) -> dict:  # fmt: skip
    """Detection rate and false-stop rate at each value of the detector's ``parameter``,
    over every run and per feed (a hand's and a robot's runs trade differently).

    Where the runs' own values differ (variants: a robot's drift and a hand's) and no
    ``values`` are given, each run is scored at multiples of its own value: the points'
    ``value`` is then the multiple (``relative``, the nominal 1, ``own_values`` the runs'
    values). Given ``values`` replace every run's own; with the runs' own values differing
    there is then no nominal point (``nominal`` None)."""
    if not traces:
        return {"parameter": f"detector.{parameter}", "points": [], "runs": 0}
    nominal_params = [detector_of(tr) for tr in traces]
    own = sorted({getattr(p, parameter) for p in nominal_params})
    relative = values is None and len(own) > 1 and min(own) > 0
    nominal = 1.0 if relative else own[0] if len(own) == 1 else None
    if values is None:
        factors = factors or PARAMETER_FACTORS.get(parameter, FACTORS)
        if relative:
            values = [round(f, 12) for f in factors]
        else:
            values = [round(own[0] * f, 12) for f in factors] if own[0] else list(FROM_ZERO)
    feeds = ["hand" if tr["trace:hand"] else "robot" for tr in traces]
    points = []
    for value in sorted(set(values) | ({nominal} if nominal is not None else set())):
        scores = _scores(traces, nominal_params, parameter, value, relative)
        point = {"value": value, **_point(scores)}
        if len(set(feeds)) > 1:
            point["by_feed"] = {
                mode: _point([s for s, f in zip(scores, feeds, strict=True) if f == mode])
                for mode in sorted(set(feeds))
            }
        points.append(point)
    out = {"parameter": f"detector.{parameter}", "nominal": nominal, "runs": len(traces),
           "points": points}  # fmt: skip
    if len(own) > 1:
        out["own_values"] = own
    if relative:
        out["relative"] = True
    scored = [{k: v for k, v in p.items() if k != "value"} for p in points]
    if len(points) > 1 and all(p == scored[0] for p in scored):
        # a review: threshold over a cusum detector gave a flat curve and no word; and where
        # no run reached anything to score (feed in m/s read as mm/s) the hint was wrong
        idle = points[0]["unscorable"] == len(traces) or points[0]["detection_rate"] is None
        # a review: every run stopped by depth before the exit read as a parameter not acting
        exit_unscored = points[0]["by_kind"].get("breakthrough") is None
        short = points[0].get("depth_stops", 0) if exit_unscored else 0
        out["note"] = (
            f"every value scored alike: no run reached the exit before its depth stop "
            f"(stop.at_depth_mm; {short} of {len(traces)} runs stopped there), so no setting "
            "had an exit to score" if short else
            f"every value scored alike: no run gave anything to score at any value ("
            f"{points[0]['undecided']} of {len(traces)} undecided: lengthen sim.t_end, or "
            "check the feed reaches the bone)" if idle else
            f"every value scored alike: detector.{parameter} may not act on these runs' "
            f"detector ({FLAT_HINT})"
        )  # fmt: skip
    return out


FLAT_HINT = (
    "threshold: kind = level only; lunge: a depth gauge under a hand; surge: a hand's "
    "feed; canal_drift: above drift"
)


def _scores(traces: list[dict], params: list[DetectorParams], parameter: str,
            value: float | None, relative: bool = False) -> list[Score]:  # fmt: skip
    """Every trace scored with ``parameter`` at ``value`` (None: each run's own detector;
    ``relative``: at ``value`` times the run's own)."""

    def at(p: DetectorParams) -> DetectorParams:
        if value is None:
            return p
        v = value * getattr(p, parameter) if relative else value
        return dataclasses.replace(p, **{parameter: v})

    return [_score(tr, at(p)) for tr, p in zip(traces, params, strict=True)]


def check(traces: list[dict], rows: list[dict]) -> dict:
    """The offline re-scoring with each run's own detector against that run's own events, run
    by run: the runs whose reached and detected transitions, false stop and undecided outcome
    are the same offline (a review: reached was not compared, and undecided runs agreed while
    the rates differed)."""
    params = [detector_of(tr) for tr in traces]
    online = {r["run"]: r for r in rows}
    same = 0
    for tr, score in zip(traces, _scores(traces, params, "drift", None), strict=True):
        r = online[tr["run"]]
        counted = all((int(r.get(f"reached:{kind}") or 0), int(r.get(f"detected:{kind}") or 0))
                      == score.kinds.get(kind, (0, 0)) for kind in KINDS)  # fmt: skip
        same += (counted and bool(r.get("false_stop")) == score.false_stop
                 and undecided(r) == score.undecided)  # fmt: skip
    return {"runs": len(traces), "runs_agreeing": same,
            "agreement": same / len(traces) if traces else None}  # fmt: skip
