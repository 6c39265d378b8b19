"""Campaigns (issue 12, first part): deterministic draws, stored rows, resume, summary."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from drillsense.campaign import (
    clustered_wilson,
    draw_values,
    load_spec,
    read_rows,
    run_campaign,
    summary,
    wilson,
)
from drillsense.campaign.summary import targets_of

from .conftest import cli
from .helpers import cortex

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


def test_a_bound_holding_little_of_the_mass_draws_every_run_from_the_truncated_law(tmp_path):
    """Found by a review: bounds 3 standard deviations out (0.13 % of the mass inside) made
    a run in three fail after 1000 rejected draws. Past those, the truncated normal's inverse
    (scipy) draws it: every run within the bounds, the mean the truncated law's (scipy's
    truncnorm.mean, within 4 standard errors over 2000 runs)."""
    from scipy.stats import truncnorm

    path = tmp_path / "tail.toml"
    draw = '{ dist = "normal", mean = 0.1, std = 0.02, low = 0.16, high = 0.3 }'
    path.write_text(
        f'base = "femur-human-robot"\nruns = 40\n[draw]\n"bone.strength_std" = {draw}\n'
    )
    spec = load_spec(path)
    v = np.array([draw_values(spec, k)["bone.strength_std"] for k in range(2000)])
    assert ((0.16 <= v) & (v <= 0.3)).all()
    law = truncnorm(3.0, 10.0, loc=0.1, scale=0.02)
    assert abs(v.mean() - law.mean()) < 4 * law.std() / math.sqrt(len(v))


def test_rank_correlation_finds_the_driver():
    from drillsense.campaign import drivers

    rows = [
        {
            "draw:a": float(k),
            "draw:b": float((7 * k) % 5),
            "plunge_mm": 0.1 * k,
            "reached:breakthrough": 1,
            "detected:breakthrough": int(k < 12),
        }
        for k in range(20)
    ]  # fmt: skip (8 misses: at least MIN_CASES)
    d = drivers(rows)
    assert d["a"]["plunge"] == pytest.approx(1.0) and d["a"]["missed"] > 0.7
    assert abs(d["b"]["plunge"]) < 0.5


def test_wilson_interval_against_its_formula():
    lo, hi = wilson(98, 100)
    assert lo == pytest.approx(0.9300, abs=1e-4) and hi == pytest.approx(0.9945, abs=1e-4)
    assert wilson(0, 0) == (None, None)


def test_the_interval_counts_runs_not_transitions_when_their_misses_come_together():
    """Transitions come in runs: where a run's four are all detected or all missed, the
    evidence is the runs', and the interval is Wilson's over them (m - 1 effective, the
    between-run variance's own degree of freedom); where each run has one transition it is
    Wilson's over the transitions (to m/(m-1))."""
    m = 200
    together = clustered_wilson([4] * 190 + [0] * 10, [4] * m)
    assert together["rate"] == 0.95
    assert together["design_effect"] == pytest.approx(4 * m / (m - 1))
    assert together["ci95"] == pytest.approx(list(wilson(0.95 * (m - 1), m - 1)))
    single = clustered_wilson([1] * 190 + [0] * 10, [1] * m)
    assert single["design_effect"] == pytest.approx(m / (m - 1))
    assert single["ci95"] == pytest.approx(list(wilson(190, m)), abs=2e-4)
    # must-differ: the clustered interval is wider than the one taking transitions apart
    lo, hi = wilson(760, 800)
    assert together["ci95"][0] < lo - 0.01 and together["ci95"][1] > hi
    # no miss: the variance between runs is not measured, and the interval is over the runs
    assert clustered_wilson([4] * m, [4] * m)["ci95"] == pytest.approx(list(wilson(m, m)))
    assert clustered_wilson([1] * m, [1] * m)["ci95"] == pytest.approx(list(wilson(m, m)))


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
        (SPEC + '"motor.Rx" = { dist = "fixed", value = 1.0 }\n', "[draw] motor.Rx: unknown key"),
        ("[motor]\nR = 1.0\n", "has a scenario's [motor], not a spec's keys"),
        (SPEC + '[sweep]\nparameter = "canal_drift"\nvalues = [0.3, 1.5]\n', "canal_drift"),
        # found by a review: each of these ended in a traceback
        ('base = "paper-torque"\ndraw = 3\n', "draw = 3; expected a table ([draw])"),
        ("name = 3\n" + SPEC, "name = 3; expected a string"),
        (None, "built-ins: femur-variability, femur-variability-sensors"),
        (SPEC + "[targets]\ndetection = 99.5\n", "targets.detection = 99.5; expected"),
        (SPEC + "[targets]\nplunge_p99_mm = { robot = -1 }\n", "targets.plunge_p99_mm.robot"),
        (SPEC + "[targets]\nplunge = 1\n", "targets key 'plunge'; allowed"),
    ],
)
def test_a_bad_spec_is_refused_in_one_line_before_any_run(text, words, tmp_path):
    path = tmp_path / "bad.toml"
    if text is not None:
        path.write_text(text)
    # no file: a scenario's name where a spec's is asked (found by a review: "cannot read")
    r = cli("campaign", str(path) if text is not None else "femur-human-robot", "--out",
            str(tmp_path / "o"))  # fmt: skip
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and words in lines[0], r.stderr
    assert not list((tmp_path / "o").glob("part-*")) if (tmp_path / "o").exists() else True


@pytest.mark.parametrize("parameter", ["drift", "canal_drift", "lunge", "spread"])
def test_a_sweep_without_values_takes_its_default_multiples(parameter, tmp_path):
    """Found by a review: without values the check tried the value 1.0 against the
    parameter's range, so the README's [sweep] parameter = "lunge" was refused."""
    path = tmp_path / "s.toml"
    path.write_text(SPEC + f'[sweep]\nparameter = "{parameter}"\n')
    assert load_spec(path)["sweep"] == {"parameter": parameter}
    # a review: campaign.json names it detector.<parameter>, which was refused as written
    path.write_text(SPEC + f'[sweep]\nparameter = "detector.{parameter}"\n')
    assert load_spec(path)["sweep"] == {"parameter": parameter}


def test_campaign_from_the_command_line(tmp_path):
    path = tmp_path / "spec.toml"
    path.write_text(SPEC.replace("runs = 4", "runs = 2"))
    assert "run 0:" in cli("campaign", str(path), "--dry-run").stdout
    r = cli("campaign", str(path), "--out", str(tmp_path / "o"))
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "o" / "campaign.json").exists() and "detected breakthrough" in r.stdout
    assert "[targets]" in r.stdout  # a review: rich had read the text as its markup, and eaten it
    assert not math.isnan(summary(read_rows(tmp_path / "o"))["false_events_per_run"])
    # the same command again: the stored runs are not discarded unasked (found by a review)
    before = sorted(p.stat().st_mtime_ns for p in (tmp_path / "o").glob("part-*"))
    r = cli("campaign", str(path), "--out", str(tmp_path / "o"), "--runs", "1")
    assert r.returncode == 2 and "holds 2 stored runs" in r.stderr and "--fresh" in r.stderr
    assert sorted(p.stat().st_mtime_ns for p in (tmp_path / "o").glob("part-*")) == before
    r = cli("campaign", str(path), "--out", str(tmp_path / "o"), "--runs", "1", "--fresh")
    assert r.returncode == 0, r.stderr
    assert [x["run"] for x in read_rows(tmp_path / "o")] == [0]


# --- issue 12, second part: variants, the sweep, executors, kill and resume ---------------

VARIANTS = """
base = "femur-human-robot"
runs = 4
seed = 3
[draw]
"feed" = { dist = "choice", values = [{ "feed.mode" = "robot" },
                                      { "feed.mode" = "hand", "feed.push_n" = 160.0 }] }
"layer.2.scale" = { dist = "uniform", low = 0.7, high = 1.3 }
"sim.t_end" = { dist = "fixed", value = 3.0 }
"""


