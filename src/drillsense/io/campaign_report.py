"""A campaign's report: one self-contained HTML file of its tables and figures.

The file needs nothing beside it and nothing from the network (the figures are PNGs embedded
as base64, the style is inline, there is no script), so it can be mailed, archived with the
results or opened on a machine in theatre. The same inputs give the same bytes: no date is
written, and the PNGs carry no software or time stamp.
"""

from __future__ import annotations

import base64
import html
import io
import math
import textwrap
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .atomic import atomic

KIND_WORDS = {
    "enter_cortical": "entering a cortex",
    "enter_cancellous": "entering the canal (cancellous bone)",
    "breakthrough": "breakthrough of the far cortex",
}
COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown")
NONE = '<p class="none">none</p>'
DASH = "\u2014"  # a missing value in a table: visibly different from a zero
STYLE = """
body{font-family:sans-serif;max-width:60em;margin:1em auto;padding:0 1em;color:#222}
h1{margin-bottom:0.2em} h2{margin-top:1.6em;border-bottom:1px solid #ccc}
table{border-collapse:collapse;margin:0.5em 0} th,td{border:1px solid #bbb;padding:0.2em 0.5em}
th{background:#eee;text-align:left} td.num{text-align:right;font-variant-numeric:tabular-nums}
td.met{background:#e3f4e3} td.missed{background:#f8dddd;font-weight:bold}
figure{margin:1em 0} img{max-width:100%} figcaption{font-size:0.9em;color:#444}
pre{background:#f6f6f6;padding:0.6em;overflow-x:auto} .none{color:#666;font-style:italic}
"""


NO_TRACE = "a failed run, or one with no feed, has none"
"""Why a sweep covers fewer runs than its campaign (the report and the printed table)."""


def _float(v: Any) -> float | None:
    """A finite number, or None for anything else (None, NaN, text, a bool)."""
    if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
        return None
    return float(v) if math.isfinite(v) else None


def _dict(v: Any) -> dict:
    """A mapping from the summary, or an empty one for a missing or malformed entry."""
    return v if isinstance(v, dict) else {}


def _num(v: Any, digits: int = 2) -> str:
    x = _float(v)
    return DASH if x is None else f"{x:.{digits}f}"


def _pct(v: Any) -> str:
    x = _float(v)
    return DASH if x is None else f"{100 * x:.1f}"


def _value(v: Any) -> str:
    """A drawn value as a reader wants it: four significant digits, words for booleans."""
    if v is None:
        return DASH
    if isinstance(v, bool):
        return "yes" if v else "no"
    x = _float(v)
    if x is not None:
        return str(int(x)) if isinstance(v, int | np.integer) else f"{x:.4g}"
    return str(v)


def _unit(key: str) -> str:
    """A scenario key as a header with the unit of its typed field (``feed.rate_mm_s`` ->
    ``feed.rate_mm_s (mm/s)``); a key the scenario does not know stands alone."""
    from ..params import field_specs  # imported late: these load the physics modules
    from ..scenario import LISTS, SECTIONS

    parts = key.split(".")
    cls = SECTIONS.get(parts[0]) or LISTS.get(parts[0])
    spec = field_specs(cls).get(parts[-1]) if cls is not None and len(parts) > 1 else None
    unit = spec.metadata.get("unit") if spec is not None else None
    return f"{key} ({unit})" if unit else key


def _table(headers: Sequence[str], rows: Iterable[Sequence[Any]], name: str) -> str:
    """An HTML table; a cell is text, or (text, css class) for numbers and verdicts. Every
    text is escaped here, so no caller can let data through as markup."""
    head = "".join(f"<th>{html.escape(h)}</th>" for h in headers)
    body = []
    for row in rows:
        cells = []
        for cell in row:
            text, cls = cell if isinstance(cell, tuple) else (cell, "")
            attr = f' class="{cls}"' if cls else ""
            cells.append(f"<td{attr}>{html.escape(str(text))}</td>")
        body.append(f"<tr>{''.join(cells)}</tr>")
    if not body:
        return NONE
    return f'<table id="{name}"><tr>{head}</tr>{"".join(body)}</table>'


def _figure(fig: Figure, alt: str, caption: str) -> str:
    """A figure as an embedded PNG with its alt text and caption."""
    FigureCanvasAgg(fig)  # the Agg canvas: no display, no global pyplot state
    fig.tight_layout()
    buf = io.BytesIO()
    # no Software key: the PNG's bytes then depend only on what is drawn
    fig.savefig(buf, format="png", dpi=100, metadata={"Software": None})
    data = base64.b64encode(buf.getvalue()).decode("ascii")
    return (
        f'<figure><img src="data:image/png;base64,{data}" alt="{html.escape(alt)}">'
        f"<figcaption>{html.escape(caption)}</figcaption></figure>"
    )


