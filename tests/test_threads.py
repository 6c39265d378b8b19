"""What runs side by side in threads: BLAS held to one thread there, restored after; and the
benchmark's interleaved rounds."""

import scipy.linalg  # noqa: F401 - its OpenBLAS loaded, as in a run
from threadpoolctl import threadpool_info

from drillsense._blas import one_blas_thread
from drillsense.bench.run import _interleaved, _scaling


def _blas_threads() -> list[int]:
    return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]


def test_one_blas_thread_inside_and_as_before_after():
    before = _blas_threads()
    assert before, "no BLAS library found: the limit would reach nothing"
    with one_blas_thread():
        assert _blas_threads() == [1] * len(before)
    assert _blas_threads() == before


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
