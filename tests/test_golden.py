"""Golden-data regression (paper-torque) and a must-differ check, after gym-electric-motor.

Regenerate deliberately with ``DRILLSENSE_REGEN_GOLDEN=1 make test`` after a physics change,
and say why in the commit.
"""

import json
import os
from pathlib import Path

import numpy as np
import pytest

from drillsense import load_scenario, simulate

GOLDEN = Path(__file__).parent / "golden" / "paper_torque.json"
SIGNALS = ("omega", "i_a", "T_e", "T_hat", "B_hat")
RTOL = 1e-6


def fingerprint(res) -> dict:
    idx = np.arange(0, len(res["t"]), 125)
    out = {name: res[name][idx].tolist() for name in SIGNALS}
    out["t"] = res["t"][idx].tolist()
    out["events"] = [[e["t"], e["kind"]] for e in res.events]
    out["energy_in_J"] = res.energy["electrical_in_J"]
    return out


def compare(a: dict, b: dict) -> list[str]:
    bad = []
    for name in SIGNALS + ("t",):
        x, y = np.asarray(a[name]), np.asarray(b[name])
        scale = max(np.max(np.abs(y)), 1e-12)
        if x.shape != y.shape or np.max(np.abs(x - y)) > RTOL * scale:
            bad.append(name)
    # event times to 1e-9 s, not numpy's default rtol of 1e-5 besides (40 us at 4 s: a
    # review)
    if [e[1] for e in a["events"]] != [e[1] for e in b["events"]] or not np.allclose(
        [e[0] for e in a["events"]], [e[0] for e in b["events"]], rtol=0.0, atol=1e-9
    ):
        bad.append("events")
    if abs(a["energy_in_J"] - b["energy_in_J"]) > RTOL * abs(b["energy_in_J"]):
        bad.append("energy_in_J")
    return bad


def test_golden_regression(paper_torque):
    now = fingerprint(paper_torque)
    if os.environ.get("DRILLSENSE_REGEN_GOLDEN") == "1":
        GOLDEN.parent.mkdir(exist_ok=True)
        GOLDEN.write_text(json.dumps(now))
    golden = json.loads(GOLDEN.read_text())
    assert compare(now, golden) == []


@pytest.mark.parametrize(
    "change", ["observer.kp=0.0082", "motor.J=0.00081", "drive.v_dc=121.0", "motor.poles=6"]
)
def test_must_differ(change):
    """A small change of any physics input moves the fingerprint out of the golden tolerance."""
    golden = json.loads(GOLDEN.read_text())
    res = simulate(load_scenario("paper-torque", [change]))
    assert compare(fingerprint(res), golden) != []
