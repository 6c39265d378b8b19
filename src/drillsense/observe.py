"""``drillsense observe``: the scenario's observer and detector over a recorded log.

The log is read and checked (:mod:`.io.recorded`), the electrical angle's offset taken from
``log.offset_deg`` or estimated, and the observer run at the log's own sample rate, with
the readings of the sensors beside the motor that its detector reads (``log.thrust``,
``log.gauge``); over a gap it carries on where it was, its detector in its layer
(``log.after_gap = "carry"``), unless its drilling was through or the rotor's speed changed
in the gap, or starts again (``"restart"``); each gap in ``metrics.json`` says which and why.
A stretch that starts in a spin-up (the drill started within the log) arms its detector once
the rotor is at speed.
When the log carries truth (``depth`` and the scenario's layers, or the scenario's
``tissue.t``), the events are scored as a simulation's are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit

from . import drive
from .drilling.outcome import outcome
from .io.recorded import LOG_KEYS, SPEED_LAG, LogError, RecordedLog, read_log
from .metrics import detection_metrics
from .motor import electrical_torque, emf_shapes
from .scenario import Scenario
from .streaming import StreamingObserver

OFFSET_GRID_DEG = 1.0  # the zero's estimate is searched on this grid (electrical degrees)
RATE_SPAN = 100.0  # a log sampled 100 times faster or slower than the drive: a unit slip
START_MATCH = 0.01  # a log's first speed within this of the scenario's start is that start
SPIN_UP = 0.9  # a stretch that starts below this share of the drive's speed spins up
SPIN_LAG = 10  # samples over which a spin-up's speed is read
HALL_SPEED_ROWS = 10  # the fewest rows after a gap whose hall angle gives a speed to judge
SPEED_CHANGE = 0.25  # a speed after a gap this far from the carried one: the observer restarts


@dataclass
class Observed:
    """The estimates of a recorded log, its events and its metrics."""

    t: np.ndarray
    columns: dict[str, np.ndarray]
    events: list[dict]
    metrics: dict[str, Any] = field(default_factory=dict)
    sensed: dict[str, np.ndarray] = field(default_factory=dict)
    """The readings of the sensors beside the motor the detector read (``thrust`` in N,
    ``depth`` in m), at every sample of ``t``."""


def estimate_offset(log: RecordedLog, k_e: float, pole_pairs: int) -> float:
    """The electrical angle (deg) to add to (P/2) theta_m so that the measured currents make
    the most mean torque in the direction of rotation: a six-step drive's currents follow its
    hall sectors, so eq 14's shapes line up with them best near the right zero. Measured on
    paper-torque's log with a 40 degree zero: 37 (the freewheeling open phase biases it)."""
    step = max(1, len(log.t) // 20000)
    th, ia, ib, ic = (np.ascontiguousarray(x[::step]) for x in
                      (log.theta_m, log.i_a, log.i_b, log.i_c))  # fmt: skip
    direction = math.copysign(1.0, log.theta_m[-1] - log.theta_m[0])
    grid = np.arange(0.0, 360.0, OFFSET_GRID_DEG)
    torque = [_mean_torque(th, ia, ib, ic, k_e, float(pole_pairs), math.radians(d)) for d in grid]
    best = float(grid[int(np.argmax(direction * np.array(torque)))])
    return best if best <= 180.0 else best - 360.0


@njit(cache=True)
def _mean_torque(th, ia, ib, ic, k_e, pp, offset):
    total = 0.0
    for k in range(len(th)):
        fa, fb, fc = emf_shapes(pp * th[k] + offset)
        total += electrical_torque(k_e, fa, fb, fc, ia[k], ib[k], ic[k])
    return total / max(1, len(th))


def observe_log(path: str | Path, sc: Scenario) -> Observed:
    """Run the scenario's observer and detector over the log at ``path``."""
    m = sc.motor
    top = sc.drive.v_dc / m.k_e
    probe = StreamingObserver(sc)  # refuses what the scenario cannot run, says what it reads
    log = read_log(Path(path), sc.log, m.pole_pairs, top, probe.needs)
    rate, control = 1.0 / log.h, sc.drive.control_hz
    if not control / RATE_SPAN <= rate <= control * RATE_SPAN:
        raise LogError(
            f"log: {rate:.4g} samples/s against a drive controlled at {control:g} Hz: time "
            "in ms or us read as s? set log.time_scale (0.001 for ms), or drive.control_hz"
        )
    offset_deg = estimate_offset(log, m.k_e, m.pole_pairs) if sc.log.estimate_offset \
        else sc.log.offset_deg  # fmt: skip
    starts = [0] + [int(np.searchsorted(log.t, g["t"])) + 1 for g in log.gaps] + [len(log.t)]
    parts, events, n_events, spin_ups = [], [], 0, []
    obs = None
    # the observer's speed after the last stretch long enough to read one: a few hall rows
    # between gaps disturb its filtered speed (a second review: 566 rad/s against 1000)
    judged_at = None
    for n_gap, (a, b) in enumerate(zip(starts[:-1], starts[1:], strict=True)):
        seg = slice(a, b)
        th = log.theta_m[seg]
        lag = min(SPEED_LAG, b - a - 1)  # a quantised (hall) angle needs many samples
        # a stretch of one sample has no speed to judge (a review: one row between two gaps
        # read as the rotor at rest, restarting the observer twice, a false cortex entry)
        omega0 = (th[lag] - th[0]) / (lag * log.h) if lag > 0 else None
        if sc.log.position == "hall" and lag < HALL_SPEED_ROWS:  # a sector's steps, few rows
            omega0 = None  # read no speed (a second review: 2-4 rows restarted at 524 rad/s)
        readable = omega0 is not None
        if obs is not None:
            gap = log.gaps[n_gap - 1]
            why = _restart_why(sc, obs, omega0, judged_at)
            gap["after"] = "restarted" if why else "carried"
            if why:
                gap["why"] = why
            else:  # on where it was, its layer kept
                obs.bridge(gap["length_s"] - log.h, float(th[0]))
        if obs is None or why:
            if omega0 is None:
                omega0 = 0.0 if obs is None else obs.omega
            start = drive.initial_speed(sc.drive, m.k_e, sc.sim.start)
            if a == 0 and abs(omega0 - start) <= START_MATCH * max(abs(start), 1e-9):
                omega0 = start  # the log starts where the scenario does: take its exact speed
            armed = _armed_after_spin_up(sc, log.t[seg], th)
            if armed is not None:
                spin_ups.append(armed)
            at = sc if armed is None else replace(
                sc, detector=replace(sc.detector, arm_s=armed["detector_from_t"]))  # fmt: skip
            obs = StreamingObserver(at, math.radians(offset_deg), omega0, float(th[0]), log.h)
        sensed = {name: x[seg] for name, x in log.sensed.items()}
        cols, ev, n = obs.run(log.t[seg], log.i_a[seg], log.i_b[seg], th, log.i_c[seg], **sensed)
        if readable:
            judged_at = obs.omega
        parts.append(cols)
        events += ev
        n_events += n
    columns = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    metrics: dict[str, Any] = {
        "log": {"samples": len(log.t), "rate_hz": 1.0 / log.h, "offset_deg": offset_deg,
                "offset_estimated": sc.log.estimate_offset, "gaps": log.gaps,
                "sensors": {LOG_KEYS[name]: {"rows_held": log.held.get(name, 0)}
                            for name in log.sensed}, "spin_ups": spin_ups,
                "unread_tail": log.unread_tail},
        "events": len(events),
        "events_not_kept": max(0, n_events - len(events)),
    }  # fmt: skip
    metrics["detection"], metrics["truth"] = _scored(sc, log, events)
    metrics["warnings"] = _warnings(sc, log, columns, metrics["truth"])
    return Observed(log.t, columns, events, metrics, dict(log.sensed))


def _armed_after_spin_up(sc: Scenario, t: np.ndarray, theta: np.ndarray) -> dict | None:
    """Where a stretch starts in a spin-up (the rotor below SPIN_UP of the drive's speed: a
    drill started within the log), when its detector may start: ``detector.hold_s`` after
    the rotor first turns at SPIN_UP of that speed, or at ``detector.arm_s`` if later. Sampled
    at a log's rate the observer cannot follow a spin-up of some 50 ms, and its estimate's
    transient read as a cortex (a 1 ms log of femur-human-robot from rest: a false entry at
    19 ms, and no event after it). None where the stretch starts at speed."""
    target = abs(drive.initial_speed(sc.drive, sc.motor.k_e, "steady"))
    lag = min(SPIN_LAG, len(t) - 1)
    if target == 0.0 or lag < 1:
        return None
    speed = np.abs(theta[lag:] - theta[:-lag]) / (t[lag:] - t[:-lag])
    if speed[0] >= SPIN_UP * target:
        return None
    up = np.nonzero(speed >= SPIN_UP * target)[0]
    t_up = float(t[up[0] + lag]) if len(up) else float(t[-1])
    return {"t": float(t[0]), "at_speed_t": t_up,
            "detector_from_t": max(sc.detector.arm_s, t_up + sc.detector.hold_s)}  # fmt: skip


def _restart_why(sc: Scenario, obs: StreamingObserver, omega: float | None,
                 before: float | None = None) -> str | None:  # fmt: skip
    """Why the observer starts again after a gap rather than carrying on (None: it carries
    on): asked to, or what it carried no longer holds: its drilling is through (another hole
    may follow) or the rotor turns at another speed (the drill stopped or was set anew)."""
    if sc.log.after_gap == "restart":
        return 'log.after_gap = "restart"'
    if obs.done:
        return "the breakthrough was read before the gap (another hole may follow)"
    before = obs.omega if before is None else before  # the last speed read (see observe_log)
    if omega is not None and abs(omega - before) > SPEED_CHANGE * abs(before):
        return (f"the rotor turns at {omega:.4g} rad/s after the gap against {before:.4g} "
                f"before it (more than {SPEED_CHANGE:.0%} apart)")  # fmt: skip
    return None


HALL_SECTORS_MAX = 0.5  # hall sectors a sample above which a log is warned of: two samples a
# sector at least, to time its edges (a session's note: 0.7-0.9 gave false events in silence)
SPEED_OFF = 1.5  # a log turning this many times faster or slower than the drive's reference
_ANGLE_WHY = ("the other way round (negate the angle: log.angle_scale < 0), an encoder's counts "
              "per turn (log.counts_per_rev), or another drive (set drive.speed_ref_rpm to the "
              "bench's)")  # fmt: skip
# a review: hall states sampled at nearly 4 sectors a sample read as -5001 rpm, and the
# advice was the angle's sign, which hall states do not read
_HALL_WHY = ("hall states sampled too slowly (more than 2 sectors a sample read the other way "
             "round: sample faster, or log.position = \"counts\"), the hall wires in another "
             "order (log.hall_a, log.hall_b, log.hall_c), or another drive (set "
             "drive.speed_ref_rpm to the bench's)")  # fmt: skip


HALL_BLOCK = 50  # samples a block over which the hall states' rate is read


def _sectors_a_sample(log: RecordedLog, pole_pairs: int) -> float:
    """The hall sectors the rotor moves a sample while it turns: the median over blocks of
    :data:`HALL_BLOCK` samples that moved, either way (a review: a mean over the whole log was
    diluted by the rotor at rest and by a reversal), from the states' angle (the observer's
    speed is itself off where they are sampled too slowly: 1252 rpm read for 1000)."""
    step = np.abs(np.diff(log.theta_m))
    step[np.searchsorted(log.t, [g["t"] for g in log.gaps])] = 0.0  # across a gap: no move
    blocks = np.add.reduceat(step, np.arange(0, len(step), HALL_BLOCK)) if len(step) else step
    moved = blocks[blocks > 0.0] / HALL_BLOCK
    return float(np.median(moved)) * pole_pairs / (math.pi / 3.0) if len(moved) else 0.0


def _warnings(sc: Scenario, log: RecordedLog, columns: dict, truth: str | None) -> list[str]:
    """What a lab's log may have wrong that reads without an error (a review: a negated angle,
    swapped phases or an encoder's quadrature missed gave no event and no word)."""
    out = []
    omega, T_e = columns["omega"], columns["T_e"]
    speed = float(np.median(omega))
    ref = sc.drive.speed_ref_rpm * math.pi / 30.0
    if sc.drive.mode == "speed" and ref and not 1 / SPEED_OFF <= speed / ref <= SPEED_OFF:
        out.append(
            f"the log's rotor turns at {speed * 30 / math.pi:.4g} rpm (median) against "
            f"drive.speed_ref_rpm = {sc.drive.speed_ref_rpm:g}: "
            + (_HALL_WHY if sc.log.position == "hall" else _ANGLE_WHY)
        )
    sectors = _sectors_a_sample(log, sc.motor.pole_pairs) if sc.log.position == "hall" else 0.0
    if sectors > HALL_SECTORS_MAX:
        out.append(
            f"the hall states change {sectors:.2g} sectors a sample as the rotor turns: the angle "
            "between edges is timed from too few samples, and the events may be false "
            "(paper-torque's hall log gave its four events at 0.6 a sample, two false ones "
            "at 0.7 and six at 0.8); allowed without this warning: at most "
            f'{HALL_SECTORS_MAX:g} (sample faster, or log.position = "counts")'
        )
    if float(np.mean(T_e * omega)) < 0.0:
        out.append(
            "the electrical torque the currents give brakes the rotor on average (mean T_e "
            "omega < 0), where a drill drives it: the phases swapped or out of order "
            "(log.i_a, log.i_b, log.i_c), or the electrical zero wrong (log.offset_deg, "
            "log.estimate_offset)"
        )
    t0, t_end = float(log.t[0]), float(log.t[-1])
    if sc.tissue.t and truth is None and "depth" not in log.truth:
        out.append(f"the log's time ({t0:.10g}-{t_end:.10g} s) holds none of the scenario's "
                   f"tissue.t ({min(sc.tissue.t):g}-{max(sc.tissue.t):g} s): nothing scored (a "
                   "clock's time? the events are in events.json)")  # fmt: skip
    if truth is not None and truth.endswith(f"({NOT_THE_LOGS})"):
        out.append(f"the scenario's tissue.t ({', '.join(f'{x:g}' for x in sc.tissue.t)} s) "
                   "do not fall at the steps of the log's T_L: the events are scored against "
                   "the log's T_L")  # fmt: skip
    lab = "T_L" not in log.truth  # a log of drillsense's own carries its truth
    if lab and truth is not None and truth.startswith("the scenario's tissue.t"):
        out.append(f"the events are scored against {truth}: the latencies mean nothing for "
                   "a lab's log unless its transitions fell at those times")  # fmt: skip
    return out


def _scored(sc: Scenario, log: RecordedLog, events: list[dict]) -> tuple[dict | None, str | None]:
    """Latency against the truth the log carries, as in a simulation, and what that truth
    is (``metrics["truth"]``); (None, None) without truth."""
    if "depth" in log.truth and sc.layers:
        depth = log.truth["depth"]
        return outcome(sc, log.t, depth, events, float(np.max(depth)), None), \
            "the log's depth column and the scenario's layers"  # fmt: skip
    t0, t_end = float(log.t[0]), float(log.t[-1])
    # only the scenario's times within the log's (a review: a log stamped with a clock's
    # seconds was scored against 0.5-4 s, latencies of 1.7e12 ms, and no word)
    pairs = [(t, k) for t, k in zip(sc.tissue.t, sc.tissue.kind, strict=True) if t0 <= t < t_end]
    logged = []
    if "T_L" in log.truth:
        logged = transitions_of_load(log.t, log.truth["T_L"], sc.detector.cortices)
    if pairs and _steps_at(pairs, logged, log.t):
        source = "the scenario's tissue.t (a simulation's times, not the log's)"
        left = len(sc.tissue.t) - len(pairs)
        if left:
            source += f"; {left} of them outside the log's {t0:.10g}-{t_end:.10g} s left out"
    elif logged:
        # the log's own load is its truth where the scenario's times are not the log's (a
        # review: a log starting 2.5 s late was scored at the two tissue.t within it, silently)
        pairs = logged
        source = "the log's T_L column" + (f" ({NOT_THE_LOGS})" if sc.tissue.t else "")
    else:
        return None, None
    return detection_metrics(events, [p[0] for p in pairs], [p[1] for p in pairs],
                             sc.sim.feed_mm_s, t_end), source  # fmt: skip


NOT_THE_LOGS = "the scenario's tissue.t do not fall at its steps"


def _steps_at(pairs: list[tuple], logged: list[tuple], t: np.ndarray) -> bool:
    """Whether each step of the logged load falls at one of the scenario's transitions within
    the log, within two sample periods (a ramp is no step: a transition without one still
    holds, a review found a ramped entry discarding tissue.t and the exit read as the canal)."""
    h = float(np.median(np.diff(t)))
    return all(any(abs(a[0] - b[0]) <= 2.0 * h for a in pairs) for b in logged)


STEP_SHARE = 0.25  # a load step: a change of this share of the load's range within a sample


def transitions_of_load(t: np.ndarray, T_L: np.ndarray, cortices: int) -> list[tuple]:
    """The true transitions of a logged load: each step up enters a cortex; each step down
    leaves one, into cancellous bone until ``cortices`` have been entered, else through."""
    span = float(np.max(T_L) - np.min(T_L))
    if span == 0.0:
        return []
    jumps = np.nonzero(np.abs(np.diff(T_L)) > STEP_SHARE * span)[0]
    out, entered = [], 0
    for k in jumps:
        if T_L[k + 1] > T_L[k]:
            entered += 1
            out.append((float(t[k + 1]), "enter_cortical"))
        else:
            kind = "breakthrough" if entered >= cortices else "enter_cancellous"
            out.append((float(t[k + 1]), kind))
    return out
