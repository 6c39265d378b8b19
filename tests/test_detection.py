"""Detection: every transition found, no false event, causal."""

import numpy as np
import pytest

from drillsense.detection import DetectorParams, detect_offline


@pytest.mark.parametrize("fixture", ["paper_torque", "paper_friction"])
def test_every_transition_detected_no_false(fixture, request):
    res = request.getfixturevalue(fixture)
    det = res.metrics["detection"]
    assert det["missed"] == 0
    assert det["false_events"] == 0
    assert [r["kind"] for r in det["transitions"]] == res.scenario.tissue.kind
    assert det["max_latency_ms"] < 200.0
    assert det["max_path_mm"] < 0.2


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


def test_detector_kinds_follow_the_cortex_count():
    t = np.arange(0, 5, 1e-3)
    x = np.where((t > 1) & (t < 2) | (t > 3) & (t < 4), 2.0, 0.0)
    kinds = [e["kind"] for e in detect_offline(t, x, DetectorParams())]
    assert kinds == ["enter_cortical", "enter_cancellous", "enter_cortical", "breakthrough"]
