"""The ``drillsense`` command line (typer + rich)."""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import sys
import time
from collections.abc import Callable, Iterator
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
    typer.Option(
        "--set",
        help="Override one value: section.key=value, or layer.N.key=value for the N-th "
        "[[layer]] (repeatable).",
    ),
]
NoFigureOpt = Annotated[
    bool, typer.Option("--no-figure", help="Write no figure (and do not load matplotlib).")
]


def escape(text: str) -> str:
    """User text (names, values, paths) printed as it is, never read as rich markup."""
    from rich.markup import escape as rich_escape

    return rich_escape(text)


def _wrote(files) -> None:
    """The files a command wrote, as they are named (a path is text, not markup)."""
    out_console.print(escape(f"wrote {', '.join(str(f) for f in files)}"), highlight=False)


def _fail(msg: str) -> None:
    err_console.print(f"[bold red]error:[/] {escape(msg)}", highlight=False, soft_wrap=True)
    raise typer.Exit(2)


def _guard(fn: Callable[[], Any]) -> Any:
    try:
        return fn()
    except DrillsenseError as exc:
        _fail(str(exc))


def _out_dir(out: str, command: str | None = None) -> Path:
    """The output folder, checked before any work (a run can take minutes); where another
    command's output is, refused (checked again under the folder's lock, before writing)."""
    from .io.atomic import check_own, check_writable

    path = _guard(lambda: check_writable(out, "--out"))
    if command is not None:
        _guard(lambda: check_own(path, command))
    return path


LONG_STEPS = 1e9  # about a minute at the kernel's 15-50 M steps/s (README, Speed)


def _warn_if_long(sc) -> None:
    """Say before a long run how long it is and what shortens it."""
    from .simulation import check_size

    check_size(sc)  # a run too large for memory is refused, not announced
    steps = sc.sim.t_end / sc.sim.dt
    if steps > LONG_STEPS:
        err_console.print(
            f"note: {steps:.3g} steps (sim.t_end / sim.dt): about {steps / 20e6 / 60:.0f} min "
            "at 20 M steps/s; a larger sim.dt or a shorter sim.t_end shortens it",
            highlight=False, soft_wrap=True,
        )  # fmt: skip


def _locked(out_dir: Path, job: Callable[[], Any], command: str | None = None) -> Any:
    """Run a command that writes a set of files into out_dir while holding its lock, so two
    commands into one folder take turns; another command's output there is refused again
    under the lock (one started beside this one)."""
    from .io.atomic import check_own, folder_lock
    from .io.output import prepare_out_dir

    existed = out_dir.exists()
    try:
        with folder_lock(prepare_out_dir(out_dir)):
            if command is not None:
                check_own(out_dir, command)
            return job()
    except BaseException:
        if not existed:  # refused or interrupted: leave no folder this command made
            with contextlib.suppress(OSError):
                out_dir.rmdir()
        raise


COMPILE_NOTICE_S = 5.0  # no progress after this long: the kernel is being compiled
CAMPAIGN_NOTICE_S = 20.0  # no batch of runs back after this long (a batch takes 1-3 s)


def _progress():
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    return Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.fields[sim]:.2f} s / {task.total:.2f} s simulated"),
        TimeElapsedColumn(),
        console=err_console,
        transient=True,
        # a pipe or a log cannot redraw a bar; it would only get an empty line
        disable=not err_console.is_terminal,
    )


def _run_with_progress(sc, bar):
    from .simulation import simulate

    task = bar.add_task(escape(sc.name), total=sc.sim.t_end, sim=0.0)
    with _compile_notice(COMPILE_NOTICE_S) as progressed:

        def tick(t: float, t_end: float) -> None:
            progressed()
            bar.update(task, completed=t, sim=t)

        return simulate(sc, progress=tick)


@contextlib.contextmanager
def _compile_notice(after_s: float) -> Iterator[Callable[[], None]]:
    """One line on stderr if nothing progressed for ``after_s``: a configuration first met
    (switching PWM, continuous control, any after an upgrade) compiles its kernel before its
    first step, for up to a minute, which would look like a hang. Yields what progress calls."""
    import threading

    text = (f"no progress in {after_s:g} s: a configuration's first use here compiles the "
            "simulation kernel (up to a minute, then cached)")  # fmt: skip
    notice = threading.Timer(
        after_s, lambda: err_console.print(text, highlight=False, soft_wrap=True)
    )
    notice.daemon = True
    notice.start()
    try:
        yield notice.cancel
    finally:
        notice.cancel()


