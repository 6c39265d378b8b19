"""Online tissue-change detection on the disturbance estimate (or a force sensor).

Both kinds keep a baseline, the level of the current tissue layer, followed by an exponential
average (``baseline_tau_s``) while the signal stays near it, and read a departure from it as
a transition: upward, the bit enters cortical bone; downward, it leaves a cortex, into
cancellous bone while fewer than ``cortices`` cortices have been entered, else through the far
cortex (breakthrough).

* ``level`` (the paper's scale): a departure beyond a fixed ``threshold`` (N*m or N*m*s/rad)
  is an event; after it the detector emits nothing for ``hold_s``, tracking the signal as its
  new baseline. It suits the paper's 2 N*m steps, not a real drill's 10 mN*m.
* ``cusum`` (real drilling, the default): the deviation is relative to the layer's own level,
  d = (x - base) / max(|base|, floor), and a cumulative sum in time of what exceeds the
  ``drift`` band, U = max(0, U + (d - drift) dt) for a rise and D = max(0, D + (-d - drift) dt)
  for a drop, makes an event when it passes ``alarm_s``. A short dip of the bone's strength
  does not accumulate; the far cortex's exit does (under a robot's feed the torque lost grows
  as the square of the emerged fraction of the tip, the thrust lost as that fraction). It
  counts the layers: out of a cortex only a rise is a transition (a drop re-baselines), in a
  cortex only a drop, so that a hard spot of bone is not a new cortex. A drop out of a cortex
  that is not the last is the canal's entry, into marrow at 5-10 % of the cortex's level: it
  passes the wider of ``drift`` and ``canal_drift`` (0.3), so that a dip of the near cortex's
  strength is not read as the canal (a dip read so made its recovery the second cortex and the
  real canal the "exit": a false stop); this entry's latency does not set the plunge, the far
  cortex's exit keeps ``drift``. The baseline still follows only within ``drift``: a drop of
  the near cortex between the two bands is held at the level it left (nothing accumulates, the
  baseline waits) until it recovers or deepens into the canal. Under a hand's push
  (``rise``) the feed surges as the far cortex gives way and the torque rises before it
  collapses: in the last cortex a rise beyond ``surge`` is the breakthrough. After an event,
  no event until the signal has stopped moving the event's way for ``hold_s`` (a move back the
  other way is watched at once); after the breakthrough, none at all.

The baseline adapts only while |d| < drift. With ``spread`` > 0 the band in a cortex is the
wider of ``drift`` and ``spread`` standard deviations of d as measured in the cortices so far
(the band stays centred on the baseline; the deviation's mean is removed from its width only,
so a hand's slowly rising push, which d follows with an offset, does not widen it). Measured:
the samples the band holds (a truncated estimate: 1.5 % low at 3 standard deviations, for
white noise) while nothing accumulates and no hold runs, in windows of ``spread_after_s`` on
the clock, the last one or two (``spread_after_s`` to twice it) held back and dropped at an
event, so that a transition's own beginning, up to that long before its event, does not widen
its band; the band widens once ``spread_after_s`` has been counted (so in the first cortex
not before 1-1.5 s after its entry's hold), and carries into the later cortices. The widened band
is the band everywhere in a cortex, the holds included, so it changes a hand's surge path too.
A bone that varies by 15 % gets a band that its dips cross less often, one that varies by 5 %
keeps ``drift``. How to tune it (README, "Detecting a breakthrough"): ``floor`` above soft
tissue's level and well below a cortex's; ``drift`` above the bone's own variation relative
to a baseline that averages over ``baseline_tau_s`` (about 2-2.5 standard deviations, 0.2
for the default 10 %); ``alarm_s`` as short as the noise allows. A smaller drift stops
earlier and stops falsely more often.

**A depth gauge** (``exit = "feed"``, or ``auto`` under a hand with ``sensors.depth_hz`` > 0)
reads the last cortex's exit from the feed instead of the torque: under a held push the feed
rate runs away as the far cortex gives way (the thrust it needs falls with the bone left under
the tip), while the bone's own variation moves it by tens of percent. The rate is the gauge's
mean depth over a window of ``lunge_window_s`` (consecutive windows of detector samples, from
the cortex's entry event) less the window's before, over the window. Its level in the last
cortex: from ``hold_s`` after the entry event, the mean of every rate over the next ``hold_s``
(begun again while it is not above ``lunge_floor_mm_s``: a hand that does not advance), then
their exponential average over ``baseline_tau_s`` of the rates within a factor of
``sqrt(lunge)`` of the level either way (halfway to the lunge, in ratio: neither the exit's own
rise nor a pause moves the level the rise is measured against); rates below that band for
``hold_s`` in a row (a pause, or a level taken while the hand still lunged) start the level
again. A window's rate beyond ``lunge`` times the level is the breakthrough, read once the level
has its start (0.4 s after the entry event, by default); the torque still counts the layers, and
in the last cortex its drop and surge are no exit. So the gauge's exit needs the torque to have
seen the last cortex's entry, and a gauge that stops reading (not modelled: the simulated one
always reads) leaves the exit unseen.

It is causal by construction: the decision at sample t uses only samples up to t. The same
compiled step runs inside the simulation kernel and over a recorded log
(:func:`detect_offline`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .params import between, nonnegative, one_of, param, positive, positive_int

EVENT_KINDS = ("none", "enter_cortical", "enter_cancellous", "breakthrough")
SIGNALS = ("torque", "friction", "thrust")
KINDS = ("level", "cusum")
RISES = ("auto", "breakthrough", "ignore")
EXITS = ("auto", "torque", "feed")

SIGNAL_TORQUE, SIGNAL_FRICTION, SIGNAL_THRUST = range(3)
KIND_LEVEL, KIND_CUSUM = range(2)

# the detector's slots in the kernel's parameter and state vectors
P_THRESHOLD, P_HOLD, P_ALPHA, P_CORTICES, P_ARM, P_SIGNAL = range(6)
P_KIND, P_DRIFT, P_ALARM, P_FLOOR, P_DT, P_RISE, P_SURGE, P_SPREAD, P_SPREAD_AFTER = range(6, 15)
P_CANAL = 15
P_EXIT_FEED, P_LUNGE, P_LUNGE_WINDOW, P_LUNGE_N, P_LUNGE_BETA, P_LUNGE_BAND = range(16, 22)
P_LUNGE_FLOOR, P_LUNGE_HOLD_N = 22, 23
P_SIZE = 24
(S_BASE, S_HOLD_UNTIL, S_N_CORTEX, S_STARTED, S_UP, S_DOWN, S_IN_CORTEX, S_DONE,
 S_DIR, S_N, S_MEAN, S_MEAN2, S_AN, S_A1, S_A2, S_BN, S_B1, S_B2, S_WINDOW) = range(19)  # fmt: skip
# the depth gauge's feed rate: the window's sum and count, the last window's mean (and whether
# there is one), the rate's level, its windows counted, when the last cortex was entered, the
# windows in a row below the level's band
(S_G_SUM, S_G_N, S_G_PREV, S_G_HAVE, S_G_LEVEL, S_G_LN, S_G_IN,
 S_G_LOW) = range(19, 27)  # fmt: skip
S_SIZE = 27


@dataclass(frozen=True)
class DetectorParams:
    """Tissue-change detector on T_hat (torque), B_hat (friction) or a force sensor (thrust)."""

    kind: str = param(
        "cusum", "-",
        "cusum: relative to the layer's level; level: a fixed threshold (the paper's)",
        one_of(*KINDS),
    )  # fmt: skip
    signal: str = param(
        "torque", "-", "watched: torque (T_hat), friction (B_hat) or thrust (force sensor)",
        one_of(*SIGNALS),
    )  # fmt: skip
    threshold: float = param(
        0.4, "N*m or N*m*s/rad", "level: departure from the layer's level that is a transition",
        positive,
    )  # fmt: skip
    drift: float = param(
        0.2, "-", "cusum: relative deviation from the layer's level that is ignored", positive
    )
    canal_drift: float = param(
        0.3, "-",
        "cusum: the band of a drop out of a cortex that is not the last (into the canal), "
        "if wider than drift: the canal's drop is deep, a dip of the cortex is not",
        between(0.01, 0.99),
    )  # fmt: skip
    alarm_s: float = param(
        0.01, "s", "cusum: accumulated relative deviation beyond the drift that is an event",
        positive,
    )  # fmt: skip
    floor: float = param(
        0.005, "N*m, N*m*s/rad or N",
        "cusum: the least level deviations are measured against (above soft tissue's level, "
        "well below a cortex's)",
        positive,
    )  # fmt: skip
    rise: str = param(
        "auto", "-",
        "cusum: a rise in the last cortex is a breakthrough (a hand's feed surging) or ignored; "
        "auto: breakthrough under feed.mode = hand, else ignored", one_of(*RISES),
    )  # fmt: skip
    surge: float = param(
        0.2, "-", "cusum: the relative rise in the last cortex that is its exit (rise)", positive
    )
    spread: float = param(
        0.0, "-",
        "cusum: in a cortex the band widens to this many standard deviations of the relative "
        'deviation measured in the cortices so far (0: drift alone; 3: README, "An adaptive '
        'band")', nonnegative,
    )  # fmt: skip
    spread_after_s: float = param(
        0.5, "s", "cusum: the spread's window: counted cortex before the band widens, and the "
        "last 1-2 windows held back (a transition's own beginning does not widen its band)",
        positive,
    )  # fmt: skip
    hold_s: float = param(
        0.2, "s", "after an event, no new event until the signal has been steady this long "
        "(level: this long after the event)", nonnegative,
    )  # fmt: skip
    baseline_tau_s: float = param(
        1.0, "s", "time constant of the baseline's exponential average", positive
    )
    cortices: int = param(
        2, "-", "cortices on the path (bicortical: 2); the last exit is breakthrough", positive_int
    )
    arm_s: float = param(0.0, "s", "no event before this time (start-up)", nonnegative)
    exit: str = param(
        "auto", "-",
        "cusum: the last cortex's exit read from the torque, or from the feed rate of a depth "
        "gauge (feed: a hand's lunge); auto: feed under feed.mode = hand with "
        "sensors.depth_hz > 0, else torque", one_of(*EXITS),
    )  # fmt: skip
    lunge: float = param(
        4.0, "-", "exit = feed: the feed rate, over its level in the last cortex, that is its "
        "exit", between(1.01, 1e6),
    )  # fmt: skip
    lunge_window_s: float = param(
        0.005, "s", "exit = feed: the window the gauge's depth is averaged over for the feed rate",
        positive,
    )  # fmt: skip
    lunge_floor_mm_s: float = param(
        0.2, "mm/s", "exit = feed: the least feed level a lunge is measured against (a hand "
        "slower than this is not advancing: the level starts again)", positive,
    )  # fmt: skip

    def feed_exit(self, hand: bool, gauge: bool) -> bool:
        """Whether the last cortex's exit is read from a depth gauge's feed rate."""
        return self.kind == "cusum" and (
            self.exit == "feed" or (self.exit == "auto" and hand and gauge)
        )


def gauged(sc) -> bool:
    """Whether scenario ``sc``'s detector reads the last cortex's exit from its depth gauge."""
    return sc.detector.feed_exit(sc.feed.mode == "hand", sc.sensors.depth_hz > 0)


def sensors_read(sc) -> tuple[str, ...]:
    """The sensors beside the motor scenario ``sc``'s detector reads, in the order the
    streaming observer and the C step take them: ``"thrust"`` (the force sensor, for
    ``signal = "thrust"``), ``"depth"`` (the depth gauge, where it reads the exit)."""
    read = {"thrust": sc.detector.signal == "thrust", "depth": gauged(sc)}
    return tuple(name for name, yes in read.items() if yes)


def pack(dp, d: DetectorParams, h: float, hand: bool = False, gauge: bool = False) -> None:
    """Write the detector's parameters into the kernel's block ``dp`` for sample period h
    (``hand``: the feed is a hand's, for ``rise = "auto"``; ``gauge``: a depth gauge is
    fitted, for ``exit = "auto"``)."""
    dp[P_THRESHOLD] = d.threshold
    dp[P_HOLD] = d.hold_s
    dp[P_ALPHA] = 1.0 - math.exp(-h / d.baseline_tau_s)
    dp[P_CORTICES] = d.cortices
    dp[P_ARM] = d.arm_s
    dp[P_SIGNAL] = SIGNALS.index(d.signal)
    dp[P_KIND] = KINDS.index(d.kind)
    dp[P_DRIFT], dp[P_ALARM], dp[P_FLOOR], dp[P_DT] = d.drift, d.alarm_s, d.floor, h
    dp[P_RISE] = d.rise == "breakthrough" or (d.rise == "auto" and hand)
    dp[P_SURGE] = d.surge
    dp[P_SPREAD], dp[P_SPREAD_AFTER] = d.spread, d.spread_after_s
    dp[P_CANAL] = d.canal_drift
    dp[P_EXIT_FEED] = d.feed_exit(hand, gauge)
    dp[P_LUNGE], dp[P_LUNGE_WINDOW] = d.lunge, d.lunge_window_s
    dp[P_LUNGE_N] = max(1, round(d.lunge_window_s / h))
    dp[P_LUNGE_BETA] = 1.0 - math.exp(-d.lunge_window_s / d.baseline_tau_s)
    dp[P_LUNGE_BAND] = math.sqrt(d.lunge)
    dp[P_LUNGE_FLOOR] = 1e-3 * d.lunge_floor_mm_s
    dp[P_LUNGE_HOLD_N] = d.hold_s / d.lunge_window_s * (1.0 - 1e-9)  # hold_s, in windows


def init_state(block) -> None:
    """Not started: the first sample sets the baseline."""
    block[:] = 0.0


def after_gap(block, gap_s: float) -> None:
    """A gap of ``gap_s`` seconds in a log's samples, bridged: the detector's clock stands
    still over it (its holds, the spread's window and the last cortex's entry move on by the
    gap, so a hold running when the gap began still runs after it), and the depth gauge's
    window and its last window's mean start again (a rate taken across the gap would read the
    hand's travel during it as a lunge); the layer, the baseline and the rest carry on."""
    for slot in (S_HOLD_UNTIL, S_WINDOW, S_G_IN):
        if block[slot] != 0.0:  # 0: not set yet
            block[slot] += gap_s
    block[S_G_SUM] = block[S_G_N] = block[S_G_HAVE] = 0.0


