"""Scenario files (TOML): the built-ins, loading a file or a name, ``--set`` and writing back."""

from __future__ import annotations

import dataclasses
import re
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from ..errors import ScenarioError
from ..scenario import LISTS, SECTION_UNITS, SECTIONS, Scenario, from_dict, toml_value


def builtin_names(folder: str = "scenarios") -> list[str]:
    """The built-in scenarios' names (``folder = "campaigns"``: the campaign specs')."""
    files = resources.files("drillsense") / folder
    return sorted(p.name[:-5] for p in files.iterdir() if p.name.endswith(".toml"))


def builtin_text(name: str) -> str:
    if name not in builtin_names():
        raise ScenarioError(
            f"scenario: unknown built-in '{name}'; allowed: {', '.join(builtin_names())}"
        )
    return (resources.files("drillsense") / "scenarios" / f"{name}.toml").read_text()


def load_scenario(
    source: str | Path, overrides: str | list[str] | tuple[str, ...] | None = None
) -> Scenario:
    """Load a built-in scenario by name or a TOML file, then apply ``section.key=value`` sets
    (a list of them, or one as a string)."""
    if not isinstance(source, str | Path):
        raise ScenarioError(f"load_scenario: source = {source!r}; expected a name or a path")
    if isinstance(overrides, str):
        overrides = [overrides]
    elif overrides is not None and not (
        isinstance(overrides, list | tuple) and all(isinstance(o, str) for o in overrides)
    ):
        raise ScenarioError(
            f"load_scenario: overrides = {overrides!r}; expected a list of 'section.key=value'"
        )
    src = str(source)
    if src in builtin_names():
        text, origin = builtin_text(src), src
    else:
        path = Path(src)
        if not path.exists():
            raise ScenarioError(
                f"scenario: '{src}' is neither a file nor a built-in; built-ins: "
                f"{', '.join(builtin_names())}"
            )
        if path.is_dir():
            raise ScenarioError(f"scenario: '{src}' is a directory, not a TOML file")
        try:
            text = path.read_text()
        except (OSError, UnicodeDecodeError) as exc:
            raise ScenarioError(f"scenario: cannot read '{src}': {exc}") from None
        origin = src
    return scenario_from_text(text, origin, overrides)


def scenario_from_text(text: str, origin: str, overrides: list[str] | None = None) -> Scenario:
    """A scenario from its TOML text (``origin`` names it in messages), with ``overrides``
    applied: what a campaign's workers build their runs from, with no file to read."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{origin}: malformed TOML: {exc}") from None
    if not raw:  # e.g. `drillsense show` mistyped into `> my.toml`: the shell made it empty
        raise ScenarioError(f"{origin}: no key in it (an empty file?); allowed: a scenario's "
                            "TOML, e.g. drillsense show paper-torque > my.toml")  # fmt: skip
    for item in overrides or []:
        apply_override(raw, item)
    return from_dict(raw, source=origin)


def parse_value(text: str) -> Any:
    """A ``--set`` value: a TOML value (number, bool, array, quoted string), else a bare string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def canonical_key(key: str) -> str:
    """One spelling of a ``--set`` key, as :func:`apply_override` reads it: ``layer.02.x`` is
    ``layer.2.x``."""
    return ".".join(str(int(p)) if p.strip().isdigit() else p.strip() for p in key.split("."))


def apply_override(raw: dict, item: str) -> None:
    """Apply one ``section.key=value`` (or ``layer.N.key=value``, N from 1) to a raw dict."""
    key, sep, value = item.partition("=")
    sec, dot, name = key.strip().partition(".")
    if not sep or not dot or not name:
        raise ScenarioError(
            f"--set '{item}': expected section.key=value, e.g. motor.R=3.0 "
            "(a layer: layer.N.key=value, N from 1, e.g. layer.2.thickness_mm=6)"
        )
    if sec in LISTS:
        _override_layer(raw, key.strip(), sec, name, value)
        return
    if sec not in SECTIONS:
        raise ScenarioError(
            f"--set {key}: unknown section '{sec}'; allowed: {', '.join((*SECTIONS, *LISTS))}"
        )
    allowed = [f.name for f in dataclasses.fields(SECTIONS[sec])]
    if name not in allowed:
        raise ScenarioError(
            f"--set {key}: unknown key '{name}' in [{sec}]; allowed: {', '.join(allowed)}"
        )
    table = raw.setdefault(sec, {})
    if not isinstance(table, dict):  # as the scenario itself would be refused, before the --set
        raise ScenarioError(
            f"--set {key}: the scenario's {sec} = {toml_value(table)} is not a table; "
            f"allowed: a [{sec}] table"
        )
    table[name] = parse_value(value.strip())