def _table(title: str, columns: tuple[str, ...], right: tuple[str, ...] = ()):
    from rich.table import Table  # the commands' output only
    from rich.text import Text

    class PlainTable(Table):
        """Cells as written: rich took a spec's "[targets]" and a user's "[x]" for markup (and
        its escape() doubles a trailing backslash, a Windows path's)."""

        def add_row(self, *cells: Any, **kw: Any) -> None:
            super().add_row(*(Text(c) if isinstance(c, str) else c for c in cells), **kw)

    t = PlainTable(title=escape(title))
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
    out: Annotated[str, typer.Option(help="Output folder.")] = "results",
    no_figure: NoFigureOpt = False,
) -> None:
    """Run the paper's scenarios; write Figs 4-5, metrics.json, time series; print the table."""
    from .background import Background

    out_dir = _out_dir(out, "reproduce")

    # first: a process that imports matplotlib while this one imports numba and simulates
    draw = None if no_figure else Background(preload=_import_figures)

    from .io.toml_text import load_scenario
    from .reproduce import reproduce as run_reproduce

    def job():
        try:
            with _progress() as bar:
                return run_reproduce(
                    out_dir,
                    run=lambda name, sets: _run_with_progress(load_scenario(name, sets), bar),
                    figures=not no_figure,
                    draw=draw,
                )
        finally:
            if draw is not None:
                draw.close()

    table, files = _guard(lambda: _locked(out_dir, job, "reproduce"))
    t = _table(
        "The paper's figures beside drillsense",
        ("figure", "quantity", "paper", "drillsense", "linear loop", "reading"),
        right=("paper", "drillsense", "linear loop"),
    )
    for r in table:
        t.add_row(
            r["figure"],
            r["quantity"],
            r.get("paper_text") or _fmt(r["paper"]),
            _fmt(r["drillsense"]),
            _fmt(r["linear_loop"]),
            r["reading"],
        )
    out_console.print(t)
    names = ", ".join(f.name for f in files)
    out_console.print(escape(f"wrote {len(files)} files to {out}/: {names}"), highlight=False)


@app.command()
def run(
    scenario: Annotated[
        str, typer.Argument(metavar="SCENARIO", help="A built-in scenario name or a TOML file.")
    ],
    out: Annotated[str, typer.Option(help="Output folder.")] = "results/run",
    set_: SetOpt = None,
    no_figure: NoFigureOpt = False,
) -> None:
    """Simulate one scenario; write timeseries.csv, metrics.json, events.json and a figure."""
    from .io.output import write_run
    from .io.toml_text import load_scenario

    out_dir = _out_dir(out, "run")

    def job():
        sc = load_scenario(scenario, set_ or [])
        _warn_if_long(sc)
        with _progress() as bar:
            res = _run_with_progress(sc, bar)
        return res, write_run(out_dir, res, figure=not no_figure)

    res, files = _guard(job)
    for warning in res.metrics["warnings"]:
        err_console.print(f"warning: {escape(warning)}", highlight=False, soft_wrap=True)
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
    _wrote(files)


@app.command()
def observe(
    log: Annotated[
        str, typer.Argument(metavar="LOG", help="A recorded log: CSV (header row) or Parquet.")
    ],
    scenario: Annotated[
        str, typer.Option(help="Scenario with the motor, observer, detector and [log] map.")
    ] = "paper-torque",
    set_: SetOpt = None,
    out: Annotated[str, typer.Option(help="Output folder.")] = "results/observe",
    no_figure: NoFigureOpt = False,
) -> None:
    """Run the scenario's observer and detector over a recorded log; write estimates.csv,
    events.json, metrics.json and a figure."""
    out_dir = _out_dir(out, "observe")

    def job():
        from .io.output import write_estimates
        from .io.toml_text import load_scenario
        from .observe import observe_log

        sc = load_scenario(scenario, set_ or [])
        with err_console.status("observing"):
            obs = observe_log(log, sc)
        return obs, write_estimates(out_dir, obs, sc, figure=not no_figure)

    obs, files = _guard(lambda: _locked(out_dir, job, "observe"))
    m = obs.metrics["log"]
    out_console.print(
        escape(f"{m['samples']} samples at {m['rate_hz']:g} Hz, angle offset "
               f"{m['offset_deg']:g} deg, {_n(len(m['gaps']), 'gap')}; "
               f"{_n(len(obs.events), 'event')}"),
        highlight=False,
    )  # fmt: skip
    for e in obs.events:
        out_console.print(escape(f"  {e['t']:.4f} s  {e['kind']}"), highlight=False)
    tail = m["unread_tail"]
    if tail:
        sensors = " and ".join(f"log.{x}" for x in tail["sensors"])
        text = (f"the last {_n(tail['rows'], 'row')}, from t = {tail['t']:g} s, not read: "
                f"after a gap {sensors} read nothing again")  # fmt: skip
        out_console.print(escape(text), highlight=False)
    for warning in obs.metrics["warnings"]:
        err_console.print(f"warning: {escape(warning)}", highlight=False, soft_wrap=True)
    _wrote(files)


