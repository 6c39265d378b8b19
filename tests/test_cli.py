"""The command line through subprocess, as a user runs it; bad input included."""

import json
import statistics
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from drillsense import ScenarioError, load_scenario, simulate
from drillsense.io.toml_text import builtin_names, builtin_text
from drillsense.observers.config import KINDS
from drillsense.observers.registry import CONTINUOUS
from drillsense.scenario import LISTS, SECTIONS

from .conftest import cli


def test_scenarios_and_show_round_trip(tmp_path):
    r = cli("scenarios")
    assert r.returncode == 0 and "paper-torque" in r.stdout and "paper-friction" in r.stdout
    r = cli("show", "paper-torque")
    assert r.returncode == 0
    path = tmp_path / "my.toml"
    path.write_text(r.stdout)
    assert load_scenario(str(path)) == load_scenario("paper-torque")


@pytest.mark.parametrize("name", builtin_names())
def test_builtins_spell_out_every_key(name):
    raw = tomllib.loads(builtin_text(name))
    import dataclasses

    for sec, cls in SECTIONS.items():
        assert set(raw[sec]) == {f.name for f in dataclasses.fields(cls)}, sec
    for sec, cls in LISTS.items():  # found by a review: [[layer]] had no scale spelled out
        for table in raw.get(sec, []):
            assert set(table) == {f.name for f in dataclasses.fields(cls)}, sec


def test_run_writes_files(tmp_path):
    out = tmp_path / "out"
    r = cli(
        "run", "paper-torque", "--out", str(out), "--set", "sim.t_end=2.5", "--set", "motor.R=3.0"
    )
    assert r.returncode == 0, r.stderr
    for f in ("timeseries.csv", "metrics.json", "events.json", "run.png", "scenario.toml"):
        assert (out / f).stat().st_size > 0
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert header[:14] == [
        "t",
        "omega",
        "theta_m",
        "i_a",
        "i_b",
        "i_c",
        "v_a",
        "v_b",
        "v_c",
        "T_e",
        "T_L",
        "B",
        "T_hat",
        "B_hat",
    ]
    events = json.loads((out / "events.json").read_text())
    assert [e["kind"] for e in events] == ["enter_cortical", "enter_cancellous"]
    assert load_scenario(str(out / "scenario.toml")).motor.R == 3.0


