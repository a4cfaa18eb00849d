"""Reading a scenario: file -> text -> mapping -> validated :class:`Scenario`."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Callable, Mapping

import yaml

from .._checks import kind as _kind
from .._files import MAX_SCENARIO_BYTES, gc_paused, input_path, read_input_file as _read_regular, read_text_file
from ..budget import Budget
from ..errors import ScenarioError
from .blocks import (TOP_KEYS, check_keys, check_string, parse_field, parse_obstacles, parse_planner,
                     parse_robots, parse_robots_fast, parse_workspace)
from .configurations import check_configurations
from .loader import load_yaml
from .maps import map_keys, map_obstacles
from .scen import SCEN_KEYS, scen_robots, scen_settings
from .scene import Scenario
from .schema import PlannerSettings, PolygonObstacle, Robot

__all__ = ["load_scenario", "parse_scenario", "read_input_file"]


def read_input_file(path: Path, error, kind: str, limit: int = MAX_SCENARIO_BYTES) -> bytes:
    """The bytes of an input file; ``error(reason)`` makes the exception
    raised when it is missing, a directory, not a regular file (a device,
    FIFO or socket), larger than ``limit`` bytes or unreadable."""
    kind = kind.removeprefix("an ").removeprefix("a ")
    return _read_regular(os.fspath(path), limit, lambda _where, reason: error(reason), kind)


#: ``budget_for(planner)``: the budget a map is read under, given the
#: scenario's planner settings (see :func:`load_scenario`).
BudgetFor = Callable[[PlannerSettings], Budget]


def load_scenario(path, *, budget_for: BudgetFor | None = None) -> Scenario:
    """Read and validate a scenario YAML file.

    Parameters
    ----------
    path : str or os.PathLike
    budget_for : callable, optional
        ``budget_for(planner_settings)`` gives the :class:`planner.budget.Budget`
        a ``map`` is read under (``planner plan`` charges reading to its
        limits); reading that reaches its limit gives a scenario whose
        ``map_source.complete`` is False (the listed obstacles alone).

    Returns
    -------
    Scenario
        Named after the file stem unless the file sets ``name``.

    Raises
    ------
    ScenarioError
        One line naming the file or the offending field: a missing, empty,
        binary or non-YAML file, an unknown key, a bad value, or robots that
        overlap at start or goal.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "two.yaml").write_text(
    ...     "robots:\\n  - {start: [0, 0], goal: [1, 0]}\\n  - {start: [0, 1], goal: [1, 1]}\\n")
    >>> sc = load_scenario(d / "two.yaml")
    >>> sc.name, [r.name for r in sc.robots]
    ('two', ['r1', 'r2'])
    """
    where = input_path(path, ScenarioError)
    path = Path(where)
    text = read_text_file(where, MAX_SCENARIO_BYTES, lambda reason: ScenarioError(where, reason),
                          "scenario file")
    if not text.strip():
        raise ScenarioError(where, "file is empty")
    with gc_paused():
        return _parse_text(text, where, path, budget_for)


def _parse_text(text: str, where: str, path: Path, budget_for: BudgetFor | None = None) -> Scenario:
    try:
        data = load_yaml(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or "syntax error"
        if "maximum nesting depth" in problem:  # libyaml's own depth limit
            raise ScenarioError(where, "nested too deeply to be a scenario") from None
        raise ScenarioError(where, f"not valid YAML{at}: {problem}") from None
    except RecursionError:
        raise ScenarioError(where, "nested too deeply to be a scenario") from None
    if data is None:
        raise ScenarioError(where, "file is empty (only comments)")
    if not isinstance(data, Mapping):
        raise ScenarioError(where, f"expected a mapping with a 'robots' list at the top level, "
                                   f"got {_kind(data)}")
    return parse_scenario(data, name=path.stem, base_dir=path.parent, budget_for=budget_for)


def parse_scenario(mapping: Mapping[str, Any], *, name: str = "scenario",
                   base_dir=None, budget_for: BudgetFor | None = None) -> Scenario:
    """Validate a scenario mapping (the content of a YAML file).

    Parameters
    ----------
    mapping : Mapping
        Keys ``robots`` (required, unless ``scen`` gives them), ``name``,
        ``description``, ``obstacles``, ``workspace``, ``map``, ``scen``,
        ``planner``; see the schema in :mod:`planner.problem.scenario`.
    name : str
        Used when the mapping has no ``name``.
    base_dir : str or os.PathLike, optional
        Folder a relative ``map`` or ``scen`` path is read from (default: the current one).
    budget_for : callable, optional
        As in :func:`load_scenario`.

    Raises
    ------
    ScenarioError
        Naming the field, e.g. ``robots[2].radius: must be a finite number >= 0, got int -1``.

    Examples
    --------
    >>> sc = parse_scenario({"robots": [{"start": [0, 0], "goal": [1, 2], "radius": 0.1}],
    ...                      "obstacles": [{"center": [5, 5], "radius": 1}]})
    >>> sc.n_robots, sc.robots[0].name, sc.obstacles[0].radius
    (1, 'r1', 1.0)
    >>> parse_scenario({"robots": [{"start": [0, 0], "goal": [1, 2], "radius": -1}]})
    Traceback (most recent call last):
    ...
    planner.errors.ScenarioError: robots[0].radius: must be a finite number >= 0, got int -1
    """
    if not isinstance(mapping, Mapping):
        raise ScenarioError("", f"expected a mapping with a 'robots' list at the top level, "
                                f"got {_kind(mapping)}")
    check_keys(mapping, TOP_KEYS, "")
    if "name" in mapping:
        name = check_string(mapping["name"], "name")
    description = check_string(mapping["description"], "description", allow_empty=True) \
        if "description" in mapping else ""
    scen = scen_settings(mapping) if any(key in mapping for key in SCEN_KEYS) else None
    if scen is None and "robots" not in mapping:
        raise ScenarioError("robots", "required (a list of at least one robot)")
    robots: tuple[Robot, ...] = ()  # with scen: the file's agents, once the map is read
    arrays: dict = {}
    if scen is None:
        fast = parse_robots_fast(mapping["robots"]) if type(mapping["robots"]) is list else None
        robots, arrays = fast if fast is not None else (parse_robots(mapping["robots"]), {})
    obstacles = parse_obstacles(mapping.get("obstacles", []))
    workspace = parse_workspace(mapping["workspace"]) if mapping.get("workspace") is not None else None
    planner = parse_planner(mapping.get("planner", {}))
    source = None
    if any(key in mapping for key in ("map", "cell", "origin")):
        budget = None if budget_for is None else budget_for(planner)
        listed = obstacles
        grid, source = map_keys(mapping, base_dir, listed, workspace)
        if scen is not None:  # the robots are the scen file's agents, on the map's cells
            robots, arrays, origin = scen_robots(scen, base_dir, grid, source.path, budget)
            description = description or origin
        obstacles, workspace, source, stack = map_obstacles(grid, source, obstacles, budget)
        if stack is not None and not any(isinstance(o, PolygonObstacle) for o in listed):
            arrays = dict(arrays, polygon_stack=(tuple(range(len(listed), len(obstacles))), stack[1], stack[0]))
    field_settings = parse_field(mapping["field"]) if mapping.get("field") is not None else None
    scenario = Scenario(name, robots, obstacles, workspace, planner, description, field_settings,
                        source)
    scenario.__dict__.update(arrays)  # the cached arrays, when already built
    scenario.frame.check_resolution()  # first: the checks need resolvable coordinates
    check_configurations(scenario)
    return scenario
