"""``drillsense export``: a simulated run written as a recorded log, in the form ``observe``
reads, with the sensor imperfections asked for, so that the way from a bench log to the
estimates can be tested against the simulation that made it.

The log holds the time, the three phase currents and the rotor position as a drive records
them (an angle, an encoder counter or the hall states), the readings of the sensors beside the
motor where the run has them (``thrust_sensor``, ``depth_gauge``, each on the row of the
sample that took it where the log's rows allow it: :func:`.simulation.at_their_samples`), and
the truth a bench would know from elsewhere (T_L, depth). Noise is drawn from a
seed the user sets.
"""

from __future__ import annotations

import math
from fnmatch import fnmatch
from pathlib import Path

import numpy as np

from ..errors import DrillsenseError
from ..kernel import SENSOR_COLUMNS
from ..logformat import hall_table
from ..simulation import at_their_samples, simulate
from .atomic import OWN_FILE, atomic
from .output import csv_text, read_timeseries
from .toml_text import load_scenario

FORMATS = ("csv", "parquet")
EXACT_MAX_ROWS = 2_000_000  # beyond, the file's 9 digits are used as they are


RUN_FILES = ("timeseries*.csv", "estimates.csv", "compare.csv", "part-*.parquet")
"""The tables drillsense's commands write into their folders (run's, reproduce's four, observe's,
compare's, a campaign's parts): never a log's name there."""


def check_export(run_dir: Path, fmt: str, out: str | None, noise_ok: bool, counts: int,
                 hall: bool, seed: int) -> None:  # fmt: skip
    """Refuse, before any work, an export that cannot be what was asked."""
    if not (run_dir / "timeseries.csv").is_file() or not (run_dir / "scenario.toml").is_file():
        raise DrillsenseError(f"export: {run_dir} holds no timeseries.csv and scenario.toml; "
                              "allowed: a folder written by drillsense run")  # fmt: skip
    if fmt not in FORMATS:
        raise DrillsenseError(f"export: --format {fmt}; allowed: {', '.join(FORMATS)}")
    suffixes = {".csv": "csv", ".parquet": "parquet", ".pq": "parquet"}
    suffix = Path(out).suffix.lower() if out else ""
    if out and suffixes.get(suffix) != fmt:
        own = " or ".join(k for k, v in suffixes.items() if v == fmt)
        raise DrillsenseError(
            f"export: --out {out} has the suffix '{suffix}', not a {fmt} file's (--format "
            f"{fmt}); allowed: {own} (observe reads a log by it)"
        )
    # a review: --out RUN_DIR/timeseries.csv replaced the run's own time series with the log
    # (a second review: a reproduce folder's tables, having no scenario.toml, were replaced)
    # only a table that is there (a third: timeseries_hall.csv, a new name, had been refused),
    # in any case (Timeseries.CSV is timeseries.csv on a case-blind disk)
    ours = out and any(fnmatch(Path(out).name.lower(), f) for f in RUN_FILES)
    theirs = _commands(Path(out).parent) if ours and Path(out).exists() else []
    if theirs:
        raise DrillsenseError(
            f"export: --out {out} is a table of drillsense {theirs[0]} in {Path(out).parent}; "
            "allowed: another name (log.csv or log.parquet, say)"
        )
    if not noise_ok:
        raise DrillsenseError("export: --noise must be a finite number >= 0 (A)")
    if counts < 0 or seed < 0:
        raise DrillsenseError("export: --counts and --seed must be >= 0")
    if counts and hall:
        raise DrillsenseError("export: --counts and --hall together; allowed: one position")


def _commands(folder: Path) -> list[str]:
    """The drillsense commands whose output a folder holds (:data:`.atomic.OWN_FILE`)."""
    return [c for c, own in OWN_FILE.items() if (folder / own).exists()]


TRUTH = ("T_L", "depth", "T_hat")
"""The columns a log carries beside its signals, for scoring its events."""


def log_columns(run_dir: Path, noise_a: float = 0.0, counts: int = 0, hall: bool = False,
                seed: int = 0) -> dict[str, np.ndarray]:  # fmt: skip
    """The log's columns from a run folder (timeseries.csv and scenario.toml)."""
    run_dir = Path(run_dir)
    series, scen = run_dir / "timeseries.csv", run_dir / "scenario.toml"
    if not series.is_file() or not scen.is_file():
        raise DrillsenseError(f"export: {run_dir} holds no timeseries.csv and scenario.toml "
                              "(a folder written by drillsense run)")  # fmt: skip
    sc = load_scenario(str(scen))
    data = read_timeseries(series)
    missing = [c for c in ("t", "i_a", "i_b", "i_c", "theta_m", *TRUTH) if c not in data]
    if missing:
        raise DrillsenseError(f"export: {series} has no column {', '.join(missing)}; allowed: "
                              "the columns drillsense run writes")  # fmt: skip
    data = _exact(data, sc)  # re-runs the whole simulation (seconds)
    rng = np.random.default_rng(seed)
    cols = {"t": data["t"]}
    for ph in ("i_a", "i_b", "i_c"):
        cols[ph] = data[ph] + (noise_a * rng.standard_normal(len(data["t"])) if noise_a else 0.0)
    theta = data["theta_m"]
    if hall:
        # the sector of each sample, written as the code that observe reads back
        code_of = {sector: code for code, sector in hall_table().items()}
        sector = np.floor(sc.motor.pole_pairs * theta / (math.pi / 3)).astype(int) % 6
        codes = np.array([code_of[k] for k in range(6)])[sector]
        for bit, name in ((2, "hall_a"), (1, "hall_b"), (0, "hall_c")):
            cols[name] = ((codes >> bit) & 1).astype(float)
    elif counts:
        cols["counts"] = np.floor(theta / (2 * math.pi) * counts)
    else:
        cols["theta_m"] = theta
    for truth in TRUTH:
        cols[truth] = data[truth]
    for sensed in SENSOR_COLUMNS:  # the force sensor's and the gauge's readings, where fitted
        if sensed in data:
            cols[sensed] = at_their_samples(sc, sensed, data[sensed])
    return cols


def _exact(data: dict, sc) -> dict:
    """The run's signals at full precision: the run again from its scenario.toml (the
    simulation is deterministic), checked against the file's 9 digits; the file's own
    columns if it does not match (a file from elsewhere, or edited)."""
    if len(data["t"]) > EXACT_MAX_ROWS:
        return data
    res = simulate(sc, metrics=False)
    again = {name: res[name] for name in data if name in res.columns}
    if len(again.get("t", ())) != len(data["t"]):
        return data
    for name in ("i_a", "theta_m"):
        scale = max(1e-30, float(np.max(np.abs(data[name]))))
        if np.max(np.abs(again[name] - data[name])) > 1e-7 * scale:
            return data
    return {**data, **again}


def write_log(cols: dict[str, np.ndarray], path: Path, fmt: str) -> Path:
    """Write the columns as CSV (header row) or Parquet, atomically."""
    if fmt not in FORMATS:
        raise DrillsenseError(f"export: --format {fmt}; allowed: {', '.join(FORMATS)}")
    path = Path(path)
    with atomic(path) as tmp:
        if fmt == "csv":
            tmp.write_text(csv_text(cols, list(cols), "%.17g"))
        else:
            try:
                import pyarrow as pa
                import pyarrow.parquet as pq
            except ImportError:
                raise DrillsenseError(
                    "export: Parquet needs pyarrow: pip install 'drillsense[parquet]'"
                ) from None
            pq.write_table(pa.table({k: np.asarray(v) for k, v in cols.items()}), tmp)
    return path
