"""The observer and detector as portable C (issue 11): compiled with the system's compiler and
compared sample by sample with the StreamingObserver."""

from __future__ import annotations

import ctypes
import time

import numpy as np
import pytest

from drillsense import ScenarioError, detection, load_scenario, simulate
from drillsense.observers import dispatch
from drillsense.observers.config import KINDS
from drillsense.streaming import StreamingObserver

from .helpers import CC, build_c, c_events


@pytest.fixture(autouse=True)
def _a_compiler():
    """Every machine of this project has one (gcc); a test without it fails, saying so."""
    assert CC is not None, "no C compiler (cc, gcc, clang) found"


def _build(sc, tmp_path, float32: bool):
    return build_c(sc, tmp_path / ("f32" if float32 else "f64"), float32)


def _run_c(lib, sc, res, float32: bool, wrapped: bool = False):
    real = np.float32 if float32 else np.float64
    n = len(res.t)
    cols = [np.ascontiguousarray(res[k], real) for k in ("t", "i_a", "i_b", "i_c")]
    theta = np.mod(res["theta_m"], 2 * np.pi) if wrapped else res["theta_m"]
    cols.append(np.ascontiguousarray(theta, real))  # a drive's encoder gives it within a turn
    out = np.zeros(n, real)
    state = ctypes.create_string_buffer(8 * 64)  # larger than ds_observer
    lib.ds_init(state)
    ptr = [c.ctypes.data_as(ctypes.c_void_p) for c in cols]
    t0 = time.perf_counter()
    lib.ds_run(state, ctypes.c_int(n), *ptr, out.ctypes.data_as(ctypes.c_void_p))
    return out, (time.perf_counter() - t0) / n


@pytest.mark.parametrize("kind", KINDS)
def test_c_equals_the_streaming_observer(kind, tmp_path):
    sc = load_scenario("paper-torque", ["sim.log_dt=5e-5", f"observer.kind={kind}"])
    res = simulate(sc, metrics=False)
    ref, _, _ = StreamingObserver(sc).run(res.t, res["i_a"], res["i_b"], res["theta_m"],
                                          res["i_c"])  # fmt: skip
    scale = np.max(np.abs(ref["T_hat"]))
    out64, per_sample = _run_c(_build(sc, tmp_path, False), sc, res, False)
    assert np.max(np.abs(out64 - ref["T_hat"])) <= 1e-9 * scale
    wrapped, _ = _run_c(_build(sc, tmp_path, False), sc, res, False, wrapped=True)
    assert np.max(np.abs(wrapped - ref["T_hat"])) <= 1e-9 * scale  # the unwrapping is exact
    # float32, fed the angle within a turn as an encoder gives it: the step keeps its own
    # angles within a turn, so float32 keeps its resolution over the whole run
    out32, _ = _run_c(_build(sc, tmp_path, True), sc, res, True, wrapped=True)
    assert np.max(np.abs(out32 - ref["T_hat"])) <= 1e-3 * scale
    assert per_sample < 2e-6  # measured about 0.05 us; a loose bound for a noisy machine


@pytest.mark.parametrize("spread", [0.0, 3.0])
def test_c_detector_gives_the_same_events(spread, tmp_path):
    sc = load_scenario("femur-human-robot", ["sim.log_dt=5e-5", "sim.t_end=12",
                                             "stop.action=none", "sensors.current_noise_std=0",
                                             "sensors.current_adc_bits=0",
                                             "sensors.encoder_counts=0",
                                             f"detector.spread={spread}"])  # fmt: skip
    res = simulate(sc, metrics=False)
    obs = StreamingObserver(sc)
    _, events, _ = obs.run(res.t, res["i_a"], res["i_b"], res["theta_m"], res["i_c"])
    lib = _build(sc, tmp_path, False)
    state = ctypes.create_string_buffer(8 * 64)
    lib.ds_init(state)
    got = c_events(lib, [res[k] for k in ("t", "i_a", "i_b", "i_c", "theta_m")], state=state)
    kinds = {"enter_cortical": 1, "enter_cancellous": 2, "breakthrough": 3}
    assert got == [(kinds[e["kind"]], round(e["t"], 9)) for e in events] and len(got) == 2
    # the detector's whole state, C against Python: the spread's measure too, when it is on
    c_ds = np.frombuffer(state, np.float64, detection.S_SIZE, 8 * dispatch.S_SIZE)
    assert np.allclose(c_ds, obs._ds, rtol=1e-9, atol=1e-12)
    assert (c_ds[detection.S_N] > 0) == (spread > 0)