def test_a_variant_sets_several_keys_and_a_scale_scales_the_law(tmp_path):
    from drillsense import load_scenario

    path = tmp_path / "v.toml"
    path.write_text(VARIANTS)
    spec = load_spec(path)
    drawn = [draw_values(spec, k) for k in range(8)]
    assert {v["feed.mode"] for v in drawn} == {"robot", "hand"}
    assert all(v["feed.push_n"] == 160.0 for v in drawn if v["feed.mode"] == "hand")
    assert all("feed" not in v for v in drawn)
    law = load_scenario("femur-human-robot", ["layer.2.scale=1.3"]).layers[1].law()
    plain = load_scenario("femur-human-robot").layers[1].law()
    assert law.torque_nmm == pytest.approx(1.3 * plain.torque_nmm)
    assert law.thrust_n == pytest.approx(1.3 * plain.thrust_n)
    bad = VARIANTS.replace('{ "feed.mode" = "robot" }', '"robot"')
    path.write_text(bad)
    with pytest.raises(Exception, match="all values or all"):
        load_spec(path)
    path.write_text(VARIANTS.replace('"feed.push_n" = 160.0', '"feed.pushh" = 1.0'))
    with pytest.raises(Exception, match="pushh"):  # a bad key in a variant, before any run
        load_spec(path)


def _record(t, x, truth: list, det: dict) -> dict:
    """A stored trace of a robot's run sampled at 1 ms (the tip at 1 mm/s), never stopped."""
    import json

    import numpy as np

    return {"run": 0, "trace:dt": 1e-3, "trace:x": x.astype(np.float32).tobytes(),
            "trace:depth": (1e-3 * t).astype(np.float32).tobytes(),
            "trace:truth": json.dumps(truth), "trace:detector": json.dumps(det),
            "trace:hand": False, "trace:stop_t": None}  # fmt: skip


def _trace(drop: float) -> dict:
    """A synthetic record at 1 kHz: soft tissue, a cortex entered at 1 s, its exit at 15 s
    (the baseline has converged, e^-14) where the torque falls by ``drop`` (relative) and
    stays there; the tip at 1 mm/s."""
    import numpy as np

    t = 1e-3 * np.arange(20000)
    x = np.where(t < 1.0, 0.0, 0.01)
    x = np.where(t >= 15.0, 0.01 * (1 - drop), x)
    truth = [(1e-3, "enter_cortical", 1.0), (15e-3, "breakthrough", 15.0)]
    return _record(t, x, truth, {"kind": "cusum", "cortices": 1, "floor": 0.005})


def test_the_sweep_finds_a_drop_below_the_drift_and_not_above_it():
    """The analytic threshold: a sustained relative drop d is an exit when d > drift."""
    from drillsense.campaign import sweep

    out = sweep([_trace(0.35)], "drift", [0.2, 0.3, 0.34, 0.36, 0.5])
    rate = {p["value"]: p["detection_rate"] for p in out["points"]}
    assert rate[0.2] == rate[0.3] == rate[0.34] == 1.0
    assert rate[0.36] == rate[0.5] == 0.5  # the cortex's entry alone
    assert all(p["false_stop_rate"] == 0.0 for p in out["points"])


def test_runs_with_their_own_values_are_swept_at_multiples_of_each_ones_own():
    """Found by a review: the grid and the nominal came from run 0 alone, so where variants
    set the drift apart (femur-variability-sensors: a robot's 0.35, a hand's 0.2) the
    "nominal" point scored every run at run 0's. Two runs, a drop of 0.35 each, their own
    drifts 0.2 and 0.3: at f times its own drift each finds the exit while 0.35 > f * drift
    (f < 1.75 and f < 1.17). Given values replace each run's own: no nominal point then."""
    import json

    from drillsense.campaign import sweep

    runs = [_trace(0.35), _trace(0.35)]
    for run, drift in zip(runs, (0.2, 0.3), strict=True):
        run["trace:detector"] = json.dumps({**json.loads(run["trace:detector"]), "drift": drift})
    out = sweep(runs, "drift")
    assert out["relative"] and out["nominal"] == 1.0 and out["own_values"] == [0.2, 0.3]
    exits = {p["value"]: p["by_kind"]["breakthrough"] for p in out["points"]}
    assert exits == {0.4: 1.0, 0.5: 1.0, 0.6: 1.0, 0.75: 1.0, 1.0: 1.0, 1.25: 0.5, 1.5: 0.5,
                     2.0: 0.0}  # fmt: skip
    fixed = sweep(runs, "drift", [0.25, 0.34, 0.36])
    assert fixed["nominal"] is None and "relative" not in fixed
    assert [p["by_kind"]["breakthrough"] for p in fixed["points"]] == [1.0, 1.0, 0.0]
    # one value among the runs: its multiples, as before
    same = sweep([_trace(0.35)], "drift")
    assert same["nominal"] == 0.2 and "own_values" not in same
    assert [p["value"] for p in same["points"]] == [0.08, 0.1, 0.12, 0.15, 0.2, 0.25, 0.3, 0.4]


def test_the_sweeps_exit_latency_is_the_cusums_analytic_delay():
    """A sustained relative drop d past a converged baseline adds (d - drift) dt to the CUSUM
    at each 1 ms sample, which passes alarm_s (0.01) at the first sample n > 10 / (d - drift):
    the tip, at 1 mm/s, is then n - 1 um past the exit (the first sample is at the exit). Two
    runs (drops of 0.35 and 0.5) give p50 and p99 apart; a third, whose drop comes 0.5 mm
    before its true exit, is a false stop and gives no latency, nor does a run not decided
    when its record ends."""
    import json
    import math

    import numpy as np

    from drillsense.campaign import sweep

    early = _trace(0.5)
    early["trace:truth"] = json.dumps([(1e-3, "enter_cortical", 1.0),
                                       (15.5e-3, "breakthrough", 15.5)])  # fmt: skip
    undecided = {**_trace(0.5), "trace:stop_t": 15.02}  # its own detector stopped it first
    robot = [_trace(0.35), _trace(0.5), early, undecided]
    hand = {**_trace(0.35), "trace:hand": True}
    hand["trace:detector"] = json.dumps({**json.loads(hand["trace:detector"]), "rise": "ignore"})
    out = sweep([*robot, hand], "drift", [0.22, 0.28, 0.38])  # off the ties of 10 / (d - k)
    for p in out["points"]:
        drift = p["value"]
        expect = [1e-3 * math.floor(10.0 / (d - drift)) for d in (0.35, 0.5) if d > drift]
        lat = p["by_feed"]["robot"]["exit_latency_mm"]
        assert lat["runs"] == len(expect)  # not the false stop's, nor the undecided run's
        assert lat["p50"] == pytest.approx(np.percentile(expect, 50), abs=0.5e-3)
        assert lat["p99"] == pytest.approx(np.percentile(expect, 99), abs=0.5e-3)
        assert p["by_feed"]["robot"]["runs_with_false_stops"] == 1
        hand_lat = p["by_feed"]["hand"]["exit_latency_mm"]
        assert (hand_lat is None) == (drift > 0.35)
        assert p["exit_latency_mm"]["runs"] == lat["runs"] + (drift < 0.35)
    p50 = [p["by_feed"]["robot"]["exit_latency_mm"]["p50"] for p in out["points"]]
    assert p50[0] < p50[1] < p50[2]  # must differ: later with the drift


def test_the_sweep_of_the_adaptive_band_drops_the_false_stop_on_a_dip():
    """The adaptive band, off by default (spread 0), swept at its default values: a 25 % dip
    in a cortex that varies by 10 % (white) is a false stop for the fixed band (drift 0.2) and
    for a band of 1-2 standard deviations (0.1-0.2), not for 3 or more (0.3), which still
    find the exit, a drop of 95 %."""
    import numpy as np

    from drillsense.campaign import sweep

    t, x = cortex(0.1, 27.0)
    x = np.where((t >= 15.0) & (t < 15.4), 0.75 * x, x)
    x = np.where(t >= 25.0, 0.001, x)
    truth = [(0.5e-3, "enter_cortical", 0.5), (25e-3, "breakthrough", 25.0)]
    out = sweep([_record(t, x, truth, {"kind": "cusum", "cortices": 1})], "spread")
    false = {p["value"]: p["runs_with_false_stops"] for p in out["points"]}
    assert out["nominal"] == 0.0 and sorted(false) == [0.0, 1.0, 2.0, 3.0, 4.0, 6.0]
    assert false[0.0] == false[1.0] == false[2.0] == 1
    assert false[3.0] == false[4.0] == false[6.0] == 0
    assert all(p["detection_rate"] == 1.0 for p in out["points"] if p["value"] >= 3.0)


