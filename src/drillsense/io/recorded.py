"""Recorded drill logs in: CSV or Parquet, mapped by ``[log]``, checked before any estimate.

A log is refused with one line when it would give a silently wrong estimate: a missing
column, time that does not increase, NaN or Inf samples, an empty or truncated file, a sample
rate that wanders by more than 1 %, values that look like the wrong unit (currents above what
any drill carries, an angle that turns faster than the drive could). A gap in time longer
than ``log.max_gap_s`` is not an error: the observer carries on over it or restarts after it
(``log.after_gap``), and the gap is listed in ``metrics.json``. A sensor beside the motor may
be written only on its own rows: a blank cell holds the reading above.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..logformat import LogParams, hall_sectors, radians_per_count
from .table import LogError, Table, read_table

MAX_CURRENT_A = 1000.0  # no drill motor's phase carries more: a bigger number is mA
MAX_THRUST_N = 5000.0  # no drill is pushed harder (a hand: 100-200 N): a bigger number is mN
MAX_SPAN_M = 1.0  # the drilling path's limit: a gauge moving further is in mm or um
RATE_TOLERANCE = 0.01  # the sample period may wander by this fraction of its median
SPEED_LAG = 200  # samples over which the angle's speed is read for the unit check


LOG_KEYS = {"thrust": "thrust", "depth": "gauge"}  # each sensor by its log.KEY, for metrics


@dataclass
class RecordedLog:
    """A log in SI units at a uniform rate: time, phase currents, rotor angle, and gaps."""

    t: np.ndarray
    i_a: np.ndarray
    i_b: np.ndarray
    i_c: np.ndarray
    theta_m: np.ndarray
    h: float
    gaps: list[dict] = field(default_factory=list)
    truth: dict[str, np.ndarray] = field(default_factory=dict)
    sensed: dict[str, np.ndarray] = field(default_factory=dict)
    """The readings of the sensors beside the motor that were asked for: ``thrust`` (N),
    ``depth`` (m, the depth gauge's), at every row (a blank cell holds the reading above)."""
    held: dict[str, int] = field(default_factory=dict)
    """Per sensor read, the rows whose cell was blank and held the reading above it."""
    unread_tail: dict | None = None
    """The log's last rows, not read: after a gap a sensor read nothing again to the end
    (``t`` of the first such row, ``rows``, the ``sensors`` without a reading)."""


def _column(cols: dict, key: str, name: str) -> np.ndarray:
    if name not in cols:
        hint = f"set log.{key} to the column that holds it"
        if key == "theta_m" and {"hall_a", "hall_b", "hall_c"} <= set(cols):
            hint = 'the log has hall states: set log.position = "hall"'
        elif key == "theta_m" and "counts" in cols:
            hint = 'the log has encoder counts: set log.position = "counts"'
        elif len(cols) == 1 and any(sep in next(iter(cols)) for sep in ",;\t "):
            hint = (
                "its columns are separated by another mark than log.delimiter = "
                f"'{getattr(cols, 'delimiter', ',')}': set log.delimiter (auto reads it "
                "from the header)"
            )
        raise LogError(f"log: no column '{name}' (log.{key}); the log has: {', '.join(cols)}; "
                       f"{hint}")  # fmt: skip
    _numeric(cols, key, name)
    x = cols[name]
    bad = ~np.isfinite(x)
    if bad.any():
        k = int(np.argmax(bad))
        raise LogError(
            f"log: column '{name}' (log.{key}) has {int(bad.sum())} non-finite or blank "
            f"samples, the first at data row {k + 1}; allowed: finite numbers"
        )
    return x


def _numeric(cols: dict, key: str, name: str) -> None:
    text = getattr(cols, "text", {}).get(name)
    if key.startswith("hall_") and name in getattr(cols, "booleans", ()):
        return  # a Parquet boolean column: a hall state, read as 0 or 1
    if text is not None:
        raise LogError(
            f"log: column '{name}' (log.{key}) holds text, '{text[1]}' at data row "
            f"{text[0] + 1}; allowed: numbers{_text_hint(cols, text)}"
        )


def _text_hint(cols: Table, text: tuple[int, str]) -> str:
    """What a number written as text most likely is: a decimal comma or a thousands
    separator, a point under decimal commas, a units row under the header."""
    cell = text[1].strip()
    if getattr(cols, "decimal", ".") == "," and re.fullmatch(
        r"[+-]?[\d.,]*\d[\d.,]*"
        r"([eE][+-]?\d+)?",
        cell,
    ):
        return (" (under log.decimal = ',' a point is no decimal mark: a thousands separator? "
                "write the numbers without one)")  # fmt: skip
    if re.fullmatch(r"[+-]?\d*,\d+([eE][+-]?\d+)?", cell):
        return (" (a decimal comma: set log.decimal = ','; or a thousands separator: write the "
                "numbers without one)")  # fmt: skip
    if text[0] == 0:
        return " (a units row under the header? delete it: the log.*_scale keys give the units)"
    return ""


def _held(cols: Table, key: str, name: str) -> tuple[np.ndarray, np.ndarray]:
    """A sensor's column, a blank cell holding the reading above it (a sensor slower than the
    log writes a row only at its own samples, as a drive holds its last reading); returns the
    readings and where they were blank. Refused: a blank first row (nothing to hold yet), a NaN
    or Inf reading (a fault, not a missing sample)."""
    if name not in cols:
        return _column(cols, key, name), np.zeros(0, bool)
    _numeric(cols, key, name)
    x = cols[name]
    blank = getattr(cols, "blank", {}).get(name, np.zeros(len(x), bool))
    if blank[0]:
        k = int(np.argmax(~blank)) if (~blank).any() else len(x)
        raise LogError(
            f"log: column '{name}' (log.{key}) is blank from data row 1 to {k}: no reading to "
            "hold; allowed: a reading in the first row (trim the log to start there)"
        )
    bad = ~np.isfinite(x) & ~blank
    if bad.any():
        k = int(np.argmax(bad))
        raise LogError(
            f"log: column '{name}' (log.{key}) has {int(bad.sum())} non-finite readings, the "
            f"first at data row {k + 1} ({x[k]:g}); allowed: finite numbers, or a blank cell "
            "(CSV) or null (Parquet) where the sensor took no sample"
        )
    last = np.maximum.accumulate(np.where(blank, 0, np.arange(len(x))))
    return x[last], blank


HALF_TURN_SHARE = 0.01  # of the sector changes, more than this half a turn: too slow a log


def check_half_turns(sector: np.ndarray, rows: np.ndarray, gaps: np.ndarray | None = None) -> None:
    """Refuse hall states that move half an electrical turn between samples (either way round)
    in more than :data:`HALF_TURN_SHARE` of their changes; ``gaps``: the samples that start a
    stretch after a gap, whose move is none (the share over the whole log, not per stretch: a
    review found one such sample in a short stretch refusing a log)."""
    moves = ((np.diff(sector) + 3) % 6) - 3
    if gaps is not None:
        moves[gaps - 1] = 0
    half = np.nonzero(moves == -3)[0]
    if len(half) > HALF_TURN_SHARE * max(1, int(np.count_nonzero(moves))):
        raise LogError(
            f"log: the hall states move half an electrical turn between samples in {len(half)} "
            f"of {int(np.count_nonzero(moves))} changes (first at data row {rows[half[0] + 1]}):"
            " sampled too slowly to tell which way the rotor turned; allowed: at most 2 "
            'sectors a sample (sample faster, or log.position = "counts")'
        )


def hall_angle(
    t: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray, pole_pairs: int,
    rows: np.ndarray | None = None, check: bool = True,
) -> np.ndarray:  # fmt: skip
    """The rotor angle (rad) from hall states, causally: each code is a sixth of an electrical
    turn; within it the angle runs on from the last edge at the speed of the last two edges
    (held within the sector), as a drive interpolates its halls. ``rows``: each sample's data
    row in the file, for a message (by default 1, 2, ...); ``check``: refuse half-turn moves
    (:func:`check_half_turns`; False where the caller checks the whole log)."""
    rows = np.arange(1, len(t) + 1) if rows is None else rows
    for name, x in (("hall_a", a), ("hall_b", b), ("hall_c", c)):
        if not np.isin(x, (0.0, 1.0)).all():
            k = int(np.argmax(~np.isin(x, (0.0, 1.0))))
            raise LogError(f"log: {name} = {x[k]:g} at data row {rows[k]}; allowed: 0 or 1")
    sector = hall_sectors(a, b, c)
    if (sector < 0).any():
        k = int(np.argmax(sector < 0))
        raise LogError(
            f"log: hall states {a[k]:g}, {b[k]:g}, {c[k]:g} at data row {rows[k]} are no "
            "sector (000 and 111 never occur); allowed: 0 or 1 in a valid code"
        )
    if check:
        check_half_turns(sector, rows)
    moves = ((np.diff(sector) + 3) % 6) - 3
    count = np.concatenate([[0], np.cumsum(moves)]) + sector[0]
    width = math.pi / 3.0 / pole_pairs
    edge_at = np.nonzero(moves)[0] + 1  # rows where a new sector starts
    theta = count * width
    if len(edge_at) < 2:
        return theta
    last = np.searchsorted(edge_at, np.arange(len(t)), side="right") - 1
    ok = last >= 1
    k1 = edge_at[last[ok]]
    k0 = edge_at[last[ok] - 1]
    rate = np.sign(moves[k1 - 1]) * width / (t[k1] - t[k0])
    ahead = np.clip(rate * (t[ok] - t[k1]), -width, width)
    theta = theta.astype(float)
    base = count[ok] * width + np.where(rate < 0, width, 0.0)  # entered from above: its top
    theta[ok] = base + ahead
    # before the second edge there is no speed yet: the first two edges' speed, read back
    # (the one place the angle uses a later sample; it spares the observer a start-up jolt)
    k0, k1 = edge_at[0], edge_at[1]
    rate = np.sign(moves[k1 - 1]) * width / (t[k1] - t[k0])
    early = np.arange(len(t)) < k1
    theta[early] = count[k1] * width + np.where(rate < 0, width, 0.0) + rate * (t[early] - t[k1])
    return theta


MAX_PATH_M = 1.0  # a truth depth spanning more is not in metres (drilling.checks' path)
GAP_PERIODS = 1.5  # a step longer than this many sample periods is a gap (log.max_gap_s = 0)


def read_log(path: Path, log: LogParams, pole_pairs: int, top_speed: float,
             needs: tuple = ()) -> RecordedLog:  # fmt: skip
    """Read and check a log (see the module's docstring); ``top_speed`` (rad/s) is the fastest
    the scenario's drive turns the rotor, to tell an angle in degrees or counts from radians;
    ``needs``: the sensors beside the motor the detector reads (``"thrust"``, ``"depth"``)."""
    cols = read_table(path, log.delimiter, log.decimal)
    _one_column_each(log, needs, cols)
    t = _column(cols, "t", log.t) * log.time_scale
    if len(t) < 3:
        raise LogError(f"log: {len(t)} samples; expected at least 3")
    dt = np.diff(t)
    if (dt <= 0).any():
        k = int(np.argmax(dt <= 0))
        raise LogError(
            f"log: time does not increase at data row {k + 2} ({t[k]:g} then {t[k + 1]:g} "
            "s); allowed: strictly increasing time (a repeated or reordered row, or times printed "
            "with too few digits?)"
        )
    h = float(np.median(dt))
    if log.max_gap_s and log.max_gap_s < h:
        raise LogError(
            f"log: log.max_gap_s = {log.max_gap_s:g} s is below the sample period "
            f"{h:g} s (every step a gap); allowed: 0 ({GAP_PERIODS:g} periods) or >= {h:g}"
        )
    gap_limit = log.max_gap_s or GAP_PERIODS * h
    steady = dt[dt <= gap_limit]
    if np.max(np.abs(steady - h)) > RATE_TOLERANCE * h:
        k = int(np.argmax(np.abs(dt - h) * (dt <= gap_limit)))
        remedy = (f"set log.max_gap_s below {dt[k]:g} s to treat it as a gap" if dt[k] > h
                  else "timestamps that jitter: write the time as t0 + k h")  # fmt: skip
        raise LogError(
            f"log: the sample period wanders: {dt[k]:g} s at data row {k + 2} against a "
            f"median of {h:g} s; allowed: within {RATE_TOLERANCE:.0%} (resample the "
            f"log, or {remedy})"
        )
    # the period as the steady steps' mean, not their median: a clock's absolute seconds
    # (1.7e9 s) step in quanta of 0.24 us, whose median was 0.14 % off (a review)
    h = float(np.mean(steady))
    cur = [_column(cols, k, getattr(log, k)) * log.current_scale for k in ("i_a", "i_b")]
    # no i_c column under the default name: the star sum, as for log.i_c = ""
    star = not log.i_c or (log.i_c == "i_c" and "i_c" not in cols)
    i_c = -(cur[0] + cur[1]) if star else _column(cols, "i_c", log.i_c) * log.current_scale
    peak = max(float(np.max(np.abs(x))) for x in (*cur, i_c))
    if peak > MAX_CURRENT_A:
        raise LogError(
            f"log: phase currents up to {peak:g} A, more than any drill carries: "
            "in mA? allowed: set log.current_scale = 0.001"
        )
    truth = _truth(cols)
    blank: dict[str, np.ndarray] = {}
    sensed = _sensed(cols, log, needs, blank)
    # after a gap a sensor's reading is not known again until its next sample: the rows
    # before it join the gap (a reading from before would read the travel in the gap)
    keep, tail = _kept_after_gaps(t, dt > gap_limit, blank)
    if keep.sum() < 3:
        raise LogError(
            f"log: {int(keep.sum())} samples with every sensor's reading (after a gap, the rows "
            "before a sensor's next reading are not read); expected at least 3"
        )
    t, cur, i_c = t[keep], [x[keep] for x in cur], i_c[keep]
    truth = {k: x[keep] for k, x in truth.items()}
    sensed = {k: x[keep] for k, x in sensed.items()}
    held = {k: int((b & keep).sum()) for k, b in blank.items()}
    rows = np.nonzero(keep)[0]  # the kept rows' places in the log: a row dropped between
    after = np.nonzero(np.diff(t) > gap_limit)[0]  # two kept across a gap waited
    gaps = []
    for k in after:
        gap = {"t": float(t[k]), "length_s": float(t[k + 1] - t[k]), "resumes_t": float(t[k + 1])}
        if rows[k + 1] - rows[k] > 1:
            gap["rows_without_a_reading"] = int(rows[k + 1] - rows[k] - 1)
        gaps.append(gap)
    segments = np.concatenate([[0], after + 1, [len(t)]])
    theta = _position(cols, log, pole_pairs, keep, t, segments)
    speed = _fastest_turn(theta, t, segments, _quantum(log, pole_pairs))
    if speed > 10.0 * top_speed:
        raise LogError(
            f"log: the angle turns at up to {speed:.4g} rad/s, ten times faster than this "
            f"drive can ({top_speed:.4g} rad/s): degrees or counts read as radians? set "
            'log.angle_scale (0.0174533 for degrees) or log.position = "counts"'
        )
    return RecordedLog(t, cur[0], cur[1], i_c, theta, h, gaps, truth, sensed, held, tail)


POSITION_KEYS = {"angle": ("theta_m",), "counts": ("counts",),
                 "hall": ("hall_a", "hall_b", "hall_c")}  # fmt: skip
NEED_KEYS = {"thrust": "thrust", "depth": "gauge"}


def _one_column_each(log: LogParams, needs: tuple, cols: Table) -> None:
    """Refuse two of the log's keys naming one column (a review: log.i_a = "i_b" read phase
    b's current as both phases', every event 70-98 ms late and no word)."""
    keys = ["t", "i_a", "i_b"]
    if log.i_c and not (log.i_c == "i_c" and "i_c" not in cols):  # no i_c: the star sum
        keys.append("i_c")
    keys += [*POSITION_KEYS[log.position], *(NEED_KEYS[n] for n in needs if n in NEED_KEYS)]
    seen: dict[str, str] = {}
    for key in keys:
        name = getattr(log, key)
        if name in seen:
            raise LogError(
                f"log: log.{seen[name]} and log.{key} both name column '{name}'; allowed: "
                "a column of its own for each"
            )
        seen[name] = key


def _fastest_turn(theta: np.ndarray, t: np.ndarray, segments: np.ndarray,
                  quantum: float) -> float:  # fmt: skip
    """The angle's fastest speed (rad/s), each over SPEED_LAG samples (a quantised angle
    steps) or a shorter stretch's own, less one step of its resolution ``quantum``, within
    each stretch between gaps: across one a hall angle starts again at its own sector and a
    counter's wraps are not followed (a review: a hall log with a 50 ms gap was refused as
    degrees read as radians)."""
    fastest = 0.0
    for i, j in zip(segments[:-1], segments[1:], strict=True):
        lag = min(SPEED_LAG, int(j - i) - 1)
        if lag < 1:
            continue
        th, tt = theta[i:j], t[i:j]
        moved = np.maximum(np.abs(th[lag:] - th[:-lag]) - quantum, 0.0)
        fastest = max(fastest, float(np.max(moved / (tt[lag:] - tt[:-lag]))))
    return fastest


def _quantum(log: LogParams, pole_pairs: int) -> float:
    """One step of the angle's resolution (rad): a hall sector, an encoder's count."""
    if log.position == "hall":
        return math.pi / (3 * pole_pairs)
    if log.position == "counts":
        return abs(radians_per_count(log))
    return 0.0


def _truth(cols: Table) -> dict[str, np.ndarray]:
    """The columns of truth a log may carry (a simulation's exported T_L, depth, T_hat),
    checked: numbers, finite, a depth in metres."""
    truth = {k: cols[k] for k in ("T_L", "depth", "T_hat") if k in cols}
    for name, x in truth.items():
        text = getattr(cols, "text", {}).get(name)
        if text is not None:
            raise LogError(
                f"log: column '{name}' (the truth the events are scored against) holds text, "
                f"'{text[1]}' at data row {text[0] + 1}; allowed: numbers, or no such column"
            )
        if not np.isfinite(x).all():
            k = int(np.argmax(~np.isfinite(x)))
            raise LogError(
                f"log: column '{name}' (the truth the events are scored against) has "
                f"{int((~np.isfinite(x)).sum())} non-finite or blank samples, the first at data "
                f"row {k + 1}; allowed: finite numbers, or no such column"
            )
    if "depth" in truth and np.ptp(truth["depth"]) > MAX_PATH_M:  # a review: mm read as m
        raise LogError(
            f"log: column 'depth' (the tip's depth the events are scored against, m) spans "
            f"{np.ptp(truth['depth']):g}, beyond any drilling: in mm? allowed: the depth in m "
            "(divide the column by 1000), or no such column"
        )
    return truth


def _kept_after_gaps(t: np.ndarray, gap: np.ndarray, blank: dict[str, np.ndarray]
                     ) -> tuple[np.ndarray, dict | None]:  # fmt: skip
    """The rows read: after each gap (``gap``: the steps longer than a gap), a sensor's rows
    wait for its next reading. A sensor that reads nothing again to the end leaves the rest
    unread: returned as the tail (from when, how many rows, which sensors)."""
    keep = np.ones(len(t), bool)
    for k in np.nonzero(gap)[0] + 1:
        # each sensor's first reading from the gap on: the rows wait for the last of them (a
        # second review: they waited for a row where all read at once, which two sensors at
        # their own rows never give)
        never = [LOG_KEYS[n] for n, b in blank.items() if b[k:].all()]
        if never:
            keep[k:] = False
            return keep, {"t": float(t[k]), "rows": len(t) - int(k), "sensors": never}
        wait = max((int(np.argmax(~b[k:])) for b in blank.values()), default=0)
        keep[k : k + wait] = False
    return keep, None


def _sensed(cols: Table, log: LogParams, needs: tuple, blank: dict[str, np.ndarray]
            ) -> dict[str, np.ndarray]:  # fmt: skip
    """The sensors' readings the detector reads, in N and m, checked for their unit, each
    blank cell holding the reading above it (the blank rows of each into ``blank``)."""
    out = {}
    if "thrust" in needs:
        x, blank["thrust"] = _held(cols, "thrust", log.thrust)
        x = x * log.thrust_scale
        if np.max(np.abs(x)) > MAX_THRUST_N:
            raise LogError(
                f"log: a thrust of {np.max(np.abs(x)):g} N (log.{_key(log, 'thrust')}), more "
                f"than any drill is pushed with: in mN? allowed: |thrust| <= {MAX_THRUST_N:g} N; "
                "set log.thrust_scale (0.001 for mN)"
            )
        if np.median(x) < 0.0 and -np.min(x) > np.max(x):
            raise LogError(
                f"log: the thrust (log.{_key(log, 'thrust')}) is mostly negative, down to "
                f"{np.min(x):g} N: a sensor that reads a push as negative? allowed: a push read "
                "as positive; set log.thrust_scale negative (-1)"
            )
        out["thrust"] = x
    if "depth" in needs:
        x, blank["depth"] = _held(cols, "gauge", log.gauge)
        x = x * log.gauge_scale
        span = float(np.max(x) - np.min(x))
        if span > MAX_SPAN_M:
            raise LogError(
                f"log: the depth gauge (log.{_key(log, 'gauge')}) moves {span:g} m, beyond any "
                f"drilling path: in mm? allowed: a span <= {MAX_SPAN_M:g} m; set "
                "log.gauge_scale (0.001 for mm)"
            )
        if x[0] - np.min(x) > np.max(x) - x[0]:
            raise LogError(
                f"log: the depth gauge (log.{_key(log, 'gauge')}) goes further up than down "
                f"from its first reading ({x[0]:g} m): a gauge that counts down as the bit "
                "advances? allowed: a depth growing into the bone; set log.gauge_scale negative"
            )
        out["depth"] = x
    return out


def _key(log: LogParams, key: str) -> str:
    """The log's key and the column it names, for a message."""
    return f"{key} = '{getattr(log, key)}'"


def _position(cols: dict, log: LogParams, pole_pairs: int, keep: np.ndarray, t: np.ndarray,
              segments: np.ndarray) -> np.ndarray:  # fmt: skip
    """The rotor angle at the kept rows (time ``t``); hall states are read over each stretch
    between gaps (``segments``: their first rows, and the end) from its own edges."""
    # each kept row's data row in the file, for a message (a review: rows were counted from
    # the last gap, or among the kept rows only)
    rows = np.nonzero(keep)[0] + 1
    if log.position == "hall":
        a, b, c = (_column(cols, k, getattr(log, k))[keep] for k in ("hall_a", "hall_b",
                                                                     "hall_c"))  # fmt: skip
        parts = [hall_angle(t[i:j], a[i:j], b[i:j], c[i:j], pole_pairs, rows[i:j], False)
                 for i, j in zip(segments[:-1], segments[1:], strict=True)]  # fmt: skip
        check_half_turns(hall_sectors(a, b, c), rows, segments[1:-1])
        return np.concatenate(parts)
    if log.position == "counts":
        if log.counts_per_rev <= 0:
            raise LogError('log: position = "counts" needs log.counts_per_rev > 0')
        counts = _column(cols, "counts", log.counts)[keep]
        turns = _unwrapped_counts(counts, log.counts_per_rev, segments, rows)
        return turns * radians_per_count(log)
    theta = _column(cols, "theta_m", log.theta_m)[keep] * log.angle_scale
    return np.unwrap(theta)  # an angle that wraps at 2 pi is one that turns on


def _unwrapped_counts(counts: np.ndarray, per_rev: int, segments: np.ndarray,
                      rows: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
    """An encoder's counts carried over the wraps of its counter (a review: counts modulo a
    turn, or a 16-bit timer's register, read as turns backwards in one sample, and every
    event false). A step of more than half a turn in one sample within a stretch between
    gaps is a wrap; each wrap's period is its step less the steps beside it (a second review:
    one step for the whole log misread a spin-up, a reversal and a slowing drill), taken as a
    turn or a register's 2^k where it is that to 1 %, and wraps that disagree are refused."""
    c = np.asarray(counts, float)
    rows = np.arange(1, len(c) + 1) if rows is None else rows  # each count's data row
    d = np.diff(c)
    inside = np.ones(len(d), bool)
    inside[np.asarray(segments[1:-1], int) - 1] = False  # across a gap the rotor turned unseen
    big = inside & (np.abs(d) > per_rev / 2)
    if not big.any():
        return c
    where = np.nonzero(big)[0]
    periods = np.array([abs(d[i] - _beside(d, big, i)) for i in where])
    period = _snapped(float(np.median(periods)), per_rev)
    k = int(np.argmax(np.abs(periods - period)))
    if abs(periods[k] - period) > max(2.0, 0.01 * period):
        at = int(where[k]) + 1
        raise LogError(
            f"log: the counts jump by {d[where[k]]:g} at data row {rows[at]} (from "
            f"{c[at - 1]:g} to {c[at]:g}), more than half of log.counts_per_rev = {per_rev} "
            f"in one sample, and unlike the counter's other wraps (by {period:g}); allowed: "
            'counts that wrap at one period, or an angle column (log.position = "angle")'
        )
    step = np.where(big, d - np.sign(d) * period, d)  # each wrap's step as the rotor turned
    return np.concatenate([c[:1], c[0] + np.cumsum(step)])


def _beside(d: np.ndarray, big: np.ndarray, i: int) -> float:
    """The mean of the nearest ordinary steps before and after step i (the rotor's own)."""
    before = next((d[j] for j in range(i - 1, -1, -1) if not big[j]), None)
    after = next((d[j] for j in range(i + 1, len(d)) if not big[j]), None)
    near = [x for x in (before, after) if x is not None]
    return float(np.mean(near)) if near else 0.0


def _snapped(period: float, per_rev: int) -> float:
    """A counter's period taken as a turn or the nearest 2^k where it is that to 1 %."""
    for exact in (float(per_rev), float(2 ** round(math.log2(max(period, 1.0))))):
        if abs(period - exact) <= 0.01 * exact:
            return exact
    return float(round(period))
