"""Per-family statistics of a batch's records, and their plain-text table."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from ..errors import InputError
from .records import RUNS_DIR, _ratio, load_records

__all__ = ["FamilySummary", "summarize", "format_summary"]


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
