"""The ``drillsense`` command line (typer + rich)."""

from __future__ import annotations

import dataclasses
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console

from .errors import DrillsenseError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    # plain help and usage errors: rich's help formatting costs a third of the start-up
    rich_markup_mode=None,
    help="Sensorless tissue sensing for orthopedic drills: simulate, observe, detect.",
)
# a log or a pipe gets a table wide enough to read; a terminal keeps its own width
out_console = Console(width=None if sys.stdout.isatty() else 150)
err_console = Console(stderr=True)

SetOpt = Annotated[
    list[str] | None,
    typer.Option("--set", help="Override one value: section.key=value (repeatable)."),
]
NoFigureOpt = Annotated[
    bool, typer.Option("--no-figure", help="Write no figure (and do not load matplotlib).")
]


def _fail(msg: str) -> None:
    from rich.markup import escape  # a message quotes user input: it is text, not markup

    err_console.print(f"[bold red]error:[/] {escape(msg)}", highlight=False, soft_wrap=True)
    raise typer.Exit(2)


def _guard(fn: Callable[[], Any]) -> Any:
    try:
        return fn()
    except DrillsenseError as exc:
        _fail(str(exc))


def _progress():
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    return Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.fields[sim]:.2f} s / {task.total:.2f} s simulated"),
        TimeElapsedColumn(),
        console=err_console,
        transient=True,
    )


def _run_with_progress(sc, bar):
    from .simulation import simulate

    task = bar.add_task(f"{sc.name}", total=sc.sim.t_end, sim=0.0)

    def tick(t: float, t_end: float) -> None:
        bar.update(task, completed=t, sim=t)

    return simulate(sc, progress=tick)


def _table(title: str, columns: tuple[str, ...], right: tuple[str, ...] = ()):
    from rich.table import Table  # the commands' output only

    t = Table(title=title)
    for col in columns:
        t.add_column(col, justify="right" if col in right else "left")
    return t


def _fmt(x: Any, digits: int = 1) -> str:
    if x is None:
        return "-"
    if isinstance(x, float):
        if abs(x) < 1 and x != 0:
            return f"{x:.3g}"
        return f"{x:.{digits}f}"
    return str(x)


def _import_figures() -> None:
    """The drawing process's start, while it waits for the runs: matplotlib, and one tiny
    figure drawn, which loads the fonts and the renderer (a first figure costs double)."""
    import io

    from .io.figures import warm_up

    warm_up(io.BytesIO())


@app.command()
def reproduce(
    out: Annotated[Path, typer.Option(help="Output folder.")] = Path("results"),
    no_figure: NoFigureOpt = False,
) -> None:
    """Run the paper's scenarios; write Figs 4-5, metrics.json, time series; print the table."""
    from .background import Background

    # first: a process that imports matplotlib while this one imports numba and simulates
    draw = None if no_figure else Background(preload=_import_figures)

    from .io.toml_text import load_scenario
    from .reproduce import reproduce as run_reproduce

    def job():
        try:
            with _progress() as bar:
                return run_reproduce(
                    out,
                    run=lambda name, sets: _run_with_progress(load_scenario(name, sets), bar),
                    figures=not no_figure,
                    draw=draw,
                )
        finally:
            if draw is not None:
                draw.close()

    table, files = _guard(job)
    t = _table(
        "The paper's figures beside drillsense",
        ("figure", "quantity", "paper", "drillsense", "linear loop", "reading"),
        right=("paper", "drillsense", "linear loop"),
    )
    for r in table:
        t.add_row(
            r["figure"],
            r["quantity"],
            _fmt(r["paper"]),
            _fmt(r["drillsense"]),
            _fmt(r["linear_loop"]),
            r["reading"],
        )
    out_console.print(t)
    out_console.print(f"wrote {len(files)} files to {out}/: " + ", ".join(f.name for f in files))