@njit(cache=True, inline="always")
def step(dp, ds, t: float, x: float) -> int:
    """One detector sample at time t with signal x; returns an event code (0 = none)."""
    if ds[S_STARTED] == 0.0:
        ds[S_BASE] = x
        ds[S_STARTED] = 1.0
        ds[S_HOLD_UNTIL] = dp[P_ARM]
        return 0
    if dp[P_KIND] == KIND_CUSUM:
        return _cusum_step(dp, ds, t, x)
    if t < ds[S_HOLD_UNTIL]:
        ds[S_BASE] = x
        return 0
    d = x - ds[S_BASE]
    code = 0
    if d > dp[P_THRESHOLD]:
        ds[S_N_CORTEX] += 1.0
        code = 1
    elif d < -dp[P_THRESHOLD]:
        code = 3 if ds[S_N_CORTEX] >= dp[P_CORTICES] else 2
    if code != 0:
        ds[S_HOLD_UNTIL] = t + dp[P_HOLD]
        ds[S_BASE] = x
    else:
        ds[S_BASE] += dp[P_ALPHA] * d
    return code


@njit(cache=True, inline="always")
def _cusum_step(dp, ds, t: float, x: float) -> int:
    """The relative CUSUM and the layer count (the module's docstring)."""
    base = ds[S_BASE]
    d = (x - base) / max(abs(base), dp[P_FLOOR])
    k = _band(dp, ds)
    held = abs(d) < k
    if held:
        ds[S_BASE] = base + dp[P_ALPHA] * (x - base)
    if dp[P_SPREAD] > 0.0:
        _measure(dp, ds, t, d, base, held)
    if ds[S_DONE] != 0.0:
        return 0
    if t < ds[S_HOLD_UNTIL]:
        if d * ds[S_DIR] >= k:  # still moving the way of the last event: the hold goes on
            ds[S_HOLD_UNTIL] = t + dp[P_HOLD]
            ds[S_BASE] = base + dp[P_ALPHA] * (x - base)
            ds[S_UP] = ds[S_DOWN] = 0.0
            return 0
        if d * ds[S_DIR] > -k:
            ds[S_UP] = ds[S_DOWN] = 0.0
            return 0
        ds[S_HOLD_UNTIL] = t  # moving back the other way: a new transition, watch it
    dt = dp[P_DT]
    last = ds[S_N_CORTEX] >= dp[P_CORTICES]
    gauged = last and dp[P_EXIT_FEED] != 0.0  # the depth gauge reads this cortex's exit
    surge = last and ds[S_IN_CORTEX] != 0.0 and dp[P_RISE] != 0.0 and not gauged
    ds[S_UP] = max(0.0, ds[S_UP] + (d - (dp[P_SURGE] if surge else k)) * dt)
    # out of a cortex that is not the last the drop is into the canal, 90-95 % deep: a wider
    # band ignores the cortex's own dips, and this entry's latency does not set the plunge
    kd = max(k, dp[P_CANAL]) if ds[S_IN_CORTEX] != 0.0 and not last else k
    ds[S_DOWN] = max(0.0, ds[S_DOWN] + (-d - kd) * dt)
    code = 0
    if ds[S_IN_CORTEX] == 0.0:
        if ds[S_UP] > dp[P_ALARM]:
            code = 1
            ds[S_N_CORTEX] += 1.0
            ds[S_IN_CORTEX] = 1.0
        if ds[S_DOWN] > dp[P_ALARM]:  # out of a cortex a drop is no transition: the new level
            ds[S_BASE] = x
            ds[S_DOWN] = 0.0
    elif gauged:
        ds[S_UP] = min(ds[S_UP], dp[P_ALARM])  # the torque's rises and drops: no exit here
        ds[S_DOWN] = min(ds[S_DOWN], dp[P_ALARM])
    else:
        down = ds[S_DOWN] > dp[P_ALARM]
        # under a hand's push the feed surges as the far cortex gives way: a rise is its exit
        if down or (ds[S_UP] > dp[P_ALARM] and surge):
            code = 3 if last else 2
            ds[S_IN_CORTEX] = 0.0
        elif ds[S_UP] > dp[P_ALARM]:
            ds[S_UP] = 0.0  # in a cortex, a rise is the bone's variation
    if code == 3:
        ds[S_DONE] = 1.0
    if code != 0:
        # the samples of the last one or two windows held the transition's beginning
        ds[S_AN] = ds[S_A1] = ds[S_A2] = ds[S_BN] = ds[S_B1] = ds[S_B2] = 0.0
        ds[S_DIR] = 1.0 if ds[S_UP] > dp[P_ALARM] else -1.0
        ds[S_HOLD_UNTIL] = t + dp[P_HOLD]
        ds[S_UP] = ds[S_DOWN] = 0.0
    return code


