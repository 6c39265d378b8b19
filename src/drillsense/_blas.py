"""BLAS held to one thread while drillings run side by side in threads."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator


@contextlib.contextmanager
def one_blas_thread() -> Iterator[None]:
    """BLAS on one thread inside the block, as it was after it.

    A run's only BLAS work is its observer's design (a Riccati equation of a few states),
    which more threads do not speed up; but OpenBLAS keeps its idle threads spinning for a
    while after each call, and on a machine whose every core runs a drilling they take a core
    from the others. Measured (20 runs of ``femur-variability`` in one process, 2 cores):
    7.3 s of CPU in 5.2 s of wall by default, 5.0 s in 5.0 s with one BLAS thread.
    """
    import scipy.linalg  # noqa: F401 - loads scipy's own OpenBLAS, so that the limit reaches it
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        yield
