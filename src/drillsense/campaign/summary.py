"""A campaign's summary: detection rates with their intervals, false events and stops, the
plunge and latency distributions, what drives them, and the issue's acceptance figures."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .spec import KINDS

PERCENTILES = (("p50", 50), ("p95", 95), ("p99", 99), ("max", 100))

TARGETS = {"detection": 0.995, "false_stops": 0.005, "no_complete_breakthrough": 0.99,
           "plunge_p99_mm": {"robot": 0.8, "hand": 2.0}}  # fmt: skip
"""Issue 12's acceptance figures, for femur-variability's drill (a 3.2 mm bit), the default
of a spec without ``[targets]`` (:data:`.spec.TARGET_KEYS`)."""
DEFAULT_SOURCE = ("issue 12's, for femur-variability's 3.2 mm bit (a spec's [targets] sets "
                  "its own drill's)")  # fmt: skip


def targets_of(given: dict | None) -> dict:
    """The acceptance targets: a spec's ``[targets]`` over issue 12's, a key or a feed left
    out keeping issue 12's (a plunge target of one number for every feed); ``source`` says
    whose, naming those still issue 12's (a review: a partial table read as all the spec's,
    and {robot = 1.2} had dropped the hand's target)."""
    given = dict(given or {})
    any_given = bool(given)
    plunge = given.pop("plunge_p99_mm", {})
    plunge = plunge if isinstance(plunge, dict) else {"robot": plunge, "hand": plunge}
    out = {**TARGETS, **given, "plunge_p99_mm": {**TARGETS["plunge_p99_mm"], **plunge}}
    kept = [words for key, words in TARGET_WORDS.items() if key not in given]
    kept += [f"{feed} plunge p99" for feed in TARGETS["plunge_p99_mm"] if feed not in plunge]
    if not any_given:
        out["source"] = DEFAULT_SOURCE
    elif kept:
        out["source"] = f"the spec's [targets]; issue 12's for {', '.join(kept)} (3.2 mm bit)"
    else:
        out["source"] = "the spec's [targets]"
    return out


TARGET_WORDS = {"detection": "detection", "false_stops": "false stops",
                "no_complete_breakthrough": "no complete breakthrough"}  # fmt: skip


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float | None, float | None]:
    """The Wilson score interval of a rate k/n (95 % by default)."""
    if n == 0:
        return None, None
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return mid - half, mid + half


def clustered_wilson(ks: list[int], ns: list[int], z: float = 1.96) -> dict:
    """The rate sum(ks)/sum(ns) of transitions that come in runs (run i has ns[i] of them,
    ks[i] detected), with a Wilson interval that does not take them for independent: a run's
    transitions share its bone, feed and noise, so their misses come together.

    The Wilson interval is taken at the effective count n / deff, with the design effect deff
    the ratio of the rate's variance between runs (the ratio estimator's, over runs) to the
    binomial one, at least 1 (never narrower than Wilson's). With no miss or no detection
    that variance is not measured, and deff is the transitions per run: the runs' transitions
    taken as all alike (the interval over runs, the widest the clustering can make it).
    """
    n, k = sum(ns), sum(ks)
    if n == 0:
        return {"count": k, "of": n, "rate": None, "ci95": [None, None], "design_effect": None}
    p, m = k / n, sum(ni > 0 for ni in ns)
    deff = max(1.0, n / m)
    if 0 < k < n and m > 1:
        between = m / (m - 1) * sum((ki - p * ni) ** 2 for ki, ni in zip(ks, ns, strict=True))
        deff = max(1.0, between / (n * n) / (p * (1 - p) / n))
    lo, hi = wilson(p * n / deff, n / deff, z)
    return {"count": k, "of": n, "rate": p, "ci95": [lo, hi], "design_effect": deff}


def _rate(k: int, n: int) -> dict:
    lo, hi = wilson(k, n)
    return {"count": k, "of": n, "rate": k / n if n else None, "ci95": [lo, hi]}


def _percentiles(x: list[float]) -> dict[str, float] | None:
    if not x:
        return None
    return {q: float(np.percentile(x, p)) for q, p in PERCENTILES}