@njit(cache=True, inline="always")
def _band(dp, ds) -> float:
    """The drift band, or in a cortex (``spread`` > 0, enough measured) the wider of it and
    ``spread`` standard deviations of d measured so far."""
    k = dp[P_DRIFT]
    if (dp[P_SPREAD] > 0.0 and ds[S_IN_CORTEX] != 0.0
            and ds[S_N] * dp[P_DT] >= dp[P_SPREAD_AFTER]):  # fmt: skip
        mean = ds[S_MEAN]
        k = max(k, dp[P_SPREAD] * math.sqrt(max(ds[S_MEAN2] - mean * mean, 0.0)))
    return k


# called, not inlined, and only with spread on: inlined, its code alone slowed the whole
# kernel's step by 6 % with spread off (femur-human-robot, 36.5 against 39 ns, interleaved runs)
@njit(cache=True, _nrt=False)
def _measure(dp, ds, t: float, d: float, base: float, held: bool) -> None:
    """The bone's own variation: d counted in the newer window when the band held it in a
    cortex, out of any hold and accumulation; the windows moved on at each window's end."""
    if (held and ds[S_IN_CORTEX] != 0.0 and ds[S_UP] == 0.0 and ds[S_DOWN] == 0.0
            and t >= ds[S_HOLD_UNTIL] and abs(base) > dp[P_FLOOR]):  # fmt: skip
        ds[S_BN] += 1.0
        ds[S_B1] += d
        ds[S_B2] += d * d
    if t - ds[S_WINDOW] >= dp[P_SPREAD_AFTER]:
        _commit(ds)
        ds[S_WINDOW] = t


