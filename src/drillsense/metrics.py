"""Metrics of a run: step response of the estimate at each true transition, lag, detection.

Definitions (all times in ms from the true transition):

* rise: 10 % to 90 % of the jump; delay: to 50 %; first_98: first time at 98 % (the reading
  that matches the paper's "settling time"); settling: 2 % band, entered for good before the
  next transition (None if the estimate has not settled by then); overshoot in % of the jump,
  as python-control's ``step_info`` defines them. Crossing times are interpolated between log
  samples.
* lag: the time shift tau that best aligns estimate and truth in least squares,
  x_hat(t) ~ x(t - tau), searched over 0-500 ms (refined by a parabola through the minimum).
* detection latency: event time minus true transition time, for the first event of the right
  kind between the transition and the next one; path error = latency x feed rate. Events that
  match no transition are false events.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .drilling.outcome import on_path, outcome
from .observers import nominal
from .result import SimulationResult
from .tissue import Profile

LAG_MAX_S = 0.5


ENERGY_WARN = 1e-3  # a residual beyond this is reported: 50 us reaches 5e-5
CLIP_WARN = 0.001
"""A share of logged rows with a phase current beyond the ADC's range that is said."""
SLOW_DRIVE, SLOW_SHARE = 0.5, 0.05  # below half the reference in over 5 % of the drilling
COARSE_LOG_MM = 0.5  # ten times the events' matching tolerance (outcome.EARLY_MM)


def _crossing(t: np.ndarray, y: np.ndarray, level: float) -> float | None:
    """First time y reaches level (y normalised so that the jump is upward), interpolated."""
    idx = np.nonzero(y >= level)[0]
    if len(idx) == 0:
        return None
    k = int(idx[0])
    if k == 0:
        return float(t[0])
    y0, y1 = y[k - 1], y[k]
    return float(t[k - 1] + (t[k] - t[k - 1]) * (level - y0) / (y1 - y0))


def step_metrics(
    t: np.ndarray, x: np.ndarray, t0: float, v0: float, v1: float, t_next: float
) -> dict:
    """Step-response figures of estimate x(t) for a true jump v0 -> v1 at t0, up to t_next."""
    sel = (t >= t0 - 1e-12) & (t < t_next - 1e-12)
    tt = t[sel] - t0
    y = (x[sel] - v0) / (v1 - v0)
    out: dict[str, Any] = {"t": t0, "from": v0, "to": v1}
    span = f"within its segment ({t0:g} to {t_next:g} s)"
    if len(tt) < 3:
        keys = ("rise_ms", "delay_ms", "first_98_ms", "overshoot_pct", "settling_ms")
        out.update(dict.fromkeys(keys))
        out["null_reasons"] = dict.fromkeys(keys, f"fewer than 3 log rows {span}")
        return out
    c10, c50, c90, c98 = (_crossing(tt, y, lv) for lv in (0.1, 0.5, 0.9, 0.98))
    out["rise_ms"] = None if c10 is None or c90 is None else 1e3 * (c90 - c10)
    out["delay_ms"] = None if c50 is None else 1e3 * c50
    out["first_98_ms"] = None if c98 is None else 1e3 * c98
    why = {}
    if out["rise_ms"] is None:
        why["rise_ms"] = f"the estimate did not cross both 10 % and 90 % of the step {span}"
    if c50 is None:
        why["delay_ms"] = f"the estimate did not reach 50 % of the step {span}"
    if c98 is None:
        why["first_98_ms"] = f"the estimate did not reach 98 % of the step {span}"
    # python-control's step_info definitions (the tests check them against it), in numpy
    out["overshoot_pct"] = max(0.0, 100.0 * (float(np.max(y)) - 1.0))
    outside = np.nonzero(np.abs(y - 1.0) >= 0.02)[0]
    if len(outside) == 0:
        out["settling_ms"] = 0.0
    elif outside[-1] >= len(y) - 1:
        out["settling_ms"] = None
        why["settling_ms"] = f"the estimate did not stay within 2 % of the step {span}"
    else:
        out["settling_ms"] = 1e3 * float(tt[outside[-1] + 1])
    if why:
        out["null_reasons"] = why
    return out