def _reached_exit(r: dict) -> bool:
    return int(r.get("reached:breakthrough") or 0) > 0


def _plunges(rows: list[dict]) -> list[float]:
    return [r["plunge_mm"] for r in rows if _reached_exit(r)]


def undecided(r: dict) -> bool:
    """A drilling run that ended (``sim.t_end``) before its outcome: no stop, no breakthrough
    detected and the bit's full diameter not through, so whether it would stop falsely, in
    time or too late is not known (a review: 9 of 20 runs short of the exit were scored as
    passes, and one cut off 0.17 mm past it as a miss). Rows stored before ``stopped`` was
    kept read it from ``false_stop``."""
    if r.get("plunge_mm") is None or r.get("error"):
        return False
    stopped = r.get("stopped")
    if stopped is None:
        stopped = bool(r.get("false_stop"))
    # a false stop decided (under stop.action = "none", the breakthrough event it would have
    # stopped on) is no undecided run (a review: such runs were emptied, 0/0 false stops)
    return (not stopped and not r.get("breakthrough_complete") and not r.get("false_stop")
            and int(r.get("detected:breakthrough") or 0) == 0)  # fmt: skip


UNDECIDED = {
    "reached:breakthrough": 0,
    "detected:breakthrough": 0,
    "latency_mm:breakthrough": None,
    "plunge_mm": None,
    "false_stop": None,
    "breakthrough_complete": None,
}
"""What an undecided run's row cannot say (:func:`undecided`)."""


def summary(rows: list[dict], name: str = "", targets: dict | None = None) -> dict:
    """Detection rate per kind with its 95 % interval, false events and stops, plunge and
    latency percentiles (overall and per feed), drivers and the acceptance figures against
    ``targets`` (a spec's ``[targets]``; issue 12's where None: :func:`targets_of`)."""
    ok = [r for r in rows if not r.get("error")]
    out: dict[str, Any] = {"name": name, "runs": len(rows), "errors": len(rows) - len(ok),
                           "detection": {}}  # fmt: skip
    # a run that ended undecided scores its transitions before the exit, not its exit, stop,
    # breakthrough or plunge
    out["undecided"] = sum(undecided(r) for r in ok)
    ok = [dict(r, **UNDECIDED) if undecided(r) else r for r in ok]
    # per run: the transitions of each kind its tip reached, and those detected
    ns = {kind: [int(r.get(f"reached:{kind}") or 0) for r in ok] for kind in KINDS}
    ks = {kind: [int(r.get(f"detected:{kind}") or 0) for r in ok] for kind in KINDS}
    for kind in KINDS:
        rate = clustered_wilson(ks[kind], ns[kind])
        out["detection"][kind] = {"reached": rate["of"], "detected": rate["count"],
                                  "rate": rate["rate"], "ci95": rate["ci95"],
                                  "design_effect": rate["design_effect"]}  # fmt: skip
    out["detection_all"] = clustered_wilson(
        [sum(r) for r in zip(*ks.values(), strict=True)],
        [sum(r) for r in zip(*ns.values(), strict=True)],
    )
    false = [int(r.get("false_events") or 0) for r in ok]
    out["false_events_per_run"] = float(np.mean(false)) if false else None
    out["runs_with_false_events"] = sum(f > 0 for f in false)
    drilled = sum(max(0.0, float(r.get("drilled_mm") or 0.0)) for r in ok)
    out["false_events_per_10mm"] = 10.0 * sum(false) / drilled if drilled else None
    drilling = [r for r in ok if r.get("plunge_mm") is not None]
    out["false_stops"] = sum(bool(r.get("false_stop")) for r in drilling)
    # planned stops (stop.at_depth_mm) that came before the detector's: no false stops
    out["depth_stops"] = sum(r.get("stopped_by") == "depth" for r in drilling)
    # a drill with no stop is scored by the stop it would have made (runs._false_stop)
    out["no_stop"] = bool(drilling) and all(r.get("stop_action") == "none" for r in drilling)
    out["false_stop_rate"] = _rate(out["false_stops"], len(drilling))
    if drilling:
        # the plunge over the runs whose tip reached the far cortex's exit: a run stopped
        # before it (a false stop, counted apart) plunged nowhere, and its 0 mm would hide
        # the tail
        out["plunge_mm"] = _percentiles(_plunges(drilling))
        out["plunge_runs"] = len(_plunges(drilling))
        out["breakthrough_complete"] = sum(bool(r.get("breakthrough_complete")) for r in drilling)
        out["by_feed"] = {}
        for mode in sorted({str(r.get("feed_mode")) for r in drilling}):
            mine = [r for r in drilling if str(r.get("feed_mode")) == mode]
            out["by_feed"][mode] = {
                "runs": len(mine), "plunge_runs": len(_plunges(mine)),
                "plunge_mm": _percentiles(_plunges(mine)),
                "breakthrough_complete": sum(bool(r.get("breakthrough_complete")) for r in mine),
                "false_stops": sum(bool(r.get("false_stop")) for r in mine),
                # over the feed's every run, as the pooled figure (not only those that plunged)
                "latency_mm": _latencies([r for r in ok if str(r.get("feed_mode")) == mode]),
            }  # fmt: skip
    out["latency_mm"] = _latencies(ok)
    out["drivers"] = drivers(ok)
    out["drivers_left_out"] = drivers_left_out(ok)
    out["drivers_min_runs"] = MIN_CASES  # the report's words read it (io does not import this)
    modes = sorted({str(r.get("feed_mode")) for r in ok if r.get("feed_mode") is not None})
    if len(modes) > 1:  # pooled, a feed's own draws (a robot's rate, a hand's push) blur
        out["drivers_by_feed"] = {m: drivers([r for r in ok if r.get("feed_mode") == m])
                                  for m in modes}  # fmt: skip
    out["targets"] = targets_of(targets)
    out["acceptance"] = acceptance(out, out["targets"])
    return out


