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


RESOLVED_FRACTION = 0.1  # a discrete loop follows its continuous design up to ~fs/10


def check_resolved(sc, h: float, origin: str) -> None:
    """Refuse an observer with a mode faster than the control rate resolves (a tenth of it):
    sampled at h, such a loop is not the observer its settings describe (a DOB at 1e9 Hz
    returns T_hat = -1e14 N*m from the first sample)."""
    z = np.linalg.eigvals(own_dynamics(sc, h)).astype(complex)
    with np.errstate(divide="ignore"):
        fastest = float(np.max(np.abs(np.log(z)))) / (2.0 * np.pi * h)
    limit = RESOLVED_FRACTION / h
    if fastest <= limit:
        return
    o = sc.observer
    knobs = ", ".join(f"{k}={_shown(getattr(o, k))}" for k in kind_of(sc).settings)
    raise ScenarioError(
        f"{origin}: observer {o.kind} with {knobs} has a mode at {fastest:.4g} Hz, beyond what "
        f"the control rate of {1 / h:g} Hz resolves; allowed: every mode below a tenth of it, "
        f"{limit:g} Hz (try drillsense tune {o.kind} --bandwidth HZ)"
    )


def _shown(v) -> str:
    return f"{v:g}" if isinstance(v, float | int) and not isinstance(v, bool) else str(v)
