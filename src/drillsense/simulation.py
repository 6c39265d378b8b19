"""Run a scenario: pack it for the kernel, advance in chunks, collect the result."""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed

import numpy as np

from . import detection, kernel, motor
from .drilling import feed
from .errors import SimulationError
from .layout import (
    S_E_COPPER,
    S_E_FRICTION,
    S_E_IN,
    S_E_LOAD,
    S_EVENTS,
    S_ROWS,
    S_T_FAIL,
    KernelInputs,
    pack,
    state_block,
)
from .metrics import compute_metrics
from .observers import estimates
from .result import SimulationResult
from .scenario import Scenario

ProgressFn = Callable[[float, float], None]
"""Called after each chunk with (simulated time so far, t_end) in s."""

CHUNK_STEPS = 200_000


def n_steps_of(sc: Scenario) -> int:
    return int(round(sc.sim.t_end / sc.sim.dt))


def _stored_energy(sc: Scenario, s: np.ndarray) -> tuple[float, float]:
    """Magnetic and kinetic energy held by the motor in state s (J)."""
    ms = state_block(s, "motor")
    i2 = ms[motor.S_I_A] ** 2 + ms[motor.S_I_B] ** 2 + ms[motor.S_I_C] ** 2
    return 0.5 * sc.motor.L * float(i2), 0.5 * sc.inertia * ms[motor.S_OMEGA] ** 2


def simulate(
    sc: Scenario, progress: ProgressFn | None = None, metrics: bool = True
) -> SimulationResult:
    """Simulate a scenario; returns the logged time series, events, energy and metrics."""
    ki = pack(sc)
    n_total = n_steps_of(sc)
    n_log = sc.log_steps
    log = np.full((n_total // n_log + 1, kernel.N_COLS), np.nan)
    ev = np.zeros((kernel.MAX_EVENTS, 3))
    run = state_block(ki.s, "run")
    kernel.log_row(ki.p, ki.s, 0, log)
    run[S_ROWS] = 1
    e_mag0, e_kin0 = _stored_energy(sc, ki.s)
    # chunks stay whole multiples of the log step so chunking never changes the result
    chunk = max(n_log, (CHUNK_STEPS // n_log) * n_log)
    done = 0
    while done < n_total:
        n = min(chunk, n_total - done)
        status = _advance(ki, n, log, ev)
        done += n
        if status == kernel.STATUS_NONFINITE:
            _raise_nonfinite(ki.s)
        if status == kernel.STATUS_FINISHED:  # the stop's run_after has passed
            break
        if progress is not None:
            progress(done * sc.sim.dt, sc.sim.t_end)
    rows = int(run[S_ROWS])
    data = {name: log[:rows, j].copy() for j, name in enumerate(kernel.COLUMNS)}
    events = detection.events_from_array(ev[: int(run[S_EVENTS])])
    e_mag1, e_kin1 = _stored_energy(sc, ki.s)
    energy = {
        "electrical_in_J": float(run[S_E_IN]),
        "copper_loss_J": float(run[S_E_COPPER]),
        "friction_loss_J": float(run[S_E_FRICTION]),
        "load_work_J": float(run[S_E_LOAD]),
        "magnetic_change_J": e_mag1 - e_mag0,
        "kinetic_change_J": float(e_kin1 - e_kin0),
    }
    fs = state_block(ki.s, "feed")
    final = {
        "z_max": float(fs[feed.S_Z_MAX]),
        "stop_t": float(fs[feed.S_STOP_AT]) if fs[feed.S_STOP_AT] < feed.NEVER else None,
    }
    res = SimulationResult(scenario=sc, data=data, events=events, energy=energy, final=final)
    if metrics:
        res.metrics = compute_metrics(res)
    return res


def _advance(ki: KernelInputs, n: int, log: np.ndarray, ev: np.ndarray) -> int:
    prof = ki.profiles
    return kernel.advance(ki.p, ki.s, prof[0], prof[1], prof[2], ki.segments, ki.layers,
                          ki.field, n, log, ev)  # fmt: skip


def _raise_nonfinite(s: np.ndarray) -> None:
    t = state_block(s, "run")[S_T_FAIL]
    ms = state_block(s, "motor")
    names = {
        "omega": ms[motor.S_OMEGA],
        "i_a": ms[motor.S_I_A],
        "i_b": ms[motor.S_I_B],
        "theta_m": ms[motor.S_THETA_M],
        "T_hat": state_block(s, "observer")[estimates.S_T_HAT],
    }
    bad = [k for k, v in names.items() if not math.isfinite(v)]
    raise SimulationError(
        f"the simulation diverged at t = {t:.6g} s: non-finite {', '.join(bad) or 'state'} "
        "(try a smaller sim.dt or check the gains)"
    )


def simulate_many(
    scenarios: Sequence[Scenario],
    workers: int | None = None,
    metrics: bool = True,
    done: Callable[[int, int], None] | None = None,
) -> list[SimulationResult]:
    """Simulate many scenarios on all cores; the same results as one by one, bit for bit.

    The kernel releases the GIL (numba ``nogil``), so threads run kernels truly in parallel
    without copying scenarios into other processes. ``done(finished, total)`` is called as
    runs finish. Results come back in the order of ``scenarios``.
    """
    workers = workers or os.cpu_count() or 1
    total = len(scenarios)
    results: list[SimulationResult | None] = [None] * total
    with ThreadPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(simulate, sc, None, metrics): k for k, sc in enumerate(scenarios)}
        for n, fut in enumerate(as_completed(futures), start=1):
            results[futures[fut]] = fut.result()
            if done is not None:
                done(n, total)
    return results  # type: ignore[return-value]
