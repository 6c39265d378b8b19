"""Typed parameter fields: default, unit, meaning and the allowed values, in one place.

Every scenario section is a frozen dataclass whose fields are made with :func:`param`. The
loader validates each value against the field's check, and the README schema table and
``drillsense show`` are generated from the same metadata, so documentation cannot drift.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import Any

Check = Callable[[Any], str | None]
"""A check returns None when the value is allowed, else a phrase saying what is allowed."""


def param(default: Any, unit: str, doc: str, check: Check | None = None) -> Any:
    """A dataclass field with its unit, meaning and validity check in the metadata."""
    meta = {"unit": unit, "doc": doc, "check": check}
    if isinstance(default, list | tuple):
        return dataclasses.field(default_factory=lambda: list(default), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def positive(v: Any) -> str | None:
    return None if _is_number(v) and v > 0 else "a finite number > 0"


def nonnegative(v: Any) -> str | None:
    return None if _is_number(v) and v >= 0 else "a finite number >= 0"


def number(v: Any) -> str | None:
    return None if _is_number(v) else "a finite number"


def between(lo: float, hi: float) -> Check:
    def check(v: Any) -> str | None:
        return None if _is_number(v) and lo <= v <= hi else f"a number in [{lo:g}, {hi:g}]"

    return check


def positive_at_most(hi: float, why: str) -> Check:
    def check(v: Any) -> str | None:
        return None if _is_number(v) and 0 < v <= hi else f"a number in (0, {hi:g}] ({why})"

    return check


def positive_even_int(v: Any) -> str | None:
    ok = isinstance(v, int) and not isinstance(v, bool) and v > 0 and v % 2 == 0
    return None if ok else "a positive even integer (2, 4, 6, ...)"


def positive_int(v: Any) -> str | None:
    ok = isinstance(v, int) and not isinstance(v, bool) and v > 0
    return None if ok else "a positive integer"


def nonnegative_int(v: Any) -> str | None:
    ok = isinstance(v, int) and not isinstance(v, bool) and v >= 0
    return None if ok else "an integer >= 0"


def int_between(lo: int, hi: int) -> Check:
    def check(v: Any) -> str | None:
        ok = isinstance(v, int) and not isinstance(v, bool) and lo <= v <= hi
        return None if ok else f"an integer in [{lo}, {hi}]"

    return check


def one_of(*choices: str) -> Check:
    def check(v: Any) -> str | None:
        return None if v in choices else "one of " + ", ".join(f'"{c}"' for c in choices)

    return check


def number_list(v: Any) -> str | None:
    ok = isinstance(v, list) and all(_is_number(x) for x in v)
    return None if ok else "a list of finite numbers"


def string_list(choices: Sequence[str]) -> Check:
    def check(v: Any) -> str | None:
        ok = isinstance(v, list) and all(x in choices for x in v)
        return None if ok else "a list of " + ", ".join(f'"{c}"' for c in choices)

    return check


def text(v: Any) -> str | None:
    return None if isinstance(v, str) else "a string"


def field_specs(cls: type) -> dict[str, dataclasses.Field]:
    """The fields of a parameter dataclass by name."""
    return {f.name: f for f in dataclasses.fields(cls)}
