"""How the bit advances: a robot's constant feed, or a surgeon's push through the hand and arm.

**Robot** (``mode = "robot"``): the tip advances at ``rate_mm_s`` until the stop, then holds
(or retracts). **Hand** (``mode = "hand"``): the drill and hand, of mass m, are pushed by the
arm, a spring k and damper c from the surgeon's intent x_s:

    m dv/dt = k (x_s - z) + c (v_s - v) - F_cut(z, v, n),

and the surgeon moves x_s to hold the spring's force at ``push_n`` (a first-order regulation
with time constant ``servo_s``, at most ``intent_max_mm_s``). The cutting thrust F_cut grows
as v^a with the feed, so the push sets the feed in bone; when the far cortex gives way the
spring's compression F / k is released in a lunge (a quarter period pi/2 sqrt(m/k) long). The
surgeon perceives the breakthrough when the thrust falls below ``perceive`` of its peak in the
far cortex and, ``reaction_s`` later, stops pushing (the intent returns to the drill, with
the same time constant). All of it is an assumption stated with its figure in the scenario.

Over a control period the hand's velocity is implicit (the cutting law is stiff: at 1 mm/s a
2 kg hand on the cortex relaxes in tens of microseconds): with w = v^a the balance
A v + B v^a = C is convex in w and Newton's method converges from above. A bit that no longer
turns cannot advance into bone (the bone ahead carries the thrust) but passes soft tissue.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..params import between, nonnegative, one_of, param, positive
from ..sensors import stream_seed
from .cutting import L_COLS, at_unit_feed, layer_row
from .field import STEP_M, strength_field
from .layers import bounds, far_cortex
from .stop import ACTIONS

MODES = ("none", "robot", "hand")
MODE_NONE, MODE_ROBOT, MODE_HAND = range(3)
# a bit turning slower than this (at the bit, 10 rpm: a hundredth of a drilling speed) no
# longer cuts bone; a braked bit passes it within milliseconds, so its value moves no figure
STALL_RAD_S = 1.0


@dataclass(frozen=True)
class FeedParams:
    """The feed of the bit along its axis."""

    mode: str = param(
        "none", "-", "none (the paper's time profiles), robot or hand", one_of(*MODES)
    )
    start_mm: float = param(
        0.0, "mm", "tip's depth at t = 0 (negative: above the first layer)", None
    )
    rate_mm_s: float = param(1.0, "mm/s", "robot: feed rate", positive)
    push_n: float = param(150.0, "N", "hand: the push the surgeon holds", positive)
    mass_kg: float = param(2.0, "kg", "hand: drill, hand and forearm along the axis", positive)
    stiffness_n_m: float = param(15000.0, "N/m", "hand: arm stiffness along the axis", positive)
    damping_n_s_m: float = param(40.0, "N*s/m", "hand: arm damping along the axis", nonnegative)
    servo_s: float = param(0.2, "s", "hand: time constant of the surgeon's push", positive)
    intent_max_mm_s: float = param(
        5.0, "mm/s", "hand: fastest the surgeon advances the intent", positive
    )
    perceive: float = param(
        0.5, "-", "hand: the breakthrough is felt when the thrust falls below this of its peak",
        between(0.01, 0.99),
    )  # fmt: skip
    reaction_s: float = param(
        0.25, "s", "hand: from feeling the breakthrough to stop pushing", nonnegative
    )


# the feed's slots in the kernel's vectors
(P_MODE, P_RATE, P_MASS, P_STIFF, P_DAMP, P_PUSH, P_SERVO, P_INTENT_MAX, P_PERCEIVE, P_REACT,
 P_RADIUS, P_TAN_HALF, P_TIP, P_FLUTES, P_RIPPLE, P_RATIO, P_EFF, P_FIELD_Z0, P_FIELD_DZ,
 P_A, P_FAR_TOP, P_FAR_EXIT, P_STOP_ACTION, P_STOP_DELAY, P_RETRACT,
 P_RUN_AFTER, P_STOP_DEPTH) = range(27)  # fmt: skip
P_SIZE = 27
# S_THRUST_MEAS, S_DEPTH_MEAS: the force sensor's and the depth gauge's last readings (held
# between their samples); S_Z_STOP: the tip's depth at the stop's first sample (the stop depth
# a log coarser than the stop cannot give)
(S_Z, S_V, S_XS, S_VS, S_T_BIT, S_THRUST, S_T_MOTOR, S_STOP_AT, S_PERCEIVED_AT, S_PEAK,
 S_Z_MAX, S_THRUST_MEAS, S_DEPTH_MEAS, S_Z_STOP) = range(14)  # fmt: skip
S_SIZE = 14
NEVER = 1e300


@njit(cache=True, inline="always")
def _hand_velocity(A: float, B: float, C: float, a: float) -> float:
    """The v >= 0 with A v + B v^a = C (A > 0, B >= 0, C > 0): Newton on w = v^a from above."""
    if B <= 0.0:
        return C / A
    inv_a = 1.0 / a
    w = min(C / B, (C / A) ** a)  # both terms are positive: w is below either alone
    for _ in range(30):  # quadratic convergence from above: 5-8 iterations in practice
        v = w**inv_a
        g = A * v + B * w - C
        dg = A * inv_a * v / w + B
        step = g / dg
        w -= step
        if w <= 0.0:
            return 0.0
        if abs(step) <= 1e-13 * w:  # a thousand times float64's resolution
            break
    return w**inv_a


@njit(cache=True)
def step(fp, fs, layers, field, t: float, n_bit: float, theta_bit: float, h: float) -> None:
    """One control period of the feed: the new depth and speed, the cutting torque and thrust
    on the bit and the torque it puts on the motor (held until the next sample)."""
    mode = fp[P_MODE]
    stopped = t >= fs[S_STOP_AT]
    action = fp[P_STOP_ACTION]
    z, v = fs[S_Z], fs[S_V]
    if stopped and fs[S_Z_STOP] >= NEVER:
        fs[S_Z_STOP] = z
    tq, th, on_bone = at_unit_feed(layers, field, fp[P_FIELD_Z0], fp[P_FIELD_DZ], z, n_bit,
                                   fp[P_RADIUS], fp[P_TAN_HALF], fp[P_TIP])  # fmt: skip
    stall = on_bone and n_bit < STALL_RAD_S
    a = fp[P_A]
    if mode == MODE_ROBOT:
        v = fp[P_RATE]
        if stopped:
            v = -fp[P_RETRACT] if action == 2 else 0.0
        if stall and v > 0.0:
            v = 0.0
    else:
        # hand: the surgeon's intent, then the drill's speed from the implicit balance
        target = fp[P_PUSH] if t < fs[S_PERCEIVED_AT] + fp[P_REACT] else 0.0
        spring = fp[P_STIFF] * (fs[S_XS] - z)
        vs = (target - spring) / (fp[P_STIFF] * fp[P_SERVO])
        vs = min(vs, fp[P_INTENT_MAX])
        fs[S_VS] = vs
        fs[S_XS] += vs * h
        A = fp[P_MASS] / h + fp[P_STIFF] * h + fp[P_DAMP]
        C = fp[P_MASS] / h * v + fp[P_STIFF] * (fs[S_XS] - z) + fp[P_DAMP] * vs
        if C <= 0.0:
            v = C / A  # pulled back: no cutting resistance
        elif stall:
            v = 0.0  # a bit that does not turn rests on the bone ahead
        else:
            v = _hand_velocity(A, th, C, a)
    z += v * h
    fs[S_Z], fs[S_V] = z, v
    fs[S_Z_MAX] = max(fs[S_Z_MAX], z)
    if z >= fp[P_STOP_DEPTH] and fs[S_STOP_AT] >= NEVER and fp[P_STOP_ACTION] != 0:  # a gauge
        fs[S_STOP_AT] = t + h + fp[P_STOP_DELAY]
    if v > 0.0 and not stall:
        ripple = 1.0 + fp[P_RIPPLE] * math.cos(fp[P_FLUTES] * theta_bit)
        vr = v**a * ripple
        tq, th = tq * vr, th * vr
    else:
        tq = th = 0.0
    fs[S_T_BIT], fs[S_THRUST] = tq, th
    fs[S_T_MOTOR] = tq / (fp[P_RATIO] * fp[P_EFF])
    _perceive(fp, fs, z, th, t)


@njit(cache=True, inline="always")
def _perceive(fp, fs, z: float, thrust: float, t: float) -> None:
    """The surgeon feels the breakthrough when the thrust falls below a fraction of its peak
    in the far cortex (the tip past the cortex's top)."""
    if z < fp[P_FAR_TOP] or fs[S_PERCEIVED_AT] < NEVER:
        return
    fs[S_PEAK] = max(fs[S_PEAK], thrust)
    if z > fp[P_FAR_TOP] + fp[P_TIP] and thrust < fp[P_PERCEIVE] * fs[S_PEAK]:
        fs[S_PERCEIVED_AT] = t


@njit(cache=True, inline="always")
def on_event(fp, fs, t: float, code: int) -> None:
    """A detector's event: a breakthrough (code 3) schedules the stop after its delay."""
    if code == 3 and fp[P_STOP_ACTION] != 0 and fs[S_STOP_AT] >= NEVER:
        fs[S_STOP_AT] = t + fp[P_STOP_DELAY]


@njit(cache=True, inline="always")
def braking(fp, fs, t: float) -> bool:
    """Whether the drive brakes the motor now."""
    return fp[P_STOP_ACTION] == 1 and t >= fs[S_STOP_AT]


@njit(cache=True, inline="always")
def finished(fp, fs, t: float) -> bool:
    """Whether the run may end: the stop took effect run_after ago."""
    return fp[P_RUN_AFTER] > 0.0 and t >= fs[S_STOP_AT] + fp[P_RUN_AFTER]


def pack(block, state, sc) -> None:
    """Write the feed's parameters (with the bit's geometry, the gearbox and the stop) and
    its initial state: the tip at feed.start_mm, not moving (a robot at its rate)."""
    f, b, g, s = sc.feed, sc.bit, sc.gearbox, sc.stop
    block[:] = 0.0
    block[P_MODE] = MODES.index(f.mode)
    # with no feed model, the nominal path of sim.feed_mm_s is logged as the depth
    block[P_RATE] = 1e-3 * (f.rate_mm_s if f.mode == "robot" else sc.sim.feed_mm_s)
    block[P_MASS], block[P_STIFF], block[P_DAMP] = f.mass_kg, f.stiffness_n_m, f.damping_n_s_m
    block[P_PUSH], block[P_SERVO] = f.push_n, f.servo_s
    block[P_INTENT_MAX], block[P_PERCEIVE], block[P_REACT] = (
        1e-3 * f.intent_max_mm_s, f.perceive, f.reaction_s)  # fmt: skip
    block[P_RADIUS], block[P_TIP] = b.radius, b.tip_length
    block[P_TAN_HALF] = b.radius / b.tip_length
    block[P_FLUTES], block[P_RIPPLE] = b.flutes, b.ripple
    block[P_RATIO], block[P_EFF] = g.ratio, g.efficiency
    block[P_FIELD_Z0], block[P_FIELD_DZ] = field_start(sc), STEP_M
    laws = [layer.law() for layer in sc.layers]
    block[P_A] = laws[0].feed_exponent if laws else 0.8
    far = far_cortex(sc.layers)
    block[P_FAR_TOP], block[P_FAR_EXIT] = far if far else (NEVER, NEVER)
    block[P_STOP_ACTION] = ACTIONS.index(s.action)
    block[P_STOP_DELAY], block[P_RETRACT] = 1e-3 * s.delay_ms, 1e-3 * s.retract_mm_s
    block[P_RUN_AFTER] = 1e-3 * s.run_after_ms
    block[P_STOP_DEPTH] = 1e-3 * s.at_depth_mm if s.at_depth_mm > 0 else NEVER
    state[:] = 0.0
    state[S_Z] = state[S_XS] = state[S_Z_MAX] = 1e-3 * f.start_mm
    # the readings before the first sample (only the log's first row shows them): the gauge
    # at the start, no thrust in the air
    state[S_DEPTH_MEAS] = 1e-3 * f.start_mm
    state[S_V] = block[P_RATE] if f.mode == "robot" else 0.0
    state[S_STOP_AT] = state[S_PERCEIVED_AT] = state[S_Z_STOP] = NEVER


def field_start(sc) -> float:
    """Where the strength field begins (m): two tips' lengths above the start (the lip's mid
    depth, where the field is read, lies up to a tip's length behind the tip; the second is
    margin)."""
    return 1e-3 * sc.feed.start_mm - 2.0 * sc.bit.tip_length


def tables(sc) -> tuple:
    """The layer table (one row per layer, :mod:`.cutting`) and the strength field."""
    rows = [layer_row(top, bottom, layer.law(), sc.bit.diameter_mm)
            for layer, (top, bottom) in zip(sc.layers, bounds(sc.layers), strict=True)]  # fmt: skip
    table = np.array(rows) if rows else np.zeros((0, L_COLS))
    if sc.feed.mode == "none":
        # nothing drills, so nothing reads the field: its draw was 60 % of such a run's setup
        return table, np.ones((2, 2))
    depth = bounds(sc.layers)[-1][1] if sc.layers else 0.0
    # and 50 mm beyond the last layer: a hand's lunge (at most push / stiffness, 10 mm by
    # default) stays inside it, so the field is never read past its end
    end = max(depth, 1e-3 * sc.feed.start_mm) + 0.05
    z0 = field_start(sc)
    return table, strength_field(sc.bone, z0, end, stream_seed(sc.sim.seed, STREAM_FIELD))


STREAM_FIELD = 2  # the bone's strength field's draws (sensors.stream_seed)
