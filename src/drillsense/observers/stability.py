"""The observer's own discrete loop must be stable: a pole on or outside the unit circle is
refused before any run."""

from __future__ import annotations

import numpy as np

from ..errors import ScenarioError
from .registry import kind_of, own_dynamics
from .statespace import spectral_radius


def check_stable(sc, h: float, origin: str) -> None:
    """Refuse an observer whose discrete loop has a pole on or outside the unit circle."""
    rho, z = spectral_radius(own_dynamics(sc, h))
    if rho < 1.0 - 1e-12 and np.all(np.isfinite(z)):
        return
    s = complex(np.log(z)) / h if z != 0 else complex("nan")
    o = sc.observer
    knobs = ", ".join(f"{k}={_shown(getattr(o, k))}" for k in kind_of(sc).settings)
    raise ScenarioError(
        f"{origin}: observer {o.kind} with {knobs} is unstable at {1 / h:g} Hz: pole at "
        f"|z| = {rho:.4g} (s = {s.real:.4g}{s.imag:+.4g}j rad/s); allowed: settings whose loop "
        f"has every pole inside the unit circle (try drillsense tune {o.kind} --bandwidth HZ)"
    )


def _shown(v) -> str:
    return f"{v:g}" if isinstance(v, float | int) and not isinstance(v, bool) else str(v)
