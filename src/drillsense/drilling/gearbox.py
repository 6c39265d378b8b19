"""The gearbox between the motor and the bit, and the inertia it carries.

The bit turns at omega / ratio; a torque T_bit at the bit loads the motor with
T_bit / (ratio * efficiency). The bit and chuck's inertia is seen at the motor divided by
ratio^2.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..params import between, nonnegative, param


@dataclass(frozen=True)
class GearboxParams:
    """Gearbox, bit and chuck (ratio 1, no loss: the paper's direct drive)."""

    ratio: float = param(
        1.0, "-", "motor speed over bit speed (drills: about 1-20)", between(0.1, 1000.0)
    )
    efficiency: float = param(
        1.0, "-", "power at the bit over power into the gearbox", between(0.05, 1.0)
    )
    inertia: float = param(
        0.0, "kg*m^2", "bit, chuck and output shaft, at the bit (added to motor.J / ratio^2)",
        nonnegative,
    )  # fmt: skip
