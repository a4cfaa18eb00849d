"""The output folder's records: one JSON record per run (its results row),
and ``results.csv``, rebuilt from the records, atomically."""

from __future__ import annotations

import csv
import io
import json
import math
import os
from pathlib import Path
from typing import Mapping

from .._atomic import write_text_atomically
from .runs import RESULT_FIELDS

__all__ = ["RESULTS_CSV", "RUNS_DIR", "OMPL_DIR", "load_records", "write_results_csv"]

RESULTS_CSV = "results.csv"
RUNS_DIR = "runs"
OMPL_DIR = "ompl"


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


def _ratio(row: Mapping) -> float | None:
    cost, lb = row.get("cost"), row.get("lower_bound")
    if cost is None or lb is None or not lb > 0:
        return None
    return cost / lb
