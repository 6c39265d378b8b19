"""Where a campaign's batches run, and how their rows are stored as they finish.

* local (the default): threads on this machine's cores, no server; the kernel releases the
  GIL (numba ``nogil``), so the threads run drillings truly in parallel;
* ``workers = N``: a Dask ``LocalCluster`` of N single-threaded worker processes;
* ``scheduler = "tcp://HOST:PORT"``: an existing Dask distributed cluster.

Every finished batch is one Parquet file, ``part-<first run>.parquet``, written whole and
atomically by this process, so killing the campaign at any moment loses at most the batches
in flight, and ``resume`` skips the runs already stored. On Dask a task that raises is retried
(``retries``) and a task lost with its worker is re-run elsewhere by the scheduler (up to its
``allowed-failures``); a batch that still fails is stored as rows carrying the error.
"""

from __future__ import annotations

import contextlib
import math
import os
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path
from typing import Any

from ..errors import DrillsenseError
from ..io.atomic import atomic, write_text
from .runs import run_batch
from .spec import SpecError

RETRIES = 2
TRACE_PREFIX = "trace:"


class ClusterError(DrillsenseError):
    """A Dask cluster that cannot be started or reached; the message says which."""


def batch_size(n: int, workers: int) -> int:
    """Runs per task: enough that a worker compiles once and stays busy, few enough that
    every worker gets several tasks and an interrupt loses little (at most 8 runs a task)."""
    return max(1, min(8, math.ceil(n / (4 * max(1, workers)))))


def run_campaign(spec: dict, out: Path, runs: int | None = None, resume: bool = False,
                 batch: int | None = None, workers: int | None = None,
                 scheduler: str | None = None, threads: int | None = None,
                 done: Callable[[int, int], None] | None = None) -> list[dict]:  # fmt: skip
    """Run (or resume) a campaign into folder ``out``; returns its rows (traces left out) for
    runs 0 to n - 1.

    ``workers`` without ``scheduler`` starts a Dask LocalCluster of that many processes;
    neither runs on ``threads`` threads here (default: one per core). ``done(finished,
    total)`` is called first with the runs already stored, then as batches finish. The
    executor is started, and a resumed folder checked, before anything stored is touched.
    """
    n = runs or spec["runs"]
    _need_pyarrow()
    out.mkdir(parents=True, exist_ok=True)
    with _executor(workers, scheduler) as client:
        if resume:
            check_same_campaign(out, spec)
        else:
            for old in out.glob("part-*.parquet"):
                old.unlink()
        write_identity(out, spec)
        stored = stored_runs(out) if resume else set()
        todo = [k for k in range(n) if k not in stored]
        local = threads or os.cpu_count() or 1
        if client is not None:
            local = max(1, len(client.scheduler_info().get("workers", {})))
        size = batch or batch_size(len(todo), local)
        batches = [todo[i : i + size] for i in range(0, len(todo), size)]
        finished = len(stored & set(range(n)))
        if done is not None:
            done(finished, n)
        results = _local(spec, batches, local) if client is None else _dask(spec, batches, client)
        for ks, rows in results:
            _write_part(out, ks, rows)
            finished += len(ks)
            if done is not None:
                done(finished, n)
    return [r for r in read_rows(out) if r["run"] < n]


def _need_pyarrow() -> None:
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        raise DrillsenseError("campaign: the runs are stored as Parquet, which needs pyarrow; "
                              "allowed: pip install 'drillsense[parquet]'") from None  # fmt: skip


