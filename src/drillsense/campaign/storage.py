"""A campaign's folder: one Parquet part per finished batch, written whole and atomically,
the identity of the campaign its runs came from, and the rows and traces read back.

Every row read back has every column, whichever part it came from (a part whose runs all lack
a key has no such column); a part that cannot be read is said in one line.
"""

from __future__ import annotations

import json
import tomllib
from collections.abc import Callable
from pathlib import Path

from ..io.atomic import atomic, write_text
from .spec import SpecError

TRACE_PREFIX = "trace:"
IDENTITY = "campaign-spec.json"
LAYOUT = 3
"""The parts' layout: 3, every part with every column of one type, a gauged run's trace with
the gauge's readings (2 read the gauge off the tip's depth, noise-free; 1 had each part's
own columns and types). A folder of another layout is not resumed into."""


def code_digest(root: Path | None = None) -> str:
    """A hash of the contents of drillsense's Python sources: the runs' code itself.

    The version number alone misses an edit, and a scenario that leaves a key out takes the
    code's default: with another default the resumed runs would be another campaign's.
    """
    import hashlib

    root = root or Path(__file__).parent.parent
    digest = hashlib.sha1()
    for path in sorted(root.rglob("*.py")):
        digest.update(f"{path.relative_to(root).as_posix()}\0".encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def runs_from(spec: dict) -> dict:
    """What the stored runs were simulated from: the base scenario as parsed (its comments and
    spacing do not count), the draws, the seed and the --set overrides, each as its key and
    value parsed, in any order (``layer.02.x = 6`` is ``layer.2.x=6.0``: a session's note
    found either another campaign). Not the spec's name, runs or [sweep], nor its comments:
    the summary reads those from the spec each time, so a resume with them changed keeps the
    stored runs."""
    from ..io.toml_text import canonical_key, parse_value

    sets = {}
    for item in spec.get("sets", []):
        key, _, value = str(item).partition("=")
        sets[canonical_key(key)] = parse_value(value.strip())
    return _floats({"base": tomllib.loads(spec.get("base_text", "")),
                    "draw": spec.get("draw", {}), "seed": spec.get("seed", 0),
                    "sets": dict(sorted(sets.items()))})  # fmt: skip


def _floats(x: object) -> object:
    """Every whole number a float holds exactly as that float (6 and 6.0 give the same runs;
    a seed of 2**53 + 1 stays its own)."""
    if isinstance(x, bool):
        return x
    if isinstance(x, int):
        return float(x) if abs(x) <= 2**53 else x
    if isinstance(x, dict):
        return {k: _floats(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_floats(v) for v in x]
    return x


def _identity(spec: dict) -> dict:
    from importlib.metadata import PackageNotFoundError, version

    try:
        ours = version("drillsense")
    except PackageNotFoundError:  # run from a source tree that was never installed
        ours = "unknown"
    return {"runs_from": runs_from(spec), "drillsense": ours, "layout": LAYOUT,
            "code": code_digest()}  # fmt: skip


def write_identity(out: Path, spec: dict) -> None:
    """What the stored runs were drawn from (:func:`runs_from`), the version and a hash of
    the code."""
    write_text(out / IDENTITY, json.dumps(_identity(spec), indent=1, default=str))


def _same(a: object, b: object) -> bool:
    """Equal as stored: as JSON text (a NaN is its own equal, a tuple a list)."""
    return json.dumps(a, sort_keys=True, default=str) == json.dumps(b, sort_keys=True, default=str)


def check_same_campaign(out: Path, spec: dict) -> None:
    """Refuse to resume runs stored from another base scenario, draws, seed or --set, another
    drillsense version, layout of the parts or drillsense code (its sources' contents)."""
    path = out / IDENTITY
    if not path.exists():
        if _parts(out):
            raise SpecError(f"campaign: {out} holds runs of unknown origin (no {IDENTITY}); "
                            "allowed: another --out, or --fresh to discard them")  # fmt: skip
        return
    try:
        stored = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise SpecError(f"campaign: cannot read {path}: {exc}") from None
    now = _identity(spec)
    if "runs_from" in stored:
        then = stored["runs_from"] if isinstance(stored["runs_from"], dict) else {}
        keys = [(then.get(k), now["runs_from"][k], what) for k, what in (
            ("base", "the base scenario"), ("draw", "the spec's [draw]"),
            ("seed", "the spec's seed"), ("sets", "the --set overrides"))]  # fmt: skip
    else:  # written before runs_from: the spec's and the base's text, compared as then
        keys = [
            (stored.get("spec"), spec.get("text", ""), "the spec or its --set"),
            (stored.get("base"), spec.get("base_text", ""), "the base scenario"),
        ]
    keys += [(stored.get(k), now[k], what) for k, what in (
        ("drillsense", "the drillsense version"), ("layout", "the layout of its stored parts"),
        ("code", "drillsense's code"))]  # fmt: skip
    for was, ours, what in keys:
        if not _same(was, ours):
            raise SpecError(f"campaign: {out} holds runs of another campaign ({what} changed); "
                            "allowed: another --out, or --fresh to discard them")  # fmt: skip


def _arrow_type(name: str):
    """The pyarrow type of a :func:`.runs.row_types` name (``list<float64>``, ``json``...)."""
    import pyarrow as pa

    if name.startswith("list<"):
        return pa.list_(_arrow_type(name[5:-1]))
    return pa.string() if name == "json" else pa.type_for_alias(name)


def write_part(out: Path, ks: list[int], rows: list[dict], types: dict[str, str]) -> None:
    """Store one finished batch (its first run names the part), atomically, every part with
    the same columns of the same types (``types``: :func:`.runs.row_types`), so that any
    Parquet reader opens the folder as one table."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    rows = sorted(rows, key=lambda r: r["run"])
    # a key no type was foreseen for is kept, as JSON text (so no part's type can clash)
    names = dict(types)
    names.update((k, "json") for r in rows for k in r if k not in types)
    columns = {}
    for k, t in names.items():
        values = [r.get(k) for r in rows]
        if t == "json":
            values = [None if v is None else json.dumps(v) for v in values]
        # typed from the values, then cast safely: a value its column cannot hold is an
        # error, where pa.array(values, type=...) would truncate 2.5 to 2 in silence
        columns[k] = pa.array(values).cast(_arrow_type(t), safe=True)
    table = pa.table(columns)
    with atomic(out / f"part-{ks[0]:06d}.parquet") as tmp:
        pq.write_table(table, tmp, compression="zstd")


def stored_runs(out: Path) -> set[int]:
    """The numbers of the runs stored in ``out``."""
    return {int(r["run"]) for r in read_rows(out)}


def _read(part: Path, columns: Callable[[list[str]], list[str]]) -> list[dict]:
    """One part's rows, those columns; a part that cannot be read is said in one line."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        return pq.read_table(part, columns=columns(pq.read_schema(part).names)).to_pylist()
    except (OSError, pa.ArrowException) as exc:
        raise SpecError(f"campaign: cannot read {part}: {exc}; allowed: delete it and "
                        "--resume to run its batch again") from None  # fmt: skip


def _parts(out: Path) -> list[Path]:
    return sorted(out.glob("part-*.parquet"))


def read_rows(out: Path) -> list[dict]:
    """The stored rows, by run, without their traces."""
    rows: list[dict] = []
    for part in _parts(out):
        rows += _read(part, lambda names: [c for c in names if not c.startswith(TRACE_PREFIX)])
    # every row gets every column, whichever part it came from: a part whose runs all lack a
    # key (a variant's key, a failed run's metrics) has no such column
    names = list(dict.fromkeys(k for r in rows for k in r))
    return sorted(({k: r.get(k) for k in names} for r in rows), key=lambda r: r["run"])


def read_traces(out: Path) -> list[dict]:
    """The stored traces, by run: ``run`` and the ``trace:`` columns (runs without a trace,
    failed or watching a force sensor, are left out)."""
    traces: list[dict] = []
    for part in _parts(out):
        got = _read(part, lambda names: ["run"] + [c for c in names if c.startswith(TRACE_PREFIX)])
        traces += [r for r in got if r.get("trace:x") is not None]
    return sorted(traces, key=lambda r: r["run"])
