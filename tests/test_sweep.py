"""A random sweep over every scenario key (issue 10's promise on bad input): each drawn
scenario either runs to a finite, energy-consistent result, or is refused with one line by a
DrillsenseError. Anything else (a traceback, a NaN in the log, an energy balance off) fails.

The values are drawn around each key's default and far from it (zero, negative, huge, tiny,
NaN, Inf, strings, lists, booleans); the run is kept short (sim.t_end <= 0.05 s) so that a few
hundred scenarios fit the suite's time budget.
"""

from __future__ import annotations

import dataclasses
import math
import os

import numpy as np
from hypothesis import HealthCheck, event, example, given, settings
from hypothesis import strategies as st

from drillsense import DrillsenseError, load_scenario, simulate
from drillsense.scenario import SECTIONS

BASES = ("paper-torque", "femur-human-robot")
KEYS = [(sec, f.name, f.default) for sec, cls in SECTIONS.items()
        for f in dataclasses.fields(cls)]  # fmt: skip
FAST = {"sim.t_end", "sim.dt", "sim.log_dt"}  # kept in a range that runs fast


def _values(default):
    wild = st.one_of(
        st.floats(allow_nan=True, allow_infinity=True, width=64),
        st.integers(min_value=-(2**70), max_value=2**70),
        st.sampled_from([0, -1, 1, 1e-12, 1e12, True, "", "x", "[bold]", [], [1.0, 2.0]]),
        st.text(max_size=8),
    )
    if isinstance(default, bool):
        return st.one_of(st.booleans(), wild)
    if isinstance(default, int | float):
        near = st.floats(0.01, 100.0).map(lambda k: type(default)(default * k)
                                          if default else k)  # fmt: skip
        return st.one_of(near, near, near, wild)  # mostly runs, often refusals
    if isinstance(default, list | tuple):
        lists = st.lists(st.floats(-10, 10), max_size=6)
        return st.one_of(lists, lists, wild)
    return wild


@st.composite
def overrides(draw):
    base = draw(st.sampled_from(BASES))
    sets = []
    for _ in range(draw(st.integers(1, 3))):
        sec, name, default = draw(st.sampled_from(KEYS))
        key = f"{sec}.{name}"
        if key in FAST:
            value = draw(st.sampled_from([1e-5, 5e-5, 2.5e-6, 1e-3, 0.01, -1.0, 0.0, "x"]))
        else:
            value = draw(_values(default))
        sets.append((key, value))
    return base, sets


def _toml(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") \
            if math.isinf(value) else repr(value)  # fmt: skip
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return repr(value)


# derandomized: the suite draws the same 500 scenarios on every machine (set
# DRILLSENSE_SWEEP_SEED to explore others)
@settings(
    max_examples=500,
    deadline=None,
    suppress_health_check=list(HealthCheck),
    derandomize="DRILLSENSE_SWEEP_SEED" not in os.environ,
    database=None,
)
@given(overrides())
# found by a newer hypothesis in CI: a string value with a newline made a two-line refusal
@example(("paper-torque", [("drive.control", "\n")]))
@example(("paper-torque", [("motor.preset", "a\tb\x01")]))
def test_every_key_either_runs_right_or_is_refused_in_one_line(drawn):
    base, sets = drawn
    if os.environ.get("DRILLSENSE_SWEEP_SHOW"):
        print(base, sets, flush=True)
    items = [f"{k}={_toml(v)}" for k, v in sets]
    if not any(k == "sim.t_end" for k, _ in sets):
        items.append("sim.t_end=0.05")
    try:
        res = simulate(load_scenario(base, items))
    except DrillsenseError as exc:
        msg = str(exc)
        assert msg and msg.isprintable(), (items, msg)  # one line, no control character
        event("refused in one line")
        return
    event("ran")
    for name in ("omega", "i_a", "T_hat", "T_e"):
        assert np.all(np.isfinite(res[name])), (items, name)
    residual = res.energy_residual()
    assert math.isfinite(residual) and abs(residual) < 0.05, (items, residual)
    if abs(residual) > 1e-3:  # said plainly: a coarse step for these settings
        assert any("energy balance" in w for w in res.metrics["warnings"]), items
