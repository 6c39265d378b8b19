"""``drillsense compare``: every observer on the same drilling and the same sensor noise.

Each observer kind runs the scenario with its own keys of ``[observer]`` (the PID with the
scenario's gains, the others with their settings), the same motor, load, sensors and seed, so
the noise draw is the same for all.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

from .errors import ScenarioError
from .io.atomic import atomic
from .io.output import drop_stale, prepare_out_dir, write_json
from .metrics import true_disturbance
from .observers import measurement_noise
from .observers.config import KINDS
from .observers.registry import CONTINUOUS
from .result import SimulationResult
from .scenario import Scenario
from .sensors import SensorsParams
from .simulation import simulate_many

MIN_WINDOW_S = 0.4


def steady_windows(sc: Scenario, t_end: float) -> list[tuple[float, float]]:
    """The last 40 % of every stretch (>= 0.4 s) where load and friction are both constant."""
    marks = {0.0, t_end, *map(float, sc.load.t), *map(float, sc.friction.t)}
    times = sorted(x for x in marks if 0.0 <= x <= t_end)
    out = []
    for a, b in zip(times, times[1:], strict=False):
        if b - a < MIN_WINDOW_S:
            continue
        mid = 0.5 * (a + b)
        flat = all(
            abs(float(p(a + 1e-9)) - float(p(mid))) < 1e-15
            and abs(float(p(b - 1e-9)) - float(p(mid))) < 1e-15
            for p in (sc.load, sc.friction)
        )
        if flat:
            out.append((b - 0.4 * (b - a), b))
    return out


def estimate_noise(res: SimulationResult, ideal: SimulationResult) -> float | None:
    """Standard deviation of T_hat at steady state (N*m) caused by the sensors: the RMS over
    the steady windows of the estimate with the scenario's sensors minus the estimate of the
    same run with ideal sensors, so the observer's own settling is not counted as noise."""
    t = res["t"]
    if res.scenario.drilling:
        # no steady stretch in a bone, but the truth cancels in the difference: its spread
        # from the detector's arming to the first of the two stops (each at its detection;
        # after it the drill brakes, which would be counted as noise)
        stops = [r.final.get("stop_t") for r in (res, ideal)]
        end = min([x for x in stops if x is not None], default=math.inf)
        n = min(len(t), len(ideal["t"]))
        keep = (t[:n] >= res.scenario.detector.arm_s) & (t[:n] <= end)
        diff = (res["T_hat"][:n] - ideal["T_hat"][:n])[keep]
        return float(np.std(diff)) if len(diff) > 1 else None
    diff = res["T_hat"] - ideal["T_hat"]
    parts = [
        np.mean((diff[(t >= a) & (t < b)] - np.mean(diff[(t >= a) & (t < b)])) ** 2)
        for a, b in steady_windows(res.scenario, float(t[-1]))
    ]
    return float(np.sqrt(np.mean(parts))) if parts else None


def first_stop(runs: list[SimulationResult]) -> float:
    """The earliest of the runs' stops (s; inf where none stopped): the end of the window
    their errors are compared over."""
    return min((r.final["stop_t"] for r in runs if r.final.get("stop_t") is not None),
               default=math.inf)  # fmt: skip


def rms_error(res: SimulationResult, end: float = math.inf) -> float:
    """The RMS of T_hat against what it estimates (:func:`.metrics.true_disturbance`, N*m)
    before ``end`` (s): on a drilling, the first of the compared observers' stops, after which
    one brakes while another drills on (a review: the PID, which missed three of four
    transitions and drilled on through soft tissue, had the best RMS error, the others'
    windows holding their braking)."""
    keep = res["t"] < end
    err = (res["T_hat"] - true_disturbance(res))[keep]
    return float(np.sqrt(np.mean(err**2))) if len(err) else math.nan


def row_of(kind: str, res: SimulationResult, ideal: SimulationResult,
           end: float = math.inf) -> dict:  # fmt: skip
    """One observer's figures: the step responses' on a scenario of steps in time (the
    paper's), the drilling's where it drills (each observer stops the drill on its own
    detection, so each has its own plunge; the RMS error before ``end``, the first of the
    compared observers' stops: :func:`rms_error`)."""
    m = res.metrics
    s = m["summary"]
    det = m["detection"]
    if res.scenario.drilling:
        return {
            "observer": kind,
            "max_latency_mm": s["max_latency_mm"],
            "missed": det["missed"],
            "false_events": det["false_events"],
            "plunge_mm": s["plunge_mm"],
            "breakthrough_complete": s["breakthrough_complete"],
            "stop_depth_mm": s["stop_depth_mm"],
            "rms_error": rms_error(res, end),
            "rms_until_s": end if math.isfinite(end) else None,
            "noise_std": estimate_noise(res, ideal),
            "latency_mm": [r["latency_mm"] for r in det["transitions"]],
            "latency_ms": [r["latency_ms"] for r in det["transitions"]],
        }
    return {
        "observer": kind,
        "rise_ms": s["rise_ms"],
        "delay_ms": s["delay_ms"],
        "first_98_ms": s["first_98_ms"],
        "friction_lag_ms": m["friction_lag_ms"],
        "rms_error": m["rms_torque_error"],
        "noise_std": estimate_noise(res, ideal),
        "latency_ms": [r["latency_ms"] for r in det["transitions"]],
        "max_latency_ms": det["max_latency_ms"],
        "missed": det["missed"],
        "false_events": det["false_events"],
    }


