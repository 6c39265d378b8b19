"""The compiled fixed-step simulation kernel: motor, inverter, speed loop, observer, detector.

No Python runs per step. :func:`advance` integrates ``n_steps`` steps of the whole drill from
the state vector ``s`` (which it updates in place, so a run can be split into chunks with
bit-identical results) and writes decimated log rows and detection events.

Integration scheme, per step of length h:

* Electrical part: between commutations, with the back-EMF frozen at mid-step, every phase
  current obeys L di/dt = v - v_n - e - R i, a linear ODE with the same time constant L/R in
  two- and three-phase conduction. It is advanced *exactly* (exponential update). When a
  freewheeling diode's current reaches zero inside the step, the step is split at that
  instant (found in closed form) and the rest is advanced with the phase open.
* Mechanical part (eq 15b): trapezoidal, implicit in the viscous term, with T_e averaged over
  the step and T_L, B taken at mid-step.
* Control, observer and detector run in discrete time every ``n_ctrl`` steps.

Energy terms (input, copper, friction, load) are accumulated by the trapezoidal rule from the
step's end points, independently of the update formulas, so the energy balance is a check.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import detection
from .drive import COMMUTATION, SECTOR_WIDTH, pi_speed_step
from .motor import TWO_PI, emf_shapes
from .observers import P_BLOCK, S_BLOCK, SLOT_B_HAT, SLOT_T_HAT, observer_step
from .sensors import normal, quantise
from .tissue import segment_value

INV_SECTOR = 1.0 / SECTOR_WIDTH
PI = math.pi

# --- parameter vector ---------------------------------------------------------------------
(
    P_R, P_L, P_KE, P_J, P_B, P_PP, P_VDC, P_MODE, P_WREF, P_KP, P_KI, P_VOPEN,
    P_PWM, P_FPWM, P_DT, P_NCTRL, P_NLOG, P_OBS_KIND, P_DET_SIGNAL, P_INOISE, P_QSTEP,
    P_SEED, P_BN, P_WMIN, P_AW,
) = range(25)  # fmt: skip
P_OBS = 25
P_DET = P_OBS + P_BLOCK
N_P = P_DET + 8

# --- state vector ---------------------------------------------------------------------------
(
    S_K, S_IA, S_IB, S_IC, S_W, S_TH, S_THE, S_U, S_PI, S_VA, S_VB, S_VC, S_VN,
    S_TL, S_B, S_EIN, S_ECU, S_EFR, S_ELD, S_IDXL, S_IDXF, S_NLOG, S_NEV, S_STATUS,
    S_TFAIL, S_SECT, S_WF, S_THPREV,
) = range(28)  # fmt: skip
S_OBS = 32
S_DET = S_OBS + S_BLOCK
N_S = S_DET + 8

# --- log columns ----------------------------------------------------------------------------
COLUMNS = (
    "t", "omega", "theta_m", "i_a", "i_b", "i_c", "v_a", "v_b", "v_c", "T_e", "T_L", "B",
    "T_hat", "B_hat", "omega_ref", "u", "sector", "e_a", "e_b", "e_c",
)  # fmt: skip
N_COLS = len(COLUMNS)
MAX_EVENTS = 256

STATUS_OK, STATUS_NONFINITE = 0, 1


@njit(cache=True)
def log_row(p, s, row, log):
    """Write the state at the current instant into log[row]."""
    ke = p[P_KE]
    the = s[S_THE]
    w = s[S_W]
    fa, fb, fc = emf_shapes(the)
    ia, ib, ic = s[S_IA], s[S_IB], s[S_IC]
    vn = s[S_VN]
    log[row, 0] = s[S_K] * p[P_DT]
    log[row, 1] = w
    log[row, 2] = s[S_TH]
    log[row, 3] = ia
    log[row, 4] = ib
    log[row, 5] = ic
    log[row, 6] = s[S_VA] - vn
    log[row, 7] = s[S_VB] - vn
    log[row, 8] = s[S_VC] - vn
    log[row, 9] = 0.5 * ke * (fa * ia + fb * ib + fc * ic)
    log[row, 10] = s[S_TL]
    log[row, 11] = s[S_B]
    log[row, 12] = s[S_OBS + SLOT_T_HAT]
    log[row, 13] = s[S_OBS + SLOT_B_HAT]
    log[row, 14] = p[P_WREF]
    log[row, 15] = s[S_U]
    log[row, 16] = s[S_SECT]
    log[row, 17] = 0.5 * ke * w * fa
    log[row, 18] = 0.5 * ke * w * fb
    log[row, 19] = 0.5 * ke * w * fc


@njit(cache=True, inline="always")
def ramp_shape(sector: int, theta_e: float) -> float:
    """EMF shape of the open phase of a sector at theta_e (the two others are +1 and -1).

    Inside a sector the open phase's trapezoid ramps linearly, down from +1 to -1 in even
    sectors and up from -1 to +1 in odd ones (eq 13), so no modulo is needed per step.
    """
    x = (theta_e - sector * SECTOR_WIDTH) * INV_SECTOR
    r = 1.0 - 2.0 * x
    return r if sector % 2 == 0 else -r


@njit(cache=True, inline="always")
def _electrical_step(i, v, hi, lo, fl, uu, E, f_fl, half_vdc, R, tau, alpha, h):
    """Advance the phase currents i over h with the EMF frozen; set terminal voltages v.

    The driven phases have EMF +E (high) and -E (low), the open one E * f_fl. The update is
    exact for frozen EMF; a diode turn-off inside the step splits it at that instant.
    Returns (v_n, energy in, copper energy, time-integral of T_e / (k_e/2)).
    """
    v[hi] = 0.5 * uu
    v[lo] = -0.5 * uu
    e_f = E * f_fl
    i_h0, i_l0, i_f0 = i[hi], i[lo], i[fl]
    three = False
    if i_f0 != 0.0:
        # the open phase still carries current: its freewheeling diode clamps it to a rail
        v[fl] = -half_vdc if i_f0 > 0.0 else half_vdc
        three = True
    elif e_f > half_vdc:
        v[fl] = half_vdc
        three = True
    elif e_f < -half_vdc:
        v[fl] = -half_vdc
        three = True
    else:
        v[fl] = e_f  # floating: terminal at v_n + e_f with v_n = 0 (e_hi + e_lo = 0)
    inf2 = (uu - 2.0 * E) / (2.0 * R)
    if three:
        vn = (v[fl] - e_f) / 3.0
        inf_h = (v[hi] - vn - E) / R
        inf_l = (v[lo] - vn + E) / R
        inf_f = -(inf_h + inf_l)
        i_f1 = inf_f + (i_f0 - inf_f) * alpha
        if i_f0 != 0.0 and i_f1 * i_f0 <= 0.0:
            # the diode current reaches zero inside the step: split there
            a_s = -inf_f / (i_f0 - inf_f)
            t_s = -tau * math.log(a_s)
            i_hs = inf_h + (i_h0 - inf_h) * a_s
            p0 = v[hi] * i_h0 + v[lo] * i_l0 + v[fl] * i_f0
            ps = uu * i_hs
            e_in = 0.5 * t_s * (p0 + ps)
            e_cu = 0.5 * t_s * R * (i_h0 * i_h0 + i_l0 * i_l0 + i_f0 * i_f0 + 2.0 * i_hs * i_hs)
            q = 0.5 * t_s * ((i_h0 + i_hs) - (i_l0 - i_hs) + f_fl * i_f0)
            # rest of the step: two phases on, the third floating
            h2 = h - t_s
            i_h1 = inf2 + (i_hs - inf2) * math.exp(-h2 / tau)
            v[fl] = e_f
            e_in += 0.5 * h2 * uu * (i_hs + i_h1)
            e_cu += h2 * R * (i_hs * i_hs + i_h1 * i_h1)
            q += h2 * (i_hs + i_h1)
            i[hi] = i_h1
            i[lo] = -i_h1
            i[fl] = 0.0
            return 0.0, e_in, e_cu, q
        i_h1 = inf_h + (i_h0 - inf_h) * alpha
        i_l1 = inf_l + (i_l0 - inf_l) * alpha
        i_f1 = -(i_h1 + i_l1)
        p0 = v[hi] * i_h0 + v[lo] * i_l0 + v[fl] * i_f0
        p1 = v[hi] * i_h1 + v[lo] * i_l1 + v[fl] * i_f1
        e_cu = 0.5 * h * R * (i_h0**2 + i_l0**2 + i_f0**2 + i_h1**2 + i_l1**2 + i_f1**2)
        q = 0.5 * h * ((i_h0 + i_h1) - (i_l0 + i_l1) + f_fl * (i_f0 + i_f1))
        i[hi] = i_h1
        i[lo] = i_l1
        i[fl] = i_f1
        return vn, 0.5 * h * (p0 + p1), e_cu, q
    # two phases on (i_lo = -i_hi), the third floating with no current
    i_h1 = inf2 + (i_h0 - inf2) * alpha
    e_in = 0.5 * h * uu * (i_h0 + i_h1)
    e_cu = h * R * (i_h0 * i_h0 + i_h1 * i_h1)
    i[hi] = i_h1
    i[lo] = -i_h1
    i[fl] = 0.0
    return 0.0, e_in, e_cu, h * (i_h0 + i_h1)


@njit(cache=True, nogil=True)
def advance(p, s, prof_t, prof_v, prof_s, prof_n, n_steps, log, ev):
    """Integrate n_steps steps from state s (updated in place); returns the status code."""
    R = p[P_R]
    L = p[P_L]
    ke = p[P_KE]
    J = p[P_J]
    Bm = p[P_B]
    pp = p[P_PP]
    vdc = p[P_VDC]
    half_vdc = 0.5 * vdc
    mode = int(p[P_MODE])
    wref = p[P_WREF]
    kp = p[P_KP]
    ki = p[P_KI]
    v_open = min(max(p[P_VOPEN], -vdc), vdc)
    switching = p[P_PWM] != 0.0
    fpwm = p[P_FPWM]
    h = p[P_DT]
    n_ctrl = int(p[P_NCTRL])
    n_log = int(p[P_NLOG])
    kind = int(p[P_OBS_KIND])
    det_signal = int(p[P_DET_SIGNAL])
    hc = h * n_ctrl
    tau = L / R
    alpha = math.exp(-h / tau)
    inv_j = 1.0 / J
    sigma_i = p[P_INOISE]
    q_step = p[P_QSTEP]
    seed = int(p[P_SEED])
    sensed = sigma_i > 0.0 or q_step > 0.0
    b_nom = p[P_BN]
    w_min = p[P_WMIN]
    a_w = p[P_AW]
    wf = s[S_WF]
    th_prev = s[S_THPREV]
    op = p[P_OBS : P_OBS + P_BLOCK]
    dp = p[P_DET : P_DET + 8]
    os = s[S_OBS : S_OBS + S_BLOCK]
    ds = s[S_DET : S_DET + 8]
    nl = int(prof_n[0])
    nf = int(prof_n[1])
    lt, lv, ls = prof_t[0], prof_v[0], prof_s[0]
    ft, fv, fs = prof_t[1], prof_v[1], prof_s[1]

    i = np.empty(3)
    v = np.empty(3)
    i[0], i[1], i[2] = s[S_IA], s[S_IB], s[S_IC]
    v[0], v[1], v[2] = s[S_VA], s[S_VB], s[S_VC]
    k = int(s[S_K])
    w = s[S_W]
    th = s[S_TH]
    the = s[S_THE]
    sec = int(s[S_SECT])
    u = s[S_U]
    integ = s[S_PI]
    vn = s[S_VN]
    TL = s[S_TL]
    Btot = s[S_B]
    e_in = s[S_EIN]
    e_cu = s[S_ECU]
    e_fr = s[S_EFR]
    e_ld = s[S_ELD]
    idx_l = int(s[S_IDXL])
    idx_f = int(s[S_IDXF])
    row = int(s[S_NLOG])
    n_ev = int(s[S_NEV])
    status = STATUS_OK
    to_ctrl = (n_ctrl - k % n_ctrl) % n_ctrl  # steps until the next control sample
    to_log = n_log - k % n_log

    for _ in range(n_steps):
        t = k * h
        if to_ctrl == 0:
            to_ctrl = n_ctrl
            if sensed:
                # what the observer measures: noisy phase currents, a quantised angle
                cnt = 3 * (k // n_ctrl)
                th_m = quantise(th, q_step)
                fa, fb, fc = emf_shapes(pp * th_m)
                te_meas = (
                    0.5
                    * ke
                    * (
                        fa * (i[0] + sigma_i * normal(seed, cnt))
                        + fb * (i[1] + sigma_i * normal(seed, cnt + 1))
                        + fc * (i[2] + sigma_i * normal(seed, cnt + 2))
                    )
                )
            else:
                th_m = th
                hi = COMMUTATION[sec, 0]
                lo = COMMUTATION[sec, 1]
                fl = COMMUTATION[sec, 2]
                te_meas = 0.5 * ke * (i[hi] - i[lo] + ramp_shape(sec, the) * i[fl])
            if mode == 0:
                integ, u = pi_speed_step(kp, ki, vdc, integ, wref - w, hc)
            else:
                u = v_open
            t_hat = observer_step(kind, op, os, te_meas, th_m, hc)
            # B_hat = B_n + T_hat / omega, with omega from the measured angle (filtered), the
            # same for every observer; held at low speed
            wf += a_w * ((th_m - th_prev) / hc - wf)
            th_prev = th_m
            if abs(wf) >= w_min and wf != 0.0:
                os[SLOT_B_HAT] = b_nom + t_hat / wf
            x = t_hat if det_signal == 0 else os[SLOT_B_HAT]
            code = detection.step(dp, ds, t, x)
            if code != 0 and n_ev < ev.shape[0]:
                ev[n_ev, 0] = t
                ev[n_ev, 1] = code
                ev[n_ev, 2] = x
                n_ev += 1
        to_ctrl -= 1
        if switching:
            ph = (t * fpwm) % 1.0
            uu = vdc if ph < 0.5 * (1.0 + u / vdc) else -vdc
        else:
            uu = u
        E = 0.5 * ke * w
        dth = pp * w * h
        th_lo = sec * SECTOR_WIDTH
        th_end = the + dth
        # a hall edge inside the step: split the step at the commutation instant
        if th_end > th_lo + SECTOR_WIDTH:
            r = (th_lo + SECTOR_WIDTH - the) / dth
            nxt = sec + 1 if sec < 5 else 0
            b = th_lo + SECTOR_WIDTH if sec < 5 else 0.0
        elif th_end < th_lo:
            r = (the - th_lo) / (-dth)
            nxt = sec - 1 if sec > 0 else 5
            b = th_lo if sec > 0 else TWO_PI
        else:
            r = 1.0
            nxt = sec
            b = 0.0
        hi = COMMUTATION[sec, 0]
        lo = COMMUTATION[sec, 1]
        fl = COMMUTATION[sec, 2]
        if r >= 1.0:
            f_fl = ramp_shape(sec, the + 0.5 * dth)
            vn, de_in, de_cu, q = _electrical_step(
                i, v, hi, lo, fl, uu, E, f_fl, half_vdc, R, tau, alpha, h
            )
        else:
            h1 = r * h
            f_fl = ramp_shape(sec, the + 0.5 * r * dth)
            vn, de_in, de_cu, q = _electrical_step(
                i, v, hi, lo, fl, uu, E, f_fl, half_vdc, R, tau, math.exp(-h1 / tau), h1
            )
            h2 = h - h1
            sec = nxt
            hi = COMMUTATION[sec, 0]
            lo = COMMUTATION[sec, 1]
            fl = COMMUTATION[sec, 2]
            f_fl = ramp_shape(sec, b + 0.5 * (1.0 - r) * dth)
            vn, de_in2, de_cu2, q2 = _electrical_step(
                i, v, hi, lo, fl, uu, E, f_fl, half_vdc, R, tau, math.exp(-h2 / tau), h2
            )
            de_in += de_in2
            de_cu += de_cu2
            q += q2
        te_avg = 0.5 * ke * q / h
        tm = t + 0.5 * h
        TL, idx_l = segment_value(lt, lv, ls, nl, idx_l, tm)
        bb, idx_f = segment_value(ft, fv, fs, nf, idx_f, tm)
        Btot = Bm + bb
        c = 0.5 * h * Btot * inv_j
        w_new = (w * (1.0 - c) + h * (te_avg - TL) * inv_j) / (1.0 + c)
        w_avg = 0.5 * (w + w_new)
        th += h * w_avg
        the += pp * h * w_avg
        # keep theta_e inside the commutated sector (the split used the start-of-step speed)
        th_lo = sec * SECTOR_WIDTH
        if r < 1.0:
            if nxt == 0 and the > PI:
                the -= TWO_PI
            elif nxt == 5 and the < PI:
                the += TWO_PI
        if the < th_lo:
            the = th_lo
        elif the > th_lo + SECTOR_WIDTH:
            the = th_lo + SECTOR_WIDTH
        e_in += de_in
        e_cu += de_cu
        e_fr += 0.5 * h * Btot * (w * w + w_new * w_new)
        e_ld += h * TL * w_avg
        w = w_new
        k += 1
        to_log -= 1
        if to_log == 0:
            to_log = n_log
            s[S_K] = k
            s[S_IA], s[S_IB], s[S_IC] = i[0], i[1], i[2]
            s[S_VA], s[S_VB], s[S_VC] = v[0], v[1], v[2]
            s[S_W], s[S_TH], s[S_THE], s[S_U], s[S_VN] = w, th, the, u, vn
            s[S_TL], s[S_B], s[S_SECT] = TL, Btot, sec
            if row < log.shape[0]:
                log_row(p, s, row, log)
                row += 1
            if not (
                math.isfinite(w) and math.isfinite(i[0]) and math.isfinite(i[1])
                and math.isfinite(os[SLOT_T_HAT]) and math.isfinite(th)
            ):  # fmt: skip
                status = STATUS_NONFINITE
                s[S_TFAIL] = k * h
                break

    s[S_K] = k
    s[S_IA], s[S_IB], s[S_IC] = i[0], i[1], i[2]
    s[S_VA], s[S_VB], s[S_VC] = v[0], v[1], v[2]
    s[S_W], s[S_TH], s[S_THE], s[S_U], s[S_PI], s[S_VN] = w, th, the, u, integ, vn
    s[S_TL], s[S_B], s[S_SECT] = TL, Btot, sec
    s[S_WF], s[S_THPREV] = wf, th_prev
    s[S_EIN], s[S_ECU], s[S_EFR], s[S_ELD] = e_in, e_cu, e_fr, e_ld
    s[S_IDXL], s[S_IDXF] = idx_l, idx_f
    s[S_NLOG] = row
    s[S_NEV] = n_ev
    s[S_STATUS] = status
    return status
