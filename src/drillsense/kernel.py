"""The compiled fixed-step simulation kernel: motor, inverter, speed loop, observer, detector.

No Python runs per step. :func:`advance` integrates ``n_steps`` steps of the whole drill from
the state vector ``s`` (which it updates in place, so a run can be split into chunks with
bit-identical results) and writes decimated log rows and detection events. Each subsystem's
part of a step is an inlined helper in its own module; ``layout.py`` places their slots.

Integration scheme, per step of length h:

* Electrical part (:mod:`.inverter`): between edges, with the back-EMF held, every phase
  current obeys a linear ODE with the time constant L/R and is advanced exactly (exponential
  update). The step is split at hall edges, diode turn-offs and PWM carrier edges.
* Mechanical part (eq 15b, :func:`.motor.mechanical_step`): trapezoidal, implicit in the
  viscous term, with T_e averaged over the step and T_L, B taken at mid-step.
* Control, observer and detector run in discrete time every ``n_control`` steps.

Energy terms (input, copper, friction, load) are accumulated by the trapezoidal rule from the
step's end points, independently of the update formulas, so the energy balance is a check.
"""

from __future__ import annotations

import math

from numba import njit

from . import detection, drive, inverter, motor, sensors, tissue
from . import layout as L
from .drilling import feed
from .motor import electrical_torque, emf_shapes
from .observers import dispatch, estimates, statespace
from .observers.dispatch import observe
from .observers.estimates import friction_step

COLUMNS = (
    "t", "omega", "theta_m", "i_a", "i_b", "i_c", "v_a", "v_b", "v_c", "T_e", "T_L", "B",
    "T_hat", "B_hat", "omega_ref", "u", "sector", "e_a", "e_b", "e_c", "u_applied",
    "depth", "feed_rate", "thrust", "T_bit", "thrust_sensor", "depth_gauge",
)  # fmt: skip
N_COLS = len(COLUMNS)
(C_T, C_OMEGA, C_THETA_M, C_I_A, C_I_B, C_I_C, C_V_A, C_V_B, C_V_C, C_T_E, C_T_L, C_B, C_T_HAT,
 C_B_HAT, C_OMEGA_REF, C_U, C_SECTOR, C_E_A, C_E_B, C_E_C, C_U_APPLIED, C_DEPTH, C_FEED_RATE,
 C_THRUST, C_T_BIT, C_THRUST_SENSOR, C_DEPTH_GAUGE) = range(N_COLS)  # fmt: skip
SENSOR_COLUMNS = {"thrust_sensor": "thrust_hz", "depth_gauge": "depth_hz"}
"""The logged readings of the sensors beside the motor, and the ``sensors`` key that fits
each: the last reading the detector took (held between the sensor's samples; a row at a
control sample holds the previous sample's reading, as the row is written before it). A run
without the sensor has no such column."""
MAX_EVENTS = 256

STATUS_OK, STATUS_NONFINITE, STATUS_FINISHED, STATUS_UNRESOLVED = 0, 1, 2, 3
"""finished: the stop's run_after passed; unresolved: the rotor turned more than
:data:`MAX_SECTOR_PER_STEP` in one step (the step is no longer valid)."""
MAX_SECTOR_PER_STEP = math.pi / 6  # electrical rad, half a sector: the split finds one edge


@njit(cache=True, inline="always")
def _block(v, at: int, size: int):
    """The view of one block of a kernel vector, sized so that a slot past it fails numba's
    bounds checks where they are on (NUMBA_BOUNDSCHECK=1: tests/test_architecture.py)."""
    return v[at : at + size]


