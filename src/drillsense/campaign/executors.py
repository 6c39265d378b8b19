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

import math
import os
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

from ..errors import DrillsenseError
from ..io.atomic import atomic
from .runs import row_of, run_batch
from .spec import draw_values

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
    """Run (or resume) a campaign into folder ``out``; returns its rows (traces left out).

    ``workers`` without ``scheduler`` starts a Dask LocalCluster of that many processes;
    neither runs on ``threads`` threads here (default: one per core). ``done(finished,
    total)`` is called first with the runs already stored, then as batches finish.
    """
    n = runs or spec["runs"]
    out.mkdir(parents=True, exist_ok=True)
    stored = stored_runs(out) if resume else set()
    if not resume:
        for old in out.glob("part-*.parquet"):
            old.unlink()
    todo = [k for k in range(n) if k not in stored]
    local = threads or os.cpu_count() or 1
    size = batch or batch_size(len(todo), workers or local)
    batches = [todo[i : i + size] for i in range(0, len(todo), size)]
    finished = len(stored)
    if done is not None:
        done(finished, n)
    if workers is None and scheduler is None:
        results = _local(spec, batches, local)
    else:
        results = _dask(spec, batches, workers, scheduler)
    for ks, rows in results:
        _write_part(out, ks, rows)
        finished += len(ks)
        if done is not None:
            done(finished, n)
    return read_rows(out)


def _local(spec: dict, batches: list[list[int]], workers: int) -> Iterator[tuple[list, list]]:
    with ThreadPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(run_batch, spec, ks): ks for ks in batches}
        try:
            for fut in as_completed(futures):
                yield futures[fut], fut.result()
        finally:  # an interrupt: drop the batches not started, finish none of them
            for fut in futures:
                fut.cancel()


def _dask(spec: dict, batches: list[list[int]], workers: int | None,
          scheduler: str | None) -> Iterator[tuple[list, list]]:  # fmt: skip
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ClusterError("campaign: --workers and --scheduler need Dask; allowed: pip "
                           "install 'drillsense[cluster]', or neither option (the local "
                           "cores)") from None  # fmt: skip
    cluster = None
    try:
        if scheduler is not None:
            client = Client(scheduler, timeout="10s")
        else:
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None)  # fmt: skip
            client = Client(cluster)
    except (OSError, TimeoutError, ValueError) as exc:
        where = scheduler if scheduler is not None else f"a LocalCluster of {workers} workers"
        raise ClusterError(f"campaign: cannot start or reach {where}: {exc}") from None
    try:
        futures = {}
        for ks in batches:
            futures[client.submit(run_batch, spec, ks, retries=RETRIES, pure=False)] = ks
        for fut in as_completed(futures):
            ks = futures[fut]
            try:
                rows = fut.result()
            except Exception as exc:  # noqa: BLE001 - retried and still failed: stored as such
                rows = [row_of(k, draw_values(spec, k), None, f"task failed: {exc}") for k in ks]
            yield ks, rows
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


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
    return {int(r["run"]) for r in read_rows(out)}


def _parts(out: Path) -> list[Path]:
    return sorted(out.glob("part-*.parquet"))


def read_rows(out: Path) -> list[dict]:
    """The stored rows, by run, without their traces."""
    import pyarrow.parquet as pq

    rows: list[dict] = []
    for part in _parts(out):
        names = pq.read_schema(part).names
        keep = [c for c in names if not c.startswith(TRACE_PREFIX)]
        rows += pq.read_table(part, columns=keep).to_pylist()
    # every row gets every column, whichever part it came from: a part whose runs all lack a
    # key (a variant's key, a failed run's metrics) has no such column
    names = list(dict.fromkeys(k for r in rows for k in r))
    return sorted(({k: r.get(k) for k in names} for r in rows), key=lambda r: r["run"])


def read_traces(out: Path) -> list[dict]:
    """The stored traces, by run: ``run`` and the ``trace:`` columns (runs without a trace,
    failed or watching a force sensor, are left out)."""
    import pyarrow.parquet as pq

    traces: list[dict] = []
    for part in _parts(out):
        names = pq.read_schema(part).names
        cols = ["run"] + [c for c in names if c.startswith(TRACE_PREFIX)]
        if len(cols) > 1:
            traces += [r for r in pq.read_table(part, columns=cols).to_pylist()
                       if r.get("trace:x") is not None]  # fmt: skip
    return sorted(traces, key=lambda r: r["run"])
