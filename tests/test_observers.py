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
from drillsense.observers.registry import CONTINUOUS
from drillsense.observers.tuning import tune

from .helpers import STEP, nrms

# --- the paper's PID observer ---------------------------------------------------------------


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


def step_oracle(sc, t, t0=0.2, amp=1.5, tf=None):
    """python-control's exact response of the analytic loop T_hat/T_d (the scenario's, or
    ``tf``) to STEP's load step of amp at t0, at the log instants t: the step response itself,
    shifted and scaled (a forced response on the log grid would ramp the step over a log
    interval)."""
    tf = loop_tf(sc) if tf is None else tf
    if tf.dt:  # a discrete loop: at a log instant, the estimate of the last sample before it
        tt = np.arange(0.0, t[-1] + tf.dt / 2, tf.dt)
        y = np.squeeze(control.step_response(tf, tt)[1])
        k = np.floor((t - t0) / tf.dt + 1e-9).astype(int)
        return np.where(k >= 0, amp * y[np.clip(k, 0, len(y) - 1)], 0.0)
    tt = np.linspace(0.0, t[-1], 200001)
    y = np.squeeze(control.step_response(tf, tt)[1])
    return np.where(t >= t0, amp * np.interp(t - t0, tt, y), 0.0)


OTHER = {
    "pid": ["observer.kp=0.03", "observer.ki=0.05", "observer.kd=0.006", "observer.N=60"],
    "dob": ["observer.q_order=3", "observer.cutoff_hz=15"],
    "eso": ["observer.bandwidth_hz=20"],
    "kalman": ["observer.process_noise=1e-3"],
}
# discrete control (the default): T_hat against the continuous loop differs by the 20 kHz
# sampling itself, 2e-4 to 2.4e-3 (the Kalman filter against its own discrete loop: 4-5e-4,
# the plant's torque ripple within a sample); the limits are a few times that
DISCRETE_LIMIT = {"pid": 1e-3, "dob": 8e-3, "eso": 1e-3, "kalman": 1.5e-3}
# continuous control: the observer's sampled continuous system against its analytic loop
# reaches 4e-9 to 5e-8 at the default step (the fastest loop, the PID with N = 200, the worst)
CONTINUOUS_LIMIT = 2e-7


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("setting", ["default", "other"])
def test_linear_loop_matches_analytic(kind, setting):
    sets = STEP + [f"observer.kind={kind}"] + (OTHER[kind] if setting == "other" else [])
    sc = load_scenario("paper-torque", sets)
    res = simulate(sc)
    assert nrms(res["T_hat"], step_oracle(sc, res["t"])) < DISCRETE_LIMIT[kind]


@pytest.mark.parametrize("kind", CONTINUOUS)
@pytest.mark.parametrize("setting", ["default", "other"])
def test_continuous_loop_matches_analytic(kind, setting):
    sets = STEP + [f"observer.kind={kind}", "drive.control=continuous"]
    sc = load_scenario("paper-torque", sets + (OTHER[kind] if setting == "other" else []))
    res = simulate(sc)
    assert nrms(res["T_hat"], step_oracle(sc, res["t"])) < CONTINUOUS_LIMIT


PID_GAINS = [  # (settings, the position error's gain g: P/2 electrical, 1 mechanical)
    (["observer.error_angle=electrical"], 2.0),
    (["observer.error_angle=mechanical"], 1.0),
    (["observer.kp=0.05", "observer.ki=0.02", "observer.kd=0.01", "observer.N=200"], 2.0),
    (["observer.kp=0.02", "observer.ki=0.0", "observer.kd=0.008", "motor.poles=8"], 4.0),
]


def pid_loop(sc, g: float):
    """The PID loop of eq 4-9 with the error's gain g, written out here in python-control (a
    review found it called the package's own ``pid.closed_loop``): the filtered PID on the
    angle error through the nominal plant 1 / (J s^2 + B s), T_hat / T_d = C P / (1 + C P)."""
    o, s = sc.observer, control.tf("s")
    c = g * (o.kp + o.ki / s + o.kd * o.N * s / (s + o.N))
    plant = 1 / (sc.motor.J * s**2 + sc.motor.B * s)
    return control.feedback(c * plant, 1)


@pytest.mark.parametrize("gains,g", PID_GAINS)
@pytest.mark.parametrize("control", ["discrete", "continuous"])
def test_pid_loop_matches_analytic(gains, g, control):
    """The paper's observer for both readings of its position error, other gains, no
    integral action, another pole count (REFERENCE section 3's loop, docs/PHYSICS.md)."""
    sc = load_scenario("paper-torque", STEP + gains + [f"drive.control={control}"])
    res = simulate(sc)
    limit = DISCRETE_LIMIT["pid"] if control == "discrete" else CONTINUOUS_LIMIT
    assert nrms(res["T_hat"], step_oracle(sc, res["t"], tf=pid_loop(sc, g))) < limit