@njit(cache=True, inline="always", _nrt=False)
def _commit(ds) -> None:
    """The older window's samples join the measured variation; the newer becomes the older
    (running means: float32 keeps them, in the C export)."""
    n, m = ds[S_N], ds[S_AN]
    if m > 0.0:
        ds[S_MEAN] += (ds[S_A1] - m * ds[S_MEAN]) / (n + m)
        ds[S_MEAN2] += (ds[S_A2] - m * ds[S_MEAN2]) / (n + m)
        ds[S_N] = n + m
    ds[S_AN], ds[S_A1], ds[S_A2] = ds[S_BN], ds[S_B1], ds[S_B2]
    ds[S_BN] = ds[S_B1] = ds[S_B2] = 0.0


# called, not inlined, as _measure: only a gauged hand's runs reach it
@njit(cache=True, _nrt=False)
def lunge_step(dp, ds, t: float, depth: float) -> int:
    """The depth gauge's sample ``depth`` (m) at time t: in the last cortex, a window's feed
    rate beyond ``lunge`` times its level is the breakthrough (code 3; the module's
    docstring)."""
    if ds[S_DONE] != 0.0 or ds[S_IN_CORTEX] == 0.0 or ds[S_N_CORTEX] < dp[P_CORTICES]:
        return 0
    if ds[S_G_IN] == 0.0:
        ds[S_G_IN] = t if t > 0.0 else 1e-300  # the last cortex's entry: 0 means not yet
    if not math.isfinite(depth):
        return 0
    ds[S_G_SUM] += depth
    ds[S_G_N] += 1.0
    if ds[S_G_N] < dp[P_LUNGE_N]:
        return 0
    mean = ds[S_G_SUM] / ds[S_G_N]
    ds[S_G_SUM] = ds[S_G_N] = 0.0
    prev, had = ds[S_G_PREV], ds[S_G_HAVE]
    ds[S_G_PREV], ds[S_G_HAVE] = mean, 1.0
    if had == 0.0 or t < ds[S_G_IN] + dp[P_HOLD]:
        return 0  # the canal's lunge into this cortex is still settling
    rate = (mean - prev) / dp[P_LUNGE_WINDOW]
    level, n = ds[S_G_LEVEL], ds[S_G_LN]
    settled = n >= dp[P_LUNGE_HOLD_N]
    if settled and rate > dp[P_LUNGE] * level:
        ds[S_DONE] = 1.0
        return 3
    if not settled:
        # the level's start: the mean of every rate over hold_s; a hand that did not advance
        # over it (a level not above lunge_floor) starts again
        level += (rate - level) / (n + 1.0)
        n += 1.0
        if n >= dp[P_LUNGE_HOLD_N] and level <= dp[P_LUNGE_FLOOR]:
            level = n = 0.0
        ds[S_G_LEVEL], ds[S_G_LN] = level, n
    elif level < rate * dp[P_LUNGE_BAND] and rate < dp[P_LUNGE_BAND] * level:
        # then an exponential average over baseline_tau_s of the rates within sqrt(lunge) of
        # it either way (halfway to the lunge, in ratio): the exit's own rise and a pause do
        # not move it
        ds[S_G_LEVEL] = level + (rate - level) * max(1.0 / (n + 1.0), dp[P_LUNGE_BETA])
        ds[S_G_LN] = n + 1.0
        ds[S_G_LOW] = 0.0
    elif rate * dp[P_LUNGE_BAND] <= level:
        # below the band for hold_s: a pause, or a level taken in a lunge (the canal's, with a
        # transition missed); it starts again
        ds[S_G_LOW] += 1.0
        if ds[S_G_LOW] >= dp[P_LUNGE_HOLD_N]:
            ds[S_G_LEVEL] = ds[S_G_LN] = ds[S_G_LOW] = 0.0
    else:
        ds[S_G_LOW] = 0.0
    return 0