@app.command()
def run(
    scenario: Annotated[str, typer.Argument(help="A built-in scenario name or a TOML file.")],
    out: Annotated[Path, typer.Option(help="Output folder.")] = Path("results/run"),
    set_: SetOpt = None,
    no_figure: NoFigureOpt = False,
) -> None:
    """Simulate one scenario; write timeseries.csv, metrics.json, events.json and a figure."""
    from .io.output import write_run
    from .io.toml_text import load_scenario

    def job():
        sc = load_scenario(scenario, set_ or [])
        with _progress() as bar:
            res = _run_with_progress(sc, bar)
        return res, write_run(out, res, figure=not no_figure)

    res, files = _guard(job)
    s = res.metrics["summary"]
    drilling = res.scenario.drilling
    where = ("depth (mm)", "kind") if drilling else ("kind",)
    t = _table(f"{res.scenario.name}: events", ("true t (s)", *where, "detected t (s)",
               "latency (ms)", "latency (mm)" if drilling else "path (mm)"))  # fmt: skip
    for r in res.metrics["detection"]["transitions"]:
        t_true = "-" if r["t_true"] is None else f"{r['t_true']:.3f}"  # never reached
        t_ev = "-" if r["t_event"] is None else f"{r['t_event']:.4f}"
        path = "-" if r["path_mm"] is None else f"{r['path_mm']:.3f}"
        cells = (f"{r['depth_mm']:.2f}", r["kind"]) if drilling else (r["kind"],)
        t.add_row(t_true, *cells, t_ev, _fmt(r["latency_ms"]), path)
    out_console.print(t)
    m = _table("metrics", ("metric", "value"), right=("value",))
    for key, value in s.items():
        m.add_row(key, _fmt(value))
    m.add_row("energy balance residual", f"{res.metrics['energy']['residual_rel']:.2e}")
    out_console.print(m)
    out_console.print(f"wrote {', '.join(str(f) for f in files)}")


@app.command()
def bench(
    quick: Annotated[bool, typer.Option(help="Shorter scipy runs and batch.")] = False,
    json_file: Annotated[
        Path | None, typer.Option("--json", help="Write the figures as JSON.")
    ] = None,
) -> None:
    """Measure the kernel: speed, scipy at matched accuracy, batches, memory, start-up."""
    from .bench.run import TARGETS, run_bench
    from .io.output import write_json

    with err_console.status("benchmarking") as status:
        res = run_bench(quick, say=lambda msg: status.update(f"benchmarking: {msg}"))
    t = _table(f"drillsense bench ({res['machine']})", ("figure", "value", "unit", "target",
               "met"), right=("value", "target"))  # fmt: skip
    for key, label, unit, scale, target, ok in TARGETS:
        value = res.get(key)
        shown = "-" if value is None else f"{value * scale:.3g}"
        met = "" if ok is None or value is None else ("yes" if ok(value) else "NO")
        t.add_row(label, shown, unit, target, met)
    out_console.print(t)
    heads = ("solver", "step / rtol", "wall (s)", "err omega", "err omega (of its swing)",
             "err currents", "err T_hat")  # fmt: skip
    v = _table(
        f"accuracy against DOP853 at rtol 1e-10, continuous control, paper-torque "
        f"{res['scipy_t_end_s']:g} s (normalised RMS errors)",
        heads,
        right=heads[1:],
    )

    def row(name: str, setting: str, wall: float, e: dict) -> None:
        cells = [e[k] for k in ("omega", "omega_vs_deviation", "currents", "T_hat")]
        v.add_row(name, setting, f"{wall:.4f}", *(f"{x:.2g}" for x in cells))

    for x in res["continuous"]["scipy"]:
        row(f"solve_ivp {x['method']}", f"{x['rtol']:g}", x["wall_s"], x["errors"])
    for k in res["continuous"]["kernels"]:
        row("kernel", f"{k['dt'] * 1e6:g} us", k["wall_s"], k["errors"])
    out_console.print(v)
    for key, what in (("scipy_matched", "scipy's fastest"), ("rk45_matched", "RK45")):
        m = res.get(key)
        if m is None:
            out_console.print(f"no kernel step is as accurate as {what} at rtol 1e-6")
            continue
        out_console.print(
            f"as accurate as {what} ({m['scipy_method']} at rtol {m['scipy_rtol']:g}, "
            f"{m['scipy_wall_s']:.2f} s): the kernel at {m['kernel_dt_s'] * 1e6:g} us, "
            f"{m['kernel_wall_s'] * 1e3:.1f} ms, {m['ratio']:.0f} times faster"
        )
    if json_file is not None:
        write_json(json_file, res)
        out_console.print(f"wrote {json_file}")


