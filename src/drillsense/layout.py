"""Where every subsystem's slots sit in the kernel's flat parameter and state vectors.

The kernel runs on two flat float64 vectors (so that a run can be split into chunks and cached
by numba): ``p``, the parameters, and ``s``, the state, which the kernel updates in place.
Each subsystem declares its own slots (``P_*`` and ``S_*`` constants with ``P_SIZE`` and
``S_SIZE``, next to the code that uses them) and writes them with its own ``pack``; this module
places the blocks one after the other and is the only place that knows the offsets. The run's
own bookkeeping (step counter, log rows, events, status, energy terms) is declared here.

:func:`pack` turns a scenario into the kernel's inputs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import detection, drive, inverter, motor, sensors, tissue
from .drilling import feed
from .observers import dispatch
from .observers.registry import pack as pack_observer

# the run's own slots: its step, the control and log periods in steps, continuous control
P_DT, P_N_CONTROL, P_N_LOG, P_CONTINUOUS = range(4)
P_RUN_SIZE = 4
# the step counter, rows logged, events found, status, the time of a failure, energy terms (J)
S_STEP, S_ROWS, S_EVENTS, S_STATUS, S_T_FAIL, S_E_IN, S_E_COPPER, S_E_FRICTION, S_E_LOAD = range(9)
S_RUN_SIZE = 9


def _offsets(sizes: dict[str, int]) -> tuple[dict[str, int], int]:
    offsets, at = {}, 0
    for name, size in sizes.items():
        offsets[name] = at
        at += size
    return offsets, at


PARAM_BLOCKS = {
    "run": P_RUN_SIZE,
    "motor": motor.P_SIZE,
    "drive": drive.P_SIZE,
    "inverter": inverter.P_SIZE,
    "sensors": sensors.P_SIZE,
    "observer": dispatch.P_SIZE,
    "detector": detection.P_SIZE,
    "feed": feed.P_SIZE,
}
STATE_BLOCKS = {
    "run": S_RUN_SIZE,
    "motor": motor.S_SIZE,
    "drive": drive.S_SIZE,
    "inverter": inverter.S_SIZE,
    "tissue": tissue.S_SIZE,
    "observer": dispatch.S_SIZE,
    "detector": detection.S_SIZE,
    "feed": feed.S_SIZE,
}
P_AT, N_P = _offsets(PARAM_BLOCKS)
S_AT, N_S = _offsets(STATE_BLOCKS)

# the offsets as constants, for the compiled kernel (numba freezes module-level integers)
P_RUN, P_MOTOR, P_DRIVE, P_INVERTER = P_AT["run"], P_AT["motor"], P_AT["drive"], P_AT["inverter"]
P_SENSORS, P_OBSERVER, P_DETECTOR = P_AT["sensors"], P_AT["observer"], P_AT["detector"]
P_FEED = P_AT["feed"]
S_RUN, S_MOTOR, S_DRIVE, S_INVERTER = S_AT["run"], S_AT["motor"], S_AT["drive"], S_AT["inverter"]
S_TISSUE, S_OBSERVER, S_DETECTOR = S_AT["tissue"], S_AT["observer"], S_AT["detector"]
S_FEED = S_AT["feed"]


def param_block(p: np.ndarray, name: str) -> np.ndarray:
    """The view of one subsystem's parameter block."""
    return p[P_AT[name] : P_AT[name] + PARAM_BLOCKS[name]]


def state_block(s: np.ndarray, name: str) -> np.ndarray:
    """The view of one subsystem's state block."""
    return s[S_AT[name] : S_AT[name] + STATE_BLOCKS[name]]


@dataclass
class KernelInputs:
    """What the kernel runs on: parameters, state, and the load and friction profiles."""

    p: np.ndarray
    s: np.ndarray
    profiles: np.ndarray
    """(3, 2, n): breakpoints, values and slopes of the load (row 0) and the friction (row 1)."""
    segments: np.ndarray
    """The number of segments of each profile."""
    layers: np.ndarray
    """The layer table (one row per layer along the axis, drilling/cutting.py's columns)."""
    field: np.ndarray
    """The bone's strength factor along the depth (drilling/field.py)."""


def pack(sc) -> KernelInputs:
    """The scenario as the kernel's inputs, at its initial state.

    The vectors start as NaN and every owner writes every slot of its blocks (tested), so a
    slot declared and forgotten shows at once.
    """
    m, d, sim = sc.motor, sc.drive, sc.sim
    p = np.full(N_P, np.nan)
    run = param_block(p, "run")
    run[P_DT], run[P_N_CONTROL], run[P_N_LOG] = sim.dt, sc.control_steps, sc.log_steps
    run[P_CONTINUOUS] = sc.continuous
    motor.pack(param_block(p, "motor"), m)
    param_block(p, "motor")[motor.P_J] = sc.inertia  # the rotor, and the bit through the gears
    drive.pack(param_block(p, "drive"), d)
    inverter.pack(param_block(p, "inverter"), d)
    sensors.pack(param_block(p, "sensors"), sc.sensors, m.pole_pairs, sim.seed,
                 1.0 / sc.control_dt)  # fmt: skip
    detection.pack(param_block(p, "detector"), sc.detector, sc.control_dt, sc.feed.mode == "hand",
                   sc.sensors.depth_hz > 0)  # fmt: skip

    s = np.full(N_S, np.nan)
    state_block(s, "run")[:] = 0.0
    omega0 = drive.initial_speed(d, m.k_e, sim.start)
    motor.init_state(state_block(s, "motor"), omega0)
    drive.init_state(state_block(s, "drive"), d, m.k_e, omega0)
    inverter.init_state(state_block(s, "inverter"))
    tissue.init_state(state_block(s, "tissue"), sc.load, sc.friction)
    pack_observer(sc, param_block(p, "observer"), state_block(s, "observer"), sc.control_dt, omega0)
    detection.init_state(state_block(s, "detector"))
    feed.pack(param_block(p, "feed"), state_block(s, "feed"), sc)
    profiles, segments = tissue.profile_arrays([sc.load, sc.friction])
    layers, field = feed.tables(sc)
    return KernelInputs(p, s, profiles, segments, layers, field)
