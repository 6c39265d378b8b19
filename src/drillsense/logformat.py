"""``[log]``: how a recorded drill log's columns map onto what the observers read.

A lab's log has its own names and units; this section says which column is the time, the
phase currents and the rotor position, and how to scale each to SI (drillsense's own logs
need none of it: the defaults read them as they are). The position comes from an angle
column, an encoder counter or the three hall states. Where the detector reads a sensor beside
the motor (the axial force sensor, the depth gauge), its column is read too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .motor import trapezoidal
from .params import between, nonnegative, nonnegative_int, one_of, param, positive

POSITIONS = ("angle", "counts", "hall")
DELIMITERS = {",": ",", ";": ";", "tab": "\t", "space": None}
"""``delimiter``'s values and the separator each is (None: runs of blanks)."""
DECIMALS = (".", ",")
HALL_READ_AT = 0.25  # where in its sector a hall code is defined (its centre has a zero)


def nonzero(v) -> str | None:
    ok = isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and v != 0
    return None if ok else "a finite number other than 0"


def _name(v) -> str | None:
    return None if isinstance(v, str) else 'a column name (a string; "" for none)'


@dataclass(frozen=True)
class LogParams:
    """Columns, units and the angle's zero of a recorded log (``drillsense observe``)."""

    t: str = param("t", "-", "column of the time", _name)
    i_a: str = param("i_a", "-", "column of phase a's current", _name)
    i_b: str = param("i_b", "-", "column of phase b's current", _name)
    i_c: str = param("i_c", "-", 'column of phase c\'s current ("": -(i_a + i_b))', _name)
    position: str = param(
        "angle", "-", "rotor position from an angle column, an encoder counter or hall states",
        one_of(*POSITIONS),
    )  # fmt: skip
    theta_m: str = param("theta_m", "-", "column of the rotor angle (position = angle)", _name)
    counts: str = param("counts", "-", "column of the encoder counter (position = counts)", _name)
    counts_per_rev: int = param(
        0, "counts/rev", "encoder counts per revolution (position = counts)", nonnegative_int
    )
    hall_a: str = param("hall_a", "-", "column of hall sensor a, 0 or 1 (position = hall)", _name)
    hall_b: str = param("hall_b", "-", "column of hall sensor b (position = hall)", _name)
    hall_c: str = param("hall_c", "-", "column of hall sensor c (position = hall)", _name)
    time_scale: float = param(1.0, "s/unit", "the time column's unit in s (1e-3: ms)", positive)
    current_scale: float = param(1.0, "A/unit", "the currents' unit in A (1e-3: mA)", positive)
    angle_scale: float = param(
        1.0, "rad/unit", "the angle column's unit in rad (0.0174533: degrees; negative: an angle "
        "or an encoder counter that counts backward as the rotor turns forward, the sign "
        "applied to the counts too)", nonzero,
    )  # fmt: skip
    offset_deg: float = param(
        0.0, "deg", "electrical angle of the log's angle zero in the model's frame",
        between(-360.0, 360.0),
    )  # fmt: skip
    estimate_offset: bool = param(
        False, "-", "estimate offset_deg from the log (the angle where the currents make the "
        "most torque)", lambda v: None if isinstance(v, bool) else "true or false",
    )  # fmt: skip
    max_gap_s: float = param(
        0.0, "s", "a gap in time longer than this is a gap (log.after_gap; 0: 1.5 sample "
        "periods)", nonnegative,
    )  # fmt: skip
    after_gap: str = param(
        "carry", "-", "after a gap: carry (the observer and the detector go on where they were, "
        "the detector in its layer, unless the breakthrough was read or the speed changed) or "
        "restart (both start again, as for a new drilling)",
        one_of("carry", "restart"),
    )  # fmt: skip
    thrust: str = param(
        "thrust_sensor", "-", 'column of the axial force sensor\'s reading (detector.signal = '
        '"thrust")', _name,
    )  # fmt: skip
    thrust_scale: float = param(
        1.0, "N/unit", "the force sensor's unit in N (negative: a sensor that reads a push as "
        "negative)", nonzero,
    )  # fmt: skip
    gauge: str = param(
        "depth_gauge", "-", "column of the depth gauge's reading (where it reads the exit: "
        "sensors.depth_hz > 0 under a hand)", _name,
    )  # fmt: skip
    delimiter: str = param(
        "auto", "-", "CSV: the cells' separator: ',', ';', 'tab', 'space' (runs of blanks) or "
        "auto (the header's: the one of , ; and tab it holds most of)",
        one_of("auto", *DELIMITERS),
    )  # fmt: skip
    decimal: str = param(
        ".", "-", "CSV: the decimal mark, '.' or ',' (a spreadsheet's in many locales; a comma "
        "needs another delimiter)", one_of(*DECIMALS),
    )  # fmt: skip
    gauge_scale: float = param(
        1.0, "m/unit", "the depth gauge's unit in m (1e-3: mm; negative: a gauge that counts "
        "down as the bit advances)", nonzero,
    )  # fmt: skip


def radians_per_count(log: LogParams) -> float:
    """An encoder counter's step in rad of the rotor: a turn over ``counts_per_rev``, signed
    as ``angle_scale`` (a counter that counts down as the rotor turns forward)."""
    return math.copysign(2.0 * math.pi, log.angle_scale) / log.counts_per_rev


def hall_code(a, b, c):
    """The hall states (0 or 1, scalars or arrays) as one code, a b c as bits."""
    return (np.round(a).astype(int) << 2) | (np.round(b).astype(int) << 1) | np.round(c).astype(int)


def hall_by_code() -> list[int]:
    """Each hall code's sector (:func:`hall_table`), by code 0-7; -1 for 000 and 111, no
    sector (a sensor fault)."""
    table = hall_table()
    return [table.get(code, -1) for code in range(8)]


def hall_sectors(a, b, c) -> np.ndarray:
    """Each sample's sector from its hall states (arrays of 0 and 1); -1 where none."""
    return np.array(hall_by_code())[hall_code(a, b, c)]


def hall_table() -> dict[int, int]:
    """Hall code (a b c as bits) of each sector: sensor x reads 1 while phase x's back-EMF
    shape is positive, a quarter into the sector (at its centre one shape crosses zero)."""
    table = {}
    for k in range(6):
        th = (k + HALL_READ_AT) * math.pi / 3.0
        bits = [trapezoidal(th - s) > 0 for s in (0.0, 2 * math.pi / 3, 4 * math.pi / 3)]
        table[(bits[0] << 2) | (bits[1] << 1) | bits[2]] = k
    return table