@app.command()
def export(
    run_dir: Annotated[
        str, typer.Argument(metavar="RUN_DIR", help="A folder written by drillsense run.")
    ],
    format: Annotated[str, typer.Option(help="csv or parquet.")] = "csv",
    out: Annotated[
        str | None, typer.Option(help="The log file (default: RUN_DIR/log.csv or .parquet).")
    ] = None,
    noise: Annotated[float, typer.Option(help="Current noise added, A (std).")] = 0.0,
    counts: Annotated[
        int, typer.Option(help="Record an encoder counter of this many counts/rev.")
    ] = 0,
    hall: Annotated[bool, typer.Option(help="Record the hall states only.")] = False,
    seed: Annotated[int, typer.Option(help="Seed of the added noise.")] = 0,
) -> None:
    """Write a simulated run as a recorded log in the form observe reads."""
    import math

    from .io.atomic import check_writable
    from .io.export import check_export

    def checks() -> Path:
        # the run folder and the options first: a wrong folder is not an --out fault
        check_export(Path(run_dir), format, out, math.isfinite(noise) and noise >= 0,
                     counts, hall, seed)  # fmt: skip
        dest = str(Path(run_dir) / f"log.{format}") if out is None else out
        return check_writable(dest, "--out", folder=False)

    dest_path = _guard(checks)

    def job():
        from .io.export import log_columns, write_log

        return write_log(log_columns(Path(run_dir), noise, counts, hall, seed), dest_path, format)

    path = _guard(job)
    out_console.print(escape(f"wrote {path}"), highlight=False)


@app.command("export-c")
def export_c_command(
    scenario: Annotated[
        str, typer.Argument(metavar="SCENARIO", help="A built-in scenario name or a TOML file.")
    ],
    out: Annotated[str, typer.Option(help="Output folder.")] = "results/c",
    set_: SetOpt = None,
    float32: Annotated[bool, typer.Option(help="float32 arithmetic (default float64).")] = False,
) -> None:
    """Write the scenario's observer and detector as portable C99 (one .h, one .c)."""
    out_dir = _out_dir(out)

    def job():
        from .export_c import export_c
        from .io.toml_text import load_scenario

        return export_c(load_scenario(scenario, set_ or []), out_dir, float32)

    files = _guard(lambda: _locked(out_dir, job))  # two writers into one folder take turns
    _wrote(files)


