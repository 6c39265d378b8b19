"""BLAS held to one thread while drillings run side by side in threads."""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable, Iterator
from typing import Any

_lock = threading.Lock()
_open = 0  # blocks open now: the limit is the process's, so it holds until the last closes
_limit: Any = None


def _from_any_thread(change: Callable[[], Any]) -> Any:
    """``change()`` to OpenBLAS's limit, from whichever thread. threadpoolctl (3.6 and newer)
    lets one thread at a time set it, the first that did, for as long as it lives; the lock
    serialises ours, and no thread keeps the control after (a user's own limits still work)."""
    from threadpoolctl import OpenBLASController

    clear = getattr(OpenBLASController, "clear_controlling_thread", lambda force: None)
    clear(force=True)
    try:
        return change()
    finally:
        clear(force=True)


@contextlib.contextmanager
def one_blas_thread() -> Iterator[None]:
    """BLAS on one thread inside the block, as it was once the last open block has closed.

    A run's only BLAS work is its observer's design (a Riccati equation or a matrix
    exponential of a few states), which more threads do not speed up; but a call that wakes
    OpenBLAS's threads leaves them spinning for a while after it, and on a machine whose every
    core runs a drilling they take a core from the others. Measured (``femur-variability``, 20
    runs in one process, 2 cores): 7.0 s of CPU in 4.9 s of wall uncapped, 4.9 in 4.9 capped.

    The limit is the whole process's while any block is open, in any thread; blocks may
    overlap across threads. It reaches the libraries loaded when it is set: scipy's own
    OpenBLAS is loaded with any scenario (``load_scenario`` imports scipy.linalg), and imported
    here again so that it always is. An OpenBLAS built on OpenMP limits per thread, so there
    the pool's threads would not see it (the PyPI wheels of numpy and scipy use pthreads).
    """
    global _open, _limit
    with _lock:
        if _open == 0:
            import scipy.linalg  # noqa: F401 - loads scipy's OpenBLAS, so that the limit reaches it
            from threadpoolctl import threadpool_limits

            _limit = _from_any_thread(lambda: threadpool_limits(limits=1, user_api="blas"))
        _open += 1
    try:
        yield
    finally:
        with _lock:
            _open -= 1
            if _open == 0:
                _from_any_thread(_limit.restore_original_limits)
                _limit = None
