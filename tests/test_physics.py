"""The drill against independent oracles: energy balance, floating phase, analytic steady states."""

import math

import numpy as np
import pytest

from drillsense import load_scenario, simulate
from drillsense.drive import COMMUTATION

from .helpers import nrms


# the balance closes to 5e-5 at the default 50 us step (the energy terms are second order, like
# the step) and to 1e-6 at 1 us; the limits are a few times that
@pytest.mark.parametrize(
    "name,sets,limit",
    [
        ("paper-torque", [], 2e-4),
        ("paper-friction", [], 2e-4),
        ("paper-torque", ["drive.mode=voltage", "sim.start=rest", "sim.t_end=1.5"], 2e-4),
        ("paper-torque", ["drive.control=continuous"], 2e-4),
        ("paper-torque", ['drive.pwm="switching"', "sim.dt=1e-6", "sim.t_end=1.2"], 5e-6),
    ],
)
def test_energy_balance_closes(name, sets, limit):
    """Electrical energy in = copper + friction + load work + change of magnetic and kinetic."""
    res = simulate(load_scenario(name, sets))
    assert res.energy["electrical_in_J"] > 1.0
    assert abs(res.energy_residual()) < limit


def test_energy_balance_can_fail():
    """The balance is a real check: leaving out the load work breaks it by far more than 1 %."""
    res = simulate(load_scenario("paper-torque", ["sim.t_end=1.5"]))
    e = res.energy
    partial = (
        e["copper_loss_J"] + e["friction_loss_J"] + e["magnetic_change_J"] + e["kinetic_change_J"]
    )
    assert abs(e["electrical_in_J"] - partial) / e["electrical_in_J"] > 0.1
    # and a copper loss counted with R 1 % off leaves more than the test's limit
    off = e["electrical_in_J"] - (partial + e["load_work_J"] + 0.01 * e["copper_loss_J"])
    assert abs(off) / e["electrical_in_J"] > 2e-4


def test_open_phase_carries_no_current_after_its_diode_stops():
    res = simulate(
        load_scenario("paper-torque", ["sim.t_end=1.3", "sim.dt=1e-5", "sim.log_dt=1e-5"]),
        metrics=False,
    )
    sector = res["sector"].astype(int)
    currents = np.column_stack([res["i_a"], res["i_b"], res["i_c"]])
    start = 0
    checked = 0
    for k in range(1, len(sector) + 1):
        if k == len(sector) or sector[k] != sector[start]:
            fl = COMMUTATION[sector[start], 2]
            i_f = currents[start:k, fl]
            zero = np.nonzero(i_f == 0.0)[0]
            if len(zero):
                assert np.all(i_f[zero[0] :] == 0.0), "current returned to an open phase"
                before = i_f[: zero[0]]
                # while the diode conducts, the current decays without changing sign
                assert np.all(before >= 0) or np.all(before <= 0)
                checked += 1
            start = k
    assert checked > 20
    # Kirchhoff: the star point takes no current
    assert np.max(np.abs(currents.sum(axis=1))) < 1e-9


def test_no_load_speed_in_voltage_mode_matches_analytic():
    """u = k_e*omega + 2*R*i and k_e*i = B*omega give omega = u / (k_e + 2*R*B/k_e)."""
    res = simulate(
        load_scenario(
            "paper-torque",
            [
                "drive.mode=voltage",
                "sim.start=rest",
                "sim.t_end=1.0",
                "load.t=[0.0]",
                "load.value=[0.0]",
            ],
        )
    )
    w = res["omega"][res["t"] > 0.8].mean()
    k_e, R, B, u = 0.7, 2.875, 1e-4, 90.0
    assert w == pytest.approx(u / (k_e + 2 * R * B / k_e), rel=2e-3)


