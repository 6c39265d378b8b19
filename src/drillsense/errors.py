"""Errors that the command line turns into one plain line and exit code 2."""


class DrillsenseError(Exception):
    """Base of every error drillsense reports to a user without a traceback."""


class ScenarioError(DrillsenseError):
    """A scenario value, key or file is wrong; the message names field, value and allowed."""


class SimulationError(DrillsenseError):
    """Numerical trouble during a run (NaN, Inf); the message names the time and the state."""
