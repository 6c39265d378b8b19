"""The campaign's HTML report: self-contained, reproducible, tolerant of missing data, and read
back in a real browser (headless Chromium) without errors and with every figure decoded."""

import copy
import re
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from drillsense.io.campaign_report import DASH, KIND_WORDS, write_report

CHROMIUM = Path("/usr/bin/chromium")
# the machine's network is closed: these stop Chromium's own background connections
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
]
KINDS = ("enter_cortical", "enter_cancellous", "breakthrough")
SPEC = """name = "synthetic"
base = "femur-human-robot"
runs = 30
[draw]
"feed.rate_mm_s" = { dist = "uniform", low = 0.7, high = 1.5 }
"feed.mode" = { dist = "choice", values = ["robot", "hand"] }
"""
FIGURES = 3  # plunge, latency, threshold sweep


def synthetic_rows(n: int = 30) -> list[dict]:
    """Rows as a campaign stores them, with a few None values, both feed modes and one error."""
    rng = np.random.default_rng(7)
    rows = []
    for k in range(n):
        rate = float(rng.uniform(0.7, 1.5))
        row = {
            "run": k,
            "draw:feed.rate_mm_s": rate,
            "draw:feed.mode": "robot" if k % 2 == 0 else "hand",
            "feed_mode": "robot" if k % 2 == 0 else "hand",
            "draw:bone.strength_std": float(rng.uniform(0.05, 0.15)),
            "draw:sim.seed": 1000 + k,
            "error": "",
            "false_events": int(k % 7 == 3),
            "plunge_mm": 0.3 + 0.4 * rate + float(rng.normal(0, 0.05)),
            "breakthrough_complete": k % 5 == 0,
        }
        for kind in KINDS:
            row[f"reached:{kind}"] = 2 if kind == "enter_cortical" else 1
            row[f"detected:{kind}"] = row[f"reached:{kind}"] - int(k % 11 == 4)
            row[f"latency_mm:{kind}"] = float(rng.uniform(0.05, 0.6))
        rows.append(row)
    rows[5]["plunge_mm"] = None
    rows[8]["latency_mm:breakthrough"] = None
    rows[12]["draw:bone.strength_std"] = None
    del rows[14]["latency_mm:enter_cancellous"]
    rows[20] = {
        "run": 20,
        "draw:feed.rate_mm_s": 1.1,
        "draw:feed.mode": "hand",
        "error": "layer.2.thickness_mm: <b>negative</b> & refused",
    }
    return rows


def quantiles(x: list[float]) -> dict:
    return {
        q: float(np.percentile(x, p))
        for q, p in (("p50", 50), ("p95", 95), ("p99", 99), ("max", 100))
    }