def best_lag(
    t: np.ndarray, x: np.ndarray, truth: Profile | np.ndarray, t_from: float
) -> float | None:
    """Shift tau (s) minimising the mean square of x(t) - truth(t - tau) for t >= t_from.

    The costs of every whole-sample shift up to LAG_MAX_S come from one cross-correlation by
    FFT (O(n log n) in the log's length), the three around the least are computed directly,
    and a parabola through them places the minimum between samples.

    None where no lag is measured: fewer than 10 samples from t_from, a non-finite sample, a
    truth that does not change over the shifts searched (every shift fits alike), or a best
    shift at the search's limit (the lag is that limit or more, not a measured value). Only
    lags are searched (shifts >= 0): an estimate that leads its truth reads as 0.
    """
    if len(t) < 2:
        return None
    dt = float(t[1] - t[0])
    i0 = int(np.searchsorted(t, t_from - 0.5 * dt))
    xs = np.asarray(x[i0:], float)
    n = len(xs)
    if n < 10:
        return None
    y = truth(t) if isinstance(truth, Profile) else np.asarray(truth, float)
    m = min(int(round(LAG_MAX_S / dt)), i0)  # shifts j = 0..m samples
    seg = y[i0 - m :]  # y[i0 + k - j] = seg[k + m - j]
    if not (np.isfinite(xs).all() and np.isfinite(seg).all()) or np.ptp(seg) == 0.0:
        return None

    def cost(j: int) -> float:  # direct, for the few shifts that decide
        return float(np.mean((xs - seg[m - j : m - j + n]) ** 2))

    nfft = 1 << int(np.ceil(np.log2(len(seg) + n)))
    corr = np.fft.irfft(np.fft.rfft(seg, nfft) * np.conj(np.fft.rfft(xs, nfft)), nfft)
    sq = np.concatenate([[0.0], np.cumsum(seg**2)])
    j = np.arange(m + 1)
    costs = (np.dot(xs, xs) - 2.0 * corr[m - j] + sq[m - j + n] - sq[m - j]) / n
    k = int(np.argmin(costs))
    if 0 < k < m:
        c0, c1, c2 = cost(k - 1), cost(k), cost(k + 1)
        den = c0 - 2 * c1 + c2
        shift = 0.5 * (c0 - c2) / den if den > 0 else 0.0
        return (k + shift) * dt
    return None if k == m > 0 else k * dt


def _next_times(prof: Profile, t_end: float) -> list[float]:
    return sorted(set(float(x) for x in prof.t)) + [t_end]


def transitions_metrics(
    t: np.ndarray, x: np.ndarray, prof: Profile, offset: float, t_end: float
) -> list[dict]:
    """Step metrics at each jump of a profile (values shifted by ``offset``)."""
    out = []
    jumps = prof.jumps()
    jump_times = [j[0] for j in jumps] + [t_end]
    breaks = _next_times(prof, t_end)
    for n, (tj, v0, v1) in enumerate(jumps):
        m = step_metrics(t, x, tj, v0 + offset, v1 + offset, jump_times[n + 1])
        after = [b for b in breaks if b > tj + 1e-12]
        nxt = after[0] if after else t_end
        m["flat"] = bool(abs(float(prof(min(nxt, t_end) - 1e-9)) - v1) < 1e-12 * max(1.0, abs(v1)))
        out.append(m)
    return out