@njit(cache=True)
def log_row(p, s, row, log):
    """Write the state at the current instant into log[row] (the state must be stored)."""
    ms = _block(s, L.S_MOTOR, motor.S_SIZE)
    vs = _block(s, L.S_INVERTER, inverter.S_SIZE)
    ts = _block(s, L.S_TISSUE, tissue.S_SIZE)
    os_head = _block(s, L.S_OBSERVER, estimates.S_HEAD)
    ke = p[L.P_MOTOR + motor.P_KE]
    dt = p[L.P_RUN + L.P_DT]
    theta_e, w = ms[motor.S_THETA_E], ms[motor.S_OMEGA]
    fa, fb, fc = emf_shapes(theta_e)
    ia, ib, ic = ms[motor.S_I_A], ms[motor.S_I_B], ms[motor.S_I_C]
    vn = vs[inverter.S_V_N]
    u = s[L.S_DRIVE + drive.S_U]
    out = log[row]
    out[C_T] = s[L.S_RUN + L.S_STEP] * dt
    out[C_OMEGA] = w
    out[C_THETA_M] = ms[motor.S_THETA_M]
    out[C_I_A], out[C_I_B], out[C_I_C] = ia, ib, ic
    out[C_V_A] = vs[inverter.S_V_A] - vn
    out[C_V_B] = vs[inverter.S_V_B] - vn
    out[C_V_C] = vs[inverter.S_V_C] - vn
    out[C_T_E] = electrical_torque(ke, fa, fb, fc, ia, ib, ic)
    fp, fs = _block(p, L.P_FEED, feed.P_SIZE), _block(s, L.S_FEED, feed.S_SIZE)
    out[C_T_L] = ts[tissue.S_T_L] + fs[feed.S_T_MOTOR]  # the profile's, and the bit's at the motor
    out[C_B] = p[L.P_MOTOR + motor.P_B] + ts[tissue.S_B_BONE]
    out[C_T_HAT] = os_head[estimates.S_T_HAT]
    out[C_B_HAT] = os_head[estimates.S_B_HAT]
    out[C_OMEGA_REF] = p[L.P_DRIVE + drive.P_OMEGA_REF]
    out[C_U] = u
    out[C_SECTOR] = vs[inverter.S_SECTOR]
    out[C_E_A], out[C_E_B], out[C_E_C] = 0.5 * ke * w * fa, 0.5 * ke * w * fb, 0.5 * ke * w * fc
    # the mean line voltage applied since the previous row (the command itself at row 0)
    span = p[L.P_RUN + L.P_N_LOG] * dt
    out[C_U_APPLIED] = vs[inverter.S_VOLT_S] / span if row > 0 else u
    if fp[feed.P_MODE] == feed.MODE_NONE:  # the nominal path of sim.feed_mm_s
        out[C_DEPTH] = fs[feed.S_Z] + fp[feed.P_RATE] * out[C_T]
        out[C_FEED_RATE] = fp[feed.P_RATE]
    else:
        out[C_DEPTH], out[C_FEED_RATE] = fs[feed.S_Z], fs[feed.S_V]
    out[C_THRUST], out[C_T_BIT] = fs[feed.S_THRUST], fs[feed.S_T_BIT]
    out[C_THRUST_SENSOR], out[C_DEPTH_GAUGE] = fs[feed.S_THRUST_MEAS], fs[feed.S_DEPTH_MEAS]


@njit(cache=True, inline="always")
def _store(s, run, i, v, mech, ctrl, inv, load, energy):
    """Write the kernel's locals back into the state vector (tuples grouped by owner)."""
    k, rows, n_ev, status = run
    w, theta_m, theta_e, w_prev = mech
    u, integ = ctrl
    sector, vn, volt_s = inv
    T_L, b_bone, idx_load, idx_friction = load
    r, ms = _block(s, L.S_RUN, L.S_RUN_SIZE), _block(s, L.S_MOTOR, motor.S_SIZE)
    vs, ts = _block(s, L.S_INVERTER, inverter.S_SIZE), _block(s, L.S_TISSUE, tissue.S_SIZE)
    r[L.S_STEP], r[L.S_ROWS], r[L.S_EVENTS], r[L.S_STATUS] = k, rows, n_ev, status
    r[L.S_E_IN], r[L.S_E_COPPER], r[L.S_E_FRICTION], r[L.S_E_LOAD] = energy
    ms[motor.S_I_A], ms[motor.S_I_B], ms[motor.S_I_C] = i[0], i[1], i[2]
    ms[motor.S_OMEGA], ms[motor.S_THETA_M], ms[motor.S_THETA_E] = w, theta_m, theta_e
    ms[motor.S_OMEGA_PREV] = w_prev
    ds = _block(s, L.S_DRIVE, drive.S_SIZE)
    ds[drive.S_U], ds[drive.S_INTEGRAL] = u, integ
    vs[inverter.S_V_A], vs[inverter.S_V_B], vs[inverter.S_V_C] = v[0], v[1], v[2]
    vs[inverter.S_V_N], vs[inverter.S_SECTOR], vs[inverter.S_VOLT_S] = vn, sector, volt_s
    ts[tissue.S_T_L], ts[tissue.S_B_BONE] = T_L, b_bone
    ts[tissue.S_SEGMENT_LOAD], ts[tissue.S_SEGMENT_FRICTION] = idx_load, idx_friction


