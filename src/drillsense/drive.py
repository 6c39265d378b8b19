"""Drive: the DC bus, hall-sector commutation and the PI speed controller.

The controller sets the line voltage u that the inverter (:mod:`drillsense.inverter`) applies
between the phase commutated high and the phase commutated low, |u| <= v_dc.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .params import nonnegative, one_of, param, positive

SECTOR_WIDTH = math.pi / 3.0

# Hall-sector commutation: for sector k = floor(theta_e / 60 deg) the phase driven high, the
# phase driven low and the open one (0 = a, 1 = b, 2 = c). The high phase is the one whose
# trapezoidal EMF is flat at +1, the low one flat at -1: two phases on give T_e = k_e * i.
COMMUTATION = np.array(
    [
        [0, 1, 2],  # 0-60 deg: a high, b low, c open
        [0, 2, 1],  # 60-120: a high, c low, b open
        [1, 2, 0],  # 120-180: b high, c low, a open
        [1, 0, 2],  # 180-240: b high, a low, c open
        [2, 0, 1],  # 240-300: c high, a low, b open
        [2, 1, 0],  # 300-360: c high, b low, a open
    ],
    dtype=np.int64,
)

MODES = ("speed", "voltage")
MODE_SPEED, MODE_VOLTAGE = range(2)
PWM_KINDS = ("averaged", "switching")
CONTROLS = ("discrete", "continuous")


@dataclass(frozen=True)
class DriveParams:
    """Inverter and speed controller.

    The defaults carry the paper's 2 N*m at 1000 rpm with headroom: the steady line voltage is
    k_e*omega + 2*R*I = 73 V + 17 V = 90 V, three quarters of the 120 V bus.
    """

    mode: str = param(
        "speed", "-", "speed: PI speed loop; voltage: open-loop line voltage", one_of(*MODES)
    )
    v_dc: float = param(120.0, "V", "DC-bus voltage", positive)
    speed_ref_rpm: float = param(1000.0, "rpm", "speed reference (speed mode)", None)
    kp: float = param(
        0.5, "V*s/rad", "PI proportional gain, line voltage per speed error", nonnegative
    )
    ki: float = param(50.0, "V/rad", "PI integral gain", nonnegative)
    v_open: float = param(90.0, "V", "line voltage applied in voltage mode", None)
    control_hz: float = param(
        20000.0, "Hz", "control and observer sample rate (discrete control)", positive
    )
    control: str = param(
        "discrete",
        "-",
        "discrete: speed loop and observer sampled at control_hz (a digital drive); continuous: "
        "both in continuous time, integrated with the plant at every step (the paper's Simulink)",
        one_of(*CONTROLS),
    )
    pwm: str = param(
        "averaged", "-", "averaged: duty-cycle mean; switching: bipolar PWM", one_of(*PWM_KINDS)
    )
    pwm_hz: float = param(20000.0, "Hz", "PWM carrier frequency (switching PWM)", positive)

    @property
    def speed_ref(self) -> float:
        """Speed reference in rad/s."""
        return self.speed_ref_rpm * 2.0 * math.pi / 60.0


# the controller's slots in the kernel's parameter and state vectors
P_MODE, P_OMEGA_REF, P_KP, P_KI, P_V_OPEN, P_V_MAX = range(6)
P_SIZE = 6
S_U, S_INTEGRAL = range(2)
S_SIZE = 2


def pack(block, d: DriveParams) -> None:
    """Write the controller's parameters; the open-loop voltage is limited to the bus."""
    block[P_MODE] = MODES.index(d.mode)
    block[P_OMEGA_REF], block[P_KP], block[P_KI] = d.speed_ref, d.kp, d.ki
    block[P_V_OPEN] = min(max(d.v_open, -d.v_dc), d.v_dc)
    block[P_V_MAX] = d.v_dc


def initial_speed(d: DriveParams, k_e: float, start: str) -> float:
    """The speed a run starts at (rad/s): the reference (speed mode) or the no-load speed of
    the open-loop voltage, for a steady start; zero from rest."""
    if start != "steady":
        return 0.0
    return d.speed_ref if d.mode == "speed" else d.v_open / k_e


def init_state(block, d: DriveParams, k_e: float, omega: float) -> None:
    """The PI integrator starts at the no-load line voltage, so a steady start is steady."""
    block[S_INTEGRAL] = k_e * omega if d.mode == "speed" else 0.0
    block[S_U] = block[S_INTEGRAL]


@njit(cache=True, inline="always")
def sector_of(theta_e: float) -> int:
    """Hall sector 0..5 of a wrapped electrical angle."""
    k = int(theta_e / SECTOR_WIDTH)
    return 5 if k > 5 else k


@njit(cache=True, inline="always")
def pi_speed_step(
    kp: float, ki: float, v_max: float, integ: float, error: float, h: float
) -> tuple[float, float]:
    """PI speed controller with output limit +-v_max and anti-windup by conditional integration.

    Returns the new integrator state and the limited line-voltage command u (V). The integrator
    stops when the output is saturated and the error would drive it further out.
    """
    u = kp * error + integ
    if u > v_max:
        if error < 0.0:
            integ += ki * error * h
        u = v_max
    elif u < -v_max:
        if error > 0.0:
            integ += ki * error * h
        u = -v_max
    else:
        integ += ki * error * h
    return integ, u


@njit(cache=True, inline="always")
def command(dp, integ: float, omega: float, h: float) -> tuple[float, float]:
    """One control sample: the line voltage u the inverter is to apply until the next one.

    Returns the new PI integrator state and u (V); in voltage mode u is the open-loop voltage.
    """
    if dp[P_MODE] == MODE_SPEED:
        return pi_speed_step(dp[P_KP], dp[P_KI], dp[P_V_MAX], integ, dp[P_OMEGA_REF] - omega, h)
    return integ, dp[P_V_OPEN]


@njit(cache=True, inline="always")
def command_mid(dp, integ: float, omega: float, omega_mid: float, h: float) -> float:
    """Continuous control: the PI's output at the middle of the coming step, which the inverter
    holds over the step (the midpoint rule, second order); the open-loop voltage otherwise."""
    if dp[P_MODE] != MODE_SPEED:
        return dp[P_V_OPEN]
    integ_mid = integ + 0.5 * h * dp[P_KI] * (dp[P_OMEGA_REF] - omega)
    u = dp[P_KP] * (dp[P_OMEGA_REF] - omega_mid) + integ_mid
    v_max = dp[P_V_MAX]
    return v_max if u > v_max else (-v_max if u < -v_max else u)


@njit(cache=True, inline="always")
def integrate_mid(dp, integ: float, omega: float, omega_mid: float, h: float) -> float:
    """Continuous control: the PI integrator after a step, from the error at mid-step, with
    the anti-windup of :func:`pi_speed_step` (no integration that drives a saturated output
    further out)."""
    if dp[P_MODE] != MODE_SPEED:
        return integ
    error = dp[P_OMEGA_REF] - omega_mid
    u = dp[P_KP] * error + integ + 0.5 * h * dp[P_KI] * (dp[P_OMEGA_REF] - omega)
    if (u > dp[P_V_MAX] and error > 0.0) or (u < -dp[P_V_MAX] and error < 0.0):
        return integ
    return integ + h * dp[P_KI] * error