@pytest.fixture
def campaign() -> tuple[dict, list[dict]]:
    rows = synthetic_rows()
    ok = [r for r in rows if not r["error"]]
    detection = {}
    for kind in KINDS:
        n = sum(r[f"reached:{kind}"] for r in ok)
        k = sum(r[f"detected:{kind}"] for r in ok)
        detection[kind] = {"reached": n, "detected": k, "rate": k / n, "ci95": [0.8, 0.99]}
    detection["breakthrough"]["ci95"] = [None, None]  # as the Wilson interval of 0 of 0 gives
    by_feed = {}
    for mode in ("robot", "hand"):
        mine = [r for r in ok if r["draw:feed.mode"] == mode]
        plunge = [r["plunge_mm"] for r in mine if r["plunge_mm"] is not None]
        by_feed[mode] = {
            "runs": len(mine),
            "plunge_mm": quantiles(plunge),
            "breakthrough_complete": sum(r["breakthrough_complete"] for r in mine),
        }
    summary = {
        "name": "synthetic",
        "runs": len(rows),
        "errors": 1,
        "acceptance": [
            {"name": "breakthrough detected", "target": ">= 99 %", "value": "96.6 %", "met": False},
            {"name": "plunge p99", "target": "<= 1.0 mm", "value": "0.98 mm", "met": True},
            {"name": "runs per second", "target": ">= 3", "value": "n/a", "met": None},
        ],
        "detection": detection,
        "false_events_per_run": 0.14,
        "runs_with_false_events": 4,
        "false_events_per_10mm": 0.05,
        "false_stops": 1,
        "plunge_mm": quantiles([r["plunge_mm"] for r in ok if r["plunge_mm"] is not None]),
        "breakthrough_complete": sum(r["breakthrough_complete"] for r in ok),
        "by_feed": by_feed,
        "latency_mm": {kind: {"n": 28, "p50": 0.3, "p95": 0.55, "max": 0.6} for kind in KINDS},
        "threshold_sweep": {
            "parameter": "detector.drift",
            "nominal": 0.2,
            "points": [
                {
                    "value": v,
                    "detection_rate": d,
                    "false_stop_rate": f,
                    "runs_with_false_stops": n,
                    "exit_latency_mm": lat,
                }
                for v, d, f, n, lat in [
                    (0.1, 0.995, 0.2, 9, None),  # no run stopped at its exit
                    (0.15, 0.99, 0.1, 6, {"p50": 0.5, "p99": 0.7, "runs": 20}),
                    (0.2, 0.97, 0.03, 4, {"p50": 0.64, "p99": 0.78, "runs": 25}),
                    (0.3, 0.9, 0.0, 1, {"p50": 0.72, "p99": 0.82, "runs": 29}),
                    (0.4, 0.8, 0.0, 0, {"p50": 0.76, "p99": float("nan"), "runs": 30}),
                ]
            ],
        },
        "drivers": {
            "feed.rate_mm_s": {"plunge": 0.91, "missed": 0.05},
            "bone.strength_std": {"plunge": -0.12, "missed": 0.33},
            "sim.seed": {"missed": 0.01},
        },
    }
    return summary, rows


def section(text: str, title: str) -> str:
    """The HTML between a section's heading and the next one."""
    return text.split(f"<h2>{title}</h2>", 1)[1].split("<h2>", 1)[0]


class TagBalance(HTMLParser):
    """Every opened element closed in order (void elements aside): a file a browser need not
    repair."""

    VOID = {"meta", "img", "br", "link"}

    def __init__(self) -> None:
        super().__init__()
        self.stack: list[str] = []
        self.bad: list[str] = []

    def handle_starttag(self, tag, attrs):
        if tag not in self.VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag):
        if not self.stack or self.stack.pop() != tag:
            self.bad.append(tag)


def assert_well_formed(text: str) -> None:
    checker = TagBalance()
    checker.feed(text)
    checker.close()
    assert checker.bad == [] and checker.stack == []


def test_report_is_self_contained_and_reproducible(tmp_path, campaign):
    summary, rows = campaign
    a, b = tmp_path / "a.html", tmp_path / "b.html"
    write_report(a, SPEC, summary, rows)
    write_report(b, SPEC, summary, rows)
    text = a.read_text(encoding="utf-8")
    for needle in ("http://", "https://", 'src="//', "<link", "<script src"):
        assert needle not in text, needle
    assert a.read_bytes() == b.read_bytes()
    assert_well_formed(text)
    assert len(re.findall(r'<img src="data:image/png;base64,', text)) == FIGURES
    assert "<b>negative</b>" not in text and "&lt;b&gt;negative&lt;/b&gt; &amp;" in text
    assert "<h1>Campaign synthetic</h1>" in text
    sweep = section(text, "Threshold sweep")
    assert "the tip past the exit" in sweep
    last_cells = re.findall(r"<td[^>]*>([^<]*)</td></tr>", sweep)
    # a dash where no run stopped at its exit, and where a p99 is not a number
    assert last_cells == [DASH, "0.50 / 0.70 (20)", "0.64 / 0.78 (25)", "0.72 / 0.82 (29)", DASH]
    assert "missed" in section(text, "Acceptance") and "not judged" in section(text, "Acceptance")
    assert sorted(tmp_path.iterdir()) == [a, b]  # no temporary file left


