"""MovingAI scenario files (``.scen``): the agents of the multi-agent
path-finding benchmark of Stern et al. (2019) on a grid map.

A scenario file says ``map: FILE.map`` and ``scen: FILE.scen`` (both
relative to it), optionally ``agents: N`` (the first N agent lines; default
all), ``radius`` (default :data:`MAP_RADIUS`) and ``max_speed`` (default 1);
``robots`` is then not allowed. The ``.scen`` format: a line ``version 1``,
then one agent a line, nine tab-separated columns::

    bucket  map_file  width  height  start_x  start_y  goal_x  goal_y  optimal_length

x is the column, y the row, row 0 at the top (as :class:`~planner.problem.maps.GridMap`
numbers them): robot k starts at the centre of cell (row start_y, column
start_x). Every agent line is checked for its form and that width and
height are the map's and its cells lie on it; the agents used must start
and end on free cells, no two at one start or one goal. Each error is one
line naming the file, the line and the column. The map name in the lines
is not compared with the map read (a renamed copy works).
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np

from .._arrays import read_only
from .._checks import check_integer, check_number
from .._files import MAX_SCENARIO_BYTES, read_text_file
from ..budget import Budget
from ..errors import ScenarioError
from .maps import GridMap
from .schema import Robot, frozen_array

__all__ = ["ScenFile", "ScenSettings", "read_scen", "parse_scen_text", "scen_text", "scen_settings",
           "scen_robots", "SCEN_KEYS", "SCEN_COLUMNS", "MAP_RADIUS", "LINES_PER_UNIT"]

#: Robot radius of map instances, in cells: robots on neighbouring cell
#: centres are then clear of each other and of blocked cells.
MAP_RADIUS = 0.3

#: The top-level keys that come with ``scen`` (``robots`` is not allowed with it).
SCEN_KEYS = ("scen", "agents", "radius", "max_speed")

#: The columns of an agent line, in order.
SCEN_COLUMNS = ("bucket", "map_file", "width", "height", "start_x", "start_y", "goal_x", "goal_y",
                "optimal_length")

#: Reading a scen file under a budget: one unit of work per this many agent lines.
LINES_PER_UNIT = 1000

_INTEGER = r"[0-9]{1,9}"
_LENGTH = r"[0-9]{1,12}(?:\.[0-9]{0,12})?(?:[eE][-+]?[0-9]{1,3})?"
#: A well-formed agent line, read with one match (anything else is worded by _line_error).
_AGENT = re.compile("\t".join([f"({_INTEGER})", r"([^\t]+)"] + [f"({_INTEGER})"] * 6 + [f"({_LENGTH})"]))
_HEADERS = ("version 1", "version 1.0")


@dataclass(frozen=True)
class ScenSettings:
    """The ``scen`` keys of a scenario: the file (as given), how many agents
    (None: all), and the robots' radius and speed bound."""

    path: str
    agents: int | None = None
    radius: float = MAP_RADIUS
    max_speed: float = 1.0


@dataclass(frozen=True)
class ScenFile:
    """The agent lines of a scen file: ``lines`` (k,) the 1-based line of each
    agent in the file; ``buckets`` (k,); ``sizes`` (k, 2) the width and height
    each line gives; ``starts``, ``goals`` (k, 2) cells as (x, y) = (column,
    row); ``lengths`` (k,) the optimal lengths the file gives. Read-only."""

    path: str
    lines: np.ndarray
    buckets: np.ndarray
    sizes: np.ndarray
    starts: np.ndarray
    goals: np.ndarray
    lengths: np.ndarray

    def __post_init__(self):
        for name in ("lines", "buckets", "sizes", "starts", "goals"):
            object.__setattr__(self, name, read_only(getattr(self, name), np.int64))
        object.__setattr__(self, "lengths", read_only(self.lengths))

    def __len__(self) -> int:
        return len(self.lines)


def _error(path, reason: str) -> ScenarioError:
    return ScenarioError("scen", f"{path}: {reason}")


def _column(k: int) -> str:
    return f"column {k + 1} ({SCEN_COLUMNS[k]})"


def _line_error(path, number: int, line: str) -> ScenarioError:
    """Why the agent line ``line`` (line ``number`` of the file) is not one."""
    cols = line.split("\t")
    if len(cols) != len(SCEN_COLUMNS):
        return _error(path, f"line {number}: expected {len(SCEN_COLUMNS)} tab-separated columns "
                            f"({', '.join(SCEN_COLUMNS)}), got {len(cols)}")
    for k, text in enumerate(cols):
        pattern = r"[^\t]+" if k == 1 else _LENGTH if k == 8 else _INTEGER
        if re.fullmatch(pattern, text) is None:
            what = ("a map file name" if k == 1 else "a number >= 0" if k == 8
                    else "an integer >= 0 (at most 9 digits)")
            return _error(path, f"line {number}, {_column(k)}: expected {what}, got {text[:30]!r}")
    return _error(path, f"line {number}: not an agent line")  # pragma: no cover - the columns match