def test_a_sample_that_is_not_finite_is_refused_and_changes_nothing(tmp_path):
    """As the streaming observer's SampleError: DS_BAD_SAMPLE, the state as it was; ds_run
    says which sample, having taken those before it."""
    sc = load_scenario("paper-torque", ["sim.log_dt=5e-5", "sim.t_end=0.05"])
    res = simulate(sc, metrics=False)
    lib = _build(sc, tmp_path, False)
    lib.ds_step.restype = lib.ds_run.restype = ctypes.c_int
    state = ctypes.create_string_buffer(8 * 64)
    lib.ds_init(state)
    d = ctypes.c_double
    t_hat, b_hat = d(), d()
    c_events(lib, [res[k][:400] for k in ("t", "i_a", "i_b", "i_c", "theta_m")], state=state)
    before = state.raw
    for bad in range(5):
        row = [res[k][400] for k in ("t", "i_a", "i_b", "i_c", "theta_m")]
        row[bad] = np.nan if bad % 2 else np.inf
        code = lib.ds_step(state, *map(d, row), ctypes.byref(t_hat), ctypes.byref(b_hat))
        assert code == -1 and state.raw == before
    # a review: time going backwards changed the state, where the streaming observer refuses it
    row = [res[k][399] for k in ("t", "i_a", "i_b", "i_c", "theta_m")]
    for t_back in (row[0], row[0] - 1e-3):
        code = lib.ds_step(state, d(t_back), *map(d, row[1:]), ctypes.byref(t_hat),
                           ctypes.byref(b_hat))  # fmt: skip
        assert code == -1 and state.raw == before
    cols = [np.ascontiguousarray(res[k][400:500], float) for k in ("t", "i_a", "i_b", "i_c")]
    theta = np.array(res["theta_m"][400:500])
    theta[37] = np.nan
    out = np.zeros(100)
    ptr = [c.ctypes.data_as(ctypes.c_void_p) for c in (*cols, theta)]
    assert lib.ds_run(state, ctypes.c_int(100), *ptr, out.ctypes.data_as(ctypes.c_void_p)) == -38
    # must differ: the 37 samples before it were taken
    assert state.raw != before and np.all(out[:37] != 0.0) and np.all(out[37:] == 0.0)


def _hall_log(tmp_path, lost: tuple[float, float] | None = None):
    """paper-torque's run as a hall-only log at the control rate (``lost``: a stretch cut
    out): the scenario, the log's columns, each sample's hall states."""
    from drillsense.io.export import log_columns
    from drillsense.io.output import write_run

    sc = load_scenario("paper-torque", ["sim.log_dt=5e-5", "sensors.position=hall"])
    write_run(tmp_path / "r", simulate(sc), figure=False)
    cols = log_columns(tmp_path / "r", hall=True)
    if lost is not None:
        keep = (cols["t"] < lost[0]) | (cols["t"] >= lost[1])
        cols = {k: v[keep] for k, v in cols.items()}
    halls = list(zip(*(cols[k].astype(int).tolist() for k in ("hall_a", "hall_b", "hall_c")),
                     strict=True))  # fmt: skip
    return sc, cols, halls


def _hall_c(sc, folder):
    """The scenario's C, built, with a ds_observer and a ds_hall initialised."""
    lib = build_c(sc, folder)
    lib.ds_hall_angle.restype, lib.ds_step.restype = ctypes.c_double, ctypes.c_int
    state, hall = ctypes.create_string_buffer(8 * 64), ctypes.create_string_buffer(64)
    lib.ds_init(state)
    lib.ds_hall_init(hall)
    return lib, state, hall


