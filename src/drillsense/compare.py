"""``drillsense compare``: every observer on the same drilling and the same sensor noise.

Each observer kind runs the scenario with its own keys of ``[observer]`` (the PID with the
scenario's gains, the others with their settings), the same motor, load, sensors and seed, so
the noise draw is the same for all.
"""

from __future__ import annotations

import csv
from dataclasses import replace
from pathlib import Path

import numpy as np

from .io.output import prepare_out_dir, write_json
from .observers.config import KINDS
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
    diff = res["T_hat"] - ideal["T_hat"]
    parts = [
        np.mean((diff[(t >= a) & (t < b)] - np.mean(diff[(t >= a) & (t < b)])) ** 2)
        for a, b in steady_windows(res.scenario, float(t[-1]))
    ]
    return float(np.sqrt(np.mean(parts))) if parts else None


def row_of(kind: str, res: SimulationResult, ideal: SimulationResult) -> dict:
    m = res.metrics
    s = m["summary"]
    det = m["detection"]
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
    return replace(sc, sensors=SensorsParams())


def run_pair(sc: Scenario) -> tuple[SimulationResult, SimulationResult]:
    """The scenario with its sensors and with ideal ones (to separate noise from response)."""
    res, ideal = simulate_many([sc, ideal_sensors(sc)])
    return res, ideal


def compare(
    sc: Scenario, kinds: tuple[str, ...] = KINDS
) -> tuple[list[dict], list[SimulationResult]]:
    """Run the scenario once per observer kind (and once more with ideal sensors, for the
    noise figure), in parallel; rows of figures and the results with the scenario's sensors."""
    scs = [replace(sc, observer=replace(sc.observer, kind=k)) for k in kinds]
    runs = simulate_many(scs + [ideal_sensors(x) for x in scs])
    n = len(kinds)
    rows = [row_of(k, runs[j], runs[n + j]) for j, k in enumerate(kinds)]
    return rows, runs[:n]


def write_compare(
    out: Path, sc: Scenario, rows: list[dict], runs: list[SimulationResult]
) -> list[Path]:
    out = prepare_out_dir(out)
    files = [out / "compare.json", out / "compare.csv", out / "compare.png"]
    settings = {
        "scenario": sc.name,
        "sensors": {
            f: getattr(sc.sensors, f) for f in ("current_noise_std", "position", "encoder_counts")
        },
        "seed": sc.sim.seed,
        "observer": {k: v for k, v in vars(sc.observer).items() if k != "kind"},
    }
    write_json(files[0], {"settings": settings, "rows": rows})
    with open(files[1], "w", newline="") as fh:
        w = csv.writer(fh)
        n = max(len(r["latency_ms"]) for r in rows)
        head = ["observer", "rise_ms", "delay_ms", "first_98_ms", "friction_lag_ms", "rms_error",
                "noise_std", "max_latency_ms", "missed", "false_events"]  # fmt: skip
        w.writerow(head + [f"latency_{k + 1}_ms" for k in range(n)])
        for r in rows:
            w.writerow(
                [r[h] for h in head] + list(r["latency_ms"]) + [""] * (n - len(r["latency_ms"]))
            )
    from .io.figures import compare_figure

    compare_figure(runs, [r["observer"] for r in rows], files[2])
    return files