@pytest.fixture(scope="module")
def variants_campaign(tmp_path_factory):
    from drillsense.campaign import read_traces, write_outputs

    folder = tmp_path_factory.mktemp("variants")
    path = folder / "v.toml"
    path.write_text(VARIANTS)
    spec = load_spec(path)
    rows = run_campaign(spec, folder / "local")
    return spec, folder, rows, write_outputs(spec, folder / "local", rows), read_traces(
        folder / "local")  # fmt: skip


def test_the_sweep_at_the_nominal_value_agrees_with_the_runs_own_detector(variants_campaign):
    _, folder, rows, result, traces = variants_campaign
    assert len(traces) == 4 and (folder / "local" / "campaign.html").exists()
    check = result["threshold_sweep"]["check"]
    assert check["runs_agreeing"] == check["runs"] == 4  # run by run, as the runs' own
    point = next(p for p in result["threshold_sweep"]["points"] if p["value"] == 0.2)
    assert set(point["by_feed"]) == {"hand", "robot"}
    names = {a["name"] for a in result["acceptance"]}
    assert "detection rate, every transition" in names and "false stops" in " ".join(names)


def test_a_resume_with_fewer_runs_than_stored_summarises_those_runs(variants_campaign, tmp_path):
    """Found by a review: the sweep's check met the stored runs beyond --runs (KeyError)."""
    import shutil

    from drillsense.campaign import write_outputs

    spec, folder, rows, _, _ = variants_campaign
    fewer = tmp_path / "fewer"
    shutil.copytree(folder / "local", fewer)
    got = run_campaign(spec, fewer, 2, resume=True)
    assert got == rows[:2]
    result = write_outputs(spec, fewer, got)
    assert result["runs"] == 2 and result["threshold_sweep"]["check"]["runs"] == 2


def test_a_dask_local_cluster_gives_the_identical_table(variants_campaign):
    spec, folder, rows, _, _ = variants_campaign
    assert run_campaign(spec, folder / "dask", workers=2) == rows


def test_the_local_clusters_workers_run_no_profiler():
    """With no dashboard nobody reads Dask's statistical profiler; it would sample the
    drilling thread under the GIL every 10 ms. The client's own setting is left as it was."""
    import dask
    from dask.distributed import Client

    from drillsense.campaign.executors import local_cluster

    def profiling() -> bool:
        return dask.config.get("distributed.worker.profile.enabled")

    with local_cluster(2) as cluster, Client(cluster) as client:
        assert list(client.run(profiling).values()) == [False, False]
        client.restart()  # as a nanny restarts a worker that died
        assert list(client.run(profiling).values()) == [False, False]
    assert profiling()  # Dask's default, here


def test_a_failed_run_is_a_row_with_its_error_and_the_campaign_goes_on(tmp_path):
    path = tmp_path / "f.toml"
    # a load that drives the motor beyond what the step resolves: that run stops with an error
    load = ('"load" = { dist = "choice", values = [{ "load.t" = [0.0], "load.value" = [0.0] }, '
            '{ "load.t" = [0.0], "load.value" = [-50.0] }] }\n')  # fmt: skip
    path.write_text(SPEC.replace('"sim.t_end"', load + '"sim.t_end"'))
    rows = run_campaign(load_spec(path), tmp_path / "o", batch=1)
    failed = [r for r in rows if r["error"]]
    assert len(rows) == 4 and failed and all("step" in r["error"] for r in failed)
    assert summary(rows)["errors"] == len(failed)
    # the acceptance says so, not "met" over the runs that ran (found by a review)
    first, *others = summary(rows)["acceptance"]
    assert first["name"] == "runs that failed" and first["met"] is False
    n = len(failed)
    want = "the failed run left out" if n == 1 else f"the {n} failed runs left out"
    assert all(want in a["value"] for a in others)
    # a part of one failed run has no metric and no trace, yet every part has the same
    # columns of the same types: a Parquet reader opens the folder as one table
    import pyarrow.dataset as ds
    import pyarrow.parquet as pq

    parts = sorted((tmp_path / "o").glob("part-*.parquet"))
    assert len(parts) == 4 and len({pq.read_schema(p) for p in parts}) == 1
    whole = ds.dataset(parts).to_table().to_pylist()
    keep = [k for k in whole[0] if not k.startswith("trace:")]
    assert sorted(([{k: r[k] for k in keep} for r in whole]), key=lambda r: r["run"]) == rows


def test_parts_of_uneven_runs_have_one_schema_and_keep_every_value(tmp_path):
    """Parts whose runs drew different variants (a profile's points in one, as whole numbers
    or not, none in another) and a failed run: one schema, every value read back by
    pyarrow.dataset; a value its column cannot hold is refused, not truncated."""
    import pyarrow as pa
    import pyarrow.dataset as ds

    from drillsense.campaign.runs import row_types
    from drillsense.campaign.storage import write_part

    path = tmp_path / "u.toml"
    load = ('"load" = { dist = "choice", values = [{ "load.t" = [0.0], "load.value" = [0.0] }, '
            '{ "load.t" = [0, 5], "load.value" = [0, 1] }, { "drive.kp" = 0.5 }] }\n')  # fmt: skip
    path.write_text(SPEC.replace('"sim.t_end"', load + '"sim.t_end"'))
    types = row_types(load_spec(path))
    assert types["draw:load.t"] == "list<float64>" and types["draw:drive.kp"] == "float64"
    runs = [{"run": 0, "draw:load.t": [0, 5], "draw:load.value": [0, 1], "error": ""},
            {"run": 1, "draw:drive.kp": 0.5, "error": "", "plunge_mm": 0.5},
            {"run": 2, "draw:load.t": [0.0, 2.5], "error": "boom"}]  # fmt: skip
    for r in runs:
        write_part(tmp_path, [r["run"]], [r], types)
    parts = sorted(tmp_path.glob("part-*.parquet"))
    got = ds.dataset(parts).to_table().to_pylist()
    assert [r["draw:load.t"] for r in got] == [[0.0, 5.0], None, [0.0, 2.5]]
    assert [r["draw:drive.kp"] for r in got] == [None, 0.5, None]
    assert [r["plunge_mm"] for r in got] == [None, 0.5, None]
    assert read_rows(tmp_path) == [{k: v for k, v in r.items() if not k.startswith("trace:")}
                                   for r in got]  # fmt: skip
    with pytest.raises(pa.ArrowInvalid):
        write_part(tmp_path, [3], [{"run": 3, "false_events": 2.5}], types)


def _stored_parts(folder):
    try:
        return list(folder.glob("part-*.parquet"))
    except FileNotFoundError:  # removed between glob's is_dir and its scandir
        return []


def test_killed_mid_way_then_resumed_equals_an_uninterrupted_campaign(tmp_path):
    """The command line killed (SIGKILL) as soon as its first batch is stored, then resumed."""
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    path = tmp_path / "k.toml"
    path.write_text(VARIANTS.replace("runs = 4", "runs = 12").replace("3.0", "5.0"))
    exe = Path(sys.executable).with_name("drillsense")
    proc = subprocess.Popen([str(exe), "campaign", str(path), "--out", str(tmp_path / "k")],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    deadline = time.monotonic() + 300
    # The folder appears, vanishes (the command's write probe) and appears again: poll it so.
    while not _stored_parts(tmp_path / "k") and time.monotonic() < deadline:
        assert proc.poll() is None, "the campaign ended before its first batch was stored"
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    kept = read_rows(tmp_path / "k")
    assert 0 < len(kept) < 12, "the kill came too late to test a resume"
    r = cli("campaign", str(path), "--out", str(tmp_path / "k"), "--resume")
    assert r.returncode == 0, r.stderr
    whole = run_campaign(load_spec(path), tmp_path / "whole")
    assert read_rows(tmp_path / "k") == whole


def test_a_batch_lost_with_its_worker_is_run_again(variants_campaign):
    """A worker process killed mid-campaign (an existing cluster, --scheduler): its batch is
    re-run by another, and the table is the local one."""
    import os
    import signal

    from dask.distributed import Client, LocalCluster

    spec, folder, rows, _, _ = variants_campaign
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                           dashboard_address=None)  # fmt: skip
    with cluster, Client(cluster) as client:
        pids = client.run(os.getpid)
        killed: list[str] = []

        def kill_one(k: int, n: int) -> None:  # once the first batch is stored
            if k > 0 and not killed:
                busy = [w for w, tasks in client.processing().items() if tasks]
                if busy:
                    os.kill(pids[busy[0]], signal.SIGKILL)  # its nanny starts another
                    killed.append(busy[0])

        got = run_campaign(spec, folder / "lost", batch=1, scheduler=cluster.scheduler_address,
                           done=kill_one)  # fmt: skip
    assert killed, "no worker was busy when the first batch came back"
    assert got == rows