def _latencies(rows: list[dict]) -> dict[str, dict]:
    """Each kind's latency in depth over the runs that detected it (a run's worse transition
    of the kind): its count and percentiles."""
    out = {}
    for kind in KINDS:
        lat = [r[f"latency_mm:{kind}"] for r in rows if r.get(f"latency_mm:{kind}") is not None]
        p = _percentiles(lat)
        if p is not None:
            out[kind] = {"n": len(lat), **p}
    return out


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.2f} %"


def false_stop_label(s: dict) -> str:
    """What the summary's false stops count: the drill's stops before the exit, or with no
    stop in the runs (``stop.action = "none"``) the first breakthrough event before it."""
    if s.get("no_stop"):
        return "false stops (no stop: a breakthrough event before the exit)"
    return "false stops (stopped before the exit)"


def _target(name: str, target: str, value: str, met: bool | None) -> dict:
    return {"name": name, "target": target, "value": value, "met": met}


def acceptance(s: dict, targets: dict | None = None) -> list[dict]:
    """The figures against their targets (:func:`targets_of`; value as text; met None where
    the campaign has no run to say)."""
    aim = targets or targets_of(None)
    det, fs = s["detection_all"], s["false_stop_rate"]
    rows = [
        _target("detection rate, every transition", f">= {_pct(aim['detection'])}",
                f"{_pct(det['rate'])} ({det['count']}/{det['of']})",
                None if det["rate"] is None else det["rate"] >= aim["detection"]),
        _target(false_stop_label(s), f"<= {_pct(aim['false_stops'])} of runs",
                f"{_pct(fs['rate'])} ({fs['count']}/{fs['of']})",
                None if fs["rate"] is None else fs["rate"] <= aim["false_stops"]),
    ]  # fmt: skip
    if fs["of"]:
        whole = 1.0 - s["breakthrough_complete"] / fs["of"]
        least = aim["no_complete_breakthrough"]
        rows.append(_target("no complete breakthrough", f">= {_pct(least)} of runs",
                            _pct(whole), whole >= least))  # fmt: skip
    for mode, limit in aim["plunge_p99_mm"].items():
        feed = s.get("by_feed", {}).get(mode)
        if feed and feed["plunge_mm"]:
            p99 = feed["plunge_mm"]["p99"]
            rows.append(_target(f"{mode} plunge p99, of the runs that reached the exit",
                                f"<= {limit} mm", f"{p99:.2f} mm ({feed['plunge_runs']} runs)",
                                p99 <= limit))  # fmt: skip
    if s.get("undecided"):
        rows.insert(0, _target(
            "runs that ended undecided (no stop, no breakthrough seen, the bit not through; "
            "their exit, stop and plunge are left out)", "= 0",
            f"{s['undecided']} of {s['runs'] - s.get('errors', 0)}: lengthen sim.t_end",
            False))  # fmt: skip
    if s.get("errors"):
        # a failed run drilled nothing: the figures above are of the others, and not the spec's
        left_out = " (the failed run left out)" if s["errors"] == 1 else \
            f" (the {s['errors']} failed runs left out)"  # fmt: skip
        for row in rows:
            row["value"] += left_out
        rows.insert(0, _target("runs that failed", "= 0", f"{s['errors']} of {s['runs']}", False))
    return rows