def _join(*parts: str) -> str:
    """A section's tables and figures, "none" once if it has none of them."""
    return "".join(p for p in parts if p != NONE) or NONE


def _wrap(text: str) -> str:
    """A tick label on lines of 20 characters at most, so that three fit side by side."""
    return "\n".join(textwrap.wrap(text, 20))


def _label(text: Any) -> str:
    """Data as matplotlib text: a '$' would start mathtext and could fail to parse."""
    return str(text).replace("$", r"\$")


def _acceptance(summary: dict) -> str:
    rows = []
    for a in summary.get("acceptance") or []:
        a = _dict(a)
        met = a.get("met")
        # in words, not colour alone: the class only adds a background
        verdict = (
            ("met", "met")
            if met is True
            else ("missed", "missed")
            if met is False
            else "not judged"
        )
        rows.append((a.get("name", ""), a.get("target", ""), (a.get("value", ""), "num"), verdict))
    table = _table(["criterion", "target", "value", "result"], rows, "acceptance")
    # whose targets (a review: issue 12's, for a 3.2 mm bit, judged another drill unsaid)
    source = _dict(summary.get("targets")).get("source")
    return f"<p>Targets: {html.escape(str(source))}.</p>" + table if source else table


def _detection(summary: dict) -> str:
    rows = []
    for kind, d in _dict(summary.get("detection")).items():
        d = _dict(d)
        lo, hi = (list(d.get("ci95") or []) + [None, None])[:2]
        rows.append(
            (
                KIND_WORDS.get(kind, kind),
                (_value(d.get("reached")), "num"),
                (_value(d.get("detected")), "num"),
                (_pct(d.get("rate")), "num"),
                (DASH if lo is None and hi is None else f"{_pct(lo)} to {_pct(hi)}", "num"),
            )
        )
    return _table(
        [
            "transition",
            "reached (count)",
            "detected (count)",
            "detection rate (%)",
            "95 % interval, Wilson (%)",
        ],
        rows,
        "detection",
    )


def _false_events(summary: dict) -> str:
    # over the runs scored: not the failed nor the undecided (a review: a third count)
    runs = summary.get("runs")
    if runs is not None:
        runs = int(runs) - int(summary.get("errors") or 0) - int(summary.get("undecided") or 0)
    of = f" (of {runs} runs)" if runs is not None else " (runs)"
    figures = [
        ("false events per run (mean count)", _num(summary.get("false_events_per_run"))),
        (f"runs with a false event{of}", _value(summary.get("runs_with_false_events"))),
        ("false events per 10 mm drilled (count)", _num(summary.get("false_events_per_10mm"), 3)),
        (
            f"runs stopped before the exit (a false stop){of}"
            if not summary.get("no_stop")
            else f"runs with a breakthrough event before the exit (no stop in these runs){of}",
            _value(summary.get("false_stops")),
        ),
    ]
    if summary.get("depth_stops"):  # planned, no false stops
        figures.append(("runs stopped by the depth stop (stop.at_depth_mm)",
                        _value(summary.get("depth_stops"))))  # fmt: skip
    return _table(["figure", "value"], [(k, (v, "num")) for k, v in figures], "false-events")


def _quantile_cells(q: Any) -> list[tuple[str, str]]:
    return [(_num(_dict(q).get(k)), "num") for k in ("p50", "p95", "p99", "max")]


def _plunge_table(summary: dict) -> str:
    rows = []
    if isinstance(summary.get("plunge_mm"), dict):
        rows.append(
            (
                "all",
                (_value(summary.get("plunge_runs", summary.get("runs"))), "num"),
                *_quantile_cells(summary["plunge_mm"]),
                (_value(summary.get("breakthrough_complete")), "num"),
            )
        )
    for mode, d in _dict(summary.get("by_feed")).items():
        d = _dict(d)
        rows.append(
            (
                f"{mode}",
                (_value(d.get("plunge_runs", d.get("runs"))), "num"),
                *_quantile_cells(d.get("plunge_mm")),
                (_value(d.get("breakthrough_complete")), "num"),
            )
        )
    return _table(
        [
            "feed",
            "runs that reached the exit (count)",
            "p50 (mm)",
            "p95 (mm)",
            "p99 (mm)",
            "max (mm)",
            "full bit diameter through (runs)",
        ],
        rows,
        "plunge",
    )


