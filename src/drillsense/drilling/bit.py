"""The bit: a twist drill with a conical point, and how its lips engage the layers.

A lip point at radius r (0 at the tip, R = D/2 at the margin) sits r / tan(kappa) behind the
tip, kappa being half the point angle, so the tip's length is R / tan(kappa) (0.96 mm for a
3.2 mm bit at 118 degrees). With the tip at depth z, the lip cuts layer [a, b) over the radii
(z - b) tan(kappa) .. (z - a) tan(kappa), clipped to [0, R]. A lip's chip load is uniform along
its radius, so a layer's share of the thrust is its radial fraction (r2 - r1) / R and its
share of the torque (a force at each radius times that radius) is (r2^2 - r1^2) / R^2.
Both are continuous in depth. At the far cortex the tip emerges first and the margin last: the
thrust lost grows as the emerged fraction e of the tip, the torque lost as e^2.

Two flutes load the spindle at twice its rotation frequency: the torque and thrust carry a
ripple 1 + a cos(flutes * theta_bit) (``ripple``, an assumed amplitude).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from numba import njit

from ..params import between, nonnegative, param, positive_int


@dataclass(frozen=True)
class BitParams:
    """The twist drill."""

    diameter_mm: float = param(
        3.2, "mm", "bit diameter D (surgical bits: 1-12 mm)", between(0.1, 50.0)
    )
    point_angle_deg: float = param(
        118.0, "deg", "point angle (118: general purpose)", between(60, 179)
    )
    flutes: int = param(2, "-", "flutes (cutting lips)", positive_int)
    ripple: float = param(
        0.15,
        "-",
        "amplitude of the torque and thrust ripple at flutes x the rotation frequency "
        "(assumed: chip formation is not smooth)",
        nonnegative,
    )

    @property
    def radius(self) -> float:
        """R in m."""
        return 0.5e-3 * self.diameter_mm

    @property
    def tip_length(self) -> float:
        """The conical point's length R / tan(point_angle / 2), in m."""
        return self.radius / math.tan(math.radians(0.5 * self.point_angle_deg))


@njit(cache=True, inline="always")
def engagement(z: float, top: float, bottom: float, radius: float, tan_half: float):
    """The fractions of the whole lip's thrust and torque that layer [top, bottom) takes with
    the tip at depth z (m): ((r2 - r1) / R, (r2^2 - r1^2) / R^2)."""
    r1 = min(max((z - bottom) * tan_half, 0.0), radius)
    r2 = min(max((z - top) * tan_half, 0.0), radius)
    q1, q2 = r1 / radius, r2 / radius
    return q2 - q1, q2 * q2 - q1 * q1