def test_an_existing_cluster_whose_workers_run_other_code_is_refused():
    """Found by a review: the code hash was the client's only. A stand-in client, as a
    scheduler's workers answer client.run."""
    from drillsense.campaign import ClusterError
    from drillsense.campaign.executors import _same_code
    from drillsense.campaign.storage import code_digest

    class Workers:
        def __init__(self, digests):
            self.digests = digests

        def run(self, fn):
            return self.digests

    _same_code(Workers({"tcp://a:1": code_digest(), "tcp://b:1": code_digest()}), "here")
    with pytest.raises(ClusterError, match="1 of 2 workers of here run other drillsense code"):
        _same_code(Workers({"tcp://a:1": code_digest(), "tcp://b:1": "0" * 16}), "here")


@pytest.mark.parametrize(
    "extra, words",
    [
        ('"motor.R" = { dist = "normal", mean = 1.0, std = -1 }\n', "std"),
        ('"motor.R" = { dist = "lognormal", median = "a", sigma = 1 }\n', "median"),
        ('"observer.kind" = { dist = "choice", values = ["pid", "pdi"] }\n', "pdi"),
        ('"motor.R" = { dist = "uniform", low = -1.0, high = 2.0 }\n', "motor.R"),
        ('"sim.seed" = { dist = "fixed", value = 3 }\n', "sim.seed"),
        # a newcomer's review: these named the base file, not the spec's entry
        (
            '"detector.drift" = { dist = "fixed", value = -1 }\n',
            "[draw] 'detector.drift' (run 0's value -1): detector.drift = -1.0 is not allowed",
        ),
        ('"motor.R" = { dist = "uniform", low = 0.1, high = -0.0 }\n', "low"),
        (
            '"motor.L" = { dist = "uniform", low = -1e-3, high = 1e-3 }\n',
            "with run 0's draws (motor.L = ",
        ),
        (
            '"f" = { dist = "choice", values = [{ "feed.mode" = "none" }, '
            '{ "feed.mode" = "walk" }] }\n',
            "[draw] 'f' (",
        ),
        # a second review: a layer's key, and a NaN in a variant (a StopIteration)
        (
            '"g" = { dist = "choice", values = [{ "feed.mode" = "robot", '
            '"feed.rate_mm_s" = nan }] }\n',
            "[draw] 'g' (",
        ),
    ],
)
def test_every_value_a_run_can_meet_is_tried_before_any_run(extra, words, tmp_path):
    """Not run 0's draw only: each choice and each bound, so no run fails on a bad value."""
    path = tmp_path / "bad.toml"
    path.write_text(SPEC.replace('"observer.kind"', "#").replace("[draw]\n", "[draw]\n" + extra))
    with pytest.raises(Exception, match=re.escape(words)) as err:
        load_spec(path)
    assert type(err.value).__name__ == "SpecError"


def test_a_resume_refuses_another_campaigns_runs_and_a_bad_cluster_keeps_them(spec, tmp_path):
    from drillsense.campaign import ClusterError, SpecError

    out = tmp_path / "o"
    first = run_campaign(spec, out, 2)
    other = dict(spec, seed=spec["seed"] + 1)
    with pytest.raises(SpecError, match="another campaign"):
        run_campaign(other, out, 4, resume=True)
    # parts of the earlier layout (no layout in the identity): not resumed into
    import json

    identity = out / "campaign-spec.json"
    stored = json.loads(identity.read_text())
    identity.write_text(json.dumps({k: v for k, v in stored.items() if k != "layout"}))
    with pytest.raises(SpecError, match="layout of its stored parts"):
        run_campaign(spec, out, 4, resume=True)
    # other code (an edit, or a default a base leaves to the code): not resumed into
    identity.write_text(json.dumps(dict(stored, code="0" * 16)))
    with pytest.raises(SpecError, match="drillsense's code"):
        run_campaign(spec, out, 4, resume=True)
    # written before runs_from: the spec's and the base's text, compared as then
    earlier = {k: v for k, v in stored.items() if k != "runs_from"}
    earlier.update(spec=spec["text"] + "\n# changed\n", base=spec["base_text"])
    identity.write_text(json.dumps(earlier))
    with pytest.raises(SpecError, match="the spec or its --set changed"):
        run_campaign(spec, out, 2, resume=True)
    identity.write_text(json.dumps(dict(earlier, spec=spec["text"])))
    assert run_campaign(spec, out, 2, resume=True) == first
    identity.write_text(json.dumps(stored))
    with pytest.raises(ClusterError, match="cannot start or reach"):
        run_campaign(spec, out, 4, scheduler="tcp://127.0.0.1:9")  # nothing listens there
    assert read_rows(out) == first  # the stored runs untouched
    (out / "part-000000.parquet").write_bytes(b"not parquet")
    r = cli("campaign", str(tmp_path / "spec.toml"), "--out", str(out), "--resume")
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "part-000000" in lines[0], r.stderr


def _counted_simulations(monkeypatch) -> list:
    """The scenarios simulated from now on (the local executor's threads run in this
    process)."""
    import drillsense.campaign.runs as runs_module

    ran: list = []
    real = runs_module.simulate
    monkeypatch.setattr(runs_module, "simulate", lambda sc: ran.append(sc) or real(sc))
    return ran


def test_a_resume_goes_on_with_a_comment_the_name_or_the_runs_changed_in_the_spec(
    tmp_path, monkeypatch
):
    """Found by a review: the identity was the spec's text, so a comment, or runs = 3 in the
    file, refused --resume (while --runs 3 on the command line resumed)."""
    path, out = tmp_path / "spec.toml", tmp_path / "o"
    two = SPEC.replace("runs = 4", "runs = 2")
    path.write_text(two)
    first = run_campaign(load_spec(path), out)
    ran = _counted_simulations(monkeypatch)
    path.write_text("# a comment\n" + two.replace("seed = 7", "seed = 7  # kept"))
    assert run_campaign(load_spec(path), out, resume=True) == first and ran == []
    path.write_text('name = "renamed"\n' + SPEC.replace("runs = 4", "runs = 3"))
    rows = run_campaign(load_spec(path), out, resume=True)
    assert len(ran) == 1 and [r["run"] for r in rows] == [0, 1, 2] and rows[:2] == first


def test_a_resume_goes_on_with_a_set_spelled_otherwise_or_a_whole_number_as_a_float(
    tmp_path, monkeypatch
):
    """A session's note: --set motor.R=3 then --set 'motor.R = 3.0', or a draw's 6 then 6.0,
    was another campaign (the same runs). Must-differ: another value is refused."""
    from drillsense.campaign import SpecError

    path, out = tmp_path / "spec.toml", tmp_path / "o"
    one = SPEC.replace("runs = 4", "runs = 1").replace("high = 0.05", "high = 1")
    path.write_text(one)
    first = run_campaign(load_spec(path, ["motor.R=3", "detector.drift=0.2"]), out)
    ran = _counted_simulations(monkeypatch)
    path.write_text(one.replace("high = 1", "high = 1.0"))
    again = load_spec(path, ["detector.drift = 0.20", " motor.R = 3.0"])
    assert run_campaign(again, out, resume=True) == first and ran == []
    with pytest.raises(SpecError, match="the --set overrides changed"):
        run_campaign(load_spec(path, ["motor.R=3.1", "detector.drift=0.2"]), out, resume=True)
    # a review: a seed beyond a float's exact integers is no float (2**53 + 1 had read as 2**53)
    from drillsense.campaign.storage import runs_from

    big = [runs_from(dict(again, seed=2**53 + k))["seed"] for k in (0, 1)]
    assert big[0] != big[1]


