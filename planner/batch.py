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
"""

from __future__ import annotations

import csv
import enum
import fnmatch
import glob
import io
import json
import math
import multiprocessing
import os
import queue
import signal
import socket
import threading
import time
from collections import deque
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor
from concurrent.futures import wait as futures_wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence, TextIO

import numpy as np

from ._arrays import plain as _plain
from .errors import BackendError, InputError, ScenarioError
from ._atomic import write_text_atomically
from .planfile import write_plan
from .warmup import warm_up
from .problem.scenario import (PlannerSettings, check_seed, check_time_limit, check_work_limit,
                               load_scenario)
from .pipeline import solve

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


class RunStatus(str, enum.Enum):
    """Outcome of one run: the plan's status, or why there is no plan."""

    OPTIMAL = "optimal"
    FEASIBLE = "feasible"
    NOT_FOUND = "not_found"
    INVALID = "invalid"  #: the scenario file failed validation (``error`` says why)
    ERROR = "error"  #: an exception while planning or writing
    TIMEOUT = "timeout"  #: past its guard; interrupted or killed
    CRASHED = "crashed"  #: the worker process died, twice

    @property
    def solved(self) -> bool:
        return self in (RunStatus.OPTIMAL, RunStatus.FEASIBLE)


#: Columns of ``results.csv``, in order; a record holds the same keys.
#: ``planning_time_s`` is the wall-clock time of the :func:`planner.solve`
#: call, ``wall_time_s`` that of the whole run in the worker (load, solve,
#: write the plan file). ``work_limit`` is the work limit the run had (the
#: batch's, else the scenario's; empty: none), ``work`` the units it spent
#: and ``stopped_by`` which limit ended it (``time``, ``work``, or empty);
#: they come last, so readers of the older columns by position still work.
RESULT_FIELDS = (
    "scenario", "family", "repeat", "seed", "status", "cost", "optimal_cost", "lower_bound",
    "optimality_gap", "eta", "n_robots", "n_obstacles", "planning_time_s", "wall_time_s",
    "collision_checks",
    "switches", "planner", "time_limit", "optimal_only", "attempts", "message", "error",
    "scenario_path", "plan_file", "work_limit", "work", "stopped_by",
)

SCENARIO_SUFFIXES = (".yaml", ".yml")
RESULTS_CSV = "results.csv"
RUNS_DIR = "runs"
OMPL_DIR = "ompl"
#: Rebuild results.csv at most this often while the batch runs (seconds).
CSV_EVERY_S = 2.0
#: Pool breaks before any run has returned after which the pool is deemed
#: unable to start (rather than recording every run as crashed).
START_FAILURES = 5
#: Runs in flight per local worker (the running one and one queued behind it).
PREFETCH = 2
#: Environment variable read by workers for test-only fault injection.
FAULT_ENV = "PLANNER_BATCH_FAULT"


def soft_guard(time_limit: float) -> float:
    """Seconds after which a run is interrupted inside its worker."""
    return time_limit + max(2.0, 0.5 * time_limit)


def hard_guard(time_limit: float) -> float:
    """Seconds after which the driver kills the worker running a run."""
    return soft_guard(time_limit) + max(2.0, 0.1 * time_limit)


# ---------------------------------------------------------------------------
# What to run.


@dataclass(frozen=True)
class RunSpec:
    """One run: scenario file ``scenario`` (absolute), repeat index, seeds.

    ``seed`` is the base seed (``None``: the scenario's own); the run uses
    ``seed + repeat``. ``time_limit`` ``None`` means the scenario's own, and
    so do ``optimal_only`` ``None`` (no waypoint fallback when true) and
    ``work_limit`` ``None`` (units of work, :mod:`planner.budget`).
    """

    key: str
    scenario: str
    family: str
    repeat: int = 0
    seed: int | None = None
    time_limit: float | None = None
    optimal_only: bool | None = None
    work_limit: int | None = None

    @property
    def run_seed(self) -> int | None:
        return None if self.seed is None else self.seed + self.repeat

    def task(self, outdir: Path) -> dict:
        """The plain-data argument of :func:`run_one`."""
        return {"key": self.key, "scenario": self.scenario, "family": self.family,
                "repeat": self.repeat, "seed": self.seed, "time_limit": self.time_limit,
                "optimal_only": self.optimal_only, "work_limit": self.work_limit,
                "plan_path": str(outdir / f"{self.key}.json")}


def _has_magic(s: str) -> bool:
    return any(c in s for c in "*?[")