@njit(cache=True, inline="always")
def sample(dp, ds, t: float, x: float, depth: float) -> int:
    """One detector sample on the signal x and, with the feed's exit, the gauge's ``depth``."""
    code = step(dp, ds, t, x)
    if code == 0 and dp[P_EXIT_FEED] != 0.0:
        code = lunge_step(dp, ds, t, depth)
    return code


@njit(cache=True, inline="always")
def watch(dp, ds, t: float, t_hat: float, b_hat: float, thrust: float, depth: float, ev,
          n_ev: int):  # fmt: skip
    """One detector sample on the signal it watches (and on the depth gauge's reading, with
    the feed's exit); an event goes into row ``n_ev`` of ``ev`` (time, code, value) while
    there is room; every event is counted. Returns the new event count and the code."""
    signal = dp[P_SIGNAL]
    x = t_hat if signal == SIGNAL_TORQUE else (b_hat if signal == SIGNAL_FRICTION else thrust)
    code = sample(dp, ds, t, x, depth)
    if code != 0:
        if n_ev < ev.shape[0]:
            ev[n_ev, 0] = t
            ev[n_ev, 1] = code
            ev[n_ev, 2] = x
        n_ev += 1  # counted beyond the room too: the run says how many were not kept
    return n_ev, code


# without numba's reference counting (so its arrays come allocated): with it, the arrays
# handed to the inlined step were counted in and out at every sample, 71 against 5.6 ns a
# sample over a campaign's trace (December 2026), most of the threshold sweep's time
@njit(cache=True, _nrt=False)
def _run(dp, ds, t, x, depth, out) -> int:
    """Every sample; the events into the rows of ``out`` (time, code, value), their count
    returned (at most one a sample, so ``out`` has a row for each)."""
    n = 0
    for k in range(len(t)):
        code = sample(dp, ds, t[k], x[k], depth[k])
        if code != 0:
            out[n, 0], out[n, 1], out[n, 2] = t[k], code, x[k]
            n += 1
    return n


