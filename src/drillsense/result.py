"""The result of a run: named time series, detection events, energy terms and metrics."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .scenario import Scenario

ENERGY_FLOOR_J = 1e-9  # a run whose every energy flow is below this moved nothing


@dataclass
class SimulationResult:
    """Logged signals (SI units) by name, as in ``timeseries.csv``, with events and metrics.

    ``result["omega"]`` or ``result.omega`` give an array; ``result.t`` the log times.
    """

    scenario: Scenario
    data: dict[str, np.ndarray]
    events: list[dict] = field(default_factory=list)
    energy: dict[str, float] = field(default_factory=dict)
    metrics: dict[str, Any] = field(default_factory=dict)
    final: dict[str, Any] = field(default_factory=dict)
    """Figures of the run's end the decimated log cannot give: the drill's deepest tip
    (``z_max``, m) and when the stop took effect (``stop_t``, s, None if never)."""

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.data[name]
        except KeyError:  # a review: a bare KeyError: 'nope', the columns left to guess
            raise KeyError(f"no column {name!r}; the columns: {', '.join(self.data)}") from None

    def __repr__(self) -> str:  # not every array, as the dataclass's would print
        t = self.data.get("t")
        span = f", {len(t)} samples to t = {t[-1]:.4g} s" if t is not None and len(t) else ""
        kinds = ", ".join(e["kind"] for e in self.events) or "none"
        return (f"SimulationResult({self.scenario.name!r}{span}, columns {self.columns}, "
                f"events: {kinds})")  # fmt: skip

    def __getattr__(self, name: str) -> np.ndarray:
        data = self.__dict__.get("data")
        if data is not None and name in data:
            return data[name]
        raise AttributeError(name)

    @property
    def columns(self) -> list[str]:
        return list(self.data)

    def energy_residual(self) -> float:
        """(energy in - all sinks and stores) / the largest energy flow (the input, for a
        motor that drives): zero for an exact energy balance."""
        e = self.energy
        out = (
            e["copper_loss_J"] + e["friction_loss_J"] + e["load_work_J"]
            + e["magnetic_change_J"] + e["kinetic_change_J"]
        )  # fmt: skip
        # relative to the largest flow, so that a run with no input (standstill) or one that
        # gives energy back (regeneration) is measured too; below a nanojoule nothing flowed
        # a heavy rotor's speed is held to float64's resolution, 1e-16 of it per step: its
        # stored energy times 1e-9 is the least change the balance can see
        floor = max(ENERGY_FLOOR_J, 1e-9 * e.get("kinetic_stored_J", 0.0))
        scale = max(abs(v) for k, v in e.items() if k != "kinetic_stored_J")
        return (e["electrical_in_J"] - out) / max(scale, floor)