def test_reproduce_writes_figures_and_table(tmp_path):
    r = cli("reproduce", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    assert "settling: first at 98 %" in r.stdout and "friction lag" in r.stdout
    for f in ("fig4_load_torque.png", "fig5_friction.png", "metrics.json", "timeseries_torque.csv"):
        assert (tmp_path / f).stat().st_size > 0
    table = json.loads((tmp_path / "metrics.json").read_text())["table"]
    assert {row["quantity"] for row in table} >= {"rise 10-90 % (ms)", "friction lag (ms)"}


BAD = [
    (["--set", "motor.R=-1"], "motor.R = -1"),
    (["--set", "motor.poles=5"], "positive even integer"),
    (["--set", "motor.foo=1"], "unknown key 'foo'"),
    (["--set", "nosuch.x=1"], "unknown section 'nosuch'"),
    (["--set", "motor.R"], "section.key=value"),
    (["--set", "observer.error_angle=radians"], '"electrical", "mechanical"'),
    (["--set", "sim.dt=0.001"], "L/R"),
    (["--set", "sim.log_dt=1.5e-5"], "whole multiple"),
    (["--set", "load.t=[0, 2, 1]", "--set", "load.value=[0, 0, 0]"], "non-decreasing"),
    (["--set", "load.t=[0, 1]"], "same number"),
    (["--set", "log.counts_per_rev=4096.5"], "expected an integer >= 0"),  # found by a review
    (["--set", "layer.01.scale=2"], "the scenario has no [[layer]] table to set; allowed"),
    # ignored under continuous control, silently (found by a review): refused as noise is
    (
        ["--set", "drive.control=continuous", "--set", "sensors.current_adc_bits=6"],
        "current_adc_bits = 0",
    ),
]


@pytest.mark.parametrize("args,needle", BAD)
def test_bad_values_exit_2_with_one_line(args, needle, tmp_path):
    r = cli("run", "paper-torque", "--out", str(tmp_path / "o"), *args)
    assert r.returncode == 2
    assert needle in r.stderr
    assert "Traceback" not in r.stderr + r.stdout
    assert len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_bad_files(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[motor\nR = 1")
    unknown = tmp_path / "unknown.toml"
    unknown.write_text("[motor]\nRR = 1.0\n")
    wrongtype = tmp_path / "wrongtype.toml"
    wrongtype.write_text('[sim]\nt_end = "long"\n')
    empty = tmp_path / "empty.toml"  # `drillsense show papr-torque > empty.toml`
    empty.write_text("# only a comment\n")
    for path, needle in (
        (bad, "malformed TOML"),
        (empty, "no key in it"),
        (unknown, "unknown key 'RR'"),
        (tmp_path / "missing.toml", "neither a file nor a built-in"),
        (wrongtype, 'sim.t_end = "long"'),
    ):
        r = cli("run", str(path), "--out", str(tmp_path / "o"))
        assert r.returncode == 2, path
        assert needle in r.stderr
        assert "Traceback" not in r.stderr
    # found by a review: a --set into a section that is no table ended in a traceback
    notable = tmp_path / "notable.toml"
    notable.write_text("motor = 3\nlayer = 5\n")
    for item, needle in (("motor.R=1", "motor = 3 is not a table"),
                         ("layer.1.scale=1", "layer = 5 is not a list of tables")):  # fmt: skip
        r = cli("run", str(notable), "--set", item, "--out", str(tmp_path / "o"))
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1 and needle in lines[0], r.stderr
    r = cli("show", "nope")
    assert r.returncode == 2 and "unknown built-in" in r.stderr


def test_a_run_without_a_figure_leaves_no_earlier_runs_figure(tmp_path):
    """Found by a review: paper-torque's run.png stayed beside paper-friction's data."""
    out = tmp_path / "keep"
    r = cli("run", "paper-torque", "--set", "sim.t_end=0.5", "--out", str(out))
    assert r.returncode == 0 and (out / "run.png").exists(), r.stderr
    r = cli("run", "paper-friction", "--set", "sim.t_end=0.5", "--no-figure", "--out", str(out))
    assert r.returncode == 0 and not (out / "run.png").exists(), r.stderr


def test_bad_input_overwrites_nothing(tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    keep = out / "metrics.json"
    keep.write_text("precious")
    r = cli("run", "paper-torque", "--out", str(out), "--set", "motor.L=0")
    assert r.returncode == 2
    assert keep.read_text() == "precious"


def test_divergence_is_caught_and_named(tmp_path):
    """A load so large that the speed overflows: the run stops and names time and state."""
    huge = "load.value=[0, 0, 1e306, 1e306, 0, 0, 0, 0, 0]"
    r = cli("run", "paper-torque", "--out", str(tmp_path / "o"), "--set", huge)
    assert r.returncode == 2
    assert "diverged at t =" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "o").exists()


def test_readme_schema_is_current():
    """The README's schema table is the output of `drillsense schema`: no drift."""
    from .conftest import ROOT

    r = cli("schema")
    readme = (ROOT / "README.md").read_text()
    missing = [line for line in r.stdout.splitlines() if line not in readme]
    assert missing == []


def test_compare_and_tune(tmp_path):
    out = tmp_path / "cmp"
    r = cli("compare", "paper-torque", "--set", "sensors.current_noise_std=0.05", "--set",
            "sensors.encoder_counts=4096", "--set", "sim.t_end=2.5", "--out", str(out))  # fmt: skip
    assert r.returncode == 0, r.stderr
    rows = json.loads((out / "compare.json").read_text())["rows"]
    assert [x["observer"] for x in rows] == list(KINDS)
    assert all(x["missed"] == 0 for x in rows)
    # paper-torque's transitions at 3 and 4 s lie beyond the 2.5 s asked: said, as no column does
    assert "2 of 4 transitions after sim.t_end = 2.5 s: not reached" in r.stdout
    assert (out / "compare.csv").read_text().startswith("observer,rise_ms")
    assert (out / "compare.png").stat().st_size > 0
    tuned = tmp_path / "tuned.toml"
    r = cli("tune", "eso", "--bandwidth", "10", "--write", str(tuned))
    assert r.returncode == 0, r.stderr
    assert "poles (rad/s)" in r.stdout
    sc = load_scenario(str(tuned))
    assert sc.observer.kind == "eso" and sc.observer.bandwidth_hz == pytest.approx(19.65, rel=0.01)


def test_tune_in_place_keeps_the_users_comments_and_other_lines(tmp_path):
    """Found by a review: retuning a user's file in place rewrote it whole, its comments and
    edits' notes lost. Now its [observer] table alone is written anew; where that would not
    read back as the tuned scenario (a --set into another section), the file is rewritten
    whole, as before, and the line does not claim the rest was kept."""
    mine = tmp_path / "mine.toml"
    text = cli("show", "femur-human-robot").stdout.replace(
        "\nR = 0.635  # Ohm: phase resistance", "\nR = 0.7  # measured on the bench 12 Dec"
    )
    mine.write_text("# my drill: prototype B\n" + text)
    r = cli("tune", "kalman", "--bandwidth", "5", "--write", str(mine))
    assert r.returncode == 0 and "every line outside it as it was" in " ".join(r.stdout.split())
    after = mine.read_text()
    assert after.startswith("# my drill: prototype B\n") and "bench 12 Dec" in after
    sc = load_scenario(str(mine))
    assert sc.motor.R == 0.7 and sc.observer.kind == "kalman"
    changed = [a for a, b in zip(text.splitlines(), after.splitlines()[1:], strict=True) if a != b]
    assert changed and all(line.split("=")[0].strip() in {"R", "process_noise", "kind"}
                           for line in changed), changed  # fmt: skip
    # a second review: named by --scenario too, the file was rewritten whole, silently; the
    # table's header comment is kept; a file without [observer] gets it at its end
    mine.write_text(after.replace("\n[observer]\n", "\n[observer]  # tuned on the bench\n"))
    r = cli("tune", "eso", "--bandwidth", "5", "--scenario", str(mine), "--write", str(mine))
    assert r.returncode == 0 and "every line outside it as it was" in " ".join(r.stdout.split())
    assert "prototype B" in mine.read_text() and "# tuned on the bench" in mine.read_text()
    bare = tmp_path / "bare.toml"
    head, _, rest = text.partition("\n[observer]\n")
    bare.write_text("# mine\n" + head + "\n[" + rest.split("\n[", 1)[1])  # no [observer]
    assert "[observer]" not in bare.read_text()
    r = cli("tune", "dob", "--bandwidth", "5", "--write", str(bare))
    assert r.returncode == 0 and "every line outside it" in " ".join(r.stdout.split())
    assert (
        bare.read_text().startswith("# mine\n") and load_scenario(str(bare)).observer.kind == "dob"
    )
    r = cli("tune", "kalman", "--bandwidth", "4", "--write", str(mine), "--set", "motor.R=0.8")
    assert r.returncode == 0 and "its comments not kept" in " ".join(r.stdout.split())
    assert load_scenario(str(mine)).motor.R == 0.8 and "prototype B" not in mine.read_text()
    # a newcomer's review: another scenario tuned over a file that was there (a README, a
    # CSV) overwrote it; now refused in one line, the file as it was
    before = mine.read_text()
    r = cli("tune", "kalman", "--bandwidth", "4", "--scenario", "paper-torque", "--write",
            str(mine))  # fmt: skip
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "is a file already" in lines[0], r.stderr
    assert mine.read_text() == before


def test_compare_on_a_drilling_gives_each_observers_latency_in_mm_and_its_plunge(tmp_path):
    """Found by a review: every drilling scenario raised a KeyError (the paper's step
    figures). Each observer stops the drill on its own detection, so each has its plunge."""
    out = tmp_path / "drill"
    r = cli("compare", "femur-sheep-robot", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "plunge (mm)" in r.stdout
    rows = json.loads((out / "compare.json").read_text())["rows"]
    assert [x["observer"] for x in rows] == list(KINDS)
    sim = simulate(load_scenario("femur-sheep-robot"))  # its own observer, run alone
    (own,) = [x for x in rows if x["observer"] == sim.scenario.observer.kind]
    assert own["plunge_mm"] == pytest.approx(sim.metrics["summary"]["plunge_mm"])
    assert own["missed"] == 0 and len(own["latency_mm"]) == 4
    assert own["noise_std"] > 0  # the scenario's current noise, against ideal sensors
    head = (out / "compare.csv").read_text().splitlines()[0].split(",")
    assert head[:2] == ["observer", "max_latency_mm"] and "latency_4_mm" in head
    assert (out / "compare.png").stat().st_size > 0
    r = cli("compare", "femur-sheep-robot", "--seeds", "0-1", "--no-figure", "--out",
            str(tmp_path / "s"))  # fmt: skip
    assert r.returncode == 0, r.stderr
    swept = json.loads((tmp_path / "s" / "compare.json").read_text())["sweep"]
    assert all(x["plunge_mm"]["n"] == 2 for x in swept)
    # found by a second review: the noise counted the braking after the stop (30 times the
    # sensors' own), and a sweep's seeds were held against the base seed's bone
    from drillsense.compare import compare, sweep

    at_1 = load_scenario("femur-sheep-robot", ["sim.seed=1"])
    (one,), _ = compare(at_1, kinds=("dob",))
    (row,) = sweep(load_scenario("femur-sheep-robot"), [at_1.sensors.current_noise_std], [1],
                   kinds=("dob",))  # fmt: skip
    assert row["noise_std"]["mean"] == pytest.approx(one["noise_std"], rel=1e-12)
    (soft,), _ = compare(load_scenario("soft-only"), kinds=("dob",))  # same motor and sensors
    assert one["noise_std"] == pytest.approx(soft["noise_std"], rel=0.2)


def test_compare_on_a_drilling_takes_every_observers_error_up_to_the_first_stop():
    """Found by a review: the RMS error was each observer's over its whole run, so one that
    missed the exit and drilled on through soft tissue had the best, the others' windows
    holding their braking. Must-differ: over the whole run an observer that stopped later
    than the first reads another figure."""
    import math

    import numpy as np

    from drillsense.compare import compare
    from drillsense.metrics import true_disturbance

    rows, runs = compare(load_scenario("femur-sheep-robot"), kinds=("dob", "pid"))
    stops = [math.inf if r.final["stop_t"] is None else r.final["stop_t"] for r in runs]
    end = min(stops)
    assert math.isfinite(end) and stops[0] != stops[1]
    for row, res in zip(rows, runs, strict=True):
        keep = res["t"] < end
        err = (res["T_hat"] - true_disturbance(res))[keep]
        assert row["rms_until_s"] == end
        assert row["rms_error"] == pytest.approx(float(np.sqrt(np.mean(err**2))), rel=1e-12)
    later = runs[int(np.argmax(stops))]
    assert later.metrics["rms_torque_error"] != pytest.approx(rows[int(np.argmax(stops))]
                                                              ["rms_error"], rel=1e-3)  # fmt: skip


def test_compare_sweep_reports_spreads(tmp_path):
    out = tmp_path / "sweep"
    r = cli("compare", "paper-torque", "--noise", "0.02,0.1", "--seeds", "0-1", "--set",
            "sim.t_end=2.5", "--out", str(out))  # fmt: skip
    assert r.returncode == 0, r.stderr
    rows = json.loads((out / "compare.json").read_text())["sweep"]
    assert [(x["observer"], x["current_noise_std"]) for x in rows] == [
        (k, n) for n in (0.02, 0.1) for k in KINDS
    ]
    for x in rows:
        assert x["seeds"] == [0, 1] and x["noise_std"]["n"] == 2
        assert x["noise_std"]["min"] <= x["noise_std"]["mean"] <= x["noise_std"]["max"]
    # more current noise, more estimate noise, for every observer
    by = {(x["observer"], x["current_noise_std"]): x["noise_std"]["mean"] for x in rows}
    assert all(by[(k, 0.1)] > by[(k, 0.02)] for k in KINDS)
    assert (out / "compare.png").stat().st_size > 0
    assert "2 of 4 transitions after sim.t_end = 2.5 s" in r.stdout
    assert "seeds draw nothing" not in r.stdout  # noisy: each seed its own draw
    # without noise or a bone the seeds repeat one run: said, as "± 0" alone leaves it a riddle
    r = cli("compare", "paper-torque", "--noise", "0", "--seeds", "0-1", "--set",
            "sim.t_end=1.5", "--no-figure", "--out", str(tmp_path / "quiet"))  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "at current noise 0 A the seeds draw nothing here" in r.stdout
    # found by a review: a sweep's seeds passed unchecked, and seeds past 2**53 drew alike
    for bad in (["--seeds", "a-b"], ["--seeds", "9-0"], ["--noise", "x"], ["--noise", "-1"],
                ["--seeds", "9007199254740992"]):  # fmt: skip
        r = cli("compare", "paper-torque", *bad, "--out", str(tmp_path / "no"))
        assert r.returncode == 2 and "Traceback" not in r.stderr
        assert len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "no").exists()


def test_compare_under_continuous_control_runs_the_observers_that_have_a_continuous_form(
    tmp_path,
):
    """Found by a review: the Kalman filter was packed under continuous control, which has
    no form of it, and the command ended in a traceback."""
    out = tmp_path / "cont"
    r = cli("compare", "paper-torque", "--set", "drive.control=continuous", "--set",
            "sim.t_end=0.5", "--no-figure", "--out", str(out))  # fmt: skip
    assert r.returncode == 0, r.stderr
    rows = json.loads((out / "compare.json").read_text())["rows"]
    assert [x["observer"] for x in rows] == list(CONTINUOUS) and "kalman" not in CONTINUOUS
    for kind in set(KINDS) - set(CONTINUOUS):
        assert f"{kind}: not run (a discrete filter, with no continuous form" in r.stdout
    # noise has no continuous form either: refused in one line, as `run` refuses it
    # (and every level before the first run: a second review found 0 run before 0.05 refused)
    r = cli("compare", "paper-torque", "--set", "drive.control=continuous", "--noise", "0,0.05",
            "--out", str(tmp_path / "no"))  # fmt: skip
    assert r.returncode == 2 and "current noise 0.05 A" in r.stderr
    assert "sensors.current_noise_std = 0" in r.stderr
    from drillsense import compare as comparing

    runs = []
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(comparing, "simulate_many", lambda scs, **_: runs.append(scs) or [])
        with pytest.raises(ScenarioError, match="current noise 0.05 A"):
            comparing.sweep(load_scenario("paper-torque", ["drive.control=continuous"]),
                            [0.0, 0.05], [0])  # fmt: skip
    assert runs == []
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "no").exists()


def test_tune_and_stability_refusals(tmp_path):
    r = cli("tune", "pid")
    assert r.returncode == 2 and "exactly one of" in r.stderr
    r = cli("tune", "foo", "--bandwidth", "3")
    assert r.returncode == 2 and "unknown observer" in r.stderr
    r = cli("run", "paper-torque", "--out", str(tmp_path / "o"), "--set", "observer.kp=0.0001",
            "--set", "observer.ki=1", "--set", "observer.kd=0.0001")  # fmt: skip
    assert r.returncode == 2 and "unstable" in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    # found by a review: a Kalman filter tuned under continuous control ended in a TypeError
    r = cli("tune", "kalman", "--bandwidth", "4", "--set", "drive.control=continuous")
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "no continuous form" in lines[0], r.stderr
    # a newcomer's review: tune wrote a Kalman filter at 5 kHz that run then refused (a mode
    # beyond a tenth of the control rate); now tune refuses it, and writes nothing
    out = tmp_path / "fast.toml"
    r = cli("tune", "kalman", "--bandwidth", "5000", "--scenario", "femur-human-robot",
            "--write", str(out))  # fmt: skip
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "cannot run" in lines[0], r.stderr
    assert not out.exists()


def test_bench_refuses_a_json_file_it_cannot_write_before_measuring(tmp_path):
    """Found by a review: --json was first tried after the minutes of the bench."""
    r = cli("bench", "--quick", "--json", str(tmp_path / "none" / "b.json"))
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "does not exist" in lines[0], r.stderr
    assert r.stdout == ""  # nothing measured


def test_bench_quick_runs_and_reports_every_figure(tmp_path):
    """The benchmark command works end to end (its figures are not judged here: speed is
    measured in benchmarks, not in timed tests)."""
    out = tmp_path / "bench.json"
    r = cli("bench", "--quick", "--json", str(out))
    assert r.returncode == 0, r.stderr
    data = json.loads(out.read_text())
    for key in ("kernel_steps_per_s_1us", "kernel_ns_per_step_1us", "kernel_steps_per_s_default",
                "step_order_min", "ratio_discrete_overhead", "batch_scaling", "peak_mem_mb",
                "cli_help_s", "cli_run_s", "cli_reproduce_s", "library_run_s",
                "machine_scaling"):  # fmt: skip
        assert data[key] > 0, key
    assert "ratio_scipy_matched" in data and "scipy_matched" in data
    for key in ("campaign_threads_scaling", "campaign_dask_scaling", "machine_scaling"):
        ratios = [slow / fast for slow, fast in data[f"{key}_rounds"]]  # interleaved rounds
        assert data[key] == pytest.approx(statistics.median(ratios)), key
        assert data[f"{key}_range"] == pytest.approx([min(ratios), max(ratios)]), key
    n = data["campaign_runs"]
    for key, slow, fast in (("campaign_threads_scaling", "1", "cores"),
                            ("campaign_dask_scaling", "dask_1", "dask_2")):  # fmt: skip
        walls = data[f"{key}_rounds"]  # the slower side's wall first: the ratio is slow / fast
        for name, side in ((slow, 0), (fast, 1)):
            rate = data[f"campaign_runs_per_s_{name}"]
            assert rate == pytest.approx(statistics.median(n / w[side] for w in walls)), name
    assert "median (least-most)" in r.stdout
    cont = data["continuous"]
    assert {r["method"] for r in cont["scipy"]} == {"RK45", "DOP853", "LSODA"}
    assert cont["reference"] == {"method": "DOP853", "rtol": 1e-10}
    assert "accuracy against DOP853" in r.stdout


HEAVY = ("numba", "scipy", "matplotlib", "control")
_IMPORTS = """
import sys
from drillsense.cli import app
try:
    app(sys.argv[1:])
except SystemExit:
    pass
print("LOADED:" + ",".join(m for m in {heavy!r} if m in sys.modules))
"""


def loaded(r) -> str:
    return next(x for x in r.stdout.splitlines() if x.startswith("LOADED:"))[7:]


@pytest.mark.parametrize("args", [["--help"], ["run", "--help"], ["run"], ["run", "x", "--bogus"],
                                  ["nosuch"]])  # fmt: skip
def test_help_and_argument_errors_load_nothing_heavy(args):
    """--help and a bad argument answer before numba, scipy, matplotlib or python-control."""
    code = _IMPORTS.format(heavy=HEAVY)
    r = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True)
    assert loaded(r) == "", r.stderr


def test_a_plain_run_loads_no_python_control_and_no_matplotlib(tmp_path):
    code = _IMPORTS.format(heavy=("matplotlib", "control"))
    args = ["run", "paper-torque", "--no-figure", "--out", str(tmp_path / "o")]
    r = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True)
    assert loaded(r) == "", r.stderr
    assert (tmp_path / "o" / "metrics.json").exists()


