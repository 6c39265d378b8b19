"""Six-step inverter: the phase currents over one step, split at every edge inside it.

The inverter is modelled from the DC-bus midpoint: the phase commutated high sits at +u/2,
the phase commutated low at -u/2 (u is the line voltage it applies, |u| <= v_dc), and the
third phase is open. An open phase still carrying current conducts through a freewheeling
diode and is clamped to the rail opposite to its current; once the current reaches zero the
diode blocks and the phase floats with no current, its terminal at v_n + e (should that pass
a rail, the diode conducts again).

Between edges every phase current obeys L di/dt = v - v_n - e - R i, a linear ODE with the
same time constant L/R in two- and three-phase conduction, advanced exactly for the EMF held
over the piece. A step is split at two kinds of edge, each found in closed form:

* a hall edge (commutation), from the angle the step reaches at its starting speed;
* a diode turn-off, where the open phase's current reaches zero.

With switching PWM (bipolar, centre-aligned: +v_dc for the middle (1 + u/v_dc)/2 of each
carrier period, -v_dc for the rest) every piece applies the exact mean of that square wave
over the piece, its on-time integrated in closed form: the applied line voltage has the asked
mean at any step, and the ripple is resolved at the step (at most a twentieth of a carrier
period).
"""

from __future__ import annotations

import math

from numba import njit

from .drive import COMMUTATION, PWM_KINDS, SECTOR_WIDTH, DriveParams
from .motor import TWO_PI

INV_SECTOR = 1.0 / SECTOR_WIDTH
PWM_AVERAGED, PWM_SWITCHING = range(2)

# the inverter's slots in the kernel's parameter and state vectors
P_V_DC, P_PWM, P_F_PWM = range(3)
P_SIZE = 3
S_V_A, S_V_B, S_V_C, S_V_N, S_SECTOR, S_VOLT_S = range(
    6
)  # S_VOLT_S: line volt-seconds since the last log row
S_SIZE = 6
S_VOLTAGES = slice(S_V_A, S_V_C + 1)  # the three terminal voltages, a view the kernel updates


def pack(block, d: DriveParams) -> None:
    """Write the bus voltage and the PWM kind and carrier (their keys are in ``[drive]``)."""
    block[P_V_DC], block[P_PWM], block[P_F_PWM] = d.v_dc, PWM_KINDS.index(d.pwm), d.pwm_hz


def init_state(block) -> None:
    """No voltage applied yet, the rotor in the sector of angle zero."""
    block[:] = 0.0
    block[S_SECTOR] = 0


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
def hall_edge(sector: int, theta_e: float, dth: float) -> tuple[float, int, float]:
    """Where a step that turns the rotor by dth (electrical rad) leaves its hall sector.

    Returns the fraction r of the step at the edge (1.0 when it stays inside), the next
    sector and the edge's angle in that sector's frame (theta_e in [0, 2 pi)).
    """
    lo = sector * SECTOR_WIDTH
    if theta_e + dth > lo + SECTOR_WIDTH:
        r = (lo + SECTOR_WIDTH - theta_e) / dth
        return r, (sector + 1 if sector < 5 else 0), (lo + SECTOR_WIDTH if sector < 5 else 0.0)
    if theta_e + dth < lo:
        r = (theta_e - lo) / (-dth)
        return r, (sector - 1 if sector > 0 else 5), (lo if sector > 0 else TWO_PI)
    return 1.0, sector, 0.0


@njit(cache=True, inline="always")
def keep_in_sector(sector: int, theta_e: float) -> float:
    """theta_e in the frame of its sector, clamped to it (a split used the starting speed, so
    the end of the step may sit a hair beyond the edge it crossed, or short of it)."""
    if sector == 0 and theta_e > math.pi:
        theta_e -= TWO_PI
    elif sector == 5 and theta_e < math.pi:
        theta_e += TWO_PI
    lo = sector * SECTOR_WIDTH
    if theta_e < lo:
        return lo
    if theta_e > lo + SECTOR_WIDTH:
        return lo + SECTOR_WIDTH
    return theta_e