def test_the_c_reads_hall_states_as_the_streaming_observer(tmp_path):
    """Found by a review: a drive with hall sensors only had no angle to give ds_step. The
    C's hall tracker (ds_hall_angle) gives the streaming observer's estimate and events from
    the hall states, and a state that is no sector is refused, the state unchanged."""
    sc, cols, halls = _hall_log(tmp_path)
    n = len(cols["t"])
    obs, ref, events = StreamingObserver(sc), np.zeros(n), []
    for k in range(n):
        ref[k], _, e = obs.update(cols["t"][k], cols["i_a"][k], cols["i_b"][k], hall=halls[k])
        if e:
            events.append((e["kind"], round(e["t"], 9)))
    lib, state, hall = _hall_c(sc, tmp_path / "c")
    d = ctypes.c_double
    t_hat, b_hat = d(), d()
    got, codes = np.zeros(n), []
    names = {1: "enter_cortical", 2: "enter_cancellous", 3: "breakthrough"}
    for k in range(n):
        t, i_a, i_b = cols["t"][k], cols["i_a"][k], cols["i_b"][k]
        if k == n // 2:  # a sensor fault: no sector, refused, nothing changed
            bad = lib.ds_hall_angle(hall, d(t), 0, 0, 0)
            assert np.isnan(bad)
            assert lib.ds_step(state, d(t), d(i_a), d(i_b), d(-(i_a + i_b)), d(bad),
                               ctypes.byref(t_hat), ctypes.byref(b_hat)) == -1  # fmt: skip
        theta = lib.ds_hall_angle(hall, d(t), *halls[k])
        code = lib.ds_step(state, d(t), d(i_a), d(i_b), d(-(i_a + i_b)), d(theta),
                           ctypes.byref(t_hat), ctypes.byref(b_hat))  # fmt: skip
        got[k] = t_hat.value
        if code:
            codes.append((names[code], round(t, 9)))
    assert np.max(np.abs(got - ref)) <= 1e-9 * np.max(np.abs(ref))
    assert codes == events and len(events) == 4


def test_the_c_hall_tracker_over_a_gap_is_the_streaming_observers(tmp_path):
    """Found by a review: across a gap that changed the sector, the streaming observer's
    bridge read a full sector more than its next update, and the C's order was unsaid. Now
    one order (ds_hall_gap, ds_hall_angle, ds_bridge, ds_step) gives the streaming observer's
    bridge then update, to 1e-9, through 20 ms lost in the first cortex."""
    sc, cols, halls = _hall_log(tmp_path, lost=(1.5, 1.52))
    after = int(np.argmax(np.diff(cols["t"]))) + 1  # the first sample after the gap
    gap_s = float(cols["t"][after] - cols["t"][after - 1]) - 5e-5
    assert halls[after] != halls[after - 1]  # the sector changed in the gap
    n = len(cols["t"])
    obs, ref = StreamingObserver(sc), np.zeros(n)
    lib, state, hall = _hall_c(sc, tmp_path / "c")
    d = ctypes.c_double
    t_hat, b_hat = d(), d()
    got = np.zeros(n)
    for k in range(n):
        t, i_a, i_b = cols["t"][k], cols["i_a"][k], cols["i_b"][k]
        if k == after:
            obs.bridge(gap_s, hall=halls[k])
            lib.ds_hall_gap(hall)
        ref[k], _, _ = obs.update(t, i_a, i_b, hall=halls[k])
        theta = lib.ds_hall_angle(hall, d(t), *halls[k])
        if k == after:
            lib.ds_bridge(state, d(gap_s), d(theta))
        lib.ds_step(state, d(t), d(i_a), d(i_b), d(-(i_a + i_b)), d(theta),
                    ctypes.byref(t_hat), ctypes.byref(b_hat))  # fmt: skip
        got[k] = t_hat.value
    assert np.max(np.abs(got - ref)) <= 1e-9 * np.max(np.abs(ref))
    # the bridged estimate goes on where it was (the 2 N*m cortex), not from a jump
    assert abs(ref[after + 10] - ref[after - 1]) < 0.05 * np.max(np.abs(ref))


def test_continuous_control_is_refused_in_one_line_naming_the_key(tmp_path):
    """Found by a review: the line named no key (an observer 'changes under a shift')."""
    from .conftest import cli

    r = cli("export-c", "paper-torque", "--set", "drive.control=continuous", "--out",
            str(tmp_path / "c"))  # fmt: skip
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and 'drive.control = "continuous"' in lines[0]
    assert 'allowed: drive.control = "discrete"' in lines[0] and not (tmp_path / "c").exists()


def test_a_kind_on_an_engine_the_c_has_no_step_for_is_refused(monkeypatch, tmp_path):
    """Found by a review: a new kind's engine fell to the C's state-space step and the C
    returned T_hat = 0 throughout, without a word. Must-differ: the kind's own engine writes."""
    import dataclasses

    from drillsense import export_c as exporting
    from drillsense.observers.registry import kind_of

    sc = load_scenario("femur-human-robot")
    assert exporting.export_c(sc, tmp_path / "ok")
    other = dataclasses.replace(kind_of(sc), engine=7)
    monkeypatch.setattr(exporting, "kind_of", lambda _sc: other)
    with pytest.raises(ScenarioError, match="runs an engine \\(7\\) the C export has no step"):
        exporting.export_c(sc, tmp_path / "no")
    assert not (tmp_path / "no").exists()