def test_the_sweeps_exit_latency_is_given_per_feed(tmp_path, campaign):
    """Where the runs had two feeds, a column each: a hand's latency, ten times a robot's,
    would hide the robot's trade-off in one pooled percentile."""
    summary, rows = campaign
    both = copy.deepcopy(summary)
    for p in both["threshold_sweep"]["points"]:
        p["by_feed"] = {
            "robot": {"exit_latency_mm": {"p50": 0.6, "p99": 0.8, "runs": 7}},
            "hand": {"exit_latency_mm": None},
        }
    path = tmp_path / "feeds.html"
    write_report(path, "", both, rows)
    sweep = section(path.read_text(encoding="utf-8"), "Threshold sweep")
    heads = re.findall(r"<th>([^<]*)</th>", sweep)
    assert heads[-2].startswith("hand feed: the tip past the exit")
    assert heads[-1].startswith("robot feed: the tip past the exit")
    cells = re.findall(r"<td[^>]*>([^<]*)</td><td[^>]*>([^<]*)</td></tr>", sweep)
    assert cells == [(DASH, "0.60 / 0.80 (7)")] * 5


def test_missing_optional_keys_say_none(tmp_path, campaign):
    summary, rows = campaign
    bare = copy.deepcopy(summary)
    for key in ("threshold_sweep", "latency_mm", "by_feed", "acceptance", "false_stops", "name"):
        del bare[key]
    bare["drivers"] = {}
    bare["false_events_per_10mm"] = None
    rows = [{k: v for k, v in r.items() if not k.startswith("latency_mm:")} for r in rows]
    rows[0]["plunge_mm"] = float("nan")  # as a Parquet column may hold it
    path = tmp_path / "bare.html"
    write_report(path, "", bare, rows)
    text = path.read_text(encoding="utf-8")
    assert_well_formed(text)
    for title in (
        "Acceptance",
        "Latency",
        "Threshold sweep",
        "What drives the plunge and the misses",
        "Spec",
    ):
        assert '<p class="none">none</p>' in section(text, title), title
    assert '<table id="plunge">' in section(text, "Plunge past the far cortex")
    assert text.count("<img ") == 1  # the plunge's histogram only
    write_report(path, "", {"detection": {}}, [])  # nothing at all: still a file
    assert "<h2>Worst runs</h2>" + '<p class="none">none</p>' in path.read_text(encoding="utf-8")


def test_report_reads_in_headless_chromium(tmp_path, campaign):
    """The file as a reader's browser shows it: no console error, every figure decoded, the
    main tables filled. Takes about 2 s (Chromium's start)."""
    from playwright.sync_api import sync_playwright  # the dev set (pip install -e '.[dev]')

    # make test installs it (.ci/chromium); where it cannot, this test says what is missing
    assert CHROMIUM.exists(), f"{CHROMIUM} is missing (Debian: apt-get install chromium)"
    summary, rows = campaign
    path = tmp_path / "report.html"
    write_report(path, SPEC, summary, rows)
    errors: list[str] = []
    with sync_playwright() as pw:
        # a short timeout: a hung browser fails in seconds, not at the runner's limit
        browser = pw.chromium.launch(
            executable_path=str(CHROMIUM), args=CHROMIUM_ARGS, timeout=30_000
        )
        try:
            page = browser.new_page()
            page.set_default_timeout(10_000)
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda exc: errors.append(str(exc)))
            page.goto(path.as_uri(), wait_until="load")
            images = page.eval_on_selector_all(
                "img", "els => els.map(e => [e.complete, e.naturalWidth, e.alt])"
            )
            rows_of = {
                name: page.locator(f"table#{name} tr").count()
                for name in ("detection", "plunge", "sweep", "worst")
            }
            shown = page.locator("figure img").count()
            captions = page.locator("figure figcaption").count()
        finally:
            browser.close()
    assert errors == []
    assert len(images) == shown == captions == FIGURES
    assert all(done and width > 0 and alt for done, width, alt in images), images
    # the worst runs: a header, the ten deepest plunges, the three runs with a miss (runs 4,
    # 15 and 26, none among those ten), the failed run
    assert rows_of == {"detection": 4, "plunge": 4, "sweep": 6, "worst": 15}