@app.command()
def tune(
    kind: Annotated[str, typer.Argument(help="Observer kind: pid, dob, eso or kalman.")],
    bandwidth: Annotated[
        float | None, typer.Option(help="Target -3 dB bandwidth of the loop (Hz).")
    ] = None,
    rise_ms: Annotated[float | None, typer.Option(help="Target 10-90 % rise time (ms).")] = None,
    scenario: Annotated[
        str | None, typer.Option(help="Scenario whose motor and sensors to tune for.")
    ] = None,
    set_: SetOpt = None,
    write: Annotated[
        Path | None, typer.Option(help="Write the scenario with the tuned observer here.")
    ] = None,
) -> None:
    """Derive observer settings for a target bandwidth or rise time; print gains, poles, figures."""
    from .io.toml_text import load_scenario, to_toml
    from .observers.config import KINDS
    from .observers.tuning import tune as run_tune

    def job():
        if kind not in KINDS:
            raise DrillsenseError(f"tune: unknown observer '{kind}'; allowed: {', '.join(KINDS)}")
        base = scenario or (str(write) if write is not None and write.is_file() else "paper-torque")
        sc = load_scenario(base, set_ or [])
        result = run_tune(sc, kind, bandwidth=bandwidth, rise_ms=rise_ms)
        if write is not None:
            write.write_text(to_toml(result.scenario))
        return result

    result = _guard(job)
    target = f"{bandwidth:g} Hz" if bandwidth else f"{rise_ms:g} ms rise"
    t = _table(f"{kind} tuned for {target}", ("key", "value"), right=("value",))
    for key, value in result.gains().items():
        t.add_row(f"observer.{key}", f"{value:.6g}" if isinstance(value, float) else str(value))
    t.add_row("loop bandwidth (Hz)", f"{result.bandwidth_hz:.4g}")
    for key in ("rise_ms", "delay_ms", "first_98_ms", "overshoot_pct"):
        t.add_row(key, f"{result.figures[key]:.4g}")
    poles = ", ".join(f"{p.real:.4g}{p.imag:+.4g}j" for p in result.poles)
    t.add_row("poles (rad/s)", poles)
    out_console.print(t)
    if write is not None:
        out_console.print(f"wrote {write}")


@app.command()
def compare(
    scenario: Annotated[
        str, typer.Argument(help="A built-in scenario name or a TOML file.")
    ] = "paper-torque",
    set_: SetOpt = None,
    out: Annotated[Path, typer.Option(help="Output folder.")] = Path("results/compare"),
    noise: Annotated[
        str | None, typer.Option(help="Sweep the current noise (A), e.g. 0.02,0.05,0.1.")
    ] = None,
    seeds: Annotated[str | None, typer.Option(help="Seeds of the sweep, e.g. 0-9.")] = None,
    no_figure: NoFigureOpt = False,
) -> None:
    """Run every observer on the same scenario and noise draw; or sweep the current noise and
    the seeds (--noise, --seeds) and report each figure with its spread."""
    from .compare import compare as run_compare
    from .compare import parse_noises, parse_seeds, sweep, write_compare, write_sweep
    from .io.toml_text import load_scenario

    def job():
        sc = load_scenario(scenario, set_ or [])
        if noise is None and seeds is None:
            with err_console.status("running every observer"):
                rows, runs = run_compare(sc)
            return sc, rows, write_compare(out, sc, rows, runs, figure=not no_figure)
        levels = parse_noises(noise) if noise else [sc.sensors.current_noise_std]
        seed_list = parse_seeds(seeds) if seeds else [sc.sim.seed]
        with _progress() as bar:
            task = bar.add_task("sweep", total=1.0, sim=0.0)

            def tick(k: int, n: int) -> None:
                bar.update(task, completed=k / n, sim=k / n)

            rows = sweep(sc, levels, seed_list, done=tick)
        return sc, rows, write_sweep(out, sc, rows, figure=not no_figure)

    sc, rows, files = _guard(job)
    s = sc.sensors
    if "seeds" in rows[0]:
        _print_sweep(sc, rows)
    else:
        heads = ("observer", "rise (ms)", "delay (ms)", "first 98 % (ms)", "friction lag (ms)",
                 "RMS error (N*m)", "noise std (N*m)", "latency each (ms)", "false")  # fmt: skip
        t = _table(
            f"{sc.name}: observers compared (current noise {s.current_noise_std:g} A, position "
            f"{s.position} {s.counts(sc.motor.pole_pairs) or 'ideal'}, seed {sc.sim.seed})",
            heads,
            right=heads[1:],
        )
        for r in rows:
            lat = " ".join("-" if x is None else f"{x:.1f}" for x in r["latency_ms"])
            t.add_row(r["observer"], _fmt(r["rise_ms"]), _fmt(r["delay_ms"]),
                      _fmt(r["first_98_ms"]), _fmt(r["friction_lag_ms"]), f"{r['rms_error']:.3g}",
                      "-" if r["noise_std"] is None else f"{r['noise_std']:.3g}", lat,
                      str(r["false_events"]))  # fmt: skip
        out_console.print(t)
    out_console.print(f"wrote {', '.join(str(f) for f in files)}")


