"""Recorded logs, the streaming observer and the export (issue 11): the round trip equals the
simulation, foreign names, units and hall-only logs find every event, bad logs get a line."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from drillsense import load_scenario, simulate
from drillsense.io.export import log_columns, write_log
from drillsense.io.output import write_run
from drillsense.io.recorded import LogError
from drillsense.observe import observe_log
from drillsense.observers.config import KINDS
from drillsense.streaming import SampleError, StreamingObserver

from .conftest import cli

IDEAL = ["sim.log_dt=5e-5"]  # a log at the control rate: every sample the observer took


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    write_run(out, simulate(load_scenario("paper-torque", IDEAL)), figure=False)
    return out


@pytest.mark.parametrize("kind", KINDS)
def test_the_streaming_observer_is_the_kernels(kind):
    sc = load_scenario("paper-torque", IDEAL + [f"observer.kind={kind}"])
    res = simulate(sc)
    cols, events, _ = StreamingObserver(sc).run(res.t, res["i_a"], res["i_b"], res["theta_m"],
                                                res["i_c"])  # fmt: skip
    # the kernel's row k + 1 holds the estimate of the sample taken at row k
    a, b = cols["T_hat"][:-1], res["T_hat"][1:]
    assert np.max(np.abs(a - b)) <= 1e-9 * np.max(np.abs(b))
    assert [(e["kind"], round(e["t"], 9)) for e in events] == [
        (e["kind"], round(e["t"], 9)) for e in res.events
    ]


def test_update_equals_run_sample_for_sample_and_rejects_a_nan():
    sc = load_scenario("paper-torque", IDEAL)
    res = simulate(sc, metrics=False)
    n = 3000
    batch, _, _ = StreamingObserver(sc).run(res.t[:n], res["i_a"][:n], res["i_b"][:n],
                                            res["theta_m"][:n])  # fmt: skip
    obs = StreamingObserver(sc)
    one = []
    for k in range(n):
        if k == 1000:
            with pytest.raises(SampleError):
                obs.update(res.t[k], math.nan, res["i_b"][k], res["theta_m"][k])
        one.append(obs.update(res.t[k], res["i_a"][k], res["i_b"][k], res["theta_m"][k])[0])
    assert np.array_equal(np.array(one), batch["T_hat"])
    # run refuses it too (found by a review: it ran on, T_hat NaN to the end, no event), and
    # a refused run changes nothing: the next run is a fresh observer's
    cols = {k: res[k][:n].copy() for k in ("i_a", "i_b", "theta_m")}
    for name in ("i_a", "i_b", "theta_m"):
        bad = dict(cols, **{name: np.where(np.arange(n) == 7, math.nan, cols[name])})
        again = StreamingObserver(sc)
        with pytest.raises(SampleError, match=f"run: {name} = nan at sample 7; expected finite"):
            again.run(res.t[:n], bad["i_a"], bad["i_b"], bad["theta_m"])
        out, _, _ = again.run(res.t[:n], cols["i_a"], cols["i_b"], cols["theta_m"])
        assert np.array_equal(out["T_hat"], batch["T_hat"])


@pytest.mark.parametrize(("bad", "named"), [
    ({"t": math.inf}, "t = inf"), ({"i_a": math.nan}, "i_a = nan"),
    ({"i_b": -math.inf}, "i_b = -inf"), ({"i_c": math.nan}, "i_c = nan"),
    ({"theta_m": math.nan}, "theta_m = nan"), ({"hall": (1, math.nan, 0)}, "hall_b = nan"),
    ({"hall": (0.6, 0.4, 0)}, "hall_a = 0.6"), ({"hall": (1, 0)}, "expected three"),
    ({"counts": 3.0}, "the position given as theta_m and counts"),  # a review: counts taken
    ({"hall": ("1", "0", "1")}, "expected three, (a, b, c), each 0 or 1"),  # text: a TypeError
])  # fmt: skip
def test_update_refuses_any_reading_not_finite_and_keeps_its_state(bad, named):
    """The motor's readings alone take a short path through update's checks: each is still
    checked, named, and a refused sample changes nothing (the next equals a fresh
    observer's). A review: a NaN hall state was refused naming the currents, and hall states
    of 0.6 and 0.4 were read as 1 and 0, where observe refuses them."""
    sc = load_scenario("paper-torque", IDEAL)
    sample = {"t": 1e-4, "i_a": 0.2, "i_b": -0.1, "i_c": -0.1, "theta_m": 0.01}
    if "hall" in bad:
        sample.pop("theta_m")
        sample["hall"] = (1, 0, 0)
    obs, fresh = StreamingObserver(sc), StreamingObserver(sc)
    with pytest.raises(SampleError, match=re.escape(named)):
        obs.update(**{**sample, **bad})
    assert obs.update(**sample) == fresh.update(**sample)


def test_run_refuses_arrays_of_another_length_or_shape_and_time_not_finite():
    """Found by a review: run read a short i_a past its end (NaN estimates from memory beyond
    it), broadcast one of length 1 into i_c, and took t = inf where update refuses it.
    Must-differ: the same arrays at their full length run."""
    sc = load_scenario("paper-torque", IDEAL)
    t = 1e-4 * np.arange(1, 1001)
    zeros = np.zeros(1000)
    for i_a, words in ((zeros[:10], "i_a has 10 samples against 1000"),
                       (zeros[:1], "i_a has 1 samples"),
                       (np.zeros((1000, 2)), "i_a has shape (1000, 2)")):  # fmt: skip
        with pytest.raises(SampleError, match=re.escape(words)):
            StreamingObserver(sc).run(t, i_a, zeros, zeros)
    late = t.copy()
    late[5] = math.inf
    with pytest.raises(SampleError, match=re.escape("t = inf at sample 5")):
        StreamingObserver(sc).run(late, zeros, zeros, zeros)
    out, _, _ = StreamingObserver(sc).run(t, zeros, zeros, zeros)
    assert np.isfinite(out["T_hat"]).all()


def test_update_refuses_what_observe_refuses_of_a_whole_log():
    """Found by a review: a time going back, a position source switched mid-stream, a reading
    the detector does not read; each refused with the state unchanged."""
    sc = load_scenario("paper-torque", IDEAL)
    res = simulate(sc, metrics=False)
    n = 400
    batch, _, _ = StreamingObserver(sc).run(res.t[:n], res["i_a"][:n], res["i_b"][:n],
                                            res["theta_m"][:n])  # fmt: skip
    obs, one = StreamingObserver(sc), []
    for k in range(n):
        if k == 200:
            bad = [((res.t[k - 5], res["i_a"][k], res["i_b"][k], res["theta_m"][k]), {},
                    "time going forward"),
                   ((res.t[k], res["i_a"][k], res["i_b"][k]), {"hall": (1, 0, 1)},
                    "one source a stream"),
                   ((res.t[k], res["i_a"][k], res["i_b"][k], res["theta_m"][k]),
                    {"thrust": 30.0}, "does not read"),
                   ((res.t[k], res["i_a"][k], res["i_b"][k], res["theta_m"][k]),
                    {"depth": 0.01}, "does not read")]  # fmt: skip
            for args, kw, words in bad:
                with pytest.raises(SampleError, match=words) as err:
                    obs.update(*args, **kw)
                assert "np.float64" not in str(err.value)
        one.append(obs.update(res.t[k], res["i_a"][k], res["i_b"][k], res["theta_m"][k])[0])
    assert np.array_equal(np.array(one), batch["T_hat"])
    with pytest.raises(SampleError, match="going forward"):
        obs.run(res.t[:10], res["i_a"][:10], res["i_b"][:10], res["theta_m"][:10])
    # a session's note: a bridge before any sample left the source unset, so hall states
    # bridged and angles then updated were taken; must-differ: hall states after it are
    bridged = StreamingObserver(sc)
    bridged.bridge(0.01, hall=(1, 0, 1))
    with pytest.raises(SampleError, match="one source a stream"):
        bridged.update(res.t[0], res["i_a"][0], res["i_b"][0], res["theta_m"][0])
    bridged.update(res.t[0], res["i_a"][0], res["i_b"][0], hall=(1, 0, 1))


def _events_within(metrics: dict, limit_ms: float = 200.0) -> bool:
    d = metrics["detection"]
    return d["missed"] == 0 and d["false_events"] == 0 and d["max_latency_ms"] <= limit_ms


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_round_trip_simulate_export_observe(run_dir, fmt):
    path = write_log(log_columns(run_dir), run_dir / f"log.{fmt}", fmt)
    sc = load_scenario(str(run_dir / "scenario.toml"))
    obs = observe_log(path, sc)
    sim = simulate(sc)
    a, b = obs.columns["T_hat"][:-1], sim["T_hat"][1:]
    # export writes the run's signals at full precision (the run again, deterministic) and
    # observe starts at the scenario's speed when the log starts there
    assert np.max(np.abs(a - b)) <= 1e-9 * np.max(np.abs(b))
    assert [e["kind"] for e in obs.events] == [e["kind"] for e in sim.events]
    assert _events_within(obs.metrics)


def test_foreign_names_in_ma_and_degrees_with_an_unknown_zero(run_dir, tmp_path):
    cols = log_columns(run_dir)
    zero = math.radians(40.0)  # the encoder's zero, in electrical degrees from the model's
    foreign = {"time_ms": cols["t"] * 1e3, "IA": cols["i_a"] * 1e3, "IB": cols["i_b"] * 1e3,
               "enc_deg": np.degrees(cols["theta_m"] - zero / 2) % 360.0}  # fmt: skip
    path = write_log(foreign, tmp_path / "lab.csv", "csv")
    sets = ["log.t=time_ms", "log.time_scale=0.001", "log.i_a=IA", "log.i_b=IB", 'log.i_c=""',
            "log.current_scale=0.001", "log.theta_m=enc_deg",
            "log.angle_scale=0.017453292519943295", "log.estimate_offset=true"]  # fmt: skip
    obs = observe_log(path, load_scenario(str(run_dir / "scenario.toml"), sets))
    assert abs(obs.metrics["log"]["offset_deg"] - 40.0) <= 5.0  # measured: 37
    assert _events_within(obs.metrics)


def test_a_hall_only_log(run_dir, tmp_path):
    path = write_log(log_columns(run_dir, hall=True), tmp_path / "hall.csv", "csv")
    sc = load_scenario(str(run_dir / "scenario.toml"), ["log.position=hall"])
    obs = observe_log(path, sc)
    assert _events_within(obs.metrics)
    assert not any("sectors a sample" in w for w in obs.metrics["warnings"])  # must-differ


def test_a_hall_log_sampled_at_under_two_samples_a_sector_is_warned_of(run_dir, tmp_path):
    """Found in a session's notes: paper-torque's hall states at 0.7-0.8 sectors a sample
    (every 3.5-4 ms at 1000 rpm) gave 2-6 false events and no word; the observer's own speed
    read 1411 rpm there, so the rate is counted from the states. Oracle: 1000 rpm, 2 pole
    pairs, 200 sectors a second: every 80th row of the 50 us log is 0.8 a sample."""
    cols = {k: v[::80] for k, v in log_columns(run_dir, hall=True).items()}
    sc = load_scenario(str(run_dir / "scenario.toml"), ["log.position=hall"])
    obs = observe_log(write_log(cols, tmp_path / "slow.csv", "csv"), sc)
    said = [w for w in obs.metrics["warnings"] if "sectors a sample" in w]
    assert len(said) == 1 and "change 0.8 sectors a sample" in said[0], obs.metrics["warnings"]
    # a review: a mean over the whole log was diluted by the rotor at rest and by a reversal
    n = len(cols["t"])
    rest = {k: np.concatenate([v, np.repeat(v[-1:], 2 * n)]) for k, v in cols.items()}
    rest["t"] = cols["t"][0] + (cols["t"][1] - cols["t"][0]) * np.arange(3 * n)
    back = {k: np.concatenate([v, v[::-1]]) for k, v in cols.items()}
    back["t"] = rest["t"][: 2 * n]
    for name, c in (("rest", rest), ("back", back)):
        obs = observe_log(write_log(c, tmp_path / f"{name}.csv", "csv"), sc)
        assert any("change 0.8 sectors a sample" in w for w in obs.metrics["warnings"]), name


def test_a_hall_log_with_a_gap_is_read_and_degrees_across_one_refused(run_dir, tmp_path):
    """Found in a session's notes: the unit check read the angle's speed across a gap, where
    a hall angle starts again at its own sector, and refused every hall log with a gap as
    degrees read as radians (2563 rad/s across a 50 ms gap at 1.5 s, the drive's 171). Must-
    differ: an angle in degrees with the same gap is refused."""
    cols = log_columns(run_dir, hall=True)
    keep = (cols["t"] < 1.5) | (cols["t"] > 1.55)
    gapped = {k: v[keep] for k, v in cols.items()}
    sc = load_scenario(str(run_dir / "scenario.toml"), ["log.position=hall"])
    obs = observe_log(write_log(gapped, tmp_path / "hall.csv", "csv"), sc)
    assert _events_within(obs.metrics) and len(obs.metrics["log"]["gaps"]) == 1
    angle = {k: v[keep] for k, v in log_columns(run_dir).items()}
    angle["theta_m"] = np.degrees(angle["theta_m"])
    with pytest.raises(LogError, match="degrees or counts read as radians"):
        observe_log(write_log(angle, tmp_path / "deg.csv", "csv"),
                    load_scenario(str(run_dir / "scenario.toml")))  # fmt: skip


def test_hall_states_sampled_too_slowly_to_tell_the_direction_are_refused():
    """Found by a review: hall states nearly 4 sectors apart a sample (a 2 ms log of a fast
    drive) read as the rotor turning backwards at -5001 rpm, no event and no error. Oracle:
    a sector sequence at a known rate; at 3.8 sectors a sample every move of 3 is either way
    round and every move of 4 reads as -2. Must-differ: at 1.6 sectors a sample the angle
    is the rate's, forward."""
    from drillsense.io.recorded import hall_angle
    from drillsense.logformat import hall_table

    code_of = {k: code for code, k in hall_table().items()}
    t = 1e-3 * np.arange(400)

    def states(per_sample: float) -> list[np.ndarray]:
        codes = np.array([code_of[int(np.floor(per_sample * k)) % 6] for k in range(len(t))])
        return [(codes >> 2) & 1, (codes >> 1) & 1, codes & 1]

    with pytest.raises(LogError, match="half an electrical turn between samples"):
        hall_angle(t, *states(3.8), 2)
    theta = hall_angle(t, *states(1.6), 2)
    speed = (theta[-1] - theta[10]) / (t[-1] - t[10])
    assert speed == pytest.approx(1.6 * (math.pi / 6) / 1e-3, rel=0.02)
    # a second review: the share was taken per stretch between gaps, so one half-turn move
    # in a short stretch refused a log whose whole held 1 in 640 (below the 1 %)
    from drillsense.io.recorded import _position
    from drillsense.logformat import LogParams

    long_ = states(1.6)
    codes = np.array([code_of[k] for k in (0, 1, 4, 5, 0)])  # one move of 3 in four
    short = [(codes >> 2) & 1, (codes >> 1) & 1, codes & 1]
    halls = {
        k: np.concatenate([a, b]).astype(float)
        for k, a, b in zip(("hall_a", "hall_b", "hall_c"), long_, short, strict=True)
    }
    n = len(t) + 5
    t2 = 1e-3 * np.concatenate([np.arange(len(t)), 500 + np.arange(5)])
    log = LogParams(position="hall")
    keep, segments = np.ones(n, bool), np.array([0, len(t), n])
    assert len(_position(halls, log, 2, keep, t2, segments)) == n
    with pytest.raises(LogError, match="half an electrical turn"):  # must-differ: 5 in 5
        _position({k: v[len(t):] for k, v in halls.items()}, log, 2, keep[:5], t2[len(t):],
                  np.array([0, 5]))  # fmt: skip


@pytest.mark.parametrize("mode", ["carry", "restart"])
def test_over_a_gap_the_observer_goes_on_where_it_was_or_starts_again(run_dir, tmp_path, mode):
    """50 ms missing in the first cortex, its level steady (entered at 1.03 s): carried over,
    the estimate goes on within 1 % of the log without the gap and the events are its events;
    started again (must differ), the estimate starts from nothing and its rise is read as a
    second cortex."""
    cols = log_columns(run_dir)
    sc = load_scenario(str(run_dir / "scenario.toml"), [f"log.after_gap={mode}"])
    full = observe_log(write_log(cols, tmp_path / "full.parquet", "parquet"), sc)
    keep = (cols["t"] < 1.5) | (cols["t"] > 1.55)
    obs = observe_log(write_log({k: v[keep] for k, v in cols.items()}, tmp_path / "gap.parquet",
                                "parquet"), sc)  # fmt: skip
    assert [round(g["t"], 4) for g in obs.metrics["log"]["gaps"]] == [1.5]
    k = int(np.searchsorted(obs.t, 1.55))
    j = int(np.searchsorted(full.t, obs.t[k]))
    after, same = obs.columns["T_hat"][k : k + 200], full.columns["T_hat"][j : j + 200]
    assert np.array_equal(obs.t[k : k + 200], full.t[j : j + 200])
    err = np.max(np.abs(after - same)) / np.mean(np.abs(same))
    kinds = [[(e["kind"], round(e["t"], 4)) for e in o.events] for o in (obs, full)]
    if mode == "carry":
        assert err < 0.01 and kinds[0] == kinds[1]
    else:
        assert err > 0.5 and kinds[0] != kinds[1]
        assert ("enter_cortical", pytest.approx(1.58, abs=0.02)) in kinds[0]


@pytest.fixture(scope="module")
def robot_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("robot")
    res = simulate(load_scenario("femur-human-robot"))  # its 1 ms log
    write_run(out, res, figure=False)
    return out, res


def _kinds(obs, digits=3):
    return [(e["kind"], round(e["t"], digits)) for e in obs.events]


def _cut(cols, a, b):
    keep = (cols["t"] < a) | (cols["t"] > b)
    return {k: v[keep] for k, v in cols.items()}


def test_a_gap_carries_the_detectors_clock_and_restarts_where_carrying_cannot_hold(
    robot_run, tmp_path
):
    """Found by a review: a gap that began while the detector held after the far cortex's
    entry ran its hold out (the breakthrough 215 ms late); a stop in a gap was carried at the
    old speed; a second hole after a gap was lost. Now the detector's clock stands still over
    a gap, and the observer starts again after a breakthrough or a change of speed, saying
    why in metrics.json."""
    out, res = robot_run
    sc = load_scenario(str(out / "scenario.toml"))
    cols = log_columns(out)
    full = observe_log(write_log(cols, tmp_path / "full.parquet", "parquet"), sc)
    entry, exit_t = res.events[2]["t"], res.events[3]["t"]

    def observed(c, name, sets=()):
        path = write_log(c, tmp_path / f"{name}.parquet", "parquet")
        return observe_log(path, load_scenario(str(out / "scenario.toml"), list(sets)))

    held = observed(_cut(cols, entry + 0.15, entry + 1.15), "held")
    assert held.metrics["log"]["gaps"][0]["after"] == "carried"
    assert _kinds(held)[:3] == _kinds(full)[:3]
    assert held.events[3]["t"] == pytest.approx(full.events[3]["t"], abs=0.003)
    stop = observed(_cut(cols, exit_t - 0.8, exit_t + 0.1), "stop")
    assert "the rotor turns at" in stop.metrics["log"]["gaps"][0]["why"]
    # the same hole again 5 s later, its time and angle going on
    on = {"t": cols["t"][-1] + 5.0, "theta_m": cols["theta_m"][-1]}
    two = {k: np.concatenate([v, v + on.get(k, 0.0)]) for k, v in cols.items()}
    twice = observed(two, "two")
    assert "breakthrough was read" in twice.metrics["log"]["gaps"][0]["why"]
    assert [e["kind"] for e in twice.events] == 2 * [e["kind"] for e in full.events]


def test_one_row_between_two_gaps_is_carried_over_not_read_as_a_stop(robot_run, tmp_path):
    """Found by a review: a single row between two gaps had no speed to measure, was read as
    the rotor at rest, and the observer restarted twice (a false cortex entry at 5.06 s).
    Must-differ: three rows between them were carried before the fix as now."""
    out, _ = robot_run
    sc = load_scenario(str(out / "scenario.toml"))
    cols = log_columns(out)
    full = observe_log(write_log(cols, tmp_path / "full.parquet", "parquet"), sc)
    t = cols["t"]
    for kept in (1, 3):
        mid = int(np.searchsorted(t, 5.01))
        keep = (
            (t <= 5.0)
            | (t >= 5.02)
            | ((np.arange(len(t)) >= mid) & (np.arange(len(t)) < mid + kept))
        )
        obs = observe_log(write_log({k: v[keep] for k, v in cols.items()},
                                    tmp_path / f"two{kept}.parquet", "parquet"), sc)  # fmt: skip
        gaps = obs.metrics["log"]["gaps"]
        assert [g["after"] for g in gaps] == ["carried", "carried"], gaps
        assert [e["kind"] for e in obs.events] == [e["kind"] for e in full.events]


def test_short_gaps_and_long_gaps_of_a_counter_are_gaps(robot_run, tmp_path):
    """Two rows lost (three sample periods) are a gap, no longer a wandering rate; five
    seconds lost from an encoder counter's log are not read as counts in radians."""
    out, _ = robot_run
    sc = load_scenario(str(out / "scenario.toml"), ["log.position=counts",
                                                     "log.counts_per_rev=4096"])  # fmt: skip
    cols = log_columns(out, counts=4096)
    full = observe_log(write_log(cols, tmp_path / "full.parquet", "parquet"), sc)
    for name, (a, b) in {"two rows": (5.0, 5.002), "five seconds": (12.0, 17.0)}.items():
        obs = observe_log(write_log(_cut(cols, a, b), tmp_path / "c.parquet", "parquet"), sc)
        assert len(obs.metrics["log"]["gaps"]) == 1, name
        assert [e["kind"] for e in obs.events] == [e["kind"] for e in full.events], name


def test_a_wrapping_encoder_counter_is_read_as_the_rotor_turned(robot_run, tmp_path):
    """Found by a review: counts modulo a turn, or a 16-bit timer's register, were read as
    turns backwards in one sample (false events from the first 0.2 s). Oracle: the counts
    that never wrap; wraps that disagree on the counter's period are refused."""
    out, _ = robot_run
    sc = load_scenario(str(out / "scenario.toml"), ["log.position=counts",
                                                     "log.counts_per_rev=4096"])  # fmt: skip
    cols = log_columns(out, counts=4096)
    want = [e["kind"] for e in observe_log(write_log(cols, tmp_path / "m.parquet", "parquet"),
                                           sc).events]  # fmt: skip
    assert want
    for period in (4096, 65536, 3000):  # a turn, a 16-bit register, an odd one
        wrapped = dict(cols, counts=np.mod(cols["counts"], period))
        got = observe_log(write_log(wrapped, tmp_path / f"w{period}.parquet", "parquet"), sc)
        assert [e["kind"] for e in got.events] == want, period
    half = len(cols["counts"]) // 2  # wraps that disagree: no one counter's
    odd = np.concatenate([np.mod(cols["counts"][:half], 3000), np.mod(cols["counts"][half:], 4096)])
    broken = dict(cols, counts=odd)
    with pytest.raises(LogError, match="the counts jump by") as said:
        observe_log(write_log(broken, tmp_path / "b.parquet", "parquet"), sc)
    # the file's data row, its count and the one before it (a review: off by one)
    row, before, after = re.search(r"at data row (\d+) \(from (\S+) to (\S+)\)",
                                   str(said.value)).groups()  # fmt: skip
    assert (odd[int(row) - 2], odd[int(row) - 1]) == (float(before), float(after))


def test_a_bad_hall_state_after_a_gap_is_named_at_its_row_in_the_file(run_dir, tmp_path):
    """Found by a review: rows were counted from the last gap (data row 500 for the file's
    1500th). Must-differ: the same fault before the gap was named right before the fix."""
    sc = load_scenario(str(run_dir / "scenario.toml"), ["log.position=hall"])
    cols = log_columns(run_dir, hall=True)
    keep = np.ones(len(cols["t"]), bool)
    keep[1000:1100] = False  # a gap of 100 rows
    cut = {k: v[keep] for k, v in cols.items()}
    for k, row in ((1400, 1401), (500, 501)):
        bad = {n: v.copy() for n, v in cut.items()}
        for name in ("hall_a", "hall_b", "hall_c"):
            bad[name][k] = 0.0  # 000: no sector
        with pytest.raises(LogError, match=f"at data row {row} are no sector"):
            observe_log(write_log(bad, tmp_path / f"h{k}.parquet", "parquet"), sc)


def test_a_log_that_starts_in_a_spin_up_arms_the_detector_once_at_speed(
    robot_run, tmp_path, monkeypatch
):
    """A bench log started before the drill: the rotor from rest. At the log's 1 ms the
    observer cannot follow the 30 ms spin-up, and its estimate's transient read as a cortex
    (found by a review: a false entry at 19 ms, then no event). The detector now starts
    hold_s after the rotor reaches 90 % of the drive's speed: the kernel's four events."""
    from drillsense import observe as observe_module

    res = simulate(load_scenario("femur-human-robot", ["sim.start=rest"]))
    write_run(tmp_path / "r", res, figure=False)
    path = write_log(log_columns(tmp_path / "r"), tmp_path / "rest.parquet", "parquet")
    sc = load_scenario(str(tmp_path / "r" / "scenario.toml"))
    obs = observe_log(path, sc)
    (spin,) = obs.metrics["log"]["spin_ups"]
    assert 0.01 < spin["at_speed_t"] < 0.1
    assert spin["detector_from_t"] == pytest.approx(spin["at_speed_t"] + sc.detector.hold_s)
    assert [e["kind"] for e in obs.events] == [e["kind"] for e in res.events]
    for got, want in zip(obs.events, res.events, strict=True):
        assert got["t"] == pytest.approx(want["t"], abs=0.1)  # the 1 ms observer's lag
    # a log that starts at speed has no spin-up (the robot's, from its steady start)
    out, _ = robot_run
    at_speed = write_log(log_columns(out), tmp_path / "s.parquet", "parquet")
    assert observe_log(at_speed, sc).metrics["log"]["spin_ups"] == []
    monkeypatch.setattr(observe_module, "SPIN_UP", 0.0)  # must differ: armed at once
    assert [e["kind"] for e in observe_log(path, sc).events] == ["enter_cortical"]


def test_a_gap_is_listed(run_dir, tmp_path):
    cols = log_columns(run_dir)
    keep = (cols["t"] < 0.5) | (cols["t"] > 0.6)
    path = write_log({k: v[keep] for k, v in cols.items()}, tmp_path / "gap.csv", "csv")
    obs = observe_log(path, load_scenario(str(run_dir / "scenario.toml")))
    assert len(obs.metrics["log"]["gaps"]) == 1
    assert obs.metrics["log"]["gaps"][0]["t"] == pytest.approx(0.5, abs=1e-4)
    assert _events_within(obs.metrics)


def _bad_logs(run_dir, tmp_path):
    cols = log_columns(run_dir)
    short = {k: v[:4000] for k, v in cols.items()}
    header = ",".join(short)

    def csv(name, d):
        return write_log(d, tmp_path / name, "csv")

    yield "missing column", csv("m.csv", {k: v for k, v in short.items() if k != "i_b"}), "i_b"
    rev = dict(short, t=short["t"].copy())
    rev["t"][100] = rev["t"][99]
    yield "time repeated", csv("r.csv", rev), "does not increase"
    nan = dict(short, i_a=short["i_a"].copy())
    nan["i_a"][50] = math.nan
    yield "nan", csv("n.csv", nan), "non-finite"
    yield "mA", csv("ma.csv", dict(short, i_a=short["i_a"] * 1e6)), "current_scale"
    yield (
        "degrees",
        csv("deg.csv", dict(short, theta_m=np.degrees(short["theta_m"]))),
        "angle_scale",
    )
    (tmp_path / "empty.csv").write_text("")
    yield "empty", tmp_path / "empty.csv", "empty"
    text = csv("whole.csv", short).read_text()
    (tmp_path / "cut.csv").write_text(text[: text.index(",", len(text) // 2)])  # mid-row
    yield "truncated", tmp_path / "cut.csv", "truncated"
    jitter = dict(short, t=short["t"] + 0.05 * 5e-5 * (np.arange(4000) % 2))  # 5 % of h
    yield "rate", csv("j.csv", jitter), "wanders"
    (tmp_path / "head.csv").write_text(header + "\n")
    yield "no samples", tmp_path / "head.csv", "no samples"
    (tmp_path / "twice.csv").write_text("t,t\n0,0\n")
    yield "a name twice", tmp_path / "twice.csv", "twice"
    yield "ms read as s", csv("ms.csv", dict(short, t=short["t"] * 1e3)), "time_scale"
    lines = text.splitlines()
    j = lines[0].split(",").index("i_b")
    rows = [r.split(",") for r in lines[1:]]
    rows[41][j] = "err"  # a logger's error code in a column that is read
    body = "\n".join(",".join(r) for r in rows)
    (tmp_path / "text.csv").write_text(lines[0] + "\n" + body + "\n")
    yield "text", tmp_path / "text.csv", "column 'i_b' (log.i_b) holds text, 'err' at data row 42"
    j = lines[0].split(",").index("T_L")
    rows = [r.split(",") for r in lines[1:]]
    rows[41][j] = "abc"  # found by a review: said as 4000 blanks from data row 1
    body = "\n".join(",".join(r) for r in rows)
    (tmp_path / "truth.csv").write_text(lines[0] + "\n" + body + "\n")
    words = "column 'T_L' (the truth the events are scored against) holds text, 'abc' at data row"
    yield "text in the truth", tmp_path / "truth.csv", words + " 42"
    hall = {k: v[:4000] for k, v in log_columns(run_dir, hall=True).items()}
    yield "hall read as an angle", csv("hall.csv", hall), 'set log.position = "hall"'
    european = text.replace(",", ";").replace(".", ",")  # a spreadsheet's in many locales
    (tmp_path / "semi.csv").write_text(european)
    yield "decimal commas unsaid", tmp_path / "semi.csv", "a decimal comma: set log.decimal = ','"


def test_a_column_nobody_reads_may_hold_text_or_blanks(run_dir, tmp_path):
    cols = {k: v[:4000] for k, v in log_columns(run_dir).items()}
    text = write_log(cols, tmp_path / "a.csv", "csv").read_text().splitlines()
    notes = ["note"] + ["" if k % 3 else "ok" for k in range(4000)]
    body = [f"{row},{note}" for row, note in zip(text, notes, strict=True)]
    (tmp_path / "notes.csv").write_text("\n".join(body) + "\n")
    sc = load_scenario(str(run_dir / "scenario.toml"), ["sim.t_end=0.2"])
    plain = observe_log(tmp_path / "a.csv", sc)
    noted = observe_log(tmp_path / "notes.csv", sc)
    assert np.array_equal(plain.columns["T_hat"], noted.columns["T_hat"])
    # the same in Parquet: a column of strings beside the numbers; read, it is refused
    import pyarrow as pa
    import pyarrow.parquet as pq

    pq.write_table(pa.table({**cols, "note": notes[1:]}), tmp_path / "notes.parquet")
    in_parquet = observe_log(tmp_path / "notes.parquet", sc)
    assert np.array_equal(plain.columns["T_hat"], in_parquet.columns["T_hat"])
    words = "column 'note' \\(log.i_b\\) holds text, 'ok' at data row 1"
    with pytest.raises(LogError, match=words):
        observe_log(tmp_path / "notes.parquet", load_scenario(str(run_dir / "scenario.toml"),
                                                              ["log.i_b=note"]))  # fmt: skip
    # a column of booleans is no current in 0/1 A (found by a review: it was read so)
    flags = np.arange(len(cols["t"])) % 2 == 0
    pq.write_table(pa.table({**cols, "flag": flags}), tmp_path / "flags.parquet")
    with pytest.raises(LogError, match="column 'flag' \\(log.i_b\\) holds text, 'True'"):
        observe_log(tmp_path / "flags.parquet", load_scenario(str(run_dir / "scenario.toml"),
                                                              ["log.i_b=flag"]))  # fmt: skip
    # a column of lists (tags per sample) is no number either (found by a review: the read
    # ended in numpy's "truth value of an array" error, where a note's column is allowed)
    tags = [["a", "b"] if k % 2 else [] for k in range(len(cols["t"]))]
    pq.write_table(pa.table({**cols, "tags": tags}), tmp_path / "tags.parquet")
    tagged = observe_log(tmp_path / "tags.parquet", sc)
    assert np.array_equal(plain.columns["T_hat"], tagged.columns["T_hat"])
    with pytest.raises(LogError, match="column 'tags' \\(log.i_b\\) holds text"):
        observe_log(tmp_path / "tags.parquet", load_scenario(str(run_dir / "scenario.toml"),
                                                             ["log.i_b=tags"]))  # fmt: skip


def test_every_bad_log_gets_one_line(run_dir, tmp_path):
    for what, path, words in _bad_logs(run_dir, tmp_path):
        r = cli("observe", str(path), "--scenario", str(run_dir / "scenario.toml"),
                "--out", str(tmp_path / "o"), "--no-figure")  # fmt: skip
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1, (what, r.stderr)
        assert words in lines[0], (what, lines[0])


def test_observe_and_export_from_the_command_line(run_dir, tmp_path):
    r = cli("export", str(run_dir), "--format", "parquet", "--out", str(tmp_path / "l.parquet"))
    assert r.returncode == 0, r.stderr
    out = tmp_path / "o"
    r = cli("observe", str(tmp_path / "l.parquet"), "--scenario", str(run_dir / "scenario.toml"),
            "--out", str(out))  # fmt: skip
    assert r.returncode == 0, r.stderr
    for f in ("estimates.csv", "events.json", "metrics.json", "observe.png"):
        assert (out / f).exists(), f
    assert _events_within(json.loads((out / "metrics.json").read_text()))
    assert (out / "estimates.csv").read_text().splitlines()[0] == "t,omega,T_e,T_hat,B_hat"
    # into the run's own folder (found by a review: its metrics, events and scenario were
    # replaced by observe's, a mix of two commands left): refused, nothing touched
    before = {f.name: f.read_bytes() for f in run_dir.iterdir()}
    for command, folder in (("observe", run_dir), ("run", out)):
        args = [str(tmp_path / "l.parquet"), "--scenario", str(run_dir / "scenario.toml")] \
            if command == "observe" else ["paper-torque"]  # fmt: skip
        r = cli(command, *args, "--out", str(folder), "--no-figure")
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1 and "holds the output of" in lines[0]
    assert {f.name: f.read_bytes() for f in run_dir.iterdir()} == before


def test_export_refuses_to_write_over_the_run_folders_own_files(run_dir, tmp_path):
    """Found by a review: --out RUN_DIR/timeseries.csv replaced the run's time series with the
    log, and --out RUN_DIR/metrics.json or scenario.toml wrote CSV into them, exit 0 (only
    .parquet was refused for a CSV). Must-differ: another name in the run folder is written."""
    before = {f.name: f.read_bytes() for f in run_dir.iterdir()}
    cases = (("timeseries.csv", "is a table of drillsense run in"),
             ("metrics.json", "the suffix '.json', not a csv file's"),
             ("scenario.toml", "allowed: .csv (observe reads a log by it)"))  # fmt: skip
    for name, words in cases:
        r = cli("export", str(run_dir), "--out", str(run_dir / name))
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1 and words in lines[0], (name, r.stderr)
    assert {f.name: f.read_bytes() for f in run_dir.iterdir()} == before
    # a second review: a reproduce folder (no scenario.toml) had its tables replaced; nor
    # were a compare's or a campaign's protected
    theirs = (
        ("timeseries_torque.csv", "timeseries_torque_mech.csv"),
        ("compare.json", "compare.csv"),
        ("campaign-spec.json", "part-00000.parquet"),
    )
    for own, name in theirs:
        folder = tmp_path / own.split(".")[0]
        folder.mkdir()
        (folder / own).write_text("theirs")
        (folder / name).write_text("theirs")
        fmt = "parquet" if name.endswith(".parquet") else "csv"
        r = cli("export", str(run_dir), "--format", fmt, "--out", str(folder / name))
        assert r.returncode == 2 and "is a table of drillsense" in r.stderr, (name, r.stderr)
        assert (folder / name).read_text() == "theirs"
    # a third review: a new name that merely starts like one of theirs is no table of theirs
    r = cli("export", str(run_dir), "--out", str(run_dir / "timeseries_hall.csv"))
    assert r.returncode == 0 and (run_dir / "timeseries_hall.csv").is_file(), r.stderr
    (run_dir / "timeseries_hall.csv").unlink()
    r = cli("export", str(run_dir), "--out", str(tmp_path / "mine.csv"))
    assert r.returncode == 0 and (tmp_path / "mine.csv").is_file(), r.stderr


def test_export_of_a_damaged_run_folder_gets_one_line(run_dir, tmp_path):
    """Found by a review: a truncated last row or a header alone ended in numpy's traceback."""
    text = (run_dir / "timeseries.csv").read_text()
    cases = {
        "cut": (text.rstrip("\n")[:-20] + "\n", "the number of columns changed"),
        "head": (text.splitlines()[0] + "\n", "a header of 25 columns and no rows"),
        "empty": ("", "a header of 1 columns and no rows"),
        "no_i_b": (
            "\n".join(
                ",".join(c for j, c in enumerate(line.split(",")) if j != 4)
                for line in text.splitlines()
            )
            + "\n",
            "has no column i_b",
        ),
    }
    for name, (body, words) in cases.items():
        bad = tmp_path / name
        bad.mkdir()
        (bad / "scenario.toml").write_text((run_dir / "scenario.toml").read_text())
        (bad / "timeseries.csv").write_text(body)
        r = cli("export", str(bad), "--out", str(tmp_path / f"{name}.csv"))
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1 and words in lines[0], r.stderr
        assert not (tmp_path / f"{name}.csv").exists()


def test_update_takes_counts_and_hall_states(run_dir):
    sc = load_scenario(str(run_dir / "scenario.toml"), ["log.counts_per_rev=4096"])
    cols = log_columns(run_dir, counts=4096)
    hall = log_columns(run_dir, hall=True)
    by_counts, by_hall = StreamingObserver(sc), StreamingObserver(sc)
    n, first = 60000, []
    for k in range(n):  # the first three seconds: two transitions
        _, _, e = by_counts.update(cols["t"][k], cols["i_a"][k], cols["i_b"][k],
                                   counts=cols["counts"][k])  # fmt: skip
        _, _, f = by_hall.update(
            hall["t"][k],
            hall["i_a"][k],
            hall["i_b"][k],
            hall=(hall["hall_a"][k], hall["hall_b"][k], hall["hall_c"][k]),
        )
        first += [(x["kind"], round(x["t"], 1)) for x in (e, f) if x]
    assert sorted(first) == sorted(2 * [("enter_cortical", 1.0), ("enter_cancellous", 2.0)])
    # a counter counting down, said by log.angle_scale < 0 as observe reads it
    down = StreamingObserver(
        load_scenario(
            str(run_dir / "scenario.toml"), ["log.counts_per_rev=4096", "log.angle_scale=-1"]
        )
    )
    m = 20000
    fwd = StreamingObserver(sc)
    up = [fwd.update(cols["t"][k], cols["i_a"][k], cols["i_b"][k], counts=cols["counts"][k])[0]
          for k in range(m)]  # fmt: skip
    got = [
        down.update(
            cols["t"][k], cols["i_a"][k], cols["i_b"][k], counts=4096 * 300 - cols["counts"][k]
        )[0]
        for k in range(m)
    ]
    assert np.allclose(got, up, rtol=0, atol=1e-12)
    # found by a review: two states for three ended in a TypeError
    t = hall["t"][n]
    for states, words in (((1, 0), "expected three, \\(a, b, c\\)"), ((1, 1, 1), "no sector")):
        with pytest.raises(SampleError, match=words):
            by_hall.update(t, hall["i_a"][n], hall["i_b"][n], hall=states)
    by_hall.update(t, hall["i_a"][n], hall["i_b"][n], hall=(hall["hall_a"][n], hall["hall_b"][n],
                                                              hall["hall_c"][n]))  # fmt: skip


def test_the_truth_of_a_logged_load_scores_the_events(run_dir):
    # no tissue.t in the scenario: the transitions come from the log's own T_L steps
    sc = load_scenario(str(run_dir / "scenario.toml"), ["tissue.t=[]", "tissue.kind=[]"])
    path = write_log(log_columns(run_dir), run_dir / "truth.csv", "csv")
    d = observe_log(path, sc).metrics["detection"]
    assert [r["kind"] for r in d["transitions"]] == [
        "enter_cortical",
        "enter_cancellous",
        "enter_cortical",
        "breakthrough",
    ]
    assert _events_within(observe_log(path, sc).metrics)


def test_a_labs_own_file_is_read_as_written(run_dir, tmp_path):
    """Found by a review, a lab's own files: notes above the header and quoted names, a
    clock's absolute seconds (the rate read 0.14 % off, estimates.csv's t lost at nine
    digits), timestamps that jitter (the advice named a setting that is refused), Parquet
    booleans for the halls (refused as text), a depth in mm (scored as 27 m). Oracle: the
    plain log's estimates."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from drillsense.io.output import write_estimates

    sc = load_scenario(str(run_dir / "scenario.toml"))
    cols = log_columns(run_dir)
    plain = observe_log(write_log(cols, tmp_path / "plain.csv", "csv"), sc)
    text = (tmp_path / "plain.csv").read_text().splitlines()
    header = ",".join(f'"{n}"' for n in text[0].split(","))
    body = "\n".join([header, *text[1:]])
    (tmp_path / "notes.csv").write_text("# bench drill 3\n# 24 Dec\n" + body)
    notes = observe_log(tmp_path / "notes.csv", sc)
    assert np.array_equal(notes.columns["T_hat"], plain.columns["T_hat"])
    # a session's note: a note inside the table (a DAQ's "# restart") was refused; skipped now,
    # by the fast reader and by the cell-by-cell one (a blank cell sends a file there)
    lines = body.splitlines()
    inside = "\n".join([*lines[:1000], "# restart 2", *lines[1000:]])
    (tmp_path / "inside.csv").write_text(inside)
    assert np.array_equal(observe_log(tmp_path / "inside.csv", sc).columns["T_hat"],
                          plain.columns["T_hat"])  # fmt: skip
    said = [lines[0] + ",remark", *(x + ("," if k != 5 else ",drill warm") for k, x in
                                     enumerate(lines[1:]))]  # a text nobody reads  # fmt: skip
    (tmp_path / "slow.csv").write_text("\n".join([*said[:1000], "# restart 2", *said[1000:]]))
    assert np.array_equal(observe_log(tmp_path / "slow.csv", sc).columns["T_hat"],
                          plain.columns["T_hat"])  # fmt: skip
    clock = observe_log(write_log(dict(cols, t=cols["t"] + 1.7e9), tmp_path / "c.csv", "csv"), sc)
    assert clock.metrics["log"]["rate_hz"] == pytest.approx(plain.metrics["log"]["rate_hz"],
                                                            rel=1e-6)  # fmt: skip
    write_estimates(tmp_path / "est", clock, sc, figure=False)
    t = np.loadtxt(tmp_path / "est" / "estimates.csv", delimiter=",", skiprows=1, usecols=0)
    assert np.all(np.diff(t) > 0)  # every sample's own time
    jitter = dict(cols, t=cols["t"] + 0.1 * 5e-5 * (np.arange(len(cols["t"])) % 2))
    with pytest.raises(LogError, match=r"write the time as t0 \+ k h"):
        observe_log(write_log(jitter, tmp_path / "j.csv", "csv"), sc)
    from drillsense.io.recorded import read_log

    mm = dict(cols, depth=1e3 * cols["depth"] + 2.0)  # paper-torque's nominal path, in mm
    with pytest.raises(LogError, match="column 'depth'.*in mm"):
        read_log(write_log(mm, tmp_path / "mm.csv", "csv"), sc.log, 2, 1e4)
    hall = log_columns(run_dir, hall=True)
    table = {k: (v.astype(bool) if k.startswith("hall_") else v) for k, v in hall.items()}
    pq.write_table(pa.table(table), tmp_path / "halls.parquet")
    as_bools = observe_log(tmp_path / "halls.parquet", load_scenario(
        str(run_dir / "scenario.toml"), ["log.position=hall"]))  # fmt: skip
    as_ints = observe_log(write_log(hall, tmp_path / "halls.csv", "csv"), load_scenario(
        str(run_dir / "scenario.toml"), ["log.position=hall"]))  # fmt: skip
    assert np.array_equal(as_bools.columns["T_hat"], as_ints.columns["T_hat"])


def test_a_log_that_turns_the_other_way_or_brakes_is_said(run_dir, tmp_path):
    """Found by a review: a negated angle or two phases swapped gave no event and no word.
    Must-differ: the log as drillsense wrote it says nothing; a log without its truth says
    what the events were scored against."""
    sc = load_scenario(str(run_dir / "scenario.toml"))
    cols = log_columns(run_dir)

    def warned(c, name):
        return observe_log(write_log(c, tmp_path / f"{name}.csv", "csv"), sc).metrics["warnings"]

    assert warned(cols, "plain") == []
    (back,) = warned(dict(cols, theta_m=-cols["theta_m"]), "back")
    assert "the other way round" in back
    (brakes,) = warned(dict(cols, i_a=cols["i_b"], i_b=cols["i_a"]), "swap")
    assert "phases swapped" in brakes
    lab = {k: v for k, v in cols.items() if k not in ("T_L", "depth", "T_hat")}
    (note,) = warned(lab, "lab")
    assert "scored against the scenario's tissue.t" in note


def test_counter_wraps_are_read_against_the_steps_beside_them():
    """Found by a second review: one step for the whole log read a spin-up from rest and a
    reversal as wraps of another period (refused), and a slowing drill's wraps as 4058
    counts (0.32 turn off at the end). Oracle: the counts before they wrapped."""
    from drillsense.io.recorded import _unwrapped_counts

    steps = {
        "spin-up": np.minimum(np.arange(3000), 68.0),
        "reversal": np.where(np.arange(4000) < 2000, 68.0, -68.0),
        "slowing": np.linspace(68.0, 30.0, 4000),
    }
    for name, d in steps.items():
        true = 50_000 + np.concatenate([[0.0], np.cumsum(np.round(d))])
        for period in (4096, 65536):
            got = _unwrapped_counts(np.mod(true, period), 4096, np.array([0, len(true)]))
            assert np.array_equal(got - got[0], true - true[0]), (name, period)


def test_a_plain_csv_is_read_in_c_to_the_same_numbers(run_dir, tmp_path, monkeypatch):
    """A table of numbers alone is read by numpy's C reader (a review: a 37 MB log took
    789 MB as Python lists; measured 1e6 rows x 8: 3.9 s and 1029 MB before, 0.66 s and 223
    MB after). Oracle: the cell-by-cell reader on the same file, value for value; a blank
    cell goes to that reader, which says where it was."""
    from drillsense.io import table as recorded

    cols = log_columns(run_dir)
    path = write_log(cols, tmp_path / "plain.csv", "csv")
    fast = recorded.read_table(path)
    monkeypatch.setattr(recorded, "_numbers_only", lambda *a: None)
    slow = recorded.read_table(path)
    assert list(fast) == list(slow)
    assert all(np.array_equal(fast[k], slow[k]) for k in fast)
    monkeypatch.undo()
    lines = path.read_text().splitlines()
    lines[5] = ",".join(["" if j == 1 else c for j, c in enumerate(lines[5].split(","))])
    (tmp_path / "blank.csv").write_text("\n".join(lines) + "\n")
    holed = recorded.read_table(tmp_path / "blank.csv")
    assert np.isnan(holed[lines[0].split(",")[1]][4]) and holed.blank


def test_a_labs_separators_decimal_commas_and_a_backward_encoder(run_dir, robot_run, tmp_path):
    """A lab's CSV as its locale's software writes it (semicolons and decimal commas, tabs,
    blanks), and an encoder mounted to count backward, which the speed warning told to negate
    by a log.angle_scale < 0 that was refused. Oracle: the plain log's estimates, value for
    value; a decimal comma beside comma separators is refused in one line."""
    sc = load_scenario(str(run_dir / "scenario.toml"))
    cols = log_columns(run_dir)
    plain_csv = write_log(cols, tmp_path / "plain.csv", "csv")
    plain = observe_log(plain_csv, sc).columns["T_hat"]
    text = plain_csv.read_text()
    european = text.replace(",", ";").replace(".", ",")
    files = {"semi.csv": (european, ["log.decimal=,"]), "tab.tsv": (text.replace(",", "\t"), []),
             "blank.txt": (text.replace(",", "   "), []),
             "forced.csv": (text.replace(",", "\t"), ["log.delimiter=tab"])}  # fmt: skip
    lines = european.splitlines()
    noted = ["note;" + lines[0]] + [("err;" if k == 3 else ";") + r for k, r in
                                    enumerate(lines[1:])]  # fmt: skip
    files["noted.csv"] = ("\n".join(noted) + "\n", ["log.decimal=,"])  # the cell-by-cell reader
    # found by a review: a tab at each row's end was read as a short header; quoted numbers
    files["trail.tsv"] = (text.replace(",", "\t").replace("\n", "\t\n"), [])
    quoted = "\n".join([lines[0]] + [";".join(f'"{c}"' for c in r.split(";")) for r in lines[1:]])
    files["quoted.csv"] = (quoted + "\n", ["log.decimal=,"])
    # a second review: a separator at the data rows' end only was refused as a truncated
    # file, and a spreadsheet's "sep=;" line above the header read as the header
    head, *body = text.splitlines()
    files["rows_end.csv"] = (head + "\n" + "".join(r + ",\n" for r in body), [])
    files["excel.csv"] = ("sep=;\n" + european, ["log.decimal=,"])
    for name, (body, sets) in files.items():
        (tmp_path / name).write_text(body)
        got = observe_log(tmp_path / name, load_scenario(str(run_dir / "scenario.toml"), sets))
        assert np.array_equal(got.columns["T_hat"], plain), name
    with pytest.raises(LogError, match="log.decimal = ',' with cells separated by commas"):
        observe_log(plain_csv, load_scenario(str(run_dir / "scenario.toml"), ["log.decimal=,"]))
    with pytest.raises(LogError, match="set log.delimiter"):
        observe_log(tmp_path / "tab.tsv", load_scenario(str(run_dir / "scenario.toml"),
                                                         ["log.delimiter=;"]))  # fmt: skip
    # a thousands separator (a review: 1.002 under decimal commas read as 1.002, exit 0),
    # named with the cell as written; a units row under the header
    k = lines[0].split(";").index("t")
    rows = [r.split(";") for r in lines[1:]]
    rows[7][k] = "1.000,5"
    (tmp_path / "thousands.csv").write_text("\n".join([lines[0]] + [";".join(r) for r in rows]))
    comma = load_scenario(str(run_dir / "scenario.toml"), ["log.decimal=,"])
    with pytest.raises(LogError, match=r"'1\.000,5' at data row 8.*thousands separator"):
        observe_log(tmp_path / "thousands.csv", comma)
    units = [lines[0], ";".join("s" if c == "t" else "A" for c in lines[0].split(";")), *lines[1:]]
    (tmp_path / "units.csv").write_text("\n".join(units))
    with pytest.raises(LogError, match="a units row under the header"):
        observe_log(tmp_path / "units.csv", comma)
    back = write_log(dict(cols, theta_m=-cols["theta_m"]), tmp_path / "back.csv", "csv")
    flipped = observe_log(back, load_scenario(str(run_dir / "scenario.toml"),
                                              ["log.angle_scale=-1"]))  # fmt: skip
    assert np.array_equal(flipped.columns["T_hat"], plain) and flipped.metrics["warnings"] == []
    out, _ = robot_run
    counted = ["log.position=counts", "log.counts_per_rev=4096"]
    cols = log_columns(out, counts=4096)
    up = observe_log(write_log(cols, tmp_path / "up.parquet", "parquet"),
                     load_scenario(str(out / "scenario.toml"), counted))  # fmt: skip
    down = dict(cols, counts=4096 * 300 - cols["counts"])  # the same zero, counted down
    got = observe_log(
        write_log(down, tmp_path / "down.parquet", "parquet"),
        load_scenario(str(out / "scenario.toml"), counted + ["log.angle_scale=-1"]),
    )
    assert np.allclose(got.columns["T_hat"], up.columns["T_hat"], rtol=0, atol=1e-12)
    assert [e["kind"] for e in got.events] == [e["kind"] for e in up.events]


def test_a_few_hall_rows_between_two_gaps_are_carried_over(robot_run, tmp_path):
    """Found by a second review: two to four rows of a hall-only log between two gaps read a
    sector's steps as the speed (524 rad/s against 941), or left the observer's filtered speed
    disturbed for the next gap (566 against 1000): restarts and a false cortex entry. Their
    speed is not judged now, the next gap against the last speed read. Must-differ: a single
    row was carried before as now (the earlier fix)."""
    out, _ = robot_run
    sc = load_scenario(str(out / "scenario.toml"), ["log.position=hall"])
    cols = log_columns(out, hall=True)
    t, idx = cols["t"], np.arange(len(cols["t"]))
    full = observe_log(write_log(cols, tmp_path / "full.parquet", "parquet"), sc)
    for kept in (2, 3, 4):
        mid = int(np.searchsorted(t, 2.61))
        keep = (t <= 2.6) | (t >= 2.62) | ((idx >= mid) & (idx < mid + kept))
        obs = observe_log(write_log({k: v[keep] for k, v in cols.items()},
                                    tmp_path / f"h{kept}.parquet", "parquet"), sc)  # fmt: skip
        assert [g["after"] for g in obs.metrics["log"]["gaps"]] == ["carried"] * 2, kept
        assert [e["kind"] for e in obs.events] == [e["kind"] for e in full.events], kept


@pytest.mark.parametrize(("sets", "words"), [
    (["log.i_a=i_b"], "log.i_a and log.i_b both name column 'i_b'"),
    (["log.theta_m=i_c"], "log.i_c and log.theta_m both name column 'i_c'"),
])  # fmt: skip
def test_two_keys_naming_one_column_are_refused(run_dir, sets, words):
    """Found by a review: log.i_a = "i_b" read phase b's current as both phases', every event
    70-98 ms late and no word. Must-differ: the log read as it is finds its events."""
    path = write_log(log_columns(run_dir), run_dir / "one.csv", "csv")
    with pytest.raises(LogError, match=re.escape(words)):
        observe_log(path, load_scenario(str(run_dir / "scenario.toml"), sets))
    assert _events_within(observe_log(path, load_scenario(str(run_dir / "scenario.toml"))).metrics)


@pytest.mark.parametrize("bad", [{"omega0": math.nan}, {"offset": math.inf}, {"h": 0.0},
                                 {"h": math.nan}, {"theta0": "1"}])  # fmt: skip
def test_a_streaming_observers_setting_that_is_no_finite_number_is_refused(bad):
    """Found by a review: omega0 = nan gave NaN estimates and no event in silence, h = 0 a
    ZeroDivisionError, h = nan numpy's LinAlgError. Must-differ: finite settings build."""
    from drillsense.errors import ScenarioError

    sc = load_scenario("paper-torque")
    name = next(iter(bad))
    with pytest.raises(ScenarioError, match=f"StreamingObserver: {name} = "):
        StreamingObserver(sc, **bad)
    StreamingObserver(sc, omega0=100.0, offset=0.1, theta0=1.0, h=5e-5)


def test_a_log_on_a_clocks_time_is_scored_by_its_own_truth_or_not_at_all(run_dir, tmp_path):
    """Found by a review: a log stamped with a clock's seconds (1.7e9 s on) was scored
    against the scenario's tissue.t (0.5-4 s): latencies of 1.7e12 ms, 3 false events and 3
    missed, no warning. Its own T_L column scores it; without one nothing is scored, said.
    Must-differ: the log on the simulation's time is scored against tissue.t."""
    cols = log_columns(run_dir)
    sc = load_scenario(str(run_dir / "scenario.toml"))
    plain = observe_log(write_log(cols, tmp_path / "plain.csv", "csv"), sc)
    assert plain.metrics["truth"].startswith("the scenario's tissue.t")
    clock = dict(cols, t=cols["t"] + 1.7e9)
    own = observe_log(write_log(clock, tmp_path / "clock.csv", "csv"), sc)
    assert own.metrics["truth"].startswith("the log's T_L column") and _events_within(own.metrics)
    # a second review: a log starting half its span late held some of tissue.t, was scored
    # at those (latencies of 530 and 2529 ms, 2 false events), and said nothing
    late = dict(cols, t=cols["t"] + (cols["t"][-1] - cols["t"][0]) / 2)
    shifted = observe_log(write_log(late, tmp_path / "late.csv", "csv"), sc)
    assert shifted.metrics["truth"].startswith("the log's T_L column")
    assert _events_within(shifted.metrics) and shifted.metrics["detection"]["false_events"] == 0
    assert any("do not fall at the steps" in w for w in shifted.metrics["warnings"])
    assert not any("do not fall" in w for w in plain.metrics["warnings"])  # must-differ
    # a third review: a load ramped into the first cortex has no step there, and its three
    # steps alone had been taken for the truth (the exit read as the canal, 2 false events)
    ramp = load_scenario("paper-torque", IDEAL + ["load.t=[0, 1, 1.03, 2, 2, 3, 3, 4, 4]"])
    out = tmp_path / "ramp"
    write_run(out, simulate(ramp), figure=False)
    ramped = observe_log(write_log(log_columns(out), tmp_path / "ramp.csv", "csv"), ramp)
    assert ramped.metrics["truth"].startswith("the scenario's tissue.t")
    assert _events_within(ramped.metrics)
    bare = {k: v for k, v in clock.items() if k not in ("T_L", "depth", "T_hat")}
    none = observe_log(write_log(bare, tmp_path / "bare.csv", "csv"), sc)
    assert none.metrics["detection"] is None and len(none.events) == 4
    assert any("holds none of the scenario's tissue.t" in w for w in none.metrics["warnings"])
