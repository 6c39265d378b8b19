"""Run a scenario: pack it for the kernel, advance in chunks, collect the result."""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed
from typing import Any

import numpy as np

from . import detection, kernel, motor
from ._blas import one_blas_thread
from .drilling import feed
from .errors import ScenarioError, SimulationError
from .layout import (
    S_E_COPPER,
    S_E_FRICTION,
    S_E_IN,
    S_E_LOAD,
    S_EVENTS,
    S_ROWS,
    S_STEP,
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


def _stored(s: np.ndarray) -> tuple[np.ndarray, float]:
    """The phase currents and the speed of state s: what the motor's stored energy is of."""
    ms = state_block(s, "motor")
    return np.array([ms[motor.S_I_A], ms[motor.S_I_B], ms[motor.S_I_C]]), float(ms[motor.S_OMEGA])


def _stored_change(sc: Scenario, before, after) -> tuple[float, float]:
    """Magnetic and kinetic energy gained from state ``before`` to ``after`` (J), as
    (x1 - x0)(x1 + x0)/2: the difference of two large energies would lose the small change
    to rounding (a heavy rotor holds 1e9 J and changes by microjoules)."""
    (i0, w0), (i1, w1) = before, after
    magnetic = 0.5 * sc.motor.L * float(np.sum((i1 - i0) * (i1 + i0)))
    return magnetic, 0.5 * sc.inertia * (w1 - w0) * (w1 + w0)


def at_their_samples(sc: Scenario, name: str, x: np.ndarray) -> np.ndarray:
    """A logged sensor reading (``thrust_sensor``, ``depth_gauge``) moved onto the row of the
    control sample that took it, as a drive logs it, where that is exact; else as logged.

    A row is written just before the control sample at its instant, so it holds the reading
    the sample before took. Where the rows fall on control samples and every sensor sample
    falls on a row (the sensor's period a whole number of log steps: a 1 kHz sensor in the
    1 ms log, any sensor in a log at the control rate), the next row holds the reading of the
    row's own sample, and row k takes row k + 1's (the last keeps its own). Otherwise the
    reading is left as logged, late by a control sample at most and never early. Under
    continuous control a row is written after its step's detector sample: as logged."""
    if sc.continuous or len(x) < 2:
        return x
    n_ctrl, n_log = sc.control_steps, sc.log_steps
    every = max(1, round(sc.drive.control_hz / getattr(sc.sensors, kernel.SENSOR_COLUMNS[name])))
    if n_log % n_ctrl != 0 or (every * n_ctrl) % n_log != 0:
        return x
    return np.concatenate([x[1:], x[-1:]])


def simulate(
    sc: Scenario, progress: ProgressFn | None = None, metrics: bool = True
) -> SimulationResult:
    """Simulate a Scenario; returns the logged time series, events, energy and metrics
    (:func:`drillsense.simulate` takes a built-in's name or a TOML file's path too)."""
    sc = as_scenario(sc)
    check_size(sc)
    ki = pack(sc)
    n_total = n_steps_of(sc)
    n_log = sc.log_steps
    log = np.full((n_total // n_log + 1, kernel.N_COLS), np.nan)
    ev = np.zeros((kernel.MAX_EVENTS, 3))
    run = state_block(ki.s, "run")
    kernel.log_row(ki.p, ki.s, 0, log)
    run[S_ROWS] = 1
    stored0 = _stored(ki.s)
    # chunks stay whole multiples of the log step so chunking never changes the result
    chunk = max(n_log, (CHUNK_STEPS // n_log) * n_log)
    done = 0
    while done < n_total:
        n = min(chunk, n_total - done)
        status = _advance(ki, n, log, ev)
        done += n
        if status == kernel.STATUS_NONFINITE:
            _raise_nonfinite(ki.s)
        if status == kernel.STATUS_UNRESOLVED:
            _raise_unresolved(sc, ki.s)
        if status == kernel.STATUS_FINISHED:  # the stop's run_after has passed
            break
        if progress is not None:
            progress(done * sc.sim.dt, sc.sim.t_end)
    rows = int(run[S_ROWS])
    # a sensor the drill does not carry, or one with no feed to read, has no column
    absent = {name for name, key in kernel.SENSOR_COLUMNS.items()
              if getattr(sc.sensors, key) == 0 or sc.feed.mode == "none"}  # fmt: skip
    data = {name: log[:rows, j].copy() for j, name in enumerate(kernel.COLUMNS)
            if name not in absent}  # fmt: skip
    n_events = int(run[S_EVENTS])
    events = detection.events_from_array(ev[: min(n_events, kernel.MAX_EVENTS)])
    e_mag, e_kin = _stored_change(sc, stored0, _stored(ki.s))
    ms_end = state_block(ki.s, "motor")
    energy = {
        "electrical_in_J": float(run[S_E_IN]),
        "copper_loss_J": float(run[S_E_COPPER]),
        "friction_loss_J": float(run[S_E_FRICTION]),
        "load_work_J": float(run[S_E_LOAD]),
        "magnetic_change_J": e_mag,
        "kinetic_change_J": e_kin,
        "kinetic_stored_J": 0.5
        * sc.inertia
        * max(stored0[1] ** 2, float(ms_end[motor.S_OMEGA]) ** 2),
    }
    fs = state_block(ki.s, "feed")
    final = {
        "z_max": float(fs[feed.S_Z_MAX]),
        "stop_t": float(fs[feed.S_STOP_AT]) if fs[feed.S_STOP_AT] < feed.NEVER else None,
        # the run's last instant and the tip there, which a log coarser than the run misses
        "t": float(run[S_STEP]) * sc.sim.dt,
        "depth": float(fs[feed.S_Z]),
        "stop_depth": float(fs[feed.S_Z_STOP]) if fs[feed.S_Z_STOP] < feed.NEVER else None,
    }
    final["events_not_kept"] = max(0, n_events - kernel.MAX_EVENTS)
    res = SimulationResult(scenario=sc, data=data, events=events, energy=energy, final=final)
    if metrics:
        res.metrics = compute_metrics(res)
    return res


BLOWN_UP_RAD = 1e3  # electrical rad in one step: the check fires near pi/6 unless it jumps


def _raise_unresolved(sc: Scenario, s: np.ndarray) -> None:
    """Stop a run whose rotor turned too far in one step for the step to be valid (a load
    that drives the motor far beyond its speed), with the time, the speed and the remedy."""
    t = float(state_block(s, "run")[S_T_FAIL])
    w = abs(float(state_block(s, "motor")[motor.S_OMEGA]))
    rate = w * sc.motor.pole_pairs
    if not rate * sc.sim.dt < BLOWN_UP_RAD:  # not a speed too high for the step: a blow-up
        raise SimulationError(
            f"the simulation diverged at t = {t:.6g} s: omega = {w:.4g} rad/s in one step "
            "(a load or a setting out of any drive's scale; try a smaller sim.dt or check the "
            "load and the gains)"
        )
    emf, v_dc = sc.motor.k_e * w, sc.drive.v_dc
    if emf > v_dc:  # a review: halving the step only moved the failure to twice the speed
        raise SimulationError(
            f"the run left the step's range at t = {t:.4g} s: a load drives the motor to "
            f"{w * 30.0 / math.pi:.4g} rpm, where its EMF k_e omega = {emf:.4g} V is beyond the "
            f"bus's drive.v_dc = {v_dc:g} V (the drive cannot hold it, and a smaller sim.dt "
            "only moves the failure to a higher speed); allowed: a load the drive holds "
            "(load.value, the bone's), a stronger drive, or a shorter sim.t_end"
        )
    raise SimulationError(
        f"the run left the step's range at t = {t:.4g} s: at {w * 30.0 / math.pi:.4g} rpm and "
        f"{sc.motor.pole_pairs} pole pairs the rotor turns {rate * sc.sim.dt:.3g} "
        "electrical rad per step, more than pi/6 (a speed the step does not resolve: many "
        "poles, a high speed reference, or a load driving the motor); allowed: sim.dt < "
        "pi/6 / (pole pairs x the run's top speed in rad/s), e.g. "
        f"{sc.sim.dt / 2:.3g} s up to {w * 60.0 / math.pi:.4g} rpm (now {sc.sim.dt:g}), "
        "fewer poles, or a lower speed"
    )


def as_scenario(sc: Any) -> Scenario:
    """The Scenario itself; anything else is refused naming the argument (``drillsense.
    simulate``, the front door, also takes a built-in's name or a TOML path)."""
    if isinstance(sc, Scenario):
        return sc
    raise ScenarioError(
        f"simulate: scenario = {sc!r}; expected a Scenario (load_scenario(name) makes one; "
        "drillsense.simulate also takes a name or a path)"
    )


MEMORY_SHARE = 0.5  # of this machine's memory, for one run's log


def log_bytes(sc: Scenario) -> int:
    """The memory the run's log takes (float64, every column)."""
    return (n_steps_of(sc) // sc.log_steps + 1) * kernel.N_COLS * 8


def check_size(sc: Scenario) -> None:
    """Refuse, before allocating it, a log that would not fit in this machine's memory."""
    need = log_bytes(sc)
    try:
        have = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        have = 8 << 30
    if need > MEMORY_SHARE * have:
        rows = n_steps_of(sc) // sc.log_steps + 1
        raise ScenarioError(
            f"{sc.name}: the log would take {need / 2**30:.3g} GiB ({rows:.3g} rows of "
            f"sim.log_dt = {sc.sim.log_dt:g} s over sim.t_end = {sc.sim.t_end:g} s), more than "
            f"half this machine's {have / 2**30:.3g} GiB; allowed: a larger sim.log_dt or a "
            "shorter sim.t_end"
        )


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
    scenarios = [as_scenario(sc) for sc in scenarios]
    workers = workers or os.cpu_count() or 1
    total = len(scenarios)
    results: list[SimulationResult | None] = [None] * total
    with one_blas_thread(), ThreadPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(simulate, sc, None, metrics): k for k, sc in enumerate(scenarios)}
        for n, fut in enumerate(as_completed(futures), start=1):
            results[futures[fut]] = fut.result()
            if done is not None:
                done(n, total)
    return results  # type: ignore[return-value]
