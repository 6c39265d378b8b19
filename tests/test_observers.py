"""The observers against python-control's response of their linear loops (docs/PHYSICS.md);
convergence, tuning, the Kalman gain, stability, seeded sensors."""

import math

import control
import numpy as np
import pytest

from drillsense import load_scenario, simulate
from drillsense.errors import ScenarioError
from drillsense.observers import (
    KINDS,
    kalman,
    loop_tf,
    measurement_noise,
    nominal,
    pid,
    torque_noise,
)
from drillsense.observers.loop_figures import step_figures
from drillsense.observers.tuning import magnitude, tune

from .helpers import STEP, nrms

# --- the paper's PID observer ---------------------------------------------------------------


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
    tf = pid.closed_loop(m.J, m.B, o.kp, o.ki, o.kd, o.N, g)
    expected = control.forced_response(tf, res["t"], res["T_L"]).outputs
    assert nrms(res["T_hat"], expected) < 0.02


def test_pid_loop_check_can_fail():
    """Must-differ: the mechanical-radian loop does not fit the electrical-radian run."""
    res = simulate(load_scenario("paper-torque", STEP))
    tf = pid.closed_loop(0.8e-3, 1e-4, 0.0081, 0.0014, 0.0044, 100.0, 1.0)
    expected = control.forced_response(tf, res["t"], res["T_L"]).outputs
    assert nrms(res["T_hat"], expected) > 0.05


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
    lin = step_figures(pid.closed_loop(0.8e-3, 1e-4, 0.0081, 0.0014, 0.0044, 100.0, 2.0))
    for key in ("rise_ms", "delay_ms", "first_98_ms"):
        assert first[key] == pytest.approx(lin[key], rel=0.02)


# --- every kind ------------------------------------------------------------------------------


def linear_response(sc, res):
    """python-control's response of the analytic loop T_hat/T_d to the run's true load."""
    tf = loop_tf(sc)
    if not tf.dt:
        return control.forced_response(
            tf, np.arange(len(res["t"])) * sc.sim.log_dt, res["T_L"]
        ).outputs
    # discrete loop: drive it on its own sample grid, then read it at the log instants
    h = tf.dt
    t = np.arange(0.0, sc.sim.t_end + h / 2, h)
    y = np.squeeze(control.forced_response(tf, t, sc.load(t)).outputs)
    return np.interp(res["t"], t, y)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("setting", ["default", "other"])
def test_linear_loop_matches_analytic(kind, setting):
    other = {
        "pid": ["observer.kp=0.03", "observer.ki=0.05", "observer.kd=0.006", "observer.N=60"],
        "dob": ["observer.q_order=3", "observer.cutoff_hz=15"],
        "eso": ["observer.bandwidth_hz=20"],
        "kalman": ["observer.process_noise=1e-3"],
    }[kind]
    sets = STEP + [f"observer.kind={kind}"] + (other if setting == "other" else [])
    sc = load_scenario("paper-torque", sets)
    res = simulate(sc)
    assert nrms(res["T_hat"], linear_response(sc, res)) < 0.02


def test_linear_loop_check_can_fail():
    """Must-differ: the ESO's run does not fit the DOB's loop."""
    sc = load_scenario("paper-torque", STEP + ["observer.kind=eso"])
    res = simulate(sc)
    wrong = sc.replace(observer__bandwidth_hz=2 * sc.observer.bandwidth_hz)
    assert nrms(res["T_hat"], linear_response(wrong, res)) > 0.05


@pytest.mark.parametrize("kind", KINDS)
def test_converges_to_constant_disturbance(kind):
    sc = load_scenario("paper-torque", STEP[1:] + ["sim.t_end=6.0", f"observer.kind={kind}"])
    res = simulate(sc)
    late = res["t"] > 5.5
    assert res["T_hat"][late].mean() == pytest.approx(1.5, rel=0.01)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("target", [3.0, 12.0])
def test_tune_meets_bandwidth(kind, target):
    sc = load_scenario(
        "paper-torque", ["sensors.current_noise_std=0.05", "sensors.encoder_counts=4096"]
    )
    tuned = tune(sc, kind, bandwidth=target).scenario
    tf = loop_tf(tuned)
    if tf.dt:
        # independent check: the loop is 3 dB down at the asked frequency
        low = float(magnitude(tf, 1e-3))
        assert float(magnitude(tf, target)) / low == pytest.approx(10 ** (-3 / 20), rel=0.05)
    else:
        assert control.bandwidth(tf) / (2 * math.pi) == pytest.approx(target, rel=0.05)


def test_tune_rise_time():
    sc = load_scenario("paper-torque")
    result = tune(sc, "dob", rise_ms=50.0)
    assert result.figures["rise_ms"] == pytest.approx(50.0, rel=0.05)


def test_kalman_gain_equals_dlqe():
    sc = load_scenario("paper-torque", ["observer.kind=kalman", "sensors.current_noise_std=0.05",
                                        "sensors.encoder_counts=4096"])  # fmt: skip
    h = 1.0 / sc.drive.control_hz
    J_n, B_n = nominal(sc)
    q, r, tn = sc.observer.process_noise, measurement_noise(sc), torque_noise(sc)
    L = kalman.gain(J_n, B_n, h, q, r, tn)
    A, _, G, C = kalman.model(J_n, B_n, h)
    L_ref, _, _ = control.dlqe(A, G, C, np.diag([tn**2, q * h]), np.array([[r]]))
    assert np.allclose(L, np.asarray(L_ref).reshape(3, 1), rtol=1e-6, atol=0)


def test_unstable_observer_is_refused():
    # Routh: (B + g K_d) g K_p < J g K_i makes the PID loop unstable
    with pytest.raises(ScenarioError, match="unstable"):
        load_scenario(
            "paper-torque", ["observer.kp=0.0001", "observer.ki=1.0", "observer.kd=0.0001"]
        )


def test_sensor_noise_is_seeded():
    base = ["sim.t_end=1.5", "sensors.current_noise_std=0.05", "sensors.encoder_counts=4096"]
    a = simulate(load_scenario("paper-torque", base + ["sim.seed=7"]), metrics=False)
    b = simulate(load_scenario("paper-torque", base + ["sim.seed=7"]), metrics=False)
    c = simulate(load_scenario("paper-torque", base + ["sim.seed=8"]), metrics=False)
    ideal = simulate(load_scenario("paper-torque", ["sim.t_end=1.5"]), metrics=False)
    assert np.array_equal(a["T_hat"], b["T_hat"])
    assert not np.array_equal(a["T_hat"], c["T_hat"])
    assert not np.array_equal(a["T_hat"], ideal["T_hat"])
    # the plant is the same whatever the sensors: only what the observer sees changes
    assert np.array_equal(a["omega"], ideal["omega"])


def test_hall_position_is_coarser_than_encoder():
    from drillsense.compare import row_of, run_pair

    base = ["sim.t_end=2.5", "observer.kind=eso"]
    enc = row_of(
        "eso", *run_pair(load_scenario("paper-torque", base + ["sensors.encoder_counts=4096"]))
    )
    hall = row_of("eso", *run_pair(load_scenario("paper-torque", base + ["sensors.position=hall"])))
    assert hall["noise_std"] > 5 * enc["noise_std"]
