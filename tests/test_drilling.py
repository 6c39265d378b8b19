"""Real drilling: the bit's engagement, the cutting law against the cited forces, the feed and
the stop against analytic plunges, the hand's manual plunge, the detector on the built-ins.

The oracles are independent of the kernel: the bit's geometry in closed form, the published
forces (REFERENCE.md section 5, as each preset cites them), the kinematics of a robot that
stops at a known depth, the manual plunge figures (REFERENCE.md section 4), and the theory of
the Ornstein-Uhlenbeck field.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from drillsense.detection import DetectorParams, detect_offline
from drillsense.drilling.bit import BitParams, engagement
from drillsense.drilling.field import BoneParams, strength_field
from drillsense.drilling.materials import MATERIALS
from drillsense.io.toml_text import load_scenario
from drillsense.simulation import simulate

from .conftest import assert_run_refused
from .helpers import nrms

BIT = BitParams()
R, TIP = BIT.radius, BIT.tip_length
TAN = R / TIP


def _shares(z: np.ndarray, top: float, bottom: float) -> np.ndarray:
    return np.array([engagement(float(x), top, bottom, R, TAN) for x in z])


def test_tip_length_of_a_118_degree_point():
    # R / tan(59 deg) for a 3.2 mm bit: the "about 1 mm" of the issue
    assert TIP == pytest.approx(1.6e-3 / math.tan(math.radians(59.0)), rel=1e-12)
    assert 0.9e-3 < TIP < 1.0e-3


def test_engagement_is_continuous_in_depth():
    top, bottom = 2e-3, 9e-3
    z = np.arange(0.0, 11e-3, 1e-7)  # 0.1 um steps across both boundaries
    s = _shares(z, top, bottom)
    # continuous: no jump larger than the slope times the step (slopes <= 2 / tip length)
    assert np.max(np.abs(np.diff(s, axis=0))) <= 2.0 * 1e-7 / TIP * 1.0001
    assert s[0].tolist() == [0.0, 0.0] and s[-1].tolist() == [0.0, 0.0]
    inside = (z > top + TIP) & (z < bottom)
    assert np.allclose(s[inside], 1.0)


def test_exit_loses_thrust_as_the_emerged_fraction_and_torque_as_its_square():
    bottom = 9e-3
    for e in (0.1, 0.35, 0.5, 0.8):
        share_f, share_t = engagement(bottom + e * TIP, 0.0, bottom, R, TAN)
        assert share_f == pytest.approx(1.0 - e, abs=1e-12)
        assert share_t == pytest.approx(1.0 - e * e, abs=1e-12)
    # two adjacent layers share the whole lip between them at every depth
    z = np.linspace(bottom - 0.5e-3, bottom + 1.5e-3, 401)
    both = _shares(z, 0.0, bottom) + _shares(z, bottom, 20e-3)
    assert np.allclose(both, 1.0)


@pytest.mark.parametrize(
    "name, diameter, rpm, torque_nmm, thrust_n",
    [
        # MacAvelia et al. 2012 (human femoral cortex and Sawbones, 3.2 mm, 2 mm/s)
        ("human-cortical", 3.2, 1000, (186, 186), (198, 198)),
        ("human-cortical", 3.2, 1250, (140, 186), (176, 198)),
        ("human-cortical", 3.2, 1500, (140, 140), (176, 176)),
        ("sawbones-cortical", 3.2, 1250, (53, 67), (76, 87)),
        # Orelaja et al. 2020 (2.5 mm bit, 1000 -> 1500 rpm)
        ("bovine-cortical", 2.5, 1000, (41.2, 41.2), (20.1, 20.1)),
        ("bovine-cortical", 2.5, 1500, (24.2, 24.2), (12.3, 12.3)),
        ("porcine-cortical", 2.5, 1250, (22, 37), (8.1, 11.3)),
    ],
)
def test_cutting_law_within_the_cited_forces(name, diameter, rpm, torque_nmm, thrust_n):
    """At the speeds each law was fitted to (1000 and 1500 rpm), this checks the figures'
    transcription and the law's evaluation, not a prediction; between them, only that the law
    stays within the two (a review's reading, kept). The one prediction is the next test's."""
    torque, thrust = MATERIALS[name].at(diameter, rpm, 2.0)
    assert torque_nmm[0] * 0.999 <= 1e3 * torque <= torque_nmm[1] * 1.001
    assert thrust_n[0] * 0.999 <= thrust <= thrust_n[1] * 1.001


def test_human_cortex_at_1250_rpm_is_near_the_measured_middle_point():
    # the two-point power law predicts MacAvelia's middle speed (158 N*mm, 181 N)
    torque, thrust = MATERIALS["human-cortical"].at(3.2, 1250, 2.0)
    assert 1e3 * torque == pytest.approx(158, rel=0.05)
    assert thrust == pytest.approx(181, rel=0.05)


def test_cancellous_is_a_small_fraction_of_cortex():
    for cortex, inner in (("human-cortical", "human-cancellous"),
                          ("sawbones-cortical", "sawbones-foam")):  # fmt: skip
        t0, f0 = MATERIALS[cortex].at(3.2, 1200, 1.0)
        t1, f1 = MATERIALS[inner].at(3.2, 1200, 1.0)
        assert 0.01 < t1 / t0 < 0.11 and 0.01 < f1 / f0 < 0.11


def test_every_preset_states_its_source_or_its_assumption():
    for name, m in MATERIALS.items():
        assert m.source or m.assumed, name


def _robot_cortex(sets: list[str]):
    base = ["feed.rate_mm_s=2", "drive.speed_ref_rpm=10000", "bone.strength_std=0",
            "bit.ripple=0", "stop.action=none", "sim.t_end=6", "detector.kind=level",
            "detector.threshold=100"]  # fmt: skip
    return simulate(load_scenario("femur-human-robot", base + sets))


def test_kernel_cuts_the_human_cortex_with_the_cited_forces():
    # 2 mm/s, 1250 rpm at the bit (10000 rpm / 8), a 3.2 mm bit well inside the 7 mm cortex:
    # MacAvelia measured 158 N*mm and 181 N
    res = _robot_cortex([])
    inside = (res["depth"] > 2e-3 + TIP + 0.2e-3) & (res["depth"] < 8.8e-3)
    bit_rpm = np.mean(res["omega"][inside]) * 30 / math.pi / 8
    assert bit_rpm == pytest.approx(1250, rel=0.01)
    assert 140e-3 < np.mean(res["T_bit"][inside]) < 186e-3
    assert 176 < np.mean(res["thrust"][inside]) < 198
    # the motor carries it through the gearbox: T_bit / (ratio * efficiency)
    assert np.mean(res["T_L"][inside]) == pytest.approx(
        np.mean(res["T_bit"][inside]) / (8 * 0.9), rel=1e-6
    )


def test_strength_field_is_seeded_and_has_the_stated_statistics():
    bone = BoneParams()
    a = strength_field(bone, 0.0, 2.0, seed=11)  # 2 m of field: 4000 correlation lengths
    assert np.array_equal(a, strength_field(bone, 0.0, 2.0, seed=11))
    assert not np.array_equal(a, strength_field(bone, 0.0, 2.0, seed=12))
    g = (a - 1.0) / bone.strength_std
    assert np.std(g[0]) == pytest.approx(1.0, abs=0.05)
    lag = int(round(0.5e-3 / 2e-5))  # one correlation length: exp(-1)
    rho = np.corrcoef(g[0, :-lag], g[0, lag:])[0, 1]
    assert rho == pytest.approx(math.exp(-1.0), abs=0.05)
    assert np.corrcoef(g[0], g[1])[0, 1] == pytest.approx(0.5, abs=0.05)
    flat = strength_field(BoneParams(strength_std=0.0), 0.0, 0.01, seed=1)
    assert np.all(flat == 1.0)


def test_the_bone_varies_the_torque_and_the_ripple_is_at_twice_the_bit_speed():
    smooth = _robot_cortex(["sim.log_dt=0.0001"])
    rough = _robot_cortex(["bone.strength_std=0.1", "sim.log_dt=0.0001"])
    rippled = _robot_cortex(["bit.ripple=0.15", "sim.log_dt=0.0001"])
    inside = (smooth["depth"] > 3.5e-3) & (smooth["depth"] < 8.5e-3)
    cv = lambda r: np.std(r["T_bit"][inside]) / np.mean(r["T_bit"][inside])  # noqa: E731
    assert cv(smooth) < 1e-3 and cv(rough) > 0.03  # must differ: the field is on
    x = rippled["T_bit"][inside] - np.mean(rippled["T_bit"][inside])
    f = np.fft.rfftfreq(len(x), 1e-4)[np.argmax(np.abs(np.fft.rfft(x)))]
    assert f == pytest.approx(2 * 1250 / 60, rel=0.02)  # two flutes


def test_robot_stopped_at_a_known_depth_plunges_as_the_kinematics_say():
    # a depth gauge at 27.3 mm, 1 mm/s, a 1 ms delay: the robot holds 0.3 mm + 1 um past the
    # exit at 27 mm; braking stops the bit, the robot does not move on
    res = simulate(load_scenario("femur-human-robot", ["stop.at_depth_mm=27.3",
                                                       "detector.kind=level",
                                                       "detector.threshold=100"]))  # fmt: skip
    d = res.metrics["drilling"]
    assert d["plunge_mm"] == pytest.approx(0.3 + 1.0 * 1e-3, abs=1e-4)
    assert d["breakthrough_complete"] is False
    assert res.final["stop_t"] == pytest.approx(27.3 + 1e-3, abs=1e-4)
    # braked: the bit stops within a few of the J 2R / k_e^2 time constants (about 2 ms)
    after = res["t"] > res.final["stop_t"] + 0.02
    assert np.max(np.abs(res["omega"][after])) < 2.0


def test_braking_follows_the_shorted_windings_time_constant():
    # u = 0: two phases short the EMF through 2R, T_e = -(k_e^2 / 2R) omega, so the speed
    # decays with tau = J 2R / k_e^2 (the bone's drag at the stop only shortens it)
    res = simulate(load_scenario("femur-human-robot", ["stop.at_depth_mm=5",
                                                       "detector.kind=level",
                                                       "detector.threshold=100",
                                                       "sim.log_dt=1e-5"]))  # fmt: skip
    sc, t, w = res.scenario, res["t"], res["omega"]
    tau = sc.inertia * 2.0 * sc.motor.R / sc.motor.k_e**2
    k0 = np.searchsorted(t, res.final["stop_t"])
    t10 = t[k0 + np.argmax(w[k0:] < 0.1 * w[k0 - 1])] - t[k0 - 1]
    assert tau * math.log(10) * 0.85 < t10 < tau * math.log(10) * 1.05


def test_hand_braked_while_the_tip_emerges_plunges_no_more_than_the_tip_out():
    res = simulate(load_scenario("femur-human-hand", ["stop.at_depth_mm=27.4",
                                                      "detector.kind=level",
                                                      "detector.threshold=100"]))  # fmt: skip
    d = res.metrics["drilling"]
    assert d["breakthrough_complete"] is False
    # the bit turns down within milliseconds, the bone left ahead then carries the push
    assert 0.4 <= d["plunge_mm"] < 0.4 + 0.2


def test_hand_without_a_stop_plunges_like_manual_drilling():
    # manual plunges: 5-17 mm on average (REFERENCE.md section 4)
    res = simulate(load_scenario("femur-human-hand", ["stop.action=none"]))
    d = res.metrics["drilling"]
    assert d["breakthrough_complete"] is True
    assert 4.0 <= d["plunge_mm"] <= 15.0


@pytest.mark.parametrize(
    "name, limit",
    [("femur-human-robot", 0.7), ("femur-sheep-robot", 0.7), ("femur-human-hand", 1.5),
     ("femur-human-force", 0.4), ("sawbones-robot", 0.8)],
)  # fmt: skip
def test_builtin_stops_before_the_full_diameter_is_through(name, limit):
    res = simulate(load_scenario(name))
    d = res.metrics["drilling"]
    assert d["detected"] == d["reached"] == 4
    assert d["false_events"] == 0
    assert d["breakthrough_complete"] is False
    assert 0.0 < d["plunge_mm"] <= limit
    assert abs(res.energy_residual()) < 1e-4


def _at_step(name: str, dt: float):
    """A built-in at integration step dt; the scenario's own check is passed by, so that the
    must-differ below can take a step it refuses."""
    sc = load_scenario(name)
    return simulate(dataclasses.replace(sc, sim=dataclasses.replace(sc.sim, dt=dt)))


def _event_difference(a, b) -> float:
    """The largest difference (mm) between two runs' plunges and events' depths past their
    transitions; infinite when they detect differently."""
    da, db = a.metrics["drilling"], b.metrics["drilling"]
    pa = [t["path_mm"] for t in da["transitions"]]
    pb = [t["path_mm"] for t in db["transitions"]]
    same = [x is None for x in pa] == [x is None for x in pb]
    if not same or da["false_events"] != db["false_events"]:
        return math.inf
    paired = [(x, y) for x, y in zip(pa, pb, strict=True) if x is not None]
    return max(abs(x - y) for x, y in [(da["plunge_mm"], db["plunge_mm"]), *paired])


def _trace_difference(a, ref) -> float:
    """The worse of the phase current's and the torque estimate's RMS difference from ref,
    over the drilling before the stop, relative to ref's swing (its standard deviation)."""
    n = min(len(a["t"]), len(ref["t"]))
    before = ref["t"][:n] < ref.metrics["drilling"]["stop_t"] - 0.01
    return max(float(nrms(a[c][:n][before], ref[c][:n][before], centred=True))
               for c in ("i_a", "T_hat"))  # fmt: skip


@pytest.mark.parametrize("name", ["femur-human-robot", "femur-human-hand"])
def test_drilling_at_the_5_us_step_matches_a_1_us_step(name):
    """The drilling built-ins' 5 us step (L/R/19) against the same run at 1 us: the same
    detections, the plunge and every event within 0.001 mm (measured 0.0001 mm at seed 0; an
    event's depth moves in steps of one control sample, 0.00005 mm at 1 mm/s), and the current
    and the torque estimate within 5e-4 of their swing (measured 1.3-1.6e-4; README, "The
    drilling step")."""
    assert load_scenario(name).sim.dt == 5e-6
    coarse, fine = _at_step(name, 5e-6), _at_step(name, 1e-6)
    assert _event_difference(coarse, fine) <= 1e-3
    assert _trace_difference(coarse, fine) <= 5e-4


def test_the_drilling_step_comparison_can_fail():
    """Must-differ: the same comparison sees a 50 us step (the control period, refused by the
    L/R/10 rule): the current 1.2e-2 of its swing from 1 us (the events only 0.0007 mm)."""
    coarse, fine = _at_step("femur-human-robot", 5e-5), _at_step("femur-human-robot", 1e-6)
    assert _trace_difference(coarse, fine) > 5e-4


def test_soft_tissue_only_gives_no_event():
    res = simulate(load_scenario("soft-only"))
    assert res.events == []
    assert res.metrics["drilling"]["plunge_mm"] is None


def test_detector_is_causal_on_a_drilling_signal():
    res = simulate(load_scenario("femur-human-robot", ["stop.action=none"]))
    t, x = res["t"], res["T_hat"]
    params = DetectorParams()
    full = detect_offline(t, x, params)
    assert len(full) == 4
    for ev in full:
        k = int(np.searchsorted(t, ev["t"])) + 1
        x_cut = x.copy()
        x_cut[k:] = -x_cut[k:]  # the future changed beyond recognition
        again = detect_offline(t, x_cut, params)
        assert [e for e in again if e["t"] <= ev["t"]] == [e for e in full if e["t"] <= ev["t"]]


@pytest.mark.parametrize(
    "name, t_end, n_events",
    [("femur-human-robot", 12, 2), ("femur-human-hand", 14, 4)],  # the hand's surge rule too
)
def test_the_kernel_detector_matches_the_offline_one_sample_by_sample(name, t_end, n_events):
    # the same compiled step: the kernel's events are the offline detector's on the estimate
    # logged at every control sample (a row holds the estimate of the sample one period back)
    sets = ["stop.action=none", "sim.log_dt=0.00005", f"sim.t_end={t_end}"]
    res = simulate(load_scenario(name, sets))
    h = res.scenario.control_dt
    hand = res.scenario.feed.mode == "hand"
    off = detect_offline(res["t"][1:] - h, res["T_hat"][1:], res.scenario.detector, hand)
    assert len(res.events) == n_events
    assert [(e["kind"], round(e["t"], 7)) for e in off] == [
        (e["kind"], round(e["t"], 7)) for e in res.events
    ]


@pytest.mark.parametrize(
    "sets, words",
    [
        (["feed.mode=none"], "[[layer]] tables"),
        (["detector.signal=thrust"], "sensors.thrust_hz"),
        (["feed.mode=hand", "stop.action=retract"], "only a robot retracts"),
        (["layer.2.material=granite"], "layer"),
        # switching PWM needs a step of 1/(20 pwm_hz), 2.5 us at 20 kHz, not the built-in's 5 us
        (['drive.pwm="switching"'], "allowed: dt <= 1/(20 pwm_hz) = 2.5e-06 s"),
        # found by a review: accepted, every boundary then scored as missed
        (["feed.start_mm=100"], "feed.start_mm = 100 with layers 47 mm deep in all"),
        # found by a review: 1e6 mm/s interpolated a stop depth of -99.8 mm
        (["stop.action=retract", "stop.retract_mm_s=1e6"], "(0, 50] (a robot's retract speed)"),
        # found by a review: a bit held still or reversed stalled with clean metrics
        (["drive.speed_ref_rpm=0"], "a speed > 0 (a bit cuts turning forward)"),
        (["drive.mode=voltage", "drive.v_open=-20"], "drive.v_open = -20 with a feed"),
    ],
)
def test_drilling_settings_that_cannot_work_are_refused(sets, words):
    assert_run_refused("femur-human-robot", sets, words)


def test_a_depth_stop_without_a_feed_is_refused():
    """Found by a review: paper-torque (no feed) took stop.at_depth_mm and ignored it."""
    assert_run_refused("paper-torque", ["stop.at_depth_mm=2"], 'with feed.mode = "none"')


def test_a_stop_after_the_runs_end_is_no_stop_and_the_cortex_left_is_never_negative():
    """Found by a review: a stop due 5 s after the breakthrough, past the run's end, was
    reported as a stop (its time after the end, the depth at the end), and a feed fast
    enough to carry the full diameter through before the stop gave a negative cortex left
    beside a complete breakthrough. Must-differ: the shipped stop."""
    late = simulate(load_scenario("femur-human-robot", ["stop.delay_ms=5000"]))
    d = late.metrics["drilling"]
    assert d["stop_t"] is None and d["stop_depth_mm"] is None
    assert d["cortex_left_at_stop_mm"] is None and d["breakthrough_complete"]
    fast = simulate(load_scenario("femur-human-robot", ["feed.rate_mm_s=20"]))
    d = fast.metrics["drilling"]
    assert d["breakthrough_complete"] and d["cortex_left_at_stop_mm"] == 0.0
    shipped = simulate(load_scenario("femur-human-robot")).metrics["drilling"]
    assert shipped["stop_t"] is not None and shipped["cortex_left_at_stop_mm"] > 0.0


def test_currents_beyond_the_adcs_range_are_said():
    """Found by a review: a motor with little friction drew 18 A through a +-10 A current
    ADC for most of the run and every transition was lost, without a word. Must-differ: the
    shipped motor, one logged row above 10 A, says nothing."""
    clipped = simulate(load_scenario("femur-human-robot", ["motor.B=1e-3", "sim.t_end=3"]))
    assert any("beyond the current ADC's +-10 A" in w for w in clipped.metrics["warnings"])
    shipped = simulate(load_scenario("femur-human-robot", ["sim.t_end=3"]))
    assert not any("current ADC" in w for w in shipped.metrics["warnings"])


def test_a_log_coarser_than_the_run_still_scores_the_boundaries_it_reached():
    """Found by a review: at sim.log_dt = 2 s the last row fell before the breakthrough,
    which was scored as never reached though the plunge counted it. The run's end now
    closes the scored depth, and the coarseness is said. Must-differ: the shipped log."""
    fine = simulate(load_scenario("femur-human-robot")).metrics
    coarse = simulate(load_scenario("femur-human-robot", ["sim.log_dt=2"])).metrics
    f, c = fine["drilling"], coarse["drilling"]
    assert c["reached"] == f["reached"] == 4 and c["detected"] == f["detected"]
    assert c["transitions"][-1]["t_true"] is not None
    assert abs(c["transitions"][-1]["t_true"] - f["transitions"][-1]["t_true"]) < 2.0
    assert any("between logged rows (sim.log_dt = 2 s)" in w for w in coarse["warnings"])
    assert not any("between logged rows" in w for w in fine["warnings"])


def test_a_start_inside_the_layers_scores_only_the_path_ahead():
    """Found by a review: feed.start_mm = 26.5 (inside the far cortex, a pilot hole) scored
    the three boundaries behind the start as reached at t = 0 and missed. Now they are off
    the path, the cortex the tip starts in is entered at the start, and a detector counting
    two cortices is told it will call the wrong exit. Must-differ: the shipped start."""
    hole = simulate(load_scenario("femur-human-robot", ["feed.start_mm=26.5"])).metrics
    d = hole["drilling"]
    assert [(r["kind"], round(r["depth_mm"], 6)) for r in d["transitions"]] == [
        ("enter_cortical", 26.5), ("breakthrough", 27.0)]  # fmt: skip
    assert d["behind_start"] == 3 and d["reached"] == 2
    assert any("enters 1 cortex" in w and "detector.cortices = 1" in w for w in hole["warnings"])
    one = simulate(load_scenario("femur-human-robot", ["feed.start_mm=26.5",
                                                       "detector.cortices=1"])).metrics  # fmt: skip
    assert one["drilling"]["detected"] == 2 and one["drilling"]["false_events"] == 0
    assert not any("detector.cortices" in w for w in one["warnings"])
    shipped = simulate(load_scenario("femur-human-robot")).metrics
    assert shipped["drilling"]["behind_start"] == 0 and shipped["drilling"]["reached"] == 4


def test_a_drive_that_cannot_hold_its_speed_while_drilling_is_said():
    """Found by a review: a winding of 1 H (the loop saturated, the bit at a twentieth of its
    speed) gave clean-looking metrics. Must-differ: the shipped motor, and the spin-up of a
    start from rest, say nothing."""
    slow = simulate(load_scenario("femur-human-robot", ["motor.L=1", "sim.t_end=3"])).metrics
    assert any("below 50% of drive.speed_ref_rpm = 9600" in w for w in slow["warnings"])
    for sets in ([], ["sim.start=rest"]):
        ok = simulate(load_scenario("femur-human-robot", [*sets, "sim.t_end=3"])).metrics
        assert not any("speed_ref_rpm" in w for w in ok["warnings"])


def test_a_retract_behind_a_coarse_log_keeps_its_stop_depth_and_scores():
    """Found by a review: with the run's last instant put in the scored depth, a retract at
    50 mm/s behind a 0.5 s log interpolated the stop across the reversal (stop depth 22.1 mm
    against 27.7, the breakthrough missed and a false event). The kernel now keeps the stop's
    depth. Oracle: the same run logged every millisecond."""
    sets = ["stop.action=retract", "stop.retract_mm_s=50"]
    fine = simulate(load_scenario("femur-human-robot", sets)).metrics["drilling"]
    coarse = simulate(load_scenario("femur-human-robot", [*sets, "sim.log_dt=0.5"]))
    c = coarse.metrics["drilling"]
    assert c["detected"] == fine["detected"] == 4 and c["false_events"] == 0
    assert abs(c["stop_depth_mm"] - fine["stop_depth_mm"]) < 1e-3
    # the campaign's trace times the transitions as the metrics do
    from drillsense.campaign.runs import trace_of

    truth = json.loads(trace_of(coarse)["trace:truth"])
    assert [round(x[2], 6) for x in truth] == [round(r["t_true"], 6) for r in c["transitions"]]


@pytest.mark.parametrize(
    "sets, kinds",
    [
        # on the near cortex's exit, the lip still in it: its entry at the start, then its exit
        (["feed.start_mm=9"], ["enter_cortical", "enter_cancellous", "enter_cortical",
                               "breakthrough"]),
        # two cortical layers, the start on the boundary between them
        (["layer.3.material=human-cortical", "feed.start_mm=9", "detector.cortices=1"],
         ["enter_cortical", "breakthrough"]),
    ],
)  # fmt: skip
def test_a_start_the_lip_spans_is_scored_as_the_bit_engages(sets, kinds):
    """Found by a review: the path ignored the lip, a tip's length behind the tip: a start on
    the near cortex's exit scored the detector's right entry as false and advised a wrong
    detector.cortices; a start on the boundary of two cortical layers lost the entry."""
    m = simulate(load_scenario("femur-human-robot", sets)).metrics
    d = m["drilling"]
    assert [r["kind"] for r in d["transitions"]] == kinds
    assert d["detected"] == len(kinds) and d["false_events"] == 0
    assert not any("detector.cortices" in w for w in m["warnings"])


def test_no_cancellous_entry_is_scored_past_the_last_cortex():
    """The layer past the far cortex may be cancellous: its top is the breakthrough, not a
    second transition at the same depth (which emptied the breakthrough's window)."""
    from drillsense.drilling.layers import transitions

    sc = load_scenario("femur-human-robot", ["layer.5.material=human-cancellous"])
    kinds = [k for _, k in transitions(sc.layers)]
    assert kinds == ["enter_cortical", "enter_cancellous", "enter_cortical", "breakthrough"]


def test_a_drill_that_stalls_in_bone_is_held_never_spun_backward_by_it():
    """Found by a newcomer's review: a weak drive stalled in a sheep cortex, and the cut's
    torque, held over a control period, spun the rotor back to -86 rpm (-255 rpm at a finer
    step) with the bone doing negative work. The cut resists the rotor either way and holds it
    at rest. Oracles: the load's work is never negative (T_L omega >= 0 at every row) and the
    energy balance still closes. Must-differ: the stall is there (the rotor at rest)."""
    sets = [
        "motor.R=3",
        "motor.L=2.5e-4",
        "motor.k_e=0.02",
        "motor.J=1.5e-6",
        "motor.poles=8",
        "gearbox.ratio=4",
        "drive.v_dc=10.1",
        "drive.speed_ref_rpm=4800",
        "sim.t_end=4",
    ]
    res = simulate(load_scenario("femur-sheep-robot", sets))
    omega, T_L = res["omega"], res["T_L"]
    assert np.sum(omega <= 1e-9) > 10  # it stalls
    assert omega.min() >= 0.0 and np.all(T_L * omega >= 0.0)
    assert res.energy["load_work_J"] > 0.0
    assert abs(res.energy_residual()) < 1e-4


def test_a_transition_reached_just_before_the_runs_end_is_undecided_not_missed():
    """Found by a newcomer's review: femur-human-robot cut off 30 ms after the far cortex's
    entry reported it missed (a campaign of four such runs: detection 66.67 %, missed), with
    plunge 0.0 and no word. Now it is undecided: neither reached nor missed, and the run says
    it ended before its outcome. Must-differ: ended 0.8 s later, the entry is detected."""
    from drillsense.campaign.runs import row_of

    short = simulate(load_scenario("femur-human-robot", ["sim.t_end=20.03"]))
    d = short.metrics["drilling"]
    entry = [r for r in d["transitions"] if r["kind"] == "enter_cortical"][-1]
    assert entry["t_true"] is not None and entry["t_event"] is None and entry["undecided"]
    assert d["missed"] == 0 and d["undecided"] == 1 and d["reached"] == 2
    assert any("before its outcome" in w and "lengthen sim.t_end" in w
               for w in short.metrics["warnings"])  # fmt: skip
    assert row_of(0, {}, short, "")["reached:enter_cortical"] == 1  # the near cortex alone
    longer = simulate(load_scenario("femur-human-robot", ["sim.t_end=20.8"]))
    d = longer.metrics["drilling"]
    assert d["undecided"] == 0 and d["missed"] == 0 and d["reached"] == d["detected"] == 3


def test_the_papers_feed_set_under_a_drilling_feed_is_said_to_do_nothing():
    """Found by a newcomer's review: --set sim.feed_mm_s=3 under a robot changed nothing and
    said nothing. Must-differ: as shipped (1.0), no such word."""
    said = simulate(load_scenario("femur-human-robot", ["sim.feed_mm_s=3", "sim.t_end=0.2"]))
    assert any("sim.feed_mm_s = 3" in w and "feed.rate_mm_s" in w for w in said.metrics["warnings"])
    plain = simulate(load_scenario("femur-human-robot", ["sim.t_end=0.2"]))
    assert not any("sim.feed_mm_s" in w for w in plain.metrics["warnings"])