def test_a_resume_refuses_another_draw_seed_or_base_value_not_a_comment_in_the_base(tmp_path):
    from drillsense.campaign import SpecError
    from drillsense.io.toml_text import builtin_text

    base, path, out = tmp_path / "base.toml", tmp_path / "spec.toml", tmp_path / "o"
    text = builtin_text("paper-torque")
    base.write_text(text)
    mine = SPEC.replace('"paper-torque"', '"base.toml"').replace("runs = 4", "runs = 1")
    path.write_text(mine)
    first = run_campaign(load_spec(path), out)
    base.write_text("# a comment\n" + text.replace("R = 2.875 ", "R = 2.875 # again"))
    assert run_campaign(load_spec(path), out, resume=True) == first
    for spec_text, base_text, what in (
        (mine.replace("seed = 7", "seed = 8"), text, "the spec's seed"),
        (mine.replace("median = 0.01", "median = 0.02"), text, "the spec's \\[draw\\]"),
        (mine, text.replace("R = 2.875 ", "R = 2.9 "), "the base scenario"),
    ):
        path.write_text(spec_text)
        base.write_text(base_text)
        with pytest.raises(SpecError, match=f"another campaign \\({what} changed"):
            run_campaign(load_spec(path), out, 2, resume=True)
    assert read_rows(out) == first


def test_a_changed_sweep_resumes_and_rescores_the_stored_runs_without_simulating_again(
    tmp_path,
):
    """Found by a review: a [sweep] added to a spec refused --resume, so re-sweeping meant
    --fresh and every run simulated again."""
    import json

    from drillsense.campaign import write_outputs

    path, out = tmp_path / "spec.toml", tmp_path / "o"
    two = VARIANTS.replace("runs = 4", "runs = 2")  # a feed: runs with traces
    path.write_text(two)
    spec = load_spec(path)
    write_outputs(spec, out, run_campaign(spec, out))
    before = {p.name: p.stat().st_mtime_ns for p in out.glob("part-*")}
    path.write_text(two + '[sweep]\nparameter = "spread"\nvalues = [1.5, 4.0]\n')
    r = cli("campaign", str(path), "--out", str(out), "--resume")
    assert r.returncode == 0, r.stderr
    assert {p.name: p.stat().st_mtime_ns for p in out.glob("part-*")} == before
    got = json.loads((out / "campaign.json").read_text())
    assert got["spec"]["sweep"] == {"parameter": "spread", "values": [1.5, 4.0]}
    swept = got["summary"]["threshold_sweep"]
    assert swept["parameter"] == "detector.spread" and swept["runs"] == 2
    assert {1.5, 4.0} <= {p["value"] for p in swept["points"]}


def test_set_fixes_a_key_in_every_run_and_becomes_part_of_the_spec(tmp_path):
    from drillsense.campaign import SpecError
    from drillsense.campaign.spec import scenario_of

    path = tmp_path / "spec.toml"
    path.write_text(SPEC)
    plain, fixed = load_spec(path), load_spec(path, ["detector.spread=3", "motor.R=1.2"])
    assert draw_values(fixed, 2) == draw_values(plain, 2)  # the same draws
    sc, sc0 = scenario_of(fixed, draw_values(fixed, 2)), scenario_of(plain, draw_values(plain, 2))
    assert (sc.detector.spread, sc.motor.R) == (3.0, 1.2) != (sc0.detector.spread, sc0.motor.R)
    assert fixed["text"] != plain["text"]  # --resume tells the two campaigns apart
    assert "# --set detector.spread=3" in fixed["text"]
    for sets, words in (
        (["observer.kind=eso"], "draws it"),
        (["sim.seed=1"], "sim.seed"),
        (["detector.spread=-1"], "detector.spread"),
        (["motor"], "KEY=VALUE"),
        (["motor.R=1", "motor.R = 2"], "given twice"),
    ):
        with pytest.raises(SpecError, match=words):
            load_spec(path, sets)
    # a drawn layer's key in another spelling (layer.02 is layer.2 to the scenario)
    layered = tmp_path / "layered.toml"
    layered.write_text(
        'base = "femur-human-robot"\nruns = 2\n[draw]\n'
        '"layer.2.thickness_mm" = { dist = "uniform", low = 6.0, high = 8.0 }\n'
    )
    for sets, words in (
        (["layer.02.thickness_mm=7"], "draws it"),
        (["layer.2.scale=1.1", "layer.02.scale=1.2"], "given twice"),
    ):
        with pytest.raises(SpecError, match=words):
            load_spec(layered, sets)
    assert load_spec(layered, ["layer.04.scale=1.1"])["sets"] == ["layer.04.scale=1.1"]
    r = cli("campaign", str(path), "--set", "detector.spread=-1", "--dry-run")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    r = cli("campaign", str(path), "--set", "detector.spread=3", "--dry-run")
    assert r.returncode == 0 and "every run: detector.spread=3" in r.stdout, r.stderr
    out = tmp_path / "o"
    run_campaign(plain, out, 1)
    with pytest.raises(SpecError, match="--set"):  # the stored runs were drawn without it
        run_campaign(fixed, out, 2, resume=True)


def test_the_latency_is_given_per_feed_where_pooled_it_falls_between_them():
    """A robot's entry latencies near 0.45 mm and a hand's near 1.0 mm: pooled, the median
    lies between the two (where no run is); per feed, each is its own runs' percentile."""
    import numpy as np

    def row(k: int, mode: str, lat: float) -> dict:
        r = {"run": k, "error": "", "feed_mode": mode, "draw:feed.mode": mode,
             "false_events": 0, "false_stop": False, "plunge_mm": 0.6,
             "breakthrough_complete": False, "drilled_mm": 25.0}  # fmt: skip
        for kind in ("enter_cortical", "enter_cancellous", "breakthrough"):
            r[f"reached:{kind}"] = r[f"detected:{kind}"] = 1
            r[f"latency_mm:{kind}"] = lat
        return r

    rng = np.random.default_rng(0)
    robot = 0.45 + 0.03 * rng.standard_normal(50)
    hand = 1.0 + 0.05 * rng.standard_normal(50)
    rows = [row(k, "robot", x) for k, x in enumerate(robot)]
    rows += [row(50 + k, "hand", x) for k, x in enumerate(hand)]
    s = summary(rows)
    pooled = s["latency_mm"]["enter_cortical"]
    assert robot.max() < pooled["p50"] < hand.min()
    for mode, x in (("robot", robot), ("hand", hand)):
        lat = s["by_feed"][mode]["latency_mm"]["enter_cortical"]
        assert lat["n"] == len(x)
        assert lat["p50"] == pytest.approx(np.percentile(x, 50))
        assert lat["p95"] == pytest.approx(np.percentile(x, 95))
    # the printed table gives them per feed, not pooled
    from rich.console import Console

    from drillsense.cli import _campaign_table

    console = Console(record=True, width=200)
    console.print(_campaign_table({"name": "two feeds"}, s))
    line = next(x for x in console.export_text().splitlines() if "latency enter_cortical" in x)
    h, r = (
        s["by_feed"]["hand"]["latency_mm"]["enter_cortical"],
        s["by_feed"]["robot"]["latency_mm"]["enter_cortical"],
    )
    assert f"hand {h['p50']:.2f} / {h['p95']:.2f}" in line
    assert f"robot {r['p50']:.2f} / {r['p95']:.2f}" in line
    assert f"{pooled['p50']:.2f} /" not in line


def test_a_record_from_before_canal_drift_is_rescored_with_its_own_rule():
    """Its detector, stored without canal_drift, had the canal's band at the drift: the sweep
    and its check re-score it so, not with the newer default (0.3)."""
    import json

    from drillsense.campaign.sweep import detector_of

    old = {"trace:detector": json.dumps({"kind": "cusum", "drift": 0.25})}
    assert detector_of(old).canal_drift == 0.25
    new = {"trace:detector": json.dumps({"kind": "cusum", "drift": 0.25, "canal_drift": 0.4})}
    assert detector_of(new).canal_drift == 0.4


def test_the_sensors_campaign_draws_femur_variabilitys_runs_with_the_sensors_added():
    """femur-variability-sensors is femur-variability run by run, the robot's variant given
    the force sensor and the thrust's detector, the hand's the depth gauge: every other draw
    the same value for each run k."""
    from drillsense.campaign import scenario_of

    plain, gauged = load_spec("femur-variability"), load_spec("femur-variability-sensors")
    added = {"robot": {"sensors.thrust_hz": 1000.0, "sensors.thrust_noise_n": 0.5,
                       "detector.signal": "thrust", "detector.floor": 10.0,
                       "detector.drift": 0.35},
             "hand": {"sensors.depth_hz": 1000.0}}  # fmt: skip
    for k in range(40):
        a, b = draw_values(plain, k), draw_values(gauged, k)
        assert b == {**a, **added[a["feed.mode"]]}
    sc = scenario_of(gauged, draw_values(gauged, 0))
    assert sc.feed.mode == "hand" and sc.detector.feed_exit(True, sc.sensors.depth_hz > 0)


