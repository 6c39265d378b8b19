"""Disturbance observers. Each kind has a parameter block and a state block in the kernel's
vectors and a compiled ``step``; :func:`observer_step` dispatches on the kind's code."""

from __future__ import annotations

from numba import njit

from . import pid

KINDS = ("pid",)
KIND_CODE = {name: code for code, name in enumerate(KINDS)}
BLOCK = 16  # slots reserved per observer parameter and state block
SLOT_T_HAT = pid.T_HAT  # every observer keeps its estimates in these two state slots
SLOT_B_HAT = pid.B_HAT


@njit(cache=True, inline="always")
def observer_step(kind: int, op, os, T_e: float, theta_m: float, omega: float, h: float) -> float:
    """Advance the selected observer by one sample; returns T_hat (N*m)."""
    return pid.step(op, os, T_e, theta_m, omega, h)


def b_hat(os) -> float:
    return float(os[pid.B_HAT])