def test_the_latency_is_given_per_feed_beside_every_run(tmp_path, campaign):
    """Where the runs had two feeds, each transition's latency is given over every run and
    per feed (pooled, a percentile can fall between a robot's and a hand's)."""
    summary, rows = campaign
    both = copy.deepcopy(summary)
    both["by_feed"]["robot"]["latency_mm"] = {"breakthrough": {"n": 7, "p50": 0.61, "p95": 0.7,
                                                               "max": 0.8}}  # fmt: skip
    both["by_feed"]["hand"]["latency_mm"] = {"breakthrough": {"n": 5, "p50": 1.23, "p95": 9.9,
                                                              "max": 11.0}}  # fmt: skip
    path = tmp_path / "feeds.html"
    write_report(path, "", both, rows)
    table = section(path.read_text(encoding="utf-8"), "Latency")
    lines = [[re.sub(r"<[^>]+>", "", c).strip() for c in re.findall(r"<td[^>]*>(.*?)</td>", tr)]
             for tr in re.findall(r"<tr>(.*?)</tr>", table, re.S)]  # fmt: skip
    wanted = [c[1:4] for c in lines if c and c[0] == KIND_WORDS["breakthrough"]]
    assert wanted == [["every run", "28", "0.30"], ["robot", "7", "0.61"], ["hand", "5", "1.23"]]


def test_a_sweep_over_fewer_runs_than_the_campaign_says_over_how_many():
    """A failed run stores no trace: the sweep then covers only the others, and the report
    says over how many; over every run it says nothing."""
    from drillsense.io.campaign_report import _sweep

    point = {"value": 0.2, "detection_rate": 0.99, "false_stop_rate": 0.0,
             "runs_with_false_stops": 0, "unscorable": 0, "runs": 4}  # fmt: skip
    sweep = {"parameter": "detector.drift", "nominal": 0.2, "runs": 4, "points": [point]}
    assert "Over 4 of the 10 runs" in _sweep({"runs": 10, "threshold_sweep": sweep})
    assert "Over 4" not in _sweep({"runs": 4, "threshold_sweep": sweep})


def test_a_sweep_over_each_runs_own_value_says_so_and_keeps_its_heading_short():
    """Variants with their own drift: the values are multiples of each run's own, which the
    table's heading and the caption say, listing two values and, where the parameter was
    drawn run by run, their range (a second review found a heading of 7945 characters)."""
    from drillsense.io.campaign_report import _sweep

    point = {"value": 1.0, "detection_rate": 0.99, "false_stop_rate": 0.0,
             "runs_with_false_stops": 0, "unscorable": 0, "runs": 4}  # fmt: skip
    sweep = {"parameter": "detector.drift", "nominal": 1.0, "runs": 4, "points": [point],
             "relative": True, "own_values": [0.2, 0.35]}  # fmt: skip
    text = _sweep({"runs": 4, "threshold_sweep": sweep})
    assert "multiple of each run&#x27;s own value (0.2, 0.35)" in text
    drawn = [0.15 + 1e-4 * k for k in range(1000)]
    text = _sweep({"runs": 4, "threshold_sweep": {**sweep, "own_values": drawn}})
    assert "(0.15 to 0.2499, 1000 values)" in text and "0.1501" not in text
