"""The [observer] section: which observer and its settings."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..params import nonnegative, one_of, param, positive

ERROR_ANGLES = ("electrical", "mechanical")


def number_or_motor(v: Any) -> str | None:
    if v == "motor" or (isinstance(v, int | float) and not isinstance(v, bool) and v >= 0):
        return None
    return 'a number >= 0 or "motor" (take the motor\'s value)'


@dataclass(frozen=True)
class ObserverParams:
    """Disturbance observer settings. Gains default to the paper's Simulink-tuned PID."""

    kind: str = param("pid", "-", "observer: pid (the paper's)", one_of("pid"))
    kp: float = param(0.0081, "N*m/rad", "PID proportional gain", nonnegative)
    ki: float = param(0.0014, "N*m/(rad*s)", "PID integral gain", nonnegative)
    kd: float = param(0.0044, "N*m*s/rad", "PID derivative gain", nonnegative)
    N: float = param(
        100.0, "1/s", "derivative filter coefficient (Simulink's default 100)", positive
    )
    error_angle: str = param(
        "electrical",
        "-",
        "unit of the position error: electrical (x P/2) or mechanical radians",
        one_of(*ERROR_ANGLES),
    )
    J_nominal: Any = param("motor", "kg*m^2", "inertia of the nominal model", number_or_motor)
    B_nominal: Any = param(
        "motor", "N*m*s/rad", "viscous friction of the nominal model", number_or_motor
    )
    omega_min_rpm: float = param(
        50.0, "rpm", "B_hat = B_n + T_hat/omega is held below this speed", nonnegative
    )
