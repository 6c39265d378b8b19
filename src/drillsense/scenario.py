"""The scenario: a complete drilling as typed sections, validated as a whole.

A scenario is a set of typed sections (:class:`Scenario`), one per subsystem, each a frozen
dataclass whose fields carry their unit, meaning and check (:mod:`.params`). :func:`from_dict`
builds one from a TOML-shaped dict and validates every key; anything wrong raises
:class:`~drillsense.errors.ScenarioError` with one line naming the field, the value and what
is allowed. Reading and writing TOML text, the built-ins and ``--set`` are in
:mod:`.io.toml_text`.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .detection import DetectorParams
from .drilling.bit import BitParams
from .drilling.checks import check as check_drilling
from .drilling.feed import FeedParams
from .drilling.field import BoneParams
from .drilling.gearbox import GearboxParams
from .drilling.layers import LayerParams
from .drilling.stop import StopParams
from .drive import DriveParams
from .errors import ScenarioError
from .limits import check_limits
from .logformat import LogParams
from .motor import PRESETS as MOTOR_PRESETS
from .motor import MotorParams
from .observers.config import ObserverParams
from .observers.registry import check_continuous
from .observers.stability import check_resolved, check_stable
from .params import nonnegative_int, one_of, param, positive
from .sensors import SensorsParams
from .tissue import Profile, TissuePath


@dataclass(frozen=True)
class SimParams:
    """Run length, steps and path."""

    t_end: float = param(5.0, "s", "simulated time", positive)
    dt: float = param(
        5e-5,
        "s",
        "integration step (second order; at most L/R/10; 50 us keeps the paper's figures "
        "within 0.02 % of a 1 us step, 5 us the drilling scenarios' events within 0.001 mm)",
        positive,
    )
    log_dt: float = param(1e-3, "s", "log step (a multiple of dt)", positive)
    feed_mm_s: float = param(
        1.0, "mm/s", "feed rate of the bit along the path where feed.mode = none (the paper's "
        "time profiles; a robot's is feed.rate_mm_s)", positive,
    )  # fmt: skip
    seed: int = param(0, "-", "seed of every random draw", nonnegative_int)
    start: str = param(
        "steady",
        "-",
        "steady: spinning at the reference (speed mode) or no-load speed; rest: standstill",
        one_of("steady", "rest"),
    )


SECTIONS: dict[str, type] = {
    "motor": MotorParams,
    "gearbox": GearboxParams,
    "drive": DriveParams,
    "observer": ObserverParams,
    "sensors": SensorsParams,
    "load": Profile,
    "friction": Profile,
    "tissue": TissuePath,
    "bit": BitParams,
    "feed": FeedParams,
    "bone": BoneParams,
    "detector": DetectorParams,
    "stop": StopParams,
    "sim": SimParams,
    "log": LogParams,
}
LISTS: dict[str, type] = {"layer": LayerParams}
"""Sections given as TOML arrays of tables ([[layer]]), in order."""
PRESETS: dict[str, dict[str, dict]] = {"motor": MOTOR_PRESETS}
"""Sections whose ``preset`` key sets the values of the keys not given."""
SECTION_UNITS = {"load": "N*m", "friction": "N*m*s/rad (added to motor.B)"}
TOP_KEYS = ("name", "description")


@dataclass(frozen=True)
class Scenario:
    """A complete drilling scenario: the drill, its observer, the bone and the run."""

    name: str = "custom"
    description: str = ""
    motor: MotorParams = field(default_factory=MotorParams)
    gearbox: GearboxParams = field(default_factory=GearboxParams)
    drive: DriveParams = field(default_factory=DriveParams)
    observer: ObserverParams = field(default_factory=ObserverParams)
    sensors: SensorsParams = field(default_factory=SensorsParams)
    load: Profile = field(default_factory=Profile)
    friction: Profile = field(default_factory=Profile)
    tissue: TissuePath = field(default_factory=TissuePath)
    bit: BitParams = field(default_factory=BitParams)
    feed: FeedParams = field(default_factory=FeedParams)
    bone: BoneParams = field(default_factory=BoneParams)
    layers: tuple[LayerParams, ...] = ()
    detector: DetectorParams = field(default_factory=DetectorParams)
    stop: StopParams = field(default_factory=StopParams)
    sim: SimParams = field(default_factory=SimParams)
    log: LogParams = field(default_factory=LogParams)

    @property
    def drilling(self) -> bool:
        """Whether the load comes from the bit in the layers (a feed model), not profiles."""
        return self.feed.mode != "none"

    @property
    def inertia(self) -> float:
        """The drive's inertia at the motor shaft: rotor, and the bit through the gearbox."""
        return self.motor.J + self.gearbox.inertia / self.gearbox.ratio**2

    @property
    def continuous(self) -> bool:
        """Whether the speed loop and the observer run in continuous time."""
        return self.drive.control == "continuous"

    @property
    def control_steps(self) -> int:
        """Integration steps per control (and observer) sample: 1 in continuous control."""
        if self.continuous:
            return 1
        return max(1, round(1.0 / (self.drive.control_hz * self.sim.dt)))

    @property
    def log_steps(self) -> int:
        """Integration steps per log row."""
        return max(1, round(self.sim.log_dt / self.sim.dt))

    @property
    def control_dt(self) -> float:
        """The control and observer sample period in s (a whole number of steps)."""
        return self.control_steps * self.sim.dt

    def replace(self, **changes: Any) -> Scenario:
        """A copy with ``section.key`` (as ``section__key``; a layer's as ``layer__N__key``,
        N from 1) or whole sections replaced, checked as a scenario file is."""
        raw = to_dict(self)
        for key, value in changes.items():
            sec, _, name = key.partition("__")
            if name and sec in LISTS:
                index, _, name = name.partition("__")
                items = raw.get(sec, [])
                if not (index.isdigit() and 1 <= int(index) <= len(items) and name):
                    have = f"N from 1 to {len(items)}" if items else f"it has no [[{sec}]]"
                    raise ScenarioError(f"{self.name}: replace({key}=...): expected "
                                        f"{sec}__N__key ({have})")  # fmt: skip
                items[int(index) - 1][name] = value
            elif name:
                raw.setdefault(sec, {})[name] = value
            else:
                raw[sec] = value
        return from_dict(raw, source=self.name)


