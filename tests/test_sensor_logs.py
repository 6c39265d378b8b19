"""The sensors beside the motor in a recorded log and in the streaming observer: the axial
force sensor (``detector.signal = "thrust"``) and the depth gauge (its exit under a hand),
read as the kernel's detector read them."""

from __future__ import annotations

import ctypes
import json
import math
import subprocess

import numpy as np
import pytest

from drillsense import detection, load_scenario, simulate
from drillsense.campaign.runs import trace_of
from drillsense.campaign.sweep import sweep
from drillsense.errors import ScenarioError
from drillsense.io.export import log_columns, write_log
from drillsense.io.output import write_run
from drillsense.observe import observe_log
from drillsense.observers import dispatch
from drillsense.streaming import SampleError, StreamingObserver

from .conftest import cli
from .helpers import C_FLAGS, CC, build_c, c_events

IDEAL = ["sim.log_dt=5e-5"]  # a log at the control rate: every sample the detector took
# the observer then sees the logged currents and angle as the kernel's did: the layer count
# (the torque's entries, which start the gauge's level) is the kernel's too
CLEAN = ["sensors.current_noise_std=0", "sensors.encoder_counts=0", "sensors.current_adc_bits=0"]
GAUGE = ["sensors.depth_hz=1000", *CLEAN]


def _kinds_and_times(events):
    return [(e["kind"], round(e["t"], 9)) for e in events]


@pytest.fixture(scope="module")
def force_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("force")
    res = simulate(load_scenario("femur-human-force", IDEAL))
    write_run(out, res, figure=False)
    return out, res


@pytest.fixture(scope="module")
def gauge_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("gauge")
    res = simulate(load_scenario("femur-human-hand", IDEAL + GAUGE))
    write_run(out, res, figure=False)
    return out, res


@pytest.mark.parametrize("which", ["force_run", "gauge_run"])
def test_the_streaming_observer_reads_the_sensors_as_the_kernel(which, request):
    """Fed the run's own readings, the detector's events are the kernel's to the sample. The
    force sensor's run keeps its current noise (its detector watches the thrust alone)."""
    _, res = request.getfixturevalue(which)
    sc = res.scenario
    obs = StreamingObserver(sc)
    # row k + 1 holds the reading the sample at row k took (as it holds its estimate)
    sensed = {"thrust": "thrust_sensor", "depth": "depth_gauge"}
    kw = {name: res[sensed[name]][1:] for name in obs.needs}
    assert list(kw) == (["thrust"] if which == "force_run" else ["depth"])
    signals = [res[name][:-1] for name in ("t", "i_a", "i_b", "theta_m", "i_c")]
    _, events, _ = obs.run(*signals, **kw)
    assert _kinds_and_times(events) == _kinds_and_times(res.events)
    assert [e["kind"] for e in events][-1] == "breakthrough"
    # must differ: the readings late, by a sample (the thrust) or by a window of the gauge's
    # rate (5 ms: a sample late falls in the same window), move the exit's event
    lag = 1 if which == "force_run" else 100
    late = {name: np.concatenate([np.repeat(x[:1], lag), x[:-lag]]) for name, x in kw.items()}
    _, shifted, _ = StreamingObserver(sc).run(*signals, **late)
    assert _kinds_and_times(shifted) != _kinds_and_times(res.events)


@pytest.mark.parametrize("which", ["force_run", "gauge_run"])
def test_export_then_observe_gives_the_kernels_events(which, request):
    """The exported log carries each reading with the sample that took it; observe reads its
    column and scores the events against the log's depth."""
    out, res = request.getfixturevalue(which)
    path = write_log(log_columns(out), out / "log.parquet", "parquet")
    obs = observe_log(path, load_scenario(str(out / "scenario.toml")))
    assert _kinds_and_times(obs.events) == _kinds_and_times(res.events)
    d = obs.metrics["detection"]
    assert d["missed"] == 0 and d["plunge_mm"] == pytest.approx(
        res.metrics["drilling"]["plunge_mm"], abs=0.05
    )


def _scaled(name, factor):
    return lambda c: c.update({name: c[name] * factor})


