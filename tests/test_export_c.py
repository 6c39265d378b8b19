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