def test_an_encoder_zero_anywhere_and_a_wrapped_angle_read_as_the_rotor_turned(tmp_path):
    """Found by a review: the C and the StreamingObserver read a first angle of 2.5 rad as a
    turn in one sample (a false entry, no breakthrough); the StreamingObserver took an angle
    wrapped to a turn as turns backwards, and ignored log.offset_deg, which the C bakes in.
    Now the first sample is the origin, the angle is unwrapped sample to sample and the
    offset is the scenario's. Oracle: the same log with the angle as the kernel logged it.
    Must-differ: the origin forced to 0, as before."""
    base = ["sim.log_dt=5e-5", "sim.t_end=12", "stop.action=none"]
    res = simulate(load_scenario("femur-human-robot", base), metrics=False)
    cols = [res[k] for k in ("t", "i_a", "i_b", "i_c")]
    theta = res["theta_m"]
    # the encoder's zero 2.5 rad on: its electrical zero -2.5 pole pairs, in log.offset_deg
    pp = res.scenario.motor.pole_pairs
    sc = load_scenario(
        "femur-human-robot", [*base, f"log.offset_deg={float(np.degrees(-2.5 * pp)) % 360 - 360!r}"]
    )

    def events(scenario, obs_theta, **kw):
        _, ev, _ = StreamingObserver(scenario, **kw).run(*cols[:3], obs_theta, cols[3])
        return [(e["kind"], round(e["t"], 6)) for e in ev]

    truth = events(res.scenario, theta)
    assert len(truth) == 2
    assert events(sc, theta + 2.5) == truth
    assert events(sc, np.mod(theta + 2.5, 2 * np.pi)) == truth
    assert events(sc, theta + 2.5, theta0=0.0) != truth  # must differ
    # sample by sample, wrapped: the same estimates as the whole run
    ref, _, _ = StreamingObserver(res.scenario).run(*cols[:3], theta, cols[3])
    obs = StreamingObserver(res.scenario)
    wrapped = np.mod(theta, 2 * np.pi)
    one = [obs.update(cols[0][k], cols[1][k], cols[2][k], wrapped[k], cols[3][k])[0]
           for k in range(4000)]  # fmt: skip
    assert np.allclose(one, ref["T_hat"][:4000], rtol=0, atol=1e-9 * np.max(np.abs(ref["T_hat"])))
    lib = _build(sc, tmp_path, False)
    kinds = {1: "enter_cortical", 2: "enter_cancellous", 3: "breakthrough"}
    # a counter that wraps after 16 turns (a 16-bit register at 4096 counts a turn): a review
    # found the C took its wrap for one turn back
    for shifted in (theta + 2.5, np.mod(theta + 2.5, 2 * np.pi), np.mod(theta + 2.5, 32 * np.pi)):
        state = ctypes.create_string_buffer(8 * 64)
        lib.ds_init(state)
        got = c_events(lib, [*cols, shifted], state=state)
        assert [(kinds[c], round(t, 6)) for c, t in got] == truth


def test_a_bridge_before_any_sample_starts_the_angle_as_a_plain_start_does(tmp_path):
    """Found by a second review: a bridge as the first call left the speed filter's last
    angle at the kernel's start, 4.7 mN*m off in the C (17 for the Kalman filter) and in
    Python at an angle of 0. Oracle: the same samples from a plain start."""
    sc = load_scenario("paper-torque", ["sim.log_dt=5e-5", "sim.t_end=0.5"])
    res = simulate(sc, metrics=False)
    k0 = 4000
    cols = [res[k][k0:] for k in ("t", "i_a", "i_b", "i_c")]
    theta = np.mod(res["theta_m"][k0:], 2 * np.pi)
    plain, _, _ = StreamingObserver(sc).run(*cols[:3], theta, cols[3])
    scale = np.max(np.abs(plain["T_hat"]))
    bridged = StreamingObserver(sc)
    bridged.bridge(0.0, float(theta[0]))
    got, _, _ = bridged.run(*cols[:3], theta, cols[3])
    assert np.max(np.abs(got["T_hat"] - plain["T_hat"])) <= 1e-9 * scale
    lib = _build(sc, tmp_path, False)
    lib.ds_bridge.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double]
    state = ctypes.create_string_buffer(8 * 64)
    lib.ds_init(state)
    lib.ds_bridge(state, 0.0, float(theta[0]))
    ptr = [np.ascontiguousarray(c, float) for c in (*cols, theta)]
    out = np.zeros(len(theta))
    lib.ds_run(state, ctypes.c_int(len(theta)), *[c.ctypes.data_as(ctypes.c_void_p) for c in ptr],
               out.ctypes.data_as(ctypes.c_void_p))  # fmt: skip
    # the C keeps its angle within a turn: rounding apart, where the fault was 4.7e-3 N*m
    assert np.max(np.abs(out - plain["T_hat"])) <= 1e-10