def test_the_code_hash_follows_the_sources_contents_not_their_times(tmp_path):
    """A fresh clone (other times) resumes; an edit of a default does not."""
    import os
    import shutil
    from pathlib import Path

    import drillsense
    from drillsense.campaign.storage import code_digest

    src = Path(drillsense.__file__).parent
    copy = tmp_path / "drillsense"
    shutil.copytree(src, copy, ignore=shutil.ignore_patterns("__pycache__"))
    assert code_digest(copy) == code_digest(src)
    detection = copy / "detection.py"
    os.utime(detection, (1.0, 1.0))
    assert code_digest(copy) == code_digest(src)
    detection.write_text(detection.read_text() + "\n# a default changed\n")
    assert code_digest(copy) != code_digest(src)


def test_runs_that_end_undecided_are_said_and_left_out_of_every_figure():
    """Found by two reviews: 9 of 20 runs that ended (sim.t_end) with the tip still in bone
    were scored as passes ("false stops 0/20 met"), one cut off 0.17 mm past the exit as a
    missed breakthrough, and their 0 mm moved the plunge's rank correlation; a negative
    drilled_mm (a tip that never reached the bone) counted too. Must-differ: a run whose
    full diameter went through unseen is a miss, decided, and a stopped run is decided."""
    base = {"error": "", "feed_mode": "robot", "reached:enter_cortical": 1,
            "detected:enter_cortical": 1, "breakthrough_complete": False}  # fmt: skip
    done = [dict(base, run=k, **{"reached:breakthrough": 1, "detected:breakthrough": 1,
                                 "plunge_mm": 0.5 + 0.01 * k, "false_stop": False,
                                 "stopped": True, "false_events": 1, "drilled_mm": 20.0,
                                 "draw:feed.rate_mm_s": 1.0 + 0.1 * k})
            for k in range(6)]  # fmt: skip
    short = [dict(base, run=10 + k, **{"reached:breakthrough": 0, "detected:breakthrough": 0,
                                       "plunge_mm": 0.0, "false_stop": False, "stopped": False,
                                       "false_events": 0, "drilled_mm": 10.0,
                                       "draw:feed.rate_mm_s": 0.1 * k})
             for k in range(3)]  # fmt: skip
    cut = dict(short[0], run=20, **{"reached:breakthrough": 1, "plunge_mm": 0.17})
    s = summary(done + short + [cut])
    assert s["undecided"] == 4 and s["false_stop_rate"]["of"] == 6
    assert s["detection"]["breakthrough"]["reached"] == 6  # the cut-off run's exit left out
    first = s["acceptance"][0]
    assert "ended undecided" in first["name"] and first["met"] is False
    assert first["value"].startswith("4 of 10")
    assert s["drivers"]["feed.rate_mm_s"]["plunge"] == pytest.approx(1.0)  # the 6 that exited
    unseen = dict(cut, run=21, breakthrough_complete=True, plunge_mm=5.0)  # through: a miss
    stopped = dict(short[0], run=22, stopped=True)  # a gauge's stop, say: decided
    assert summary(done + [unseen, stopped])["undecided"] == 0
    assert "ended undecided" not in summary(done)["acceptance"][0]["name"]
    never = dict(done[0], run=30, drilled_mm=-6.0)  # a tip that never reached the bone
    assert summary(done + [never])["false_events_per_10mm"] == pytest.approx(7 / 12)


def test_bounds_that_hold_none_of_a_draw_are_refused_and_show_prints_a_campaign(tmp_path):
    """Found by a review: normal(1, 0.01) within [5, 6] drew 5.0000 in every run, said
    nowhere; `drillsense show femur-variability` was refused as no built-in."""
    path = tmp_path / "far.toml"
    draw = '{ dist = "normal", mean = 1.0, std = 0.01, low = 5.0, high = 6.0 }'
    path.write_text(f'base = "femur-human-robot"\nruns = 4\n[draw]\n"feed.rate_mm_s" = {draw}\n')
    r = cli("campaign", str(path), "--dry-run")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "hold 0 of the normal distribution" in r.stderr
    r = cli("show", "femur-variability")
    assert r.returncode == 0 and 'base = "femur-human-robot"' in r.stdout


def test_a_sweep_whose_parameter_moves_nothing_says_so():
    """Found by a review: `threshold` (the level detector's) swept over cusum runs gave a
    flat curve and no word. Must-differ: the drift, which moves it, has no note."""
    from drillsense.campaign import sweep

    flat = sweep([_trace(0.35)], "threshold", [0.1, 0.4, 1.0])
    assert "may not act" in flat["note"]
    assert "note" not in sweep([_trace(0.35)], "drift", [0.2, 0.3, 0.36, 0.5])


def test_a_record_that_ends_undecided_is_unscorable_in_the_sweep():
    """Found by a review: the sweep scored a run that ended with no stop and the bit not
    through as decided, no false stop, where the summary left it out. Must-differ: the same
    record with the bit through is a missed exit, decided."""
    from drillsense.campaign import sweep

    shallow = _trace(0.1)  # a drop within the drift: no breakthrough event at 0.2
    out = sweep([dict(shallow, complete=False)], "drift", [0.2])
    assert out["points"][0]["unscorable"] == 1
    assert sweep([dict(shallow, complete=True)], "drift", [0.2])["points"][0]["unscorable"] == 0


def test_a_drill_with_no_stop_is_scored_by_the_stop_it_would_have_made():
    """Found in a session's check: `--set stop.action=none` printed "false stops 0/24 met"
    beside its own sweep's 16.67 % at the same detector (and its check 20/24 runs agreeing).
    Must-differ: the same events under a stopping drill that did not stop are no false stop,
    and a breakthrough event after the exit is none under either."""
    from drillsense.campaign.runs import _false_stop
    from drillsense.campaign.summary import summary

    exit_row = {"kind": "breakthrough", "t_true": 2.0, "t_event": 2.1}
    early = {
        "transitions": [exit_row],
        "stop_t": None,
        "false": [{"t": 1.2, "kind": "breakthrough"}, {"t": 0.5, "kind": "enter_cortical"}],
    }
    assert _false_stop(early, no_stop=True)
    # a stopping drill whose stop fell after sim.t_end (its event within delay_ms of it) is
    # scored alike (a session's notes: the summary read none where the sweep read one)
    assert _false_stop(early)
    late = dict(early, false=[{"t": 0.5, "kind": "enter_cortical"}])
    assert not _false_stop(late, no_stop=True) and not _false_stop(late)
    unseen = {
        "transitions": [dict(exit_row, t_true=None, t_event=None)],
        "stop_t": None,
        "false": [{"t": 1.2, "kind": "breakthrough"}],
    }  # the tip never reached the exit
    assert _false_stop(unseen, no_stop=True)
    row = {
        "error": "",
        "feed_mode": "robot",
        "reached:breakthrough": 1,
        "detected:breakthrough": 1,
        "plunge_mm": 30.0,
        "breakthrough_complete": True,
        "false_events": 1,
        "drilled_mm": 40.0,
        "stopped": False,
        "false_stop": True,
    }
    s = summary([dict(row, run=0, stop_action="none"), dict(row, run=1, stop_action="none")])
    assert s["false_stops"] == 2 and "no stop" in s["acceptance"][1]["name"]
    # a second review: a false stop with the bit not through (the run went on, no stop) was
    # read as undecided, and emptied: 0/0 false stops
    short = dict(row, run=2, stop_action="none", breakthrough_complete=False,
                 **{"detected:breakthrough": 0})  # fmt: skip
    s = summary([short])
    assert s["undecided"] == 0 and s["false_stops"] == 1 and s["false_stop_rate"]["of"] == 1
    mixed = summary([dict(row, run=0, stop_action="none"), dict(row, run=1, stop_action="brake")])
    assert "no stop" not in mixed["acceptance"][1]["name"]