def _spread(x: dict, fmt: str = ".1f") -> str:
    if x["mean"] is None:
        return "-"
    return f"{x['mean']:{fmt}} ± {x['std']:{fmt}}"


def _print_sweep(sc, rows: list[dict]) -> None:
    s = sc.sensors
    heads = ("observer", "current noise (A)", "delay (ms)", "noise std (N*m)",
             "worst latency (ms)", "missed", "false")  # fmt: skip
    t = _table(
        f"{sc.name}: observers over {len(rows[0]['seeds'])} seeds (mean ± std; position "
        f"{s.position} {s.counts(sc.motor.pole_pairs) or 'ideal'})",
        heads,
        right=heads[1:],
    )
    for r in rows:
        t.add_row(r["observer"], f"{r['current_noise_std']:g}", _spread(r["delay_ms"]),
                  _spread(r["noise_std"], ".2g"), _spread(r["max_latency_ms"]),
                  f"{r['missed']['max']:g}", f"{r['false_events']['max']:g}")  # fmt: skip
    out_console.print(t)


@app.command()
def scenarios() -> None:
    """List the built-in scenarios."""
    from .io.toml_text import builtin_names, load_scenario

    t = _table("built-in scenarios", ("name", "description"))
    for name in builtin_names():
        t.add_row(name, load_scenario(name).description)
    out_console.print(t)


@app.command()
def show(name: Annotated[str, typer.Argument(help="A built-in scenario name.")]) -> None:
    """Print a built-in scenario as TOML, to copy and edit."""
    from .io.toml_text import builtin_text

    text = _guard(lambda: builtin_text(name))
    sys.stdout.write(text)


@app.command()
def schema() -> None:
    """Print every scenario key with its unit, default and meaning (Markdown)."""
    from .scenario import SECTION_UNITS, SECTIONS

    lines = ["| key | default | unit | meaning |", "|---|---|---|---|"]
    for sec, cls in SECTIONS.items():
        for f in dataclasses.fields(cls):
            default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
            unit = (
                SECTION_UNITS.get(sec, f.metadata["unit"])
                if f.name == "value"
                else f.metadata["unit"]
            )
            lines.append(f"| `{sec}.{f.name}` | `{default!r}` | {unit} | {f.metadata['doc']} |")
    sys.stdout.write("\n".join(lines) + "\n")


def main() -> None:
    """The command line. It ends with os._exit once its output is flushed and its files are
    written: Python's own teardown of numba and LLVM adds a tenth of a second to every
    command and does nothing for the user (child processes are joined before)."""
    try:
        app()
        code = 0
    except SystemExit as exc:
        code = exc.code
    if code is not None and not isinstance(code, int):
        print(code, file=sys.stderr)
        code = 1
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code or 0)


if __name__ == "__main__":
    main()
