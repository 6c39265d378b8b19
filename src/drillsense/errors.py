"""Errors that the command line turns into one plain line and exit code 2."""


class DrillsenseError(Exception):
    """Base of every error drillsense reports to a user without a traceback. Its message is
    one printable line: a character that would break it (a newline or a control character in
    a user's key, value or path) is shown escaped, as Python writes it in a string."""

    def __init__(self, *args: object) -> None:
        if len(args) == 1 and isinstance(args[0], str):
            args = (one_line(args[0]),)
        super().__init__(*args)


def one_line(text: str) -> str:
    """``text`` with every character that is not printable escaped (``\\n``, ``\\x01``)."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


class ScenarioError(DrillsenseError):
    """A scenario value, key or file is wrong; the message names field, value and allowed."""


class SimulationError(DrillsenseError):
    """Numerical trouble during a run (NaN, Inf); the message names the time and the state."""