@pytest.mark.parametrize("angle,g", [("electrical", 2.0), ("mechanical", 1.0)])
def test_friction_lag_is_the_linear_loops_on_the_runs_own_disturbance(angle, g):
    """Fig 5's lag (README: 67.8 / 138.5 ms) against the loop of eq 4-9 driven by the run's own
    friction disturbance T_d = (B - B_n) omega through python-control, B_hat = B_n + T_hat /
    omega, read by the same alignment search. Must-differ: the other reading's loop."""
    from drillsense.metrics import LAG_MAX_S, best_lag

    sc = load_scenario("paper-friction", [f"observer.error_angle={angle}"])
    res = simulate(sc)

    def lag_of(loop) -> float:
        grid = np.arange(len(res["t"])) * sc.sim.log_dt
        t_hat = control.forced_response(loop, grid, (res["B"] - sc.motor.B) * res["omega"])
        return 1e3 * best_lag(res["t"], sc.motor.B + t_hat.outputs / res["omega"], res["B"],
                              LAG_MAX_S)  # fmt: skip

    lag = res.metrics["friction_lag_ms"]
    assert lag == pytest.approx(lag_of(pid_loop(sc, g)), rel=0.02)
    assert lag != pytest.approx(lag_of(pid_loop(sc, 3.0 - g)), rel=0.2)


# must-differ: a run with one setting 5 % off no longer fits the loop of the settings asked
FIVE_PERCENT = [("pid", k) for k in ("kp", "ki", "kd", "N", "J_nominal")] + [
    ("dob", "cutoff_hz"),
    ("dob", "J_nominal"),
    ("eso", "bandwidth_hz"),
    ("eso", "J_nominal"),
]


def _five_percent_off(sc, key: str) -> float:
    """The observer setting ``key`` 5 % off (J_nominal: the motor's J, which it defaults to)."""
    return 1.05 * (sc.motor.J if key == "J_nominal" else getattr(sc.observer, key))


@pytest.mark.parametrize("kind,key", FIVE_PERCENT)
def test_continuous_loop_check_catches_five_percent(kind, key):
    sc = load_scenario("paper-torque", STEP + [f"observer.kind={kind}", "drive.control=continuous"])
    off = simulate(sc.replace(**{f"observer__{key}": _five_percent_off(sc, key)}))
    assert nrms(off["T_hat"], step_oracle(sc, off["t"])) > 20 * CONTINUOUS_LIMIT


def _sampled_residual(kind: str, control_hz: float, sets: list[str]) -> float:
    """T_hat of the sampled observer (discrete control at control_hz) against the analytic
    loop of the settings asked (without ``sets``)."""
    base = STEP + [f"observer.kind={kind}"]
    run = base + [f"drive.control_hz={control_hz}", f"sim.dt={1 / control_hz}"] + sets
    res = simulate(load_scenario("paper-torque", run))
    return nrms(res["T_hat"], step_oracle(load_scenario("paper-torque", base), res["t"]))


@pytest.mark.parametrize("kind", CONTINUOUS)
def test_sampled_loop_converges_to_the_analytic_loop(kind):
    """Discrete control (the default): the sampled observer's residual against its analytic
    loop is the sampling's own, first order in the control period (measured: 4.0-4.4 times
    smaller at each 4 times the rate, from 2.7e-4, 2.4e-3 and 1.8e-4 at 20 kHz)."""
    r = [_sampled_residual(kind, hz, []) for hz in (20e3, 80e3, 320e3)]
    assert r[0] / r[1] > 3.5 and r[1] / r[2] > 3.5, r


@pytest.mark.parametrize("kind,key", FIVE_PERCENT)
def test_sampled_loop_check_catches_five_percent(kind, key):
    """Must-differ of the convergence: one setting 5 % off leaves a residual the rate does not
    shrink (measured 0.93-1.54 times from 80 to 320 kHz; the check above asks 3.5), where the
    20 kHz limits alone let a 5 % error of pid ki or N, dob cutoff_hz or J_nominal, eso
    J_nominal through."""
    sc = load_scenario("paper-torque", STEP + [f"observer.kind={kind}"])
    off = [f"observer.{key}={_five_percent_off(sc, key)!r}"]
    r = [_sampled_residual(kind, hz, off) for hz in (80e3, 320e3)]
    assert r[0] / r[1] < 2.0, r


