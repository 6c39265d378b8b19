"""Detection: every transition found, no false event, causal."""

import numpy as np
import pytest

from drillsense.detection import DetectorParams, detect_offline

from .helpers import cortex


@pytest.mark.parametrize("fixture", ["paper_torque", "paper_friction"])
def test_every_transition_detected_no_false(fixture, request):
    res = request.getfixturevalue(fixture)
    det = res.metrics["detection"]
    assert det["missed"] == 0
    assert det["false_events"] == 0
    assert [r["kind"] for r in det["transitions"]] == res.scenario.tissue.kind
    # measured 30.7 and 48.2 ms (December 2026); a review found the bound of 200 ms loose
    # enough to pass a detector four times slower
    assert det["max_latency_ms"] < 60.0
    assert det["max_path_mm"] < 0.06


def test_detector_is_causal(paper_torque):
    """Events found on a prefix of the log are exactly the full run's events up to its end."""
    t, x = paper_torque["t"], paper_torque["T_hat"]
    params = paper_torque.scenario.detector
    full = detect_offline(t, x, params)
    assert len(full) == 4
    for cut in (1.05, 2.5, 3.2, 4.1):
        n = int(np.searchsorted(t, cut))
        prefix = detect_offline(t[:n], x[:n], params)
        assert prefix == [e for e in full if e["t"] < t[n - 1] + 1e-12]


def test_detector_sees_no_event_in_a_flat_signal():
    t = np.arange(0, 3, 1e-3)
    assert detect_offline(t, 0.1 * np.ones_like(t), DetectorParams()) == []


def test_detector_refuses_a_signal_and_times_of_other_lengths():
    """The compiled loop reads x and the gauge at every t: a shorter one is refused, not read
    past its end."""
    t = np.arange(0, 1, 1e-3)
    with pytest.raises(ValueError, match="x has 999 samples against 1000 of t"):
        detect_offline(t, np.zeros(999), DetectorParams())
    with pytest.raises(ValueError, match="depth has 10 samples against 1000 of t"):
        detect_offline(t, np.zeros(1000), DetectorParams(exit="feed"), hand=True,
                       depth=np.zeros(10))  # fmt: skip


def test_detector_kinds_follow_the_cortex_count():
    t = np.arange(0, 5, 1e-3)
    x = np.where((t > 1) & (t < 2) | (t > 3) & (t < 4), 2.0, 0.0)
    kinds = [e["kind"] for e in detect_offline(t, x, DetectorParams())]
    assert kinds == ["enter_cortical", "enter_cancellous", "enter_cortical", "breakthrough"]


def test_the_spread_band_is_the_cortex_own_variation():
    """With spread = 3 the band measures the cortex's relative variation: its standard
    deviation, against the one drawn (white noise of 0.1; the band's truncation at 3 standard
    deviations makes it 1.3 % smaller, at 2 before it widens 12 %)."""
    from drillsense import detection as dn

    t, x = cortex(0.1, 30.0)
    dp, ds = np.zeros(dn.P_SIZE), np.zeros(dn.S_SIZE)
    dn.pack(dp, DetectorParams(spread=3.0, cortices=1), 1e-3)
    codes = [dn.step(dp, ds, t[k], x[k]) for k in range(len(t))]
    assert [c for c in codes if c] == [1]  # the cortex entered, nothing else
    s = np.sqrt(ds[dn.S_MEAN2] - ds[dn.S_MEAN] ** 2)
    assert abs(s / 0.1 - 1.0) < 0.04
    # counted: most of the cortex (the entry's hold lasts while white noise still crosses the
    # unwidened band, seconds here), the last one or two windows held back
    assert 20.0 < ds[dn.S_N] * 1e-3 < 29.5 - 0.2 - 0.5
    assert 0.45 < (ds[dn.S_AN] + ds[dn.S_BN]) * 1e-3 <= 1.0