def ideal_sensors(sc: Scenario) -> Scenario:
    """The scenario with ideal sensors and the same observer gains: the Kalman filter keeps
    the noise it was told to expect (else it would be another filter, tuned for none)."""
    obs = sc.observer
    if obs.kind == "kalman":
        obs = replace(
            obs,
            measurement_noise=measurement_noise(sc),
            current_noise=obs.current_noise or sc.sensors.current_noise_std or 1e-3,
        )
    return replace(sc, sensors=SensorsParams(), observer=obs)


def run_pair(sc: Scenario) -> tuple[SimulationResult, SimulationResult]:
    """The scenario with its sensors and with ideal ones (to separate noise from response)."""
    res, ideal = simulate_many([sc, ideal_sensors(sc)])
    return res, ideal


def runnable(sc: Scenario, kinds: tuple[str, ...] = KINDS) -> tuple[str, ...]:
    """The observer kinds the scenario can run: under continuous control those with a
    continuous form (not the Kalman filter, designed in discrete time)."""
    return tuple(k for k in kinds if not sc.continuous or k in CONTINUOUS)


def compare(
    sc: Scenario, kinds: tuple[str, ...] | None = None
) -> tuple[list[dict], list[SimulationResult]]:
    """Run the scenario once per observer kind (by default every kind it can run, see
    :func:`runnable`), and once more with ideal sensors for the noise figure, in parallel;
    rows of figures and the results with the scenario's sensors. Each kind's scenario is
    checked as a scenario file's would be."""
    kinds = runnable(sc) if kinds is None else kinds
    scs = [sc.replace(observer__kind=k) for k in kinds]
    runs = simulate_many(scs + [ideal_sensors(x) for x in scs])
    n = len(kinds)
    end = first_stop(runs[:n]) if sc.drilling else math.inf
    rows = [row_of(k, runs[j], runs[n + j], end) for j, k in enumerate(kinds)]
    return rows, runs[:n]


def write_compare(
    out: Path, sc: Scenario, rows: list[dict], runs: list[SimulationResult], figure: bool = True
) -> list[Path]:
    out = prepare_out_dir(out)
    files = [out / "compare.json", out / "compare.csv"]
    settings = {
        "scenario": sc.name,
        "sensors": {
            f: getattr(sc.sensors, f) for f in ("current_noise_std", "position", "encoder_counts")
        },
        "seed": sc.sim.seed,
        "observer": {k: v for k, v in vars(sc.observer).items() if k != "kind"},
    }
    write_json(files[0], {"settings": settings, "rows": rows})
    with atomic(files[1]) as tmp, open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        head = [k for k, v in rows[0].items() if not isinstance(v, list)]
        lists = [k for k, v in rows[0].items() if isinstance(v, list)]  # latency_ms, _mm
        n = max(len(r["latency_ms"]) for r in rows)
        unit = {k: k.rsplit("_", 1)[1] for k in lists}
        w.writerow(head + [f"latency_{j + 1}_{unit[k]}" for k in lists for j in range(n)])
        for r in rows:
            padded = [x for k in lists for x in list(r[k]) + [""] * (n - len(r[k]))]
            w.writerow([r[h] for h in head] + padded)
    if figure:
        from .io.figures import Plot, compare_figure  # matplotlib only to draw

        plots = [Plot.of(r, T_d=true_disturbance(r)) for r in runs]
        for plot, r in zip(plots, runs, strict=True):
            if not plot.transitions:  # a drilling's are in depth: when the tip met each
                plot.transitions = [x["t_true"] for x in r.metrics["detection"]["transitions"]]
        files.append(compare_figure(plots, [r["observer"] for r in rows], out / "compare.png"))
    else:
        drop_stale(out / "compare.png")
    return files


def parse_seeds(text: str) -> list[int]:
    """Seeds from "0-9" or "0,3,7" (ranges inclusive)."""
    out: list[int] = []
    for part in text.split(","):
        a, dash, b = part.strip().partition("-")
        if not a.isdigit() or (dash and not b.isdigit()) or (dash and int(b) < int(a)):
            raise ScenarioError(f"--seeds '{text}': expected seeds like 0-9 or 0,3,7 "
                                "(a range from the smaller seed up)")  # fmt: skip
        out += list(range(int(a), int(b) + 1)) if dash else [int(a)]
    return out