def test_kalman_loop_check_catches_five_percent_of_bandwidth():
    """The Kalman filter runs in discrete time only: its bandwidth grows as the sixth root of
    the process noise, so 1.05^6 of it is 5 % of bandwidth. (A 5 % error of J_nominal moves
    T_hat by 5-9e-4, no more than the sampling residual: this oracle cannot see it.)"""
    sc = load_scenario("paper-torque", STEP + ["observer.kind=kalman"])
    off = simulate(sc.replace(observer__process_noise=1.05**6 * sc.observer.process_noise))
    assert nrms(off["T_hat"], step_oracle(sc, off["t"])) > 2 * DISCRETE_LIMIT["kalman"]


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
        # the loop is 3 dB down at the asked frequency: the discrete loop evaluated on the unit
        # circle here, not with the tuner's own magnitude
        def gain(f_hz: float) -> float:
            return float(abs(tf(np.exp(2j * math.pi * f_hz * tf.dt))))

        assert gain(target) / gain(1e-3) == pytest.approx(10 ** (-3 / 20), rel=0.05)
    else:
        assert control.bandwidth(tf) / (2 * math.pi) == pytest.approx(target, rel=0.05)


def test_tune_rise_time():
    """The tuned observer's own run rises in the time asked (the tuner's figure is its own
    root search's; the run's is read off the simulated estimate)."""
    sc = load_scenario("paper-torque")
    result = tune(sc, "dob", rise_ms=50.0)
    assert result.figures["rise_ms"] == pytest.approx(50.0, rel=0.05)
    run = simulate(result.scenario).metrics["torque_transitions"][0]
    assert run["rise_ms"] == pytest.approx(50.0, rel=0.05)


def riccati_gain(A, C, Q, R, limit=200):
    """The steady predictor gain from the Riccati recursion P <- A P A' + Q -
    A P C' (C P C' + R)^-1 C P A' iterated to convergence, in its doubling form (each pass
    doubles the steps taken: the filter's poles sit near z = 1, where the plain recursion
    would take millions of steps), independently of scipy's solver."""
    n = A.shape[0]
    Ak, Gk, Hk = A.T, C.T @ np.linalg.inv(R) @ C, Q
    for _ in range(limit):
        W = np.linalg.inv(np.eye(n) + Gk @ Hk)
        Ak, Gk, H_next = Ak @ W @ Ak, Gk + Ak @ W @ Gk @ Ak.T, Hk + Ak.T @ Hk @ W @ Ak
        if np.max(np.abs(H_next - Hk)) <= 1e-15 * np.max(np.abs(H_next)):
            P = H_next
            return A @ P @ C.T @ np.linalg.inv(C @ P @ C.T + R)
        Hk = H_next
    raise AssertionError("the Riccati recursion did not converge")


@pytest.mark.parametrize("sets,counts,sigma_i", [
    (["sensors.current_noise_std=0.05", "sensors.encoder_counts=4096"], 4096, 0.05),
    (["observer.process_noise=1e-3", "sensors.position=hall"], 12, 1e-3),  # 6 P/2 sectors
])  # fmt: skip
def test_kalman_gain_equals_the_riccati_recursion(sets, counts, sigma_i):
    """The filter's gain on paper-torque's motor against a model written out here: the angle,
    speed and disturbance of J omega' = T_e - B omega - T_d, sampled with scipy's zero-order
    hold; the angle's variance a uniform quantisation's, (2 pi / counts)^2 / 12; the measured
    torque's error (k_e / 2) sigma_i sqrt(7/3) (eq 14 with the open phase's ramp; 1 mA
    assumed for an ideal current sensor)."""
    from scipy.signal import cont2discrete

    sc = load_scenario("paper-torque", ["observer.kind=kalman"] + sets)
    J, B, k_e, h, q = 0.0008, 1e-4, 0.7, 1 / 20000, sc.observer.process_noise
    Ac = np.array([[0.0, 1.0, 0.0], [0.0, -B / J, -1.0 / J], [0.0, 0.0, 0.0]])
    Bc = np.array([[0.0], [1.0 / J], [0.0]])
    A, Bd, *_ = cont2discrete((Ac, Bc, np.eye(3), np.zeros((3, 1))), h, method="zoh")
    G = np.hstack([Bd, [[0.0], [0.0], [1.0]]])  # T_e's error enters as T_e; T_d walks
    C = np.array([[1.0, 0.0, 0.0]])
    r, tn = (2 * math.pi / counts) ** 2 / 12, 0.5 * k_e * sigma_i * math.sqrt(7 / 3)
    expected = riccati_gain(A, C, G @ np.diag([tn**2, q * h]) @ G.T, np.array([[r]]))
    J_n, B_n = nominal(sc)
    assert (measurement_noise(sc), torque_noise(sc)) == pytest.approx((r, tn), rel=1e-12)
    assert np.allclose(kalman.scenario_gain(sc, sc.control_dt), expected, rtol=1e-7, atol=0)
    # must-differ: 5 % more process noise gives another gain
    assert not np.allclose(kalman.gain(J_n, B_n, h, 1.05 * q, r, tn), expected, rtol=1e-7)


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


