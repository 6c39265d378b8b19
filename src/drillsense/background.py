"""A second process for a command's slow side work, forked before anything heavy is imported.

A command whose figures need matplotlib (half a second to import) starts one at once; the
process imports what it was given while this one imports numba and simulates, then runs the
jobs it is sent. Where fork is not available (or the process fails), the jobs run here.
"""

from __future__ import annotations

import multiprocessing as mp
import queue
import threading
from collections.abc import Callable
from importlib import import_module
from typing import Any

Job = Callable | str
"""A module-level function, or its name "package.module:function": a name lets this process
send a job without importing its module (and what that module imports)."""


def _resolve(fn: Job) -> Callable:
    if isinstance(fn, str):
        module, _, name = fn.partition(":")
        return getattr(import_module(module), name)
    return fn


def _serve(conn, preload: Callable[[], None]) -> None:
    try:
        preload()
        while True:
            job = conn.recv()
            if job is None:
                break
            fn, args = job
            try:
                conn.send(("ok", _resolve(fn)(*args)))
            except Exception as exc:  # sent back: the parent runs the job itself
                conn.send(("error", repr(exc)))
    except (EOFError, OSError):
        pass
    finally:
        conn.close()


class Background:
    """Jobs ``fn(*args)`` (:data:`Job`: module-level functions or their names, picklable
    arguments) run in a forked process that first ran ``preload``; results come back in the
    order jobs were sent."""

    def __init__(self, preload: Callable[[], None]) -> None:
        self._conn = self._proc = None
        self._pending: list[tuple[Job, tuple]] = []
        if "fork" in mp.get_all_start_methods():
            ctx = mp.get_context("fork")
            self._conn, child = ctx.Pipe()
            self._proc = ctx.Process(target=_serve, args=(child, preload), daemon=True)
            self._proc.start()
            child.close()
            # jobs go out from a thread: a large one waits in the pipe until the process has
            # finished the one before, and this one has other work meanwhile
            self._outbox: queue.Queue = queue.Queue()
            self._sender = threading.Thread(target=self._send_all, daemon=True)
            self._sender.start()

    def _send_all(self) -> None:
        while (job := self._outbox.get()) is not None:
            try:
                self._conn.send(job)
            except OSError:
                return

    def submit(self, fn: Job, *args: Any) -> None:
        """Send a job; its result comes from :meth:`results`."""
        self._pending.append((fn, args))
        if self._proc is not None:
            self._outbox.put((fn, args))

    def results(self) -> list[Any]:
        """The results of the jobs sent, in order (a job the process could not run runs here)."""
        out = []
        for fn, args in self._pending:
            status, value = "error", None
            if self._proc is not None:
                try:
                    status, value = self._conn.recv()
                except (EOFError, OSError):
                    self._stop()
            out.append(value if status == "ok" else _resolve(fn)(*args))
        self._pending = []
        return out

    def close(self) -> None:
        if self._proc is not None:
            self._outbox.put(None)
            self._sender.join(timeout=5)
            try:
                self._conn.send(None)
            except OSError:
                pass
        self._stop()

    def _stop(self) -> None:
        if self._proc is not None:
            self._conn.close()
            self._proc.join(timeout=5)
            if self._proc.is_alive():
                self._proc.kill()
            self._proc = None
