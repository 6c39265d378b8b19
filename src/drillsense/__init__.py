"""drillsense: sensorless tissue sensing for orthopedic drills.

>>> from drillsense import load_scenario, simulate
>>> result = simulate(load_scenario("paper-torque"))
>>> result.metrics["summary"]["delay_ms"]  # doctest: +SKIP

The names below are imported when first used, so that ``drillsense --help`` and a bad
argument answer without loading numba, scipy or matplotlib.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from importlib import import_module
from typing import TYPE_CHECKING

from ._cache import use_source_keyed_cache

if TYPE_CHECKING:  # the names alone: importing them would load numba
    from .result import SimulationResult
    from .scenario import Scenario

    ScenarioLike = Scenario | str | os.PathLike

use_source_keyed_cache()  # before numba compiles anything of this package

__version__ = "0.1.0"

_WHERE = {
    "DrillsenseError": ".errors",
    "ScenarioError": ".errors",
    "SimulationError": ".errors",
    "Scenario": ".scenario",
    "SimulationResult": ".result",
    "load_scenario": ".io.toml_text",
}
__all__ = sorted([*_WHERE, "simulate", "simulate_many"])


def _scenario(scenario: ScenarioLike) -> Scenario:
    if isinstance(scenario, str | os.PathLike):
        from .io.toml_text import load_scenario

        return load_scenario(scenario)
    return scenario


def simulate(
    scenario: ScenarioLike,
    progress: Callable[[float, float], None] | None = None,
    metrics: bool = True,
) -> SimulationResult:
    """Simulate a Scenario, or a built-in's name or a TOML file's path as it is
    (:func:`drillsense.simulation.simulate`)."""
    from .simulation import simulate as run

    return run(_scenario(scenario), progress, metrics)


def simulate_many(
    scenarios: Iterable[ScenarioLike],
    workers: int | None = None,
    metrics: bool = True,
    done: Callable[[int, int], None] | None = None,
) -> list[SimulationResult]:
    """Simulate many scenarios (or names, or paths) on all cores
    (:func:`drillsense.simulation.simulate_many`)."""
    from .simulation import simulate_many as run

    return run([_scenario(s) for s in scenarios], workers, metrics, done)


def __getattr__(name: str):
    if name in _WHERE:
        value = getattr(import_module(_WHERE[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'drillsense' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(list(globals()) + __all__)
