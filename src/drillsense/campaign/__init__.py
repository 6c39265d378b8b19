"""Campaigns: many varied drillings of one base scenario, stored as they finish, summarised.

* :mod:`.spec`: the spec and run k's draw, from (seed, k) alone;
* :mod:`.runs`: one batch of runs, each a row with its compact trace;
* :mod:`.executors`: the local cores or a Dask cluster, resume;
* :mod:`.storage`: the Parquet parts, the campaign's identity, rows and traces read back;
* :mod:`.summary`: rates with Wilson intervals (counted over runs), plunge and latency,
  drivers, acceptance;
* :mod:`.sweep`: the detector re-scored offline over the stored traces;
* :mod:`.outputs`: ``campaign.json`` and ``campaign.html``.
"""

from .executors import ClusterError, run_campaign
from .outputs import write_outputs
from .runs import row_of, run_batch
from .spec import KINDS, SpecError, draw_values, load_spec, scenario_of
from .storage import read_rows, read_traces, stored_runs
from .summary import clustered_wilson, drivers, summary, wilson
from .sweep import sweep

__all__ = [
    "KINDS",
    "ClusterError",
    "SpecError",
    "clustered_wilson",
    "draw_values",
    "drivers",
    "load_spec",
    "read_rows",
    "read_traces",
    "row_of",
    "run_batch",
    "run_campaign",
    "scenario_of",
    "stored_runs",
    "summary",
    "sweep",
    "wilson",
    "write_outputs",
]
