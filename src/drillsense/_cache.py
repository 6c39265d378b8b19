"""numba's cache, keyed by this package's own source.

numba checks a cached function against the timestamp of its own file only: an edit to a helper
that the kernel inlines from another module would leave the old compiled kernel in use. So the
cache lives in a folder named by a hash of every source file's name, size and modification
time: a changed file is a new folder, and the same source finds its own. A user's
NUMBA_CACHE_DIR is kept. It must run before any function of the package is compiled
(``drillsense/__init__.py``).
"""

from __future__ import annotations

import functools
import hashlib
import os
import shutil
import sys
import time
from pathlib import Path

KEEP = 4  # cache folders of other source versions kept (the newest), for switching branches
IDLE_S = 86400.0
"""A folder beyond the newest KEEP is removed only once untouched this long: another process
(a second checkout, a CI clone beside an edited tree) may still be compiling into it, and
numba fails a compile whose cache folder vanished under it (seen: an edited tree's start-up
removed a test run's folder mid-run)."""


@functools.cache  # once a process: the start's numba folder and the linear column both ask
def source_key(root: Path) -> str:
    """A hash of the package's Python sources: names, sizes and modification times (a tenth
    of the cost of hashing their contents, at every start; an edit changes the time)."""
    digest = hashlib.sha1()
    for path in sorted(root.rglob("*.py")):
        st = path.stat()
        digest.update(f"{path.relative_to(root)}:{st.st_size}:{st.st_mtime_ns};".encode())
    return digest.hexdigest()[:16]


def use_source_keyed_cache() -> None:
    """Point numba at the cache folder of this source, unless the user chose one."""
    if "NUMBA_CACHE_DIR" in os.environ:
        return
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "drillsense"
    here = base / source_key(Path(__file__).parent)
    try:
        fresh = not here.exists()
        here.mkdir(parents=True, exist_ok=True)
        if fresh:
            _prune(base, here)
    except OSError:
        return  # an unwritable home: numba's own default applies
    os.environ["NUMBA_CACHE_DIR"] = str(here)
    if "numba" in sys.modules:
        # imported before drillsense: numba read its configuration already, so read it again
        # (its cache locators read it when each function is first compiled)
        from numba.core import config

        config.reload_config()


def _prune(base: Path, keep: Path, now: float | None = None) -> None:
    """Remove the cache folders of other sources beyond the newest KEEP that have been idle
    for IDLE_S (the newest file in a folder tells its last use)."""
    now = time.time() if now is None else now
    used = {p: _last_use(p) for p in base.iterdir() if p.is_dir() and p != keep}
    others = sorted(used, key=used.__getitem__, reverse=True)
    for old in others[KEEP:]:
        if now - used[old] > IDLE_S:
            shutil.rmtree(old, ignore_errors=True)


def _last_use(folder: Path) -> float:
    """The newest modification time in a folder, itself and its files (0 if it vanished)."""
    try:
        return max([folder.stat().st_mtime, *(p.stat().st_mtime for p in folder.rglob("*"))])
    except OSError:
        return 0.0


def folder() -> Path:
    """This source's cache folder (numba's, unless the user chose another): also where
    results that only this source's inputs determine are kept."""
    use_source_keyed_cache()
    return (
        Path(os.environ["NUMBA_CACHE_DIR"])
        if "NUMBA_CACHE_DIR" in os.environ
        else (Path.home() / ".cache" / "drillsense" / "default")
    )