def test_the_reports_worst_runs_list_the_undecided_ones_as_the_summary_scores_them(tmp_path):
    """Found in a session's notes: a run that ended undecided was nowhere among the report's
    worst runs, and one cut off past the exit could rank among the deepest plunges with its
    exit counted missed. Must-differ: a decided run beside it is listed by its plunge."""
    from drillsense.campaign.outputs import write_outputs

    base = {"error": "", "feed_mode": "robot", "reached:enter_cortical": 1,
            "detected:enter_cortical": 1, "false_events": 0, "drilled_mm": 20.0,
            "false_stop": False}  # fmt: skip
    done = dict(base, run=0, **{"reached:breakthrough": 1, "detected:breakthrough": 1,
                                "plunge_mm": 0.5, "breakthrough_complete": False,
                                "stopped": True})  # fmt: skip
    cut = dict(base, run=1, **{"reached:breakthrough": 1, "detected:breakthrough": 0,
                               "plunge_mm": 9.0, "breakthrough_complete": False,
                               "stopped": False})  # fmt: skip
    write_outputs({"name": "two", "text": ""}, tmp_path, [done, cut])
    text = (tmp_path / "campaign.html").read_text(encoding="utf-8")
    worst = text[text.index('<table id="worst">') :]
    worst = worst[: worst.index("</table>")]
    cells = [[re.sub(r"<[^>]+>", "", c).strip() for c in re.findall(r"<td[^>]*>(.*?)</td>", tr)]
             for tr in re.findall(r"<tr>(.*?)</tr>", worst, re.S)]  # fmt: skip
    by_run = {c[0]: c for c in cells if c}
    assert by_run["1"][2] == "undecided" and by_run["1"][4] == "0"  # its exit not a miss
    assert by_run["1"][1] != "9.00" and by_run["0"][1] == "0.50"
    assert [c[0] for c in cells if c] == ["0", "1"]  # the decided run's plunge first


def test_the_sweeps_nominal_point_scores_an_undecided_run_as_the_summary_does():
    """Found by a review: a record that ran to its end undecided was left out of the summary
    (its exit and its false stop) but counted in the sweep, its exit missed: 2/8 false stops
    beside the summary's 2/5, while the check agreed run by run. Must-differ: the same record
    with its bit through is a decided miss."""
    from drillsense.campaign import sweep

    decided, shallow = _trace(0.35), dict(_trace(0.1), run=1)  # 0.1: no exit at a drift of 0.2
    p = sweep([decided, dict(shallow, complete=False)], "drift", [0.2])["points"][0]
    assert p["undecided"] == 1 and p["unscorable"] == 1
    assert p["detection_rate"] == 1.0  # 3 of 3: the undecided run's exit left out
    assert p["false_stop_rate"] == 0.0 and p["runs"] == 2
    through = sweep([decided, dict(shallow, complete=True)], "drift", [0.2])["points"][0]
    assert through["undecided"] == 0 and through["detection_rate"] == 0.75


def test_an_event_just_before_the_exit_is_its_detection_and_no_false_stop():
    """Found by a review: a breakthrough event up to EARLY_MM (0.05 mm) before the exit is
    matched to it as its detection, and was counted a false stop as well, in the sweep and
    the summary both. Must-differ: an event further before the exit is a false stop."""
    from drillsense.campaign import sweep
    from drillsense.campaign.runs import _false_stop

    t = 1e-3 * np.arange(20000)
    for drop_at, false in ((14.985, False), (14.5, True)):
        x = np.where(t < 1.0, 0.0, 0.01)
        x = np.where(t >= drop_at, 0.001, x)  # a drop of 90 %: seen within a few ms
        truth = [(1e-3, "enter_cortical", 1.0), (15e-3, "breakthrough", 15.0)]
        trace = _record(t, x, truth, {"kind": "cusum", "cortices": 1, "floor": 0.0005})
        p = sweep([trace], "drift", [0.2])["points"][0]
        assert p["false_stop_rate"] == float(false), (drop_at, p)
        assert p["by_kind"]["breakthrough"] == (0.0 if false else 1.0)
    exit_row = {"kind": "breakthrough", "t_true": 2.0, "t_event": 1.99}  # matched, 0.01 early
    assert not _false_stop({"transitions": [exit_row], "stop_t": 1.991, "false": []})
    assert not _false_stop({"transitions": [exit_row], "stop_t": None, "false": []}, True)
    early = dict(exit_row, t_event=None)
    assert _false_stop({"transitions": [early], "stop_t": 1.5, "false": []})


def test_a_correlation_with_a_handful_of_misses_is_not_given():
    """Found by a newcomer's review: a single miss in 40 runs read as a rank correlation of
    +0.27 and -0.27 with two drawn values. Must-differ: with as many misses as MIN_CASES the
    correlation is given, and it finds the driver."""
    from drillsense.campaign.summary import MIN_CASES, drivers, drivers_left_out

    def rows(misses: int) -> list[dict]:
        return [{"draw:x": float(k), "draw:y": float((7 * k) % 40),
                 "reached:enter_cortical": 1, "detected:enter_cortical": int(k < 40 - misses),
                 "plunge_mm": None, "false_stop": False} for k in range(40)]  # fmt: skip

    one = rows(1)
    assert all("missed" not in d for d in drivers(one).values())
    assert "1 of 40 runs" in drivers_left_out(one)["missed"]
    many = rows(MIN_CASES)
    assert drivers(many)["x"]["missed"] > 0.5 and "missed" not in drivers_left_out(many)


def test_a_path_with_no_far_cortex_is_never_undecided_and_the_sweep_agrees(tmp_path):
    """Found by a third review: soft tissue only stored breakthrough_complete False, so the
    sweep called every run undecided and its check agreed with 0 of 2 runs."""
    path = tmp_path / "soft.toml"
    from drillsense.campaign.outputs import write_outputs

    draw = '"feed.rate_mm_s" = { dist = "uniform", low = 0.98, high = 1.02 }\n'
    path.write_text('base = "soft-only"\nruns = 2\nseed = 0\n[draw]\n'
                    '"sim.t_end" = { dist = "fixed", value = 1.0 }\n' + draw)  # fmt: skip
    spec = load_spec(path)
    rows = run_campaign(spec, tmp_path / "out")
    result = write_outputs(spec, tmp_path / "out", rows)
    assert all(r["breakthrough_complete"] is None for r in rows)
    assert result["threshold_sweep"]["check"]["runs_agreeing"] == 2
    assert all(p["undecided"] == 0 for p in result["threshold_sweep"]["points"])


def test_a_depth_stop_before_the_exit_is_planned_and_scored_alike_online_and_offline(tmp_path):
    """Found in a session's notes: a depth stop (stop.at_depth_mm) before the exit counted as
    a false stop in the summary while the sweep called the run unscorable (its check 0 of 2),
    and the braking after the stop read as the canal, a false event in every run."""
    from drillsense.campaign.outputs import write_outputs

    path = tmp_path / "depth.toml"
    path.write_text('base = "femur-human-robot"\nruns = 2\nseed = 0\n[draw]\n'
                    '"stop.at_depth_mm" = { dist = "fixed", value = 5.0 }\n'
                    '"sim.t_end" = { dist = "fixed", value = 6.0 }\n'
                    '"sensors.current_noise_std" = { dist = "uniform", low = 0.003, '
                    'high = 0.01 }\n')  # fmt: skip
    spec = load_spec(path)
    rows = run_campaign(spec, tmp_path / "out")
    result = write_outputs(spec, tmp_path / "out", rows)
    assert [r["stopped_by"] for r in rows] == ["depth", "depth"]
    assert not any(r["false_stop"] for r in rows) and result["false_stops"] == 0
    assert result["depth_stops"] == 2 and result["false_events_per_run"] == 0.0
    assert result["threshold_sweep"]["check"]["runs_agreeing"] == 2
    assert all(p["unscorable"] == 0 for p in result["threshold_sweep"]["points"])
    assert "depth stop" in (tmp_path / "out" / "campaign.html").read_text(encoding="utf-8")