@app.command()
def campaign(
    spec: Annotated[str, typer.Argument(
        metavar="SPEC", help="A campaign spec (TOML): base, runs, seed, [draw].")],
    runs: Annotated[int | None, typer.Option(help="Runs (default: the spec's).")] = None,
    out: Annotated[str, typer.Option(help="Output folder.")] = "results/campaign",
    workers: Annotated[int | None, typer.Option(
        help="Run on a Dask LocalCluster of this many worker processes (default: threads on "
             "the local cores, no server).")] = None,
    scheduler: Annotated[str | None, typer.Option(
        help="Run on an existing Dask cluster, tcp://HOST:PORT.")] = None,
    resume: Annotated[bool, typer.Option(help="Skip the runs already stored in --out.")] = False,
    fresh: Annotated[bool, typer.Option(
        help="Discard the runs stored in --out and start again (without it, or --resume, a "
             "folder holding runs is refused).")] = False,
    dry_run: Annotated[bool, typer.Option(help="Print the first drawn scenarios only.")] = False,
    set_: SetOpt = None,
) -> None:  # fmt: skip
    """Many varied drillings of one base scenario: one Parquet row per run, campaign.json and
    campaign.html (the summary, the threshold sweep, the figures). --set fixes, in every run,
    a key the spec does not draw (it becomes part of the spec)."""
    out_dir = _out_dir(out, "campaign")

    def job():
        from .campaign import draw_values, load_spec, run_campaign, stored_runs, write_outputs

        sp = load_spec(spec, set_)
        for name, v in (("--runs", runs), ("--workers", workers)):
            if v is not None and v < 1:
                raise DrillsenseError(f"campaign: {name} {v}; allowed: >= 1")
        if scheduler is not None and not scheduler.startswith(("tcp://", "tls://")):
            raise DrillsenseError(f"campaign: --scheduler {scheduler!r}; allowed: an address "
                                  "like tcp://HOST:PORT")  # fmt: skip
        if scheduler is not None and workers is not None:
            raise DrillsenseError("campaign: --workers and --scheduler together; allowed: one "
                                  "(--workers starts a cluster, --scheduler uses one)")  # fmt: skip
        if resume and fresh:
            raise DrillsenseError("campaign: --resume and --fresh together; allowed: one "
                                  "(--resume goes on, --fresh starts again)")  # fmt: skip
        if dry_run:
            return sp, [draw_values(sp, k) for k in range(min(5, runs or sp["runs"]))], None
        parts = not (resume or fresh) and any(out_dir.glob("part-*.parquet"))
        stored = stored_runs(out_dir) if parts else set()
        if stored:  # minutes of runs lost to a command repeated without --resume
            raise DrillsenseError(f"campaign: {out_dir} holds {len(stored)} stored runs; "
                                  "allowed: --resume to go on, --fresh to discard them and "
                                  "start again, or another --out")  # fmt: skip
        with _campaign_bar(sp["name"], runs or sp["runs"]) as tick:
            rows = run_campaign(sp, out_dir, runs, resume, workers=workers, scheduler=scheduler,
                                done=tick)  # fmt: skip
        if runs is not None and runs != sp["runs"]:  # the summary's runs, the report's spec
            sp = dict(sp, runs=runs, text=sp.get("text", "") + f"\n# run with --runs {runs}\n")
        return sp, rows, write_outputs(sp, out_dir, rows)

    sp, rows, result = _guard(lambda: _locked(out_dir, job, "campaign") if not dry_run else job())
    if result is None:
        from .scenario import toml_value

        if sp["sets"]:
            out_console.print(escape(f"every run: {', '.join(sp['sets'])}"), highlight=False)
        for k, values in enumerate(rows):
            drawn = ", ".join(f"{key} = {toml_value(v)}" for key, v in values.items())
            out_console.print(escape(f"run {k}: {drawn}"), highlight=False)
        return
    out_console.print(_campaign_table(sp, result))
    out_console.print(escape(f"wrote {out_dir}/part-*.parquet, {out_dir}/campaign-spec.json, "
                             f"{out_dir}/campaign.json, {out_dir}/campaign.html"),
                      highlight=False)  # fmt: skip


@contextlib.contextmanager
def _campaign_bar(name: str, total: int) -> Iterator[Callable[[int, int], None]]:
    """A progress bar of runs done, runs per second and the time left; yields its callback."""
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeRemainingColumn,  # fmt: skip
    )

    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
               TextColumn("runs, {task.fields[rate]:.2f}/s"), TimeRemainingColumn())  # fmt: skip
    with Progress(*columns, console=err_console, transient=True,
                  disable=not err_console.is_terminal) as bar:  # fmt: skip
        task = bar.add_task(escape(name), total=total, rate=0.0)
        start = time.perf_counter()
        before: list[int] = []  # the runs stored before this process started (the first call)

        with _compile_notice(CAMPAIGN_NOTICE_S) as progressed:

            def tick(k: int, n: int) -> None:
                if not before:
                    before.append(k)
                elif k > before[0]:
                    progressed()
                rate = (k - before[0]) / max(1e-9, time.perf_counter() - start)
                bar.update(task, completed=k, rate=rate)

            yield tick


def _undecided_of(point: dict) -> str:
    """The sweep point's undecided runs among its unscorable, left out of its rates."""
    n = point.get("undecided") or 0
    return f", {n} of them undecided, left out" if n else ""