def detection_metrics(
    events: list[dict],
    tissue_t: list[float],
    tissue_kind: list[str],
    feed_mm_s: float,
    t_end: float,
) -> dict:
    """Match detected events to the true transitions; latency, path error, false and missed."""
    used = [False] * len(events)
    rows = []
    bounds = (list(tissue_t[1:]) + [t_end + 1.0]) if tissue_t else []
    for tt, kind, t_next in zip(tissue_t, tissue_kind, bounds, strict=True):
        match = None
        for j, ev in enumerate(events):
            if not used[j] and ev["kind"] == kind and tt <= ev["t"] < t_next:
                match = j
                break
        row: dict[str, Any] = {
            "t_true": tt,
            "kind": kind,
            "t_event": None,
            "latency_ms": None,
            "path_mm": None,
        }
        if match is not None:
            used[match] = True
            lat = events[match]["t"] - tt
            row.update(t_event=events[match]["t"], latency_ms=1e3 * lat, path_mm=lat * feed_mm_s)
        rows.append(row)
    false = [ev for j, ev in enumerate(events) if not used[j]]
    lats = [r["latency_ms"] for r in rows if r["latency_ms"] is not None]
    return {
        "transitions": rows,
        "false_events": len(false),
        "false": false,
        "missed": sum(r["latency_ms"] is None for r in rows),
        "max_latency_ms": max(lats) if lats else None,
        "max_path_mm": max(lats) * feed_mm_s / 1e3 if lats else None,
    }


def _mean(rows: list[dict], key: str) -> float | None:
    vals = [r[key] for r in rows if r.get(key) is not None and r.get("flat", True)]
    return float(np.mean(vals)) if vals else None


def true_disturbance(res: SimulationResult) -> np.ndarray:
    """What T_hat estimates: the load plus the friction the nominal model does not know,
    T_d = T_L + (B - B_n) omega (N*m)."""
    _, b_n = nominal(res.scenario)
    return res["T_L"] + (res["B"] - b_n) * res["omega"]


def scored_series(res: SimulationResult) -> tuple[np.ndarray, np.ndarray]:
    """The tip's depth over time as a drilling is scored: the logged rows, with the stop's
    instant and the run's last instant (the kernel's own, ``res.final``) put in where the log
    has no row (a review: at sim.log_dt = 2 s the breakthrough after the last row was lost,
    and a stop depth was interpolated across a retract's reversal)."""
    t, depth, f = res["t"], res["depth"], res.final
    extra = [(f["t"], f["depth"])] if f.get("t", -math.inf) > t[-1] else []
    if f.get("stop_depth") is not None and f.get("stop_t") is not None:
        extra.append((f["stop_t"], f["stop_depth"]))
    extra = [(a, z) for a, z in extra if not np.any(np.isclose(t, a, rtol=0.0, atol=1e-12))]
    if not extra:
        return t, depth
    tt, zz = np.append(t, [a for a, _ in extra]), np.append(depth, [z for _, z in extra])
    order = np.argsort(tt, kind="stable")
    return tt[order], zz[order]


