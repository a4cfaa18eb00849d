"""The batch driver, :func:`run_batch`: the runs not yet recorded, on the
local pool or a Dask cluster, each row recorded as it arrives; then
``results.csv`` and the OMPL logs."""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Mapping, TextIO

import numpy as np

from .._arrays import plain as _plain
from .._atomic import write_text_atomically
from ..errors import InputError
from .cluster import _connect, _run_dask
from .local import _run_local
from .ompl_logs import write_ompl_logs
from .progress import _Progress
from .records import (OMPL_DIR, RESULTS_CSV, RUNS_DIR, _record_path, _remove_stale_temporaries, load_records,
                      write_results_csv)
from .runs import RunSpec, collect_scenarios, plan_runs

__all__ = ["BatchResult", "run_batch"]

#: Rebuild results.csv at most this often while the batch runs (seconds).
CSV_EVERY_S = 2.0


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



def _json_safe(row: dict) -> dict:
    """Plain JSON scalars: numpy scalars unwrapped, non-finite floats None."""
    out = {}
    for k, v in row.items():
        v = v.item() if isinstance(v, np.generic) else v
        out[k] = None if isinstance(v, float) and not math.isfinite(v) else v
    return out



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