@pytest.mark.parametrize(
    "which, change, words",
    [
        ("force_run", lambda c: c.pop("thrust_sensor"), "'thrust_sensor' (log.thrust)"),
        ("force_run", _scaled("thrust_sensor", 1e3), "<= 5000 N; set log.thrust_scale"),
        ("force_run", _scaled("thrust_sensor", -1.0), "set log.thrust_scale negative"),
        ("gauge_run", lambda c: c.pop("depth_gauge"), "'depth_gauge' (log.gauge)"),
        ("gauge_run", _scaled("depth_gauge", 1e3), "span <= 1 m; set log.gauge_scale"),
        ("gauge_run", _scaled("depth_gauge", -1.0), "set log.gauge_scale negative"),
    ],
)
def test_a_sensor_column_missing_or_in_the_wrong_unit_gets_one_line(
    which, change, words, request, tmp_path
):
    out, _ = request.getfixturevalue(which)
    cols = log_columns(out)  # the whole run: a unit is told by the drilling's readings
    change(cols)
    path = write_log(cols, tmp_path / "bad.parquet", "parquet")
    r = cli("observe", str(path), "--scenario", str(out / "scenario.toml"),
            "--out", str(tmp_path / "o"), "--no-figure")  # fmt: skip
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert words in lines[0], lines[0]
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("scale", [1e-3, -1e-3])
def test_a_foreign_gauge_in_mm_is_read_with_its_scale(gauge_run, tmp_path, scale):
    """In mm, and in mm counting down (a negative scale)."""
    out, res = gauge_run
    cols = log_columns(out)
    cols["gauge_mm"] = cols.pop("depth_gauge") / scale
    path = write_log(cols, tmp_path / "mm.parquet", "parquet")
    sets = ["log.gauge=gauge_mm", f"log.gauge_scale={scale!r}"]
    events = observe_log(path, load_scenario(str(out / "scenario.toml"), sets)).events
    assert _kinds_and_times(events) == _kinds_and_times(res.events)


def _sparse(cols, name, path, blank=None):
    """The log with ``name`` blank except on the rows where a new reading arrives (or where
    ``blank`` is not), as a DAQ writes a slow sensor (CSV: an empty cell; Parquet: a null);
    returns the rows left blank."""
    x = cols[name]
    if blank is None:
        blank = np.concatenate([[False], x[1:] == x[:-1]])
    if path.suffix == ".parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        pq.write_table(pa.table({k: pa.array(v, mask=blank) if k == name else v
                                 for k, v in cols.items()}), path)  # fmt: skip
        return blank
    lines = write_log(cols, path, "csv").read_text().splitlines()
    j = lines[0].split(",").index(name)
    rows = [line.split(",") for line in lines[1:]]
    for row, empty in zip(rows, blank, strict=True):
        row[j] = "" if empty else row[j]
    path.write_text("\n".join([lines[0], *(",".join(r) for r in rows)]) + "\n")
    return blank


@pytest.mark.parametrize("fmt", ["parquet", "csv"])
def test_a_slow_sensor_written_only_at_its_own_samples_is_held_between_them(
    force_run, tmp_path, fmt
):
    """A bench DAQ writes the 1 kHz force sensor on its own rows of the 20 kHz log and leaves
    the others blank: each blank holds the reading above, so observe gives the events of the
    log held throughout (the whole run in Parquet, its first 2.5 s in CSV)."""
    out, res = force_run
    cols = log_columns(out)
    n = len(cols["t"]) if fmt == "parquet" else 50000
    cols = {k: v[:n] for k, v in cols.items()}
    sc = load_scenario(str(out / "scenario.toml"))
    full = observe_log(write_log(cols, tmp_path / f"full.{fmt}", fmt), sc)
    if fmt == "parquet":
        assert _kinds_and_times(full.events) == _kinds_and_times(res.events)
    path = tmp_path / f"sparse.{fmt}"
    blank = _sparse(cols, "thrust_sensor", path)
    assert blank.sum() > 0.9 * n  # a reading on about one row in 20
    sparse = observe_log(path, sc)
    assert sparse.events and _kinds_and_times(sparse.events) == _kinds_and_times(full.events)
    assert sparse.metrics["log"]["sensors"] == {"thrust": {"rows_held": int(blank.sum())}}
    assert full.metrics["log"]["sensors"] == {"thrust": {"rows_held": 0}}


