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
from .drive import COMMUTATION, pi_speed_step, sector_of
from .motor import TWO_PI, emf_shapes
from .observers import BLOCK, SLOT_B_HAT, SLOT_T_HAT, observer_step
from .tissue import profile_at

# --- parameter vector ---------------------------------------------------------------------
(
    P_R, P_L, P_KE, P_J, P_B, P_PP, P_VDC, P_MODE, P_WREF, P_KP, P_KI, P_VOPEN,
    P_PWM, P_FPWM, P_DT, P_NCTRL, P_NLOG, P_OBS_KIND, P_DET_SIGNAL,
) = range(19)  # fmt: skip
P_OBS = 24
P_DET = P_OBS + BLOCK
N_P = P_DET + 8

# --- state vector ---------------------------------------------------------------------------
(
    S_K, S_IA, S_IB, S_IC, S_W, S_TH, S_THE, S_U, S_PI, S_VA, S_VB, S_VC, S_VN,
    S_TL, S_B, S_EIN, S_ECU, S_EFR, S_ELD, S_IDXL, S_IDXF, S_NLOG, S_NEV, S_STATUS,
    S_TFAIL,
) = range(25)  # fmt: skip
S_OBS = 32
S_DET = S_OBS + BLOCK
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
    pp = p[P_PP]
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
    log[row, 16] = sector_of(the)
    log[row, 17] = 0.5 * ke * w * fa
    log[row, 18] = 0.5 * ke * w * fb
    log[row, 19] = 0.5 * ke * w * fc
    _ = pp


@njit(cache=True, inline="always")
def _electrical_step(i, v, e, hi, lo, fl, uu, half_vdc, R, tau, alpha, h):
    """Advance the phase currents i over h (exact for frozen EMF); set terminal voltages v.

    Returns (v_n, energy in, copper energy, time-integral of each current (3 values)).
    """
    v[hi] = 0.5 * uu
    v[lo] = -0.5 * uu
    i_h0, i_l0, i_f0 = i[hi], i[lo], i[fl]
    three = False
    if i_f0 != 0.0:
        # the open phase still carries current: its freewheeling diode clamps it to a rail
        v[fl] = -half_vdc if i_f0 > 0.0 else half_vdc
        three = True
    else:
        vf = -0.5 * (e[hi] + e[lo]) + e[fl]
        if vf > half_vdc:
            v[fl] = half_vdc
            three = True
        elif vf < -half_vdc:
            v[fl] = -half_vdc
            three = True
        else:
            v[fl] = vf
    if three:
        vn = (v[0] + v[1] + v[2] - e[0] - e[1] - e[2]) / 3.0
        inf_h = (v[hi] - vn - e[hi]) / R
        inf_l = (v[lo] - vn - e[lo]) / R
        inf_f = -(inf_h + inf_l)
        i_f1 = inf_f + (i_f0 - inf_f) * alpha
        if i_f0 != 0.0 and i_f1 * i_f0 <= 0.0:
            # the diode current reaches zero inside the step: split there
            a_s = -inf_f / (i_f0 - inf_f)
            t_s = -tau * math.log(a_s)
            i_hs = inf_h + (i_h0 - inf_h) * a_s
            i_ls = -i_hs
            p0 = v[hi] * i_h0 + v[lo] * i_l0 + v[fl] * i_f0
            ps = v[hi] * i_hs + v[lo] * i_ls
            e_in = 0.5 * t_s * (p0 + ps)
            e_cu = 0.5 * t_s * R * (i_h0 * i_h0 + i_l0 * i_l0 + i_f0 * i_f0 + 2.0 * i_hs * i_hs)
            q_h = 0.5 * t_s * (i_h0 + i_hs)
            q_l = 0.5 * t_s * (i_l0 + i_ls)
            q_f = 0.5 * t_s * i_f0
            # rest of the step: two phases on, the third floating
            h2 = h - t_s
            a2 = math.exp(-h2 / tau)
            inf2 = (uu - (e[hi] - e[lo])) / (2.0 * R)
            i_h1 = inf2 + (i_hs - inf2) * a2
            v[fl] = -0.5 * (e[hi] + e[lo]) + e[fl]
            e_in += 0.5 * h2 * uu * (i_hs + i_h1)
            e_cu += 0.5 * h2 * R * 2.0 * (i_hs * i_hs + i_h1 * i_h1)
            q_h += 0.5 * h2 * (i_hs + i_h1)
            q_l -= 0.5 * h2 * (i_hs + i_h1)
            i[hi] = i_h1
            i[lo] = -i_h1
            i[fl] = 0.0
            vn = -0.5 * (e[hi] + e[lo])
            qa = q_h if hi == 0 else (q_l if lo == 0 else q_f)
            qb = q_h if hi == 1 else (q_l if lo == 1 else q_f)
            qc = q_h if hi == 2 else (q_l if lo == 2 else q_f)
            return vn, e_in, e_cu, qa, qb, qc
        i_h1 = inf_h + (i_h0 - inf_h) * alpha
        i_l1 = inf_l + (i_l0 - inf_l) * alpha
        i_f1 = -(i_h1 + i_l1)
    else:
        vn = -0.5 * (e[hi] + e[lo])
        inf2 = (uu - (e[hi] - e[lo])) / (2.0 * R)
        i_h1 = inf2 + (i_h0 - inf2) * alpha
        i_l1 = -i_h1
        i_f1 = 0.0
    p0 = v[hi] * i_h0 + v[lo] * i_l0 + v[fl] * i_f0
    p1 = v[hi] * i_h1 + v[lo] * i_l1 + v[fl] * i_f1
    e_in = 0.5 * h * (p0 + p1)
    e_cu = 0.5 * h * R * (i_h0**2 + i_l0**2 + i_f0**2 + i_h1**2 + i_l1**2 + i_f1**2)
    i[hi] = i_h1
    i[lo] = i_l1
    i[fl] = i_f1
    q_h = 0.5 * h * (i_h0 + i_h1)
    q_l = 0.5 * h * (i_l0 + i_l1)
    q_f = 0.5 * h * (i_f0 + i_f1)
    qa = q_h if hi == 0 else (q_l if lo == 0 else q_f)
    qb = q_h if hi == 1 else (q_l if lo == 1 else q_f)
    qc = q_h if hi == 2 else (q_l if lo == 2 else q_f)
    return vn, e_in, e_cu, qa, qb, qc


