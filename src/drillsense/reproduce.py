"""``drillsense reproduce``: the paper's two figures and the table of its numbers beside ours."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import control
import numpy as np

from .io.figures import disturbance_figure
from .io.output import prepare_out_dir, write_json, write_timeseries
from .io.toml_text import load_scenario
from .metrics import LAG_MAX_S, best_lag
from .observers import loop_tf
from .observers.loop_figures import step_figures
from .result import SimulationResult
from .simulation import simulate

PAPER = {
    "rise_ms": 140.0,
    "delay_ms": 65.0,
    "first_98_ms": 183.0,
    "friction_lag_ms": 120.0,
    "latency_ms": 200.0,
    "path_mm": 0.2,
}

RunFn = Callable[[str, list[str]], SimulationResult]


def _linear(res: SimulationResult) -> dict:
    return step_figures(loop_tf(res.scenario))


def _linear_friction_lag(res: SimulationResult) -> float | None:
    """The lag the linear loop alone gives on the run's own disturbance, T_d = (B - B_n) omega."""
    sc = res.scenario
    m = sc.motor
    tf = loop_tf(sc)
    t, w = res["t"], res["omega"]
    # an exactly uniform grid keeps python-control on its fast (single expm) path
    grid = np.arange(len(t)) * sc.sim.log_dt
    t_hat = control.forced_response(tf, grid, (res["B"] - m.B) * w).outputs
    lag = best_lag(t, m.B + t_hat / w, res["B"], LAG_MAX_S)
    return None if lag is None else 1e3 * lag


def reading_of(res: SimulationResult) -> str:
    sc = res.scenario
    return f"{sc.observer.error_angle} rad, P = {sc.motor.poles}"


def build_table(runs: dict[str, SimulationResult]) -> list[dict]:
    """Rows: figure, quantity, paper, drillsense, linear loop (python-control), reading."""
    rows = []
    for key in ("torque", "torque_mech"):
        res = runs[key]
        first = res.metrics["torque_transitions"][0]
        lin = _linear(res)
        for q, label in (
            ("rise_ms", "rise 10-90 % (ms)"),
            ("delay_ms", "delay to 50 % (ms)"),
            ("first_98_ms", "settling: first at 98 % (ms)"),
        ):
            rows.append(
                {
                    "figure": "Fig 4",
                    "quantity": label,
                    "paper": PAPER[q],
                    "drillsense": first[q],
                    "linear_loop": lin[q],
                    "reading": reading_of(res),
                }
            )
        if key == "torque":
            rows.append(
                {
                    "figure": "Fig 4",
                    "quantity": "settling: 2 % band (ms)",
                    "paper": None,
                    "drillsense": first["settling_ms"],
                    "linear_loop": lin["settling_ms"],
                    "reading": reading_of(res) + "; not within the 1 s segment",
                }
            )
            rows.append(
                {
                    "figure": "Fig 4",
                    "quantity": "overshoot (%)",
                    "paper": None,
                    "drillsense": first["overshoot_pct"],
                    "linear_loop": lin["overshoot_pct"],
                    "reading": reading_of(res),
                }
            )
    for key in ("friction", "friction_mech"):
        res = runs[key]
        rows.append(
            {
                "figure": "Fig 5",
                "quantity": "friction lag (ms)",
                "paper": PAPER["friction_lag_ms"],
                "drillsense": res.metrics["friction_lag_ms"],
                "linear_loop": _linear_friction_lag(res),
                "reading": reading_of(res) + ", best-alignment shift",
            }
        )
    for key, fig in (("torque", "Fig 4"), ("friction", "Fig 5")):
        det = runs[key].metrics["detection"]
        rows.append(
            {
                "figure": fig,
                "quantity": "detection latency, worst (ms)",
                "paper": PAPER["latency_ms"],
                "drillsense": det["max_latency_ms"],
                "linear_loop": None,
                "reading": f"{4 - det['missed']}/4 detected, {det['false_events']} false",
            }
        )
        rows.append(
            {
                "figure": fig,
                "quantity": "path error, worst (mm)",
                "paper": PAPER["path_mm"],
                "drillsense": det["max_path_mm"],
                "linear_loop": None,
                "reading": f"at {runs[key].scenario.sim.feed_mm_s:g} mm/s feed",
            }
        )
    return rows


CASES = {
    "torque": ("paper-torque", []),
    "torque_mech": ("paper-torque", ["observer.error_angle=mechanical"]),
    "friction": ("paper-friction", []),
    "friction_mech": ("paper-friction", ["observer.error_angle=mechanical"]),
}


def reproduce(out: Path, run: RunFn | None = None) -> tuple[list[dict], list[Path]]:
    """Run the paper's scenarios under both readings; write figures, metrics and time series."""
    out = prepare_out_dir(out)
    run = run or (lambda name, sets: simulate(load_scenario(name, sets)))
    runs = {key: run(name, sets) for key, (name, sets) in CASES.items()}
    table = build_table(runs)
    files = [
        disturbance_figure(
            runs["torque"],
            out / "fig4_load_torque.png",
            "torque",
            "Fig 4: applied vs observed load torque (error in " + reading_of(runs["torque"]) + ")",
        ),
        disturbance_figure(
            runs["friction"],
            out / "fig5_friction.png",
            "friction",
            "Fig 5: applied vs observed friction (error in " + reading_of(runs["friction"]) + ")",
        ),
    ]
    for key, res in runs.items():
        path = out / f"timeseries_{key}.csv"
        write_timeseries(path, res)
        files.append(path)
    write_json(out / "metrics.json", {"table": table, **{k: r.metrics for k, r in runs.items()}})
    files.append(out / "metrics.json")
    return table, files
