"""The drill integrated by scipy's ``solve_ivp``: the reference a user would write today.

The same model as the kernel: the same plant equations (two or three phases conducting, the
open phase clamped by its diode until its current reaches zero), the same discrete speed
loop, observer and detector (the very compiled functions the kernel calls, at the control
rate). The continuous plant is integrated adaptively (RK45 by default) between events and
restarted at each of them, as motulator does: every control sample (the inverter voltage is
held between samples), every commutation (hall edge) and every diode turn-off. It is never
pinned to a step by ``max_step``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from .. import detection, drive
from ..drive import COMMUTATION, SECTOR_WIDTH, sector_of
from ..motor import SHIFT_B, SHIFT_C, TWO_PI, trapezoidal
from ..observers import dispatch, nominal
from ..observers.pid import error_gain
from ..observers.registry import pack as pack_observer
from ..scenario import Scenario

SIX_PI = 6.0 / math.pi
FIVE_PI_3 = 5.0 * math.pi / 3.0


def _trap(theta_e: float) -> float:
    """Eq 13 in plain Python (calling the compiled one from Python costs more)."""
    x = theta_e % TWO_PI
    if x < SHIFT_B:
        return 1.0
    if x < math.pi:
        return 1.0 - SIX_PI * (x - SHIFT_B)
    if x < FIVE_PI_3:
        return -1.0
    return -1.0 + SIX_PI * (x - FIVE_PI_3)


def _linear_at(prof, t_mid: float) -> tuple[float, float, float]:
    """The segment of a profile that holds t_mid: (t0, value at t0, slope), so that the
    right-hand side evaluates the profile exactly at any t inside it."""
    tt, vv, ss = prof.segments()
    k = int(np.searchsorted(tt, t_mid, side="right")) - 1
    return float(tt[k]), float(vv[k]), float(ss[k])


def _start(sc: Scenario) -> tuple[float, np.ndarray, np.ndarray]:
    """The initial speed and the drive's parameter and state blocks (the kernel's start)."""
    w0 = drive.initial_speed(sc.drive, sc.motor.k_e, sc.sim.start)
    dp, ds = np.zeros(drive.P_SIZE), np.zeros(drive.S_SIZE)
    drive.pack(dp, sc.drive)
    drive.init_state(ds, sc.drive, sc.motor.k_e, w0)
    return w0, dp, ds


def _phase_derivatives(z, u, hi, lo, fl, diode, rail, R, L, ke):
    """di/dt of the three phases and the EMF shapes, with two or three phases conducting.

    The driven phases sit at +-u/2; the open one, while its diode conducts, at ``rail``.
    """
    th = z[5]
    fa, fb, fc = _trap(th), _trap(th - SHIFT_B), _trap(th - SHIFT_C)
    E = 0.5 * ke * z[3]
    e = (E * fa, E * fb, E * fc)
    di = [0.0, 0.0, 0.0]
    if diode:
        v = [0.0, 0.0, 0.0]
        v[hi], v[lo], v[fl] = 0.5 * u, -0.5 * u, rail
        vn = (v[0] + v[1] + v[2] - e[0] - e[1] - e[2]) / 3.0
        for x in range(3):
            di[x] = (v[x] - vn - e[x] - R * z[x]) / L
    else:
        d = (u - (e[hi] - e[lo]) - 2.0 * R * z[hi]) / (2.0 * L)
        di[hi], di[lo] = d, -d
    return di, (fa, fb, fc)


def _events(lo_edge: float, fl: int, diode: bool) -> list:
    """Terminal events: the next hall edge up or down, and the open phase's diode turning off."""

    def edge_up(_t, z, e=lo_edge + SECTOR_WIDTH):
        return z[5] - e

    def edge_down(_t, z, e=lo_edge):
        return z[5] - e

    def diode_off(_t, z, fl=fl):
        return z[fl]

    edge_up.terminal, edge_up.direction = True, 1
    edge_down.terminal, edge_down.direction = True, -1
    diode_off.terminal, diode_off.direction = True, 0
    return [edge_up, edge_down] + ([diode_off] if diode else [])


def _after_event(sol, sector: int, lo_edge: float, y: np.ndarray, hi: int, lo: int, fl: int,
                 diode: bool) -> tuple[int, float]:  # fmt: skip
    """Commutate at a hall edge, or open the phase whose diode current reached zero."""
    if sol.status < 0:
        raise RuntimeError(sol.message)
    if sol.status == 1:
        if len(sol.t_events[0]):
            return (sector + 1) % 6, lo_edge + SECTOR_WIDTH
        if len(sol.t_events[1]):
            return (sector - 1) % 6, lo_edge - SECTOR_WIDTH
        if diode:
            y[fl] = 0.0
            y[hi] = 0.5 * (y[hi] - y[lo])
            y[lo] = -y[hi]
    return sector, lo_edge


