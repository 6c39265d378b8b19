"""What runs side by side in threads holds BLAS to one thread, and gives it back after; the
benchmark's interleaved rounds."""

import threading

import pytest
import scipy.linalg  # noqa: F401 - its OpenBLAS loaded, so that the tests start from two threads
from threadpoolctl import threadpool_info, threadpool_limits

import drillsense.campaign.executors as executors
import drillsense.simulation as simulation
from drillsense import load_scenario
from drillsense._blas import one_blas_thread
from drillsense.bench.run import _interleaved, _scaling
from drillsense.campaign import load_spec


def _blas_threads() -> list[int]:
    return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]


@pytest.fixture
def two_blas_threads():
    """BLAS on two threads to start from, on any machine: a cap to one must show."""
    assert _blas_threads(), "no BLAS library loaded: the cap would reach nothing"
    with threadpool_limits(limits=2, user_api="blas"):
        yield


def test_nested_blocks_keep_the_cap_until_the_last_closes(two_blas_threads):
    with one_blas_thread():
        with one_blas_thread():
            assert set(_blas_threads()) == {1}
        assert set(_blas_threads()) == {1}
    assert set(_blas_threads()) == {2}


def test_blocks_overlapping_across_threads_keep_the_cap_until_the_last_closes(two_blas_threads):
    """A opens, B opens, A closes (and its thread ends), B closes: one thread inside B after A
    left, two after B; then a block in yet another thread caps too."""
    a_in, b_in, a_out = threading.Event(), threading.Event(), threading.Event()
    seen: dict[str, list[int]] = {}

    def a():
        with one_blas_thread():
            a_in.set()
            b_in.wait(10)
        a_out.set()

    def b():
        a_in.wait(10)
        with one_blas_thread():
            b_in.set()
            a_out.wait(10)
            seen["b alone"] = _blas_threads()

    def c():
        with one_blas_thread():
            seen["c"] = _blas_threads()

    threads = [threading.Thread(target=f) for f in (a, b)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(10)
    seen["after"] = _blas_threads()
    third = threading.Thread(target=c)
    third.start()
    third.join(10)
    assert set(seen["b alone"]) == {1} and set(seen["c"]) == {1}, seen
    assert set(seen["after"]) == {2} and set(_blas_threads()) == {2}, seen


def test_simulate_many_and_the_local_campaign_hold_blas_to_one_thread(
    two_blas_threads, monkeypatch, tmp_path
):
    seen: list[list[int]] = []
    monkeypatch.setattr(simulation, "simulate", lambda *a, **k: seen.append(_blas_threads()))
    sc = load_scenario("paper-torque", ["sim.t_end=0.001"])
    simulation.simulate_many([sc, sc], workers=2)
    monkeypatch.setattr(executors, "run_batch", lambda spec, ks: seen.append(_blas_threads()) or [])
    executors.run_campaign(load_spec("femur-variability"), tmp_path / "c", 2, batch=1, threads=2)
    assert len(seen) == 4 and all(set(s) == {1} for s in seen), seen
    assert set(_blas_threads()) == {2}


def test_interleaved_rounds_alternate_and_ratio_is_per_round():
    order: list[str] = []

    def case(name: str, wall: list[float]):
        return lambda: (order.append(name), wall.pop(0))[1]

    walls = _interleaved({"a": case("a", [2.0, 4.0, 2.0]), "b": case("b", [1.0, 1.0, 4.0])}, 3)
    assert order == ["a", "b", "b", "a", "a", "b"]  # a spell at a round's end falls on both
    assert walls == {"a": [2.0, 4.0, 2.0], "b": [1.0, 1.0, 4.0]}
    out: dict = {}
    _scaling(out, "x", walls["a"], walls["b"])
    assert out["x"] == 2.0 and out["x_range"] == [0.5, 4.0]  # the median of 2, 4 and 0.5
    assert out["x_rounds"] == [[2.0, 1.0], [4.0, 1.0], [2.0, 4.0]]