def _gap_in_a_hold(tmp_path):
    """paper-torque at the control rate to past its cancellous entry, 5 ms lost 10 ms after
    the cortical entry (in the detector's 0.3 s hold), the C built: the scenario, the cut
    log's (t, i_a, i_b, i_c, theta_m), the first sample after the gap, gap_s, the library."""
    sc = load_scenario("paper-torque", ["sim.log_dt=5e-5", "sim.t_end=2.5"])
    res = simulate(sc, metrics=False)
    a = res.events[0]["t"] + 0.01
    keep = (res.t < a) | (res.t >= a + 0.005)
    sig = [np.ascontiguousarray(res[k][keep], float) for k in ("t", "i_a", "i_b", "i_c",
                                                               "theta_m")]  # fmt: skip
    k = int(np.argmax(np.diff(sig[0]) > 1e-3)) + 1
    gap_s = float(sig[0][k] - sig[0][k - 1]) - sc.control_dt
    lib = _build(sc, tmp_path, False)
    lib.ds_bridge.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double]
    lib.ds_bridge.restype = ctypes.c_int
    return sc, sig, k, gap_s, lib


def _bridged_events(sc, sig, k, gap_s, after_gap: float | None = None):
    """The streaming observer's events over the cut log, bridged at sample k (``after_gap``:
    the detector's clock moved by it besides, unclamped)."""
    obs = StreamingObserver(sc)
    _, first, _ = obs.run(*(x[:k] for x in (sig[0], sig[1], sig[2], sig[4], sig[3])))
    obs.bridge(gap_s, float(sig[4][k]))
    if after_gap is not None:
        detection.after_gap(obs._ds, after_gap)
    _, rest, _ = obs.run(*(x[k:] for x in (sig[0], sig[1], sig[2], sig[4], sig[3])))
    codes = {"enter_cortical": 1, "enter_cancellous": 2, "breakthrough": 3}
    return [(codes[e["kind"]], round(e["t"], 9)) for e in first + rest]


def test_a_bridge_with_an_input_not_finite_is_refused_and_changes_nothing(tmp_path):
    """Found by a review: ds_bridge checked none of its inputs. A NaN angle (ds_hall_angle's
    for a faulty hall state, passed on by the header's own recipe) made T_hat NaN for good and
    every later event lost; a NaN gap in the detector's hold gave a false entry, then a
    breakthrough (3) at the cancellous entry: a drill stopped in the bone; an infinite gap
    silenced every later event. Now each is refused as StreamingObserver.bridge refuses it:
    DS_BAD_SAMPLE, the state as it was (must differ: the bridge had written them into it), and
    a good bridge after them gives the streaming observer's events."""
    from drillsense.streaming import SampleError

    sc, sig, k, gap_s, lib = _gap_in_a_hold(tmp_path)
    want = _bridged_events(sc, sig, k, gap_s)
    assert [code for code, _ in want] == [1, 2]
    state = ctypes.create_string_buffer(8 * 64)
    lib.ds_init(state)
    got = c_events(lib, [x[:k] for x in sig], state=state)
    before = state.raw
    theta = float(sig[4][k])
    obs = StreamingObserver(sc)
    for bad_gap, bad_theta in ((np.nan, theta), (np.inf, theta), (-np.inf, theta),
                               (gap_s, np.nan), (gap_s, np.inf), (np.nan, np.nan)):  # fmt: skip
        code = lib.ds_bridge(state, bad_gap, bad_theta)
        assert state.raw == before and code == -1
        with pytest.raises(SampleError):
            obs.bridge(bad_gap, bad_theta)
    assert lib.ds_bridge(state, gap_s, theta) == 0 and state.raw != before
    got += c_events(lib, [x[k:] for x in sig], state=state)
    assert got == want


