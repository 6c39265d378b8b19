"""One batch of a campaign's runs: each simulated, scored as a row, with its compact trace.

A batch is the unit of work an executor hands out (a thread, or a Dask task on a worker that
compiled the kernel once): it is a pure function of the spec and the runs' numbers, so a batch
lost with a worker is simply run again. A run that fails is a row with its error; the batch
goes on.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from ..detection import gauged
from ..drilling.outcome import true_transitions
from ..kernel import SENSOR_COLUMNS
from ..metrics import scored_series
from ..result import SimulationResult
from ..simulation import at_their_samples, simulate
from .spec import KINDS, SpecError, candidates, draw_values, scenario_of

SIGNAL_COLUMNS = {"torque": "T_hat", "friction": "B_hat", "thrust": "thrust_sensor"}
"""The logged signal each detector signal watches (the force sensor's reading moved onto the
row of the sample that took it, :func:`.simulation.at_their_samples`)."""


# the type of each column a row can carry besides its drawn values (pyarrow's type names)
ROW_TYPES = {
    "run": "int64", "error": "string", "feed_mode": "string",
    **{f"{what}:{kind}": t for kind in KINDS
       for what, t in (("reached", "int64"), ("detected", "int64"), ("latency_mm", "float64"))},
    "false_events": "int64", "plunge_mm": "float64", "breakthrough_complete": "bool",
    "drilled_mm": "float64", "false_stop": "bool", "stopped": "bool", "stop_action": "string",
    "stopped_by": "string",
    "trace:dt": "float64", "trace:x": "binary", "trace:depth": "binary", "trace:truth": "string",
    "trace:detector": "string", "trace:hand": "bool", "trace:stop_t": "float64",
    "trace:gauge": "binary", "trace:depth_stop_t": "float64",
}  # fmt: skip


def _value_type(values: list) -> str:
    """The one column type that holds every value a draw can take (``json``: values of mixed
    kinds, stored as their JSON text)."""
    if all(isinstance(v, bool) for v in values):
        return "bool"
    if all(isinstance(v, int) and not isinstance(v, bool) for v in values):
        return "int64"
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
        return "float64"
    if all(isinstance(v, str) for v in values):
        return "string"
    if all(isinstance(v, list) for v in values):  # a profile's points, a list of kinds
        inner = _value_type([x for v in values for x in v] or [0.0])
        return f"list<{inner}>" if inner in ("bool", "int64", "float64", "string") else "json"
    return "json"


def row_types(spec: dict) -> dict[str, str]:
    """Every column a row of this spec can carry, with its type, in the rows' order: the same
    for every part of a campaign, whichever runs a part holds (a part whose runs all lack a
    value, a failed batch or a variant none of them drew, would otherwise get a column of no
    type, and a reader of the whole folder could not join the parts)."""
    seen: dict[str, list] = {}
    for values in candidates(spec):
        for key, v in values.items():
            seen.setdefault(key, []).append(v)
    draws = {f"draw:{key}": _value_type(vs) for key, vs in sorted(seen.items())}
    out = {"run": ROW_TYPES["run"], **draws}
    out.update((k, t) for k, t in ROW_TYPES.items() if k != "run")
    return out


def run_batch(spec: dict, ks: list[int]) -> list[dict]:
    """Simulate runs ``ks`` of ``spec`` one after the other; their rows, trace included."""
    rows = []
    for k in ks:
        values: dict = {}
        try:
            values = draw_values(spec, k)
            res = simulate(scenario_of(spec, values))
        except SpecError as exc:
            rows.append(row_of(k, values, None, str(exc)))
            continue
        except Exception as exc:  # noqa: BLE001 - a failed run is recorded, the campaign goes on
            rows.append(row_of(k, values, None, f"{type(exc).__name__}: {exc}"))
            continue
        rows.append({**row_of(k, values, res, ""), **trace_of(res)})
    return rows


def row_of(k: int, values: dict, res: SimulationResult | None, error: str) -> dict:
    """One stored row: the run's number, its drawn values and what it achieved."""
    row: dict[str, Any] = {"run": k, **{f"draw:{key}": v for key, v in values.items()},
                           "error": error}  # fmt: skip
    if res is None:
        return row
    sc = res.scenario
    row["feed_mode"] = sc.feed.mode
    d = res.metrics.get("drilling") or res.metrics["detection"]
    for kind in KINDS:
        # an undecided transition (the record ended while it could still be seen) is left
        # out, as the summary leaves out an undecided exit
        hits = [t for t in d["transitions"] if t["kind"] == kind
                and t.get("t_true") is not None and not t.get("undecided")]  # fmt: skip
        row[f"reached:{kind}"] = len(hits)
        row[f"detected:{kind}"] = sum(t["t_event"] is not None for t in hits)
        lat = [t["path_mm"] for t in hits if t.get("path_mm") is not None]
        # the worse of a kind's transitions (two cortices are entered)
        row[f"latency_mm:{kind}"] = max(lat) if lat else None
    row["false_events"] = d["false_events"]
    if "plunge_mm" in d:
        row["plunge_mm"] = d["plunge_mm"]
        # None on a path with no far cortex: nothing to go through (a review: False there
        # made the sweep call every such run undecided)
        done = d["breakthrough_complete"]
        row["breakthrough_complete"] = None if done is None else bool(done)
        row["drilled_mm"] = 1e3 * float(np.max(res["depth"]))
        row["stop_action"] = sc.stop.action
        row["false_stop"] = _false_stop(d, sc.stop.action == "none")
        row["stopped"] = d.get("stop_t") is not None  # the stop took effect within the run
        row["stopped_by"] = d.get("stop_cause")  # detector, depth (stop.at_depth_mm) or None
    return row