def test_a_campaign_or_compare_into_another_commands_folder_is_refused(tmp_path):
    """Found by a review: a campaign written into a run's folder, and a run or compare into a
    campaign's, mixed two commands' files. Must-differ: each into a folder of its own runs."""
    spec = tmp_path / "spec.toml"
    spec.write_text('base = "paper-torque"\nruns = 1\nseed = 0\n[draw]\n'
                    '"sim.t_end" = { dist = "fixed", value = 0.05 }\n')  # fmt: skip
    run_dir, camp = tmp_path / "run", tmp_path / "camp"
    assert cli("run", "paper-torque", "--set", "sim.t_end=0.05", "--no-figure", "--out",
               str(run_dir)).returncode == 0  # fmt: skip
    assert cli("campaign", str(spec), "--out", str(camp)).returncode == 0
    for args, words in (
        (["campaign", str(spec), "--out", str(run_dir)], "output of drillsense run"),
        (["run", "paper-torque", "--out", str(camp)], "output of drillsense campaign"),
        (["compare", "paper-torque", "--out", str(camp)], "output of drillsense campaign"),
    ):
        before = sorted(p.name for p in Path(args[-1]).iterdir())
        r = cli(*args)
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1 and words in lines[0], (args, r.stderr)
        assert sorted(p.name for p in Path(args[-1]).iterdir()) == before


def test_compare_figure_names_the_longest_run_whose_truth_it_draws(monkeypatch, tmp_path):
    """Found by a review: the longest run was found with list.index, which compares the
    Plots' arrays (a dataclass's ==) and raised where it was not the first observer's (a
    drilling whose PID stopped first). Must-differ: runs of one length name none."""
    import numpy as np

    from drillsense.io import figures

    drawn = []
    monkeypatch.setattr(figures, "save", lambda fig, path: drawn.append(fig))

    def plot(n: int) -> figures.Plot:
        t = np.linspace(0.0, 1.0, n)
        return figures.Plot("drill", {"t": t, "T_hat": 0 * t, "T_d": 0 * t}, [], [0.5])

    figures.compare_figure([plot(50), plot(80), plot(60)], ["pid", "dob", "eso"], tmp_path / "c")
    figures.compare_figure([plot(50), plot(50)], ["pid", "dob"], tmp_path / "d")
    labels = [fig.axes[0].get_legend_handles_labels()[1][-1] for fig in drawn]
    assert labels == ["true disturbance $T_d$ (dob's run, the longest)", "true disturbance $T_d$"]