def _plunge_figure(rows: list[dict]) -> str:
    groups: dict[str, list[float]] = {}
    by_mode = any(r.get("feed_mode") is not None for r in rows)
    for r in rows:
        x = _float(r.get("plunge_mm"))
        reached = r.get("reached:breakthrough")
        if x is not None and (reached is None or _float(reached)):  # stopped before: apart
            mode = r.get("feed_mode")
            name = (
                "all runs" if not by_mode else "feed not drawn" if mode is None else f"{mode} feed"
            )
            groups.setdefault(name, []).append(x)
    if not groups:
        return NONE
    names = sorted(groups)
    every = np.concatenate([groups[n] for n in names])
    # at most 30 bins over the whole range: the tail (the late stops) must show
    k = min(30, len(np.histogram_bin_edges(every, bins="auto")) - 1)
    edges = np.linspace(every.min(), every.max() if every.max() > every.min() else every.min() + 1,
                        k + 1)  # fmt: skip
    fig = Figure(figsize=(6.4, 3.0))
    ax = fig.subplots()
    ax.hist(
        [groups[n] for n in names],
        bins=edges,
        color=[COLOURS[k % len(COLOURS)] for k in range(len(names))],
        label=[_label(n) for n in names],
    )
    ax.set_xlabel("plunge past the far cortex (mm)")
    ax.set_ylabel("runs (count, log scale)")
    ax.set_yscale("log")  # the few late stops of the tail stay visible beside the hundreds
    ax.set_ylim(bottom=0.5)  # a bin of one run a bar, not a sliver on the axis (a review)
    if len(names) > 1:
        ax.legend()
    parts = ", ".join(f"{n}: {len(groups[n])} runs" for n in names)
    return _figure(
        fig,
        f"Histogram of the plunge past the far cortex in mm; {parts}.",
        f"How far the tip went past the far cortex's exit, per run ({parts}).",
    )


def _latency(summary: dict, rows: list[dict]) -> str:
    lines = []
    groups = [("every run", _dict(summary.get("latency_mm")))]
    groups += [(mode, _dict(d)) for mode, d in per_feed(summary, "latency_mm").items() if mode]
    for kind in _dict(summary.get("latency_mm")):
        for group, latency in groups:
            d = _dict(latency.get(kind))
            if not d:
                continue
            quantiles = [(_num(d.get(k)), "num") for k in ("p50", "p95", "max")]
            lines.append((KIND_WORDS.get(kind, kind), group, (_value(d.get("n")), "num"),
                          *quantiles))  # fmt: skip
    # per run, the worse of a kind's transitions (two cortices are entered): runs, not
    # transitions
    headers = ["transition", "feed", "runs (count)", "p50 (mm)", "p95 (mm)", "max (mm)"]
    table = _table(headers, lines, "latency")
    # the known kinds in the order the bit meets them, then any other the rows carry
    seen = {k.removeprefix("latency_mm:") for r in rows for k in r if k.startswith("latency_mm:")}
    kinds = list(KIND_WORDS) + sorted(seen - set(KIND_WORDS))
    values = {
        k: [x for r in rows if (x := _float(r.get(f"latency_mm:{k}"))) is not None] for k in kinds
    }
    kinds = [k for k in kinds if values[k]]
    if not kinds:
        return table
    fig = Figure(figsize=(6.4, 3.4))
    ax = fig.subplots()
    # upright boxes, the default: `vert` is deprecated from 3.11, `orientation` new in 3.10
    ax.boxplot([values[k] for k in kinds])
    ax.set_xticks(
        range(1, len(kinds) + 1),
        [_label(f"{_wrap(KIND_WORDS.get(k, k))}\n({len(values[k])} runs)") for k in kinds],
    )
    ax.set_ylabel("depth from the transition\nto its detection (mm)")
    text = ", ".join(f"{KIND_WORDS.get(k, k)}: median {np.median(values[k]):.2f} mm" for k in kinds)
    return _join(
        table,
        _figure(
            fig,
            f"Box plot of the detection latency in mm per transition; {text}.",
            "Detection latency in depth, per run the worse of a kind's transitions (of the two "
            "cortices' entries, the slower): the box spans the middle half of the "
            "runs, the line is the median, the whiskers reach 1.5 box lengths, "
            "circles are runs beyond them.",
        ),
    )