def _campaign_table(sp: dict, result: dict):
    from .campaign.summary import false_stop_label

    t = _table(f"{sp['name']}: {result['runs']} runs", ("figure", "value"), right=("value",))
    for kind, d in result["detection"].items():
        lo, hi = d["ci95"]
        ci = "-" if lo is None else f"{d['rate']:.4f} ({lo:.4f}-{hi:.4f})"
        t.add_row(f"detected {kind} (95 % CI)", f"{d['detected']}/{d['reached']}  {ci}")
    t.add_row("false events per run", _fmt(result["false_events_per_run"], 3))
    t.add_row("false events per 10 mm drilled", _fmt(result["false_events_per_10mm"], 3))
    t.add_row("runs with a false event", str(result["runs_with_false_events"]))
    t.add_row(false_stop_label(result), str(result["false_stops"]))
    if result.get("depth_stops"):
        t.add_row("stopped by the depth stop (stop.at_depth_mm)", str(result["depth_stops"]))
    for q, v in (result.get("plunge_mm") or {}).items():
        t.add_row(f"plunge {q} (mm)", f"{v:.2f}")
    for mode, feed in result.get("by_feed", {}).items():
        p = feed["plunge_mm"]
        if p is None:  # none of its runs reached the far cortex's exit
            continue
        t.add_row(f"{mode} ({_n(feed['plunge_runs'], 'run')} to the exit): plunge p50 / p99 / "
                  "max (mm)",
                  f"{p['p50']:.2f} / {p['p99']:.2f} / {p['max']:.2f}")  # fmt: skip
    from .io.campaign_report import NO_TRACE, per_feed

    feeds = {mode: d for mode, d in per_feed(result, "latency_mm").items() if mode}
    for kind, lat in result.get("latency_mm", {}).items():
        cells = [f"{mode} {x['p50']:.2f} / {x['p95']:.2f} / {x['max']:.2f}"
                 for mode, d in feeds.items() if (x := (d or {}).get(kind))]  # fmt: skip
        cells = cells or [f"{lat['p50']:.2f} / {lat['p95']:.2f} / {lat['max']:.2f}"]
        t.add_row(f"latency {kind} p50 / p95 / max (mm)", ", ".join(cells))
    if "breakthrough_complete" in result:
        t.add_row("full diameter through", str(result["breakthrough_complete"]))
    t.add_row("runs that failed", str(result["errors"]))
    for key, rho in result.get("drivers", {}).items():
        cells = ", ".join(f"{name} {v:+.2f}" for name, v in rho.items())
        if cells:
            t.add_row(f"rank correlation: {key}", cells)
    for name, why in result.get("drivers_left_out", {}).items():
        t.add_row(f"rank correlation with {name}", f"not given: {why}")
    sw = result.get("threshold_sweep", {})
    for p in sw.get("points", []):
        rate = "-" if p["detection_rate"] is None else f"{100 * p['detection_rate']:.2f} %"
        fs = "-" if p["false_stop_rate"] is None else f"{100 * p['false_stop_rate']:.2f} %"
        at_exit = _past_exit(p)
        times = " x each run's own" if sw.get("relative") else ""
        t.add_row(f"sweep {sw['parameter']} = {p['value']:g}{times}",
                  f"detected {rate}, false stops {fs} "
                  f"({_n(p['unscorable'], 'run')} unscorable"
                  f"{_undecided_of(p)}){at_exit}")  # fmt: skip
    if sw.get("note"):
        t.add_row("sweep", sw["note"])
    if sw.get("points") and sw.get("runs", 0) < result.get("runs", 0):
        over = f"{sw['runs']} of {result['runs']} runs"
        t.add_row("sweep over", f"{over} (the others: {NO_TRACE})")
    agree = sw.get("check", {})
    if agree.get("runs"):
        t.add_row("sweep at the nominal value, runs as their own detector",
                  f"{agree['runs_agreeing']}/{agree['runs']}")  # fmt: skip
    if result.get("targets"):
        t.add_row("targets", result["targets"]["source"])
    for a in result["acceptance"]:
        verdict = "-" if a["met"] is None else ("met" if a["met"] else "MISSED")
        t.add_row(f"target: {a['name']} {a['target']}", f"{a['value']}  {verdict}")
    return t


def _past_exit(point: dict) -> str:
    """A sweep point's exit latency p99, per feed where the runs had two (a hand's would hide
    a robot's in one percentile), for the printed table."""
    from .io.campaign_report import per_feed

    cells = [f"{mode} {lat['p99']:.2f}".strip()
             for mode, lat in per_feed(point, "exit_latency_mm").items()
             if lat is not None and math.isfinite(lat["p99"])]  # fmt: skip
    return f"; past the exit p99 {', '.join(cells)} mm" if cells else ""


@app.command()
def bench(
    quick: Annotated[bool, typer.Option(help="Shorter scipy runs and batch.")] = False,
    json_file: Annotated[
        Path | None, typer.Option("--json", help="Write the figures as JSON.")
    ] = None,
) -> None:
    """Measure the kernel: speed, scipy at matched accuracy, batches, memory, start-up."""
    from .bench.run import TARGETS, run_bench
    from .io.atomic import check_writable
    from .io.output import write_json

    if json_file is not None:  # before the minutes of measuring, not after
        json_file = _guard(lambda: check_writable(str(json_file), "--json", folder=False))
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
    spans = [f"{label.strip()} {res[key]:.2f} ({res[key + '_range'][0]:.2f}-"
             f"{res[key + '_range'][1]:.2f}, {len(res[key + '_rounds'])} rounds)"
             for key, label, *_ in TARGETS if key + "_range" in res]  # fmt: skip
    if spans:
        out_console.print("each ratio of two sides timed in turn, round by round: median "
                          "(least-most): " + "; ".join(spans))  # fmt: skip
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
        _guard(lambda: write_json(json_file, res))
        out_console.print(escape(f"wrote {json_file}"), highlight=False)