def test_a_blank_that_cannot_be_held_gets_one_line(force_run, tmp_path):
    """Nothing to hold before the first reading; a NaN reading is a fault, not a missing
    sample; a blank in a motor column is no sample at all. Each: one line, exit 2."""
    out, _ = force_run
    cols = {k: v[:4000] for k, v in log_columns(out).items()}
    scenario = str(out / "scenario.toml")
    first = dict(cols, thrust_sensor=np.where(np.arange(4000) < 30, np.nan, cols["thrust_sensor"]))
    nan = dict(cols, thrust_sensor=np.where(np.arange(4000) == 45, np.nan, cols["thrust_sensor"]))
    cases = [
        (first, "thrust_sensor", "is blank from data row 1 to 30: no reading to hold"),
        (nan, None, "1 non-finite readings, the first at data row 46"),
        (cols, "i_a", "non-finite or blank samples"),
    ]
    for k, (c, blank_of, words) in enumerate(cases):
        path = tmp_path / f"bad{k}.parquet"
        if blank_of == "thrust_sensor":  # NaN before row 31 written as null
            import pyarrow as pa
            import pyarrow.parquet as pq

            x = c["thrust_sensor"]
            pq.write_table(pa.table({**c, "thrust_sensor": pa.array(x, mask=np.isnan(x))}), path)
        elif blank_of == "i_a":
            _sparse(c, "i_a", path)
        else:
            write_log(c, path, "parquet")  # a NaN value: not a null
        r = cli("observe", str(path), "--scenario", scenario, "--out", str(tmp_path / "o"),
                "--no-figure")  # fmt: skip
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1, r.stderr
        assert words in lines[0], lines[0]
        assert not (tmp_path / "o").exists()


def test_the_c_bridges_a_gap_as_observe_carries_it(gauge_run, tmp_path):
    """50 ms lost at 80 % of the hand's far cortex: the C, bridged over the gap with
    ds_bridge, gives observe's events to the sample (the C foretells the next angle where the
    streaming observer shifts its state: the same by the shift's invariance); stepped straight
    across the gap (must differ), it does not."""
    out, res = gauge_run
    cols = log_columns(out)
    far, exit_t = res.events[2]["t"], res.events[3]["t"]
    a = far + 0.8 * (exit_t - far)
    keep = (cols["t"] < a) | (cols["t"] > a + 0.05)
    cut = {k: v[keep] for k, v in cols.items()}
    sc = load_scenario(str(out / "scenario.toml"))
    obs = observe_log(write_log(cut, tmp_path / "gap.parquet", "parquet"), sc)
    kinds = {"enter_cortical": 1, "enter_cancellous": 2, "breakthrough": 3}
    want = [(kinds[e["kind"]], round(e["t"], 9)) for e in obs.events]
    assert want[-1][0] == 3
    lib = build_c(sc, tmp_path)
    signals = [cut[name] for name in ("t", "i_a", "i_b", "i_c", "theta_m")]
    depth = cut["depth_gauge"]
    k = int(np.argmax(np.diff(cut["t"]) > 1e-3)) + 1  # the first row after the gap
    gap_s = cut["t"][k] - cut["t"][k - 1] - sc.control_dt
    state = ctypes.create_string_buffer(8 * 64)
    lib.ds_init(state)
    got = c_events(lib, [x[:k] for x in signals], [depth[:k]], state)
    lib.ds_bridge(state, ctypes.c_double(gap_s), ctypes.c_double(signals[4][k]))
    got += c_events(lib, [x[k:] for x in signals], [depth[k:]], state)
    assert got == want
    assert c_events(lib, signals, [depth]) != want


