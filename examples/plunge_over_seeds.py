"""The built-in drillings over many seeds: how often each stops in time, and how far it plunges.

One seed proves little: the bone's strength field and the sensors' noise change with it
(the flutes' ripple follows the bit's angle, the same at every seed). This runs every
drilling built-in over seeds 0..N-1 (on all cores) and prints the table of the README's
"Real drilling" section:

    python examples/plunge_over_seeds.py [N]      # N = 30 by default

A run is "in time" when every transition was detected, no event was false and the drill
stopped before the full diameter was through. (Campaigns over any scenario key are issue 12.)
"""

from __future__ import annotations

import sys

import numpy as np

from drillsense import load_scenario, simulate_many

CASES = [
    ("femur-human-robot", []),
    ("femur-sheep-robot", []),
    ("sawbones-robot", []),
    ("femur-human-force", []),
    ("femur-human-hand", []),
    ("femur-human-hand", ["stop.action=none"]),
    ("femur-human-hand", ["sensors.depth_hz=1000"]),  # a depth gauge reads the hand's lunge
    ("soft-only", []),
]


def summary(name: str, sets: list[str], seeds: int) -> dict:
    runs = simulate_many([load_scenario(name, sets + [f"sim.seed={k}"]) for k in range(seeds)])
    drills = [r.metrics["drilling"] for r in runs]
    in_time = [
        d for d in drills
        if d["missed"] == 0 and d["false_events"] == 0 and d["breakthrough_complete"] is not True
    ]  # fmt: skip
    plunge = np.array([d["plunge_mm"] for d in drills if d["plunge_mm"] is not None])
    lat = [t["latency_mm"] for d in drills for t in d["transitions"]
           if t["kind"] == "breakthrough" and t["latency_mm"] is not None]  # fmt: skip
    return {
        "case": name + (" " + " ".join(f"--set {s}" for s in sets) if sets else ""),
        "seeds": seeds,
        "in_time": len(in_time),
        "runs_with_false_events": sum(d["false_events"] > 0 for d in drills),
        "complete": sum(bool(d["breakthrough_complete"]) for d in drills),
        "events": sum(len(r.events) for r in runs),
        "seed0": drills[0]["plunge_mm"],
        "p50": float(np.median(plunge)) if len(plunge) else None,
        "p95": float(np.percentile(plunge, 95)) if len(plunge) else None,
        "max": float(plunge.max()) if len(plunge) else None,
        "lat_p50": float(np.median(lat)) if lat else None,
    }


def _f(x, fmt=".2f") -> str:
    return "-" if x is None else format(x, fmt)


def main(seeds: int = 30) -> list[dict]:
    rows = [summary(name, sets, seeds) for name, sets in CASES]
    print("| case | in time | with a false event | through | plunge seed 0 (mm) | p50 | p95 | max |"
          " breakthrough seen at (mm past the exit, p50) |")  # fmt: skip
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| `{r['case']}` | {r['in_time']}/{r['seeds']} | {r['runs_with_false_events']} | "
              f"{r['complete']} | {_f(r['seed0'])} | {_f(r['p50'])} | {_f(r['p95'])} | "
              f"{_f(r['max'])} | {_f(r['lat_p50'])} |")  # fmt: skip
    return rows


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 30)