@app.command()
def tune(
    kind: Annotated[
        str, typer.Argument(metavar="KIND", help="Observer kind: pid, dob, eso or kalman.")
    ],
    bandwidth: Annotated[
        float | None, typer.Option(help="Target -3 dB bandwidth of the loop (Hz).")
    ] = None,
    rise_ms: Annotated[float | None, typer.Option(help="Target 10-90 % rise time (ms).")] = None,
    scenario: Annotated[
        str | None, typer.Option(help="Scenario whose motor and sensors to tune for.")
    ] = None,
    set_: SetOpt = None,
    write: Annotated[
        str | None,
        typer.Option(
            help="Write the scenario with the tuned observer here (a "
            "scenario file already there is the base when no "
            "--scenario is given: it is retuned in place)."
        ),
    ] = None,
) -> None:
    """Derive observer settings for a target bandwidth or rise time; print gains, poles, figures."""
    from .io.atomic import check_writable, write_text
    from .io.toml_text import load_scenario, to_toml, with_section
    from .observers.config import KINDS
    from .observers.tuning import tune as run_tune

    dest = _guard(lambda: None if write is None else check_writable(write, "--write",
                                                                    folder=False))  # fmt: skip

    def job():
        """Tune, write --write; returns the result and what the written line adds."""
        if kind not in KINDS:
            raise DrillsenseError(f"tune: unknown observer '{kind}'; allowed: {', '.join(KINDS)}")
        same = scenario is not None and dest and Path(scenario).resolve() == dest.resolve()
        in_place = bool(dest and dest.is_file() and (scenario is None or same))
        sc = load_scenario(str(dest) if in_place else scenario or "paper-torque", set_ or [])
        result = run_tune(sc, kind, bandwidth=bandwidth, rise_ms=rise_ms)
        if not dest:
            return result, ""
        # retuned in place: its [observer] anew, the rest of the user's file as it was
        text = with_section(dest.read_text(), "observer", result.scenario) if in_place else None
        if text is not None:
            how = " (its [observer] table anew, every line outside it as it was)"
        elif in_place:
            how = (" whole, as the tuned scenario, its comments not kept: its [observer] could "
                   "not be replaced alone (a --set into another section, or the table written "
                   "as dotted keys or a quoted name)")  # fmt: skip
        elif dest.exists():
            # a review: a README, a CSV, another scenario were overwritten by the tuned file
            raise DrillsenseError(
                f"tune: --write {dest} is a file already, and --scenario {scenario} was tuned, "
                "not it; allowed: a new file, or --write the scenario itself to retune it in "
                "place"
            )
        else:
            how = ""
        write_text(dest, to_toml(result.scenario) if text is None else text)
        return result, how

    result, how = _guard(job)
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
    if dest:
        out_console.print(escape(f"wrote {dest}{how}"), highlight=False)


@app.command()
def compare(
    scenario: Annotated[
        str, typer.Argument(metavar="SCENARIO", help="A built-in scenario name or a TOML file.")
    ] = "paper-torque",
    set_: SetOpt = None,
    out: Annotated[str, typer.Option(help="Output folder.")] = "results/compare",
    noise: Annotated[
        str | None, typer.Option(help="Sweep the current noise (A), e.g. 0.02,0.05,0.1.")
    ] = None,
    seeds: Annotated[str | None, typer.Option(help="Seeds of the sweep, e.g. 0-9.")] = None,
    no_figure: NoFigureOpt = False,
) -> None:
    """Run every observer on the same scenario and noise draw; or sweep the current noise and
    the seeds (--noise, --seeds) and report each figure with its spread."""
    from .compare import compare as run_compare
    from .compare import parse_noises, parse_seeds, runnable, sweep, write_compare, write_sweep
    from .io.toml_text import load_scenario

    out_dir = _out_dir(out, "compare")

    def job():
        sc = load_scenario(scenario, set_ or [])
        if noise is None and seeds is None:
            with err_console.status("running every observer (a configuration first met "
                                    "compiles first, up to a minute)"):  # fmt: skip
                rows, runs = run_compare(sc)
            return sc, rows, write_compare(out_dir, sc, rows, runs, figure=not no_figure)
        levels = parse_noises(noise) if noise is not None else [sc.sensors.current_noise_std]
        seed_list = parse_seeds(seeds) if seeds is not None else [sc.sim.seed]
        with _progress() as bar:
            task = bar.add_task("sweep", total=1.0, sim=0.0)

            def tick(k: int, n: int) -> None:
                bar.update(task, completed=k / n, sim=k / n)

            rows = sweep(sc, levels, seed_list, done=tick)
        return sc, rows, write_sweep(out_dir, sc, rows, figure=not no_figure)

    sc, rows, files = _guard(lambda: _locked(out_dir, job, "compare"))
    s = sc.sensors
    if "seeds" in rows[0]:
        _print_sweep(sc, rows)
    elif sc.drilling:
        _print_drilling(sc, rows)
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
    if not sc.drilling:
        _say_not_reached(sc)
    from .observers.config import KINDS

    ran = runnable(sc)
    for kind in (k for k in KINDS if k not in ran):
        out_console.print(f'{kind}: not run (a discrete filter, with no continuous form for '
                          'drive.control = "continuous")', highlight=False)  # fmt: skip
    _wrote(files)


