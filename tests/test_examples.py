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