def _scenarios_in(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*") if p.suffix in SCENARIO_SUFFIXES and p.is_file())


def collect_scenarios(inputs: Iterable[str | os.PathLike]) -> list[Path]:
    """Scenario files named by ``inputs``: files, folders (searched
    recursively for ``*.yaml`` / ``*.yml``) and glob patterns.

    Returns absolute paths, each once, in the order first named.

    Raises
    ------
    InputError
        An input that does not exist, a glob or folder that matches nothing.
    """
    out: dict[Path, None] = {}
    for item in inputs:
        text = os.fspath(item)
        if _has_magic(text) and not Path(text).exists():
            matches = [Path(m) for m in sorted(glob.glob(text, recursive=True))]
            if not matches:
                raise InputError(f"{text}: the pattern matches no file")
        else:
            matches = [Path(text)]
        for path in matches:
            if path.is_dir():
                found = _scenarios_in(path)
                if not found and not _has_magic(text):
                    raise InputError(f"{path}: no scenario files (*.yaml, *.yml) in this folder")
                out.update(dict.fromkeys(p.resolve() for p in found))
            elif path.exists():
                out[path.resolve()] = None
            else:
                raise InputError(f"{path}: no such file or folder")
    return list(out)


def _base_keys(paths: Sequence[Path]) -> list[str]:
    """Stems, with parent folder names prefixed where stems collide."""
    keys = [p.stem for p in paths]
    groups: dict[str, list[int]] = {}
    for i, k in enumerate(keys):
        groups.setdefault(k, []).append(i)
    for members in groups.values():
        if len(members) == 1:
            continue
        depth = max(len(paths[i].parts) for i in members)
        for k in range(1, depth + 1):
            labels = ["__".join(paths[i].parts[-k - 1:-1] + (paths[i].stem,)) for i in members]
            if len(set(labels)) == len(labels):
                break
        else:  # same folder, same stem: x.yaml and x.yml
            labels = ["__".join(paths[i].parts[1:-1] + (paths[i].name.replace(".", "_"),))
                      for i in members]
        for i, label in zip(members, labels):
            keys[i] = label
    if len(set(keys)) != len(keys):
        dup = sorted(k for k in set(keys) if keys.count(k) > 1)[0]
        raise InputError(f"two scenario files map to the same run name {dup!r}; rename one")
    return keys


def plan_runs(paths: Sequence[Path], *, repeat: int = 1, seed: int | None = None,
              time_limit: float | None = None,
              optimal_only: bool | None = None,
              work_limit: int | None = None) -> list[RunSpec]:
    """The runs of a batch, in a deterministic order (see the module notes
    for keys and seeds).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> root = pathlib.Path(tempfile.mkdtemp())
    >>> for folder in ("dense", "sparse"):
    ...     (root / folder).mkdir()
    ...     _ = (root / folder / "s1.yaml").write_text("robots: []")
    >>> runs = plan_runs(collect_scenarios([root]), repeat=2, seed=10)
    >>> [(r.key, r.family, r.run_seed) for r in runs]  # doctest: +NORMALIZE_WHITESPACE
    [('dense__s1.0', 'dense', 10), ('dense__s1.1', 'dense', 11),
     ('sparse__s1.0', 'sparse', 10), ('sparse__s1.1', 'sparse', 11)]
    """
    if isinstance(repeat, bool) or not isinstance(repeat, int) or repeat < 1:
        raise InputError(f"repeat: expected an integer >= 1, got {_plain(repeat)!r}")
    if seed is not None:
        seed = check_seed(seed, "seed")
    if time_limit is not None:
        time_limit = check_time_limit(time_limit, "time_limit")
    if work_limit is not None:
        work_limit = check_work_limit(work_limit, "work_limit")
    paths = [Path(p) for p in paths]
    specs = []
    for path, key in zip(paths, _base_keys(paths)):
        for r in range(repeat):
            specs.append(RunSpec(key if repeat == 1 else f"{key}.{r}", str(path),
                                 path.parent.name, r, seed, time_limit, optimal_only, work_limit))
    return specs


# ---------------------------------------------------------------------------
# The worker function: plain data in, plain data out.


class _RunTimeout(BaseException):
    """Raised by the soft guard; a BaseException so ``except Exception`` in
    the planner cannot swallow it."""


def _base_row(task: Mapping) -> dict:
    row = dict.fromkeys(RESULT_FIELDS)
    row.update(scenario=task["key"], family=task["family"], repeat=task["repeat"],
               scenario_path=task["scenario"], time_limit=task.get("time_limit"),
               optimal_only=task.get("optimal_only"), work_limit=task.get("work_limit"),
               message="", error="", plan_file="", attempts=1)
    if task.get("seed") is not None:
        row["seed"] = task["seed"] + task["repeat"]
    return row


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _inject_fault(key: str) -> None:
    """Test-only fault injection, driven by ``$PLANNER_BATCH_FAULT``:
    ``KIND:PATTERN[;KIND:PATTERN...]`` with PATTERN an fnmatch pattern on the
    run key and KIND ``crash`` (segfault), ``hang`` (sleep with SIGALRM
    blocked, so only the hard guard stops it), ``sleep`` (sleep; the soft
    guard stops it), ``raise`` (RuntimeError) or ``slow`` (0.3 s pause)."""
    spec = os.environ.get(FAULT_ENV)
    if not spec:
        return
    for entry in spec.split(";"):
        kind, _, pattern = entry.partition(":")
        if not fnmatch.fnmatchcase(key, pattern or "*"):
            continue
        if kind == "crash":
            import ctypes

            ctypes.string_at(0)  # SIGSEGV
        elif kind == "hang":
            signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGALRM})
            time.sleep(3600)
        elif kind == "sleep":
            time.sleep(3600)
        elif kind == "raise":
            raise RuntimeError("injected fault")
        elif kind == "slow":
            time.sleep(0.3)


