"""Figures: true against observed disturbance, as the paper's Figs 4-5, with speed and current.

A figure draws a :class:`Plot`, plain data taken from a run, so that a process that only
draws (``drillsense reproduce`` forks one) needs no more than matplotlib and numpy.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

RPM = 30.0 / np.pi
EVENT_COLOURS = {
    "enter_cortical": "tab:red",
    "enter_cancellous": "tab:green",
    "breakthrough": "black",
}


@dataclass
class Plot:
    """What a figure shows of a run: its name, logged signals by name, events, and the times
    of the true tissue transitions."""

    name: str
    data: dict[str, np.ndarray]
    events: list[dict] = field(default_factory=list)
    transitions: list[float] = field(default_factory=list)

    def __getitem__(self, key: str) -> np.ndarray:
        return self.data[key]

    @classmethod
    def of(cls, res: Any, **extra: np.ndarray) -> Plot:
        """A run's plot (a :class:`~drillsense.result.SimulationResult`), with extra signals."""
        sc = res.scenario
        return cls(sc.name, {**res.data, **extra}, list(res.events), list(sc.tissue.t))


def save(fig, path: Path) -> None:
    """A PNG written whole or not at all (PNG at compression 1: 3x faster to encode)."""
    from .atomic import atomic

    with atomic(Path(path)) as tmp:
        fig.savefig(tmp, dpi=100, pil_kwargs={"compress_level": 1})


def warm_up(target) -> None:
    """Draw a tiny figure with text into ``target``: loads fonts and the renderer."""
    fig = Figure(figsize=(1, 1))
    ax = fig.subplots()
    ax.plot([0, 1], [0, 1], label="x")
    ax.legend()
    ax.set_title("warm-up")
    fig.savefig(target, format="png", dpi=20)


def _events(ax, res: Plot) -> None:
    for tt in res.transitions:
        ax.axvline(tt, color="0.75", lw=0.8, ls=":")
    for ev in res.events:
        ax.axvline(ev["t"], color=EVENT_COLOURS.get(ev["kind"], "tab:purple"), lw=1.0, ls="--")


def disturbance_figure(res: Plot, path: Path, quantity: str, title: str) -> Path:
    """Three panels: the disturbance (true vs observed), the speed, the phase currents."""
    t = res["t"]
    # a Figure, not pyplot: no global state, safe in threads and in a background process
    fig = Figure(figsize=(9, 8))
    axes = fig.subplots(3, 1, sharex=True, height_ratios=[2, 1, 1])
    ax = axes[0]
    if quantity == "torque":
        ax.plot(t, res["T_L"], color="tab:blue", lw=2, label="applied load torque $T_L$")
        ax.plot(t, res["T_hat"], color="tab:orange", lw=1.5, label=r"observed $\hat T$")
        ax.set_ylabel("torque (N·m)")
    else:
        ax.plot(t, res["B"], color="tab:blue", lw=2, label="applied friction $B$")
        ax.plot(t, res["B_hat"], color="tab:orange", lw=1.5, label=r"observed $\hat B$")
        ax.set_ylabel("viscous friction (N·m·s/rad)")
    _events(ax, res)
    ax.plot([], [], color="0.5", ls="--", label="detected events (dashed), truth (dotted)")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    axes[1].plot(t, res["omega"] * RPM, color="tab:green", lw=1, label="speed")
    axes[1].plot(t, res["omega_ref"] * RPM, color="0.3", lw=0.8, ls="--", label="reference")
    axes[1].set_ylabel("speed (rpm)")
    axes[1].legend(loc="upper right", fontsize=8)
    axes[1].grid(alpha=0.3)
    for name, colour in (("i_a", "tab:blue"), ("i_b", "tab:orange"), ("i_c", "tab:green")):
        axes[2].plot(t, res[name], color=colour, lw=0.5, label=name)
    axes[2].set_ylabel("phase current (A)")
    axes[2].set_xlabel("time (s)")
    axes[2].legend(loc="upper right", fontsize=8, ncol=3)
    axes[2].grid(alpha=0.3)
    # fixed margins: tight_layout draws the figure a second time, most of its cost
    fig.subplots_adjust(left=0.09, right=0.98, top=0.95, bottom=0.07, hspace=0.1)
    save(fig, path)
    return path


def draw(plot: dict, path: Path, quantity: str, title: str) -> Path:
    """:func:`disturbance_figure` of a plot given as its fields (a job for a drawing
    process, which needs nothing of drillsense but this module)."""
    return disturbance_figure(Plot(**plot), path, quantity, title)


def run_figure(res: Any, path: Path) -> Path:
    """The figure of ``drillsense run``: torque or friction, whichever the scenario varies,
    in time; a drilling run against depth (:mod:`.depth_figure`)."""
    sc = res.scenario
    if sc.drilling:
        from .depth_figure import depth_figure

        return depth_figure(res, path)
    quantity = "friction" if len(set(sc.friction.value)) > 1 and not sc.load.jumps() else "torque"
    return disturbance_figure(
        Plot.of(res), path, quantity, f"{sc.name}: true vs observed {quantity}"
    )


