"""The result of a run: named time series, detection events, energy terms and metrics."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .scenario import Scenario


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
        return self.data[name]

    def __getattr__(self, name: str) -> np.ndarray:
        data = self.__dict__.get("data")
        if data is not None and name in data:
            return data[name]
        raise AttributeError(name)

    @property
    def columns(self) -> list[str]:
        return list(self.data)

    def energy_residual(self) -> float:
        """(energy in - all sinks and stores) / energy in: zero for an exact energy balance."""
        e = self.energy
        out = (
            e["copper_loss_J"] + e["friction_loss_J"] + e["load_work_J"]
            + e["magnetic_change_J"] + e["kinetic_change_J"]
        )  # fmt: skip
        return (e["electrical_in_J"] - out) / e["electrical_in_J"]