@njit(cache=True, inline="always")
def _load(s):
    """The kernel's locals from the state vector, grouped by owner as :func:`_store` takes."""
    r, ms = _block(s, L.S_RUN, L.S_RUN_SIZE), _block(s, L.S_MOTOR, motor.S_SIZE)
    vs, ts = _block(s, L.S_INVERTER, inverter.S_SIZE), _block(s, L.S_TISSUE, tissue.S_SIZE)
    run = (int(r[L.S_STEP]), int(r[L.S_ROWS]), int(r[L.S_EVENTS]), STATUS_OK)
    # views into the state, not copies: the kernel compiles without NRT (no allocation, no
    # reference counting per step), and the store below is then a no-op for them
    i = ms[motor.S_CURRENTS]
    v = vs[inverter.S_VOLTAGES]
    mech = (ms[motor.S_OMEGA], ms[motor.S_THETA_M], ms[motor.S_THETA_E], ms[motor.S_OMEGA_PREV])
    ds = _block(s, L.S_DRIVE, drive.S_SIZE)
    ctrl = (ds[drive.S_U], ds[drive.S_INTEGRAL])
    inv = (int(vs[inverter.S_SECTOR]), vs[inverter.S_V_N], vs[inverter.S_VOLT_S])
    load = (ts[tissue.S_T_L], ts[tissue.S_B_BONE], int(ts[tissue.S_SEGMENT_LOAD]),
            int(ts[tissue.S_SEGMENT_FRICTION]))  # fmt: skip
    energy = (r[L.S_E_IN], r[L.S_E_COPPER], r[L.S_E_FRICTION], r[L.S_E_LOAD])
    return run, i, v, mech, ctrl, inv, load, energy


@njit(cache=True, inline="always")
def _drill(fp, fs, sp, layers, field, t, w, theta_m, inv_ratio, h, sample) -> float:
    """The feed over a control period and the bit's load; the force sensor's and the depth
    gauge's readings. Returns the load at the motor, held until the next sample."""
    feed.step(fp, fs, layers, field, t, w * inv_ratio, theta_m * inv_ratio, h)
    fs[feed.S_THRUST_MEAS] = sensors.measure_thrust(sp, fs[feed.S_THRUST], fs[feed.S_THRUST_MEAS],
                                                    sample)  # fmt: skip
    fs[feed.S_DEPTH_MEAS] = sensors.measure_depth(sp, fs[feed.S_Z], fs[feed.S_DEPTH_MEAS], sample)
    return fs[feed.S_T_MOTOR]


@njit(cache=True, inline="always")
def _motor_constants(mp, h):
    """R, k_e, B, the pole pairs, tau = L/R, exp(-h/tau) and the reciprocals of R, h and J
    (a multiplication on the per-step chain is faster than a division)."""
    R = mp[motor.P_R]
    tau = mp[motor.P_L] / R
    return (R, mp[motor.P_KE], mp[motor.P_B], mp[motor.P_POLE_PAIRS], tau, math.exp(-h / tau),
            1.0 / R, 1.0 / h, 1.0 / mp[motor.P_J])  # fmt: skip


@njit(cache=True, inline="always")
def _param_blocks(p):
    """The parameter blocks the loop reads: motor, drive, inverter, sensors, observer,
    detector, feed."""
    return (_block(p, L.P_MOTOR, motor.P_SIZE), _block(p, L.P_DRIVE, drive.P_SIZE),
            _block(p, L.P_INVERTER, inverter.P_SIZE), _block(p, L.P_SENSORS, sensors.P_SIZE),
            _block(p, L.P_OBSERVER, dispatch.P_SIZE), _block(p, L.P_DETECTOR, detection.P_SIZE),
            _block(p, L.P_FEED, feed.P_SIZE))  # fmt: skip


@njit(cache=True, inline="always")
def _state_blocks(s):
    """The state blocks the loop updates in place: observer, detector, feed."""
    return (_block(s, L.S_OBSERVER, dispatch.S_SIZE), _block(s, L.S_DETECTOR, detection.S_SIZE),
            _block(s, L.S_FEED, feed.S_SIZE))  # fmt: skip


@njit(cache=True, inline="always")
def _command(dp, fp, fs, drilling, integ, w, hc, t):
    """The speed loop's command, or none while the stop brakes the motor (the windings
    shorted: the motor brakes on its own EMF)."""
    if drilling and feed.braking(fp, fs, t):
        return integ, 0.0
    return drive.command(dp, integ, w, hc)


@njit(cache=True, inline="always")
def _watch(detp, det_state, fp, fs, t, t_hat, b_hat, ev, n_ev) -> int:
    """The detector's sample; its breakthrough event schedules the drill's stop."""
    n_ev, code = detection.watch(detp, det_state, t, t_hat, b_hat, fs[feed.S_THRUST_MEAS],
                                 fs[feed.S_DEPTH_MEAS], ev, n_ev)  # fmt: skip
    if code != 0:
        feed.on_event(fp, fs, t, code)
    return n_ev


