"""The benchmark behind ``drillsense bench``: every figure measured side by side in one run.

Accuracy is scored against an independent reference, the scipy model integrated by DOP853 at
rtol 1e-10, never against the kernel itself. Speeds are the best of a few repeats after the
JIT warm-up (the machines are noisy: the best is the run least disturbed); the command line's
own costs are medians of five, as a user meets them. A ratio of two sides (two workers over
one, the spread over durations) is timed in interleaved rounds, both sides back to back in
each, so that a slow spell of the machine weighs on both: one round's ratio is one sample,
and the median and range over the rounds are reported.
"""

from __future__ import annotations

import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Callable
from contextlib import ExitStack
from pathlib import Path

import numpy as np

from ..io.toml_text import load_scenario
from ..logformat import hall_table
from ..scenario import Scenario
from ..simulation import n_steps_of, simulate, simulate_many
from .scipy_reference import simulate_scipy, simulate_scipy_continuous

Say = Callable[[str], None]
SIGNALS = ("omega", "currents", "T_hat")
SCIPY_METHODS = ("RK45", "DOP853", "LSODA")
KERNEL_STEPS = (1e-6, 2e-6, 5e-6, 1e-5, 2e-5, 2.5e-5, 4e-5, 5e-5)
REFERENCE = {"method": "DOP853", "rtol": 1e-10}


def _best(fn: Callable[[], object], repeat: int) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def _interleaved(cases: dict[str, Callable[[], float]], rounds: int) -> dict[str, list[float]]:
    """Each case's wall time (what its callable returns) in each of ``rounds`` rounds: the
    cases back to back within a round, in reverse order every other round, so that a slow
    spell of the machine falls on both sides of a ratio alike."""
    out: dict[str, list[float]] = {name: [] for name in cases}
    for r in range(rounds):
        for name in list(cases)[:: 1 if r % 2 == 0 else -1]:
            out[name].append(cases[name]())
    return out


def _scaling(out: dict, key: str, slow: list[float], fast: list[float]) -> None:
    """The ratio of two interleaved sides, round by round: its median, its range, and each
    round's two values as divided (the slower side's wall time first; for the machine's own
    scaling, twice one process's wall against the two processes')."""
    ratios = [a / b for a, b in zip(slow, fast, strict=True)]
    out[key] = statistics.median(ratios)
    out[f"{key}_range"] = [min(ratios), max(ratios)]
    out[f"{key}_rounds"] = [[a, b] for a, b in zip(slow, fast, strict=True)]


def errors(run: dict, ref: dict) -> dict[str, float]:
    """Normalised RMS errors against the reference on the log: omega, the worst phase current
    and T_hat, each over its own RMS, and omega's also over its deviation from its mean."""

    def nrms(name: str, centred: bool = False) -> float:
        a, b = np.asarray(run[name]), np.asarray(ref[name])
        n = min(len(a), len(b))
        scale = b[:n] - (np.mean(b[:n]) if centred else 0.0)
        return float(np.sqrt(np.mean((a[:n] - b[:n]) ** 2)) / np.sqrt(np.mean(scale**2)))

    return {
        "omega": nrms("omega"),
        "omega_vs_deviation": nrms("omega", centred=True),
        "currents": max(nrms("i_a"), nrms("i_b"), nrms("i_c")),
        "T_hat": nrms("T_hat"),
    }


def _no_worse(err: dict, than: dict) -> bool:
    return all(err[k] <= than[k] for k in SIGNALS)


def kernel_speed(t_end: float, repeat: int, say: Say) -> dict:
    """The full model (observer, detector, logging) on paper-torque at 1 us and at the default
    step: ns per step, steps/s and the real-time factor."""
    out = {}
    default_dt = load_scenario("paper-torque").sim.dt
    for dt, tag in ((1e-6, "1us"), (default_dt, "default")):
        sc = load_scenario("paper-torque", [f"sim.dt={dt}", f"sim.t_end={t_end}"])
        simulate(sc, metrics=False)
        wall, _ = _best(lambda sc=sc: simulate(sc, metrics=False), repeat)
        n = n_steps_of(sc)
        out[f"kernel_ns_per_step_{tag}"] = 1e9 * wall / n
        out[f"kernel_steps_per_s_{tag}"] = n / wall
        out[f"kernel_realtime_factor_{tag}"] = t_end / wall
        say(f"kernel at {dt * 1e6:g} us: {1e9 * wall / n:.1f} ns/step")
    out["default_dt_s"] = default_dt
    return out