def simulate_scipy(
    sc: Scenario, rtol: float, atol: float | None = None, method: str = "RK45"
) -> dict:
    """Integrate a scenario with solve_ivp; returns the logged signals by name.

    atol defaults to rtol times the signals' scales (1 A for currents, 1 rad/s, 1 rad).
    """
    m = sc.motor
    R, L, ke, J, Bm, pole_pairs = m.R, m.L, m.k_e, m.J, m.B, m.pole_pairs
    half = 0.5 * sc.drive.v_dc
    hc = sc.control_dt
    w0, drive_params, drive_state = _start(sc)
    integ, u = drive_state[drive.S_INTEGRAL], drive_state[drive.S_U]
    # the compiled observer and detector, as the kernel runs them
    obs_params, obs_state = np.zeros(dispatch.P_SIZE), np.zeros(dispatch.S_SIZE)
    pack_observer(sc, obs_params, obs_state, hc, w0)
    dp, ds = np.zeros(detection.P_SIZE), np.zeros(detection.S_SIZE)
    detection.pack(dp, sc.detector, hc)
    atol = rtol if atol is None else atol

    # plant state: i_a, i_b, i_c, omega, theta_m, theta_e (unwrapped)
    y = np.array([0.0, 0.0, 0.0, w0, 0.0, 0.0])
    t_hat = b_hat = 0.0
    n_samples = int(round(sc.sim.t_end / hc))
    log_every = max(1, round(sc.sim.log_dt / hc))
    rows = []
    events = []
    nfev = 0

    def log(t):
        th_e = y[5]
        fa, fb, fc = trapezoidal(th_e), trapezoidal(th_e - SHIFT_B), trapezoidal(th_e - SHIFT_C)
        te = 0.5 * ke * (fa * y[0] + fb * y[1] + fc * y[2])
        rows.append((t, y[3], y[4], y[0], y[1], y[2], te, t_hat, b_hat))

    sector = sector_of(y[5] % TWO_PI)
    # the unwrapped angle of the current sector's lower hall edge, advanced edge by edge so
    # that an event located a hair before the edge can never put it a turn off
    lo_edge = math.floor(y[5] / SECTOR_WIDTH) * SECTOR_WIDTH
    for n in range(n_samples):
        t0 = n * hc
        if n % log_every == 0:
            log(t0)
        hi, lo, fl = COMMUTATION[sector]
        fa, fb, fc = trapezoidal(y[5]), trapezoidal(y[5] - SHIFT_B), trapezoidal(y[5] - SHIFT_C)
        f = (fa, fb, fc)
        te_meas = 0.5 * ke * (f[0] * y[0] + f[1] * y[1] + f[2] * y[2])
        integ, u = drive.command(drive_params, integ, y[3], hc)
        t_hat, b_hat = dispatch.observe(obs_params, obs_state, te_meas, y[4], hc)
        x = t_hat if sc.detector.signal == "torque" else b_hat
        code = detection.step(dp, ds, t0, x)
        if code:
            events.append((t0, code))
        t, t1 = t0, t0 + hc
        while t < t1 - 1e-15:
            hi, lo, fl = (int(c) for c in COMMUTATION[sector])
            diode = y[fl] != 0.0
            rail = -half if y[fl] > 0 else half
            TL = float(sc.load(0.5 * (t + t1)))
            Bt = Bm + float(sc.friction(0.5 * (t + t1)))

            def rhs(_t, z, hi=hi, lo=lo, fl=fl, diode=diode, rail=rail, TL=TL, Bt=Bt, u=u):
                di, (fa, fb, fc) = _phase_derivatives(z, u, hi, lo, fl, diode, rail, R, L, ke)
                te = 0.5 * ke * (fa * z[0] + fb * z[1] + fc * z[2])
                return [di[0], di[1], di[2], (te - Bt * z[3] - TL) / J, z[3], pole_pairs * z[3]]

            evs = _events(lo_edge, fl, diode)
            sol = solve_ivp(rhs, (t, t1), y, method=method, rtol=rtol, atol=atol, events=evs)
            nfev += sol.nfev
            y = sol.y[:, -1].copy()
            t = float(sol.t[-1])
            sector, lo_edge = _after_event(sol, sector, lo_edge, y, hi, lo, fl, diode)
    log(n_samples * hc)
    a = np.array(rows)
    names = ("t", "omega", "theta_m", "i_a", "i_b", "i_c", "T_e", "T_hat", "B_hat")
    out = {name: a[:, j] for j, name in enumerate(names)}
    out["events"] = events
    out["nfev"] = nfev
    return out