@contextlib.contextmanager
def _executor(workers: int | None, scheduler: str | None) -> Iterator[Any]:
    """None for the local threads; else a Dask client, connected (or its LocalCluster
    started) here, before the folder is touched, so a cluster that cannot start leaves the
    stored runs as they were."""
    if workers is None and scheduler is None:
        yield None
        return
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise ClusterError("campaign: --workers and --scheduler need Dask; allowed: pip "
                           "install 'drillsense[cluster]', or neither option (the local "
                           "cores)") from None  # fmt: skip
    where = scheduler if scheduler is not None else f"a LocalCluster of {workers} workers"
    with contextlib.ExitStack() as stack:
        try:
            if scheduler is not None:
                client = stack.enter_context(Client(scheduler, timeout="10s"))
            else:
                cluster = stack.enter_context(LocalCluster(
                    n_workers=workers, threads_per_worker=1, processes=True,
                    dashboard_address=None))  # fmt: skip
                client = stack.enter_context(Client(cluster))
        except Exception as exc:  # noqa: BLE001 - OSError, TimeoutError, CommClosedError...
            raise ClusterError(f"campaign: cannot start or reach {where}: "
                               f"{type(exc).__name__}: {exc}") from None  # fmt: skip
        yield client


def _local(spec: dict, batches: list[list[int]], workers: int) -> Iterator[tuple[list, list]]:
    with ThreadPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(run_batch, spec, ks): ks for ks in batches}
        try:
            for fut in as_completed(futures):
                yield futures[fut], fut.result()
        finally:  # an interrupt: drop the batches not started, finish none of them
            for fut in futures:
                fut.cancel()


def _dask(spec: dict, batches: list[list[int]], client: Any) -> Iterator[tuple[list, list]]:
    """The batches on the cluster, as they finish. A batch the cluster could not finish (its
    retries spent, its workers lost beyond the scheduler's allowed failures, the scheduler
    gone) is not stored: the campaign ends with one line, and ``--resume`` runs it again."""
    from dask.distributed import as_completed as finished

    shared = client.scatter(spec, broadcast=True)  # sent once, not with every task
    futures = {client.submit(run_batch, shared, ks, retries=RETRIES, pure=False): ks
               for ks in batches}  # fmt: skip
    lost: list[int] = []
    reason = ""
    for fut in finished(futures):
        try:
            rows = fut.result()
        except Exception as exc:  # noqa: BLE001 - the cluster's failure, not a run's
            lost += futures[fut]
            reason = reason or f"{type(exc).__name__}: {exc}"
            continue
        yield futures[fut], rows
    if lost:
        raise ClusterError(f"campaign: {len(lost)} runs not stored (the cluster could not "
                           f"finish their batches: {reason}); allowed: --resume runs them "
                           "again")  # fmt: skip


IDENTITY = "campaign-spec.json"


def _identity(spec: dict) -> dict:
    from importlib.metadata import PackageNotFoundError, version

    try:
        ours = version("drillsense")
    except PackageNotFoundError:  # run from a source tree that was never installed
        ours = "unknown"
    return {"spec": spec.get("text", ""), "base": spec.get("base_text", ""),
            "drillsense": ours}  # fmt: skip


def write_identity(out: Path, spec: dict) -> None:
    """What the stored runs were drawn from: the spec's and the base's text, the version."""
    import json

    write_text(out / IDENTITY, json.dumps(_identity(spec), indent=1))


def check_same_campaign(out: Path, spec: dict) -> None:
    """Refuse to resume runs stored from another spec, base scenario or drillsense version."""
    import json

    path = out / IDENTITY
    if not path.exists():
        if _parts(out):
            raise SpecError(f"campaign: {out} holds runs of unknown origin (no {IDENTITY}); "
                            "allowed: another --out, or no --resume to start afresh")  # fmt: skip
        return
    try:
        stored = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise SpecError(f"campaign: cannot read {path}: {exc}") from None
    now = _identity(spec)
    for key, what in (("spec", "the spec"), ("base", "the base scenario"),
                      ("drillsense", "the drillsense version")):  # fmt: skip
        if stored.get(key) != now[key]:
            raise SpecError(f"campaign: {out} holds runs of another campaign ({what} changed); "
                            "allowed: another --out, or no --resume to start afresh")  # fmt: skip


def _write_part(out: Path, ks: list[int], rows: list[dict]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    # every row gets every column (pyarrow takes the columns from the first row alone): a
    # failed run has no metrics
    names = list(dict.fromkeys(k for r in rows for k in r))
    rows = sorted(rows, key=lambda r: r["run"])
    table = pa.Table.from_pylist([{k: r.get(k) for k in names} for r in rows])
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
