"""drillsense: sensorless tissue sensing for orthopedic drills.

>>> from drillsense import load_scenario, simulate
>>> result = simulate(load_scenario("paper-torque"))
>>> result.metrics["summary"]["delay_ms"]  # doctest: +SKIP

The names below are imported when first used, so that ``drillsense --help`` and a bad
argument answer without loading numba, scipy or matplotlib.
"""

from importlib import import_module

from ._cache import use_source_keyed_cache

use_source_keyed_cache()  # before numba compiles anything of this package

__version__ = "0.1.0"

_WHERE = {
    "DrillsenseError": ".errors",
    "ScenarioError": ".errors",
    "SimulationError": ".errors",
    "Scenario": ".scenario",
    "SimulationResult": ".result",
    "load_scenario": ".io.toml_text",
    "simulate": ".simulation",
    "simulate_many": ".simulation",
}
__all__ = sorted(_WHERE)


def __getattr__(name: str):
    if name in _WHERE:
        value = getattr(import_module(_WHERE[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'drillsense' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(list(globals()) + __all__)
