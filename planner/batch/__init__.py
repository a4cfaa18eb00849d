"""Batch runs: many scenarios, one results table, safe to leave overnight.

:func:`run_batch` plans every scenario of a set of files, folders and globs
(``repeat`` times each) on a local process pool
(:class:`concurrent.futures.ProcessPoolExecutor`) or, given a scheduler
address, on a Dask distributed cluster. Both engines run the same worker
function, :func:`run_one`, which takes and returns plain data.

Output folder layout::

    OUTDIR/<key>.json        the plan file of each run (planner.planfile)
    OUTDIR/runs/<key>.json   the run's record: its results row, as JSON
    OUTDIR/results.csv       one row per record, rebuilt from the records
    OUTDIR/ompl/<family>.log the records in OMPL's benchmark log format

Crash safety: the plan file is written atomically (temporary file and
:func:`os.replace`) by the worker; the record is written atomically by the
driver only after that; ``results.csv`` is rebuilt from the records,
atomically, every few seconds and at the end. ``kill -9`` at any moment
therefore leaves whole files only, and a rerun of the same command skips
every run whose record exists (for the same scenario file, seed and time
limit). To redo one run, delete its record. ``results.csv`` lists every
record in the folder.

Run keys: the scenario file's stem, plus ``.<repeat>`` when ``repeat > 1``.
Files with the same stem in different folders are told apart by prefixing
as many parent folder names as needed, joined by ``__``
(``a/x.yaml`` and ``b/x.yaml`` become ``a__x`` and ``b__x``).

Seeds: run ``r`` (0-based) of a scenario uses seed ``base + r``, where
``base`` is ``seed`` if given and the scenario's own ``planner.seed``
otherwise; the seed used is in the row.

Families: a run's family, used by :func:`summarize` and the OMPL logs, is
the name of the folder holding its scenario file (``planner generate``
writes one family per folder).

Guards: in a local pool a run still going ``soft_guard(limit)`` seconds
after it started is interrupted inside the worker; a worker still busy
``hard_guard(limit)`` seconds after the start is killed. Both give a row
with status ``timeout``. A worker process that dies (a segfault) breaks the
pool: the pool is restarted, the runs in flight re-queued, and suspects are
re-run one at a time; a run that breaks the pool twice is recorded as
``crashed``. On Dask, a run past its hard guard is cancelled and recorded as
``timeout`` (the worker thread cannot be killed and runs to its end), and a
run that kills its workers is ``crashed`` once Dask gives up on it
(``distributed.scheduler.allowed-failures``). Paths are absolute, so remote
workers need the same file system.

The modules, in the order a batch runs: :mod:`.runs` (what to run),
:mod:`.worker` (one run), :mod:`.records` and :mod:`.ompl_logs` (what is
written), :mod:`.progress`, the engines :mod:`.local` and :mod:`.cluster`,
:mod:`.driver` (:func:`run_batch`) and :mod:`.summary`.
"""

from __future__ import annotations

from .driver import CSV_EVERY_S as CSV_EVERY_S
from .driver import BatchResult, run_batch
from .local import PREFETCH as PREFETCH
from .local import START_FAILURES as START_FAILURES
from .ompl_logs import write_ompl_logs
from .records import OMPL_DIR as OMPL_DIR
from .records import RESULTS_CSV as RESULTS_CSV
from .records import RUNS_DIR as RUNS_DIR
from .records import load_records, write_results_csv
from .runs import SCENARIO_SUFFIXES as SCENARIO_SUFFIXES
from .runs import RESULT_FIELDS, RunSpec, RunStatus, collect_scenarios, hard_guard, plan_runs, soft_guard
from .summary import FamilySummary, format_summary, summarize
from .worker import FAULT_ENV as FAULT_ENV
from .worker import run_one

__all__ = [
    "RunStatus",
    "RESULT_FIELDS",
    "RunSpec",
    "BatchResult",
    "FamilySummary",
    "collect_scenarios",
    "plan_runs",
    "run_one",
    "run_batch",
    "soft_guard",
    "hard_guard",
    "load_records",
    "write_results_csv",
    "write_ompl_logs",
    "summarize",
    "format_summary",
]