def simulate_scipy_continuous(
    sc: Scenario, rtol: float, atol: float | None = None, method: str = "RK45"
) -> dict:
    """The drill with the speed loop and the observer in continuous time, by solve_ivp.

    The variant a scipy user would write to avoid restarting at every control sample: the PI
    integrator and the observer's states (nominal angle and speed, PID integral, derivative
    filter) are ODE states, so the integration restarts only at commutations and diode
    turn-offs. Its kernel counterpart is ``drive.control = "continuous"``. The detector runs
    on the logged estimate.
    """
    m, d, o = sc.motor, sc.drive, sc.observer
    R, L, ke, J, Bm, pole_pairs = m.R, m.L, m.k_e, m.J, m.B, m.pole_pairs
    vdc = d.v_dc
    half = 0.5 * vdc
    wref, kp, ki = d.speed_ref, d.kp, d.ki
    speed_mode, v_open = d.mode == "speed", min(max(d.v_open, -d.v_dc), d.v_dc)
    okp, oki, okd, on, og = o.kp, o.ki, o.kd, o.N, error_gain(sc)
    jn, bn = nominal(sc)
    wmin = o.omega_min_rpm * math.pi / 30.0
    atol = rtol if atol is None else atol
    w0, _, drive_state = _start(sc)
    # i_a, i_b, i_c, omega, theta_m, theta_e, PI integral, theta_n, omega_n, xi, xd
    y = np.array([0.0, 0.0, 0.0, w0, 0.0, 0.0, drive_state[drive.S_INTEGRAL], 0.0, w0, 0.0, 0.0])
    t_log = np.arange(0.0, sc.sim.t_end + 0.5 * sc.sim.log_dt, sc.sim.log_dt)
    logged = np.zeros((len(t_log), len(y)))
    nfev = 0
    sector = sector_of(y[5] % TWO_PI)
    lo_edge = math.floor(y[5] / SECTOR_WIDTH) * SECTOR_WIDTH
    breaks = np.unique(np.concatenate([sc.load.t, sc.friction.t, [0.0, sc.sim.t_end]]))
    breaks = breaks[(breaks >= 0.0) & (breaks <= sc.sim.t_end)]
    t = 0.0
    k_log = 0
    while t < sc.sim.t_end - 1e-12:
        hi, lo, fl = (int(c) for c in COMMUTATION[sector])
        diode = y[fl] != 0.0
        t1 = float(breaks[np.searchsorted(breaks, t, side="right")])
        tm = 0.5 * (t + t1)
        l0, lv, ls = _linear_at(sc.load, tm)  # the segments between breakpoints are linear
        f0, fv, fs = _linear_at(sc.friction, tm)
        # the conducting diode (and so the rail) is fixed for the segment; the segment ends
        # when its current reaches zero
        rail = -half if y[fl] > 0 else half

        def rhs(_t, z, hi=hi, lo=lo, fl=fl, diode=diode, rail=rail, load=(l0, lv, ls),
                friction=(f0, fv, fs)):  # fmt: skip
            TL = load[1] + load[2] * (_t - load[0])
            Bt = Bm + friction[1] + friction[2] * (_t - friction[0])
            err = wref - z[3]
            u = kp * err + z[6] if speed_mode else v_open
            d_int = ki * err if speed_mode else 0.0
            if u > vdc:
                u = vdc
                d_int = min(d_int, 0.0)
            elif u < -vdc:
                u = -vdc
                d_int = max(d_int, 0.0)
            di, (fa, fb, fc) = _phase_derivatives(z, u, hi, lo, fl, diode, rail, R, L, ke)
            te = 0.5 * ke * (fa * z[0] + fb * z[1] + fc * z[2])
            eo = og * (z[7] - z[4])
            t_hat = okp * eo + oki * z[9] + okd * on * (eo - z[10])
            return [
                di[0], di[1], di[2], (te - Bt * z[3] - TL) / J, z[3], pole_pairs * z[3], d_int,
                z[8], (te - bn * z[8] - t_hat) / jn, eo, on * (eo - z[10]),
            ]  # fmt: skip

        evs = _events(lo_edge, fl, diode)
        sel = (t_log >= t - 1e-12) & (t_log <= t1 + 1e-12)
        sol = solve_ivp(rhs, (t, t1), y, method=method, rtol=rtol, atol=atol, events=evs,
                        dense_output=True)  # fmt: skip
        nfev += sol.nfev
        t_new = float(sol.t[-1])
        idx = np.nonzero(sel & (t_log <= t_new + 1e-12))[0]
        idx = idx[idx >= k_log]
        if len(idx):
            logged[idx] = sol.sol(t_log[idx]).T
            k_log = int(idx[-1]) + 1
        y = sol.y[:, -1].copy()
        t = t_new
        sector, lo_edge = _after_event(sol, sector, lo_edge, y, hi, lo, fl, diode)
    z = logged
    eo = og * (z[:, 7] - z[:, 4])
    t_hat = okp * eo + oki * z[:, 9] + okd * on * (eo - z[:, 10])
    w = z[:, 3]
    b_hat = np.where(np.abs(w) >= wmin, bn + t_hat / np.where(w == 0, 1.0, w), 0.0)
    x = t_hat if sc.detector.signal == "torque" else b_hat
    events = detection.detect_offline(t_log, x, sc.detector)
    out = {"t": t_log, "omega": w, "theta_m": z[:, 4], "T_hat": t_hat, "B_hat": b_hat}
    out.update({"i_a": z[:, 0], "i_b": z[:, 1], "i_c": z[:, 2], "events": events, "nfev": nfev})
    return out