def _say_not_reached(sc) -> None:
    """The true transitions a shortened run never reaches: no column counts them."""
    late = sum(t > sc.sim.t_end for t in sc.tissue.t)
    if late:
        text = (f"{late} of {_n(len(sc.tissue.t), 'transition')} after sim.t_end = "
                f"{sc.sim.t_end:g} s: not reached, not counted")  # fmt: skip
        out_console.print(text, highlight=False)


def _spread(x: dict, fmt: str = ".1f") -> str:
    if x["mean"] is None:
        return "-"
    return f"{x['mean']:{fmt}} ± {x['std']:{fmt}}"


def _sensing(sc) -> str:
    s = sc.sensors
    return (f"current noise {s.current_noise_std:g} A, position {s.position} "
            f"{s.counts(sc.motor.pole_pairs) or 'ideal'}, seed {sc.sim.seed}")  # fmt: skip


def _print_drilling(sc, rows: list[dict]) -> None:
    """Each observer on the same drilling, stopping the drill on its own detection."""
    heads = ("observer", "latency each (mm)", "missed", "false", "plunge (mm)",
             "complete breakthrough", "RMS error to the first stop (N*m)",
             "noise std (N*m)")  # fmt: skip
    t = _table(f"{sc.name}: observers compared ({_sensing(sc)})", heads, right=heads[1:])
    for r in rows:
        lat = " ".join("-" if x is None else f"{x:.2f}" for x in r["latency_mm"])
        plunge = "-" if r["plunge_mm"] is None else f"{r['plunge_mm']:.2f}"
        t.add_row(r["observer"], lat, str(r["missed"]), str(r["false_events"]), plunge,
                  {True: "yes", False: "no"}.get(r["breakthrough_complete"], "-"),
                  f"{r['rms_error']:.3g}",
                  "-" if r["noise_std"] is None else f"{r['noise_std']:.3g}")  # fmt: skip
    out_console.print(t)


def _print_sweep(sc, rows: list[dict]) -> None:
    s = sc.sensors
    # The worst latency is over the transitions found: an observer that misses the late ones
    # shows a small one, so "missed" stands beside it.
    first, unit = ("plunge", "mm") if sc.drilling else ("delay", "ms")
    heads = ("observer", "current noise (A)", f"{first} ({unit})", "noise std (N*m)",
             f"worst latency of those found ({unit})", "missed (worst seed)",
             "false (worst seed)")  # fmt: skip
    keys = (f"{first}_{unit}", "noise_std", f"max_latency_{unit}")
    t = _table(
        f"{sc.name}: observers over {_n(len(rows[0]['seeds']), 'seed')} (mean ± std; position "
        f"{s.position} {s.counts(sc.motor.pole_pairs) or 'ideal'})",
        heads,
        right=heads[1:],
    )
    for r in rows:
        figures = [_spread(r[k], ".2g" if k == "noise_std" else ".2f" if "mm" in k else ".1f")
                   for k in keys]  # fmt: skip
        t.add_row(r["observer"], f"{r['current_noise_std']:g}", *figures,
                  _max(r["missed"]), _max(r["false_events"]))  # fmt: skip
    out_console.print(t)
    if (
        not sc.drilling
        and len(rows[0]["seeds"]) > 1
        and any(r["current_noise_std"] == 0 for r in rows)
    ):  # without a bone field, the seed draws only the current noise
        out_console.print("at current noise 0 A the seeds draw nothing here (no bone field): "
                          "those rows are one run each", highlight=False)  # fmt: skip


def _max(x: dict) -> str:
    return "-" if x["max"] is None else f"{x['max']:g}"