@njit(cache=True)
def advance(p, s, prof_t, prof_v, prof_n, n_steps, log, ev):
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
    op = p[P_OBS : P_OBS + BLOCK]
    dp = p[P_DET : P_DET + 8]
    os = s[S_OBS : S_OBS + BLOCK]
    ds = s[S_DET : S_DET + 8]
    nl = int(prof_n[0])
    nf = int(prof_n[1])
    lt = prof_t[0]
    lv = prof_v[0]
    ft = prof_t[1]
    fv = prof_v[1]

    i = np.empty(3)
    v = np.empty(3)
    e = np.empty(3)
    i[0], i[1], i[2] = s[S_IA], s[S_IB], s[S_IC]
    v[0], v[1], v[2] = s[S_VA], s[S_VB], s[S_VC]
    k = int(s[S_K])
    w = s[S_W]
    th = s[S_TH]
    the = s[S_THE]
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

    for _ in range(n_steps):
        t = k * h
        if k % n_ctrl == 0:
            fa, fb, fc = emf_shapes(the)
            te_meas = 0.5 * ke * (fa * i[0] + fb * i[1] + fc * i[2])
            if mode == 0:
                integ, u = pi_speed_step(kp, ki, vdc, integ, wref - w, hc)
            else:
                u = v_open
            t_hat = observer_step(kind, op, os, te_meas, th, w, hc)
            x = t_hat if det_signal == 0 else os[SLOT_B_HAT]
            code = detection.step(dp, ds, t, x)
            if code != 0 and n_ev < ev.shape[0]:
                ev[n_ev, 0] = t
                ev[n_ev, 1] = code
                ev[n_ev, 2] = x
                n_ev += 1
        if switching:
            ph = (t * fpwm) % 1.0
            uu = vdc if ph < 0.5 * (1.0 + u / vdc) else -vdc
        else:
            uu = u
        sec = sector_of(the)
        hi = COMMUTATION[sec, 0]
        lo = COMMUTATION[sec, 1]
        fl = COMMUTATION[sec, 2]
        fa, fb, fc = emf_shapes(the + 0.5 * pp * w * h)
        eh = 0.5 * ke * w
        e[0] = eh * fa
        e[1] = eh * fb
        e[2] = eh * fc
        vn, de_in, de_cu, qa, qb, qc = _electrical_step(
            i, v, e, hi, lo, fl, uu, half_vdc, R, tau, alpha, h
        )
        te_avg = 0.5 * ke * (fa * qa + fb * qb + fc * qc) / h
        tm = t + 0.5 * h
        TL, idx_l = profile_at(lt, lv, nl, idx_l, tm)
        bb, idx_f = profile_at(ft, fv, nf, idx_f, tm)
        Btot = Bm + bb
        c = 0.5 * h * Btot / J
        w_new = (w * (1.0 - c) + h * (te_avg - TL) / J) / (1.0 + c)
        w_avg = 0.5 * (w + w_new)
        th += h * w_avg
        the += pp * h * w_avg
        if the >= TWO_PI:
            the -= TWO_PI
        elif the < 0.0:
            the += TWO_PI
        e_in += de_in
        e_cu += de_cu
        e_fr += 0.5 * h * Btot * (w * w + w_new * w_new)
        e_ld += h * TL * w_avg
        w = w_new
        k += 1
        if k % n_log == 0:
            s[S_K] = k
            s[S_IA], s[S_IB], s[S_IC] = i[0], i[1], i[2]
            s[S_VA], s[S_VB], s[S_VC] = v[0], v[1], v[2]
            s[S_W], s[S_TH], s[S_THE], s[S_U], s[S_VN] = w, th, the, u, vn
            s[S_TL], s[S_B] = TL, Btot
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
    s[S_TL], s[S_B] = TL, Btot
    s[S_EIN], s[S_ECU], s[S_EFR], s[S_ELD] = e_in, e_cu, e_fr, e_ld
    s[S_IDXL], s[S_IDXF] = idx_l, idx_f
    s[S_NLOG] = row
    s[S_NEV] = n_ev
    s[S_STATUS] = status
    return status