def test_the_sweep_scores_a_setting_that_stops_before_the_depth_stop_and_one_that_does_not():
    """A record stopped by the depth stop at 10 s, a dip at 8 s: a setting that reads the dip
    as the exit stops there first, a false stop; one that does not reaches the depth stop,
    planned: neither false nor unscorable. Must-differ: the detector's own stop at 10 s is
    unscorable at the setting that does not stop before it."""
    from drillsense.campaign import sweep
    from drillsense.campaign.runs import _false_stop

    t = 1e-3 * np.arange(10006)
    x = np.where(t < 1.0, 0.0, 0.01)
    x = np.where((t >= 8.0) & (t < 8.5), 0.0075, x)  # a 25 % dip for half a second
    truth = [(1e-3, "enter_cortical", 1.0), (15e-3, "breakthrough", None)]
    trace = dict(_record(t, x, truth, {"kind": "cusum", "cortices": 1, "floor": 0.005}),
                 **{"trace:stop_t": 10.001, "trace:depth_stop_t": 10.0})  # fmt: skip
    narrow, wide = sweep([trace], "drift", [0.2, 0.3])["points"]
    assert narrow["false_stop_rate"] == 1.0 and narrow["unscorable"] == 0
    assert wide["false_stop_rate"] == 0.0 and wide["unscorable"] == 0
    assert wide["detection_rate"] == 1.0  # the cortex entered, the exit never reached
    own = sweep([dict(trace, **{"trace:depth_stop_t": None})], "drift", [0.2, 0.3])["points"]
    assert [p["unscorable"] for p in own] == [0, 1]
    # a second review: every run stopped by depth before the exit read as a parameter that
    # may not act on the detector (the dip taken out: both settings score alike)
    flat = dict(trace, **{"trace:x": np.where(t < 1.0, 0.0, 0.01).astype(np.float32).tobytes()})
    note = sweep([flat], "drift", [0.2, 0.3])["note"]
    assert "no run reached the exit before its depth stop" in note and "may not act" not in note
    note = sweep([dict(flat, **{"trace:depth_stop_t": None})], "drift", [0.2, 0.3])["note"]
    assert "depth stop" not in note  # must-differ: the detector's own stop at 10 s
    # a third review: a depth stop before anything was reached read as nothing to score
    short_t = 1e-3 * np.arange(806)
    early = dict(_record(short_t, 0 * short_t, [(1e-3, "enter_cortical", None),
                                                (15e-3, "breakthrough", None)],
                         {"kind": "cusum", "cortices": 1, "floor": 0.005}),
                 **{"trace:stop_t": 0.801, "trace:depth_stop_t": 0.8})  # fmt: skip
    note = sweep([early], "drift", [0.2, 0.3])["note"]
    assert "no run reached the exit before its depth stop" in note, note
    rows = [{"kind": "breakthrough", "t_true": None, "t_event": None}]
    assert not _false_stop({"transitions": rows, "stop_t": 5.001, "false": [],
                            "stop_cause": "depth"})  # fmt: skip
    assert _false_stop({"transitions": rows, "stop_t": 5.001, "false": [],
                        "stop_cause": "detector"})  # fmt: skip


def test_the_reports_worst_runs_say_how_each_run_ended(tmp_path):
    """Found by a review: the worst runs' outcome was blank but for undecided runs and false
    stops, so a run that missed the exit and went through whole read as a plain deep plunge.
    Must-differ: a run stopped on its exit says so."""
    from drillsense.campaign.outputs import write_outputs

    base = {"error": "", "feed_mode": "robot", "reached:enter_cortical": 1,
            "detected:enter_cortical": 1, "false_events": 0, "drilled_mm": 20.0,
            "false_stop": False, "reached:breakthrough": 1, "stopped": True}  # fmt: skip
    rows = [dict(base, run=0, plunge_mm=34.8, breakthrough_complete=True, stopped=False,
                 **{"detected:breakthrough": 0}),
            dict(base, run=1, plunge_mm=0.6, breakthrough_complete=False,
                 **{"detected:breakthrough": 1}),
            dict(base, run=2, plunge_mm=1.9, breakthrough_complete=True,
                 **{"detected:breakthrough": 1})]  # fmt: skip
    write_outputs({"name": "three", "text": ""}, tmp_path, rows)
    text = (tmp_path / "campaign.html").read_text(encoding="utf-8")
    # the least runs a correlation needs, as the summary took it (no copy of its own)
    from drillsense.campaign.summary import MIN_CASES

    assert f"fewer than {MIN_CASES} runs had the outcome" in text
    worst = text[text.index('<table id="worst">') :]
    worst = worst[: worst.index("</table>")]
    cells = [[re.sub(r"<[^>]+>", "", c).strip() for c in re.findall(r"<td[^>]*>(.*?)</td>", tr)]
             for tr in re.findall(r"<tr>(.*?)</tr>", worst, re.S)]  # fmt: skip
    outcome = {c[0]: c[2] for c in cells if c}
    assert outcome == {"0": "exit missed, complete breakthrough",
                       "1": "stopped at the exit",
                       "2": "stopped at the exit, complete breakthrough"}  # fmt: skip


def test_a_spec_sets_its_own_drills_targets_and_the_outputs_say_whose():
    """Found by a review: issue 12's targets (a robot's plunge p99 <= 0.8 mm, for a 3.2 mm
    bit) judged a 4.5 mm bit's campaign, unsaid and unchangeable. Must-differ: without
    [targets] the same rows are judged by issue 12's, and it is said."""
    row = {"error": "", "feed_mode": "robot", "reached:breakthrough": 1,
           "detected:breakthrough": 1, "plunge_mm": 1.2, "breakthrough_complete": False,
           "false_events": 0, "drilled_mm": 30.0, "stopped": True, "false_stop": False}  # fmt: skip
    rows = [dict(row, run=k) for k in range(3)]
    own = summary(rows, "acme", {"plunge_p99_mm": 1.5, "detection": 0.9})
    plunge = next(a for a in own["acceptance"] if "robot plunge" in a["name"])
    assert plunge["target"] == "<= 1.5 mm" and plunge["met"] is True
    assert own["acceptance"][0]["target"] == ">= 90.00 %"
    assert own["targets"]["source"] == (
        "the spec's [targets]; issue 12's for false stops, no complete breakthrough (3.2 mm bit)"
    )
    plain = summary(rows, "acme")
    plunge = next(a for a in plain["acceptance"] if "robot plunge" in a["name"])
    assert plunge["target"] == "<= 0.8 mm" and plunge["met"] is False
    assert plain["targets"]["source"].startswith("issue 12's")
    # a second review: a table naming one feed dropped the other's target, unjudged
    partial = targets_of({"plunge_p99_mm": {"robot": 1.2}})
    assert partial["plunge_p99_mm"] == {"robot": 1.2, "hand": 2.0}
    assert "issue 12's for detection, false stops, no complete breakthrough, hand plunge p99" \
        in partial["source"]  # fmt: skip
    whole = {"detection": 0.9, "false_stops": 0.1, "no_complete_breakthrough": 0.9,
             "plunge_p99_mm": 3.0}  # fmt: skip
    assert targets_of(whole)["source"] == "the spec's [targets]"


def test_a_false_stop_scheduled_after_the_runs_end_is_scored_as_the_sweep_scores_it(tmp_path):
    """Found in a session's notes: a false breakthrough event within delay_ms of sim.t_end
    left no stop within the run, so the summary read no false stop (the run undecided) while
    the sweep read one: its check 0 of 1. The run's end is put 0.5 ms after the false event
    the same drill with no stop sees. Must-differ: a drift that sees no false event leaves
    the run undecided in the sweep, as in the summary."""
    from drillsense import load_scenario, simulate
    from drillsense.campaign.outputs import write_outputs

    path = tmp_path / "late.toml"
    text = ('base = "femur-human-robot"\nruns = 1\nseed = 0\n[draw]\n'
            '"detector.drift" = { dist = "fixed", value = 0.08 }\n')  # fmt: skip
    path.write_text(text + '"sim.t_end" = { dist = "fixed", value = 27.0 }\n')
    seed = draw_values(load_spec(path), 0)["sim.seed"]
    free = load_scenario("femur-human-robot", ["detector.drift=0.08", "stop.action=none",
                                               "sim.t_end=27", f"sim.seed={seed}"])  # fmt: skip
    t_false = simulate(free).metrics["drilling"]["false"][0]["t"]
    path.write_text(text + f'"sim.t_end" = {{ dist = "fixed", value = {t_false + 5e-4!r} }}\n')
    spec = load_spec(path)
    rows = run_campaign(spec, tmp_path / "out")
    result = write_outputs(spec, tmp_path / "out", rows)
    assert rows[0]["false_stop"] and not rows[0]["stopped"] and result["undecided"] == 0
    sw = result["threshold_sweep"]
    assert sw["check"]["runs_agreeing"] == 1
    wide = max(sw["points"], key=lambda p: p["value"])
    assert wide["undecided"] == 1 and wide["runs_with_false_stops"] == 0
