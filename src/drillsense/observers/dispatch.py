"""The compiled observer step: the engine of the scenario's kind, then the friction estimate.

The observer's blocks in the kernel's vectors hold the shared slots (:mod:`.estimates`) and
then the kind's own, sized for the largest engine.
"""

from __future__ import annotations

from numba import njit

from . import pid, statespace
from .estimates import P_ENGINE, P_HEAD, S_HEAD, friction_step
from .kind import ENGINE_PID

P_KIND = P_HEAD  # where the kind's own parameter slots start
S_KIND = S_HEAD
P_SIZE = P_HEAD + max(pid.P_SIZE, statespace.P_SIZE)
S_SIZE = S_HEAD + max(pid.S_SIZE, statespace.S_SIZE)


@njit(cache=True, inline="always")
def observe(params, state, T_e: float, theta_m: float, h: float) -> tuple[float, float]:
    """One sample of the scenario's observer; returns (T_hat, B_hat)."""
    if params[P_ENGINE] == ENGINE_PID:
        t_hat = pid.step(params[P_KIND:], state[S_KIND:], T_e, theta_m, h)
    else:
        t_hat = statespace.step(params[P_KIND:], state[S_KIND:], T_e, theta_m)
    return t_hat, friction_step(params, state, t_hat, theta_m, h)


@njit(cache=True, inline="always")
def kind_state(state):
    """The kind's own state block (continuous control keeps it in locals during a call)."""
    return state[S_KIND:]