def step_order(say: Say) -> dict:
    """The observed order of the step on paper-torque (1.5 s, 20 kHz control): the error
    between steps h and h/2 against that between h/2 and h/4, for h = 50 us."""
    hs = (5e-5, 2.5e-5, 1.25e-5)
    runs = [
        simulate(load_scenario("paper-torque", ["sim.t_end=1.5", f"sim.dt={h}"]), metrics=False)
        for h in hs
    ]
    e1, e2 = errors(runs[0].data, runs[1].data), errors(runs[1].data, runs[2].data)
    order = {k: float(np.log2(e1[k] / e2[k])) for k in SIGNALS}
    say(f"order of the step: {order}")
    return {"step_order": order, "step_order_min": min(order.values())}


def _kernel_ladder(base: list[str], ref: dict, repeat: int, say: Say, tag: str) -> list[dict]:
    rows = []
    for dt in KERNEL_STEPS:
        sc = load_scenario("paper-torque", base + [f"sim.dt={dt}"])
        simulate(sc, metrics=False)
        wall, res = _best(lambda sc=sc: simulate(sc, metrics=False), repeat)
        rows.append({"dt": dt, "wall_s": wall, "errors": errors(res.data, ref)})
        say(f"{tag}: kernel at {dt * 1e6:g} us, {wall:.4f} s")
    return rows


def _matched(kernels: list[dict], target: dict) -> dict | None:
    """The kernel at the largest step that is no less accurate than ``target`` on all three
    signals, with its speed ratio over the target's wall time."""
    ok = [k for k in kernels if _no_worse(k["errors"], target["errors"])]
    if not ok:
        return None
    k = max(ok, key=lambda r: r["dt"])
    return {
        "kernel_dt_s": k["dt"],
        "kernel_wall_s": k["wall_s"],
        "kernel_errors": k["errors"],
        "scipy_method": target["method"],
        "scipy_rtol": target["rtol"],
        "scipy_wall_s": target["wall_s"],
        "scipy_errors": target["errors"],
        "ratio": target["wall_s"] / k["wall_s"],
    }


def versus_scipy_continuous(t_end: float, repeat: int, say: Say) -> dict:
    """The kernel (continuous control) against solve_ivp on the same model, both scored
    against DOP853 at rtol 1e-10; the headline is the kernel at the largest step that is as
    accurate as scipy's fastest method at rtol 1e-6, on all three signals."""
    base = [f"sim.t_end={t_end}", "drive.control=continuous"]
    sc = load_scenario("paper-torque", base)
    t0 = time.perf_counter()
    ref = simulate_scipy_continuous(sc, REFERENCE["rtol"], method=REFERENCE["method"])
    say(f"reference (DOP853 rtol 1e-10): {time.perf_counter() - t0:.1f} s")
    scipy_rows = []
    for method, rtol in [(m, 1e-6) for m in SCIPY_METHODS] + [("RK45", 1e-4), ("RK45", 1e-8)]:
        wall, res = _best(lambda m=method, r=rtol: simulate_scipy_continuous(sc, r, method=m), 1)
        scipy_rows.append({"method": method, "rtol": rtol, "wall_s": wall, "nfev": res["nfev"],
                           "errors": errors(res, ref)})  # fmt: skip
        say(f"solve_ivp {method} rtol {rtol:g}: {wall:.2f} s")
    kernels = _kernel_ladder(base, ref, repeat, say, "continuous")
    at_1e6 = [r for r in scipy_rows if r["rtol"] == 1e-6]
    fastest = min(at_1e6, key=lambda r: r["wall_s"])
    rk45 = next(r for r in at_1e6 if r["method"] == "RK45")
    matched = _matched(kernels, fastest)
    return {
        "scipy_t_end_s": t_end,
        "continuous": {"reference": REFERENCE, "scipy": scipy_rows, "kernels": kernels},
        "scipy_matched": matched,
        "ratio_scipy_matched": None if matched is None else matched["ratio"],
        "rk45_matched": _matched(kernels, rk45),
    }