def parse_noises(text: str) -> list[float]:
    """Current-noise levels (A) from "0.02,0.05,0.1"."""
    try:
        out = [float(x) for x in text.split(",")]
    except ValueError:
        out = []
    if not out or not all(x >= 0 and np.isfinite(x) for x in out):
        raise ScenarioError(f"--noise '{text}': expected current noise levels in A, e.g. 0.02,0.05")
    return out


SWEPT = ("delay_ms", "noise_std", "max_latency_ms", "missed", "false_events")
SWEPT_DRILLING = ("max_latency_mm", "plunge_mm", "noise_std", "missed", "false_events")


def swept(sc: Scenario) -> tuple[str, ...]:
    """The figures a sweep gives: the drilling's where the scenario drills."""
    return SWEPT_DRILLING if sc.drilling else SWEPT


def sweep(
    sc: Scenario, noises: list[float], seeds: list[int], kinds: tuple[str, ...] | None = None,
    done: Callable[[int, int], None] | None = None,
) -> list[dict]:  # fmt: skip
    """Every observer (as :func:`compare`) at each current-noise level over the seeds: each
    figure's mean, spread (standard deviation), least and largest, per observer and level.
    Every level, kind and seed is checked as a scenario file's value would be."""
    kinds = runnable(sc) if kinds is None else kinds
    rows = []
    per_level = len(kinds) * (2 * len(seeds) if sc.drilling else len(seeds) + 1)
    total = len(noises) * per_level
    levels = {}  # every level, kind and seed checked before the first run
    for noise in noises:
        try:
            at = sc.replace(sensors__current_noise_std=noise)
            levels[noise] = {k: (at.replace(observer__kind=k),
                                 [at.replace(observer__kind=k, sim__seed=s) for s in seeds])
                             for k in kinds}  # fmt: skip
        except ScenarioError as exc:
            raise ScenarioError(f"current noise {noise:g} A: {exc}") from None
    for n_done, noise in enumerate(noises):
        runs, refs = [], []
        for kind in kinds:
            base, seeded = levels[noise][kind]
            runs += seeded
            # the seed draws a drilling's bone too: its ideal-sensor run drills the same bone
            refs += [ideal_sensors(x) for x in seeded] if sc.drilling else [ideal_sensors(base)]
        step = n_done * per_level
        results = simulate_many(
            runs + refs, done=None if done is None else (lambda k, _n, s=step: done(s + k, total))
        )
        per_ref = len(seeds) if sc.drilling else 1
        # each seed's errors over the window all its observers drilled (compare's)
        ends = [first_stop(results[i :: len(seeds)][: len(kinds)]) if sc.drilling else math.inf
                for i in range(len(seeds))]  # fmt: skip
        for j, kind in enumerate(kinds):
            mine = results[j * len(seeds) : (j + 1) * len(seeds)]
            own = results[len(runs) + j * per_ref : len(runs) + (j + 1) * per_ref]
            per_seed = [row_of(kind, r, own[i if sc.drilling else 0], ends[i])
                        for i, r in enumerate(mine)]  # fmt: skip
            rows.append({"observer": kind, "current_noise_std": noise, "seeds": seeds,
                         **{k: _spread([r[k] for r in per_seed]) for k in swept(sc)}})  # fmt: skip
    return rows


def _spread(values: list) -> dict:
    v = np.array([np.nan if x is None else float(x) for x in values])
    ok = v[np.isfinite(v)]
    if len(ok) == 0:
        return {"mean": None, "std": None, "min": None, "max": None, "n": 0}
    return {"mean": float(ok.mean()), "std": float(ok.std()), "min": float(ok.min()),
            "max": float(ok.max()), "n": int(len(ok))}  # fmt: skip


def write_sweep(out: Path, sc: Scenario, rows: list[dict], figure: bool = True) -> list[Path]:
    out = prepare_out_dir(out)
    files = [out / "compare.json", out / "compare.csv"]
    settings = {"scenario": sc.name, "sensors": vars(sc.sensors), "observer": vars(sc.observer)}
    write_json(files[0], {"settings": settings, "sweep": rows})
    with atomic(files[1]) as tmp, open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        stats = ("mean", "std", "min", "max")
        keys = swept(sc)
        w.writerow(["observer", "current_noise_std", "seeds"]
                   + [f"{k}_{s}" for k in keys for s in stats])  # fmt: skip
        for r in rows:
            w.writerow([r["observer"], r["current_noise_std"], len(r["seeds"])]
                       + [r[k][s] for k in keys for s in stats])  # fmt: skip
    if figure:
        from .io.figures import sweep_figure  # matplotlib only to draw

        latency = "max_latency_mm" if sc.drilling else "max_latency_ms"
        files.append(sweep_figure(rows, out / "compare.png", latency))
    else:
        drop_stale(out / "compare.png")
    return files
