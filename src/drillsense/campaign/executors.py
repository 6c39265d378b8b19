"""Where a campaign's batches run (their rows are stored as they finish, :mod:`.storage`).

* local (the default): threads on this machine's cores, no server; the kernel releases the
  GIL (numba ``nogil``), so the threads run drillings truly in parallel;
* ``workers = N``: a Dask ``LocalCluster`` of N single-threaded worker processes;
* ``scheduler = "tcp://HOST:PORT"``: an existing Dask distributed cluster.

Every finished batch is one Parquet file, ``part-<first run>.parquet``, written whole and
atomically by this process, so killing the campaign at any moment loses at most the batches
in flight, and ``resume`` skips the runs already stored. On Dask a task that raises is retried
(``retries``) and a task lost with its worker is re-run elsewhere by the scheduler (up to its
``allowed-failures``); a batch that still fails is not stored (the campaign ends with one line
and ``resume`` runs it again), while a run that fails inside a batch is a row with its error.
"""

from __future__ import annotations

import contextlib
import math
import os
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path
from typing import Any

from .._blas import one_blas_thread
from ..errors import DrillsenseError
from .runs import row_types, run_batch
from .storage import check_same_campaign, read_rows, stored_runs, write_identity, write_part

RETRIES = 2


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
        types = row_types(spec)  # every part's columns, whichever runs it holds
        results = _local(spec, batches, local) if client is None else _dask(spec, batches, client)
        with contextlib.closing(results):  # a failure here cancels the batches not started
            for ks, rows in results:
                write_part(out, ks, rows, types)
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
        from dask.distributed import Client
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
                cluster = stack.enter_context(local_cluster(workers))
                client = stack.enter_context(Client(cluster))
        except Exception as exc:  # noqa: BLE001 - OSError, TimeoutError, CommClosedError...
            raise ClusterError(f"campaign: cannot start or reach {where}: "
                               f"{type(exc).__name__}: {exc}") from None  # fmt: skip
        if scheduler is not None:
            _same_code(client, where)
        yield client


def local_cluster(workers: int) -> Any:
    """A LocalCluster of ``workers`` single-threaded processes, no dashboard, and its workers'
    statistical profiler off: with no dashboard nobody reads it, and it sampled the drilling
    thread's stack every 10 ms under the GIL (a busy worker's event loop took 3.1 % of a core
    with it, 1.8 % without, December 2026), time taken from the other worker's core. The
    setting is each nanny's own (``config``), so a worker its nanny restarts keeps it; a
    ``dask.config.set`` block would be undone, for a restart, when the block closed."""
    from dask.distributed import LocalCluster

    # the scheduler serves /health and /metrics even without a dashboard, on port 8787 unless
    # told otherwise (a review: a second campaign warned that it was taken): any free port of
    # this machine's own interface
    return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                        dashboard_address=None,
                        scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"},
                        config={"distributed.worker.profile.enabled": False})  # fmt: skip


def _same_code(client: Any, where: str) -> None:
    """Refuse a cluster whose workers run other drillsense code than this client (the
    campaign's identity, its code hash, is the client's): their rows would be another
    campaign's. Workers that join later are not asked."""
    from .storage import code_digest

    ours = code_digest()
    try:
        theirs = client.run(code_digest)
    except Exception as exc:  # noqa: BLE001 - a worker without drillsense, or gone
        raise ClusterError(f"campaign: cannot ask the workers of {where} which drillsense they "
                           f"run: {type(exc).__name__}: {exc}; allowed: drillsense installed on "
                           "every worker") from None  # fmt: skip
    other = sorted(w for w, digest in theirs.items() if digest != ours)
    if other:
        raise ClusterError(f"campaign: {len(other)} of {len(theirs)} workers of {where} run "
                           f"other drillsense code than this client ({other[0]}: code "
                           f"{theirs[other[0]]}, here {ours}); allowed: the same drillsense "
                           "on every worker")  # fmt: skip


def _local(spec: dict, batches: list[list[int]], workers: int) -> Iterator[tuple[list, list]]:
    # Dask's workers need no such limit: their nanny starts them with OMP_NUM_THREADS=1
    with one_blas_thread(), ThreadPoolExecutor(max_workers=workers) as pool:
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
    try:
        for fut in finished(futures):
            try:
                rows = fut.result()
            except Exception as exc:  # noqa: BLE001 - the cluster's failure, not a run's
                lost += futures[fut]
                reason = reason or f"{type(exc).__name__}: {exc}"
                continue
            yield futures[fut], rows
    finally:  # closed early (an interrupt, a failure to store): the batches left are cancelled
        client.cancel([fut for fut in futures if not fut.done()])
    if lost:
        raise ClusterError(f"campaign: {len(lost)} runs not stored (the cluster could not "
                           f"finish their batches: {reason}); allowed: --resume runs them "
                           "again")  # fmt: skip