@njit(cache=True, inline="always")
def electrical_step(i, v, sector, uu, E, f_fl, half_vdc, R, inv_R, tau, alpha, h):
    """Advance the phase currents i over h at line voltage uu with the EMF held; set the
    terminal voltages v (from the bus midpoint).

    The driven phases have EMF +E (high) and -E (low), the open one E * f_fl. The update is
    exact for the held EMF; a diode turn-off inside the piece splits it at that instant (found
    in closed form), after which two phases conduct and the third floats.
    Returns (v_n, energy in, copper energy, time-integral of T_e / (k_e/2)).
    """
    # one function with one structure of branches: splitting it into early-returning helpers
    # made the whole kernel 27 % slower (numba 0.68)
    hi, lo, fl = COMMUTATION[sector, 0], COMMUTATION[sector, 1], COMMUTATION[sector, 2]
    v[hi] = 0.5 * uu
    v[lo] = -0.5 * uu
    e_f = E * f_fl
    i_h0, i_l0, i_f0 = i[hi], i[lo], i[fl]
    three = True
    if i_f0 != 0.0:
        # the open phase still carries current: its freewheeling diode clamps it to a rail
        v[fl] = -half_vdc if i_f0 > 0.0 else half_vdc
    elif e_f > half_vdc:
        v[fl] = half_vdc
    elif e_f < -half_vdc:
        v[fl] = -half_vdc
    else:
        v[fl] = e_f  # floating: terminal at v_n + e_f with v_n = 0 (e_hi + e_lo = 0)
        three = False
    # written for a short dependent chain through E (the speed): products by reciprocals, each
    # link one multiply-add (the kernel is compiled with fused multiply-add)
    inf2 = uu * (0.5 * inv_R) - E * inv_R
    if three:
        vn = (v[fl] - e_f) * (1.0 / 3.0)
        inf_h = (v[hi] - vn - E) * inv_R
        inf_l = (v[lo] - vn + E) * inv_R
        inf_f = -(inf_h + inf_l)
        i_f1 = inf_f + (i_f0 - inf_f) * alpha
        if i_f0 != 0.0 and i_f1 * i_f0 <= 0.0:
            # the diode current reaches zero inside the piece, at t_s: three phases until
            # then, two phases with the third floating for the rest
            a_s = -inf_f / (i_f0 - inf_f)
            t_s = -tau * math.log(a_s)
            i_hs = inf_h + (i_h0 - inf_h) * a_s
            p0 = v[hi] * i_h0 + v[lo] * i_l0 + v[fl] * i_f0
            ps = uu * i_hs
            e_in = 0.5 * t_s * (p0 + ps)
            e_cu = 0.5 * t_s * R * (i_h0 * i_h0 + i_l0 * i_l0 + i_f0 * i_f0 + 2.0 * i_hs * i_hs)
            q = 0.5 * t_s * ((i_h0 + i_hs) - (i_l0 - i_hs) + f_fl * i_f0)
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
    i_h1 = alpha * i_h0 + (1.0 - alpha) * inf2
    e_in = 0.5 * h * uu * (i_h0 + i_h1)
    e_cu = h * R * (i_h0 * i_h0 + i_h1 * i_h1)
    i[hi] = i_h1
    i[lo] = -i_h1
    i[fl] = 0.0
    return 0.0, e_in, e_cu, h * i_h0 + h * i_h1


def switches(block) -> bool:
    """Whether the PWM of this parameter block switches (the kernel is compiled for each)."""
    return block[P_PWM] == PWM_SWITCHING


@njit(cache=True, inline="always")
def constants(ip) -> tuple[float, float]:
    """The bus voltage and the carrier frequency, read once per call of the kernel (a read from
    the parameter vector inside the loop cannot be hoisted past the stores into the current
    arrays)."""
    return ip[P_V_DC], ip[P_F_PWM]


@njit(cache=True, inline="always")
def _on_cycles(x: float, duty: float) -> float:
    """Carrier periods spent at +v_dc from cycle 0 to cycle count x: centre-aligned, high for
    the middle ``duty`` of each period, so that a sample at the period's start (where a
    digital drive samples its currents) falls in the middle of the low part, where the
    current's ripple crosses its mean (a review: edge-aligned, the observer sampled the
    ripple's bottom and read -21 mN*m for a load of 0.2)."""
    n = math.floor(x)
    return n * duty + min(max(x - n - 0.5 * (1.0 - duty), 0.0), duty)


@njit(cache=True, inline="always")
def bipolar_mean(vdc: float, f_pwm: float, u: float, t: float, d: float) -> float:
    """The exact mean over [t, t + d] of bipolar PWM for command u: +v_dc for the fraction
    (1 + u/v_dc)/2 of each carrier period, centred in it, -v_dc for the rest (a piece of no
    length: the command, which it applies for no time)."""
    if d <= 0.0:  # a hall edge at the step's very start (a review: a division by zero)
        return u
    duty = 0.5 * (1.0 + u / vdc)
    x0 = t * f_pwm
    on = _on_cycles(x0 + d * f_pwm, duty) - _on_cycles(x0, duty)
    return vdc * (2.0 * on / (d * f_pwm) - 1.0)


@njit(cache=True, inline="always")
def step(inv, switching, i, v, sector, theta_e, u, t, h, E, dth, R, inv_R, tau, alpha):
    """The phase currents over one step [t, t + h] at line-voltage command u.

    ``inv`` is :func:`constants`; ``switching`` is a constant of the compiled kernel; E is the
    EMF amplitude (k_e/2) omega held over the step, dth the electrical angle the step turns.
    With switching PWM each piece applies the exact mean of the carrier over it. Returns
    (sector at the end, v_n, energy in, copper energy, time-integral of T_e / (k_e/2),
    time-integral of the applied line voltage).
    """
    vdc, f_pwm = inv
    half_vdc = 0.5 * vdc
    r, nxt, edge = hall_edge(sector, theta_e, dth)
    if r >= 1.0:
        uu = bipolar_mean(vdc, f_pwm, u, t, h) if switching else u
        f_fl = ramp_shape(sector, theta_e + 0.5 * dth)
        vn, e_in, e_cu, q = electrical_step(
            i, v, sector, uu, E, f_fl, half_vdc, R, inv_R, tau, alpha, h
        )
        return sector, vn, e_in, e_cu, q, uu * h
    h1 = r * h
    u1 = bipolar_mean(vdc, f_pwm, u, t, h1) if switching else u
    f_fl = ramp_shape(sector, theta_e + 0.5 * r * dth)
    vn, e_in, e_cu, q = electrical_step(
        i, v, sector, u1, E, f_fl, half_vdc, R, inv_R, tau, math.exp(-h1 / tau), h1
    )
    h2 = h - h1
    u2 = bipolar_mean(vdc, f_pwm, u, t + h1, h2) if switching else u
    f_fl = ramp_shape(nxt, edge + 0.5 * (1.0 - r) * dth)
    vn, e_in2, e_cu2, q2 = electrical_step(
        i, v, nxt, u2, E, f_fl, half_vdc, R, inv_R, tau, math.exp(-h2 / tau), h2
    )
    return nxt, vn, e_in + e_in2, e_cu + e_cu2, q + q2, u1 * h1 + u2 * h2
