"""Three-phase star-connected BLDC motor with trapezoidal back-EMF (paper eqs 1-16, corrected).

Notation follows the paper: R, L, k_e, J, B, P (poles), theta_e = (P/2) theta_m, omega the
mechanical speed. Corrections (docs/PHYSICS.md, "Errata"):

* eqs 1-3: the line voltage carries the back-EMF *difference*, V_ab = R(i_a - i_b) +
  L d(i_a - i_b)/dt + e_a - e_b.
* eqs 10-12: e_x = (k_e / 2) * omega * Trapezoidal(theta_e - shift_x).
* eq 13: ramps 1 - (6/pi)(theta_e - 2pi/3) and -1 + (6/pi)(theta_e - 5pi/3).
* eq 14 (shape form) for the torque, never eq 9 (which divides by the speed).
* Table 1's K_emf = 175 is read as flux linkage 0.175 V*s, so k_e = P * 0.175 = 0.7 V*s/rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from numba import njit

from .params import nonnegative, one_of, param, positive, positive_even_int

TWO_PI = 2.0 * math.pi
SHIFT_B = 2.0 * math.pi / 3.0
SHIFT_C = 4.0 * math.pi / 3.0

# the motor's slots in the kernel's parameter and state vectors (layout.py places the blocks)
P_R, P_L, P_KE, P_J, P_B, P_POLE_PAIRS = range(6)
P_SIZE = 6
# S_OMEGA_PREV: the speed one step earlier, for the mid-step speed of the next step
S_I_A, S_I_B, S_I_C, S_OMEGA, S_THETA_M, S_THETA_E, S_OMEGA_PREV = range(7)
S_SIZE = 7
S_CURRENTS = slice(S_I_A, S_I_C + 1)  # the three phase currents, a view the kernel updates


# the keys a preset sets (the keys a scenario gives itself win). maxon gives R and L between
# two terminals: a star phase has half; its torque constant is k_e (T_e = k_e I, two phases on)
PRESETS: dict[str, dict] = {
    "paper": {"R": 2.875, "L": 0.0085, "k_e": 0.7, "J": 0.0008, "B": 0.0001, "poles": 4},
    "maxon-ec4pole22": {
        # maxon EC-4pole 22, 120 W (catalogue figures: R 1.27 Ohm and L 0.123 mH terminal,
        # 27.1 mN*m/A, 352 rpm/V, rotor 8.91 g*cm^2, 4 poles); B from an assumed no-load
        # current of 0.2 A at 8000 rpm
        "R": 0.635, "L": 6.15e-5, "k_e": 0.0271, "J": 8.91e-7, "B": 6.5e-6, "poles": 4,
    },
}  # fmt: skip


@dataclass(frozen=True)
class MotorParams:
    """Electrical and mechanical parameters (Table 1, with k_e corrected, by default)."""

    preset: str = param(
        "paper", "-", "the values of the keys not given: paper (Table 1) or maxon-ec4pole22",
        one_of(*PRESETS),
    )  # fmt: skip
    R: float = param(2.875, "Ohm", "phase resistance", positive)
    L: float = param(0.0085, "H", "phase inductance (self minus mutual)", positive)
    k_e: float = param(
        0.7,
        "V*s/rad",
        "back-EMF constant; phase EMF amplitude is (k_e/2)*omega, T_e = k_e*I with two phases on",
        positive,
    )
    J: float = param(0.0008, "kg*m^2", "rotor and bit inertia", positive)
    B: float = param(
        0.0001, "N*m*s/rad", "motor viscous friction (bone friction is added)", nonnegative
    )
    poles: int = param(4, "-", "number of poles P (pole pairs P/2)", positive_even_int)

    @property
    def pole_pairs(self) -> int:
        return self.poles // 2

    @property
    def tau_e(self) -> float:
        """Electrical time constant L/R in s (the same in two- and three-phase conduction)."""
        return self.L / self.R


def pack(block, m: MotorParams) -> None:
    """Write the motor's parameters into its block of the kernel's parameter vector."""
    block[P_R], block[P_L], block[P_KE] = m.R, m.L, m.k_e
    block[P_J], block[P_B], block[P_POLE_PAIRS] = m.J, m.B, m.pole_pairs


def init_state(block, omega: float) -> None:
    """No current, rotor at angle zero, spinning at omega (rad/s)."""
    block[:] = 0.0
    block[S_OMEGA] = block[S_OMEGA_PREV] = omega


@njit(cache=True, inline="always")
def trapezoidal(theta_e: float) -> float:
    """Unit trapezoidal back-EMF shape, eq 13 as corrected: continuous and 2*pi-periodic.

    Flat +1 on [0, 2pi/3], ramp down on [2pi/3, pi], flat -1 on [pi, 5pi/3], ramp up on
    [5pi/3, 2pi].
    """
    x = theta_e % TWO_PI
    if x < SHIFT_B:
        return 1.0
    if x < math.pi:
        return 1.0 - (6.0 / math.pi) * (x - SHIFT_B)
    if x < 5.0 * math.pi / 3.0:
        return -1.0
    return -1.0 + (6.0 / math.pi) * (x - 5.0 * math.pi / 3.0)


@njit(cache=True, inline="always")
def emf_shapes(theta_e: float) -> tuple[float, float, float]:
    """Shape functions of phases a, b, c (eqs 10-12 without the (k_e/2)*omega factor)."""
    return (
        trapezoidal(theta_e),
        trapezoidal(theta_e - SHIFT_B),
        trapezoidal(theta_e - SHIFT_C),
    )


@njit(cache=True, inline="always")
def electrical_torque(
    k_e: float, fa: float, fb: float, fc: float, i_a: float, i_b: float, i_c: float
) -> float:
    """Electrical torque T_e in N*m, eq 14: (k_e/2) * sum_x Trapezoidal_x * i_x."""
    return 0.5 * k_e * (fa * i_a + fb * i_b + fc * i_c)


@njit(cache=True, inline="always")
def mid_speed(omega: float, omega_prev: float) -> float:
    """The speed at the middle of the coming step, extrapolated from the last two step ends:
    omega + (omega - omega_prev) / 2, second order (its error is O(h^2))."""
    return 1.5 * omega - 0.5 * omega_prev


@njit(cache=True, inline="always")
def mid_emf(k_e: float, omega: float, omega_prev: float) -> float:
    """The EMF amplitude (k_e/2) omega at the middle of the coming step (eq 10 at
    :func:`mid_speed`), written as one multiply-add from omega."""
    return (0.75 * k_e) * omega - (0.25 * k_e) * omega_prev


@njit(cache=True, inline="always")
def mean_torque(k_e: float, q: float, inv_h: float) -> float:
    """Eq 14 averaged over a step of length h: (k_e/2) q / h, q the step's time-integral of
    sum_x Trapezoidal_x i_x (inv_h = 1/h: no division on the step's chain)."""
    return 0.5 * k_e * inv_h * q


@njit(cache=True, inline="always")
def mechanical_step(
    omega: float, T_e: float, T_L: float, B: float, inv_J: float, h: float
) -> float:
    """The speed after a step h of eq 15b, J domega/dt = T_e - B omega - T_L.

    Trapezoidal in the viscous term (so implicit, stable for any B h / J), with T_e the mean
    electrical torque over the step and T_L, B taken at mid-step.
    """
    c = 0.5 * h * B * inv_J
    inv_den = 1.0 / (1.0 + c)  # a and b depend on B only: off the chain through omega
    a = (1.0 - c) * inv_den
    b = h * inv_J * inv_den
    return (a * omega - b * T_L) + b * T_e  # T_e last: one multiply-add on the chain


@njit(cache=True, inline="always")
def resisted_step(
    omega: float, T_e: float, T_L: float, T_r: float, B: float, inv_J: float, h: float
) -> tuple[float, float]:
    """:func:`mechanical_step` with a resisting torque of magnitude T_r >= 0 beside the load
    T_L: the bit's cut, which opposes the rotor's turning either way and never drives it (a
    review: a drill that stalled in bone was spun back to -255 rpm by the cut torque held over
    a control period, the bone doing -2.4 J of work). Where the step would carry the rotor
    through zero, it ends at rest, held with what it takes; where the other torques overcome
    T_r the rotor turns on from rest at the next step. Returns the speed and the load the step
    applied, T_L plus the cut's torque, for the energy balance."""
    w = mechanical_step(omega, T_e, T_L + T_r, B, inv_J, h)
    if T_r <= 0.0 or (w >= 0.0 and omega >= 0.0):  # turning forward throughout: the cut resists
        return w, T_L + T_r
    # the step is linear in the load: with T_r turned against a backward motion it ends
    # 2 b T_r higher (written from w, not as a second step: its shared products would move
    # the compiler's fused multiply-adds, and every run's last bits, in the common path)
    c = 0.5 * h * B * inv_J
    back = w + 2.0 * (h * inv_J / (1.0 + c)) * T_r
    if back <= 0.0 and omega <= 0.0:  # backward throughout
        return back, T_L - T_r
    # through zero, or held at it: the step ends at rest, 0 = a omega + b (T_e - T) with
    # a / b = (1 - c) / (h / J); a rotor the other torques turn on through zero goes on from
    # rest at the next step (first order at the crossing: a step of its speed, never work the
    # cut does on the rotor; a review found the crossing step taken whole at T_L - T_r)
    return 0.0, T_e + (1.0 - c) * omega / (h * inv_J)