class _SoftGuard:
    """SIGALRM after ``seconds`` raises :class:`_RunTimeout` (main thread only;
    a Dask worker thread gets no soft guard)."""

    def __init__(self, seconds: float | None):
        self.seconds = seconds
        self.armed = (seconds is not None and hasattr(signal, "setitimer")
                      and threading.current_thread() is threading.main_thread())

    def __enter__(self):
        if self.armed:
            self.previous = signal.signal(signal.SIGALRM, self._fire)
            signal.setitimer(signal.ITIMER_REAL, self.seconds)
        return self

    def _fire(self, signum, frame):
        raise _RunTimeout()

    def __exit__(self, *exc):
        if self.armed:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, self.previous)
        return False


def run_one(task: Mapping[str, Any]) -> dict:
    """Plan one run and write its plan file; return its results row.

    Parameters
    ----------
    task : mapping
        Plain data from :meth:`RunSpec.task`: ``key``, ``scenario`` (path),
        ``family``, ``repeat``, ``seed`` (base or None), ``time_limit`` (or
        None), ``plan_path``.

    Returns
    -------
    dict
        The row, keys :data:`RESULT_FIELDS`. Never raises for a bad run: an
        invalid scenario gives status ``invalid``, any exception ``error``, a
        run past its soft guard ``timeout``, each with a one-line ``error``.
    """
    t0 = time.perf_counter()
    row = _base_row(task)
    limit = task.get("time_limit")
    try:
        guard = soft_guard(limit if limit is not None else PlannerSettings().time_limit)
        with _SoftGuard(guard) as soft:
            _inject_fault(task["key"])
            scenario = load_scenario(task["scenario"])
            if limit is None:  # the scenario's own limit: re-arm the guard for it
                limit = scenario.planner.time_limit
                if soft.armed:
                    signal.setitimer(signal.ITIMER_REAL, soft_guard(limit))
            row.update(n_robots=scenario.n_robots, n_obstacles=len(scenario.obstacles),
                       time_limit=limit)
            base = scenario.planner.seed if task.get("seed") is None else task["seed"]
            row["seed"] = base + task["repeat"]
            t_solve = time.perf_counter()
            plan = solve(scenario, time_limit=limit, seed=row["seed"],
                         optimal_only=task.get("optimal_only"), work_limit=task.get("work_limit"))
            # Measured here, not plan.stats.time_s: the same clock for every
            # status, including the fallback phases of solve().
            row["planning_time_s"] = time.perf_counter() - t_solve
            row.update(
                status=plan.status.value, message=plan.message,
                cost=plan.cost if plan.success else None, optimal_cost=plan.optimal_cost,
                optimality_gap=plan.optimality_gap if plan.success else None,
                lower_bound=plan.lower_bound, eta=plan.steps.eta,
                collision_checks=plan.stats.collision_checks,
                switches=plan.stats.switches, planner=plan.stats.planner,
                work_limit=plan.scenario.planner.work_limit, work=plan.stats.extra.get("work"),
                stopped_by=plan.stats.extra.get("stopped_by"))
            write_plan(plan, task["plan_path"])
            row["plan_file"] = Path(task["plan_path"]).name
    except ScenarioError as exc:
        row.update(status=RunStatus.INVALID.value, error=" ".join(str(exc).split()))
    except _RunTimeout:
        row.update(status=RunStatus.TIMEOUT.value, plan_file="",
                   error=f"interrupted after {time.perf_counter() - t0:.1f} s "
                         f"(time limit {limit} s)")
    except Exception as exc:  # noqa: BLE001 - isolation: every failure is a row
        row.update(status=RunStatus.ERROR.value, plan_file="", error=_one_line(exc))
    row["wall_time_s"] = time.perf_counter() - t0
    return row


def _failed_row(spec: RunSpec, status: RunStatus, error: str, attempts: int) -> dict:
    row = _base_row({"key": spec.key, "scenario": spec.scenario, "family": spec.family,
                     "repeat": spec.repeat, "seed": spec.seed, "time_limit": spec.time_limit,
                     "optimal_only": spec.optimal_only, "work_limit": spec.work_limit})
    row.update(status=status.value, error=error, attempts=attempts)
    return row


# ---------------------------------------------------------------------------
# Records and the results table.


def _record_path(outdir: Path, key: str) -> Path:
    return outdir / RUNS_DIR / f"{key}.json"


def load_records(outdir) -> dict[str, dict]:
    """The records of ``outdir/runs``, by run key (unreadable ones skipped)."""
    runs = Path(os.fspath(outdir)) / RUNS_DIR
    out = {}
    for path in sorted(runs.glob("*.json")) if runs.is_dir() else ():
        try:
            rec = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        if isinstance(rec, dict) and rec.get("scenario") == path.stem:
            out[path.stem] = rec
    return out


