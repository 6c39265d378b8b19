"""drillsense: sensorless tissue sensing for orthopedic drills.

>>> from drillsense import load_scenario, simulate
>>> result = simulate(load_scenario("paper-torque"))
>>> result.metrics["summary"]["delay_ms"]  # doctest: +SKIP
"""

from .errors import DrillsenseError, ScenarioError, SimulationError
from .io.scenario import Scenario, load_scenario
from .result import SimulationResult
from .simulation import simulate, simulate_many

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
