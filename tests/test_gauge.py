"""The depth gauge: its reading, and the hand's exit read from its feed rate (a lunge)."""

import math

import numpy as np
import pytest

from drillsense import load_scenario, sensors, simulate
from drillsense.detection import DetectorParams, detect_offline
from drillsense.sensors import SensorsParams

from .conftest import assert_run_refused

GAUGE = ["sensors.depth_hz=1000"]


def _reading_block(**kw) -> np.ndarray:
    sp = np.zeros(sensors.P_SIZE)
    sensors.pack(sp, SensorsParams(**kw), 1, 7, 20000.0)
    return sp


def test_the_gauge_reads_whole_steps_every_so_many_samples_and_holds_between():
    sp = _reading_block(depth_hz=1000.0, depth_step_um=1.0)
    assert sensors.measure_depth(sp, 12.3456e-3, 0.0, 0) == pytest.approx(12.345e-3, abs=1e-12)
    assert sensors.measure_depth(sp, 13.0e-3, 5.0e-3, 7) == 5.0e-3  # between samples: held
    assert sensors.measure_depth(sp, 13.0007e-3, 5.0e-3, 20) == pytest.approx(13.0e-3, abs=1e-12)
    assert math.isnan(sensors.measure_depth(_reading_block(), 1e-3, 0.0, 0))  # no gauge
    noisy = _reading_block(depth_hz=1000.0, depth_step_um=0.0, depth_noise_um=2.0)
    draws = np.array([sensors.measure_depth(noisy, 0.01, 0.0, 20 * k) for k in range(20000)])
    assert abs(np.std(draws - 0.01) / 2e-6 - 1.0) < 0.03  # 1.5 % is the estimate's spread
    assert abs(np.mean(draws - 0.01)) < 0.1e-6


def _bicortical(t_lunge: float, v_after: float, wobble: float = 0.0, stall=(0.0, 0.0)):
    """A torque record of two cortices and the canal between (as the canal band's test), the
    far cortex from 15 s, its torque dropping to soft tissue at 25 s; and a gauge's depth
    (m) at 1 mm/s, varying by ``wobble`` (relative, 1 s period), still over ``stall`` (from,
    to), that runs at ``v_after`` from ``t_lunge`` on."""
    t = np.round(np.arange(0.0, 27.0, 1e-3), 9)
    x = np.where(t < 0.5, 0.001, 0.02)
    x = np.where((t >= 10.0) & (t < 15.0), 0.001, x)
    x = np.where(t >= 25.0, 0.001, x)
    v = 1e-3 * (1.0 + wobble * np.sin(2.0 * np.pi * t))
    v = np.where((t >= stall[0]) & (t < stall[1]), 0.0, v)
    v = np.where(t >= t_lunge, v_after, v)
    z = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * 1e-3)])
    return t, x, z


def test_a_lunge_past_four_times_the_feed_is_the_exit_within_two_windows():
    """The feed jumps from 1 to 10 mm/s at 20 s: a window's rate (its mean depth less the
    window's before, over 5 ms) passes 4 times the level within two windows of the jump, and
    the torque's own drop at 25 s is no exit; at 3.5 mm/s (under the lunge) nothing is, and
    without the gauge the torque's drop is, at the CUSUM's n (0.95 - 0.2) dt > alarm_s,
    n = 14 samples."""
    kinds = ["enter_cortical", "enter_cancellous", "enter_cortical", "breakthrough"]
    t, x, z = _bicortical(20.0, 10e-3)
    hand = detect_offline(t, x, DetectorParams(), True, z)
    assert [e["kind"] for e in hand] == kinds
    assert 20.0 <= hand[3]["t"] <= 20.0 + 2 * 0.005 + 1e-9
    t, x, z = _bicortical(20.0, 3.5e-3)
    assert [e["kind"] for e in detect_offline(t, x, DetectorParams(), True, z)] == kinds[:3]
    torque = detect_offline(t, x, DetectorParams(), True)  # no gauge: the torque's exit
    assert [e["kind"] for e in torque] == kinds
    assert torque[3]["t"] == pytest.approx(25.0 + 13e-3, abs=1e-9)
    # a robot's feed (auto) keeps the torque's exit, gauge or not
    robot = detect_offline(t, x, DetectorParams(), False, z)
    assert robot[3]["t"] == pytest.approx(25.0 + 13e-3, abs=1e-9)