def test_noise_reference_keeps_the_kalman_gains():
    """The noise figure's reference (ideal sensors) runs the very filter of the noisy run: a
    Kalman filter retuned for ideal sensors would be another filter."""
    from drillsense.compare import ideal_sensors

    sc = load_scenario("paper-torque", ["observer.kind=kalman", "sensors.current_noise_std=0.05",
                                        "sensors.encoder_counts=4096"])  # fmt: skip
    ref = ideal_sensors(sc)
    assert ref.sensors.current_noise_std == 0.0 and ref.sensors.encoder_counts == 0
    assert np.array_equal(kalman.scenario_gain(ref, sc.control_dt),
                          kalman.scenario_gain(sc, sc.control_dt))  # fmt: skip
    assert not np.array_equal(
        kalman.scenario_gain(sc.replace(sensors__current_noise_std=0.0), sc.control_dt),
        kalman.scenario_gain(sc, sc.control_dt),
    )


def test_kalman_noise_model_counts_the_open_phase():
    """The measured torque's noise: (k_e/2) sigma sqrt(sum of the squared shapes), averaged
    over the sector (the open phase's ramp), against a direct draw of eq 14's noise."""
    from drillsense.motor import emf_shapes

    sc = load_scenario("paper-torque", ["observer.kind=kalman", "sensors.current_noise_std=0.05"])
    rng = np.random.default_rng(0)
    angles = rng.uniform(0, 2 * math.pi, 200_000)
    f = np.array([emf_shapes(a) for a in angles[:2000]])
    noise = 0.5 * sc.motor.k_e * np.sum(f * rng.normal(0, 0.05, size=f.shape), axis=1)
    assert torque_noise(sc) == pytest.approx(np.std(noise), rel=0.04)


def test_hall_position_is_coarser_than_encoder():
    from drillsense.compare import row_of, run_pair

    base = ["sim.t_end=2.5", "observer.kind=eso"]
    enc = row_of(
        "eso", *run_pair(load_scenario("paper-torque", base + ["sensors.encoder_counts=4096"]))
    )
    hall = row_of("eso", *run_pair(load_scenario("paper-torque", base + ["sensors.position=hall"])))
    assert hall["noise_std"] > 5 * enc["noise_std"]


def test_the_sampled_dob_holds_no_bias_at_a_steady_speed():
    """Found by a review: with q_order = 2 the DOB passes -J_n w_c^2 theta_m straight to
    T_hat, while the zero-order hold brings the angle's ramp to its states half a step late;
    at a steady speed with B_n = B (T_d = 0, so T_hat = Q T_d = 0) the discrete DOB read
    -J_n w_c^2 omega h / 2. Oracle: that formula for the plain hold (must-differ), zero for
    the shipped one, in the kernel and in the sampled system's own steady ramp."""
    from drillsense.observers import dob
    from drillsense.observers.kind import angle_feedthrough_delayed, sampled
    from drillsense.observers.statespace import steady_state

    sc = load_scenario("paper-friction", ["observer.kind=dob", "sim.t_end=4"])
    h, J_n, B_n = sc.control_dt, sc.inertia, sc.motor.B
    w_c, omega = 2 * math.pi * sc.observer.cutoff_hz, 1000 * math.pi / 30
    plain = sampled(dob.system(sc), h)
    for (A, B, C, D), expected in ((plain, -J_n * w_c**2 * omega * h / 2),
                                   (angle_feedthrough_delayed(*plain), 0.0)):  # fmt: skip
        k = 1000  # on the steady ramp theta_k = omega h k, T_e = B_n omega
        x = steady_state(A, B, B_n * omega, 0.0, omega, h) + np.linalg.solve(
            np.eye(len(A)) - A, B @ [0.0, omega * h]) * k  # fmt: skip
        t_hat = C[0] @ x + D[0] @ [B_n * omega, omega * h * k]
        assert t_hat == pytest.approx(expected, abs=1e-3 * abs(plain[3][0, 1]) * omega * h)
    res = simulate(sc)
    late = res["t"] > 3.5
    assert abs(np.mean(res["T_hat"][late])) < 1e-2 * J_n * w_c**2 * omega * h / 2
    assert np.mean(res["B_hat"][late]) == pytest.approx(sc.motor.B, rel=1e-3)
