"""Run a scenario: pack it for the kernel, advance in chunks, collect the result."""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed

import numpy as np

from . import detection, kernel, observers
from .drive import MODES, PWM_KINDS, sector_of
from .errors import SimulationError
from .io.scenario import Scenario
from .observers import KIND_CODE, P_BLOCK, S_BLOCK
from .result import SimulationResult

ProgressFn = Callable[[float, float], None]
"""Called after each chunk with (simulated time so far, t_end) in s."""

CHUNK_STEPS = 200_000


def pack(sc: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The scenario as kernel inputs: parameter vector, initial state, profile arrays."""
    m, d, o, s = sc.motor, sc.drive, sc.observer, sc.sim
    p = np.zeros(kernel.N_P)
    p[kernel.P_R], p[kernel.P_L], p[kernel.P_KE] = m.R, m.L, m.k_e
    p[kernel.P_J], p[kernel.P_B], p[kernel.P_PP] = m.J, m.B, m.pole_pairs
    p[kernel.P_VDC], p[kernel.P_MODE] = d.v_dc, MODES.index(d.mode)
    p[kernel.P_WREF], p[kernel.P_KP], p[kernel.P_KI] = d.speed_ref, d.kp, d.ki
    p[kernel.P_VOPEN], p[kernel.P_PWM], p[kernel.P_FPWM] = (
        d.v_open,
        PWM_KINDS.index(d.pwm),
        d.pwm_hz,
    )
    p[kernel.P_DT] = s.dt
    p[kernel.P_NCTRL] = sc.control_steps
    p[kernel.P_NLOG] = max(1, round(s.log_dt / s.dt))
    p[kernel.P_OBS_KIND] = KIND_CODE[o.kind]
    p[kernel.P_DET_SIGNAL] = detection.SIGNALS.index(sc.detector.signal)
    hc = sc.control_dt
    counts = sc.sensors.counts(m.pole_pairs)
    p[kernel.P_INOISE] = sc.sensors.current_noise_std
    p[kernel.P_QSTEP] = 2.0 * math.pi / counts if counts else 0.0
    p[kernel.P_SEED] = s.seed
    p[kernel.P_BN] = observers.nominal(sc)[1]
    p[kernel.P_WMIN] = o.omega_min_rpm * math.pi / 30.0
    p[kernel.P_AW] = 1.0 - math.exp(-2.0 * math.pi * sc.sensors.speed_filter_hz * hc)
    detection.pack(p[kernel.P_DET : kernel.P_DET + 8], sc.detector, hc)

    segs = [sc.load.segments(), sc.friction.segments()]
    n = max(len(g[0]) for g in segs)
    prof = np.zeros((3, 2, n))  # breakpoints, values, slopes of load and friction
    prof_n = np.zeros(2, dtype=np.int64)
    for row, g in enumerate(segs):
        for j in range(3):
            prof[j, row, : len(g[0])] = g[j]
        prof_n[row] = len(g[0])

    st = np.zeros(kernel.N_S)
    if s.start == "steady":
        w0 = d.speed_ref if d.mode == "speed" else d.v_open / m.k_e
    else:
        w0 = 0.0
    st[kernel.S_W] = w0
    st[kernel.S_WF] = w0
    st[kernel.S_SECT] = sector_of(0.0)
    # the PI integrator starts at the no-load line voltage, so a steady start is steady
    st[kernel.S_PI] = m.k_e * w0 if d.mode == "speed" else 0.0
    st[kernel.S_U] = st[kernel.S_PI]
    st[kernel.S_TL] = float(sc.load(0.0))
    st[kernel.S_B] = m.B + float(sc.friction(0.0))
    observers.pack(
        sc,
        p[kernel.P_OBS : kernel.P_OBS + P_BLOCK],
        st[kernel.S_OBS : kernel.S_OBS + S_BLOCK],
        hc,
        w0,
    )
    return p, st, prof, prof_n


def n_steps_of(sc: Scenario) -> int:
    return int(round(sc.sim.t_end / sc.sim.dt))


def simulate(
    sc: Scenario, progress: ProgressFn | None = None, metrics: bool = True
) -> SimulationResult:
    """Simulate a scenario; returns the logged time series, events, energy and metrics."""
    p, st, prof, prof_n = pack(sc)
    n_total = n_steps_of(sc)
    n_log = int(p[kernel.P_NLOG])
    log = np.full((n_total // n_log + 1, kernel.N_COLS), np.nan)
    ev = np.zeros((kernel.MAX_EVENTS, 3))
    kernel.log_row(p, st, 0, log)
    st[kernel.S_NLOG] = 1
    e_mag0 = 0.5 * sc.motor.L * float(np.sum(st[kernel.S_IA : kernel.S_IC + 1] ** 2))
    e_kin0 = 0.5 * sc.motor.J * st[kernel.S_W] ** 2
    # chunks stay whole multiples of the log step so chunking never changes the result
    chunk = max(n_log, (CHUNK_STEPS // n_log) * n_log)
    done = 0
    while done < n_total:
        n = min(chunk, n_total - done)
        status = kernel.advance(p, st, prof[0], prof[1], prof[2], prof_n, n, log, ev)
        done += n
        if status != kernel.STATUS_OK:
            _raise_nonfinite(st, log)
        if progress is not None:
            progress(done * sc.sim.dt, sc.sim.t_end)
    rows = int(st[kernel.S_NLOG])
    data = {name: log[:rows, j].copy() for j, name in enumerate(kernel.COLUMNS)}
    events = detection.events_from_array(ev[: int(st[kernel.S_NEV])])
    e_mag1 = 0.5 * sc.motor.L * float(np.sum(st[kernel.S_IA : kernel.S_IC + 1] ** 2))
    e_kin1 = 0.5 * sc.motor.J * st[kernel.S_W] ** 2
    energy = {
        "electrical_in_J": float(st[kernel.S_EIN]),
        "copper_loss_J": float(st[kernel.S_ECU]),
        "friction_loss_J": float(st[kernel.S_EFR]),
        "load_work_J": float(st[kernel.S_ELD]),
        "magnetic_change_J": e_mag1 - e_mag0,
        "kinetic_change_J": float(e_kin1 - e_kin0),
    }
    res = SimulationResult(scenario=sc, data=data, events=events, energy=energy)
    if metrics:
        from .metrics import compute_metrics

        res.metrics = compute_metrics(res)
    return res


def _raise_nonfinite(st: np.ndarray, log: np.ndarray) -> None:
    t = st[kernel.S_TFAIL]
    names = {
        "omega": st[kernel.S_W],
        "i_a": st[kernel.S_IA],
        "i_b": st[kernel.S_IB],
        "theta_m": st[kernel.S_TH],
        "T_hat": st[kernel.S_OBS + observers.SLOT_T_HAT],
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