def compute_metrics(res: SimulationResult) -> dict:
    """All metrics of a run as a JSON-ready dict."""
    sc = res.scenario
    t = res["t"]
    t_end = float(t[-1])
    torque = transitions_metrics(t, res["T_hat"], sc.load, 0.0, t_end)
    friction = transitions_metrics(t, res["B_hat"], sc.friction, sc.motor.B, t_end)
    t_dist = true_disturbance(res)
    out: dict[str, Any] = {
        "torque_transitions": torque,
        "friction_transitions": friction,
        "torque_lag_ms": _ms(best_lag(t, res["T_hat"], t_dist, LAG_MAX_S))
        if sc.load.jumps()
        else None,
        "friction_lag_ms": _ms(best_lag(t, res["B_hat"], res["B"], LAG_MAX_S))
        if len(set(sc.friction.value)) > 1
        else None,
        "detection": detection_metrics(res.events, *_within(sc, t_end), sc.sim.feed_mm_s, t_end),
        "energy": dict(res.energy, residual_rel=res.energy_residual()),
        "rms_torque_error": float(np.sqrt(np.mean((res["T_hat"] - t_dist) ** 2))),
    }
    if sc.drilling:
        t_run, depth = scored_series(res)
        out["drilling"] = drill = outcome(sc, t_run, depth, res.events, res.final["z_max"],
                                          res.final["stop_t"])  # fmt: skip
        lats = [r["latency_ms"] for r in drill["transitions"] if r["latency_ms"] is not None]
        out["detection"] = {
            "transitions": drill["transitions"], "false_events": drill["false_events"],
            "false": drill["false"], "missed": drill["missed"], "undecided": drill["undecided"],
            "max_latency_ms": max(lats) if lats else None,
            "max_path_mm": max((r["latency_mm"] for r in drill["transitions"]
                                if r["latency_mm"] is not None), default=None),
        }  # fmt: skip
    lost = res.final.get("events_not_kept", 0)
    out["detection"]["events_not_kept"] = lost
    out["warnings"] = [
        f"the detector hit its limit of {len(res.events)} events: {lost} later events were "
        "not kept (detector.threshold or drift too small for the signal's noise?)"
    ] if lost else []  # fmt: skip
    if sc.drilling:
        out["warnings"] += _coarse_log(sc, res["depth"]) + _cortices_ahead(sc, depth[0])
        if sc.sim.feed_mm_s != type(sc.sim)().feed_mm_s:  # set, it did nothing (a review)
            feed = "feed.rate_mm_s" if sc.feed.mode == "robot" else "feed.push_n"
            out["warnings"].append(
                f"sim.feed_mm_s = {sc.sim.feed_mm_s:g} is the paper's time profiles' feed and "
                f"does nothing under feed.mode = {sc.feed.mode}: the feed is {feed}'s"
            )
        out["warnings"] += _slow_drive(res) + _ended_undecided(sc, out["drilling"])
    residual = out["energy"]["residual_rel"]
    if abs(residual) > ENERGY_WARN:
        out["warnings"].append(
            f"the energy balance closes only to {residual:.2g} of the largest flow: the step is "
            "coarse for these settings (try a smaller sim.dt)"
        )
    adc = sc.sensors
    if adc.current_adc_bits and not sc.continuous:
        largest = np.max(np.abs([res[c] for c in ("i_a", "i_b", "i_c")]), axis=0)  # a row's
        stop_t = res.final.get("stop_t")  # the braking current after a stop misleads nothing
        largest = largest[_before_stop(res)]
        peak = float(np.max(largest, initial=0.0))
        clipped = np.mean(largest > adc.current_range_a) if len(largest) else 0.0
        if clipped > CLIP_WARN:  # a review: all four transitions lost to it, silently
            out["warnings"].append(
                f"the phase currents reach {peak:.3g} A beyond the current ADC's +-"
                f"{adc.current_range_a:g} A in {100 * clipped:.3g} % of the logged rows"
                f"{' before the stop' if stop_t is not None else ''}: the observers see them "
                "clipped (sensors.current_range_a)"
            )
    steps = torque or friction
    out["summary"] = {
        "rise_ms": _mean(steps, "rise_ms"),
        "delay_ms": _mean(steps, "delay_ms"),
        "first_98_ms": _mean(steps, "first_98_ms"),
        "overshoot_pct": _mean(steps, "overshoot_pct"),
        "friction_lag_ms": out["friction_lag_ms"],
        "max_latency_ms": out["detection"]["max_latency_ms"],
        "max_path_mm": out["detection"]["max_path_mm"],
        "false_events": out["detection"]["false_events"],
        "missed": out["detection"]["missed"],
    }
    if sc.drilling:  # no step responses in time: what the drilling did instead
        d, s = out["drilling"], out["summary"]
        out["summary"] = {
            "max_latency_ms": s["max_latency_ms"], "max_latency_mm": s["max_path_mm"],
            "false_events": s["false_events"], "missed": s["missed"],
            "stop_depth_mm": d["stop_depth_mm"], "stop_cause": d["stop_cause"],
            "plunge_mm": d["plunge_mm"],
            "breakthrough_complete": d["breakthrough_complete"],
            "cortex_left_at_stop_mm": d["cortex_left_at_stop_mm"],
        }  # fmt: skip
    return out