@njit(cache=True, inline="always")
def _failed(s, status: int, t: float) -> int:
    """The failure's status, its time kept for the message (see simulation.py)."""
    s[L.S_RUN + L.S_T_FAIL] = t
    return status


@njit(cache=True, inline="always")
def _finite(i, w, theta_m, t_hat) -> bool:
    currents = math.isfinite(i[0]) and math.isfinite(i[1]) and math.isfinite(i[2])
    return currents and math.isfinite(w) and math.isfinite(t_hat) and math.isfinite(theta_m)


def advance(p, s, prof_t, prof_v, prof_s, prof_n, layers, field, n_steps, log, ev) -> int:
    """Integrate n_steps steps from state s (updated in place); returns the status code."""
    switching = inverter.switches(L.param_block(p, "inverter"))
    continuous = bool(p[L.P_RUN + L.P_CONTINUOUS])
    run = KERNELS[switching, continuous]
    return run(p, s, prof_t, prof_v, prof_s, prof_n, layers, field, n_steps, log, ev)


# a kernel for each PWM kind and each kind of control, both constants of the compiled code:
# switching code in the averaged kernel, even on a branch never taken, made its step 27 %
# slower (numba 0.68). Each is compiled when first used, without numba's reference counting
# (_nrt=False): the arrays handed to the inlined helpers were counted in and out at every
# step (50 -> 34 ns a step on femur-human-robot, measured in interleaved runs).
@njit(cache=True, nogil=True, fastmath={"contract"}, _nrt=False)
def _averaged_discrete(p, s, prof_t, prof_v, prof_s, prof_n, layers, field, n_steps, log, ev):
    return _advance(
        p, s, prof_t, prof_v, prof_s, prof_n, layers, field, n_steps, log, ev, False, False
    )


@njit(cache=True, nogil=True, fastmath={"contract"}, _nrt=False)
def _switching_discrete(p, s, prof_t, prof_v, prof_s, prof_n, layers, field, n_steps, log, ev):
    return _advance(
        p, s, prof_t, prof_v, prof_s, prof_n, layers, field, n_steps, log, ev, True, False
    )


@njit(cache=True, nogil=True, fastmath={"contract"}, _nrt=False)
def _averaged_continuous(p, s, prof_t, prof_v, prof_s, prof_n, layers, field, n_steps, log, ev):
    return _advance(
        p, s, prof_t, prof_v, prof_s, prof_n, layers, field, n_steps, log, ev, False, True
    )


@njit(cache=True, nogil=True, fastmath={"contract"}, _nrt=False)
def _switching_continuous(p, s, prof_t, prof_v, prof_s, prof_n, layers, field, n_steps, log, ev):
    return _advance(
        p, s, prof_t, prof_v, prof_s, prof_n, layers, field, n_steps, log, ev, True, True
    )


KERNELS = {
    (False, False): _averaged_discrete,
    (True, False): _switching_discrete,
    (False, True): _averaged_continuous,
    (True, True): _switching_continuous,
}