def versus_scipy_discrete(t_end: float, repeat: int, say: Say) -> dict:
    """The built-in 20 kHz discrete control: scipy must restart at every control sample, so
    its time is its per-call overhead, whatever the tolerance."""
    base = [f"sim.t_end={t_end}"]
    sc = load_scenario("paper-torque", base)
    ref = simulate_scipy(sc, REFERENCE["rtol"], method=REFERENCE["method"])
    wall, res = _best(lambda: simulate_scipy(sc, 1e-6), 1)
    scipy_row = {"method": "RK45", "rtol": 1e-6, "wall_s": wall, "errors": errors(res, ref)}
    say(f"discrete: solve_ivp RK45 rtol 1e-6 {wall:.2f} s")
    kernels = []
    for dt in (5e-5, 1e-5, 1e-6):
        ks = load_scenario("paper-torque", base + [f"sim.dt={dt}"])
        simulate(ks, metrics=False)
        kw, kr = _best(lambda ks=ks: simulate(ks, metrics=False), repeat)
        kernels.append({"dt": dt, "wall_s": kw, "errors": errors(kr.data, ref),
                        "ratio": wall / kw})  # fmt: skip
    return {"discrete": {"t_end_s": t_end, "scipy": scipy_row, "kernels": kernels},
            "ratio_discrete_overhead": kernels[0]["ratio"]}  # fmt: skip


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

    peak = rss(["sim.dt=1e-6"])
    idle = rss(["sim.t_end=0.01"])
    sc = load_scenario("paper-torque", ["sim.dt=1e-6"])
    simulate(sc, metrics=False)
    tracemalloc.start()
    simulate(sc, metrics=False)
    traced = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    say(f"memory: {peak:.0f} MB for 5 s at 1 us ({idle:.0f} MB for 0.01 s)")
    return {"peak_mem_mb": peak, "peak_mem_imports_mb": idle, "run_alloc_mb": traced}


