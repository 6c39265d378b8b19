"""A campaign's spec: its base scenario, the distributions drawn for it, and run k's draw.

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
the same runs whatever the order, the batching or the cluster. A ``choice`` among tables sets
several keys at once (a variant: the hand's feed with the observer tuned for it)::

    "feed" = { dist = "choice", values = [
        { "feed.mode" = "robot" },
        { "feed.mode" = "hand", "observer.process_noise" = 4.87e-9 } ] }

An optional ``[sweep]`` names the detector's parameter that the offline threshold sweep
varies and its values (:mod:`.sweep`).
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from ..detection import EVENT_KINDS, DetectorParams
from ..errors import DrillsenseError, ScenarioError
from ..io.toml_text import (
    builtin_names,
    builtin_text,
    canonical_key,
    scenario_from_text,
    toml_value,
)
from ..scenario import SECTIONS, Scenario

DISTS = {
    "uniform": ("low", "high"),
    "normal": ("mean", "std"),
    "lognormal": ("median", "sigma"),
    "choice": ("values",),
    "fixed": ("value",),
}
KINDS = EVENT_KINDS[1:]  # the transitions a run is scored on ("none" is no event)


class SpecError(DrillsenseError):
    """A campaign spec that cannot be run; the message names the key."""


def load_spec(path: str | Path, sets: list[str] | None = None) -> dict:
    """Read and check a spec (a file, or a built-in's name: ``femur-variability``); every
    drawn key is tried on the base before any run. ``sets`` ("KEY=VALUE", as ``drillsense run
    --set``) fix keys the spec does not draw, in every run; they become part of the spec's text
    (the report's spec) and of what ``--resume`` compares (:func:`.storage.runs_from`)."""
    from importlib import resources

    builtin = resources.files("drillsense") / "campaigns" / f"{path}.toml"
    if not Path(path).exists() and not builtin.is_file():
        names = builtin_names("campaigns")
        also = " (a scenario: name it as a spec's base)" if str(path) in builtin_names() else ""
        raise SpecError(f"campaign: '{path}' is neither a spec file nor a built-in campaign"
                        f"{also}; built-ins: {', '.join(names)}")  # fmt: skip
    path = Path(str(builtin)) if not Path(path).exists() else Path(path)
    try:
        text = path.read_text()
        spec = tomllib.loads(text)
    except (OSError, UnicodeDecodeError) as exc:
        raise SpecError(f"campaign: cannot read '{path}': {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"campaign: {path}: malformed TOML: {exc}") from None
    unknown = set(spec) - {"name", "base", "runs", "seed", "draw", "sweep", "targets"}
    if unknown and unknown & set(SECTIONS):
        raise SpecError(f"campaign: {path} has a scenario's [{sorted(unknown & set(SECTIONS))[0]}]"
                        ", not a spec's keys; allowed: a spec (name, base, runs, seed, [draw], "
                        "[sweep], [targets]), e.g. base = this scenario's file")  # fmt: skip
    if unknown:
        raise SpecError(f"campaign: unknown key {sorted(unknown)[0]!r}; allowed: name, base, "
                        "runs, seed, [draw], [sweep], [targets]")  # fmt: skip
    if "base" not in spec:
        raise SpecError("campaign: no base; expected base = a scenario name or file")
    for key, want in (("runs", 1), ("seed", 0)):
        v = spec.setdefault(key, 100 if key == "runs" else 0)
        if not isinstance(v, int) or isinstance(v, bool) or v < want:
            raise SpecError(f"campaign: {key} = {v!r}; expected an integer >= {want}")
    for key, want in (("name", str), ("base", str), ("draw", dict)):
        if key in spec and not isinstance(spec[key], want):
            what = "a string" if want is str else f"a table ([{key}])"
            raise SpecError(f"campaign: {key} = {toml_value(spec[key])}; expected {what}")
    draws = spec.setdefault("draw", {})
    for key, d in draws.items():
        _check_draw(key, d)
    drawn = _check_keys(draws)
    sweep = spec.get("sweep")
    if isinstance(sweep, dict) and str(sweep.get("parameter", "")).startswith("detector."):
        # the name campaign.json and the table print (a review: refused as written there)
        spec["sweep"] = dict(sweep, parameter=sweep["parameter"][len("detector.") :])
    _check_sweep(spec.get("sweep"))
    _check_targets(spec.get("targets"))
    spec["base_text"] = _base_text(str(spec["base"]), path.parent)
    spec.setdefault("name", path.stem)
    spec["sets"] = list(sets or [])
    given: set[str] = set()
    for item in spec["sets"]:
        key = canonical_key(item.split("=", 1)[0])
        if "=" not in item or not key:
            raise SpecError(f"campaign: --set {item!r}; allowed: KEY=VALUE")
        if key == "sim.seed":
            raise SpecError("campaign: --set sim.seed: each run's seed comes from (seed, run); "
                            "allowed: the spec's seed")  # fmt: skip
        if key in drawn or key in given:
            why = "the spec draws it" if key in drawn else "given twice"
            raise SpecError(f"campaign: --set {key}: {why}; allowed: once, a key the spec does "
                            "not draw")  # fmt: skip
        given.add(key)
    spec["text"] = text + "".join(f"\n# --set {item}" for item in spec["sets"])
    for values, draw, what in labelled_candidates(spec):  # every value a run can meet: a bad
        try:  # one is refused now
            scenario_of(spec, values)
        except SpecError as exc:
            raise SpecError(_refusal(spec, values, draw, what, str(exc))) from None
    return spec


def _base_text(base: str, folder: Path) -> str:
    """The base scenario's TOML text: a built-in's, or a file's (beside the spec first, then
    from here). The runs are built from it, so a cluster's workers read no file."""
    if base in builtin_names():
        return builtin_text(base)
    for path in (folder / base, Path(base)):
        if path.is_file():
            try:
                return path.read_text()
            except (OSError, UnicodeDecodeError) as exc:
                raise SpecError(f"campaign: cannot read base '{path}': {exc}") from None
    raise SpecError(f"campaign: base = {base!r} is neither a built-in nor a file (looked beside "
                    f"the spec and here); built-ins: {', '.join(builtin_names())}")  # fmt: skip


def _check_keys(draws: dict) -> dict[str, str]:
    """A key drawn twice (a variant's and a draw of its own), or the run's own seed, would be
    overridden silently: both are refused. Returns each drawn key's draw."""
    seen: dict[str, str] = {}
    for name, d in draws.items():
        keys = [name]
        if d["dist"] == "choice" and isinstance(d["values"][0], dict):
            keys = sorted({k for table in d["values"] for k in table})
        for key in map(canonical_key, keys):
            if key == "sim.seed":
                raise SpecError(f"campaign: draw {name!r} sets sim.seed; each run's seed comes "
                                "from (seed, run); set the spec's seed instead")  # fmt: skip
            if key in seen and seen[key] != name:
                raise SpecError(f"campaign: {key!r} is drawn by both {seen[key]!r} and {name!r}; "
                                "expected one draw per key")  # fmt: skip
            seen[key] = name
    return seen


def candidates(spec: dict) -> list[dict]:
    """Run 0's draw, and beside it each value that any run can take at an edge: every choice
    (every variant's table), each finite bound, a fixed value."""
    return [values for values, _, _ in labelled_candidates(spec)]


def labelled_candidates(spec: dict) -> list[tuple[dict, str | None, str]]:
    """:func:`candidates`, each with the draw it tries (None: run 0's, every draw) and what of
    it, for a refusal that names the spec's entry (a newcomer's review: a bad [draw] value was
    refused as the base file's)."""
    first = draw_values(spec, 0)
    out: list[tuple[dict, str | None, str]] = [(first, None, "run 0's value")]
    for key, d in spec["draw"].items():
        if d["dist"] == "choice":
            picks = [(v, f"values[{i}]") for i, v in enumerate(d["values"])]
        elif d["dist"] == "fixed":
            continue
        else:
            picks = [(d[b], f"{b} = {d[b]!r}") for b in ("low", "high") if d.get(b) is not None]
        for pick, what in picks:
            values = dict(first)
            if isinstance(pick, dict):
                for table in d["values"]:  # the other variants' keys leave with their table
                    for k in table:
                        values.pop(k, None)
                values.update(pick)
            else:
                values[key] = pick
            out.append((values, key, what))
    return out


def _refusal(spec: dict, values: dict, draw: str | None, what: str, text: str) -> str:
    """A candidate's refusal, naming the [draw] entry it came from where the scenario's
    message names one of its keys, not the base file."""
    text = text.removeprefix("campaign: ").removeprefix(f"{spec['base']}: ")
    # the scenario's messages spell a layer's key layer[N].key, the spec's layer.N.key
    said = re.sub(r"layer\[(\d+)\]\.", r"layer.\1.", text)
    for item in spec.get("sets", []):  # a --set's own fault first (an unknown key, a bad value)
        raw = item.split("=", 1)[0].strip()
        key = canonical_key(raw)
        if said.startswith((f"{key} = ", f"--set {key}:", f"--set {raw}:", f"--set '{item}'")):
            said = text.removeprefix(f"--set {key}: ").removeprefix(f"--set {raw}: ")
            return f"campaign: --set {item!r}: {said}"
    for key in [draw] if draw is not None else list(spec["draw"]):
        d = spec["draw"][key]
        tables = [v for v in d["values"] if isinstance(v, dict)] if d["dist"] == "choice" else []
        named = {k for v in tables for k in v} or {key}
        if draw is None and not any(f"{k} = " in said for k in named):
            continue
        if draw is None and tables:  # run 0's variant (a NaN in it matches none: a review)
            i = next((i for i, v in enumerate(d["values"])
                      if all(values.get(k) == x for k, x in v.items())), None)  # fmt: skip
            what = what if i is None else f"{what}, values[{i}]"
        elif draw is None:
            what = f"{what} {toml_value(values[key])}"
        return f"campaign: [draw] {key!r} ({what}): {text}"
    drawn = [f"{k} = {toml_value(v)}" for k, v in values.items() if k != "sim.seed"]
    if draw is None and drawn:  # a rule between keys (sim.dt against a drawn motor.L)
        shown = ", ".join(drawn[:4]) + (", ..." if len(drawn) > 4 else "")
        return f"campaign: {spec['base']} with run 0's draws ({shown}): {text}"
    return f"campaign: {spec['base']}: {text}"


SWEEP_PARAMETERS = ("drift", "canal_drift", "alarm_s", "threshold", "surge", "spread", "lunge")


def _check_sweep(sweep: Any) -> None:
    if sweep is None:
        return
    ok = isinstance(sweep, dict) and set(sweep) <= {"parameter", "values"}
    parameter = sweep.get("parameter", "drift") if ok else None
    if parameter not in SWEEP_PARAMETERS:
        raise SpecError(f"campaign: sweep = {sweep!r}; expected a table with parameter one "
                        f"of {', '.join(SWEEP_PARAMETERS)} (or detector.<it>) and values, "
                        "numbers > 0")  # fmt: skip
    if "values" not in sweep:  # multiples of the runs' own value, made in the summary
        return
    values = sweep["values"]
    if not (
        isinstance(values, list)
        and values
        and all(isinstance(v, int | float) and not isinstance(v, bool) and v > 0 for v in values)
    ):
        raise SpecError(f"campaign: sweep.values = {values!r}; expected a non-empty list of "
                        "numbers > 0")  # fmt: skip
    allowed = next(f for f in dataclasses.fields(DetectorParams) if f.name == parameter)
    for v in values:  # each value as the scenario's loader would check the field
        if why := allowed.metadata["check"](v):
            raise SpecError(f"campaign: sweep.values = {values!r}; expected detector."
                            f"{parameter} values: {why}")  # fmt: skip


TARGET_KEYS = {
    "detection": "the detection rate over every transition, at least (a fraction, 0-1)",
    "false_stops": "the false stops' share of the runs, at most (a fraction, 0-1)",
    "no_complete_breakthrough": "the share of runs with no complete breakthrough, at least "
    "(a fraction, 0-1)",
    "plunge_p99_mm": "the plunge's p99 of the runs that reached the exit, at most (mm; one "
    "number, or a table by feed: robot, hand)",
}
"""A spec's ``[targets]``: the acceptance figures for its own drill (issue 12's by default,
:data:`.summary.TARGETS`)."""


def _check_targets(targets: Any) -> None:
    if targets is None:
        return
    if not isinstance(targets, dict) or set(targets) - set(TARGET_KEYS):
        bad = sorted(set(targets) - set(TARGET_KEYS)) if isinstance(targets, dict) else None
        what = f"key {bad[0]!r}" if bad else f"= {targets!r}"
        raise SpecError(f"campaign: targets {what}; allowed: a table of "
                        f"{', '.join(TARGET_KEYS)}")  # fmt: skip
    for key, v in targets.items():
        values = v.items() if key == "plunge_p99_mm" and isinstance(v, dict) else [(None, v)]
        for feed, x in values:
            fraction = key != "plunge_p99_mm"
            ok = isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) \
                and (0.0 <= x <= 1.0 if fraction else x > 0.0) \
                and feed in (None, "robot", "hand")  # fmt: skip
            if not ok:
                name = f"targets.{key}" + (f".{feed}" if feed else "")
                raise SpecError(f"campaign: {name} = {toml_value(x)}; expected "
                                f"{TARGET_KEYS[key]}")  # fmt: skip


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
    if d["dist"] == "choice":
        values = d["values"]
        if not (isinstance(values, list) and values):
            raise SpecError(f"campaign: draw {key!r}: values must be a non-empty list")
        tables = [isinstance(v, dict) for v in values]
        if any(tables) and not (all(tables) and all(values)):
            raise SpecError(f"campaign: draw {key!r}: values must be all values or all "
                            "non-empty tables of scenario keys")  # fmt: skip
    for name in ("low", "high", "mean", "std", "median", "sigma"):
        v = d.get(name, 0.0)
        if not (isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)):
            raise SpecError(f"campaign: draw {key!r}: {name} = {v!r}; expected a finite number")
    for name in ("std", "median", "sigma"):
        if name in d and d[name] <= 0:
            raise SpecError(f"campaign: draw {key!r}: {name} = {d[name]!r}; expected > 0")
    lo, hi = d.get("low", -math.inf), d.get("high", math.inf)
    if lo > hi or (d["dist"] == "uniform" and lo == hi):
        raise SpecError(f"campaign: draw {key!r}: low = {lo!r}, high = {hi!r}; expected "
                        "low < high")  # fmt: skip
    inside = _mass_inside(d, lo, hi)
    if inside is not None and inside < MIN_MASS:
        raise SpecError(f"campaign: draw {key!r}: low = {lo!r}, high = {hi!r} hold "
                        f"{inside:.2g} of the {d['dist']} distribution (a bound on the wrong "
                        f"side of its centre?); expected bounds that hold at least {MIN_MASS:g} "
                        "of it, or a uniform draw")  # fmt: skip


MIN_MASS = 1e-6
"""The least of a bounded normal or lognormal's mass its bounds may hold: below it every
draw piles on a bound (a review: normal(1, 0.01) within [5, 6] drew 5.0000 every run)."""


def _mass_inside(d: dict, lo: float, hi: float) -> float | None:
    """The share of a normal or lognormal draw's mass within [lo, hi] (None: other kinds)."""
    if d["dist"] == "normal":
        mean, std = d["mean"], d["std"]
    elif d["dist"] == "lognormal":
        mean, std = math.log(d["median"]), d["sigma"]
        lo = math.log(lo) if lo > 0 else -math.inf
        hi = math.log(hi) if hi > 0 else -math.inf
    else:
        return None

    def cdf(x: float) -> float:
        return 0.5 * math.erfc(-(x - mean) / (std * math.sqrt(2.0)))

    return cdf(hi) - cdf(lo)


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
            if isinstance(value, dict):  # a variant: several keys at once
                out.update(value)
                continue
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
            else:  # little mass inside: the same truncated distribution, by its inverse
                value = _inverse_draw(key, d, lo, hi, float(rng.random()))
        out[key] = value
    out["sim.seed"] = int(rng.integers(2**31))
    return out


def _inverse_draw(key: str, d: dict, lo: float, hi: float, u: float) -> float:
    """A normal or lognormal draw within [lo, hi] from one uniform u, through the truncated
    distribution's inverse (scipy): exact however little of the mass lies inside, where
    rejection (tried first, so that a spec's usual draws do not change) gave up. Each route
    draws from the same truncated distribution, so mixing them changes nothing of it."""
    from scipy.stats import truncnorm

    if d["dist"] == "normal":
        mean, std, a, b = d["mean"], d["std"], lo, hi
    else:  # the log's normal, its bounds in logs (a bound <= 0 bounds nothing)
        mean, std = math.log(d["median"]), d["sigma"]
        a = math.log(lo) if lo > 0 else -math.inf
        b = math.log(hi) if hi > 0 else -math.inf
    x = float(truncnorm.ppf(u, (a - mean) / std, (b - mean) / std, loc=mean, scale=std))
    value = x if d["dist"] == "normal" else math.exp(x)
    if not (math.isfinite(value) and lo <= value <= hi):
        raise SpecError(f"campaign: draw {key!r}: no value within [{lo}, {hi}]: the "
                        f"{d['dist']} distribution has no mass there a float can hold; "
                        "expected bounds nearer its centre")  # fmt: skip
    return value


def scenario_of(spec: dict, values: dict) -> Scenario:
    """Run's scenario: the base's text with the drawn values set."""
    sets = spec.get("sets", []) + [f"{k}={toml_value(v)}" for k, v in values.items()]
    try:
        return scenario_from_text(spec["base_text"], str(spec["base"]), sets)
    except ScenarioError as exc:
        text = str(exc)
        for key, v in values.items():  # a drawn key is the spec's [draw], not a --set
            text = text.replace(f"--set {key}:", f"[draw] {key}:")
            text = text.replace(f"--set '{key}={toml_value(v)}'", f"[draw] {key!r}")
        raise SpecError(f"campaign: {text}") from None