@app.command()
def scenarios() -> None:
    """List the built-in scenarios."""
    from .io.toml_text import builtin_names, load_scenario

    t = _table("built-in scenarios", ("name", "description"))
    for name in builtin_names():
        t.add_row(name, load_scenario(name).description)
    out_console.print(t)


@app.command()
def show(
    name: Annotated[str, typer.Argument(
        metavar="NAME", help="A built-in scenario or campaign spec name.")],
) -> None:  # fmt: skip
    """Print a built-in scenario, or a built-in campaign's spec, as TOML, to copy and edit."""
    from importlib import resources

    from .io.toml_text import builtin_names, builtin_text

    def text() -> str:
        specs = builtin_names("campaigns")
        if name in specs:
            return (resources.files("drillsense") / "campaigns" / f"{name}.toml").read_text()
        try:
            return builtin_text(name)
        except DrillsenseError as exc:  # the campaigns' names beside the scenarios' (a review)
            raise DrillsenseError(f"{exc}; built-in campaigns: {', '.join(specs)}") from None

    sys.stdout.write(_guard(text))


@app.command()
def schema() -> None:
    """Print every scenario key with its unit, default and meaning (Markdown)."""
    from .scenario import LISTS, SECTION_UNITS, SECTIONS

    lines = ["| key | default | unit | meaning |", "|---|---|---|---|"]
    # the [[layer]] tables' keys too, as --set spells them (N from 1)
    tables = [*SECTIONS.items(), *((f"{sec}.N", cls) for sec, cls in LISTS.items())]
    for sec, cls in tables:
        for f in dataclasses.fields(cls):
            default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
            unit = (
                SECTION_UNITS.get(sec, f.metadata["unit"])
                if f.name == "value"
                else f.metadata["unit"]
            )
            lines.append(f"| `{sec}.{f.name}` | `{default!r}` | {unit} | {f.metadata['doc']} |")
    sys.stdout.write("\n".join(lines) + "\n")


def _version(value: bool) -> None:
    if value:
        from importlib.metadata import version

        print(f"drillsense {version('drillsense')}")
        raise typer.Exit(0)


@app.callback()
def _root(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version.")
    ] = False,
) -> None:
    """Sensorless tissue sensing for orthopedic drills: simulate, observe, detect."""


def _n(k: int, word: str) -> str:
    """A count and its noun: 1 gap, 2 gaps."""
    return f"{k} {word}" if k == 1 else f"{k} {word}s"


def _usage_error(exc: Exception) -> int:
    """A usage error (missing argument, unknown option or command) in two plain lines."""
    ctx = getattr(exc, "ctx", None)
    command = ctx.command_path if ctx is not None else "drillsense"
    if ctx is None:  # an option's missing value is found before the command's context is made
        names = {c.name or c.callback.__name__.replace("_", "-") for c in app.registered_commands}
        given = next((a for a in sys.argv[1:] if not a.startswith("-")), None)
        command = f"drillsense {given}" if given in names else command
    message = exc.format_message() if hasattr(exc, "format_message") else str(exc)
    if type(exc).__name__ == "NoArgsIsHelpError":  # plain `drillsense`: its help, no error
        print(message, file=sys.stderr)
        return 2
    print(f"error: {message}", file=sys.stderr)
    print(f"usage: {command} --help", file=sys.stderr)
    return getattr(exc, "exit_code", 2)


def _interrupted() -> int:
    """One line on what an interrupt left: the files written whole, none half-written."""
    from .io.atomic import WRITTEN

    done = ", ".join(str(p) for p in WRITTEN)
    left = f"wrote {done}; nothing else" if done else "no file"
    print(f"interrupted: {left} was written (no partial file is left)", file=sys.stderr)
    return 130


def main() -> None:
    """The command line. It ends with os._exit once its output is flushed and its files are
    written: Python's own teardown of numba and LLVM adds a tenth of a second to every
    command and does nothing for the user (child processes are joined before)."""
    from typer import Abort

    try:
        from typer._click.exceptions import ClickException
    except ImportError:  # a typer that uses click itself
        from click.exceptions import ClickException
    try:
        code = app(standalone_mode=False)
        if code == 130:  # typer turns an interrupt into exit code 130
            code = _interrupted()
    except ClickException as exc:
        code = _usage_error(exc)
    except (KeyboardInterrupt, Abort):
        code = _interrupted()
    except SystemExit as exc:
        code = exc.code
    if code is not None and not isinstance(code, int):
        print(code, file=sys.stderr)
        code = 1
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except BrokenPipeError:  # a reader that left early (| head) is not an error
        pass
    os._exit(code or 0)


if __name__ == "__main__":
    main()