def test_no_load_torque_is_the_motors_friction():
    """At a steady no-load speed the mean electrical torque is all friction, B*omega. With
    B = 0.01 it is 1.1 N*m (measured within 1.3e-4). The speed formula above cannot carry this
    check: at 1.6 A the speed sits 3.7 % below u / (k_e + 2 R B / k_e), which assumes two
    phases in steady conduction (our reading: with L/R = 3 ms against a 4.8 ms sector, the
    commutations take their share), and at B = 1e-4 the friction term is within its
    tolerance."""
    res = simulate(load_scenario("paper-torque", ["drive.mode=voltage", "sim.start=rest",
                                                  "sim.t_end=1.0", "load.t=[0.0]",
                                                  "load.value=[0.0]", "motor.B=0.01"]))  # fmt: skip
    late = res["t"] > 0.8
    assert res["T_e"][late].mean() == pytest.approx(0.01 * res["omega"][late].mean(), rel=1e-3)


def test_speed_loop_holds_reference_and_current_matches_torque_constant(paper_torque):
    """Under 2 N*m the mean speed is the reference and the mean torque T_L + B*omega."""
    res = paper_torque
    sel = (res["t"] > 1.5) & (res["t"] < 2.0)
    w_ref = 1000 * math.pi / 30
    assert res["omega"][sel].mean() == pytest.approx(w_ref, rel=3e-3)
    assert res["T_e"][sel].mean() == pytest.approx(2.0 + 1e-4 * w_ref, rel=0.03)


def test_chunking_does_not_change_the_result(monkeypatch):
    import drillsense.simulation as sim_mod

    sc = load_scenario("paper-torque", ["sim.t_end=1.2"])
    whole = simulate(sc, metrics=False)
    monkeypatch.setattr(sim_mod, "CHUNK_STEPS", 700)
    chunked = simulate(sc, metrics=False)
    for name in whole.columns:
        assert np.array_equal(whole[name], chunked[name], equal_nan=True), name
    assert whole.events == chunked.events


def test_simulate_many_equals_one_by_one():
    from drillsense import simulate_many

    base = load_scenario("paper-torque", ["sim.t_end=1.5"])
    scenarios = [
        base.replace(observer__kp=kp, motor__J=J) for kp in (0.006, 0.0081) for J in (7e-4, 9e-4)
    ]
    together = simulate_many(scenarios, workers=2)
    for sc, res in zip(scenarios, together, strict=True):
        alone = simulate(sc)
        for name in alone.columns:
            assert np.array_equal(alone[name], res[name], equal_nan=True), name
        assert alone.events == res.events and alone.energy == res.energy
    # the batch really holds different runs
    assert not np.array_equal(together[0]["T_hat"], together[3]["T_hat"])


STEP_0_3 = ["sim.t_end=0.3", "load.t=[0.0, 0.1, 0.1]", "load.value=[0.0, 0.0, 2.0]", "tissue.t=[]",
            "tissue.kind=[]"]  # fmt: skip


# tolerances a few times what the kernel reaches at its default 50 us step against solve_ivp at
# rtol 1e-8 (omega 4e-7, currents 2e-5; T_hat 8e-6 discrete, 3e-8 continuous)
@pytest.mark.parametrize(
    "variant,sets,tol",
    [
        ("discrete", [], {"omega": 2e-6, "currents": 1e-4, "T_hat": 4e-5}),
        ("continuous", ["drive.control=continuous"], {"omega": 2e-6, "currents": 1e-4,
                                                      "T_hat": 2e-7}),
    ],
)  # fmt: skip
def test_kernel_matches_scipy_reference(variant, sets, tol):
    """The kernel against solve_ivp (restarted at every event) at a tight tolerance: the same
    model, in discrete 20 kHz control and in continuous control."""
    from drillsense.bench import scipy_reference

    fn = {"discrete": scipy_reference.simulate_scipy,
          "continuous": scipy_reference.simulate_scipy_continuous}[variant]  # fmt: skip
    sc = load_scenario("paper-torque", STEP_0_3 + sets)
    ker = simulate(sc, metrics=False)
    ref = fn(sc, rtol=1e-8)
    assert nrms(ker["omega"], ref["omega"]) < tol["omega"]
    for name in ("i_a", "i_b", "i_c"):
        assert nrms(ker[name], ref[name]) < tol["currents"], name
    assert nrms(ker["T_hat"], ref["T_hat"]) < tol["T_hat"]


