"""The cutting load on the bit: torque and thrust from the engaged layers, the feed per
revolution, the spindle speed and the bone's local strength.

Each layer's whole-lip law (:mod:`.materials`) is evaluated at the bit's diameter and packed
as a row of the layer table; its share follows the engagement (:mod:`.bit`). The bone's
strength varies along the depth by a seeded random field (:mod:`.field`), read at the lip's
mid depth (the tip's depth less half its length).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .bit import engagement

# the layer table's columns (one row per layer, depths in m): at the bit's diameter, the law
# T = torque (v / v_ref)^a (n / n_ref)^b_T, F = thrust (v / v_ref)^a (n / n_ref)^b_F (the
# materials' law written on the feed rate v: (f / f_ref)^a (n / n_ref)^(b + a) with f = v / n);
# BONE: 1 for bone (a bit that stops turning stalls against it), 0 for soft tissue
L_TOP, L_BOTTOM, L_TORQUE, L_THRUST, L_LOG_V_REF, L_LOG_N_REF, L_A, L_B_T, L_B_F = range(9)
L_BONE = 9
L_COLS = 10


def layer_row(top: float, bottom: float, material, diameter_mm: float) -> np.ndarray:
    """A layer's row: its depths and its law at the bit's diameter, in SI units."""
    torque, thrust = material.at(diameter_mm, material.speed_rpm, material.feed_mm_s)
    row = np.zeros(L_COLS)
    row[L_TOP], row[L_BOTTOM] = top, bottom
    row[L_TORQUE], row[L_THRUST] = torque, thrust
    row[L_LOG_V_REF] = math.log(1e-3 * material.feed_mm_s)
    row[L_LOG_N_REF] = math.log(material.speed_rpm * math.pi / 30.0)
    row[L_A] = material.feed_exponent
    row[L_B_T], row[L_B_F] = material.torque_speed_exponent, material.thrust_speed_exponent
    row[L_BONE] = 0.0 if material.kind == "soft" else 1.0
    return row


@njit(cache=True, inline="always")
def strength(field, z0: float, dz: float, z: float):
    """The bone's strength factors (torque's, thrust's) at depth z, linear between samples."""
    x = (z - z0) / dz
    k = int(math.floor(x))
    n = field.shape[1]
    if k < 0:
        return field[0, 0], field[1, 0]
    if k >= n - 1:
        return field[0, n - 1], field[1, n - 1]
    w = x - k
    return (field[0, k] + w * (field[0, k + 1] - field[0, k]),
            field[1, k] + w * (field[1, k + 1] - field[1, k]))  # fmt: skip


@njit(cache=True, inline="always")
def at_unit_feed(layers, field, field_z0: float, field_dz: float, z: float, n_bit: float,
                 radius: float, tan_half: float, tip: float):  # fmt: skip
    """Torque (N*m) and thrust (N) on the bit at a feed rate of 1 m/s, tip at depth z, turning
    at n_bit (rad/s): the load at feed v is that times v^a (one feed exponent a for every
    material). Also whether a bone layer is engaged (a bit that does not turn stalls on it)."""
    torque = thrust = 0.0
    on_bone = False
    log_n = math.log(max(n_bit, 1e-300))
    for i in range(layers.shape[0]):
        if layers[i, L_TOP] >= z or layers[i, L_BOTTOM] <= z - tip:
            continue  # the lip reaches no part of this layer
        share_f, share_t = engagement(z, layers[i, L_TOP], layers[i, L_BOTTOM], radius, tan_half)
        if share_f <= 0.0:
            continue
        if layers[i, L_BONE] != 0.0:
            on_bone = True
        dn = log_n - layers[i, L_LOG_N_REF]
        av = -layers[i, L_A] * layers[i, L_LOG_V_REF]  # (1 / v_ref)^a
        torque += share_t * layers[i, L_TORQUE] * math.exp(av + layers[i, L_B_T] * dn)
        thrust += share_f * layers[i, L_THRUST] * math.exp(av + layers[i, L_B_F] * dn)
    k_torque, k_thrust = strength(field, field_z0, field_dz, z - 0.5 * tip)
    return k_torque * torque, k_thrust * thrust, on_bone