def parse_scen_text(text: str, path, budget: Budget | None = None, needed: int | None = None) -> ScenFile:
    """The agent lines of the scen file text ``text`` (read from ``path``,
    named in errors). Blank lines are skipped (they are no agents).

    ``budget`` is charged one unit, and one per :data:`LINES_PER_UNIT`
    agent lines; once it is exhausted and ``needed`` agents (None: all) are
    read, reading stops there (the lines after them are not read: the
    scenario is then not planned, as a map read past the limit).

    Examples
    --------
    >>> s = parse_scen_text("version 1\\n0\\tm.map\\t4\\t3\\t0\\t2\\t3\\t0\\t5.0\\n", "m.scen")
    >>> s.starts.tolist(), s.goals.tolist(), s.lengths.tolist()
    ([[0, 2]], [[3, 0]], [5.0])
    >>> parse_scen_text("version 2\\n", "m.scen")
    Traceback (most recent call last):
    ...
    planner.errors.ScenarioError: scen: m.scen: line 1: expected the header 'version 1', got 'version 2'
    """
    lines = text.split("\n")
    first = next((k for k, line in enumerate(lines) if line.strip()), None)
    if first is None:
        raise _error(path, "file is empty")
    if lines[first].strip() not in _HEADERS:
        raise _error(path, f"line {first + 1}: expected the header 'version 1', got {lines[first].strip()[:40]!r}")
    numbers: list[int] = []
    rows: list[tuple] = []
    if budget is not None:
        budget.charge(1)
    for k in range(first + 1, len(lines)):
        line = lines[k].rstrip(" \r")  # a trailing space or CR is no column
        if not line.strip():
            continue
        if budget is not None and rows and len(rows) % LINES_PER_UNIT == 0:
            budget.charge(1)
            if needed is not None and len(rows) >= needed and budget.exhausted():
                break
        m = _AGENT.fullmatch(line)
        if m is None:
            raise _line_error(path, k + 1, line)
        numbers.append(k + 1)
        rows.append(m.groups())
    if not rows:
        raise _error(path, "no agent lines after the header")
    table = np.array([[r[0], *r[2:8]] for r in rows], dtype=np.int64).reshape(-1, 7)
    lengths = np.array([r[8] for r in rows], dtype=float)
    bad = np.flatnonzero(~np.isfinite(lengths))
    if len(bad):
        raise _error(path, f"line {numbers[bad[0]]}, {_column(8)}: expected a finite number, "
                           f"got {rows[bad[0]][8][:30]!r}")
    return ScenFile(os.fspath(path), np.array(numbers), table[:, 0], table[:, 1:3], table[:, 3:5],
                    table[:, 5:7], lengths)


def read_scen(path, budget: Budget | None = None, needed: int | None = None) -> ScenFile:
    """Read a scen file (a regular file of at most 32 MiB, UTF-8), under
    ``budget`` as :func:`parse_scen_text` says.

    Raises
    ------
    ScenarioError
        Field ``scen``, naming the file and the line (and column).
    """
    path = Path(os.fspath(path))
    text = read_text_file(os.fspath(path), MAX_SCENARIO_BYTES, lambda reason: _error(path, reason), "scen file")
    return parse_scen_text(text, path, budget, needed)


def _check_on_map(scen: ScenFile, shape: tuple[int, int], map_path) -> None:
    """Every line's width and height are the map's, its cells on the map."""
    h, w = shape
    for k, (want, word) in enumerate(((w, "wide"), (h, "high"))):
        bad = np.flatnonzero(scen.sizes[:, k] != want)
        if len(bad):
            i = bad[0]
            raise _error(scen.path, f"line {scen.lines[i]}, {_column(2 + k)}: {scen.sizes[i, k]}, but the map "
                                    f"{map_path} is {want} cells {word}")
    for j, cells in ((4, scen.starts), (6, scen.goals)):
        for k, size in ((0, w), (1, h)):
            bad = np.flatnonzero(cells[:, k] >= size)
            if len(bad):
                i = bad[0]
                raise _error(scen.path, f"line {scen.lines[i]}, {_column(j + k)}: {cells[i, k]} is outside "
                                        f"the map ({'x' if k == 0 else 'y'} from 0 to {size - 1})")