@njit(cache=True, inline="always")
def _advance(p, s, prof_t, prof_v, prof_s, prof_n, layers, field, n_steps, log, ev, switching,
             continuous):  # fmt: skip
    """The kernel's loop (see :func:`advance`)."""
    h, n_ctrl, n_log = p[L.P_RUN + L.P_DT], int(p[L.P_RUN + L.P_N_CONTROL]), int(
        p[L.P_RUN + L.P_N_LOG])  # fmt: skip
    hc = h * n_ctrl
    mp, dp, ip, sp, obs_params, detp, fp = _param_blocks(p)
    obs_state, det_state, fs = _state_blocks(s)
    drilling, inv_ratio = fp[feed.P_MODE] != feed.MODE_NONE, 1.0 / fp[feed.P_RATIO]
    T_cut = fs[feed.S_T_MOTOR]  # the bit's load at the motor, held between control samples
    R, ke, Bm, pole_pairs, tau, alpha, inv_R, inv_h, inv_j = _motor_constants(mp, h)
    bus = inverter.constants(ip)
    n_load, n_friction = int(prof_n[0]), int(prof_n[1])
    run, i, v, mech, ctrl, inv, load, energy = _load(s)
    mats = statespace.matrices(obs_params[dispatch.P_KIND :])
    x_obs = statespace.load_local(dispatch.kind_state(obs_state))
    k, row, n_ev, status = run
    w, theta_m, theta_e, w_prev = mech
    u, integ = ctrl
    sec, vn, volt_s = inv
    TL, bb, idx_l, idx_f = load
    e_in, e_cu, e_fr, e_ld = energy
    # steps until the next control sample and the next log row
    to_ctrl, to_log = (n_ctrl - k % n_ctrl) % n_ctrl, n_log - k % n_log
    w_resolved = MAX_SECTOR_PER_STEP / (pole_pairs * h)  # every step, not on logged rows

    for _ in range(n_steps):
        t = k * h
        w_mid = motor.mid_speed(w, w_prev)
        if continuous:
            u = 0.0 if drilling and feed.braking(fp, fs, t) else drive.command_mid(
                dp, integ, w, w_mid, h)  # fmt: skip
        else:
            if to_ctrl == 0:
                # a control sample: the bit's load, what the drive and the observer measure
                to_ctrl = n_ctrl
                sample = k // n_ctrl
                if drilling:
                    T_cut = _drill(fp, fs, sp, layers, field, t, w, theta_m, inv_ratio, hc,
                                   sample)  # fmt: skip
                    if feed.finished(fp, fs, t):
                        status = STATUS_FINISHED
                        break
                te_meas, th_m = sensors.measure(sp, i, theta_m, theta_e, sec, ke, pole_pairs,
                                                sample)  # fmt: skip
                integ, u = _command(dp, fp, fs, drilling, integ, w, hc, t)
                t_hat, b_hat = observe(obs_params, obs_state, te_meas, th_m, hc)
                n_ev = _watch(detp, det_state, fp, fs, t, t_hat, b_hat, ev, n_ev)
            to_ctrl -= 1
        # the EMF and the angle the step turns, at the mid-step speed (a second-order step)
        sec, vn, de_in, de_cu, q, dvs = inverter.step(
            bus, switching, i, v, sec, theta_e, u, t, h, motor.mid_emf(ke, w, w_prev),
            pole_pairs * w_mid * h, R, inv_R, tau, alpha,
        )  # fmt: skip
        TL, bb, idx_l, idx_f = tissue.load_at(
            prof_t, prof_v, prof_s, n_load, n_friction, idx_l, idx_f, t + 0.5 * h
        )
        Btot = Bm + bb
        T_e = motor.mean_torque(ke, q, inv_h)
        w_new, T_load = motor.resisted_step(w, T_e, TL, T_cut, Btot, inv_j, h)
        w_avg = 0.5 * (w + w_new)
        theta_m += h * w_avg
        theta_e = inverter.keep_in_sector(sec, theta_e + pole_pairs * h * w_avg)
        if continuous:
            # the speed loop's integral, the bit and the observer over the step just taken
            integ = drive.integrate_mid(dp, integ, w, w_avg, h)
            if drilling:
                T_cut = _drill(fp, fs, sp, layers, field, t + h, w_new, theta_m, inv_ratio, h, k)
            x_obs, t_hat = statespace.advance_local(mats, x_obs, T_e, theta_m - h * w_avg, theta_m)
            b_hat = friction_step(obs_params, obs_state, t_hat, theta_m, h)
            n_ev = _watch(detp, det_state, fp, fs, t + h, t_hat, b_hat, ev, n_ev)
            if drilling and feed.finished(fp, fs, t + h):
                status = STATUS_FINISHED
        e_in, e_cu = e_in + de_in, e_cu + de_cu
        e_fr += 0.5 * h * Btot * (w * w + w_new * w_new)
        e_ld += h * T_load * w_avg
        volt_s += dvs
        w_prev, w = w, w_new
        k, to_log = k + 1, to_log - 1
        if status == STATUS_FINISHED:
            break
        if abs(w) > w_resolved:
            status = _failed(s, STATUS_UNRESOLVED, k * h)
            break
        if to_log == 0:
            to_log = n_log
            _store(s, (k, row, n_ev, status), i, v, (w, theta_m, theta_e, w_prev), (u, integ),
                   (sec, vn, volt_s), (TL, bb, idx_l, idx_f), (e_in, e_cu, e_fr, e_ld))  # fmt: skip
            if row < log.shape[0]:
                log_row(p, s, row, log)
                row += 1
            volt_s = 0.0
            if not _finite(i, w, theta_m, obs_state[estimates.S_T_HAT]):
                status = _failed(s, STATUS_NONFINITE, k * h)
                break
    _store(s, (k, row, n_ev, status), i, v, (w, theta_m, theta_e, w_prev), (u, integ),
           (sec, vn, volt_s), (TL, bb, idx_l, idx_f), (e_in, e_cu, e_fr, e_ld))  # fmt: skip
    if continuous:
        statespace.store_local(dispatch.kind_state(obs_state), x_obs)
    return status
