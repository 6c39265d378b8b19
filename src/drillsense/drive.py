"""Drive: six-step inverter from a DC bus, hall-sector commutation, PI speed control.

The inverter is modelled from the DC-bus midpoint: the phase commutated high sits at +u/2,
the phase commutated low at -u/2 (u is the commanded line voltage, |u| <= v_dc), and the third
phase is open. An open phase still carrying current conducts through a freewheeling diode and
is clamped to the rail opposite to its current; once the current reaches zero the diode blocks
and the phase floats with no current (see :mod:`drillsense.kernel`).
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
PWM_KINDS = ("averaged", "switching")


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
    control_hz: float = param(20000.0, "Hz", "control and observer sample rate", positive)
    pwm: str = param(
        "averaged", "-", "averaged: duty-cycle mean; switching: bipolar PWM", one_of(*PWM_KINDS)
    )
    pwm_hz: float = param(20000.0, "Hz", "PWM carrier frequency (switching PWM)", positive)

    @property
    def speed_ref(self) -> float:
        """Speed reference in rad/s."""
        return self.speed_ref_rpm * 2.0 * math.pi / 60.0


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
