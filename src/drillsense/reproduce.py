"""``drillsense reproduce``: the paper's two figures and the table of its numbers beside ours."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from . import linear_column
from .background import Background
from .io.output import prepare_out_dir, write_json, write_timeseries
from .io.toml_text import load_scenario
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


def linear_jobs(runs: dict[str, SimulationResult]) -> linear_column.Jobs:
    """What the linear-loop column needs of each run."""
    jobs: linear_column.Jobs = {}
    for key, res in runs.items():
        jobs[key] = {"scenario": res.scenario}
        if key.startswith("friction"):
            jobs[key].update(t=res["t"], omega=res["omega"], B=res["B"])
    return jobs


def reading_of(res: SimulationResult) -> str:
    sc = res.scenario
    return f"{sc.observer.error_angle} rad, P = {sc.motor.poles}"


def build_table(runs: dict[str, SimulationResult], linear: dict[str, Any]) -> list[dict]:
    """Rows: figure, quantity, paper, drillsense, linear loop (python-control), reading."""
    rows = []
    for key in ("torque", "torque_mech"):
        res = runs[key]
        first = res.metrics["torque_transitions"][0]
        lin = linear[key]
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
                "linear_loop": linear[key],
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
                "paper_text": f"< {PAPER['latency_ms']:g}",  # the paper gives a bound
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


# the two cases with a figure first, so that drawing starts early
CASES = {
    "torque": ("paper-torque", []),
    "friction": ("paper-friction", []),
    "torque_mech": ("paper-torque", ["observer.error_angle=mechanical"]),
    "friction_mech": ("paper-friction", ["observer.error_angle=mechanical"]),
}


def reproduce(
    out: Path, run: RunFn | None = None, figures: bool = True, draw: Background | None = None
) -> tuple[list[dict], list[Path]]:
    """Run the paper's scenarios under both readings; write figures, metrics and time series.

    The figures are drawn by ``draw`` (a :class:`.background.Background` that has imported
    matplotlib while the runs went on) or here. The linear-loop column is python-control's,
    kept in the cache folder (:func:`.linear_column.cached_figures`).
    """
    out = prepare_out_dir(out)
    run = run or (lambda name, sets: simulate(load_scenario(name, sets)))
    draw = (draw or Background(preload=lambda: None)) if figures else None
    runs = {}
    for key, (name, sets) in CASES.items():
        runs[key] = res = run(name, sets)
        # each figure goes to be drawn as soon as its run is done, beside the next runs
        for fig_key, path, quantity, label in FIGURES:
            if draw is not None and fig_key == key:
                title = f"{label} (error in {reading_of(res)})"
                draw.submit("drillsense.io.figures:draw", _plot(res), out / path, quantity, title)
    table = build_table(runs, linear_column.cached_figures(linear_jobs(runs)))
    files = []
    for key, res in runs.items():
        path = out / f"timeseries_{key}.csv"
        write_timeseries(path, res)
        files.append(path)
    write_json(out / "metrics.json", {"table": table, **{k: r.metrics for k, r in runs.items()}})
    files.append(out / "metrics.json")
    return table, (draw.results() if draw is not None else []) + files


def _plot(res: SimulationResult) -> dict:
    """The plain data a figure draws (io/figures.Plot's fields), so that the drawing process,
    which receives it, imports matplotlib alone: a SimulationResult would bring numba."""
    return {"name": res.scenario.name, "data": res.data, "events": list(res.events),
            "transitions": list(res.scenario.tissue.t)}  # fmt: skip


FIGURES = (
    ("torque", "fig4_load_torque.png", "torque", "Fig 4: applied vs observed load torque"),
    ("friction", "fig5_friction.png", "friction", "Fig 5: applied vs observed friction"),
)