def detect_offline(
    t: np.ndarray,
    x: np.ndarray,
    params: DetectorParams,
    hand: bool = False,
    depth: np.ndarray | None = None,
) -> list[dict]:
    """Run the detector over a recorded estimate x(t) sample by sample (uniform t); ``hand``:
    the drill was fed by hand (``rise = "auto"`` then reads a surge as the breakthrough);
    ``depth``: a depth gauge's readings (m) at the same samples (``exit = "auto"`` then reads
    a hand's exit from its feed rate)."""
    t = np.ascontiguousarray(t, float)
    x = np.ascontiguousarray(x, float)
    h = float(t[1] - t[0]) if len(t) > 1 else 1.0
    dp = np.zeros(P_SIZE)
    pack(dp, params, h, hand, depth is not None)
    if dp[P_EXIT_FEED] != 0.0 and depth is None:
        raise ValueError('exit = "feed" needs the depth gauge\'s readings (depth)')
    gauge = np.full(len(t), np.nan) if depth is None else np.ascontiguousarray(depth, float)
    for name, given in (("x", x), ("depth", gauge)):
        if len(given) != len(t):  # the compiled loop reads them at every t
            raise ValueError(f"detect_offline: {name} has {len(given)} samples against "
                             f"{len(t)} of t")  # fmt: skip
    out = np.zeros((len(t), 3))
    return events_from_array(out[: _run(dp, np.zeros(S_SIZE), t, x, gauge, out)])


def events_from_array(ev: np.ndarray) -> list[dict]:
    """Rows (time, code, value) as events {"t", "kind", "value"}."""
    return [{"t": float(r[0]), "kind": EVENT_KINDS[int(r[1])], "value": float(r[2])} for r in ev]