def _ended_undecided(sc, drill: dict) -> list[str]:
    """A warning where the run ended (sim.t_end) before its outcome: no stop, no breakthrough
    seen and the bit not through, so its plunge (0) and the transitions it had still to see
    say nothing yet (a newcomer's review: "missed 1" and "plunge_mm 0.0", no word)."""
    if not drill.get("ended_undecided"):
        return []
    open_ = [r for r in drill["transitions"] if r.get("undecided")]
    which = ", ".join(f"{r['kind']} at {r['depth_mm']:.2f} mm" for r in open_)
    seen = "" if not open_ else (
        f"; {len(open_)} transition{'s' if len(open_) > 1 else ''} reached and not yet detected "
        f"({which}) not counted as missed")  # fmt: skip
    return [f"the run ended at sim.t_end = {sc.sim.t_end:g} s before its outcome: no stop, no "
            f"breakthrough seen, the tip at {drill['max_depth_mm']:.2f} mm and the far cortex's "
            f"exit at {drill['exit_depth_mm']:.2f} mm, so its plunge says nothing yet{seen}: "
            "lengthen sim.t_end"]  # fmt: skip


def _coarse_log(sc, depth: np.ndarray) -> list[str]:
    """A warning where the tip moves so far between logged rows that the drilling's times and
    depths, interpolated between them, are coarse (a review: sim.log_dt = 2 s)."""
    step = 1e3 * float(np.max(np.abs(np.diff(depth)), initial=0.0))
    if step <= COARSE_LOG_MM * (1 + 1e-6):  # at the limit itself (0.5 s at 1 mm/s): quiet
        return []
    return [f"the tip moves up to {step:.3g} mm between logged rows (sim.log_dt = "
            f"{sc.sim.log_dt:g} s): the transitions' times and latencies are interpolated "
            "that coarsely (a smaller sim.log_dt scores them finer)"]  # fmt: skip


def _before_stop(res: SimulationResult) -> np.ndarray:
    """The logged rows before the stop (all of them without one)."""
    stop_t = res.final.get("stop_t")
    return res["t"] < stop_t if stop_t is not None else np.ones(len(res["t"]), bool)


def _slow_drive(res: SimulationResult) -> list[str]:
    """A warning where the speed loop did not hold its speed while drilling (a motor or a bus
    too weak for the bit's torque, a winding too slow to follow): a review found such a drill
    stalled on the bone with clean-looking metrics."""
    sc = res.scenario
    if sc.drive.mode != "speed":
        return []
    t, ref = res["t"], sc.drive.speed_ref_rpm * math.pi / 30
    w = res["omega"] * np.sign(ref)  # turning the other way is slow, not fast
    drilling = _before_stop(res)
    slow = drilling & (w < SLOW_DRIVE * abs(ref))
    if np.count_nonzero(slow) <= SLOW_SHARE * max(1, np.count_nonzero(drilling)):
        return []
    share = np.count_nonzero(slow) / np.count_nonzero(drilling)
    rpm = float(np.mean(w[slow])) * 30 / math.pi
    return [
        f"the drill turned below {SLOW_DRIVE:.0%} of drive.speed_ref_rpm = "
        f"{sc.drive.speed_ref_rpm:g} in {share:.0%} of the drilling (from t = "
        f"{float(t[np.argmax(slow)]):.3g} s, {rpm:.3g} rpm on average): the drive does not "
        "deliver the bit's torque (motor.k_e, drive.v_dc, motor.L, the speed loop)"
    ]


def _cortices_ahead(sc, start: float) -> list[str]:
    """A warning where the cortices the tip will enter are not the detector's count, which
    then calls the wrong exit the breakthrough (a start in a pilot hole, a unicortical bone)."""
    n = sum(kind == "enter_cortical" for _, kind in on_path(sc, start)[1])
    if n in (0, sc.detector.cortices):  # none: soft tissue alone, nothing to call
        return []
    return [
        f"the tip's path enters {n} {'cortex' if n == 1 else 'cortices'} (from "
        f"feed.start_mm = {sc.feed.start_mm:g}) but detector.cortices = "
        f"{sc.detector.cortices}: the detector calls the wrong exit the breakthrough "
        f"(set detector.cortices = {n})"
    ]


def _within(sc, t_end: float) -> tuple[list[float], list[str]]:
    """The true transitions that fall inside the run (a shortened run scores only those)."""
    pairs = [(t, k) for t, k in zip(sc.tissue.t, sc.tissue.kind, strict=True) if t < t_end]
    return [p[0] for p in pairs], [p[1] for p in pairs]


def _ms(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else 1e3 * x
