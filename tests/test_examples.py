"""The examples run as they are shipped."""

import runpy
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_plunge_over_seeds_prints_its_table(capsys):
    module = runpy.run_path(str(EXAMPLES / "plunge_over_seeds.py"))
    rows = module["main"](1)
    table = capsys.readouterr().out
    assert len(rows) == len(module["CASES"]) and "| `femur-human-robot` | 1/1 |" in table
    soft = next(r for r in rows if r["case"] == "soft-only")
    assert soft["events"] == 0 and soft["p50"] is None


def test_the_c_firmware_loop_gives_the_simulations_events(tmp_path, capsys):
    """The exported C, built into a program fed one sample a line, stops where the simulation
    stopped: on the torque estimate (femur-sheep-robot) and on the force sensor's reading."""
    module = runpy.run_path(str(EXAMPLES / "c_firmware_loop.py"))
    for scenario in ("femur-sheep-robot", "femur-human-force"):
        got = module["main"](scenario, folder=tmp_path / scenario)
        assert got["c"] == got["kernel"] and got["c"][-1][0] == "breakthrough"
    assert capsys.readouterr().out.count("the same events") == 2
