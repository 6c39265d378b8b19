"""The observer's T_hat against python-control's response of its linear loop (REFERENCE.md s3)."""

import control
import numpy as np
import pytest

from drillsense import load_scenario, simulate
from drillsense.observers import linear, pid

STEP = [
    "sim.t_end=2.0",
    "load.t=[0.0, 0.2, 0.2]",
    "load.value=[0.0, 0.0, 1.5]",
    "tissue.t=[]",
    "tissue.kind=[]",
]


def nrms(a, b):
    return np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b**2))


@pytest.mark.parametrize(
    "gains",
    [
        ["observer.error_angle=electrical"],
        ["observer.error_angle=mechanical"],
        ["observer.kp=0.05", "observer.ki=0.02", "observer.kd=0.01", "observer.N=200"],
        ["observer.kp=0.02", "observer.ki=0.0", "observer.kd=0.008", "motor.poles=8"],
    ],
)
def test_t_hat_matches_linear_loop(gains):
    res = simulate(load_scenario("paper-torque", STEP + gains))
    sc = res.scenario
    m, o = sc.motor, sc.observer
    g = m.pole_pairs if o.error_angle == "electrical" else 1.0
    tf = pid.loop_tf(m.J, m.B, o.kp, o.ki, o.kd, o.N, g)
    expected = control.forced_response(tf, res["t"], res["T_L"]).outputs
    assert nrms(res["T_hat"], expected) < 0.02


def test_linear_loop_check_can_fail():
    """Must-differ: the mechanical-radian loop does not fit the electrical-radian run."""
    res = simulate(load_scenario("paper-torque", STEP))
    tf = pid.loop_tf(0.8e-3, 1e-4, 0.0081, 0.0014, 0.0044, 100.0, 1.0)
    expected = control.forced_response(tf, res["t"], res["T_L"]).outputs
    assert nrms(res["T_hat"], expected) > 0.05


def test_steady_state_estimate_equals_load():
    res = simulate(load_scenario("paper-torque", STEP[1:] + ["sim.t_end=6.0"]))
    late = res["t"] > 5.5
    assert res["T_hat"][late].mean() == pytest.approx(1.5, rel=0.01)


def test_friction_estimate_converges_to_friction():
    sets = [
        "sim.t_end=6.0",
        "friction.t=[0.0, 0.2, 0.2]",
        "friction.value=[0.0, 0.0, 0.006]",
        "tissue.t=[]",
        "tissue.kind=[]",
        "load.t=[0.0]",
        "load.value=[0.0]",
        "detector.signal=friction",
        "detector.threshold=0.001",
    ]
    res = simulate(load_scenario("paper-torque", sets))
    late = res["t"] > 5.5
    assert res["B_hat"][late].mean() == pytest.approx(0.006 + 1e-4, rel=0.01)


def test_paper_reading_reproduces_paper_figures(paper_torque):
    """Electrical-radian error, P = 4: within 10 % of the paper's 140 / 65 / 183 ms."""
    first = paper_torque.metrics["torque_transitions"][0]
    assert first["rise_ms"] == pytest.approx(140, rel=0.10)
    assert first["delay_ms"] == pytest.approx(65, rel=0.10)
    assert first["first_98_ms"] == pytest.approx(183, rel=0.10)
    lin = linear.step_figures(pid.loop_tf(0.8e-3, 1e-4, 0.0081, 0.0014, 0.0044, 100.0, 2.0))
    for key in ("rise_ms", "delay_ms", "first_98_ms"):
        assert first[key] == pytest.approx(lin[key], rel=0.02)