def _false_stop(d: dict, no_stop: bool = False) -> bool:
    """The drill stopped before the tip reached the far cortex's exit (a false breakthrough):
    the surgeon must start again, the cortex still to cut. A drill with no stop
    (``stop.action = "none"``) is scored by the stop it would have made: its first
    breakthrough event before the exit, as the threshold sweep scores every record (a review:
    such a campaign read 0 false stops, met, beside its sweep's 17 % at the same detector).
    So is a stopping drill whose stop fell after ``sim.t_end`` (an event within ``delay_ms``
    of it: the summary had read no false stop where the sweep read one). A depth stop
    (``stop.at_depth_mm``) before the exit is planned, no false one."""
    if d.get("stop_cause") == "depth":
        return False
    exits = [t for t in d["transitions"] if t["kind"] == "breakthrough"]
    t_exit = exits[-1]["t_true"] if exits else None
    t_stop = None if no_stop else d.get("stop_t")
    if t_stop is None:  # no stop within the run: the one its first breakthrough event makes
        seen = [ev["t"] for ev in d["false"] if ev["kind"] == "breakthrough"]
        seen += [t["t_event"] for t in exits if t.get("t_event") is not None]
        t_stop = min(seen) if seen else None
    if t_stop is None:
        return False
    # a stop on the exit's own detection is none (a review: an event within EARLY_MM before
    # the exit, matched to it, was a detection and a false stop both)
    seen_exit = exits[-1].get("t_event") if exits else None
    if seen_exit is not None and seen_exit <= t_stop:
        return False
    return t_exit is None or t_stop < t_exit


def _watched(res: SimulationResult, column: str) -> np.ndarray:
    if column in SENSOR_COLUMNS:
        return at_their_samples(res.scenario, column, res[column])
    return res[column]


def trace_of(res: SimulationResult) -> dict:
    """What the offline threshold sweep needs of a run, compactly: the watched estimate and the
    tip's depth at the log step (float32), the true transitions, the detector's parameters,
    the feed and the stop; where the depth gauge reads the exit, its readings too (float32, on
    their samples' rows where exact: :func:`.simulation.at_their_samples`), noise and steps as
    the run's detector read them."""
    sc = res.scenario
    column = SIGNAL_COLUMNS.get(sc.detector.signal)
    if column is None or sc.feed.mode == "none":
        return {}
    depth = res["depth"]
    # timed as the run's metrics are (a review: at a coarse log the two disagreed)
    truth = true_transitions(sc, *scored_series(res))
    detector = {f: getattr(sc.detector, f) for f in sc.detector.__dataclass_fields__}
    gauge = None
    if gauged(sc):
        detector["exit"] = "feed"
        gauge = _watched(res, "depth_gauge").astype(np.float32).tobytes()
    return {
        "trace:dt": float(sc.sim.log_dt),
        "trace:x": _watched(res, column).astype(np.float32).tobytes(),
        "trace:depth": depth.astype(np.float32).tobytes(),
        "trace:truth": json.dumps(truth),
        "trace:detector": json.dumps(detector),
        "trace:hand": sc.feed.mode == "hand",
        # the stop within the run (a stop scheduled after sim.t_end is none: the record ran
        # to its end, as the summary reads it)
        "trace:stop_t": (res.metrics.get("drilling") or {}).get("stop_t"),
        "trace:gauge": gauge,
        # when the tip reached stop.at_depth_mm where that stopped the run (the stop came
        # delay_ms later): any setting not stopping before it stops there too
        "trace:depth_stop_t": _depth_stop_t(res),
    }


def _depth_stop_t(res: SimulationResult) -> float | None:
    d = res.metrics.get("drilling") or {}
    if d.get("stop_cause") != "depth":
        return None
    return float(d["stop_t"]) - 1e-3 * res.scenario.stop.delay_ms
