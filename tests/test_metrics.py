"""The best-alignment lag (the paper's Fig 5 figure) against a brute-force search, and its
edge cases."""

import numpy as np
import pytest

from drillsense.metrics import LAG_MAX_S, best_lag

DT = 1e-3
T = np.arange(0.0, 3.0, DT)


def truth_fn(t: np.ndarray) -> np.ndarray:
    """A smooth disturbance: a filtered step at 1 s and a slow sine."""
    step = np.where(t > 1.0, 1.0 - np.exp(-np.clip(t - 1.0, 0.0, None) / 0.05), 0.0)
    return step + 0.3 * np.sin(2.0 * np.pi * 1.3 * t)


def brute_force_lag(x: np.ndarray, t_from: float) -> float:
    """The shift minimising the same cost, searched on a 10 us grid with the truth evaluated
    exactly (no FFT, no parabola)."""
    keep = T >= t_from - 0.5 * DT
    taus = np.arange(0.0, LAG_MAX_S, 1e-5)
    costs = [np.mean((x[keep] - truth_fn(T[keep] - tau)) ** 2) for tau in taus]
    return float(taus[int(np.argmin(costs))])


@pytest.mark.parametrize("tau", [0.0123, 0.1234, 0.3001])
def test_best_lag_matches_a_brute_force_search(tau):
    x = truth_fn(T - tau)
    lag = best_lag(T, x, truth_fn(T), LAG_MAX_S)
    assert lag == pytest.approx(brute_force_lag(x, LAG_MAX_S), abs=5e-5)
    assert lag == pytest.approx(tau, abs=5e-5)


def test_best_lag_is_none_where_no_lag_is_measured():
    x = truth_fn(T - 0.1)
    assert best_lag(T[:1], x[:1], truth_fn(T[:1]), 0.0) is None  # one sample
    assert best_lag(T, x, truth_fn(T), T[-5]) is None  # fewer than 10 samples
    assert best_lag(T, x, np.ones_like(T), LAG_MAX_S) is None  # a truth that never changes
    bad = x.copy()
    bad[2000] = np.nan
    assert best_lag(T, bad, truth_fn(T), LAG_MAX_S) is None
    # a lag beyond the search: the best shift is its limit, which is not a measured lag
    assert best_lag(T, truth_fn(T - 0.7), truth_fn(T), LAG_MAX_S) is None


def test_the_linear_column_cache_is_keyed_by_the_source(monkeypatch, paper_torque):
    """A cached linear-loop figure is not reused after the code that computed it changed,
    even in a cache folder the user chose (which is not keyed by the source)."""
    from drillsense import _cache, linear_column

    jobs = {"torque": {"scenario": paper_torque.scenario}}
    before = linear_column.key_of(jobs)
    assert linear_column.key_of(jobs) == before
    monkeypatch.setattr(_cache, "source_key", lambda root: "another source")
    assert linear_column.key_of(jobs) != before
