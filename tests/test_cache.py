"""The numba cache's folders: one per source, the old ones pruned, never one in use."""

import os

from drillsense import _cache


def _folder(base, name: str, when: float, file_when: float | None = None):
    d = base / name
    d.mkdir()
    if file_when is not None:
        f = d / "kernel.nbi"
        f.write_text("x")
        os.utime(f, (file_when, file_when))
    os.utime(d, (when, when))
    return d


def test_old_cache_folders_are_pruned_but_not_one_in_use(tmp_path):
    now = 1e9
    day = _cache.IDLE_S
    keep = _folder(tmp_path, "current", now)
    # the newest KEEP others (by their newest file) stay; beyond them, only the idle go
    recent = [_folder(tmp_path, f"recent{k}", now - 60 + k) for k in range(_cache.KEEP)]
    idle = _folder(tmp_path, "idle", now - 20 * day)
    # beyond the newest KEEP, a folder made long ago whose files another process wrote an
    # hour ago: in use, kept
    busy = _folder(tmp_path, "busy", now - 30 * day, file_when=now - 3600)
    _cache._prune(tmp_path, keep, now)
    assert keep.exists() and all(d.exists() for d in recent)
    assert busy.exists(), "a folder written an hour ago was removed"
    assert not idle.exists()
    # must differ: the same folder idle for longer than IDLE_S is removed
    os.utime(busy / "kernel.nbi", (now - 2 * day, now - 2 * day))
    _cache._prune(tmp_path, keep, now)
    assert not busy.exists()
