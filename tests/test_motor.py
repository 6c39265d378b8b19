"""Eq 13 as corrected, eq 14, and the commutation table."""

import math

import numpy as np

from drillsense.drive import COMMUTATION, sector_of
from drillsense.motor import emf_shapes, trapezoidal


def clipped_triangle(theta):
    """Independent form of the trapezoid: a triangle wave peaking at pi/3, times 3, clipped."""
    d = (theta - math.pi / 3 + math.pi) % (2 * math.pi) - math.pi
    return np.clip(3.0 * (1.0 - 2.0 * abs(d) / math.pi), -1.0, 1.0)


def test_trapezoid_matches_independent_form():
    for x in np.linspace(-7, 13, 4001):
        assert abs(trapezoidal(x) - clipped_triangle(x)) < 1e-12


def test_trapezoid_continuous_and_periodic():
    x = np.linspace(0, 4 * math.pi, 200001)
    f = np.array([trapezoidal(v) for v in x])
    # continuous: no step larger than the steepest slope (6/pi) times the grid spacing
    assert np.max(np.abs(np.diff(f))) <= 6 / math.pi * (x[1] - x[0]) * (1 + 1e-9)
    for v in np.linspace(0, 2 * math.pi, 101):
        assert abs(trapezoidal(v + 2 * math.pi) - trapezoidal(v)) < 1e-12
    assert trapezoidal(0.5) == 1.0 and trapezoidal(4.0) == -1.0
    assert abs(trapezoidal(5 * math.pi / 6)) < 1e-12  # mid-ramp crosses zero


def test_commutation_drives_the_flat_phases():
    """In every sector the high phase has EMF +1, the low one -1: two phases on give T_e = k_e*I."""
    for k in range(6):
        theta = (k + 0.5) * math.pi / 3
        assert sector_of(theta) == k
        f = emf_shapes(theta)
        hi, lo, fl = COMMUTATION[k]
        assert f[hi] == 1.0 and f[lo] == -1.0 and abs(f[fl]) < 1.0
        assert sorted((hi, lo, fl)) == [0, 1, 2]
        k_e, current = 0.7, 2.0
        torque = 0.5 * k_e * (f[hi] * current - f[lo] * current)
        assert abs(torque - k_e * current) < 1e-12


def test_sector_ramp_matches_trapezoid():
    """The kernel's per-sector ramp of the open phase equals eq 13 everywhere in the sector."""
    from drillsense.inverter import ramp_shape

    for k in range(6):
        fl = COMMUTATION[k, 2]
        for x in np.linspace(0, 1, 51):
            theta = (k + x) * math.pi / 3
            assert abs(ramp_shape(k, theta) - emf_shapes(theta)[fl]) < 1e-12
