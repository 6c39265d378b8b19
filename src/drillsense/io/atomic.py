"""Files written whole or not at all, folders checked before the work, one writer at a time.

Every result file is written under a temporary name in its own folder and renamed into place
(``os.replace`` is atomic on POSIX), so an interrupt leaves the complete file or none. The
names written so far are kept in :data:`WRITTEN`, for the command line to say what an
interrupt left. Two commands writing into one folder take turns (:func:`folder_lock`), so
their files do not interleave.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from collections.abc import Iterator
from pathlib import Path

from ..errors import DrillsenseError

WRITTEN: list[Path] = []


def check_writable(target: str | Path, option: str, folder: bool = True) -> Path:
    """Refuse, before any work, an output that cannot be written: an empty name, a folder that
    is a file, a path inside a file, a place where a file cannot be created. The check writes
    and removes a probe file (and any folder it had to create), so nothing is left."""
    text = str(target)
    if not text.strip():
        raise DrillsenseError(f"{option} '{text}': empty; allowed: a path")
    path = Path(text)
    if folder and path.exists() and not path.is_dir():
        raise DrillsenseError(f"{option} {path}: exists and is not a folder; allowed: a folder")
    if not folder and path.is_dir():
        raise DrillsenseError(f"{option} {path}: is a folder; allowed: a file name")
    if not folder and not path.parent.is_dir():
        why = "is a file, not a folder" if path.parent.exists() else "does not exist"
        raise DrillsenseError(f"{option} {path}: the folder {path.parent} {why}")
    probe = path if folder else path.parent
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise DrillsenseError(f"{option} {path}: {probe} is a file, not a folder")
    _probe_write(path if folder else path.parent, option, path)
    return path


def _probe_write(folder: Path, option: str, path: Path) -> None:
    created = []
    try:
        for d in reversed([folder, *folder.parents]):
            if not d.exists():
                d.mkdir()
                created.append(d)
        probe = folder / f".drillsense-probe-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise DrillsenseError(f"{option} {path}: cannot write there ({exc.strerror})") from None
    finally:
        for d in reversed(created):
            with contextlib.suppress(OSError):
                d.rmdir()


OWN_FILE = {"run": "timeseries.csv", "observe": "estimates.csv",
            "reproduce": "timeseries_torque.csv", "campaign": "campaign-spec.json",
            "compare": "compare.json"}  # fmt: skip
"""The file only each command writes: run's, observe's and reproduce's metrics.json,
events.json and scenario.toml share names, so one command's output into another's folder
would leave a mix of the two (and a campaign's or compare's beside them, a second review:
a folder whose files no longer say which command wrote them)."""
SHARED = ("run", "observe", "reproduce")  # the commands whose files share names


def check_own(out: Path, command: str) -> None:
    """Refuse a folder that holds another command's output (see :data:`OWN_FILE`)."""
    for other, own in OWN_FILE.items():
        if other != command and (Path(out) / own).exists():
            why = (f", whose metrics.json {command} would replace"
                   if command in SHARED and other in SHARED else "")  # fmt: skip
            raise DrillsenseError(
                f"--out {out}: holds the output of drillsense {other} ({own}){why}; allowed: "
                "a folder of its own"
            )


@contextlib.contextmanager
def atomic(path: Path) -> Iterator[Path]:
    """A temporary path beside ``path`` (same suffix) that becomes ``path`` on success."""
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    try:
        yield tmp
        os.replace(tmp, path)
        WRITTEN.append(path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def write_text(path: Path, text: str) -> None:
    """Write text to path whole or not at all (see :func:`atomic`)."""
    with atomic(path) as tmp:
        tmp.write_text(text)


LOCK_FILE = ".drillsense.lock"
"""Where a filesystem cannot lock a folder (NFS emulates flock with fcntl locks, whose
exclusive lock needs a file open for writing), the lock is this file in it, left in place."""


def _lock(folder: Path) -> int:
    """A descriptor holding the folder's exclusive lock: the folder's own, else its lock file's."""
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        return fd
    except OSError:
        os.close(fd)
    fd = os.open(folder / LOCK_FILE, os.O_WRONLY | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
    except OSError as exc:
        os.close(fd)
        raise DrillsenseError(f"{folder}: cannot be locked for writing ({exc.strerror})") from None
    return fd


@contextlib.contextmanager
def folder_lock(folder: Path) -> Iterator[None]:
    """Hold the folder's lock while a command writes its set of files.

    The lock is taken on the folder itself, so it leaves no file behind (a lock file could not
    be removed afterwards without racing a process that had opened it and waits on it); where
    the filesystem cannot lock a folder, on :data:`LOCK_FILE`."""
    fd = _lock(folder)
    try:
        yield
    finally:
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)
