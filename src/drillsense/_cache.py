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
from pathlib import Path

KEEP = 4  # cache folders of other source versions kept (the newest), for switching branches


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


def _prune(base: Path, keep: Path) -> None:
    others = sorted((p for p in base.iterdir() if p.is_dir() and p != keep),
                    key=lambda p: p.stat().st_mtime, reverse=True)  # fmt: skip
    for old in others[KEEP:]:
        shutil.rmtree(old, ignore_errors=True)


def folder() -> Path:
    """This source's cache folder (numba's, unless the user chose another): also where
    results that only this source's inputs determine are kept."""
    use_source_keyed_cache()
    return (
        Path(os.environ["NUMBA_CACHE_DIR"])
        if "NUMBA_CACHE_DIR" in os.environ
        else (Path.home() / ".cache" / "drillsense" / "default")
    )