def _csv_value(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    return str(v)


def write_results_csv(records: Mapping[str, Mapping], path) -> None:
    """Write one row per record, sorted by run key, atomically."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(RESULT_FIELDS)
    for key in sorted(records):
        writer.writerow([_csv_value(records[key].get(f)) for f in RESULT_FIELDS])
    write_text_atomically(path, buf.getvalue())


def _remove_stale_temporaries(outdir: Path) -> None:
    """Temporary files left by a process killed mid-write (``.NAME.XXXX.tmp``)."""
    for folder in (outdir, outdir / RUNS_DIR, outdir / OMPL_DIR):
        for tmp in folder.glob(".*.tmp") if folder.is_dir() else ():
            try:
                tmp.unlink()
            except FileNotFoundError:
                pass


# ---------------------------------------------------------------------------
# OMPL benchmark logs.
#
# We write the text log (not the database) that OMPL's
# ``ompl_benchmark_statistics.py`` (``ompl.tools.readBenchmarkLog``) turns
# into the SQLite database Planner Arena plots, so this module needs no OMPL:
# one experiment (= one family) per file, one planner, one line per run with
# ``; ``-separated values in the order of the property lines.

_OMPL_STATUS = tuple(s.value for s in RunStatus)
_OMPL_PROPERTIES = (  # (log name, type, row field or callable)
    ("time", "REAL", "planning_time_s"),
    ("solved", "BOOLEAN", lambda r: int(RunStatus(r["status"]).solved)),
    ("status", "ENUM", lambda r: _OMPL_STATUS.index(r["status"])),
    ("best cost", "REAL", "cost"),
    ("cost ratio", "REAL", lambda r: _ratio(r)),
    ("lower bound", "REAL", "lower_bound"),
    ("optimal cost", "REAL", "optimal_cost"),
    ("eta", "INTEGER", "eta"),
    ("robots", "INTEGER", "n_robots"),
    ("obstacles", "INTEGER", "n_obstacles"),
    ("collision checks", "INTEGER", "collision_checks"),
    ("switches", "INTEGER", "switches"),
    ("seed", "INTEGER", "seed"),
    ("repeat", "INTEGER", "repeat"),
    ("wall time", "REAL", "wall_time_s"),
)


def _ratio(row: Mapping) -> float | None:
    cost, lb = row.get("cost"), row.get("lower_bound")
    if cost is None or lb is None or not lb > 0:
        return None
    return cost / lb


def _ompl_log_text(family: str, rows: Sequence[Mapping], setup: str) -> str:
    from . import __version__

    limits = [r["time_limit"] for r in rows if r.get("time_limit") is not None]
    seeds = {r["seed"] for r in rows if r.get("seed") is not None}
    total = sum(r.get("wall_time_s") or 0.0 for r in rows)
    lines = [
        f"samedir-planner version {__version__}",
        f"Experiment {'_'.join(family.split()) or 'batch'}",  # one token: the parser keeps the last
        f"Running on {socket.gethostname() or 'localhost'}",
        f"Starting at {datetime.now(timezone.utc).strftime('%Y-%m-%d %H:%M:%S')}",
        "<<<|", setup.rstrip("\n"), "|>>>",
        f"{min(seeds) if seeds else 0} is the random seed",
        f"{max(limits) if limits else 0} seconds per run",
        "0 MB per run",
        f"{len(rows)} runs per planner",
        f"{total!r} seconds spent to collect the data",
        "1 enum type",
        "status|" + "|".join(_OMPL_STATUS),
        "1 planners",
        "samedir_solve",
        "0 common properties",
        f"{len(_OMPL_PROPERTIES)} properties for each run",
    ]
    lines += [f"{name} {kind}" for name, kind, _ in _OMPL_PROPERTIES]
    lines.append(f"{len(rows)} runs")
    for row in rows:
        values = []
        for _, kind, get in _OMPL_PROPERTIES:
            v = get(row) if callable(get) else row.get(get)
            values.append("" if v is None else (repr(float(v)) if kind == "REAL" else str(int(v))))
        lines.append("".join(f"{v}; " for v in values))
    lines.append(".")
    return "\n".join(lines) + "\n"


def write_ompl_logs(records: Mapping[str, Mapping], folder, *, setup: str = "") -> list[Path]:
    """Write ``folder/<family>.log``, one OMPL benchmark experiment per family.

    Turn them into the SQLite database Planner Arena plots with OMPL's own
    script: ``python -m ompl.ompl_benchmark_statistics folder/*.log -d
    benchmark.db`` (the test suite loads them with
    ``ompl.tools.readBenchmarkLog``). Properties per run: ``time`` (planning
    seconds), ``solved``, ``status`` (an enum of :class:`RunStatus`), ``best
    cost``, ``cost ratio`` (cost / lower bound), ``lower bound``, ``optimal
    cost``, ``eta``, ``robots``, ``obstacles``, ``collision checks``,
    ``switches``, ``seed``, ``repeat``, ``wall time``; missing values are
    empty (NULL).
    """
    folder = Path(os.fspath(folder))
    folder.mkdir(parents=True, exist_ok=True)
    families: dict[str, list] = {}
    for key in sorted(records):
        families.setdefault(records[key].get("family") or "batch", []).append(records[key])
    out = []
    for family, rows in sorted(families.items()):
        name = "".join(c if c.isalnum() or c in "-_." else "_" for c in family)
        path = folder / f"{name}.log"
        write_text_atomically(path, _ompl_log_text(family, rows, setup or f"family {family}"))
        out.append(path)
    return out


# ---------------------------------------------------------------------------
# Progress.


def _clock(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "--:--"
    s = int(round(seconds))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


class _Progress:
    """A redrawn progress line on a terminal, one log line per run otherwise."""

    def __init__(self, stream: TextIO | None, total: int, skipped: int):
        self.stream, self.total, self.done = stream, total, skipped
        self.failed, self.started, self.new = 0, time.monotonic(), 0
        self.tty = bool(stream is not None and getattr(stream, "isatty", lambda: False)())
        self._drawn = 0.0
        if stream is not None and skipped:
            self._write(f"planner batch: {skipped} of {total} runs already done, skipped\n")

    def _write(self, text: str) -> None:
        try:
            self.stream.write(text)
            self.stream.flush()
        except (OSError, ValueError):
            pass

    def _rate_eta(self) -> tuple[float, float]:
        elapsed = time.monotonic() - self.started
        rate = self.new / elapsed if elapsed > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else math.inf
        return rate, eta

    def update(self, row: Mapping) -> None:
        self.done += 1
        self.new += 1
        if not RunStatus(row["status"]).solved:
            self.failed += 1
        if self.stream is None:
            return
        rate, eta = self._rate_eta()
        if self.tty:
            now = time.monotonic()
            if now - self._drawn < 0.1 and self.done < self.total:
                return
            self._drawn = now
            width = 24
            filled = int(width * self.done / self.total) if self.total else width
            self._write(f"\r[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} "
                        f"({self.failed} unsolved)  {rate:.2f} runs/s  ETA {_clock(eta)} \x1b[K")
        else:
            t = row.get("planning_time_s")
            note = f" - {row['error']}" if row.get("error") else ""
            self._write(f"planner batch: [{self.done}/{self.total}] {row['scenario']}: "
                        f"{row['status']}" + (f" ({t:.3f} s)" if t is not None else "")
                        + f"{note}; {rate:.2f} runs/s, ETA {_clock(eta)}\n")

    def close(self) -> None:
        if self.stream is not None and self.tty:
            self._write("\n")


# ---------------------------------------------------------------------------
# The driver.


@dataclass(frozen=True)
class BatchResult:
    """What a batch did. ``counts`` maps status -> number of records."""

    outdir: Path
    total: int
    skipped: int
    ran: int
    counts: Mapping[str, int]
    wall_time_s: float
    results_csv: Path
    ompl_logs: tuple[Path, ...] = ()


class _Recorder:
    """Writes records and keeps results.csv fresh."""

    def __init__(self, outdir: Path, records: dict, progress: _Progress):
        self.outdir, self.records, self.progress = outdir, records, progress
        self._csv_at = time.monotonic()

    def __call__(self, row: dict) -> None:
        row = _json_safe(row)
        write_text_atomically(_record_path(self.outdir, row["scenario"]),
                           json.dumps(row, indent=1, allow_nan=False) + "\n")
        self.records[row["scenario"]] = row
        self.progress.update(row)
        if time.monotonic() - self._csv_at > CSV_EVERY_S:
            self.flush()

    def flush(self) -> None:
        write_results_csv(self.records, self.outdir / RESULTS_CSV)
        self._csv_at = time.monotonic()


def _is_done(spec: RunSpec, record: Mapping | None) -> bool:
    """A record of this very run: same scenario file, seed, time limit and
    fallback setting (a changed command line redoes the runs it changes)."""
    if record is None or record.get("scenario_path") != spec.scenario:
        return False
    if spec.optimal_only is not None and record.get("optimal_only") not in (None, spec.optimal_only):
        return False
    if spec.run_seed is not None and record.get("seed") not in (None, spec.run_seed):
        return False
    return spec.time_limit is None or record.get("time_limit") in (None, spec.time_limit)


def _run_limit(spec: RunSpec) -> float:
    """The time limit the driver's hard guard assumes for ``spec``."""
    if spec.time_limit is not None:
        return spec.time_limit
    try:
        return load_scenario(spec.scenario).planner.time_limit
    except ScenarioError:
        return PlannerSettings().time_limit


def _json_safe(row: dict) -> dict:
    """Plain JSON scalars: numpy scalars unwrapped, non-finite floats None."""
    out = {}
    for k, v in row.items():
        v = v.item() if isinstance(v, np.generic) else v
        out[k] = None if isinstance(v, float) and not math.isfinite(v) else v
    return out


def _new_pool(workers: int) -> ProcessPoolExecutor:
    # forkserver: workers fork from a clean server that has imported the
    # planner once, so a pool restarted after a crash starts in milliseconds
    # and no driver thread is ever forked.
    try:
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(["planner.batch", "planner.coordination.search",
                                    "planner.coordination.space"])
    except ValueError:  # platforms without forkserver
        ctx = multiprocessing.get_context("spawn")
    return ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init,
                               initargs=(os.getpid(),))


#: How often a worker checks that the batch driver is still alive (seconds).
_WATCH_PERIOD = 0.5


def _worker_init(driver: int) -> None:
    # Ctrl-C goes to the whole process group; the driver alone handles it.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # A driver killed with kill -9 cannot stop its workers: each watches the
    # driver and exits when it is gone (a worker's parent is the forkserver,
    # so the driver's pid is passed in).
    threading.Thread(target=_exit_when_gone, args=(driver,), daemon=True,
                     name="planner-batch-watchdog").start()


def _exit_when_gone(pid: int) -> None:
    while True:
        time.sleep(_WATCH_PERIOD)
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            os._exit(1)  # nothing to report to: the driver is dead
        except PermissionError:  # the pid was reused by another user's process
            os._exit(1)
        if os.getppid() == 1:  # the forkserver died too: reparented to init
            os._exit(1)


def _kill_pool(pool: ProcessPoolExecutor) -> None:
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        try:
            proc.kill()
        except (OSError, ValueError, AttributeError):
            pass
    pool.shutdown(wait=False, cancel_futures=True)


def _run_local(specs: Sequence[RunSpec], outdir: Path, workers: int, record) -> None:
    runs = _LocalRuns(specs, outdir, workers, record)
    try:
        while runs.pending or runs.suspects or runs.inflight or runs.ready:
            pool_broken = runs.submit()
            while runs.ready:
                record(runs.ready.pop(0))
            now = time.monotonic()
            next_deadline = min((t + hard_guard(lim) for _, t, lim in runs.inflight.values()),
                                default=now)
            done, _ = futures_wait(list(runs.inflight),
                                   timeout=min(1.0, max(0.01, next_deadline - now)),
                                   return_when=FIRST_COMPLETED)
            broken = runs.collect(done)
            now = time.monotonic()
            overdue = [f for f, (_, t, lim) in runs.inflight.items() if now > t + hard_guard(lim)]
            if broken or overdue or pool_broken:
                runs.restart(broken, overdue, now)
    finally:
        _kill_pool(runs.pool)
        for row in runs.ready:  # finished before an interrupt: keep them
            record(row)


class _LocalRuns:
    """The local pool's bookkeeping: runs waiting, in flight, re-run alone
    after the pool broke, and finished but not yet recorded."""

    def __init__(self, specs: Sequence[RunSpec], outdir: Path, workers: int, record):
        self.outdir, self.workers, self.record = outdir, workers, record
        self.pending: deque[RunSpec] = deque(specs)
        self.suspects: deque[RunSpec] = deque()  # in flight when the pool broke: re-run alone
        self.breaks: dict[str, int] = {}
        self.inflight: dict = {}  # future -> (spec, started, limit)
        self.ready: list[dict] = []  # results recorded once the freed workers have new runs
        self.returned, self.pool_breaks = False, 0
        self.pool = _new_pool(workers)

    def submit(self) -> bool:
        """Hand runs to the pool; whether the pool was found broken."""
        source = self.suspects if self.suspects else self.pending
        # One run queued behind each busy worker, so a worker never idles
        # while the driver hands it the next run (short runs lost ~30%).
        room = ((0 if self.inflight else 1) if self.suspects
                else PREFETCH * self.workers - len(self.inflight))
        while source and room > 0:
            spec = source.popleft()
            limit = _run_limit(spec)
            try:
                fut = self.pool.submit(run_one, spec.task(self.outdir))
            except (BrokenProcessPool, OSError, RuntimeError):  # a run killed its worker
                source.appendleft(spec)
                return True
            start = time.monotonic()
            if len(self.inflight) >= self.workers:  # queued: it starts once a run ahead ends
                start += max(hard_guard(lim) for _, _, lim in self.inflight.values())
            self.inflight[fut] = (spec, start, limit)
            room -= 1
        return False

    def _row(self, spec: RunSpec, row: dict) -> dict:
        row["attempts"] = self.breaks.get(spec.key, 0) + 1
        return row

    def collect(self, done) -> list[RunSpec]:
        """Take the finished futures' rows; the runs whose worker died."""
        broken = []
        for fut in done:
            spec, _, _ = self.inflight.pop(fut)
            try:
                row = fut.result()
            except BrokenProcessPool:
                broken.append(spec)
            except Exception as exc:  # noqa: BLE001 - e.g. a result that cannot be pickled
                self.ready.append(_failed_row(spec, RunStatus.ERROR, _one_line(exc), 1))
            else:
                self.ready.append(self._row(spec, row))
                self.returned = True
        return broken

    def restart(self, broken: list[RunSpec], overdue: list, now: float) -> None:
        """A new pool after a worker died (``broken``) or overran (``overdue``):
        the overdue runs fail, the others are run again."""
        if not overdue:
            self.pool_breaks += 1
            if not self.returned and self.pool_breaks >= START_FAILURES:
                raise BackendError(
                    f"the worker processes died {self.pool_breaks} times before any run "
                    "returned; they cannot start (a script read from stdin cannot start "
                    "worker processes; run from a file or use 'planner batch')")
        solo = len(self.inflight) + len(broken) == 1
        for fut in overdue:
            spec, t, lim = self.inflight.pop(fut)
            self.record(_failed_row(spec, RunStatus.TIMEOUT,
                                    f"killed after {now - t:.1f} s (time limit {lim} s)",
                                    self.breaks.get(spec.key, 0) + 1))
        _kill_pool(self.pool)
        # The rest of the pool's futures fail too; collect what finished.
        futures_wait(list(self.inflight), timeout=10.0)
        innocent = []
        for fut, (spec, _, _) in list(self.inflight.items()):
            try:
                row = fut.result(timeout=0)
            except Exception:  # noqa: BLE001 - BrokenProcessPool, cancelled, not done
                (broken if not overdue else innocent).append(spec)
            else:
                self.record(self._row(spec, row))
        self.inflight.clear()
        for spec in broken:
            self.breaks[spec.key] = self.breaks.get(spec.key, 0) + 1
            if solo and self.breaks[spec.key] >= 2 and self.returned:
                self.record(_failed_row(spec, RunStatus.CRASHED,
                                        "the worker process died (twice)", self.breaks[spec.key]))
            elif solo and not self.returned:  # let other runs show whether workers start at all
                self.pending.append(spec)
            else:
                self.suspects.append(spec)
        self.pending.extendleft(reversed(innocent))
        self.pool = _new_pool(self.workers)


def _connect(address: str):
    """A Dask client of the scheduler at ``address`` (not the default client)."""
    try:
        from distributed import Client
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise InputError(f"--scheduler needs dask.distributed ({exc})") from None
    _check_address(address)
    try:
        return Client(address, timeout="10s", set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError(f"scheduler {address}: cannot connect ({_one_line(exc)})") from None


def _check_address(address: str) -> None:
    """Refuse a malformed scheduler address before a Client exists (a Client
    that failed to start hangs 20 s in its destructor)."""
    from distributed.comm import parse_address
    from distributed.comm.addressing import parse_host_port

    try:
        scheme, location = parse_address(address, strict=True)
        if scheme in ("tcp", "tls", "ws", "wss", "ucx"):
            host, port = parse_host_port(location)
            if not host or not 0 < int(port) < 65536:
                raise ValueError("expected host:port")
    except (ValueError, TypeError) as exc:
        raise InputError(f"--scheduler: {address!r} is not a scheduler address like "
                         f"tcp://host:8786 ({_one_line(exc)})") from None


def _run_dask(specs: Sequence[RunSpec], outdir: Path, client, record) -> None:
    from distributed.scheduler import KilledWorker

    client.run(warm_up)  # every worker imports the planning stack before its runs are timed
    pending: deque[RunSpec] = deque(specs)
    inflight: dict = {}
    finished: queue.Queue = queue.Queue()  # filled by the futures' done callbacks
    try:
        slots, counted = 1, -math.inf
        while pending or inflight:
            if time.monotonic() - counted > 5.0:  # workers may join or leave overnight
                slots, counted = max(1, sum(client.nthreads().values())), time.monotonic()
            while pending and len(inflight) < slots:
                spec = pending.popleft()
                fut = client.submit(run_one, spec.task(outdir), pure=False,
                                    key=f"planner-batch-{spec.key}-{os.getpid()}-{time.time_ns()}")
                inflight[fut] = (spec, time.monotonic(), _run_limit(spec))
                fut.add_done_callback(finished.put)
            now = time.monotonic()
            next_deadline = min(t + hard_guard(lim) for _, t, lim in inflight.values())
            done = []
            try:
                done.append(finished.get(timeout=min(1.0, max(0.01, next_deadline - now))))
                while True:
                    done.append(finished.get_nowait())
            except queue.Empty:
                pass
            for fut in done:
                if fut not in inflight:  # cancelled after its guard
                    continue
                spec, _, _ = inflight.pop(fut)
                try:
                    row = fut.result()
                except KilledWorker as exc:
                    row = _failed_row(spec, RunStatus.CRASHED, _one_line(exc), 2)
                except Exception as exc:  # noqa: BLE001
                    row = _failed_row(spec, RunStatus.ERROR, _one_line(exc), 1)
                record(row)
            now = time.monotonic()
            for fut, (spec, t, lim) in list(inflight.items()):
                if now > t + hard_guard(lim):
                    del inflight[fut]
                    fut.cancel()
                    record(_failed_row(spec, RunStatus.TIMEOUT,
                                       f"cancelled after {now - t:.1f} s (time limit {lim} s)", 1))
    finally:
        for fut in inflight:
            fut.cancel()


def run_batch(inputs: Iterable[str | os.PathLike], outdir, *, workers: int | None = None,
              scheduler: str | None = None, time_limit: float | None = None, repeat: int = 1,
              seed: int | None = None, optimal_only: bool | None = None,
              progress: TextIO | None = None, work_limit: int | None = None) -> BatchResult:
    """Plan every run of a batch into ``outdir``; skip runs already recorded.

    Parameters
    ----------
    inputs : iterable of str or path
        Scenario files, folders, glob patterns (see :func:`collect_scenarios`).
    outdir : str or path
        Created if missing. See the module notes for its layout.
    workers : int, optional
        Local processes; default the number of cores. Ignored with ``scheduler``.
    scheduler : str, optional
        A Dask scheduler address (``tcp://host:port``): run there instead.
    time_limit, seed, optimal_only, work_limit : optional
        Override the scenarios' own; run ``r`` uses seed ``seed + r``;
        ``optimal_only`` turns the waypoint fallback off; ``work_limit``
        (units of work, :mod:`planner.budget`) makes each run's plan
        independent of the machine (the time limit still applies).
    repeat : int
        Runs per scenario.
    progress : text stream, optional
        Progress goes here (a redrawn line on a terminal, log lines otherwise).

    Returns
    -------
    BatchResult

    Raises
    ------
    InputError
        Bad arguments or inputs (before anything is run). Individual runs never
        raise: they become rows.
    KeyboardInterrupt
        After stopping the workers and writing ``results.csv`` for the runs
        recorded so far.
    """
    t0 = time.monotonic()
    if workers is None:
        workers = os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError(f"workers: expected an integer >= 1, got {_plain(workers)!r}")
    specs = plan_runs(collect_scenarios(inputs), repeat=repeat, seed=seed, time_limit=time_limit,
                      optimal_only=optimal_only, work_limit=work_limit)
    outdir = Path(os.fspath(outdir)).resolve()
    if outdir.exists() and not outdir.is_dir():
        raise InputError(f"{outdir}: exists and is not a folder")
    client = _connect(scheduler) if scheduler else None  # before anything is written
    try:
        return _run_batch(specs, outdir, workers, client, scheduler, time_limit, repeat, seed,
                          progress, t0)
    finally:
        if client is not None:
            client.close()


def _run_batch(specs, outdir, workers, client, scheduler, time_limit, repeat, seed, progress,
               t0) -> BatchResult:
    try:
        (outdir / RUNS_DIR).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{outdir}: cannot create the folder ({exc.strerror or exc})") from None
    _remove_stale_temporaries(outdir)
    records = load_records(outdir)
    todo = [s for s in specs if not _is_done(s, records.get(s.key))]
    bar = _Progress(progress, len(specs), len(specs) - len(todo))
    recorder = _Recorder(outdir, records, bar)
    try:
        if todo and scheduler:
            _run_dask(todo, outdir, client, recorder)
        elif todo:
            _run_local(todo, outdir, min(workers, len(todo)), recorder)
    finally:
        bar.close()
        recorder.flush()
    setup = (f"planner batch: {len(specs)} runs, repeat {repeat}, seed {seed}, "
             f"time limit {time_limit}, engine {scheduler or f'{workers} local processes'}")
    logs = write_ompl_logs(records, outdir / OMPL_DIR, setup=setup)
    counts: dict[str, int] = {}
    for rec in records.values():
        counts[rec["status"]] = counts.get(rec["status"], 0) + 1
    return BatchResult(outdir, len(specs), len(specs) - len(todo), len(todo), counts,
                       time.monotonic() - t0, outdir / RESULTS_CSV, tuple(logs))


# ---------------------------------------------------------------------------
# Summaries.


@dataclass(frozen=True)
class FamilySummary:
    """Statistics of one family. Times are over runs that planned (status
    optimal, feasible or not_found); the cost ratio cost / lower_bound over
    solved runs. NaN when there is nothing to average."""

    family: str
    runs: int
    solved: int
    median_time_s: float
    p95_time_s: float
    median_cost_ratio: float
    counts: Mapping[str, int] = field(default_factory=dict)

    @property
    def success_rate(self) -> float:
        return self.solved / self.runs if self.runs else math.nan


def _float(v) -> float | None:
    if v is None or v == "":
        return None
    try:
        return float(v)
    except (TypeError, ValueError):
        return None


def summarize(outdir) -> tuple[FamilySummary, ...]:
    """Per-family statistics of the records in ``outdir`` (sorted by family).

    Raises
    ------
    InputError
        If ``outdir`` holds no run records.
    """
    outdir = Path(os.fspath(outdir))
    records = load_records(outdir)
    if not records:
        raise InputError(f"{outdir}: no run records (expected {outdir / RUNS_DIR}/*.json)")
    families: dict[str, list] = {}
    for rec in records.values():
        families.setdefault(rec.get("family") or "", []).append(rec)
    out = []
    for family, rows in sorted(families.items()):
        statuses = [r.get("status") for r in rows]
        solved = [r for r, s in zip(rows, statuses) if s in ("optimal", "feasible")]
        times = [t for r in rows if r.get("status") in ("optimal", "feasible", "not_found")
                 and (t := _float(r.get("planning_time_s"))) is not None]
        ratios = [x for r in solved if (x := _ratio({"cost": _float(r.get("cost")),
                                                     "lower_bound": _float(r.get("lower_bound"))}))
                  is not None]
        counts = {s: statuses.count(s) for s in sorted(set(statuses))}
        out.append(FamilySummary(
            family, len(rows), len(solved),
            float(np.median(times)) if times else math.nan,
            float(np.percentile(times, 95)) if times else math.nan,
            float(np.median(ratios)) if ratios else math.nan, counts))
    return tuple(out)


def format_summary(summaries: Sequence[FamilySummary]) -> str:
    """A plain-text table, one line per family."""
    head = ("family", "runs", "success", "median_time_s", "p95_time_s", "median_cost/lb", "statuses")
    lines = [head]
    for s in summaries:
        def num(x, fmt):
            return "-" if not math.isfinite(x) else format(x, fmt)
        lines.append((s.family or ".", str(s.runs), f"{100 * s.success_rate:.1f}%",
                      num(s.median_time_s, ".4f"), num(s.p95_time_s, ".4f"),
                      num(s.median_cost_ratio, ".4f"),
                      " ".join(f"{k}={v}" for k, v in s.counts.items())))
    widths = [max(len(row[i]) for row in lines) for i in range(len(head))]
    text = []
    for row in lines:
        cells = [row[0].ljust(widths[0])] + [c.rjust(w) for c, w in zip(row[1:-1], widths[1:-1])]
        text.append("  ".join(cells + [row[-1]]).rstrip())
    return "\n".join(text)