def self_convergence_order(sets: list[str], hs: tuple[float, ...]) -> dict[str, float]:
    """log2 of |y_h - y_h/2| / |y_h/2 - y_h/4| (Richardson): 2 for a second-order step."""
    runs = [simulate(load_scenario("paper-torque", ["sim.t_end=1.5", f"sim.dt={h}"] + sets),
                     metrics=False) for h in hs]  # fmt: skip
    out = {}
    for name in ("omega", "i_a", "i_b", "i_c", "T_hat"):
        d1 = nrms(runs[0][name], runs[1][name])
        d2 = nrms(runs[1][name], runs[2][name])
        out[name] = float(np.log2(d1 / d2))
    return out


@pytest.mark.parametrize(
    "sets,hs",
    [([], (5e-5, 2.5e-5, 1.25e-5)), (["drive.control=continuous"], (4e-5, 2e-5, 1e-5))],
)
def test_the_step_is_second_order(sets, hs):
    """Halving the step divides the error by about 4 on omega, the phase currents and T_hat
    (through the load step at 1 s, commutations and diode turn-offs included)."""
    order = self_convergence_order(sets, hs)
    assert min(order.values()) >= 1.8, order


def test_the_order_check_can_fail():
    """Must-differ: the sampled PI and observer run at every step converge to continuous
    control at first order only, and the check sees it."""
    hs = (4e-5, 2e-5, 1e-5)
    sets = [[f"drive.control_hz={1 / h:.10g}"] for h in hs]
    runs = [simulate(load_scenario("paper-torque", ["sim.t_end=1.5", f"sim.dt={h}"] + s),
                     metrics=False) for h, s in zip(hs, sets, strict=True)]  # fmt: skip
    d1 = nrms(runs[0]["omega"], runs[1]["omega"])
    d2 = nrms(runs[1]["omega"], runs[2]["omega"])
    assert np.log2(d1 / d2) < 1.3


def paper_figures(name: str, sets: list[str]) -> dict[str, float]:
    """The simulation's column of the reproduce table for one case."""
    m = simulate(load_scenario(name, sets)).metrics
    det = m["detection"]
    out = {"latency_ms": det["max_latency_ms"], "path_mm": det["max_path_mm"]}
    if name == "paper-torque":
        first = m["torque_transitions"][0]
        out.update({q: first[q] for q in ("rise_ms", "delay_ms", "first_98_ms", "overshoot_pct")})
    else:
        out["friction_lag_ms"] = m["friction_lag_ms"]
    return out


@pytest.mark.parametrize("name", ["paper-torque", "paper-friction"])
@pytest.mark.parametrize("angle", ["electrical", "mechanical"])
def test_paper_figures_at_the_default_step_match_a_1_us_step(name, angle):
    """Every figure of the reproduce table at the default 50 us step is within 0.02 % of the
    same run at 1 us (measured: 0.008 % at most, the overshoot), as the README says (the
    detection's latency and path error are read on the 1 ms log grid: equal here)."""
    sets = [f"observer.error_angle={angle}"]
    coarse = paper_figures(name, sets)
    fine = paper_figures(name, sets + ["sim.dt=1e-6"])
    for q, ref in fine.items():
        assert coarse[q] == pytest.approx(ref, rel=2e-4), q


def test_the_step_comparison_can_fail():
    """Must-differ: the same comparison sees a step of 125 us (L/R/24 for this motor), both
    runs with the control sampled at 8 kHz (so only the step differs: the overshoot moves by
    0.05 %)."""
    sets = ["drive.control_hz=8000"]
    coarse = paper_figures("paper-torque", sets + ["sim.dt=1.25e-4"])
    fine = paper_figures("paper-torque", sets + ["sim.dt=1e-6"])
    assert any(coarse[q] != pytest.approx(ref, rel=2e-4) for q, ref in fine.items())


# open loop at 90 V under a 1 N*m load, no tissue: the PWM tests' drive
PWM_LOADED = ["drive.mode=voltage", "load.t=[0.0]", "load.value=[1.0]", "tissue.t=[]",
              "tissue.kind=[]"]  # fmt: skip


