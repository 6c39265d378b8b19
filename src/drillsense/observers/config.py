"""The [observer] section: which observer and its settings (all kinds' keys in one table)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..params import nonnegative, one_of, param, positive

KINDS = ("pid", "dob", "eso", "kalman")
ERROR_ANGLES = ("electrical", "mechanical")


def number_or_motor(v: Any) -> str | None:
    if v == "motor" or (isinstance(v, int | float) and not isinstance(v, bool) and v > 0):
        return None
    return 'a number > 0 or "motor" (take the motor\'s value)'


def number_or_motor_nonneg(v: Any) -> str | None:
    if v == "motor" or (isinstance(v, int | float) and not isinstance(v, bool) and v >= 0):
        return None
    return 'a number >= 0 or "motor" (take the motor\'s value)'


def q_order(v: Any) -> str | None:
    ok = isinstance(v, int) and not isinstance(v, bool) and 2 <= v <= 3
    return None if ok else "2 or 3 (Q must have relative degree >= 2)"


@dataclass(frozen=True)
class ObserverParams:
    """Disturbance observer settings. The PID gains default to the paper's Simulink tuning."""

    kind: str = param("pid", "-", "pid (the paper's), dob, eso or kalman", one_of(*KINDS))
    kp: float = param(0.0081, "N*m/rad", "pid: proportional gain", nonnegative)
    ki: float = param(0.0014, "N*m/(rad*s)", "pid: integral gain", nonnegative)
    kd: float = param(0.0044, "N*m*s/rad", "pid: derivative gain", nonnegative)
    N: float = param(
        100.0, "1/s", "pid: derivative filter coefficient (Simulink's default 100)", positive
    )
    error_angle: str = param(
        "electrical",
        "-",
        "pid: unit of the position error, electrical (x P/2) or mechanical radians",
        one_of(*ERROR_ANGLES),
    )
    q_order: int = param(2, "-", "dob: order n of the Q filter (w_c/(s+w_c))^n", q_order)
    cutoff_hz: float = param(
        6.2, "Hz", "dob: cut-off w_c/(2 pi) of the Q filter (6.2: a 4 Hz loop)", positive
    )
    bandwidth_hz: float = param(
        7.9, "Hz", "eso: bandwidth w_o/(2 pi), all poles at -w_o (7.9: a 4 Hz loop)", positive
    )
    process_noise: float = param(
        1.4e-5,
        "(N*m)^2/s",
        "kalman: intensity of the disturbance random walk (1.4e-5: a 3.1 Hz loop at 0.05 A "
        "noise and 4096 counts)",
        positive,
    )
    measurement_noise: float = param(
        0.0,
        "rad^2",
        "kalman: angle variance it assumes; 0 = the quantisation variance (2 pi/counts)^2/12",
        nonnegative,
    )
    current_noise: float = param(
        0.0,
        "A",
        "kalman: current-sensor noise std it assumes; 0 = sensors.current_noise_std (1 mA if 0)",
        nonnegative,
    )
    J_nominal: Any = param("motor", "kg*m^2", "inertia of the nominal model", number_or_motor)
    B_nominal: Any = param(
        "motor", "N*m*s/rad", "viscous friction of the nominal model", number_or_motor_nonneg
    )
    omega_min_rpm: float = param(
        50.0, "rpm", "B_hat = B_n + T_hat/omega_hat is held below this speed", nonnegative
    )