def _exit_latency(lat: Any) -> str:
    """p50 / p99 of a sweep point's exit latency and its runs, or a dash (no run stopped at
    its exit)."""
    lat = _dict(lat)
    p50, p99 = _float(lat.get("p50")), _float(lat.get("p99"))
    if p50 is None or p99 is None:
        return DASH
    return f"{p50:.2f} / {p99:.2f} ({_value(lat.get('runs'))})"


def per_feed(obj: dict, key: str) -> dict[str, Any]:
    """``obj[key]`` per feed where its runs had two feeds (pooled, a percentile can fall
    between a robot's latencies and a hand's, a millimetre or ten times larger, and hide
    both), else the pooled one under ""; for a campaign's summary or a sweep point."""
    by_feed = _dict(obj.get("by_feed"))
    if len(by_feed) > 1:
        return {mode: _dict(f).get(key) for mode, f in by_feed.items()}
    return {"": obj.get(key)}


def _label_points(ax, xy: list[tuple[float, float, Any]]) -> None:
    """Each point's value beside it; a label on a point near one already labelled goes below
    it, not over it (a review: "0.12" over "0.15"); the axes' spans set what "near" is."""
    span_x = max(1e-9, max(p[0] for p in xy) - min(p[0] for p in xy))
    span_y = max(1e-9, max(p[1] for p in xy) - min(p[1] for p in xy))
    placed: list[tuple[float, float]] = []
    for x, y, v in xy:
        near = any(abs(x - a) < 0.06 * span_x and abs(y - b) < 0.08 * span_y for a, b in placed)
        ax.annotate(_label(_value(v)), (x, y), textcoords="offset points",
                    xytext=(5, -12) if near else (5, 5))  # fmt: skip
        placed.append((x, y))


def _sweep(summary: dict) -> str:
    sw = _dict(summary.get("threshold_sweep"))
    points = [p for p in sw.get("points") or [] if isinstance(p, dict)]
    if not points:
        return NONE
    name, nominal = str(sw.get("parameter", "threshold")), _float(sw.get("nominal"))
    values = [v for v in sw.get("own_values") or [] if _float(v) is not None]
    # a drawn parameter has a value a run: its range then, not a list of them (a review)
    own = ", ".join(_value(v) for v in values) if len(values) <= 4 else (
        f"{_value(min(values))} to {_value(max(values))}, {len(values)} values")  # fmt: skip
    relative = bool(sw.get("relative"))
    head = f"{name}, multiple of each run's own value ({own})" if relative else _unit(name)
    latencies = [per_feed(p, "exit_latency_mm") for p in points]
    columns = sorted({mode for lat in latencies for mode in lat})  # "": every run, pooled
    past = "the tip past the exit at the setting's first breakthrough event, p50 / p99 (mm; runs)"
    table = _table(
        [
            head,
            "detection rate (%)",
            "false stops (% of runs)",
            "runs stopped falsely (count)",
            "runs not decided by the end of the record (count: where the runs' own detector "
            "stopped it, counted missed; where it ran to its end, left out as undecided)",
            *(f"{mode} feed: {past}" if mode else past for mode in columns),
        ],
        [
            (
                (_value(p.get("value")), "num"),
                (_pct(p.get("detection_rate")), "num"),
                (_pct(p.get("false_stop_rate")), "num"),
                (_value(p.get("runs_with_false_stops")), "num"),
                (_value(p.get("unscorable")), "num"),
                *((_exit_latency(lat.get(mode)), "num") for mode in columns),
            )
            for p, lat in zip(points, latencies, strict=True)
        ],
        "sweep",
    )
    if sw.get("note"):
        table += f"<p>{html.escape(str(sw['note']))}</p>"
    swept, total = _float(sw.get("runs")), _float(summary.get("runs"))
    if swept is not None and total is not None and swept < total:
        table += (
            f"<p>Over {_value(sw.get('runs'))} of the {_value(summary.get('runs'))} runs; the "
            f"others: {NO_TRACE}.</p>"
        )
    agree = _dict(sw.get("check"))
    if agree.get("runs"):
        table += (
            f"<p>At the nominal value the offline re-scoring gives the runs' own detections "
            f"and stops in {_value(agree.get('runs_agreeing'))} of "
            f"{_value(agree.get('runs'))} runs.</p>"
        )
    xy = [
        (_float(p.get("false_stop_rate")), _float(p.get("detection_rate")), p.get("value"))
        for p in points
    ]
    xy = [(100 * x, 100 * y, v) for x, y, v in xy if x is not None and y is not None]
    if not xy:
        return table
    fig = Figure(figsize=(6.4, 3.6))
    ax = fig.subplots()
    ax.plot([p[0] for p in xy], [p[1] for p in xy], "o-", color=COLOURS[0], label="every run")
    feeds = sorted({m for p in points for m in _dict(p.get("by_feed"))})
    for n, mode in enumerate(feeds, start=1):  # a hand's and a robot's runs trade differently
        mine = [_dict(_dict(p.get("by_feed")).get(mode)) for p in points]
        fx = [_float(m.get("false_stop_rate")) for m in mine]
        fy = [_float(m.get("detection_rate")) for m in mine]
        keep = [(100 * x, 100 * y) for x, y in zip(fx, fy, strict=True)
                if x is not None and y is not None]  # fmt: skip
        if keep:
            ax.plot(*zip(*keep, strict=True), ".--", color=COLOURS[n % len(COLOURS)],
                    label=f"{mode} feed")  # fmt: skip
    ax.margins(0.12)  # room for the labels of the points at the edges
    _label_points(ax, xy)
    for x, y, v in xy:
        if nominal is not None and _float(v) is not None and math.isclose(_float(v), nominal):
            ax.plot([x], [y], "s", ms=12, mfc="none", mec="black", label=f"nominal ({_value(v)})")
    ax.set_xlabel("false stops (% of runs)")
    ax.set_ylabel("detection rate (%)")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="lower right")
    if relative:
        where = (f"the value is a multiple of each run's own ({own}: the runs' variants differ), "
                 "the square marks 1, each run's own")  # fmt: skip
    elif own:
        where = (f"the values replace each run's own ({own}: the runs' variants differ), so no "
                 "point is the nominal")  # fmt: skip
    else:
        where = "the square marks the nominal value" if nominal is not None else "no nominal given"
    return table + _figure(
        fig,
        f"Detection rate in % against false stops in % of runs, over {_label(name)}.",
        f"Each point is one value of {name} (its label); {where}. Up and to the left is better. "
        "Re-scored offline over the stored estimates: a run whose record ended (its own "
        "detector stopped the drill) before a setting decided counts as a missed breakthrough "
        "and no false stop (the table says how many), so on that side both rates are lower "
        "bounds, and the table's distance past the exit, taken over the runs that decided "
        "(the quicker ones), reads low.",
    )


