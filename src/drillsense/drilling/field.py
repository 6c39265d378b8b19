"""The bone's strength along the depth: a seeded random field.

Real bone is not uniform (porosity, osteons, mineral vary over fractions of a millimetre), so
each material's torque and thrust are multiplied by a factor 1 + s g(z), g a stationary
Gaussian process of unit variance with an exponential correlation exp(-|dz| / l) (an
Ornstein-Uhlenbeck process in depth, sampled exactly), s the relative amplitude. By default
s = 0.1 and l = 0.5 mm: +-10 % over half a millimetre, the smallest the scenario allows (an
assumption: no measurement of bone's strength at this scale along a drilling path was found).
The torque's and the thrust's factors are two such processes with a correlation coefficient
``torque_thrust_correlation`` (0.5 by default, assumed): the lips' cutting, which makes most of
the torque, and the chisel edge's indentation, which makes most of the thrust, do not sample
the bone alike. With one factor for both, a hand's constant push would cancel the bone's
variation from the torque (the feed falls as the bone hardens), which real signals do not show.
Each factor is kept >= 0.2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..params import between, nonnegative, param, positive

STEP_M = 2e-5  # the field's sampling along the depth: 20 um, 25 samples per correlation length


@dataclass(frozen=True)
class BoneParams:
    """How the bone's strength varies along the path (all layers alike)."""

    strength_std: float = param(
        0.1, "-", "relative standard deviation of the strength along the depth (assumed)",
        nonnegative,
    )  # fmt: skip
    correlation_mm: float = param(
        0.5, "mm", "correlation length of that variation (assumed)", positive
    )
    torque_thrust_correlation: float = param(
        0.5, "-", "correlation of the torque's and the thrust's variations (assumed)",
        between(-1.0, 1.0),
    )  # fmt: skip


@njit(cache=True)
def _ornstein_uhlenbeck(xi: np.ndarray, rho: float, scale: float) -> np.ndarray:
    """The exact update of the Ornstein-Uhlenbeck process over STEP_M, g[k] = rho g[k-1] +
    scale xi[k] from g[0] = xi[0], row by row (compiled: a Python loop took 12-19 ms a run,
    and scipy's lfilter, the same bits, loads 46 MB of scipy.signal into every run)."""
    g = np.empty_like(xi)
    for r in range(xi.shape[0]):
        g[r, 0] = xi[r, 0]
        for k in range(1, xi.shape[1]):
            g[r, k] = rho * g[r, k - 1] + scale * xi[r, k]
    return g


def strength_field(bone: BoneParams, z0: float, z1: float, seed: int) -> np.ndarray:
    """The factors on [z0, z1] (m) every STEP_M, from the seed (numpy's PCG64): row 0 the
    torque's, row 1 the thrust's."""
    n = int(math.ceil((z1 - z0) / STEP_M)) + 2
    if bone.strength_std == 0.0:
        return np.ones((2, n))
    rho = math.exp(-STEP_M / (1e-3 * bone.correlation_mm))
    xi = np.random.default_rng(seed).standard_normal((2, n))
    g = _ornstein_uhlenbeck(xi, rho, math.sqrt(1.0 - rho * rho))
    c = bone.torque_thrust_correlation
    thrust = c * g[0] + math.sqrt(1.0 - c * c) * g[1]
    # 0.2: a Gaussian factor can go negative (a cutting force that pushes), which no bone
    # does; at the default 10 % it is 8 standard deviations away and never met
    return np.maximum(1.0 + bone.strength_std * np.stack([g[0], thrust]), 0.2)
