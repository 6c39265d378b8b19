"""Result files: every output is a file a person can open (CSV, JSON, PNG)."""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import DrillsenseError
from ..result import SimulationResult
from .atomic import check_own, check_writable, folder_lock, write_text
from .toml_text import to_toml


def prepare_out_dir(out: Path) -> Path:
    """Create the output folder; refuse a path that cannot be one."""
    out = check_writable(out, "--out")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise DrillsenseError(f"--out {out}: {exc.strerror}") from None
    return out


def _clean(x: Any) -> Any:
    """JSON-ready: numpy scalars to Python, NaN/Inf to None."""
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_clean(v) for v in x]
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def write_json(path: Path, obj: Any) -> None:
    write_text(path, json.dumps(_clean(obj), indent=2) + "\n")


def csv_text(cols, names, fmt: str = "%.9g", first: str | None = None) -> str:
    """A header row of names, then one row per sample (np.savetxt's format, a quarter
    faster); ``cols`` maps each name to its array; ``first``: the first column's format."""
    table = np.column_stack([cols[n] for n in names])
    row = ",".join([first or fmt] + [fmt] * (len(names) - 1)) + "\n"
    return ",".join(names) + "\n" + "".join(row % tuple(r) for r in table.tolist())


def write_timeseries(path: Path, res: SimulationResult) -> None:
    """``timeseries.csv``: a header row of signal names, SI units, one row per log step."""
    text = csv_text(res, res.columns)
    write_text(path, text)


def read_timeseries(path: Path) -> dict[str, np.ndarray]:
    """Read a ``timeseries.csv`` (ours or a bench log with the same header) by column name;
    a damaged file (a truncated row, text, no rows) is refused in one line."""
    want = "allowed: a header row, then rows of as many numbers (a file drillsense run wrote)"
    try:
        with open(path) as fh:
            header = fh.readline().strip().split(",")
        with warnings.catch_warnings():  # no rows: said below, in the one line
            warnings.simplefilter("ignore", UserWarning)
            data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        why = str(exc).split(";")[0]  # numpy's advice to select columns is not ours
        raise DrillsenseError(f"{path}: cannot be read ({why}); {want}") from None
    if data.shape[0] == 0 or data.shape[1] != len(header):
        what = "no rows" if data.shape[0] == 0 else f"rows of {data.shape[1]} values"
        raise DrillsenseError(f"{path}: a header of {len(header)} columns and {what}; {want}")
    return {name: data[:, j] for j, name in enumerate(header)}


def write_run(out: Path, res: SimulationResult, figure: bool = True) -> list[Path]:
    """Write a run's files: timeseries.csv, metrics.json, events.json, scenario.toml, figure."""
    out = prepare_out_dir(out)
    files = [
        out / "timeseries.csv",
        out / "metrics.json",
        out / "events.json",
        out / "scenario.toml",
    ]
    with folder_lock(out):
        check_own(out, "run")  # under the lock: a command started beside this one
        write_timeseries(files[0], res)
        write_json(files[1], res.metrics)
        write_json(files[2], res.events)
        write_text(files[3], to_toml(res.scenario))
        if figure:
            from .figures import run_figure

            files.append(run_figure(res, out / "run.png"))
        else:
            drop_stale(out / "run.png")
    return files


def drop_stale(figure: Path) -> None:
    """Remove an earlier run's figure from a folder this run writes without one: beside
    another run's data it would be read as this run's."""
    figure.unlink(missing_ok=True)


def write_estimates(out: Path, obs, sc, figure: bool = True) -> list[Path]:
    """``observe``'s files: estimates.csv (t, omega, T_e, T_hat, B_hat), events.json,
    metrics.json, scenario.toml and observe.png."""
    out = prepare_out_dir(out)
    names = ("t", "omega", "T_e", "T_hat", "B_hat")
    files = [
        out / "estimates.csv",
        out / "events.json",
        out / "metrics.json",
        out / "scenario.toml",
    ]
    # the time in full: a lab's log may keep a clock's absolute seconds (a review: 1.7e9 s
    # at nine digits lost every sample's time)
    write_text(files[0], csv_text({"t": obs.t, **obs.columns}, names, first="%.17g"))
    write_json(files[1], obs.events)
    write_json(files[2], obs.metrics)
    write_text(files[3], to_toml(sc))
    if figure:
        from .figures import estimates_figure

        files.append(estimates_figure(obs.t, obs.columns, obs.events, out / "observe.png", sc.name,
                                      obs.sensed))  # fmt: skip
    else:
        drop_stale(out / "observe.png")
    return files
