"""The benchmark behind ``drillsense bench``: every figure measured side by side in one run.

Speeds are ratios taken in the same process (the machines are noisy); each timing is the best
of a few repeats after the JIT warm-up.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..io.toml_text import load_scenario
from ..scenario import Scenario
from ..simulation import n_steps_of, simulate, simulate_many
from .scipy_reference import simulate_scipy, simulate_scipy_continuous

TOLERANCES = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8)
Say = Callable[[str], None]


def _best(fn: Callable[[], object], repeat: int) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def _errors(run: dict, ref: dict) -> dict[str, float]:
    """Normalised RMS error against the fine reference on omega, the currents and T_hat."""

    def nrms(name: str) -> float:
        a, b = np.asarray(run[name]), np.asarray(ref[name])
        n = min(len(a), len(b))
        return float(np.sqrt(np.mean((a[:n] - b[:n]) ** 2)) / np.sqrt(np.mean(b[:n] ** 2)))

    return {
        "omega": nrms("omega"),
        "currents": max(nrms("i_a"), nrms("i_b"), nrms("i_c")),
        "T_hat": nrms("T_hat"),
    }


def _as_accurate(err: dict, target: dict) -> bool:
    return all(err[k] <= target[k] for k in target)


def kernel_speed(repeat: int, say: Say) -> dict:
    out = {}
    for dt, tag in ((1e-5, "10us"), (1e-6, "1us")):
        sc = load_scenario("paper-torque", [f"sim.dt={dt}"])
        simulate(sc, metrics=False)
        wall, _ = _best(lambda sc=sc: simulate(sc, metrics=False), repeat)
        out[f"kernel_steps_per_s_dt{tag}"] = n_steps_of(sc) / wall
        out[f"kernel_wall_s_dt{tag}"] = wall
        out[f"kernel_realtime_factor_dt{tag}"] = sc.sim.t_end / wall
        say(f"kernel dt={dt:g}: {wall:.3f} s for {sc.sim.t_end:g} s")
    return out


KERNEL_STEPS = (1e-5, 2.5e-5, 5e-5)


def versus_scipy(t_end: float, repeat: int, say: Say) -> dict:
    """Kernel against solve_ivp at matched accuracy, for continuous and discrete control.

    Both are measured against a fine reference (the kernel at 1 us). For each kernel step in
    KERNEL_STEPS, scipy's tolerance is the loosest that is at least as accurate on omega, the
    phase currents and T_hat; the headline ratio is the best over those steps.
    """
    out: dict = {"scipy_t_end_s": t_end}
    variants = {
        "continuous": (
            lambda dt: [f"sim.dt={dt}", f"drive.control_hz={1 / dt:g}"],
            simulate_scipy_continuous,
        ),
        "discrete": (lambda dt: [f"sim.dt={dt}"], simulate_scipy),
    }
    base = ["sim.t_end=" + repr(t_end)]
    for name, (sets, scipy_fn) in variants.items():
        ref = simulate(load_scenario("paper-torque", base + sets(1e-6)), metrics=False).data
        kernels = []
        for dt in KERNEL_STEPS:
            sc = load_scenario("paper-torque", base + sets(dt))
            simulate(sc, metrics=False)
            wall, res = _best(lambda sc=sc: simulate(sc, metrics=False), repeat)
            kernels.append({"dt": dt, "wall_s": wall, "errors": _errors(res.data, ref)})
            say(f"{name}: kernel dt={dt:g} {wall:.4f} s, errors {kernels[-1]['errors']}")
        tightest = {k: min(c["errors"][k] for c in kernels) for k in kernels[0]["errors"]}
        sc = load_scenario("paper-torque", base + sets(KERNEL_STEPS[0]))
        tried = []
        for rtol in TOLERANCES:
            t0 = time.perf_counter()
            res_s = scipy_fn(sc, rtol)
            wall_s = time.perf_counter() - t0
            tried.append(
                {
                    "rtol": rtol,
                    "wall_s": wall_s,
                    "errors": _errors(res_s, ref),
                    "nfev": res_s["nfev"],
                }
            )
            say(f"{name}: scipy rtol={rtol:g} {wall_s:.2f} s, errors {tried[-1]['errors']}")
            if _as_accurate(tried[-1]["errors"], tightest):
                break
        for c in kernels:
            match = next((x for x in tried if _as_accurate(x["errors"], c["errors"])), None)
            c["scipy_rtol"] = None if match is None else match["rtol"]
            c["ratio"] = None if match is None else match["wall_s"] / c["wall_s"]
        best = max(
            (c for c in kernels if c["ratio"] is not None), key=lambda c: c["ratio"], default=None
        )
        out[f"scipy_{name}"] = {"kernels": kernels, "tried": tried}
        if best is not None:
            out[f"ratio_vs_scipy_{name}"] = best["ratio"]
            out[f"scipy_{name}_rtol"] = best["scipy_rtol"]
            out[f"scipy_{name}_kernel_dt_s"] = best["dt"]
    out["ratio_vs_scipy"] = out.get("ratio_vs_scipy_continuous")
    return out


def batch(n: int, t_end: float, say: Say) -> dict:
    base = load_scenario("paper-torque", [f"sim.t_end={t_end}", "sim.dt=1e-6"])
    scenarios: list[Scenario] = []
    for k in range(n):
        amp = 1.0 + 0.25 * k
        scenarios.append(
            base.replace(
                observer__kp=0.006 + 0.0005 * k,
                motor__J=7e-4 + 2e-5 * k,
                load__value=[0.0, 0.0, amp, amp, 0.0, 0.0, amp, amp, 0.0],
            )
        )
    steps = sum(n_steps_of(sc) for sc in scenarios)
    simulate_many(scenarios[:2], workers=2, metrics=False)
    t1, _ = _best(lambda: simulate_many(scenarios, workers=1, metrics=False), 2)
    cores = os.cpu_count() or 1
    tn, _ = _best(lambda: simulate_many(scenarios, workers=cores, metrics=False), 2)
    say(f"batch of {n}: 1 core {t1:.3f} s, {cores} cores {tn:.3f} s")
    return {
        "batch_runs": n,
        "batch_cores": cores,
        "batch_steps_per_s": steps / tn,
        "batch_steps_per_s_one_core": steps / t1,
        "batch_scaling": t1 / tn,
    }


# VmHWM (the peak RSS of this process's own memory), not ru_maxrss: the latter keeps the
# parent's peak across fork and exec, so it would measure the benchmark, not the run
_MEM_SCRIPT = """
import sys
from drillsense import load_scenario, simulate
sc = load_scenario("paper-torque", sys.argv[1:])
simulate(sc, metrics=False)
for line in open("/proc/self/status"):
    if line.startswith("VmHWM:"):
        print(float(line.split()[1]) / 1024.0)
