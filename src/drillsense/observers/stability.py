"""The observer's own discrete loop must be stable: a pole on or outside the unit circle is
refused before any run."""

from __future__ import annotations

import numpy as np

from ..errors import ScenarioError
from .estimates import nominal
from .registry import kind_of, own_dynamics
from .statespace import spectral_radius


def check_stable(sc, h: float, origin: str) -> None:
    """Refuse an observer whose discrete loop has a pole on or outside the unit circle."""
    rho, z = spectral_radius(own_dynamics(sc, h))
    if rho < 1.0 - 1e-12 and np.all(np.isfinite(z)):
        return
    s = complex(np.log(z)) / h if z != 0 else complex("nan")
    knobs, hint = _described(sc)
    raise ScenarioError(
        f"{origin}: observer {sc.observer.kind} with {knobs} is unstable at {1 / h:g} Hz: pole "
        f"at |z| = {rho:.4g} (s = {s.real:.4g}{s.imag:+.4g}j rad/s); allowed: settings whose "
        f"loop has every pole inside the unit circle ({hint})"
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
    knobs, hint = _described(sc)
    raise ScenarioError(
        f"{origin}: observer {sc.observer.kind} with {knobs} has a mode at {fastest:.4g} Hz, "
        f"beyond what the control rate of {1 / h:g} Hz resolves; allowed: every mode below a "
        f"tenth of it, {limit:g} Hz ({hint})"
    )


def _described(sc) -> tuple[str, str]:
    """The settings that shape the observer's loop, as a refusal names them, and the remedy:
    the kind's gains, and the nominal model or the encoder where the user set them (a review:
    a refusal caused by observer.B_nominal named the gains alone)."""
    o = sc.observer
    shown = [f"{k}={_shown(getattr(o, k))}" for k in kind_of(sc).settings]
    others, named = [], []  # the nominal model: the user's values, or the drill's it follows
    for k, value, source in zip(("J_nominal", "B_nominal"), nominal(sc),
                                ("the drill's inertia", "motor.B"), strict=True):  # fmt: skip
        if getattr(o, k) != "motor":
            others.append(f"observer.{k}={_shown(getattr(o, k))}")
            named.append(f"observer.{k}")
        else:
            others.append(f"{k}={_shown(value)} ({source})")
    if o.kind == "kalman":  # its noise model reads the sensors where its own settings are 0
        s = sc.sensors
        angle = "position" if s.position == "hall" else "encoder_counts"
        read = {angle: not o.measurement_noise and s.counts(sc.motor.pole_pairs),
                "current_noise_std": not o.current_noise and s.current_noise_std}  # fmt: skip
        for key, used in read.items():
            if used:
                others.append(f"sensors.{key}={_shown(getattr(s, key))}")
                named.append(f"sensors.{key}")
    hint = f"try drillsense tune {o.kind} --bandwidth HZ"
    if named:
        hint += ", or " + " and ".join(named)
    return ", ".join(shown + others), hint


def _shown(v) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)  # a count in full
