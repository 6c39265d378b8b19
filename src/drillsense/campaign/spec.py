"""Campaigns: many varied drillings of one base scenario, stored as they finish, summarised.

A spec (TOML) names a base scenario, distributions for any scenario key, a run count and a
seed::

    base = "femur-human-robot"
    runs = 200
    seed = 0
    [draw]
    "layer.2.thickness_mm" = { dist = "uniform", low = 6.0, high = 8.0 }
    "bone.strength_std" = { dist = "normal", mean = 0.1, std = 0.02, low = 0.05, high = 0.2 }
    "sensors.current_noise_std" = { dist = "lognormal", median = 0.005, sigma = 0.3 }
    "feed.mode" = { dist = "choice", values = ["robot", "hand"] }

Run k's values come from (seed, k) alone, and so does its ``sim.seed``: the same spec gives
the same runs whatever the order or the batching. Runs go in batches on the local cores
(:func:`.simulation.simulate_many`); each finished batch is one Parquet file, written whole,
so an interrupted campaign loses at most the batch in flight and ``resume`` skips what is
stored. (Issue 12's Dask executor, HTML report and lane-batched kernel are not built yet.)
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from .errors import DrillsenseError, ScenarioError
from .io.atomic import atomic
from .io.toml_text import load_scenario
from .simulation import simulate_many

DISTS = {
    "uniform": ("low", "high"),
    "normal": ("mean", "std"),
    "lognormal": ("median", "sigma"),
    "choice": ("values",),
    "fixed": ("value",),
}
KINDS = ("enter_cortical", "enter_cancellous", "breakthrough")


class SpecError(DrillsenseError):
    """A campaign spec that cannot be run; the message names the key."""


def load_spec(path: str | Path) -> dict:
    """Read and check a spec (a file, or a built-in's name: ``femur-variability``); every
    drawn key is tried on the base before any run."""
    from importlib import resources

    builtin = resources.files("drillsense") / "campaigns" / f"{path}.toml"
    path = Path(str(builtin)) if not Path(path).exists() and builtin.is_file() else Path(path)
    try:
        spec = tomllib.loads(path.read_text())
    except (OSError, UnicodeDecodeError) as exc:
        raise SpecError(f"campaign: cannot read '{path}': {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"campaign: {path}: malformed TOML: {exc}") from None
    unknown = set(spec) - {"name", "base", "runs", "seed", "draw"}
    if unknown:
        raise SpecError(f"campaign: unknown key {sorted(unknown)[0]!r}; allowed: name, base, "
                        "runs, seed, [draw]")  # fmt: skip
    if "base" not in spec:
        raise SpecError("campaign: no base; expected base = a scenario name or file")
    for key, want in (("runs", 1), ("seed", 0)):
        v = spec.setdefault(key, 100 if key == "runs" else 0)
        if not isinstance(v, int) or isinstance(v, bool) or v < want:
            raise SpecError(f"campaign: {key} = {v!r}; expected an integer >= {want}")
    draws = spec.setdefault("draw", {})
    for key, d in draws.items():
        _check_draw(key, d)
    draw_values(spec, 0)  # the first run's scenario: a bad key or value is refused now
    spec.setdefault("name", path.stem)
    return spec


def _check_draw(key: str, d: Any) -> None:
    if not isinstance(d, dict) or d.get("dist") not in DISTS:
        raise SpecError(f"campaign: draw {key!r} = {d!r}; expected a table with dist one of "
                        f"{', '.join(DISTS)}")  # fmt: skip
    need = DISTS[d["dist"]]
    extra = set(d) - {"dist", "low", "high", *need}
    missing = [n for n in need if n not in d]
    if missing or extra:
        raise SpecError(f"campaign: draw {key!r} ({d['dist']}) needs {', '.join(need)}"
                        f"{' and takes low, high' if d['dist'] in ('normal', 'lognormal') else ''}"
                        f"; got {', '.join(sorted(d))}")  # fmt: skip
    if d["dist"] == "choice" and not (isinstance(d["values"], list) and d["values"]):
        raise SpecError(f"campaign: draw {key!r}: values must be a non-empty list")
    lo, hi = d.get("low", -math.inf), d.get("high", math.inf)
    if not (isinstance(lo, int | float) and isinstance(hi, int | float) and lo <= hi):
        raise SpecError(f"campaign: draw {key!r}: low = {lo!r} > high = {hi!r}")


def draw_values(spec: dict, k: int) -> dict[str, Any]:
    """Run k's drawn values, from (seed, k) alone, in the keys' sorted order."""
    rng = np.random.default_rng([spec["seed"], k])
    out: dict[str, Any] = {}
    for key in sorted(spec["draw"]):
        d = spec["draw"][key]
        kind = d["dist"]
        if kind == "fixed":
            value = d["value"]
        elif kind == "choice":
            value = d["values"][int(rng.integers(len(d["values"])))]
        else:
            lo, hi = d.get("low", -math.inf), d.get("high", math.inf)
            for _ in range(1000):  # bounds by rejection: the distribution's shape inside them
                if kind == "uniform":
                    value = float(rng.uniform(d["low"], d["high"]))
                elif kind == "normal":
                    value = float(rng.normal(d["mean"], d["std"]))
                else:
                    value = float(d["median"] * math.exp(d["sigma"] * rng.standard_normal()))
                if lo <= value <= hi:
                    break
            else:
                raise SpecError(
                    f"campaign: draw {key!r}: no value within [{lo}, {hi}] in 1000 draws"
                )
        out[key] = value
    out["sim.seed"] = int(rng.integers(2**31))
    if k == 0:
        _scenario(spec, out)
    return out


def _toml(v: Any) -> str:
    if isinstance(v, str):
        return '"' + v.replace('"', '\\"') + '"'
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(v)


def _scenario(spec: dict, values: dict):
    sets = [f"{k}={_toml(v)}" for k, v in values.items()]
    try:
        return load_scenario(spec["base"], sets)
    except ScenarioError as exc:
        raise SpecError(f"campaign: {exc}") from None


def row_of(k: int, values: dict, res, error: str) -> dict:
    """One stored row: the run's number, its drawn values and what it achieved."""
    row: dict[str, Any] = {"run": k, **{f"draw:{key}": v for key, v in values.items()},
                           "error": error}  # fmt: skip
    if res is None:
        return row
    d = res.metrics.get("drilling") or res.metrics["detection"]
    for kind in KINDS:
        hits = [t for t in d["transitions"] if t["kind"] == kind
                and t.get("t_true") is not None]  # fmt: skip
        row[f"reached:{kind}"] = len(hits)
        row[f"detected:{kind}"] = sum(t["t_event"] is not None for t in hits)
    row["false_events"] = d["false_events"]
    if "plunge_mm" in d:
        row["plunge_mm"] = d["plunge_mm"]
        row["breakthrough_complete"] = bool(d["breakthrough_complete"])
        row["drilled_mm"] = 1e3 * float(np.max(res["depth"]))
    lat = [t.get("latency_mm", t.get("path_mm")) for t in d["transitions"]]
    row["max_latency_mm"] = max((x for x in lat if x is not None), default=None)
    return row


def run_campaign(spec: dict, out: Path, runs: int | None = None, resume: bool = False,
                 batch: int = 8, done=None) -> list[dict]:  # fmt: skip
    """Run (or resume) a campaign into folder ``out``: one Parquet file per batch."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    n = runs or spec["runs"]
    out.mkdir(parents=True, exist_ok=True)
    stored = stored_runs(out) if resume else set()
    if not resume:
        for old in out.glob("part-*.parquet"):
            old.unlink()
    todo = [k for k in range(n) if k not in stored]
    for start in range(0, len(todo), batch):
        ks = todo[start : start + batch]
        values = [draw_values(spec, k) for k in ks]
        scens, rows = [], {}
        for k, v in zip(ks, values, strict=True):
            try:
                scens.append((k, v, _scenario(spec, v)))
            except SpecError as exc:
                rows[k] = row_of(k, v, None, str(exc))
        results = simulate_many([s for _, _, s in scens])
        for (k, v, _), res in zip(scens, results, strict=True):
            rows[k] = row_of(k, v, res, "")
        table = pa.Table.from_pylist([rows[k] for k in sorted(rows)])
        path = out / f"part-{ks[0]:06d}.parquet"
        with atomic(path) as tmp:
            pq.write_table(table, tmp)
        if done is not None:
            done(len(stored) + start + len(ks), n)
    return read_rows(out)


def stored_runs(out: Path) -> set[int]:
    return {int(r["run"]) for r in read_rows(out)}


def read_rows(out: Path) -> list[dict]:
    import pyarrow.parquet as pq

    rows: list[dict] = []
    for part in sorted(out.glob("part-*.parquet")):
        rows += pq.read_table(part).to_pylist()
    return sorted(rows, key=lambda r: r["run"])


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float | None, float | None]:
    """The Wilson score interval of a rate k/n (95 % by default)."""
    if n == 0:
        return None, None
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return mid - half, mid + half


def summary(rows: list[dict]) -> dict:
    """Detection rate per kind with its 95 % interval, false events, plunge percentiles."""
    ok = [r for r in rows if not r.get("error")]
    out: dict[str, Any] = {"runs": len(rows), "errors": len(rows) - len(ok), "detection": {}}
    for kind in KINDS:
        n = sum(int(r.get(f"reached:{kind}") or 0) for r in ok)
        k = sum(int(r.get(f"detected:{kind}") or 0) for r in ok)
        lo, hi = wilson(k, n)
        out["detection"][kind] = {"reached": n, "detected": k,
                                  "rate": k / n if n else None, "ci95": [lo, hi]}  # fmt: skip
    false = [int(r.get("false_events") or 0) for r in ok]
    out["false_events_per_run"] = float(np.mean(false)) if false else None
    out["runs_with_false_events"] = sum(f > 0 for f in false)
    drilled = sum(float(r.get("drilled_mm") or 0.0) for r in ok)
    out["false_events_per_10mm"] = 10.0 * sum(false) / drilled if drilled else None
    plunge = np.array([r["plunge_mm"] for r in ok if r.get("plunge_mm") is not None])
    if len(plunge):
        out["plunge_mm"] = {q: float(np.percentile(plunge, p)) for q, p in
                            (("p50", 50), ("p95", 95), ("p99", 99), ("max", 100))}  # fmt: skip
        out["breakthrough_complete"] = sum(bool(r.get("breakthrough_complete")) for r in ok)
    out["drivers"] = drivers(ok)
    return out


def drivers(rows: list[dict]) -> dict[str, dict]:
    """Which drawn values go with the plunge and with misses: Spearman's rank correlation of
    each numeric drawn key with the plunge and with a run's missed transitions (scipy)."""
    from scipy.stats import spearmanr

    keys = sorted({k for r in rows for k in r if k.startswith("draw:") and k != "draw:sim.seed"})
    missed = np.array([sum(int(r.get(f"reached:{x}") or 0) - int(r.get(f"detected:{x}") or 0)
                           for x in KINDS) for r in rows], float)  # fmt: skip
    plunge = np.array([r.get("plunge_mm") if r.get("plunge_mm") is not None else np.nan
                       for r in rows], float)  # fmt: skip
    out = {}
    for key in keys:
        x = np.array([r.get(key) if isinstance(r.get(key), int | float) else np.nan
                      for r in rows], float)  # fmt: skip
        ok = np.isfinite(x)
        if ok.sum() < 3 or np.ptp(x[ok]) == 0:
            continue
        row = {}
        for name, y in (("plunge", plunge), ("missed", missed)):
            both = ok & np.isfinite(y)
            if both.sum() >= 3 and np.ptp(y[both]) > 0:
                row[name] = float(spearmanr(x[both], y[both]).statistic)
        out[key[len("draw:") :]] = row
    return out
