"""The figure of a drilling run against depth: the layers shaded, the torque at the motor and
its estimate, the thrust and the torque at the bit, the feed, the events, the stop and the
plunge, with a zoom on the far cortex's exit."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from .figures import EVENT_COLOURS, save

LAYER_COLOURS = {"cortical": "#e8d9b5", "cancellous": "#f3ecd9", "soft": "#f7e1e1"}


def _layers(ax, layers: list[tuple[float, float, str]]) -> None:
    for top, bottom, kind in layers:
        ax.axvspan(top, bottom, color=LAYER_COLOURS[kind], lw=0, zorder=0)


def _marks(ax, events: list[tuple[float, str]], stop: float | None, exit_mm: float | None):
    for z, kind in events:
        ax.axvline(z, color=EVENT_COLOURS.get(kind, "tab:purple"), lw=1.0, ls="--")
    if stop is not None:
        ax.axvline(stop, color="tab:purple", lw=1.5)
    if exit_mm is not None:
        ax.axvline(exit_mm, color="0.3", lw=0.8, ls=":")


def depth_figure(res: Any, path: Path) -> Path:
    """Four panels against the tip's depth (mm); see the module's docstring."""
    from ..drilling.layers import bounds

    sc, m = res.scenario, res.metrics.get("drilling", {})
    z = 1e3 * res["depth"]
    layers = [(1e3 * a, 1e3 * b, layer.law().kind)
              for layer, (a, b) in zip(sc.layers, bounds(sc.layers), strict=True)]  # fmt: skip
    events = [(1e3 * float(np.interp(e["t"], res["t"], res["depth"])), e["kind"])
              for e in res.events]  # fmt: skip
    stop, exit_mm, plunge = m.get("stop_depth_mm"), m.get("exit_depth_mm"), m.get("plunge_mm")
    fig = Figure(figsize=(10, 10))
    axes = fig.subplots(4, 1, height_ratios=[2, 1.3, 1, 1.6])
    ax = axes[0]
    ax.plot(z, 1e3 * res["T_L"], color="tab:blue", lw=0.4, alpha=0.5,
            label="load at the motor $T_L$ (flute ripple included)")  # fmt: skip
    ax.plot(z, 1e3 * res["T_hat"], color="tab:orange", lw=1.4, label=r"observed $\hat T$")
    ax.set_ylabel("torque at motor (mN·m)")
    ax.set_title(f"{sc.name}: {sc.feed.mode} feed; events dashed, stop solid purple")
    axes[1].plot(z, res["thrust"], color="tab:brown", lw=0.6, label="thrust (N)")
    axes[1].set_ylabel("thrust (N)", color="tab:brown")
    twin = axes[1].twinx()
    twin.plot(z, 1e3 * res["T_bit"], color="tab:gray", lw=0.4, alpha=0.7)
    twin.set_ylabel("torque at bit (mN·m)", color="tab:gray")
    axes[2].plot(z, 1e3 * res["feed_rate"], color="tab:green", lw=0.8)
    axes[2].set_ylabel("feed (mm/s)")
    axes[2].set_yscale("symlog", linthresh=1.0)
    axes[2].set_xlabel("depth of the tip (mm)")  # a review: the upper panels had no x label
    # Past the deepest tip only the next few mm matter; a stopped drill leaves the rest empty.
    right = min(z.max() + 3.0, layers[-1][1]) if layers else z.max()
    for a in axes[:3]:
        _layers(a, layers)
        _marks(a, events, stop, exit_mm)
        a.grid(alpha=0.3)
        a.set_xlim(z.min(), max(right, z.min() + 1.0))
    axes[0].legend(loc="upper right", fontsize=8)
    _zoom(axes[3], res, z, layers, events, stop, exit_mm, plunge, sc.bit.tip_length)
    fig.subplots_adjust(left=0.08, right=0.92, top=0.96, bottom=0.05, hspace=0.45)
    save(fig, path)
    return path


def _zoom(ax, res, z, layers, events, stop, exit_mm, plunge, tip: float) -> None:
    """The far cortex's exit: the tip emerging over its length, the stop, the plunge."""
    _layers(ax, layers)
    _marks(ax, events, stop, exit_mm)
    ax.plot(z, 1e3 * res["T_L"], color="tab:blue", lw=0.4, alpha=0.5)
    ax.plot(z, 1e3 * res["T_hat"], color="tab:orange", lw=1.4)
    ax.set_ylabel("torque at motor (mN·m)")
    ax.set_xlabel("depth of the tip (mm)")
    ax.grid(alpha=0.3)
    if exit_mm is None:
        ax.set_title("no far cortex on this path")
        return
    tip_mm = 1e3 * tip
    label = f"tip emerging ({tip_mm:.2f} mm): full diameter through at its end"
    ax.axvspan(exit_mm, exit_mm + tip_mm, color="0.6", alpha=0.25, lw=0, label=label)
    deepest = exit_mm + (plunge or 0.0)
    ax.axvline(deepest, color="tab:red", lw=1.5, label=f"deepest tip: plunge {plunge:.2f} mm")
    ax.set_xlim(exit_mm - 2.0, max(exit_mm + tip_mm, deepest) + 1.0)
    ax.set_title("the far cortex's exit")
    ax.legend(loc="upper right", fontsize=8)