def growth(rounds: int, say: Say) -> dict:
    """Steps/s from 1 to 25 s of simulated time (at 10 us): the cost per step stays flat. In
    each round every duration runs 25 s of simulated time in all (25 runs of 1 s, 5 of 5 s,
    one of 25 s), the three in turn, so that each meets the machine's spells over the same
    wall time; each one's best round counts."""
    scs = {t: load_scenario("paper-torque", [f"sim.t_end={t}", "sim.dt=1e-5"]) for t in (1, 5, 25)}
    for sc in scs.values():
        simulate(sc, metrics=False)

    def block(t_end: int) -> Callable[[], float]:
        def once() -> float:
            t0 = time.perf_counter()
            for _ in range(25 // t_end):
                simulate(scs[t_end], metrics=False)
            return (time.perf_counter() - t0) / (25 // t_end)

        return once

    walls = _interleaved({str(t): block(t) for t in scs}, rounds)
    rates = {t: n_steps_of(scs[t]) / min(walls[str(t)]) for t in scs}
    spread = 100.0 * (max(rates.values()) / min(rates.values()) - 1.0)
    say(f"growth: spread {spread:.1f} %")
    return {**{f"steps_per_s_t{k}s": v for k, v in rates.items()}, "growth_spread_pct": spread}


def _timed(cmd: list[str], env: dict) -> tuple[float, float | None]:
    """Wall time and peak RSS (MB) of a command. The peak comes from GNU time, whose own small
    process forks the command: ru_maxrss from this large one would carry its own peak over."""
    gnu_time = shutil.which("time") or ("/usr/bin/time" if Path("/usr/bin/time").exists() else None)
    with tempfile.NamedTemporaryFile("r") as rep:
        full = [gnu_time, "-f", "%M", "-o", rep.name, *cmd] if gnu_time else cmd
        t0 = time.perf_counter()
        subprocess.run(full, env=env, check=True, capture_output=True)
        wall = time.perf_counter() - t0
        text = rep.read().strip().splitlines() if gnu_time else []
    return wall, (float(text[-1]) / 1024.0 if text else None)


def command_line(say: Say, n: int = 5, cold: bool = True) -> dict:
    """The command line as a user meets it, warm (numba's cache filled): medians of n."""
    exe = str(Path(sys.executable).with_name("drillsense"))
    env = dict(os.environ)
    out: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        cases = {
            "help": [exe, "--help"],
            "run": [exe, "run", "paper-torque", "--no-figure", "--out", f"{tmp}/run"],
            "reproduce": [exe, "reproduce", "--out", f"{tmp}/rep"],
        }
        for name, cmd in cases.items():
            subprocess.run(cmd, env=env, check=True, capture_output=True)  # warm
            samples = [_timed(cmd, env) for _ in range(n)]
            out[f"cli_{name}_s"] = statistics.median(s[0] for s in samples)
            peaks = [s[1] for s in samples if s[1] is not None]
            out[f"cli_{name}_peak_mb"] = statistics.median(peaks) if peaks else None
            say(f"drillsense {name}: {out[f'cli_{name}_s']:.2f} s")
        if cold:  # an empty numba cache: every kernel compiled
            with tempfile.TemporaryDirectory() as cache:
                cold_env = dict(env, NUMBA_CACHE_DIR=cache)
                out["cli_reproduce_cold_s"] = _timed(cases["reproduce"], cold_env)[0]
    # the library path beside it: the same run in this warm process
    sc = load_scenario("paper-torque")
    simulate(sc)
    out["library_run_s"], _ = _best(lambda: simulate(sc), 5)
    return out


def streaming(n: int, say: Say) -> dict:
    """The streaming observer's cost per sample: compiled over a log, and called from plain
    Python one sample at a time, on femur-human-robot's Kalman filter and detector."""
    from ..streaming import StreamingObserver

    sc = load_scenario("femur-human-robot")
    t = np.arange(n) * sc.control_dt
    theta = 1005.0 * t
    i_a, i_b = 0.3 * np.sin(theta), 0.3 * np.cos(theta)
    StreamingObserver(sc).run(t[:10], i_a[:10], i_b[:10], theta[:10])  # compile
    wall, _ = _best(lambda: StreamingObserver(sc).run(t, i_a, i_b, theta), 3)
    obs = StreamingObserver(sc)
    obs.update(t[0], i_a[0], i_b[0], theta[0])  # compiled (or loaded) before it is timed
    m = min(n, 20000)
    t0 = time.perf_counter()
    for k in range(1, m):
        obs.update(t[k], i_a[k], i_b[k], theta[k])
    py = (time.perf_counter() - t0) / (m - 1)
    # the same rotor through its hall states, as a hall drive gives them
    code_of = {sector: code for code, sector in hall_table().items()}
    pp = sc.motor.pole_pairs
    codes = [code_of[int(x)] for x in np.floor(pp * theta[:m] / (np.pi / 3.0)) % 6]
    halls = [((c >> 2) & 1, (c >> 1) & 1, c & 1) for c in codes]
    sch = sc.replace(log__position="hall")
    obs = StreamingObserver(sch)
    obs.update(t[0], i_a[0], i_b[0], hall=halls[0])
    t0 = time.perf_counter()
    for k in range(1, m):
        obs.update(t[k], i_a[k], i_b[k], hall=halls[k])
    hall_py = (time.perf_counter() - t0) / (m - 1)
    out = {"stream_compiled_us": 1e6 * wall / n, "stream_python_us": 1e6 * py,
           "stream_hall_python_us": 1e6 * hall_py}  # fmt: skip
    say(f"streaming observer: {out['stream_compiled_us']:.3f} us compiled, "
        f"{out['stream_python_us']:.2f} us from Python, "
        f"{out['stream_hall_python_us']:.2f} us from hall states")  # fmt: skip
    return out


def campaign_throughput(n: int, rounds: int, say: Say) -> dict:
    """Runs per second of the built-in femur-variability campaign (its first n runs): on 1
    and on every local core (threads), and on Dask LocalClusters of 1 and 2 workers, both
    started first (their start timed apart), each worker warmed by a run, and kept alive.
    The two sides of each ratio are timed in interleaved rounds; the rates are medians."""
    from ..campaign import load_spec, run_batch, run_campaign
    from ..campaign.executors import local_cluster

    spec = load_spec("femur-variability")
    cores = os.cpu_count() or 1
    run_batch(spec, [0])  # compile
    out: dict = {"campaign_runs": n}
    with tempfile.TemporaryDirectory() as tmp:
        folders = iter(range(2 * rounds))

        def local(threads: int) -> Callable[[], float]:
            def once() -> float:
                t0 = time.perf_counter()
                run_campaign(spec, Path(tmp) / str(next(folders)), n, threads=threads)
                return time.perf_counter() - t0

            return once

        walls = _interleaved({"1": local(1), "cores": local(cores)}, rounds)
    for name, w in walls.items():
        out[f"campaign_runs_per_s_{name}"] = statistics.median(n / x for x in w)
    _scaling(out, "campaign_threads_scaling", walls["1"], walls["cores"])
    try:
        from dask.distributed import Client, wait
    except ImportError:
        say("campaign on Dask: skipped (pip install 'drillsense[cluster]')")
        return out
    with ExitStack() as stack:
        clients = {}
        for workers in (1, 2):
            t0 = time.perf_counter()
            # the campaign's own cluster (no dashboard, no profiler); each its own ports
            cluster = stack.enter_context(local_cluster(workers))
            clients[workers] = stack.enter_context(Client(cluster))
            clients[workers].run(run_batch, spec, [0])  # on every worker: each compiles once
            out[f"campaign_dask_start_s_{workers}"] = time.perf_counter() - t0

        def on(workers: int) -> Callable[[], float]:
            client, size = clients[workers], max(1, n // (4 * workers))

            def once() -> float:
                t1 = time.perf_counter()
                wait([client.submit(run_batch, spec, list(range(k, min(n, k + size))),
                                    pure=False) for k in range(0, n, size)])  # fmt: skip
                return time.perf_counter() - t1

            return once

        dask = _interleaved({"1": on(1), "2": on(2)}, rounds)
    for name, w in dask.items():
        out[f"campaign_runs_per_s_dask_{name}"] = statistics.median(n / x for x in w)
    _scaling(out, "campaign_dask_scaling", dask["1"], dask["2"])
    say(f"campaign of {n} runs, {rounds} rounds: Dask 2 workers over 1 "
        f"{out['campaign_dask_scaling']:.2f}")  # fmt: skip
    return out


# one process of the machine's own scaling: loads the kernel, says so, waits for the word
_SCALING_SCRIPT = """
import sys, time
from drillsense._blas import one_blas_thread
from drillsense.campaign import load_spec, run_batch
spec = load_spec("femur-variability")
ks = [int(k) for k in sys.argv[1].split(",")]
run_batch(spec, [ks[0]])
print("ready", flush=True)
sys.stdin.readline()
t0 = time.perf_counter()
with one_blas_thread():  # as a Dask worker runs (OMP_NUM_THREADS=1) and the local threads
    run_batch(spec, ks)
print(time.perf_counter() - t0, flush=True)
"""


def machine_scaling(n: int, rounds: int, say: Say) -> dict:
    """The machine's own ceiling for a second core: the campaign's first n runs in two
    independent processes at once (no shared interpreter, no executor, no scheduler), their
    throughput over one such process alone. Both start on one word, after each has loaded
    the compiled kernel. One and two alternate over ``rounds`` rounds."""
    runs = ",".join(str(k) for k in range(n))

    def together(count: int) -> float:
        procs = [subprocess.Popen([sys.executable, "-c", _SCALING_SCRIPT, runs], text=True,
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE)
                 for _ in range(count)]  # fmt: skip
        for p in procs:
            assert p.stdout is not None and p.stdout.readline().strip() == "ready"
        for p in procs:
            assert p.stdin is not None
            p.stdin.write("go\n")
            p.stdin.flush()
        return max(float(p.communicate()[0]) for p in procs)

    walls = _interleaved({"1": lambda: together(1), "2": lambda: together(2)}, rounds)
    out = {"machine_runs_per_s_1": statistics.median(n / x for x in walls["1"]),
           "machine_runs_per_s_2": statistics.median(2 * n / x for x in walls["2"])}  # fmt: skip
    _scaling(out, "machine_scaling", [2 * x for x in walls["1"]], walls["2"])
    say(f"two independent processes of {n} runs: {out['machine_scaling']:.2f} times one")
    return out


def run_bench(quick: bool = False, say: Say = lambda s: None) -> dict:
    """All figures of the benchmark; ``quick`` shortens the runs (for the tests)."""
    repeat = 2 if quick else 5
    results: dict = {"quick": quick, "machine": machine()}
    results.update(kernel_speed(1.0 if quick else 5.0, repeat, say))
    results.update(step_order(say))
    # at least 1.5 s: the first load step, where T_hat moves, comes at 1 s
    results.update(versus_scipy_continuous(1.5 if quick else 5.0, repeat, say))
    results.update(versus_scipy_discrete(0.1 if quick else 1.0, repeat, say))
    results.update(batch(4 if quick else 8, 1.0 if quick else 5.0, say))
    results.update(memory(say))
    results.update(streaming(20000 if quick else 200000, say))
    # interleaved rounds: a ratio is taken within one round, and its range over them shown.
    # 48 runs, so that a round's last run, which one of two workers may run alone, weighs
    # little, as at the end of a campaign: the first 12 end on their longest, and gave Dask
    # 1.70 where the first 48 gave 1.89 (three rounds each, 24 December 2026)
    results.update(campaign_throughput(2 if quick else 48, 2 if quick else 3, say))
    results.update(machine_scaling(2 if quick else 6, 2 if quick else 4, say))
    results.update(growth(repeat, say) if not quick else {})
    results.update(command_line(say, n=2 if quick else 5, cold=not quick))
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


def _ratio(res: dict) -> float | None:
    return res.get("ratio_scipy_matched")


# (key, label, unit, scale, target text, check)
TARGETS = [
    ("kernel_steps_per_s_1us", "kernel, full model, at 1 us", "M steps/s", 1e-6, ">= 55",
     lambda v: v >= 55e6),
    ("kernel_ns_per_step_1us", "  per step", "ns", 1.0, "", None),
    ("kernel_steps_per_s_default", "kernel at the default step (50 us)", "M steps/s", 1e-6, "",
     None),
    ("kernel_realtime_factor_default", "  real-time factor", "x", 1.0, "", None),
    ("step_order_min", "order of the step (worst of omega, currents, T_hat)", "", 1.0, ">= 1.8",
     lambda v: v >= 1.8),
    ("ratio_scipy_matched", "vs solve_ivp's fastest at rtol 1e-6, as accurate", "x faster", 1.0,
     ">= 100", lambda v: v >= 100),
    ("ratio_discrete_overhead", "vs solve_ivp, 20 kHz control (its per-call overhead)", "x", 1.0,
     "", None),
    ("batch_scaling", "batch scaling over one core", "x", 1.0, ">= 1.8", lambda v: v >= 1.8),
    ("peak_mem_mb", "peak memory, library, 5 s at 1 us", "MB", 1.0, "< 200", lambda v: v < 200),
    ("growth_spread_pct", "spread of steps/s, 1-25 s", "%", 1.0, "<= 10", lambda v: v <= 10),
    ("stream_compiled_us", "streaming observer, compiled over a log (per sample)", "us", 1.0,
     "<= 1", lambda v: v <= 1.0),
    ("stream_python_us", "  called from Python (per sample; 10 kHz loop: 100 us)", "us", 1.0,
     "<= 10", lambda v: v <= 10.0),
    ("stream_hall_python_us", "  called from Python with hall states (per sample)", "us", 1.0,
     "<= 10", lambda v: v <= 10.0),
    ("campaign_runs_per_s_1", "campaign femur-variability, 1 thread", "runs/s", 1.0, "", None),
    ("campaign_runs_per_s_cores", "  every local core (1000 runs in 5 min)", "runs/s", 1.0,
     ">= 3.33", lambda v: v >= 1000 / 300),
    ("campaign_threads_scaling", "  every core over 1 thread", "x", 1.0, "", None),
    ("campaign_runs_per_s_dask_1", "  Dask LocalCluster, 1 worker", "runs/s", 1.0, "", None),
    ("campaign_runs_per_s_dask_2", "  Dask LocalCluster, 2 workers", "runs/s", 1.0, "", None),
    ("campaign_dask_scaling", "  2 workers over 1", "x", 1.0, ">= 1.8", lambda v: v >= 1.8),
    ("campaign_dask_start_s_2", "  the cluster's start, 2 workers (apart)", "s", 1.0, "", None),
    ("machine_scaling", "  the machine's own: 2 independent processes over 1", "x", 1.0, "",
     None),
    ("cli_help_s", "drillsense --help", "s", 1.0, "<= 0.15", lambda v: v <= 0.15),
    ("cli_run_s", "drillsense run paper-torque --no-figure", "s", 1.0, "<= 1.0",
     lambda v: v <= 1.0),
    ("cli_run_peak_mb", "  its peak memory", "MB", 1.0, "<= 170", lambda v: v <= 170),
    ("library_run_s", "  the same run from Python, warm", "s", 1.0, "", None),
    ("cli_reproduce_s", "drillsense reproduce", "s", 1.0, "<= 1.5", lambda v: v <= 1.5),
    ("cli_reproduce_cold_s", "drillsense reproduce, empty numba cache", "s", 1.0, "", None),
]  # fmt: skip
