"""Sensors: what the observers see. Phase-current noise, a quantised rotor angle; optionally
an axial force sensor and a depth gauge (the detector's, not the observers').

Every random draw comes from ``sim.seed`` through a counter-based generator (splitmix64 of
seed and sample index), so a run gives the same noise whatever its chunking or thread, and the
same seed gives the same draw for every observer compared on a scenario.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .drive import COMMUTATION
from .inverter import ramp_shape
from .motor import electrical_torque, emf_shapes
from .params import int_between, nonnegative, one_of, param, positive

POSITIONS = ("encoder", "hall")

# the sensors' slots in the kernel's parameter vector (they keep no state: the noise is drawn
# from the seed and the sample index)
P_CURRENT_NOISE, P_ANGLE_STEP, P_SEED, P_ADC_LSB, P_ADC_RANGE = range(5)
P_THRUST_NOISE, P_THRUST_EVERY, P_THRUST_SEED, P_THRUST_BETA = range(5, 9)
P_DEPTH_EVERY, P_DEPTH_STEP, P_DEPTH_NOISE, P_DEPTH_SEED = range(9, 13)
P_SIZE = 13
STREAM_THRUST = 1  # the force sensor's noise draws
STREAM_DEPTH = 3  # the depth gauge's noise draws


@dataclass(frozen=True)
class SensorsParams:
    """Measurement chain of the observers (the speed loop keeps an ideal speed signal).

    Defaults are ideal sensors, so the paper's scenarios stay as they are. The observers
    sample at ``drive.control_hz``.
    """

    current_noise_std: float = param(
        0.0, "A", "standard deviation of white noise on each phase current", nonnegative
    )
    position: str = param(
        "encoder", "-", "angle from an encoder or from the hall sectors only", one_of(*POSITIONS)
    )
    encoder_counts: int = param(
        0, "counts/rev", "encoder resolution (quantised angle); 0 = ideal", int_between(0, 2**30)
    )
    speed_filter_hz: float = param(
        200.0,
        "Hz",
        "low-pass of the speed from the measured angle, for B_hat = B_n + T_hat/omega",
        positive,
    )

    current_adc_bits: int = param(
        0, "bits", "ADC resolution of the current sensing (0: not quantised)", int_between(0, 32)
    )
    current_range_a: float = param(10.0, "A", "the ADC's full scale, +- this", positive)
    thrust_noise_n: float = param(
        0.0, "N", "an axial force sensor's noise std (with thrust_hz > 0)", nonnegative
    )
    thrust_hz: float = param(
        0.0, "Hz", "an axial force sensor's sample rate (0: no force sensor)", nonnegative
    )
    thrust_filter_hz: float = param(
        10.0, "Hz", "the force reading's first-order low-pass (it removes the flutes' ripple)",
        positive,
    )  # fmt: skip
    depth_hz: float = param(
        0.0, "Hz",
        "a depth gauge's sample rate (0: none): the bit's travel into the bone, as a "
        "depth-measuring sleeve's linear encoder reads it", nonnegative,
    )  # fmt: skip
    depth_step_um: float = param(
        1.0, "um", "the depth gauge's resolution: it reads the steps passed (0: exact)",
        nonnegative,
    )  # fmt: skip
    depth_noise_um: float = param(
        0.0, "um", "the depth gauge's noise std (with depth_hz > 0)", nonnegative
    )

    def counts(self, pole_pairs: int) -> int:
        """Angle quantisation steps per mechanical revolution (0: none)."""
        return 6 * pole_pairs if self.position == "hall" else self.encoder_counts

    def angle_variance(self, pole_pairs: int) -> float:
        """Variance of the quantisation error (rad^2); for ideal sensors a nominal 4096 counts."""
        n = self.counts(pole_pairs) or 4096
        return (2.0 * math.pi / n) ** 2 / 12.0


def pack(block, s: SensorsParams, pole_pairs: int, seed: int, control_hz: float) -> None:
    """Write the noise levels, the angle's quantisation step (0: exact), the current ADC's
    step (0: none), the force sensor's sampling (every so many control samples; 0: none) and
    the seeds of their draws."""
    counts = s.counts(pole_pairs)
    block[P_CURRENT_NOISE] = s.current_noise_std
    block[P_ANGLE_STEP] = 2.0 * math.pi / counts if counts else 0.0
    block[P_SEED] = seed
    bits = s.current_adc_bits
    block[P_ADC_LSB] = 2.0 * s.current_range_a / 2**bits if bits else 0.0
    block[P_ADC_RANGE] = s.current_range_a
    block[P_THRUST_NOISE] = s.thrust_noise_n
    block[P_THRUST_EVERY] = max(1, round(control_hz / s.thrust_hz)) if s.thrust_hz > 0 else 0
    block[P_THRUST_SEED] = stream_seed(seed, STREAM_THRUST)
    block[P_THRUST_BETA] = (
        1.0 - math.exp(-2.0 * math.pi * s.thrust_filter_hz / s.thrust_hz)
        if s.thrust_hz > 0
        else 0.0
    )
    block[P_DEPTH_EVERY] = max(1, round(control_hz / s.depth_hz)) if s.depth_hz > 0 else 0
    block[P_DEPTH_STEP], block[P_DEPTH_NOISE] = 1e-6 * s.depth_step_um, 1e-6 * s.depth_noise_um
    block[P_DEPTH_SEED] = stream_seed(seed, STREAM_DEPTH)


_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


@njit(cache=True, inline="always")
def _splitmix(x):
    z = x + _GOLDEN
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


def stream_seed(seed: int, stream: int) -> int:
    """The seed of the independent stream ``stream`` of draws for ``seed`` (stream 0 is the
    seed itself: the phase currents' noise, counter 3 * sample + phase). A new kind of draw
    takes a stream of its own, so it changes no existing draw."""
    if stream == 0:
        return seed
    mask = (1 << 64) - 1
    z = (seed + stream * 0x9E3779B97F4A7C15) & mask
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & mask
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & mask
    return (z ^ (z >> 31)) >> 11  # 53 bits: a float64 slot holds it exactly


@njit(cache=True, inline="always")
def uniform(seed: int, counter: int) -> float:
    """A uniform draw in (0, 1) for (seed, counter)."""
    z = _splitmix(_splitmix(np.uint64(seed)) ^ np.uint64(counter))
    return ((z >> np.uint64(11)) + 0.5) * (1.0 / 9007199254740992.0)


@njit(cache=True, inline="always")
def normal(seed: int, counter: int) -> float:
    """A standard normal draw for (seed, counter) (Box-Muller on two uniforms)."""
    u1 = uniform(seed, 2 * counter)
    u2 = uniform(seed, 2 * counter + 1)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@njit(cache=True, inline="always")
def quantise(theta: float, step: float) -> float:
    """The angle an incremental sensor with resolution ``step`` reports (0: exact)."""
    if step <= 0.0:
        return theta
    return math.floor(theta / step) * step


@njit(cache=True, inline="always")
def adc(x: float, lsb: float, full_scale: float) -> float:
    """A converter's reading of x: the nearest step of lsb within +- full_scale (lsb 0: x)."""
    if lsb <= 0.0:
        return x
    return min(max(round(x / lsb) * lsb, -full_scale), full_scale)


@njit(cache=True, inline="always")
def measure_thrust(sp, thrust: float, held: float, sample: int) -> float:
    """The force sensor's reading at control sample ``sample``: a new noisy sample every
    P_THRUST_EVERY control samples through the first-order low-pass, held between them (NaN
    with no sensor)."""
    every = int(sp[P_THRUST_EVERY])
    if every == 0:
        return math.nan
    if sample % every != 0:
        return held
    raw = thrust + sp[P_THRUST_NOISE] * normal(int(sp[P_THRUST_SEED]), sample // every)
    if sample == 0:  # the first reading: the filter starts there
        return raw
    return held + sp[P_THRUST_BETA] * (raw - held)


@njit(cache=True, inline="always")
def measure_depth(sp, z: float, held: float, sample: int) -> float:
    """The depth gauge's reading (m) of the tip's depth z at control sample ``sample``: a new
    sample every P_DEPTH_EVERY control samples, with its noise, in whole steps (an encoder's
    count), held between them (NaN with no gauge)."""
    every = int(sp[P_DEPTH_EVERY])
    if every == 0:
        return math.nan
    if sample % every != 0:
        return held
    x = z + sp[P_DEPTH_NOISE] * normal(int(sp[P_DEPTH_SEED]), sample // every)
    return quantise(x, sp[P_DEPTH_STEP])


@njit(cache=True, inline="always")
def measure(sp, i, theta_m: float, theta_e: float, sector: int, k_e: float, pole_pairs: float,
            sample: int) -> tuple[float, float]:  # fmt: skip
    """What the observers see at control sample ``sample``: the electrical torque from the
    measured phase currents and angle (eq 14), and the measured rotor angle theta_m (rad)."""
    sigma = sp[P_CURRENT_NOISE]
    step = sp[P_ANGLE_STEP]
    lsb = sp[P_ADC_LSB]
    if sigma > 0.0 or step > 0.0 or lsb > 0.0:
        seed = int(sp[P_SEED])
        cnt = 3 * sample
        th_m = quantise(theta_m, step)
        fa, fb, fc = emf_shapes(pole_pairs * th_m)
        rng = sp[P_ADC_RANGE]
        T_e = electrical_torque(
            k_e, fa, fb, fc,
            adc(i[0] + sigma * normal(seed, cnt), lsb, rng),
            adc(i[1] + sigma * normal(seed, cnt + 1), lsb, rng),
            adc(i[2] + sigma * normal(seed, cnt + 2), lsb, rng),
        )  # fmt: skip
        return T_e, th_m
    # ideal sensors: the driven phases' shapes are +1 and -1, the open one ramps (no modulo)
    hi, lo, fl = COMMUTATION[sector, 0], COMMUTATION[sector, 1], COMMUTATION[sector, 2]
    return electrical_torque(
        k_e, 1.0, -1.0, ramp_shape(sector, theta_e), i[hi], i[lo], i[fl]
    ), theta_m
