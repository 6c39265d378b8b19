"""drillsense: sensorless tissue sensing for orthopedic drills.

>>> from drillsense import load_scenario, simulate
>>> result = simulate(load_scenario("paper-torque"))
>>> result.metrics["summary"]["delay_ms"]  # doctest: +SKIP
"""

from ._cache import use_source_keyed_cache

use_source_keyed_cache()  # before numba is imported by anything below

from .errors import DrillsenseError, ScenarioError, SimulationError  # noqa: E402
from .io.toml_text import load_scenario  # noqa: E402
from .result import SimulationResult  # noqa: E402
from .scenario import Scenario  # noqa: E402
from .simulation import simulate, simulate_many  # noqa: E402

__all__ = [
    "DrillsenseError",
    "Scenario",
    "ScenarioError",
    "SimulationError",
    "SimulationResult",
    "load_scenario",
    "simulate",
    "simulate_many",
]
__version__ = "0.1.0"