def test_after_a_gap_the_rows_wait_for_the_sensors_next_reading(gauge_run, tmp_path):
    """The gauge written on its own rows only, 0.5 s lost in the far cortex, the gap ending
    between two of its readings: the rows up to its next reading join the gap (a reading from
    before it would read the hand's travel in the gap as a lunge: a false exit 10 ms after
    the gap, found by a review), and the exit is the gapless log's."""
    out, res = gauge_run
    cols = log_columns(out)
    sc = load_scenario(str(out / "scenario.toml"))
    full = observe_log(write_log(cols, tmp_path / "full.parquet", "parquet"), sc)
    far, exit_t = res.events[2]["t"], res.events[3]["t"]
    a = round(far + 0.5 * (exit_t - far), 3) + 0.0002  # between two of the gauge's readings
    keep = (cols["t"] < a) | (cols["t"] > a + 0.5)
    x = cols["depth_gauge"]
    own = np.concatenate([[False], x[1:] == x[:-1]])[keep]  # blank off the gauge's samples
    cols = {k: v[keep] for k, v in cols.items()}
    blank = _sparse(cols, "depth_gauge", tmp_path / "gap.parquet", own)
    assert blank[int(np.argmax(cols["t"] > a + 0.5))]  # the stretch after it starts blank
    obs = observe_log(tmp_path / "gap.parquet", sc)
    (gap,) = obs.metrics["log"]["gaps"]
    assert gap["after"] == "carried" and 1 <= gap["rows_without_a_reading"] < 20
    assert [e["kind"] for e in obs.events] == [e["kind"] for e in full.events]
    assert obs.events[-1]["t"] == pytest.approx(full.events[-1]["t"], abs=0.005)
    assert len(obs.t) == int(keep.sum()) - gap["rows_without_a_reading"]


def test_a_sensor_that_reads_nothing_after_a_gap_leaves_an_unread_tail_that_is_said(
    gauge_run, tmp_path
):
    """Found by a review: the gauge blank from a gap to the log's end dropped every row after
    the gap with no word of it (no gap listed, the far cortex never mentioned). The rows are
    still not read (no reading to hold), but metrics.json and the command say so."""
    out, res = gauge_run
    cols = log_columns(out)
    far = res.events[2]["t"]
    keep = (cols["t"] < far) | (cols["t"] > far + 0.05)
    cols = {k: v[keep] for k, v in cols.items()}
    k = int(np.argmax(cols["t"] > far))  # the first row after the gap
    _sparse(cols, "depth_gauge", tmp_path / "tail.parquet", np.arange(len(cols["t"])) >= k)
    scenario = str(out / "scenario.toml")
    r = cli("observe", str(tmp_path / "tail.parquet"), "--scenario", scenario, "--out",
            str(tmp_path / "o"), "--no-figure")  # fmt: skip
    assert r.returncode == 0, r.stderr
    n = len(cols["t"]) - k
    line = f"the last {n} rows, from t = {cols['t'][k]:g} s, not read: after a gap log.gauge"
    assert line in r.stdout, r.stdout
    tail = json.loads((tmp_path / "o" / "metrics.json").read_text())["log"]["unread_tail"]
    assert tail == {"t": pytest.approx(cols["t"][k]), "rows": n, "sensors": ["gauge"]}
    # the same log with the gauge read after the gap (must differ): nothing unread
    sc = load_scenario(scenario)
    whole = observe_log(write_log(cols, tmp_path / "whole.parquet", "parquet"), sc)
    assert whole.metrics["log"]["unread_tail"] is None and len(whole.t) == len(cols["t"])


def test_after_a_gap_the_rows_wait_for_every_sensors_next_reading_each_at_its_own_row():
    """Found by a second review: the rows waited for one row where every sensor read at once,
    so two sensors written at their own rows left the whole rest unread, naming neither."""
    from drillsense.io.recorded import _kept_after_gaps

    t = 1e-3 * np.arange(40)
    gap = np.arange(39) == 9  # the step after row 9: row 10 the first after the gap
    thrust = np.arange(40) % 4 != 0  # blank but at rows 0, 4, 8, 12, ...
    gauge = ~np.isin(np.arange(40), [0, 14, 30])
    keep, tail = _kept_after_gaps(t, gap, {"thrust": thrust, "depth": gauge})
    assert tail is None and np.nonzero(~keep)[0].tolist() == [10, 11, 12, 13]
    keep, tail = _kept_after_gaps(t, gap, {"thrust": thrust, "depth": np.arange(40) > 0})
    assert tail == {"t": 0.01, "rows": 30, "sensors": ["gauge"]} and not keep[10:].any()