def test_a_negative_gap_is_taken_as_none_as_the_streaming_observer_takes_it(tmp_path):
    """Found by a review: a negative gap_s moved the C detector's hold back by it (-1 s: a
    false entry 45 ms after the first, then a breakthrough (3) at the cancellous entry),
    where StreamingObserver.bridge takes it as 0. Now the C's events are the streaming
    observer's, a gap of 0's. Must-differ: the hold moved back by the gap (the detector's
    clock moved by -1 s unclamped, as the C had it)."""
    sc, sig, k, _, lib = _gap_in_a_hold(tmp_path)
    want = _bridged_events(sc, sig, k, -1.0)
    assert want == _bridged_events(sc, sig, k, 0.0) and [c for c, _ in want] == [1, 2]
    assert _bridged_events(sc, sig, k, 0.0, after_gap=-1.0) != want  # must differ
    for gap_s in (-1.0, -1e-3):
        state = ctypes.create_string_buffer(8 * 64)
        lib.ds_init(state)
        got = c_events(lib, [x[:k] for x in sig], state=state)
        code = lib.ds_bridge(state, gap_s, float(sig[4][k]))
        got += c_events(lib, [x[k:] for x in sig], state=state)
        assert got == want and code == 0


def test_finite_math_only_is_refused_at_compile_time_naming_the_flag(tmp_path):
    """Found by a review: the C refused -ffast-math (__FAST_MATH__) but compiled under
    -ffinite-math-only alone, where isfinite may be folded to true and a NaN sample taken.
    Now that flag stops the compile with an #error naming it. Must-differ: the same source
    compiles without it."""
    import subprocess

    from drillsense.export_c import export_c

    from .helpers import C_FLAGS

    _, c = export_c(load_scenario("paper-torque"), tmp_path)
    cmd = [CC, *C_FLAGS, "-c", str(c), "-o", str(tmp_path / "o.o")]
    assert subprocess.run(cmd, capture_output=True).returncode == 0  # must differ
    r = subprocess.run([*cmd, "-ffinite-math-only"], capture_output=True, text=True)
    assert r.returncode != 0 and "compile without -ffinite-math-only" in r.stderr, r.stderr


def test_a_faulty_hall_state_after_a_gap_is_refused_and_bridged_at_the_next_sample(tmp_path):
    """Found by a review: the header's hall recipe passed ds_hall_angle's NAN for a faulty
    state straight to ds_bridge, which took it: T_hat NaN from then on. Now ds_bridge refuses
    it (DS_BAD_SAMPLE, as StreamingObserver.bridge's SampleError) and the recipe's three calls
    at the next sample, over a gap one sample longer, give the streaming observer's estimate,
    to 1e-9."""
    from drillsense.streaming import SampleError

    sc, cols, halls = _hall_log(tmp_path, lost=(1.5, 1.52))
    after = int(np.argmax(np.diff(cols["t"]))) + 1  # the first sample after the gap
    gap_s = float(cols["t"][after] - cols["t"][after - 1]) - 5e-5
    n = len(cols["t"])
    obs, ref = StreamingObserver(sc), np.zeros(n)
    lib, state, hall = _hall_c(sc, tmp_path / "c")
    lib.ds_bridge.restype = ctypes.c_int
    d = ctypes.c_double
    t_hat, b_hat = d(), d()
    got = np.zeros(n)
    for k in range(n):
        t, i_a, i_b = cols["t"][k], cols["i_a"][k], cols["i_b"][k]
        if k == after:  # a sensor fault on the first sample after the gap: refused
            with pytest.raises(SampleError):
                obs.bridge(gap_s, hall=(0, 0, 0))
            lib.ds_hall_gap(hall)
            bad = lib.ds_hall_angle(hall, d(t), 0, 0, 0)
            assert np.isnan(bad)
            before = state.raw
            code = lib.ds_bridge(state, d(gap_s), d(bad))
            assert state.raw == before and code == -1
            continue
        if k == after + 1:  # the gap, one sample longer
            obs.bridge(gap_s + 5e-5, hall=halls[k])
            lib.ds_hall_gap(hall)
        ref[k], _, _ = obs.update(t, i_a, i_b, hall=halls[k])
        theta = lib.ds_hall_angle(hall, d(t), *halls[k])
        if k == after + 1:
            assert lib.ds_bridge(state, d(gap_s + 5e-5), d(theta)) == 0
        lib.ds_step(state, d(t), d(i_a), d(i_b), d(-(i_a + i_b)), d(theta),
                    ctypes.byref(t_hat), ctypes.byref(b_hat))  # fmt: skip
        got[k] = t_hat.value
    assert np.max(np.abs(got - ref)) <= 1e-9 * np.max(np.abs(ref))