@pytest.mark.parametrize("dt", [2.5e-6, 1e-6])
def test_switching_pwm_applies_the_asked_mean(dt):
    """Bipolar PWM: the mean applied line voltage is the command, and the loaded steady speed
    is that of averaged PWM (before its edges were resolved, 90 V at 2.5 us applied 96 V)."""
    sets = PWM_LOADED + ["sim.t_end=0.6", f"sim.dt={dt}"]
    sw = simulate(load_scenario("paper-torque", sets + ['drive.pwm="switching"']))
    av = simulate(load_scenario("paper-torque", sets))
    late = sw["t"] > 0.5
    assert sw["u_applied"][late].mean() == pytest.approx(90.0, rel=2e-3)
    assert sw["omega"][late].mean() == pytest.approx(av["omega"][late].mean(), rel=5e-3)
    assert abs(sw.energy_residual()) < 0.01


@pytest.mark.parametrize("dt", [2.5e-6, 1e-6])
def test_switching_pwm_ripples_the_current_as_two_phases_in_series(dt):
    """Bipolar PWM at the duty D of the mean line voltage u: the two conducting phases (2 L in
    series) see v_dc - u for D T, so the current's peak-to-peak ripple is
    v_dc D (1 - D) T / L (measured 0.0792 A against 0.0772 at 1 us). Must-differ: averaged PWM
    leaves only the back-EMF's slow change (0.006 A), far below it."""
    v_dc, u, L, T = 120.0, 90.0, 8.5e-3, 1 / 20000.0
    D = (1 + u / v_dc) / 2
    analytic = v_dc * D * (1 - D) * T / L
    sets = PWM_LOADED + ["sim.t_end=0.12", f"sim.dt={dt}", f"sim.log_dt={dt}"]

    def ripple(pwm: str) -> float:
        res = simulate(load_scenario("paper-torque", sets + [f'drive.pwm="{pwm}"']))
        i_a = res["i_a"][res["t"] > 0.1]
        per = round(T / dt)
        windows = i_a[: len(i_a) // per * per].reshape(-1, per)  # one PWM period each
        flat = np.abs(windows).min(axis=1) > 0.8 * np.abs(i_a).max()  # phase a conducting
        return float(np.median(np.ptp(windows[flat], axis=1)))

    assert ripple("switching") == pytest.approx(analytic, rel=0.05)
    assert ripple("averaged") < analytic / 5


def test_averaged_pwm_applies_the_command():
    res = simulate(load_scenario("paper-torque", ["drive.mode=voltage", "sim.t_end=0.2"]))
    assert np.allclose(res["u_applied"][1:], 90.0, rtol=1e-12)  # row 0: before the first sample


def test_switching_pwm_is_sampled_where_the_ripple_crosses_its_mean():
    """Found by a review: bipolar PWM high for the first part of each carrier period put the
    drive's sample, at the period's start, on the ripple's bottom (paper-torque's T_hat 13 %
    low, femur-human-robot's -21 mN*m in soft tissue); centre-aligned, the sample is in the
    middle of the low part. Oracle: averaged PWM's estimate on the same run, within 0.2 %."""
    est = {}
    for pwm in ("averaged", "switching"):
        res = simulate(load_scenario("paper-torque", [f'drive.pwm="{pwm}"', "sim.dt=1e-6"]))
        loaded = (res["t"] > 1.5) & (res["t"] < 1.9)  # the paper's 2 N*m step
        est[pwm] = res["T_hat"][loaded].mean()
    assert est["switching"] == pytest.approx(est["averaged"], rel=2e-4)  # measured 5e-5


def test_a_hall_edge_at_a_steps_very_start_splits_off_a_piece_of_no_length():
    """Found by a review: switching PWM on femur-human-robot at 2.5 us stopped with a
    ZeroDivisionError at 6-8 s, where the clamped angle sat on its sector's edge and the
    split's first piece had no length."""
    from drillsense.inverter import bipolar_mean

    assert bipolar_mean(36.0, 20000.0, 12.0, 1e-3, 0.0) == 12.0
    # centre-aligned: the first half period holds half the on-time (edge-aligned: all of it,
    # the mean then 36 V)
    assert bipolar_mean(36.0, 20000.0, 12.0, 0.0, 2.5e-5) == pytest.approx(12.0, rel=1e-12)