@pytest.mark.parametrize("mode", ["carry", "restart"])
def test_a_gap_in_the_far_cortex_keeps_the_gauges_exit(gauge_run, tmp_path, mode):
    """50 ms missing at 80 % of the far cortex, the hand's run with its gauge: carried over,
    the gauge reads the exit within 5 ms of the log without the gap (its window starts again
    after the gap: a rate across it would be the hand's travel during it); started again
    (must differ), the detector no longer knows its layer and reads the exit as the canal."""
    out, res = gauge_run
    cols = log_columns(out)
    sc = load_scenario(str(out / "scenario.toml"), [f"log.after_gap={mode}"])
    full = observe_log(write_log(cols, tmp_path / "full.parquet", "parquet"), sc)
    far, exit_t = res.events[2]["t"], res.events[3]["t"]
    a = far + 0.8 * (exit_t - far)
    keep = (cols["t"] < a) | (cols["t"] > a + 0.05)
    obs = observe_log(write_log({k: v[keep] for k, v in cols.items()}, tmp_path / "gap.parquet",
                                "parquet"), sc)  # fmt: skip
    assert len(obs.metrics["log"]["gaps"]) == 1
    kinds = [e["kind"] for e in obs.events]
    if mode == "carry":
        assert kinds == [e["kind"] for e in full.events] and kinds[-1] == "breakthrough"
        assert obs.events[-1]["t"] == pytest.approx(full.events[-1]["t"], abs=0.005)
    else:
        assert kinds[-1] == "enter_cancellous" and "breakthrough" not in kinds


def test_the_export_at_the_1_ms_log_holds_the_readings_of_the_control_rate_export(tmp_path):
    """A 1 kHz sensor's samples fall on the 1 ms rows: its column there is the control-rate
    export's every 20th row (the same seed, the same run)."""
    fine, coarse = tmp_path / "fine", tmp_path / "coarse"
    end = ["sim.t_end=3"]
    write_run(fine, simulate(load_scenario("femur-human-force", IDEAL + end)), figure=False)
    write_run(coarse, simulate(load_scenario("femur-human-force", end)), figure=False)
    a, b = log_columns(fine)["thrust_sensor"], log_columns(coarse)["thrust_sensor"]
    assert len(b) == 3001 and np.array_equal(a[::20][:-1], b[:-1])
    assert not np.array_equal(b[:-1], b[1:])  # it moves: the comparison could fail


def test_update_needs_the_sensor_and_refuses_a_nan_reading(force_run):
    """Sample by sample over the first 2.5 s (its cortex entry at 2.08 s), a NaN reading
    refused on the way, gives run's estimates and events; run refuses a NaN reading too."""
    _, res = force_run
    sc = res.scenario
    n = 50000
    args = [res.t[:n], res["i_a"][:n], res["i_b"][:n], res["theta_m"][:n]]
    thrust = res["thrust_sensor"][1 : n + 1]
    batch, batch_events, _ = StreamingObserver(sc).run(*args, thrust=thrust)
    assert [e["kind"] for e in batch_events] == ["enter_cortical"]
    obs = StreamingObserver(sc)
    with pytest.raises(SampleError, match="update needs thrust"):
        obs.update(res.t[0], res["i_a"][0], res["i_b"][0], res["theta_m"][0])
    with pytest.raises(SampleError, match="run needs thrust"):
        StreamingObserver(sc).run(*args)
    with pytest.raises(SampleError, match="thrust = nan at sample 7"):
        StreamingObserver(sc).run(*args, thrust=np.where(np.arange(n) == 7, math.nan, thrust))
    one, events = [], []
    for k in range(n):
        if k == 1000:
            with pytest.raises(SampleError, match="thrust = nan"):
                obs.update(res.t[k], res["i_a"][k], res["i_b"][k], res["theta_m"][k],
                           thrust=math.nan)  # fmt: skip
        t_hat, _, event = obs.update(res.t[k], res["i_a"][k], res["i_b"][k], res["theta_m"][k],
                                     thrust=thrust[k])  # fmt: skip
        one.append(t_hat)
        events += [event] if event else []
    assert np.array_equal(np.array(one), batch["T_hat"])
    assert events == batch_events