def _override_layer(raw: dict, key: str, sec: str, rest: str, value: str) -> None:
    index, dot, name = rest.partition(".")
    items = raw.get(sec, [])
    if not isinstance(items, list) or not all(isinstance(x, dict) for x in items):
        raise ScenarioError(
            f"--set {key}: the scenario's {sec} = {toml_value(items)} is not a list of "
            f"tables; allowed: [[{sec}]] tables"
        )
    if not items:  # (a session's note: "expected ... with the scenario has no ...")
        raise ScenarioError(f"--set {key}: the scenario has no [[{sec}]] table to set; allowed: "
                            f"a scenario with [[{sec}]] tables (a drilling's)")  # fmt: skip
    if not (index.isdigit() and 1 <= int(index) <= len(items) and dot and name):
        raise ScenarioError(
            f"--set {key}: expected {sec}.N.key=value with N from 1 to {len(items)} (the "
            f"scenario's [[{sec}]] tables), e.g. {sec}.1.thickness_mm=6"
        )
    allowed = [f.name for f in dataclasses.fields(LISTS[sec])]
    if name not in allowed:
        raise ScenarioError(
            f"--set {key}: unknown key '{name}' in [[{sec}]]; allowed: {', '.join(allowed)}"
        )
    items[int(index) - 1][name] = parse_value(value.strip())


def to_toml(sc: Scenario) -> str:
    """The scenario as TOML with each key's unit and meaning as a comment."""
    lines = [f"name = {toml_value(sc.name)}", f"description = {toml_value(sc.description)}"]
    for sec, cls in SECTIONS.items():
        lines += ["", f"[{sec}]"]
        obj = getattr(sc, sec)
        for f in dataclasses.fields(cls):
            unit = (
                SECTION_UNITS.get(sec, f.metadata["unit"])
                if f.name == "value"
                else f.metadata["unit"]
            )
            lines.append(
                f"{f.name} = {toml_value(getattr(obj, f.name))}  # {unit}: {f.metadata['doc']}"
            )
    for layer in sc.layers:
        lines += ["", "[[layer]]"]
        for f in dataclasses.fields(type(layer)):
            value = toml_value(getattr(layer, f.name))
            lines.append(f"{f.name} = {value}  # {f.metadata['unit']}: {f.metadata['doc']}")
    return "\n".join(lines) + "\n"


_HEADER = re.compile(r"^\s*\[\[?\s*([A-Za-z0-9_.-]+)\s*\]\]?\s*(#.*)?$")


def with_section(text: str, sec: str, sc: Scenario) -> str | None:
    """The scenario file ``text`` with its ``[sec]`` table written anew from ``sc`` (the
    table's own header line kept, comment and all; a file without the table gets it at its
    end) and every line outside the table kept as it was (a user's comments and layout); None
    where that would not read back as ``sc`` (the table spread out, spelled as dotted keys or
    a quoted name, another section changed too)."""

    def table(lines: list[str]) -> tuple[int, int] | None | bool:
        """The table's (header, end) lines; False where it is absent, None where its header
        is there more than once."""
        heads = [k for k, line in enumerate(lines) if _HEADER.match(line)]
        at = [k for k, line in enumerate(lines) if line.strip().startswith(f"[{sec}]")]
        if len(at) != 1 or at[0] not in heads:
            return False if not at else None
        end = next((k for k in heads if k > at[0]), len(lines))
        while end > at[0] + 1 and (not lines[end - 1].strip() or lines[end - 1].lstrip()
                                   .startswith("#")):  # fmt: skip
            end -= 1  # the comments above the next table are that table's
        return at[0], end

    lines, fresh = text.splitlines(), to_toml(sc).splitlines()
    mine, new = table(lines), table(fresh)
    if not new or mine is None:
        return None
    body = fresh[new[0] + 1 : new[1]]
    if mine is False:  # no such table: the new one at the end
        out_lines = lines + ["", fresh[new[0]], *body]
    else:
        out_lines = lines[: mine[0] + 1] + body + lines[mine[1] :]
    out = "\n".join(out_lines) + "\n"
    try:
        again = scenario_from_text(out, sc.name)
    except ScenarioError:
        return None
    return out if again == sc else None
