"""Disturbance observers: the paper's PID observer and the DOB, ESO and Kalman filter beside it.

Each kind is one module (``pid``, ``dob``, ``eso``, ``kalman``) with its record
(:class:`.kind.ObserverKind`), collected in :data:`.registry.BY_NAME`. ``estimates`` holds what
they share (the nominal model, B_hat), ``dispatch`` the compiled step the kernel calls,
``statespace`` the compiled step of the linear kinds, ``stability``, ``tuning`` and
``loop_figures`` the analysis; ``config`` the ``[observer]`` section.
"""

from .config import KINDS
from .estimates import nominal
from .kalman import measurement_noise, torque_noise
from .registry import BY_NAME, kind_of, loop_tf, own_dynamics
from .stability import check_stable

__all__ = [
    "BY_NAME",
    "KINDS",
    "check_stable",
    "kind_of",
    "loop_tf",
    "measurement_noise",
    "nominal",
    "own_dynamics",
    "torque_noise",
]