def drivers(rows: list[dict]) -> dict[str, dict]:
    """Which drawn values go with the plunge, the misses and the false stops: Spearman's rank
    correlation of each numeric drawn key with the plunge, a run's missed transitions and
    whether it stopped falsely (scipy)."""
    from scipy.stats import spearmanr

    keys = sorted({k for r in rows for k in r if k.startswith("draw:") and k != "draw:sim.seed"})
    plunge, missed, false_stop = _outcomes(rows)
    # a miss or a false stop in a handful of runs gives a rank correlation that is noise (a
    # review: one miss in 40 runs read as +0.27 and -0.27 beside two drawn values)
    outcomes = [("plunge", plunge)] + [(name, y) for name, y in (("missed", missed),
                                                                  ("false_stop", false_stop))
                                       if few_cases(y) is None]  # fmt: skip
    out = {}
    for key in keys:
        x = np.array([r.get(key) if isinstance(r.get(key), int | float) else np.nan
                      for r in rows], float)  # fmt: skip
        ok = np.isfinite(x)
        if ok.sum() < 3 or np.ptp(x[ok]) == 0:
            continue
        row = {}
        for name, y in outcomes:
            both = ok & np.isfinite(y)
            if both.sum() >= 3 and np.ptp(y[both]) > 0:
                row[name] = float(spearmanr(x[both], y[both]).statistic)
        out[key[len("draw:") :]] = row
    return out


MIN_CASES = 5
"""The fewest runs with a miss (or a false stop), and without, that a rank correlation with
it is given over."""


def few_cases(y: np.ndarray) -> str | None:
    """Why a yes-or-no outcome's (a count's) rank correlation is not given: fewer than
    MIN_CASES runs with it or without it (None: given)."""
    y = y[np.isfinite(y)]
    yes = int(np.sum(y > 0))
    if 0 < yes < MIN_CASES or 0 < len(y) - yes < MIN_CASES:
        return f"{yes} of {len(y)} runs: too few either way to correlate (at least {MIN_CASES})"
    return None


def _outcomes(rows: list[dict]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each run's plunge (NaN where the tip did not reach the exit), missed transitions and
    false stop (NaN where not scored)."""
    missed = np.array([sum(int(r.get(f"reached:{x}") or 0) - int(r.get(f"detected:{x}") or 0)
                           for x in KINDS) for r in rows], float)  # fmt: skip
    # the plunge of the runs that reached the exit, as the plunge's percentiles take it (a
    # review: the 0 mm of runs stopped before it moved a correlation from 0.39 to 0.43)
    plunge = np.array([r["plunge_mm"] if _reached_exit(r) and r.get("plunge_mm") is not None
                       else np.nan for r in rows], float)  # fmt: skip
    false_stop = np.array([float(r["false_stop"]) if r.get("false_stop") is not None
                           else np.nan for r in rows])  # fmt: skip
    return plunge, missed, false_stop


def drivers_left_out(rows: list[dict]) -> dict[str, str]:
    """The outcomes :func:`drivers` gives no correlation for, and why."""
    _, missed, false_stop = _outcomes(rows)
    why = {name: few_cases(y) for name, y in (("missed", missed), ("false_stop", false_stop))}
    return {name: w for name, w in why.items() if w is not None}