def _drivers(summary: dict) -> str:
    """The drivers over every run, then per feed (a feed's own draws drive it alone)."""
    out = _drivers_table(_dict(summary.get("drivers")))
    left = "".join(f"; {html.escape(str(k))}: {html.escape(str(v))}"
                   for k, v in _dict(summary.get("drivers_left_out")).items())  # fmt: skip
    least = html.escape(str(summary.get("drivers_min_runs", "a few")))
    out += (f"<p>A dash: no correlation given, where fewer than {least} runs had the outcome "
            f"or lacked it, or where it did not vary{left}.</p>")  # fmt: skip
    for mode, drivers in _dict(summary.get("drivers_by_feed")).items():
        out += f"<h3>{html.escape(str(mode))} feed</h3>" + _drivers_table(_dict(drivers))
    return out


def _drivers_table(drivers: dict) -> str:
    def order(item: tuple[str, Any]) -> tuple[bool, float]:
        rho = _float(_dict(item[1]).get("plunge"))
        return rho is None, -abs(rho or 0.0)  # the strongest first, those without rho last

    items = sorted(drivers.items(), key=order)
    rows = [
        (
            _unit(str(k).removeprefix("draw:")),
            (_num(_dict(d).get("plunge")), "num"),
            (_num(_dict(d).get("missed")), "num"),
            (_num(_dict(d).get("false_stop")), "num"),
        )
        for k, d in items
    ]
    return _table(
        ["drawn value", "with the plunge (rho)", "with missed transitions (rho)",
         "with false stops (rho)"],
        rows,
        "drivers",
    )  # fmt: skip


def _missed(r: dict) -> str:
    """A run's missed transitions: those its tip reached less those detected (a dash for a
    run that has no such count, one that failed before it ran)."""
    kinds = [k.removeprefix("reached:") for k in r if k.startswith("reached:") and r[k] is not None]
    if not kinds:
        return DASH
    return str(
        sum(
            int(_float(r.get(f"reached:{k}")) or 0) - int(_float(r.get(f"detected:{k}")) or 0)
            for k in kinds
        )
    )


