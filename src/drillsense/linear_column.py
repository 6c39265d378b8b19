"""The linear-loop column of ``drillsense reproduce``: python-control's figures of the
observer's closed loop, the independent oracle beside the simulation.

They depend only on each loop's parameters and, for the friction lag, on the run's own signals,
so they are kept in the cache folder, keyed by those inputs, python-control's version and this
package's source: a changed input or code is computed again. Computing them means importing
python-control, which takes about a second (it loads scipy.signal, scipy.stats and matplotlib).
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
from importlib.metadata import version
from pathlib import Path
from typing import Any

from . import _cache

Jobs = dict[str, dict[str, Any]]
"""By case: {"scenario": sc} for a loop's step figures, with "t", "omega", "B" (the run's
log) for the friction lag the loop alone gives on that run's disturbance."""


def figures(jobs: Jobs) -> dict[str, Any]:
    """Each case's linear-loop figures, computed by python-control."""
    import control  # here: only a computation that misses the cache needs it
    import numpy as np

    from .metrics import LAG_MAX_S, best_lag
    from .observers import loop_tf
    from .observers.loop_figures import step_figures

    out: dict[str, Any] = {}
    for key, job in jobs.items():
        sc = job["scenario"]
        tf = loop_tf(sc)
        if "omega" not in job:
            out[key] = step_figures(tf)
            continue
        # the lag on the run's own disturbance T_d = (B - B_n) omega; an exactly uniform grid
        # keeps python-control on its fast (single expm) path
        t, w, b = job["t"], job["omega"], job["B"]
        grid = np.arange(len(t)) * sc.sim.log_dt
        t_hat = control.forced_response(tf, grid, (b - sc.motor.B) * w).outputs
        lag = best_lag(t, sc.motor.B + t_hat / w, b, LAG_MAX_S)
        out[key] = None if lag is None else 1e3 * lag
    return out


def key_of(jobs: Jobs) -> str:
    """A hash of everything the figures depend on: scenarios, signals, python-control and
    this package's source (the cache folder is keyed by it only when drillsense chose it: a
    user's NUMBA_CACHE_DIR outlives an edit to the code that computes the figures)."""
    from .scenario import to_dict

    digest = hashlib.sha1(version("control").encode())
    digest.update(_cache.source_key(Path(__file__).parent).encode())
    for key in sorted(jobs):
        job = jobs[key]
        digest.update(key.encode())
        digest.update(json.dumps(to_dict(job["scenario"]), sort_keys=True).encode())
        for name in ("t", "omega", "B"):
            if name in job:
                digest.update(pickle.dumps(job[name]))
    return digest.hexdigest()


def cached_figures(jobs: Jobs) -> dict[str, Any]:
    """:func:`figures`, from the cache where these very inputs were computed before."""
    path = _cache.folder() / "linear-column" / f"{key_of(jobs)}.json"
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        pass
    out = figures(jobs)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps(out))
        tmp.replace(path)
    except OSError:
        pass  # an unwritable cache only costs the next run the computation
    return out