def test_a_feed_that_varies_by_forty_percent_is_no_lunge():
    """A feed of 1 mm/s +-40 % (a bone varying along the path): 0.6-1.4 mm/s, at most
    1.4 / 0.6 = 2.3 times any level within it, under the lunge of 4; the jump to 10 mm/s is
    still seen within two windows."""
    t, x, z = _bicortical(22.0, 10e-3, wobble=0.4)
    events = detect_offline(t, x, DetectorParams(), True, z)
    assert [e["kind"] for e in events][3:] == ["breakthrough"]
    assert 22.0 <= events[3]["t"] <= 22.0 + 0.010 + 1e-9


@pytest.mark.parametrize(
    "stall",
    [(17.0, 19.0), (15.15, 15.5)],  # in the cortex; over the level's start (15.2-15.4 s)
)
def test_a_pause_of_the_hand_is_no_lunge_and_the_exit_is_still_seen(stall):
    """The hand holds still: over 2 s in the cortex the rates near 0 lie below the level's
    band (a factor sqrt(lunge) = 2) and, after hold_s of them, start the level again, whose
    mean is then 0 and begun again until the hand moves; over the level's start alike. The
    feed's return is no lunge, and the jump at 20 s is seen within two windows either way."""
    t, x, z = _bicortical(20.0, 10e-3, stall=stall)
    events = detect_offline(t, x, DetectorParams(), True, z)
    assert [e["kind"] for e in events][3:] == ["breakthrough"]
    assert 20.0 <= events[3]["t"] <= 20.0 + 0.010 + 1e-9


def test_the_hand_with_a_gauge_stops_within_two_mm_and_the_torque_alone_differs():
    """femur-human-hand with a 1 kHz gauge of 1 um: the exit seen from the feed's lunge, the
    bit stopped with its cone in the cortex; its events differ from the torque's exit."""
    with_gauge = simulate(load_scenario("femur-human-hand", GAUGE))
    torque = simulate(load_scenario("femur-human-hand"))
    m = with_gauge.metrics["drilling"]
    assert [e["kind"] for e in with_gauge.events][-1] == "breakthrough"
    assert 0.0 < m["plunge_mm"] < 2.0 and not m["breakthrough_complete"]
    assert with_gauge.events[-1]["t"] != torque.events[-1]["t"]


@pytest.mark.parametrize(
    "sets, words",
    [
        (["detector.exit=feed"], "sensors.depth_hz > 0"),
        (["detector.exit=feed", "feed.mode=robot", *GAUGE], "no lunge to read"),
        ([*GAUGE, "detector.lunge_window_s=0.001"], ">= 0.002 s"),
        (["sensors.depth_hz=30000"], "at most the control rate, 20000 Hz"),
        (["detector.lunge=1"], "detector.lunge"),
        ([*GAUGE, "detector.exit=feed", "detector.kind=level"], 'detector.kind = "cusum"'),
    ],
)
def test_gauge_settings_that_cannot_work_are_refused(sets, words):
    assert_run_refused("femur-human-hand", sets, words)


def test_the_streaming_observer_and_the_c_read_the_gauge_only_where_it_reads_the_exit(tmp_path):
    from drillsense.export_c import export_c
    from drillsense.streaming import StreamingObserver

    # both read it as the kernel does (tests/test_sensor_logs.py), where it reads the exit
    assert StreamingObserver(load_scenario("femur-human-hand", GAUGE)).needs == ("depth",)
    torque = load_scenario("femur-human-hand", [*GAUGE, "detector.exit=torque"])
    assert StreamingObserver(torque).needs == ()
    h, c = export_c(torque, tmp_path)
    assert "ds_real theta_m, ds_real *t_hat" in h.read_text()
    assert "lunge_step" not in c.read_text()
