"""The layers along the drill's axis: ``[[layer]]`` tables, each a material and a thickness.

A material is a preset name (:data:`.materials.MATERIALS`) or an inline table of its own law
(``torque_nmm`` and ``thrust_n`` at the reference bit, speed and feed, with the other keys of
:class:`.materials.Material` optional). The first layer's top is depth 0; the tip starts at
``feed.start_mm``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from ..params import param, positive
from .materials import FEED_EXPONENT, MATERIALS, Material

KINDS = ("cortical", "cancellous", "soft")
_MATERIAL_KEYS = {f.name: f for f in dataclasses.fields(Material)}


def material_check(v: Any) -> str | None:
    """A preset name, or a table with torque_nmm and thrust_n (> 0) and known keys."""
    allowed = f"a preset ({', '.join(MATERIALS)}) or a table with torque_nmm and thrust_n"
    if isinstance(v, str):
        return None if v in MATERIALS else allowed
    if not isinstance(v, dict):
        return allowed
    missing = [k for k in ("torque_nmm", "thrust_n") if k not in v]
    if missing:
        return f"{allowed}; this table has no {' and no '.join(missing)}"
    for key, value in v.items():
        if key not in _MATERIAL_KEYS:
            return f"{allowed}; unknown key '{key}' (allowed: {', '.join(_MATERIAL_KEYS)})"
        if key == "kind":
            if value not in KINDS:
                return f"kind one of {', '.join(KINDS)}"
        elif key in ("source", "assumed"):
            if not isinstance(value, str):
                return f"{key} a string"
        elif not (isinstance(value, int | float) and not isinstance(value, bool)
                  and math.isfinite(value)):  # fmt: skip
            return f"{key} a finite number"
        elif key in ("torque_nmm", "thrust_n", "diameter_mm", "speed_rpm", "feed_mm_s",
                     "feed_exponent") and value <= 0:  # fmt: skip
            return f"{key} > 0"
    return None


@dataclass(frozen=True)
class LayerParams:
    """One layer along the axis."""

    material: Any = param(
        "human-cortical", "-", "a preset name or a table of its own law", material_check
    )
    thickness_mm: float = param(7.0, "mm", "thickness along the drill's axis", positive)
    scale: float = param(
        1.0, "-", "multiplier of the material's torque and thrust: a specimen harder or softer "
        "than its law", positive,
    )  # fmt: skip

    def law(self) -> Material:
        """The layer's cutting law: its preset, or a Material from its own table, with its
        torque and thrust times ``scale``."""
        if isinstance(self.material, str):
            law = MATERIALS[self.material]
        else:
            given = {k: (float(v) if isinstance(v, int) else v) for k, v in self.material.items()}
            law = Material(**{"feed_exponent": FEED_EXPONENT, **given})
        if self.scale == 1.0:
            return law
        return dataclasses.replace(law, torque_nmm=law.torque_nmm * self.scale,
                                   thrust_n=law.thrust_n * self.scale)  # fmt: skip


def bounds(layers: tuple[LayerParams, ...]) -> list[tuple[float, float]]:
    """Each layer's top and bottom depth (m)."""
    out, at = [], 0.0
    for layer in layers:
        out.append((at, at + 1e-3 * layer.thickness_mm))
        at += 1e-3 * layer.thickness_mm
    return out


def far_cortex(layers: tuple[LayerParams, ...]) -> tuple[float, float] | None:
    """The top and the exit surface (m) of the last cortical layer, if any."""
    hard = [b for layer, b in zip(layers, bounds(layers), strict=True)
            if layer.law().kind == "cortical"]  # fmt: skip
    return hard[-1] if hard else None


def transitions(layers: tuple[LayerParams, ...]) -> list[tuple[float, str]]:
    """The tissue transitions along the path, (depth, kind), the tip crossing a boundary:
    into a cortex; out of a cortex into cancellous bone, or out of the last cortex
    (breakthrough: the tip emerges, the full diameter follows a tip's length later)."""
    out = []
    kinds = [layer.law().kind for layer in layers]
    last_cortex = max((i for i, k in enumerate(kinds) if k == "cortical"), default=-1)
    for i, ((top, bottom), kind) in enumerate(zip(bounds(layers), kinds, strict=True)):
        if kind == "cortical" and (i == 0 or kinds[i - 1] != "cortical"):
            out.append((top, "enter_cortical"))
        elif kind == "cancellous" and 0 < i != last_cortex + 1 and kinds[i - 1] == "cortical":
            out.append((top, "enter_cancellous"))  # past the last cortex: the breakthrough
        if i == last_cortex:
            out.append((bottom, "breakthrough"))
    return out