def _outcome(r: dict) -> str:
    """How the run ended, in words (a review: a complete breakthrough or a missed exit left
    the column blank)."""
    if r.get("error"):
        return "failed"
    if r.get("undecided"):
        return "undecided"
    if r.get("false_stop"):
        return "false stop"
    if r.get("stopped_by") == "depth":
        return "depth stop"
    if r.get("plunge_mm") is None:  # no far cortex on the path
        return ""
    words = []
    if _float(r.get("detected:breakthrough")):  # a row from before "stopped": it stopped
        words.append("exit seen, no stop" if r.get("stopped") is False else "stopped at the exit")
    elif _float(r.get("reached:breakthrough")):
        words.append("exit missed")
    if r.get("breakthrough_complete"):
        words.append("complete breakthrough")
    return ", ".join(words)


def _worst(rows: list[dict]) -> str:
    # an undecided run's plunge is not scored (its record ended before its outcome)
    by_plunge = sorted(
        (r for r in rows if _float(r.get("plunge_mm")) is not None and not r.get("undecided")),
        key=lambda r: -_float(r["plunge_mm"]),
    )[:10]
    shown = {id(r) for r in by_plunge}
    # and the first ten false stops, runs with a miss and undecided runs (a review: a false
    # stop was nowhere in the report), then every failed run
    for worse in (lambda r: bool(r.get("false_stop")), lambda r: _missed(r) not in (DASH, "0"),
                  lambda r: bool(r.get("undecided"))):  # fmt: skip
        more = [r for r in rows if worse(r) and id(r) not in shown][:10]
        by_plunge += more
        shown |= {id(r) for r in more}
    chosen = by_plunge + [r for r in rows if r.get("error") and id(r) not in shown]
    keys = sorted({k for r in rows for k in r if k.startswith("draw:")})
    headers = [
        "run",
        *[_unit(k[len("draw:") :]) for k in keys],
        "plunge (mm)",
        "outcome",
        "false events (count)",
        "missed transitions (count)",
        "error",
    ]
    body = [
        (
            (_value(r.get("run")), "num"),
            *[(_value(r.get(k)), "num") for k in keys],
            (_num(r.get("plunge_mm")), "num"),
            _outcome(r),
            (_value(r.get("false_events")), "num"),
            (_missed(r), "num"),
            r.get("error") or "",
        )
        for r in chosen
    ]
    return _table(headers, body, "worst")


def write_report(path: Path, spec_text: str, summary: dict, rows: list[dict]) -> None:
    """Write a campaign's report as one self-contained HTML file, whole or not at all.

    Parameters
    ----------
    path : Path
        The HTML file to write (its folder must exist).
    spec_text : str
        The campaign spec as given (TOML), shown at the end.
    summary : dict
        The campaign's summary (:func:`drillsense.campaign.summary`). Every key is optional
        and any value may be None: a section without data says "none".
    rows : list of dict
        One row per run as stored (``run``, ``draw:<key>``, ``plunge_mm``, ``false_events``,
        ``reached:<kind>``, ``detected:<kind>``, ``latency_mm:<kind>``, ``error``); any value
        may be None.

    Notes
    -----
    The same inputs give a byte-identical file: no date is written and the figures' PNGs
    carry no time or software stamp.
    """
    name = str(summary.get("name") or "")
    runs, errors = _value(summary.get("runs")), _value(summary.get("errors"))
    sections = [
        ("Acceptance", _acceptance(summary)),
        ("Detection", _detection(summary)),
        ("False events", _false_events(summary)),
        ("Plunge past the far cortex", _join(_plunge_table(summary), _plunge_figure(rows))),
        ("Latency", _latency(summary, rows)),
        ("Threshold sweep", _sweep(summary)),
        ("What drives the plunge and the misses", _drivers(summary)),
        ("Worst runs", _worst(rows)),
        ("Spec", f"<pre>{html.escape(spec_text)}</pre>" if spec_text.strip() else NONE),
    ]
    body = "".join(f"<h2>{html.escape(title)}</h2>{part}" for title, part in sections)
    title = html.escape(f"Campaign {name}".strip())
    text = (
        f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{title}</title><style>{STYLE}</style></head><body><h1>{title}</h1>"
        f"<p>{html.escape(runs)} runs, {html.escape(errors)} with an error.</p>"
        f"{body}</body></html>\n"
    )
    with atomic(Path(path)) as tmp:
        tmp.write_text(text, encoding="utf-8")