def _build_section(sec: str, cls: type, data: Any, origin: str) -> Any:
    if not isinstance(data, dict):
        raise ScenarioError(f"{origin}: [{sec}] must be a table, got {data!r}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    presets = PRESETS.get(sec.split("[")[0])
    if presets is not None:
        # the preset's values for the keys not given (the scenario's own keys win)
        name = data.get("preset", fields["preset"].default)
        if not isinstance(name, str) or name not in presets:
            raise ScenarioError(
                f"{origin}: {sec}.preset = {toml_value(name)} is not allowed; expected one of "
                + ", ".join(f'"{p}"' for p in presets)
            )
        data = {**presets[name], **data}
    kwargs = {}
    for key, value in data.items():
        if key not in fields:
            raise ScenarioError(
                f"{origin}: unknown key '{key}' in [{sec}]; allowed: {', '.join(fields)}"
            )
        f = fields[key]
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if isinstance(value, list):
            value = [
                float(x) if isinstance(x, int) and not isinstance(x, bool) else x for x in value
            ]
        check = f.metadata.get("check")
        problem = check(value) if check else None
        if (
            problem is None
            and isinstance(default, float)
            and not (isinstance(value, float) and math.isfinite(value))
        ):
            problem = "a finite number"
        if problem:
            raise ScenarioError(
                f"{origin}: {sec}.{key} = {toml_value(value)} is not allowed; expected {problem}"
            )
        kwargs[key] = value
    return cls(**kwargs)


def _plain(x: Any) -> Any:
    """A deep copy with numpy scalars as Python numbers and tuples or arrays as lists, so a
    value from numpy code means what the same number typed in TOML means."""
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple | np.ndarray):
        return [_plain(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    return copy.deepcopy(x)


def from_dict(raw: dict, source: str = "scenario") -> Scenario:
    """Build and validate a :class:`Scenario` from a raw (TOML-shaped) dict."""
    if not isinstance(raw, dict):
        raise ScenarioError(f"{source}: a scenario is a table of sections, got {raw!r}")
    raw = _plain(raw)
    kwargs: dict[str, Any] = {}
    for key, value in raw.items():
        if key in TOP_KEYS:
            if not isinstance(value, str):
                raise ScenarioError(
                    f"{source}: {key} = {toml_value(value)} is not allowed; expected a string"
                )
            kwargs[key] = value
        elif key in SECTIONS:
            kwargs[key] = _build_section(key, SECTIONS[key], value, source)
        elif key in LISTS:
            if not isinstance(value, list):
                raise ScenarioError(f"{source}: {key} must be [[{key}]] tables, got {value!r}")
            for n, item in enumerate(value):
                if isinstance(item, dict) and "material" not in item:
                    raise ScenarioError(
                        f"{source}: [[{key}]] number {n + 1} has no material; expected a preset "
                        "name or a table of its own law (drillsense schema)"
                    )
            kwargs["layers"] = tuple(
                _build_section(f"{key}[{n + 1}]", LISTS[key], item, source)
                for n, item in enumerate(value)
            )
        else:
            raise ScenarioError(
                f"{source}: unknown section or key '{key}'; allowed: "
                f"{', '.join(TOP_KEYS + tuple(SECTIONS) + tuple(LISTS))}"
            )
    sc = Scenario(**kwargs)
    validate(sc, source)
    return sc


def validate(sc: Scenario, origin: str) -> None:
    """Checks that tie fields together (the single-field checks ran while loading)."""
    for sec in ("load", "friction"):
        prof: Profile = getattr(sc, sec)
        if len(prof.t) == 0 or len(prof.t) != len(prof.value):
            raise ScenarioError(
                f"{origin}: {sec}.t and {sec}.value have {len(prof.t)} and {len(prof.value)} "
                "entries; expected the same number, at least one"
            )
        if any(b < a for a, b in zip(prof.t, prof.t[1:], strict=False)):
            raise ScenarioError(
                f"{origin}: {sec}.t = {prof.t} is not allowed; expected non-decreasing times"
            )
        if any(prof.t[k] == prof.t[k + 2] for k in range(len(prof.t) - 2)):
            raise ScenarioError(
                f"{origin}: {sec}.t = {prof.t}: a time appears three times; a step needs two"
            )
    if sc.friction.value and min(sc.friction.value) + sc.motor.B < 0:
        raise ScenarioError(
            f"{origin}: friction.value = {sc.friction.value}: total friction motor.B + value "
            "must stay >= 0"
        )
    if len(sc.tissue.t) != len(sc.tissue.kind):
        raise ScenarioError(
            f"{origin}: tissue.t has {len(sc.tissue.t)} entries and tissue.kind "
            f"{len(sc.tissue.kind)}; expected the same number"
        )
    m, d, s = sc.motor, sc.drive, sc.sim
    limit = m.tau_e / 10.0
    # the step every rule allows, named in either refusal (a review: L/R/10's named one that
    # switching PWM then refused)
    step_limit = min(limit, 1.0 / (20.0 * d.pwm_hz)) if d.pwm == "switching" else limit
    if s.dt > limit:
        raise ScenarioError(
            f"{origin}: sim.dt = {s.dt:g} s is too large for the electrical time constant "
            f"L/R = {m.tau_e * 1e3:.3g} ms; allowed: dt <= L/R/10 = {limit:.3g} s"
            f"{_largest_step(sc, step_limit)}"
        )
    if d.pwm == "switching" and s.dt > 1.0 / (20.0 * d.pwm_hz):
        raise ScenarioError(
            f"{origin}: sim.dt = {s.dt:g} s is too large for switching PWM at {d.pwm_hz:g} Hz; "
            f"allowed: dt <= 1/(20 pwm_hz) = {1.0 / (20.0 * d.pwm_hz):.3g} s"
            f"{_largest_step(sc, step_limit)}"
        )
    _multiple(origin, "sim.log_dt", s.log_dt, s.dt)
    if sc.continuous:
        _continuous_allowed(sc, origin)
    else:
        _multiple(origin, "drive.control_hz", 1.0 / d.control_hz, s.dt, shown=d.control_hz)
    if s.t_end < s.log_dt:
        raise ScenarioError(
            f"{origin}: sim.t_end = {s.t_end:g} s is shorter than sim.log_dt = {s.log_dt:g} s; "
            f"allowed: sim.t_end >= sim.log_dt"
        )
    steps = s.t_end / s.dt
    if steps > 2e10:
        raise ScenarioError(
            f"{origin}: sim.t_end/sim.dt = {steps:.3g} steps; allowed: at most 2e10"
        )
    check_limits(sc, origin)
    check_drilling(sc, origin)
    check_stable(sc, sc.control_dt, origin)
    check_resolved(sc, sc.control_dt, origin)


def _continuous_allowed(sc: Scenario, origin: str) -> None:
    """Continuous control has no samples: its observer sees the true torque and angle, and a
    discrete filter has no continuous form."""
    s = sc.sensors
    if s.current_noise_std or s.encoder_counts or s.position != "encoder" or s.current_adc_bits:
        # (current_adc_bits: a review found it ignored there, silently)
        raise ScenarioError(
            f'{origin}: drive.control = "continuous" runs the observer in continuous time, '
            "with ideal sensors; allowed: sensors.current_noise_std = 0, encoder_counts = 0, "
            'position = "encoder", current_adc_bits = 0 (or drive.control = "discrete")'
        )
    check_continuous(sc.observer.kind, origin)


# a TOML basic string's escapes, so that a written value reads back as it was
_TOML_ESCAPES = {"\\": "\\\\", '"': '\\"', "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f",
                 "\r": "\\r"}  # fmt: skip


def _toml_char(c: str) -> str:
    if c in _TOML_ESCAPES:
        return _TOML_ESCAPES[c]
    return f"\\u{ord(c):04X}" if ord(c) < 0x20 or ord(c) == 0x7F else c


def toml_value(v: Any) -> str:
    """A value as TOML writes it (a scenario file, a --set, a campaign's drawn value)."""
    if isinstance(v, np.generic):  # numpy's scalars print as np.float64(...)
        v = v.item()
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + "".join(_toml_char(c) for c in v) + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + "}"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def _largest_step(sc: Scenario, limit: float) -> str:
    """The largest step at most ``limit`` that the other rules allow too (a whole divisor of
    the control period and of sim.log_dt), as a refusal's remedy (a newcomer's review: the
    refusal named L/R/10 alone, and the step it led to was then refused for drive.control_hz)."""
    periods = [sc.sim.log_dt] + ([] if sc.continuous else [1.0 / sc.drive.control_hz])
    base = min(periods)
    fits, round_one = [], None
    for n in range(max(1, math.ceil(base / limit - 1e-9)), 10_000):
        dt = base / n
        if all(abs(p / dt - round(p / dt)) <= 1e-6 * (p / dt) for p in periods):
            fits.append(dt)
            if abs(float(f"{dt:.3g}") - dt) <= 1e-9 * dt:  # one a user would type
                round_one = dt
                break
    if not fits:
        return ""
    head = ", and a whole divisor of the control period and sim.log_dt:"
    largest = f"{base:g} s / {round(base / fits[0])} = {fits[0]!r} s"
    if round_one is None:  # none a user would type: the largest, exactly
        return f"{head} at most {largest}"
    if round_one == fits[0]:
        return f"{head} {round_one:.3g} s"
    # a review: "1.25e-05 s (the largest, 1.6666666666666667e-05 s, ...)" read as two answers
    return f"{head} e.g. {round_one:.3g} s (the largest is {largest})"


def _multiple(origin: str, name: str, period: float, dt: float, shown: float | None = None) -> None:
    ratio = period / dt
    if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-6 * ratio:
        value = shown if shown is not None else period
        what = (f"a rate whose period 1/{name.split('.')[-1]} is a whole multiple of sim.dt = "
                f"{dt:g} s (at most {1 / dt:g} Hz)" if shown is not None else
                f"a whole multiple of sim.dt = {dt:g} s")  # fmt: skip
        raise ScenarioError(f"{origin}: {name} = {value:g} is not allowed; expected {what}")


def to_dict(sc: Scenario) -> dict:
    out: dict[str, Any] = {"name": sc.name, "description": sc.description}
    for sec in SECTIONS:
        out[sec] = dataclasses.asdict(getattr(sc, sec))
    if sc.layers:
        out["layer"] = [dataclasses.asdict(layer) for layer in sc.layers]
    return out