def test_a_refused_reading_leaves_the_hall_tracker_as_it_was(force_run):
    _, res = force_run
    obs = StreamingObserver(res.scenario)
    before = {k: list(v) if isinstance(v, list) else v for k, v in obs._hall.items()}
    with pytest.raises(SampleError):
        obs.update(0.0, 0.1, -0.05, hall=(1, 0, 1), thrust=math.nan)
    assert obs._hall == before
    # a review: a bridge refused for its gap had taken the hall edge first
    obs.update(0.0, 0.1, -0.05, hall=(1, 0, 1), thrust=1.0)
    before = {k: list(v) if isinstance(v, list) else v for k, v in obs._hall.items()}
    with pytest.raises(SampleError, match="gap_s = nan"):
        obs.bridge(math.nan, hall=(1, 0, 0))
    assert obs._hall == before


@pytest.mark.parametrize("which", ["force_run", "gauge_run"])
def test_the_c_export_reads_the_sensors_as_the_kernel(which, request, tmp_path):
    """The C step takes the sensor's reading after theta_m. Fed the run's own, it gives the
    kernel's events to the sample and the streaming observer's detector state; a reading late
    moves the exit, and one that is not finite is refused."""
    _, res = request.getfixturevalue(which)
    sc = res.scenario
    obs = StreamingObserver(sc)
    sensed = {"thrust": "thrust_sensor", "depth": "depth_gauge"}
    readings = [res[sensed[name]][1:] for name in obs.needs]
    signals = [res[name][:-1] for name in ("t", "i_a", "i_b", "i_c", "theta_m")]
    obs.run(*(signals[k] for k in (0, 1, 2, 4, 3)), **dict(zip(obs.needs, readings, strict=True)))
    lib = build_c(sc, tmp_path)
    header = (tmp_path / "drillsense_observer.h").read_text()
    assert f"ds_real theta_m, ds_real {obs.needs[0]}, ds_real *t_hat" in header
    state = ctypes.create_string_buffer(8 * 64)
    lib.ds_init(state)
    got = c_events(lib, signals, readings, state)
    kinds = {"enter_cortical": 1, "enter_cancellous": 2, "breakthrough": 3}
    assert got == [(kinds[e["kind"]], round(e["t"], 9)) for e in res.events]
    assert got[-1][0] == 3
    c_ds = np.frombuffer(state, np.float64, detection.S_SIZE, 8 * dispatch.S_SIZE)
    assert np.allclose(c_ds, obs._ds, rtol=1e-9, atol=1e-12)
    # the whole log as one block: ds_run_events says which sample gave which event
    arrays = [np.ascontiguousarray(x, float) for x in (*signals, *readings)]
    n = len(arrays[0])
    codes, out = np.zeros(n, np.intc), np.zeros(n)
    block = ctypes.create_string_buffer(8 * 64)
    lib.ds_init(block)
    lib.ds_run_events.restype = ctypes.c_int
    ptr = [x.ctypes.data_as(ctypes.c_void_p) for x in (*arrays, out, codes)]
    assert lib.ds_run_events(block, ctypes.c_int(n), *ptr) == len(got)
    assert [(int(codes[k]), round(signals[0][k], 9)) for k in np.nonzero(codes)[0]] == got
    # must differ: late by a sample (the thrust) or by a gauge window (5 ms)
    lag = 1 if which == "force_run" else 100
    late = [np.concatenate([np.repeat(x[:1], lag), x[:-lag]]) for x in readings]
    assert c_events(lib, signals, late) != got
    # a reading that is not finite: refused, nothing changed
    before = state.raw
    d = ctypes.c_double
    row = [x[-1] for x in signals] + [math.nan]
    lib.ds_step.restype = ctypes.c_int
    assert lib.ds_step(state, *map(d, row), ctypes.byref(d()), ctypes.byref(d())) == -1
    assert state.raw == before