def compare_figure(runs: list[Plot], names: list[str], path: Path) -> Path:
    """The estimates of every observer over the truth (each plot's "T_d"), with a zoom on the
    first transition."""
    # a drilling stops at each one's detection (by position: a Plot's == compares its arrays)
    longest = max(range(len(runs)), key=lambda k: len(runs[k]["t"]))
    res0 = runs[longest]
    # each run drills on until its own stop, so past the first stop the truth is one run's
    truth = "true disturbance $T_d$" + (
        f" ({names[longest]}'s run, the longest)" if len({len(r["t"]) for r in runs}) > 1 else ""
    )
    fig = Figure(figsize=(9, 7))
    axes = fig.subplots(2, 1, height_ratios=[3, 2])
    for ax in axes:
        for name, res in zip(names, runs, strict=True):
            ax.plot(res["t"], res["T_hat"], lw=1.0, label=name)
        # drawn over the estimates, so a noisy one does not hide it
        ax.plot(res0["t"], res0["T_d"], color="black", lw=1.5, label=truth)
        for tt in res0.transitions:
            ax.axvline(tt, color="0.75", lw=0.8, ls=":")
        ax.grid(alpha=0.3)
        ax.set_ylabel("torque (N·m)")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title(f"{res0.name}: observers compared on the same drilling and noise")
    t0 = res0.transitions[0] if res0.transitions else 0.0
    axes[1].set_xlim(t0 - 0.05, t0 + 0.35)
    axes[1].set_xlabel("time (s); lower panel: the first transition" if res0.transitions
                       else "time (s); lower panel: the first 0.35 s (no transition)")  # fmt: skip
    fig.subplots_adjust(left=0.09, right=0.98, top=0.95, bottom=0.08, hspace=0.2)
    save(fig, path)
    return path


def sweep_figure(rows: list[dict], path: Path, latency: str = "max_latency_ms") -> Path:
    """Detection latency and estimate noise against the current noise, every observer, with
    their spread over the seeds (bars: one standard deviation; dots: least and largest)."""
    fig = Figure(figsize=(9, 6))
    axes = fig.subplots(1, 2)
    for kind in dict.fromkeys(r["observer"] for r in rows):
        mine = [r for r in rows if r["observer"] == kind]
        x = np.array([r["current_noise_std"] for r in mine])
        for ax, key in zip(axes, (latency, "noise_std"), strict=True):
            m = np.array([np.nan if r[key]["mean"] is None else r[key]["mean"] for r in mine])
            s = np.array([np.nan if r[key]["std"] is None else r[key]["std"] for r in mine])
            ax.errorbar(x, m, yerr=s, marker="o", capsize=3, label=kind)
    axes[0].set_ylabel(f"worst detection latency ({latency.rsplit('_', 1)[1]})")
    axes[1].set_ylabel("estimate noise std (N·m)")
    for ax in axes:
        ax.set_xlabel("current-sensor noise std (A)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.subplots_adjust(left=0.08, right=0.98, top=0.93, bottom=0.1, wspace=0.3)
    fig.suptitle("observers over the current-sensor noise (mean, one std over the seeds)")
    save(fig, path)
    return path


SENSED = {"thrust": ("axial force sensor (N)", 1.0), "depth": ("depth gauge (mm)", 1e3)}
"""A sensor's reading in observe's figure: its axis label and its scale from SI."""


def estimates_figure(t, columns: dict, events: list[dict], path: Path, title: str,
                     sensed: dict | None = None) -> Path:  # fmt: skip
    """``observe``'s figure: T_e and T_hat of a recorded log against time, with the events;
    below, the reading of each sensor the detector read (``sensed``). The torque's axis
    spans the estimate up to the first breakthrough event: a drill braked after it would
    stretch the axis past the drilling's few mN·m (a review found them a thin band)."""
    sensed = sensed or {}
    fig = Figure(figsize=(10, 5 + 2.5 * len(sensed)))
    axes = fig.subplots(1 + len(sensed), 1, sharex=True, squeeze=False)[:, 0]
    ax = axes[0]
    ax.plot(t, 1e3 * columns["T_e"], color="tab:blue", lw=0.3, alpha=0.5, label="T_e (measured)")
    ax.plot(t, 1e3 * columns["T_hat"], color="tab:orange", lw=1.2, label=r"$\hat T$")
    exits = [e["t"] for e in events if e["kind"] == "breakthrough"]
    shown = 1e3 * columns["T_hat"][t <= min(exits)] if exits else np.array([])
    if shown.size > 1 and np.isfinite(shown).all() and np.ptp(shown) > 0:
        pad = 0.15 * np.ptp(shown)
        ax.set_ylim(shown.min() - pad, shown.max() + pad)
    for a in axes:
        for e in events:
            a.axvline(e["t"], color=EVENT_COLOURS.get(e["kind"], "tab:purple"), ls="--", lw=1.0)
        a.grid(alpha=0.3)
    for a, (name, x) in zip(axes[1:], sensed.items(), strict=True):
        label, scale = SENSED.get(name, (name, 1.0))
        a.plot(t, scale * np.asarray(x), color="tab:green", lw=0.8)
        a.set_ylabel(label)
    axes[-1].set_xlabel("time (s)")
    ax.set_ylabel("torque at the motor (mN·m)")
    clipped = "" if ax.get_autoscaley_on() else "; the torque's axis up to the breakthrough"
    ax.set_title(f"{title}: observer over a recorded log; events dashed{clipped}")
    ax.legend(loc="upper right", fontsize=8)
    save(fig, path)
    return path
