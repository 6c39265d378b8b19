"""What every observer kind provides: one record, collected in :mod:`.registry`.

A kind is run in the kernel by one of two compiled engines: the paper's PID observer has its
own step, and every linear observer (DOB, ESO, Kalman filter) is a discrete state-space system
run by :mod:`.statespace`. Adding a linear kind is one file that builds its record with
:func:`state_space_kind`, one line in the registry and its keys in ``config.py``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import statespace
from .estimates import nominal

ENGINE_PID, ENGINE_STATE_SPACE = range(2)


@dataclass(frozen=True)
class ObserverKind:
    """One observer kind: how the kernel runs it, how it is tuned and checked.

    ``sc`` below is a :class:`~drillsense.scenario.Scenario` and ``h`` the sample period (s).
    """

    name: str
    engine: int
    """The compiled step that runs it (``ENGINE_PID`` or ``ENGINE_STATE_SPACE``)."""
    settings: tuple[str, ...]
    """Its keys in ``[observer]``, as reported by ``tune`` and the stability check."""
    knob: str
    """What tuning varies: one of its keys, or a derived quantity (the PID's pole, rad/s)."""
    knob_range: tuple[float, float]
    """The interval that tuning searches the knob in."""
    with_knob: Callable[[Any, float], dict]
    """(sc, knob) -> the ``[observer]`` settings that the knob's value gives."""
    pack: Callable[[Any, np.ndarray, np.ndarray, float, float], None]
    """(sc, parameter block, state block, h, omega0): the kind's blocks, steady at omega0."""
    own_dynamics: Callable[[Any, float], np.ndarray]
    """(sc, h) -> the matrix of its discrete dynamics with the inputs held at zero."""
    loop_tf: Callable[[Any, float], Any]
    """(sc, h) -> T_hat / T_d of its linear loop, a python-control system."""
    continuous: Callable[[Any], tuple] | None
    """sc -> its continuous (A, B, C, D) from (T_e, theta_m) to (T_hat, omega_hat), for
    continuous control; None for a filter designed in discrete time."""


def state_space_kind(
    name: str,
    settings: tuple[str, ...],
    knob: str,
    knob_range: tuple[float, float],
    loop_tf: Callable[[Any, float], Any],
    continuous: Callable[[Any], tuple] | None = None,
    discrete: Callable[[Any, float], tuple] | None = None,
) -> ObserverKind:
    """The record of a linear observer from its continuous system (A, B, C, D), sampled with a
    zero-order hold, or from a discrete one designed at the sample period; inputs (T_e,
    theta_m), outputs (T_hat, omega_hat). Its knob is one of its settings."""

    def system(sc, h: float) -> tuple:
        if discrete is not None:
            return discrete(sc, h)
        return angle_feedthrough_delayed(*sampled(continuous(sc), h))

    def own(sc, h: float) -> np.ndarray:  # the filter's own modes, not the angle's delay
        return (discrete(sc, h) if discrete is not None else sampled(continuous(sc), h))[0]

    def pack(sc, params: np.ndarray, state: np.ndarray, h: float, omega0: float) -> None:
        A, B, C, D = system(sc, h)
        statespace.pack(params, A, B, C, D)
        # a steady start: T_e carries the nominal friction, the angle grows at omega0
        te0 = nominal(sc)[1] * omega0
        statespace.init_state(state, statespace.steady_state(A, B, te0, 0.0, omega0, h))

    return ObserverKind(
        name=name,
        engine=ENGINE_STATE_SPACE,
        settings=settings,
        knob=knob,
        knob_range=knob_range,
        with_knob=lambda sc, x: {knob: x},
        pack=pack,
        own_dynamics=own,
        loop_tf=loop_tf,
        continuous=continuous,
    )


def sampled(system: tuple, h: float) -> tuple:
    """A continuous (A, B, C, D) sampled at h with a zero-order hold."""
    A, B, C, D = system
    Ad, Bd = statespace.zoh(A, B, h)
    return Ad, Bd, C, D


def angle_feedthrough_delayed(A, B, C, D) -> tuple:
    """A zero-order-hold sampled system whose angle also passes straight to its outputs (the
    DOB with n = 2: -J_n w_c^2 theta_m), that feedthrough taken at the mean of this sample's
    angle and the last. Held over the step, the angle's ramp reaches the states half a step
    late, and the feedthrough must lag alike: taken at the sample itself, the two disagree by
    D omega h / 2 at a steady speed (a review: T_hat = -J_n w_c^2 omega h / 2 = -3.2 mN*m
    at 1000 rpm, B_hat -30 % of the motor's friction). A state keeps the last angle."""
    A, B, C, D = (np.atleast_2d(np.asarray(m, float)) for m in (A, B, C, D))
    d_theta = D[:, 1]
    if not np.any(d_theta):
        return A, B, C, D
    n = A.shape[0]
    A2 = np.zeros((n + 1, n + 1))
    A2[:n, :n] = A
    B2 = np.vstack([B, [0.0, 1.0]])  # the new state takes this sample's angle for the next
    C2 = np.hstack([C, 0.5 * d_theta[:, None]])
    D2 = np.column_stack([D[:, 0], 0.5 * d_theta])
    return A2, B2, C2, D2