"""


def memory(say: Say) -> dict:
    def rss(sets: list[str]) -> float:
        cmd = [sys.executable, "-c", _MEM_SCRIPT, *sets]
        out = subprocess.run(cmd, capture_output=True, text=True, check=True)
        return float(out.stdout.strip().splitlines()[-1])

    rss(["sim.t_end=0.01"])  # fills the JIT cache, so compilation is not counted
    peak = rss(["sim.dt=1e-6"])
    idle = rss(["sim.t_end=0.01"])
    sc = load_scenario("paper-torque", ["sim.dt=1e-6"])
    simulate(sc, metrics=False)
    tracemalloc.start()
    simulate(sc, metrics=False)
    traced = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    say(
        f"memory: peak RSS {peak:.0f} MB (imports and JIT alone {idle:.0f} MB), run {traced:.1f} MB"
    )
    return {"peak_mem_mb": peak, "peak_mem_imports_mb": idle, "run_alloc_mb": traced}


def growth(repeat: int, say: Say) -> dict:
    out = {}
    rates = []
    mem = []
    for t_end in (1, 5, 25):
        sc = load_scenario("paper-torque", [f"sim.t_end={t_end}"])
        simulate(sc, metrics=False)
        wall, res = _best(lambda sc=sc: simulate(sc, metrics=False), repeat)
        rate = n_steps_of(sc) / wall
        rates.append(rate)
        out[f"steps_per_s_t{t_end}s"] = rate
        tracemalloc.start()
        simulate(sc, metrics=False)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        mem.append((len(res["t"]), peak))
        out[f"run_alloc_mb_t{t_end}s"] = peak / 2**20
    out["growth_spread_pct"] = 100.0 * (max(rates) / min(rates) - 1.0)
    (n1, m1), (n3, m3) = mem[0], mem[-1]
    out["bytes_per_logged_sample"] = (m3 - m1) / (n3 - n1)
    say(
        f"growth: {[f'{r / 1e6:.1f}' for r in rates]} M steps/s, "
        f"{out['bytes_per_logged_sample']:.0f} B/sample"
    )
    return out


def startup(say: Say) -> dict:
    exe = Path(sys.executable).with_name("drillsense")
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as out:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        walls = []
        for _ in range(2):
            t0 = time.perf_counter()
            subprocess.run(
                [str(exe), "reproduce", "--out", out], env=env, check=True, capture_output=True
            )
            walls.append(time.perf_counter() - t0)
    say(f"reproduce: cold {walls[0]:.1f} s, warm {walls[1]:.1f} s")
    return {"reproduce_cold_s": walls[0], "reproduce_warm_s": walls[1]}


def run_bench(quick: bool = False, say: Say = lambda s: None) -> dict:
    """All figures of the benchmark; ``quick`` shortens the scipy runs and the batch."""
    repeat = 2 if quick else 3
    results: dict = {"quick": quick, "machine": machine()}
    results.update(kernel_speed(repeat, say))
    results.update(versus_scipy(1.5 if quick else 5.0, repeat, say))
    results.update(batch(4 if quick else 8, 2.0 if quick else 5.0, say))  # at 1 us
    results.update(memory(say))
    results.update(growth(repeat, say))
    results.update(startup(say))
    return results


def machine() -> str:
    name = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                name = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{name}, {os.cpu_count()} cores"


TARGETS = [
    (
        "kernel_steps_per_s_dt1us",
        "kernel, paper-torque 5 s at 1 us",
        "M steps/s",
        1e-6,
        ">= 10",
        lambda v: v >= 10e6,
    ),
    ("kernel_steps_per_s_dt10us", "kernel, paper-torque 5 s at 10 us", "M steps/s", 1e-6, "", None),
    ("kernel_realtime_factor_dt1us", "real-time factor at 1 us", "x", 1.0, "", None),
    ("kernel_realtime_factor_dt10us", "real-time factor at 10 us", "x", 1.0, "", None),
    (
        "ratio_vs_scipy_continuous",
        "vs solve_ivp, continuous control",
        "x faster",
        1.0,
        ">= 100",
        lambda v: v >= 100,
    ),
    (
        "ratio_vs_scipy_discrete",
        "vs solve_ivp, 20 kHz control",
        "x faster",
        1.0,
        ">= 100",
        lambda v: v >= 100,
    ),
    ("batch_scaling", "batch scaling over one core", "x", 1.0, ">= 1.8", lambda v: v >= 1.8),
    ("batch_steps_per_s", "batch, aggregate", "M steps/s", 1e-6, "", None),
    (
        "peak_mem_mb",
        "peak memory, 5 s at 1 us (process RSS)",
        "MB",
        1.0,
        "< 200",
        lambda v: v < 200,
    ),
    ("run_alloc_mb", "allocated by that run", "MB", 1.0, "", None),
    ("steps_per_s_t1s", "t_end = 1 s (10 us)", "M steps/s", 1e-6, "", None),
    ("steps_per_s_t5s", "t_end = 5 s (10 us)", "M steps/s", 1e-6, "", None),
    ("steps_per_s_t25s", "t_end = 25 s (10 us)", "M steps/s", 1e-6, "", None),
    ("growth_spread_pct", "spread of steps/s, 1-25 s", "%", 1.0, "<= 10", lambda v: v <= 10),
    ("bytes_per_logged_sample", "memory per logged sample", "B", 1.0, "", None),
    ("reproduce_cold_s", "drillsense reproduce, empty cache", "s", 1.0, "< 20", lambda v: v < 20),
    ("reproduce_warm_s", "drillsense reproduce, filled cache", "s", 1.0, "< 3", lambda v: v < 3),
]