def test_the_spread_band_drops_what_it_held_back_at_an_event():
    """At the exit's event the one or two windows held back (0.5-1 s before it, where the
    exit's own first loss lies) are dropped, not counted: what the band measured is what had
    been counted 0.5-1 s before the event."""
    from drillsense import detection as dn

    t, x = cortex(0.1, 27.0)
    x = np.where(t >= 25.0, 0.02 * np.clip(1.0 - (t - 25.0) / 0.5, 0.001, None), x)  # a ramp
    dp, ds = np.zeros(dn.P_SIZE), np.zeros(dn.S_SIZE)
    dn.pack(dp, DetectorParams(spread=3.0, cortices=1), 1e-3)
    total = np.zeros(len(t))  # every sample counted so far, held back or not
    for k in range(len(t)):
        before = ds[dn.S_N] + ds[dn.S_AN] + ds[dn.S_BN]
        if dn.step(dp, ds, t[k], x[k]) == 3:
            break
        total[k] = ds[dn.S_N] + ds[dn.S_AN] + ds[dn.S_BN]
    assert t[k] > 25.0 and before > 0
    assert ds[dn.S_AN] == ds[dn.S_BN] == 0.0
    assert total[k - 1000] <= ds[dn.S_N] <= total[k - 500]


def test_the_spread_band_ignores_a_dip_the_fixed_band_stops_on():
    """A sustained dip of 25 % in a cortex that varies by 10 %: the fixed band (drift 0.2)
    reads it as the exit at 15 + alarm_s / (0.25 - 0.2) = 15.2 s, a false stop; the band of
    3 standard deviations (0.3) does not, and the true exit at 25 s (a drop of 95 %) is seen at
    25 + alarm_s / (0.95 - 0.3), 15 ms later, as the CUSUM accumulates."""
    t, x = cortex(0.1, 27.0)
    x = np.where((t >= 15.0) & (t < 15.4), 0.75 * x, x)
    x = np.where(t >= 25.0, 0.001, x)
    fixed = detect_offline(t, x, DetectorParams(cortices=1))
    wide = detect_offline(t, x, DetectorParams(cortices=1, spread=3.0))
    assert [e["kind"] for e in fixed][:2] == ["enter_cortical", "breakthrough"]
    assert abs(fixed[1]["t"] - 15.2) < 0.06
    assert [e["kind"] for e in wide] == ["enter_cortical", "breakthrough"]
    assert 25.0 < wide[1]["t"] < 25.03


def test_the_canal_band_ignores_a_dip_the_drift_band_reads_as_the_canal():
    """A sustained dip of 25 % in the near cortex (20 mN*m): with the canal's band at the drift
    (0.2, the rule before canal_drift) it is read as the canal at the first 1 ms sample n of
    the dip with n (0.25 - 0.2) dt > alarm_s, n = 201 (202: the baseline, converging from the
    entry on its 1 s average, is 0.05 % below the level at 8 s); with the default 0.3 it is
    not, and the canal's own drop to 5 % (d = -0.95) is seen at n (0.95 - 0.3) dt > alarm_s,
    n = 16, where the drift's band would see it at n = 14. The far cortex's exit keeps the
    drift's band (the plunge is unchanged): n = 14 in both."""
    t = np.round(np.arange(0.0, 22.0, 1e-3), 9)
    x = np.where(t < 0.5, 0.001, 0.02)
    x = np.where((t >= 8.0) & (t < 8.4), 0.015, x)
    x = np.where((t >= 10.0) & (t < 15.0), 0.001, x)
    x = np.where(t >= 20.0, 0.001, x)
    new = detect_offline(t, x, DetectorParams())
    old = detect_offline(t, x, DetectorParams(canal_drift=0.2))
    kinds = ["enter_cortical", "enter_cancellous", "enter_cortical", "breakthrough"]
    assert [e["kind"] for e in new] == kinds
    assert new[1]["t"] == pytest.approx(10.0 + 15e-3, abs=1e-9)
    assert new[3]["t"] == pytest.approx(20.0 + 13e-3, abs=1e-9)
    assert [e["kind"] for e in old][:2] == ["enter_cortical", "enter_cancellous"]
    assert old[1]["t"] == pytest.approx(8.0 + 201e-3, abs=1.5e-3)  # the dip, a false canal
    # a band no wider than the drift is the drift's: the canal's drop seen as before
    flat = np.where((t >= 8.0) & (t < 8.4), 0.02, x)
    same = detect_offline(t, flat, DetectorParams(canal_drift=0.1))
    assert same[1]["t"] == pytest.approx(10.0 + 13e-3, abs=1e-9)
