"""A finished campaign's files: ``campaign.json`` (the spec and the summary, the threshold
sweep in it) and ``campaign.html`` (the report a surgeon-engineer reads)."""

from __future__ import annotations

from pathlib import Path

from ..io.campaign_report import write_report
from ..io.output import write_json
from .storage import read_traces
from .summary import UNDECIDED, summary, undecided
from .sweep import check, sweep


def write_outputs(spec: dict, out: Path, rows: list[dict]) -> dict:
    """Summarise the stored rows, sweep the detector over the stored traces, write both files;
    returns the summary."""
    result = summary(rows, spec["name"], spec.get("targets"))
    options = spec.get("sweep", {})
    ran = {r["run"]: r for r in rows}  # a resume with fewer --runs than stored: those only
    # whether a record's bit went through: one that did not, with no stop, is undecided where
    # a setting sees no breakthrough (a review: the sweep scored those as no false stop)
    # (a path with no far cortex has no exit to wait for: never undecided, as in the summary)
    traces = [dict(tr, complete=ran[tr["run"]].get("breakthrough_complete") in (True, None))
              for tr in read_traces(out) if tr["run"] in ran]  # fmt: skip
    result["threshold_sweep"] = sweep(traces, options.get("parameter", "drift"),
                                      options.get("values"))  # fmt: skip
    result["threshold_sweep"]["check"] = check(traces, rows)
    plain = {k: v for k, v in spec.items() if k != "text"}
    write_json(out / "campaign.json", {"spec": plain, "summary": result})
    # the report lists undecided runs among the worst, as the summary scores them: no plunge,
    # no missed exit
    marked = [dict(r, **UNDECIDED, undecided=True) if undecided(r) else r for r in rows]
    write_report(out / "campaign.html", spec.get("text", ""), result, marked)
    return result
