"""The records as OMPL benchmark logs, one experiment per family, for
Planner Arena."""

from __future__ import annotations

import os
import socket
from datetime import datetime, timezone
from pathlib import Path
from typing import Mapping, Sequence

from .. import __version__
from .._atomic import write_text_atomically
from .records import _ratio
from .runs import RunStatus

__all__ = ["write_ompl_logs"]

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


def _ompl_log_text(family: str, rows: Sequence[Mapping], setup: str) -> str:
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