def _check_agents(scen: ScenFile, n: int, blocked: np.ndarray) -> None:
    """The first ``n`` agents start and end on free cells, no two on one start or one goal."""
    w = blocked.shape[1]
    for j, what, cells in ((4, "start", scen.starts[:n]), (6, "goal", scen.goals[:n])):
        where = f"columns {j + 1}-{j + 2} ({SCEN_COLUMNS[j]}, {SCEN_COLUMNS[j + 1]})"
        on = np.flatnonzero(blocked[cells[:, 1], cells[:, 0]])
        if len(on):
            i = on[0]
            raise _error(scen.path, f"line {scen.lines[i]}, {where}: the {what} "
                                    f"({cells[i, 0]}, {cells[i, 1]}) is a blocked cell of the map")
        key = cells[:, 1] * w + cells[:, 0]
        _, first, counts = np.unique(key, return_index=True, return_counts=True)
        if (counts > 1).any():
            seen: dict[int, int] = {}
            for i, c in enumerate(key.tolist()):
                if c in seen:
                    raise _error(scen.path, f"line {scen.lines[i]}, {where}: the {what} ({cells[i, 0]}, "
                                            f"{cells[i, 1]}) is also the {what} of line {scen.lines[seen[c]]}")
                seen[c] = i


def scen_settings(mapping: Mapping) -> ScenSettings:
    """The ``scen``, ``agents``, ``radius`` and ``max_speed`` keys of a
    scenario mapping, checked (the file is read by :func:`scen_robots`)."""
    if "scen" not in mapping:
        key = next(k for k in SCEN_KEYS if k in mapping)
        raise ScenarioError(key, "only allowed with 'scen' (a MovingAI .scen file of agents)")
    if "robots" in mapping:
        raise ScenarioError("robots", "not allowed with 'scen' (the robots are the scen file's agents)")
    if "map" not in mapping:
        raise ScenarioError("scen", "needs 'map': the grid map the agents are on")
    name = mapping["scen"]
    if not isinstance(name, str) or not name.strip():
        raise ScenarioError("scen", "expected a file name (a MovingAI .scen file)")
    agents = check_integer(mapping["agents"], "agents", minimum=1, error=ScenarioError) \
        if mapping.get("agents") is not None else None
    radius = check_number(mapping["radius"], "radius", minimum=0) if "radius" in mapping else MAP_RADIUS
    speed = check_number(mapping["max_speed"], "max_speed", minimum=0, strict=True) \
        if "max_speed" in mapping else 1.0
    return ScenSettings(name, agents, radius, speed)


def scen_robots(settings: ScenSettings, base_dir, grid: GridMap, map_path,
                budget: Budget | None = None) -> tuple[tuple[Robot, ...], dict, str]:
    """The robots of the first ``settings.agents`` agents of the scen file
    at the centres of their cells of ``grid``, named ``line<L>`` after their
    line L of the file; the arrays of a :class:`~planner.problem.scene.Scenario`
    made of them; and a description of where they came from. Reading is
    charged to ``budget`` (:func:`parse_scen_text`; the map's next check
    stops there when the limit is reached)."""
    if 2 * settings.radius > grid.cell:
        raise ScenarioError("radius", f"{settings.radius:g} does not fit: robots on neighbouring cells of "
                                      f"side {grid.cell:g} would overlap (2 x radius must be <= the cell)")
    path = Path(settings.path)
    if not path.is_absolute() and base_dir is not None:
        path = Path(os.fspath(base_dir)) / path
    scen = read_scen(path, budget, settings.agents)
    n = len(scen) if settings.agents is None else settings.agents
    if n > len(scen):
        raise ScenarioError("agents", f"{n}, but {path} has {len(scen)} agent lines")
    _check_on_map(scen, grid.shape, map_path)
    _check_agents(scen, n, grid.blocked)
    starts = frozen_array(grid.centre(scen.starts[:n, 1], scen.starts[:n, 0]).reshape(n, 2))
    goals = frozen_array(grid.centre(scen.goals[:n, 1], scen.goals[:n, 0]).reshape(n, 2))
    robots = tuple(Robot(f"line{line}", a, b, settings.radius, settings.max_speed)
                   for line, a, b in zip(scen.lines[:n].tolist(), starts, goals))
    arrays = dict(starts=starts, goals=goals, radii=frozen_array(np.full(n, settings.radius)),
                  max_speeds=frozen_array(np.full(n, settings.max_speed)))
    return robots, arrays, f"the first {n} agents of {path.name} (lines {scen.lines[0]}-{scen.lines[n - 1]})"


def scen_text(map_name: str, shape: tuple[int, int], starts, goals, lengths) -> str:
    """A scen file's text: ``version 1``, then one agent a line; ``starts``,
    ``goals`` (k, 2) cells as (x, y), ``lengths`` (k,) their optimal lengths
    (the bucket is length // 4, as the benchmark's). What
    :func:`parse_scen_text` reads back.

    Examples
    --------
    >>> print(scen_text("m.map", (3, 4), [[0, 2]], [[3, 0]], [5]), end="")
    version 1
    1	m.map	4	3	0	2	3	0	5.00000000
    """
    h, w = shape
    rows = [f"{int(length // 4)}\t{map_name}\t{w}\t{h}\t{int(a[0])}\t{int(a[1])}\t{int(b[0])}\t{int(b[1])}"
            f"\t{float(length):.8f}" for a, b, length in zip(starts, goals, lengths)]
    return "version 1\n" + "".join(row + "\n" for row in rows)
