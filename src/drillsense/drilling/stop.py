"""What the drill does when the detector sees the far cortex give way.

``brake``: the drive shorts the motor's windings (it applies zero line voltage): the motor's
own EMF drives a braking current, and the drive and bit stop with the time constant
J 2R / k_e^2 (1.6 ms for the default drill, 1.5 ms with its inductance; the current peaks
below the EMF over 2R, which bounds it), while a robot holds its position. ``retract``: a
robot backs the bit out at ``retract_mm_s``, the motor still turning. ``none``: nothing (a
hand-held drill without the feature). The stop takes effect ``delay_ms`` after the
detector's breakthrough event, or after the tip reaches ``at_depth_mm`` (a depth stop, as a
drill's depth gauge; also the way to test the stop itself).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..params import nonnegative, one_of, param, positive_at_most

ACTIONS = ("none", "brake", "retract")
ACTION_NONE, ACTION_BRAKE, ACTION_RETRACT = range(3)
RETRACT_MAX_MM_S = 50.0  # a review: 1e6 mm/s interpolated a stop depth of -99.8 mm


@dataclass(frozen=True)
class StopParams:
    """The automatic stop."""

    action: str = param(
        "none", "-", "none, brake (the motor) or retract (a robot)", one_of(*ACTIONS)
    )
    delay_ms: float = param(1.0, "ms", "from the detector's event to the stop", nonnegative)
    retract_mm_s: float = param(
        5.0, "mm/s", "retract speed (action retract)",
        positive_at_most(RETRACT_MAX_MM_S, "a robot's retract speed"),
    )  # fmt: skip
    at_depth_mm: float = param(
        0.0, "mm",
        "also stop (by the action) when the tip reaches this depth (a depth gauge; 0: none)",
        nonnegative,
    )  # fmt: skip
    run_after_ms: float = param(
        300.0, "ms", "the run ends this long after the stop (0: at sim.t_end)", nonnegative
    )
