"""Settings that no drive can follow, or that the run cannot hold, refused in one line.

The single-field checks (a positive R, a known kind) run while a scenario loads; these tie
fields together at the edges of what the model is for (README, "Limits"):

* the speed reference must be reachable: its no-load line voltage k_e omega within the bus
  (beyond it the speed loop saturates and the drive runs at its no-load speed, not the
  reference); an open-loop voltage within the bus;
* the true tissue transitions in order and not before the start (one after ``sim.t_end`` is
  kept and reported as not reached, so that a shortened run of a scenario stays valid);
* a seed that a float64 holds exactly (the kernel packs it in its parameter vector);
* names and descriptions without control characters (they go into files and onto consoles).
"""

from __future__ import annotations

import math

from .errors import ScenarioError

SEED_MAX = 2**53


def check_limits(sc, origin: str) -> None:
    """Refuse what the model cannot simulate as asked; see the module's docstring."""
    for key in ("name", "description"):
        text = getattr(sc, key)
        bad = [c for c in text if ord(c) < 32 or ord(c) == 127]
        if bad:
            raise ScenarioError(
                f"{origin}: {key} = {text!r} holds control characters "
                f"({', '.join(map(repr, bad))}); allowed: printable text"
            )
    _drive(sc, origin)
    t = list(sc.tissue.t)
    if any(b < a for a, b in zip(t, t[1:], strict=False)):
        raise ScenarioError(
            f"{origin}: tissue.t = {t} is not allowed; expected non-decreasing times"
        )
    if t and t[0] < 0:
        raise ScenarioError(f"{origin}: tissue.t = {t} is not allowed; expected times >= 0")
    if sc.sim.seed >= SEED_MAX:
        raise ScenarioError(
            f"{origin}: sim.seed = {sc.sim.seed} is not allowed; expected 0 <= seed < 2**53 "
            "(the largest integer a float64 holds exactly)"
        )


def _drive(sc, origin: str) -> None:
    d, k_e = sc.drive, sc.motor.k_e
    if d.mode == "speed":
        needed = k_e * abs(d.speed_ref)
        if needed > d.v_dc:
            top = d.v_dc / k_e * 60.0 / (2.0 * math.pi)
            raise ScenarioError(
                f"{origin}: drive.speed_ref_rpm = {d.speed_ref_rpm:g} needs a line voltage "
                f"k_e*omega = {needed:.4g} V at no load, above drive.v_dc = {d.v_dc:g} V; "
                f"allowed: |speed_ref_rpm| <= v_dc/k_e = {top:.4g} rpm (or a higher v_dc)"
            )
    elif abs(d.v_open) > d.v_dc:
        raise ScenarioError(
            f"{origin}: drive.v_open = {d.v_open:g} V is beyond the bus; allowed: "
            f"|v_open| <= drive.v_dc = {d.v_dc:g} V"
        )
