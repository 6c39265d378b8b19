"""Campaigns (issue 12, first part): deterministic draws, stored rows, resume, summary."""

from __future__ import annotations

import math

import pytest

from drillsense.campaign import draw_values, load_spec, read_rows, run_campaign, summary, wilson

from .conftest import cli

SPEC = """
base = "paper-torque"
runs = 4
seed = 7
[draw]
"sensors.current_noise_std" = { dist = "lognormal", median = 0.01, sigma = 0.5, high = 0.05 }
"observer.kind" = { dist = "choice", values = ["pid", "eso"] }
"sim.t_end" = { dist = "fixed", value = 4.5 }
"""


@pytest.fixture
def spec(tmp_path):
    path = tmp_path / "spec.toml"
    path.write_text(SPEC)
    return load_spec(path)


def test_a_run_is_drawn_from_seed_and_number_alone(spec):
    assert draw_values(spec, 3) == draw_values(spec, 3)
    later = [draw_values(spec, k) for k in (3, 2, 1, 0)]
    assert later[::-1] == [draw_values(spec, k) for k in range(4)]
    assert draw_values(spec, 0) != draw_values(spec, 1)
    assert all(v["sensors.current_noise_std"] <= 0.05 for v in later)


def test_rank_correlation_finds_the_driver():
    from drillsense.campaign import drivers

    rows = [{"draw:a": float(k), "draw:b": float((7 * k) % 5), "plunge_mm": 0.1 * k,
             "reached:breakthrough": 1, "detected:breakthrough": int(k < 6)}
            for k in range(10)]  # fmt: skip
    d = drivers(rows)
    assert d["a"]["plunge"] == pytest.approx(1.0) and d["a"]["missed"] > 0.7
    assert abs(d["b"]["plunge"]) < 0.5


def test_wilson_interval_against_its_formula():
    lo, hi = wilson(98, 100)
    assert lo == pytest.approx(0.9300, abs=1e-4) and hi == pytest.approx(0.9945, abs=1e-4)
    assert wilson(0, 0) == (None, None)


def test_resume_after_a_lost_batch_equals_an_uninterrupted_campaign(spec, tmp_path):
    whole = run_campaign(spec, tmp_path / "a", batch=2)
    part = tmp_path / "b"
    run_campaign(spec, part, batch=2)
    sorted(part.glob("part-*.parquet"))[-1].unlink()  # the batch in flight when killed
    assert len(read_rows(part)) == 2
    resumed = run_campaign(spec, part, resume=True, batch=2)
    assert resumed == whole
    s = summary(whole)
    assert s["runs"] == 4 and s["errors"] == 0
    assert set(s["drivers"]) <= {"sensors.current_noise_std"}  # numeric draws only
    assert s["detection"]["breakthrough"]["reached"] == 4


@pytest.mark.parametrize(
    "text, words",
    [
        (SPEC + '"motor.RR" = { dist = "fixed", value = 1 }\n', "RR"),
        (SPEC + '"motor.R" = { dist = "gamma", k = 1 }\n', "dist"),
        (SPEC + '"motor.R" = { dist = "uniform", low = 3, high = 2 }\n', "low"),
        (SPEC.replace("runs = 4", "runs = 0"), "runs"),
        ("runs = 3\n", "base"),
    ],
)
def test_a_bad_spec_is_refused_in_one_line_before_any_run(text, words, tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    r = cli("campaign", str(path), "--out", str(tmp_path / "o"))
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and words in lines[0], r.stderr
    assert not list((tmp_path / "o").glob("part-*")) if (tmp_path / "o").exists() else True


def test_campaign_from_the_command_line(tmp_path):
    path = tmp_path / "spec.toml"
    path.write_text(SPEC.replace("runs = 4", "runs = 2"))
    assert "run 0:" in cli("campaign", str(path), "--dry-run").stdout
    r = cli("campaign", str(path), "--out", str(tmp_path / "o"))
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "o" / "campaign.json").exists() and "detected breakthrough" in r.stdout
    assert not math.isnan(summary(read_rows(tmp_path / "o"))["false_events_per_run"])
