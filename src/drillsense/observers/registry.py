"""Every observer kind, by name: the one table that packing, tuning and the checks use."""

from __future__ import annotations

import numpy as np

from ..errors import ScenarioError
from . import dob, eso, kalman, pid, statespace
from .config import KINDS
from .dispatch import P_KIND, S_KIND
from .estimates import nominal, pack_head
from .kind import ENGINE_STATE_SPACE, ObserverKind, sampled

# the records by name; config.KINDS (the names a scenario may give) lists them in this order
BY_NAME: dict[str, ObserverKind] = {k.name: k for k in (pid.KIND, dob.KIND, eso.KIND, kalman.KIND)}
assert tuple(BY_NAME) == KINDS, "observers/config.py lists the kinds of this table, in order"


CONTINUOUS = tuple(name for name, k in BY_NAME.items() if k.continuous is not None)
"""The kinds with a continuous form, which continuous control can run (the Kalman filter,
designed in discrete time, has none)."""


def check_continuous(kind: str, origin: str) -> None:
    """Refuse a kind with no continuous form where the observer runs in continuous time (a
    scenario under continuous control, or a tuning under it)."""
    if kind not in CONTINUOUS:
        raise ScenarioError(
            f'{origin}: observer.kind = "{kind}" is a discrete filter, with no continuous form '
            f'for drive.control = "continuous"; allowed: {", ".join(CONTINUOUS)}'
        )


def kind_of(sc) -> ObserverKind:
    """The record of the scenario's observer."""
    return BY_NAME[sc.observer.kind]


def pack(sc, params: np.ndarray, state: np.ndarray, h: float, omega0: float) -> None:
    """Write the observer's blocks (the shared head, then the kind's own) for sample period h,
    steady at omega0 with nothing estimated."""
    kind = kind_of(sc)
    params[P_KIND:] = 0.0  # the kind's block is sized for the largest engine
    state[S_KIND:] = 0.0
    if sc.continuous:
        # every kind as its continuous system, sampled at the kernel's step: the torque held at
        # the step's mean (zero-order hold), the angle linear over the step (first-order hold)
        pack_head(sc, params, state, ENGINE_STATE_SPACE, h, omega0)
        Ac, Bc, C, D = kind.continuous(sc)
        A, B_zoh, _ = sampled((Ac, Bc, C, D), h)[:3]
        _, B0, B1 = statespace.foh(Ac, Bc, h)
        # the torque held at the step's mean (zero-order hold), the angle linear over the step
        B = np.column_stack([B_zoh[:, 0], B0[:, 1]])
        statespace.pack(params[P_KIND:], A, B, C, D, b_end=B1[:, 1])
        te0 = nominal(sc)[1] * omega0
        x0 = statespace.steady_state_foh(A, B, B1[:, 1], te0, omega0, h)
        statespace.init_state(state[S_KIND:], x0)
        return
    pack_head(sc, params, state, kind.engine, h, omega0)
    kind.pack(sc, params[P_KIND:], state[S_KIND:], h, omega0)


def loop_tf(sc, h: float | None = None):
    """The analytic transfer function T_hat / T_d of the observer's linear loop: continuous
    for pid, dob and eso, discrete at h (default: the control period) for the Kalman filter."""
    return kind_of(sc).loop_tf(sc, sc.control_dt if h is None else h)


def own_dynamics(sc, h: float) -> np.ndarray:
    """The matrix of the observer's own discrete dynamics (inputs held at zero), as the kernel
    runs it: the kind's own update, or its continuous system sampled (continuous control)."""
    if sc.continuous:
        return sampled(kind_of(sc).continuous(sc), h)[0]
    return kind_of(sc).own_dynamics(sc, h)