def test_a_caller_that_leaves_the_reading_out_does_not_compile(tmp_path):
    """The reading is in ds_step's signature: the call of a detector on the motor alone is
    refused by the compiler, not run on a missing thrust."""
    from drillsense.export_c import export_c

    export_c(load_scenario("femur-human-force"), tmp_path)
    call = (
        '#include "drillsense_observer.h"\nint main(void) {{ ds_observer o; ds_real y, b; '
        "ds_init(&o); return ds_step(&o, 0.0, 0.1, -0.05, -0.05, 0.0{reading}, &y, &b); }}\n"
    )
    for reading, compiles in (("", False), (", 20.0", True)):
        main = tmp_path / "main.c"
        main.write_text(call.format(reading=reading))
        cmd = [CC, *C_FLAGS, str(main), str(tmp_path / "drillsense_observer.c"), "-o",
               str(tmp_path / "main"), "-lm"]  # fmt: skip
        assert (subprocess.run(cmd, capture_output=True).returncode == 0) is compiles


def test_a_campaign_stores_the_force_sensors_trace_for_the_sweep(force_run):
    _, res = force_run
    trace = trace_of(res)
    x = np.frombuffer(trace["trace:x"], np.float32)
    # each reading on the row of the sample that took it (1 kHz on the 1 ms rows: exact)
    assert np.array_equal(x[:-1], res["thrust_sensor"][1:].astype(np.float32))
    assert "thrust_sensor" not in simulate(load_scenario("femur-human-robot"),
                                           metrics=False).columns  # fmt: skip


def test_a_campaign_stores_the_gauges_readings_for_the_sweep(gauge_run):
    """The sweep re-scores a gauged run on the readings its detector took (before, it read the
    gauge off the tip's depth, so a noisy gauge was scored noise-free)."""
    _, res = gauge_run
    trace = trace_of(res)
    g = np.frombuffer(trace["trace:gauge"], np.float32)
    assert np.array_equal(g[:-1], res["depth_gauge"][1:].astype(np.float32))
    point = sweep([trace], "lunge")["points"]
    nominal = next(p for p in point if p["value"] == 4.0)
    assert nominal["by_kind"]["breakthrough"] == 1.0 and nominal["runs_with_false_stops"] == 0
    # must differ: without the gauge's readings the sweep cannot read this exit
    with pytest.raises(ValueError, match="depth gauge"):
        sweep([{**trace, "trace:gauge": None}], "lunge")
    # a trace of the earlier layout (the gauge read off the tip's depth) is scored as then
    detector = json.loads(trace["trace:detector"])
    detector.update(gauge_step_m=1e-6, gauge_hz=1000.0)
    old = {**trace, "trace:gauge": None, "trace:detector": json.dumps(detector)}
    assert sweep([old], "lunge")["points"] == point
    noisy = simulate(load_scenario("femur-human-hand", [*GAUGE, "sensors.depth_noise_um=5",
                                                        "sim.t_end=2"]), metrics=False)  # fmt: skip
    g = np.frombuffer(trace_of(noisy)["trace:gauge"], np.float32).astype(float)
    assert np.array_equal(g[:-1], noisy["depth_gauge"][1:].astype(np.float32))
    assert np.std(g - noisy["depth"]) > 3e-6  # the gauge's noise, as its detector read it
    assert trace_of(simulate(load_scenario("femur-human-hand", ["sim.t_end=1"]),
                             metrics=False))["trace:gauge"] is None  # fmt: skip


def test_a_gauge_window_of_less_than_two_log_samples_is_refused():
    """A 3 ms window is two samples of a 1 kHz gauge, and not two of a 500 Hz log."""
    sc = load_scenario(
        "femur-human-hand", ["sensors.depth_hz=1000", "detector.lunge_window_s=0.003"]
    )
    assert StreamingObserver(sc).needs == ("depth",)
    with pytest.raises(ScenarioError, match="lunge_window_s = 0.003 s is shorter than two samples"):
        StreamingObserver(sc, h=1 / 500)


def test_observe_refuses_a_gauge_window_of_one_log_sample_in_one_line(gauge_run, tmp_path):
    out, _ = gauge_run
    cols = {k: v[::40] for k, v in log_columns(out).items()}  # 500 Hz
    path = write_log(cols, tmp_path / "slow.parquet", "parquet")
    window = ["--set", "detector.lunge_window_s=0.003"]
    r = cli("observe", str(path), "--scenario", str(out / "scenario.toml"), *window,
            "--out", str(tmp_path / "o"), "--no-figure")  # fmt: skip
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert "shorter than two samples at 500 Hz" in lines[0]
