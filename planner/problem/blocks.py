"""Parsing of each block of a scenario mapping (robots, obstacles, workspace,
planner, field) into the schema's values; every error names its field."""

from __future__ import annotations

from typing import Mapping

import numpy as np

from .._checks import (check_flag, check_number, check_portfolio, check_seed, check_switch_cost,
                       check_time_limit, check_work_limit, kind as _kind)
from ..errors import ScenarioError
from .schema import (DiskObstacle, FieldSettings, Obstacle, PlannerSettings, PolygonObstacle, Robot, Workspace,
                     frozen_array as _frozen_array)

__all__ = ["TOP_KEYS", "check_keys", "check_string", "point", "sequence", "parse_robots", "parse_robots_fast",
           "parse_obstacles", "parse_polygon", "parse_workspace", "parse_planner", "parse_field"]

#: The keys a scenario mapping may have (the schema of :mod:`planner.problem.scenario`).
TOP_KEYS = ("name", "description", "robots", "obstacles", "workspace", "map", "cell", "origin",
            "scen", "agents", "radius", "max_speed", "planner", "field")
_ROBOT_KEYS = ("name", "start", "goal", "radius", "max_speed")
_FIELD_KEYS = ("max_turn_rate", "initial_heading", "switch_cost")
_DISK_KEYS = ("center", "radius")
_POLYGON_KEYS = ("polygon",)
_PLANNER_KEYS = ("time_limit", "seed", "optimal_only", "work_limit", "portfolio")


def check_keys(mapping: Mapping, allowed, where: str) -> None:
    for key in mapping:
        if key not in allowed:
            at = f"{where}.{key}" if where else str(key)
            raise ScenarioError(at, f"unknown key (allowed: {', '.join(allowed)})")


def check_string(value, where: str, *, allow_empty: bool = False) -> str:
    if not isinstance(value, str) or (not allow_empty and not value.strip()):
        raise ScenarioError(where, f"expected a non-empty string, got {_kind(value)}")
    return value


def point(value, where: str) -> np.ndarray:
    if not (isinstance(value, (list, tuple)) and len(value) == 2):
        raise ScenarioError(where, f"expected two finite numbers, got {_kind(value)}")
    return np.array([check_number(v, f"{where}[{k}]") for k, v in enumerate(value)], dtype=float)


def sequence(value, where: str):
    if not isinstance(value, (list, tuple)):
        raise ScenarioError(where, f"expected a list, got {_kind(value)}")
    return value


#: Exact types the fast path of :func:`parse_robots` takes as numbers (YAML's and
#: JSON's); anything else (numpy scalars, bools, strings) goes the slow way.
_PLAIN_NUMBERS = (float, int)
_ROBOT_KEY_SET = frozenset(("name", "start", "goal", "radius", "max_speed"))


def _plain_point(p) -> bool:
    return type(p) is list and len(p) == 2 and type(p[0]) in _PLAIN_NUMBERS \
        and type(p[1]) in _PLAIN_NUMBERS


def parse_robots_fast(items):
    """:func:`parse_robots` for the common case, vectorized: every robot a dict of
    known keys with plain numbers and a string name or none, all values
    valid. Returns (robots, arrays), or None whenever anything is unusual or
    wrong: :func:`parse_robots` then finds (and words) the first problem as it
    always has."""
    n = len(items)
    if not n:
        return None
    pts, names, radii, speeds = [], [], [], []
    for i, item in enumerate(items):
        if type(item) is not dict or not item.keys() <= _ROBOT_KEY_SET:
            return None
        start, goal = item.get("start"), item.get("goal")
        if not (_plain_point(start) and _plain_point(goal)):
            return None
        name = item.get("name", None)
        if name is None:
            if "name" in item:
                return None
            name = f"r{i + 1}"
        elif type(name) is not str or not name.strip():
            return None
        radius, speed = item.get("radius", 0.0), item.get("max_speed", 1.0)
        if type(radius) not in _PLAIN_NUMBERS or type(speed) not in _PLAIN_NUMBERS:
            return None
        pts.append(start)
        pts.append(goal)
        names.append(name)
        radii.append(radius)
        speeds.append(speed)
    if len(set(names)) != n:
        return None
    try:
        xy = np.array(pts, dtype=float).reshape(n, 2, 2)
        r, b = np.array(radii, dtype=float), np.array(speeds, dtype=float)
    except OverflowError:  # an integer beyond the float range
        return None
    with np.errstate(over="ignore", invalid="ignore"):
        ok = (np.isfinite(xy).all() and np.isfinite(r).all() and (r >= 0).all()
              and np.isfinite(b).all() and (b > 0).all()
              and np.isfinite(np.abs(xy[:, 0] - xy[:, 1]) / b[:, None]).all())
    if not ok:
        return None
    starts, goals = _frozen_array(xy[:, 0]), _frozen_array(xy[:, 1])
    robots = []
    for name, a, g, q, v in zip(names, starts, goals, r.tolist(), b.tolist()):
        robot = object.__new__(Robot)  # the fields are checked: no __post_init__ copies
        robot.__dict__.update(name=name, start=a, goal=g, radius=q, max_speed=v)
        robots.append(robot)
    return tuple(robots), dict(starts=starts, goals=goals, radii=_frozen_array(r),
                               max_speeds=_frozen_array(b))


def parse_robots(value) -> tuple[Robot, ...]:
    items = sequence(value, "robots")
    if not items:
        raise ScenarioError("robots", "at least one robot is required")
    robots = []
    used: dict[str, int] = {}
    for i, item in enumerate(items):
        where = f"robots[{i}]"
        if not isinstance(item, Mapping):
            raise ScenarioError(where, f"expected a mapping with 'start' and 'goal', got {_kind(item)}")
        check_keys(item, _ROBOT_KEYS, where)
        for key in ("start", "goal"):
            if key not in item:
                raise ScenarioError(where, f"missing '{key}'")
        name = check_string(item["name"], f"{where}.name") if "name" in item else f"r{i + 1}"
        if name in used:
            if "name" in item:
                raise ScenarioError(f"{where}.name", f"{name!r} is already the name of robots[{used[name]}]")
            raise ScenarioError(f"{where}.name", f"the default name {name!r} is taken by "
                                                 f"robots[{used[name]}]; give this robot a name")
        used[name] = i
        radius = check_number(item["radius"], f"{where}.radius", minimum=0) if "radius" in item else 0.0
        max_speed = check_number(item["max_speed"], f"{where}.max_speed", minimum=0, strict=True) \
            if "max_speed" in item else 1.0
        reach = np.abs(point(item["start"], f"{where}.start") - point(item["goal"], f"{where}.goal"))
        with np.errstate(over="ignore"):
            if not np.isfinite(reach / max_speed).all():
                raise ScenarioError(f"{where}.max_speed", "too small: the travel time overflows")
        robots.append(Robot(name, point(item["start"], f"{where}.start"),
                            point(item["goal"], f"{where}.goal"), radius, max_speed))
    return tuple(robots)


def parse_obstacles(value) -> tuple[Obstacle, ...]:
    if value is None:
        return ()
    items = sequence(value, "obstacles")
    out: list[Obstacle] = []
    for o, item in enumerate(items):
        where = f"obstacles[{o}]"
        if not isinstance(item, Mapping):
            raise ScenarioError(where, f"expected a mapping (a disk with 'center' and 'radius', "
                                       f"or a 'polygon'), got {_kind(item)}")
        if "polygon" in item:
            check_keys(item, _POLYGON_KEYS, where)
            out.append(parse_polygon(item["polygon"], f"{where}.polygon"))
            continue
        if "center" not in item and "radius" not in item:
            check_keys(item, _DISK_KEYS + _POLYGON_KEYS, where)
            raise ScenarioError(where, "expected 'center' and 'radius' (a disk) or 'polygon'")
        check_keys(item, _DISK_KEYS, where)
        for key in _DISK_KEYS:
            if key not in item:
                raise ScenarioError(where, f"missing '{key}'")
        radius = check_number(item["radius"], f"{where}.radius", minimum=0, strict=True)
        out.append(DiskObstacle(point(item["center"], f"{where}.center"), radius))
    return tuple(out)


def parse_polygon(value, where: str) -> PolygonObstacle:
    from shapely.geometry import Polygon
    from shapely.validation import explain_validity

    pts = sequence(value, where)
    if len(pts) < 3:
        raise ScenarioError(where, f"needs at least 3 vertices, got {len(pts)}")
    verts = np.array([point(p, f"{where}[{k}]") for k, p in enumerate(pts)])
    if len(verts) > 3 and np.array_equal(verts[0], verts[-1]):
        verts = verts[:-1]  # a closed ring, as shapely writes it
    poly = Polygon(verts)
    if not poly.is_valid or len(np.unique(verts, axis=0)) != len(verts):
        reason = explain_validity(poly) if not poly.is_valid else "repeated vertex"
        raise ScenarioError(where, f"not a simple polygon ({reason})")
    if not poly.area > 0:
        raise ScenarioError(where, "not a simple polygon (zero area)")
    return PolygonObstacle(verts)


def parse_workspace(value) -> Workspace:
    where = "workspace"
    if not (isinstance(value, (list, tuple)) and len(value) == 4):
        raise ScenarioError(where, f"expected four finite numbers [xmin, ymin, xmax, ymax], "
                                   f"got {_kind(value)}")
    xmin, ymin, xmax, ymax = (check_number(v, f"{where}[{k}]") for k, v in enumerate(value))
    if not xmin < xmax:
        raise ScenarioError(where, "xmin must be < xmax")
    if not ymin < ymax:
        raise ScenarioError(where, "ymin must be < ymax")
    return Workspace(xmin, ymin, xmax, ymax)


def parse_planner(value) -> PlannerSettings:
    if value is None:
        return PlannerSettings()
    if not isinstance(value, Mapping):
        raise ScenarioError("planner", f"expected a mapping, got {_kind(value)}")
    check_keys(value, _PLANNER_KEYS, "planner")
    defaults = PlannerSettings()
    time_limit = check_time_limit(value["time_limit"]) if "time_limit" in value else defaults.time_limit
    seed = check_seed(value["seed"]) if "seed" in value else defaults.seed
    optimal_only = check_flag(value.get("optimal_only", defaults.optimal_only), "planner.optimal_only")
    work_limit = None if value.get("work_limit") is None else check_work_limit(value["work_limit"])
    portfolio = check_portfolio(value["portfolio"]) if "portfolio" in value else defaults.portfolio
    return PlannerSettings(time_limit, seed, optimal_only, work_limit, portfolio)


def parse_field(value) -> FieldSettings:
    if not isinstance(value, Mapping):
        raise ScenarioError("field", f"expected a mapping, got {_kind(value)}")
    check_keys(value, _FIELD_KEYS, "field")
    if value.get("max_turn_rate") is None and value.get("switch_cost") is None:
        raise ScenarioError("field", "missing 'max_turn_rate' (rad/s) or 'switch_cost' (s)")
    rate = value.get("max_turn_rate")
    if rate is not None:
        rate = check_number(rate, "field.max_turn_rate", minimum=0, strict=True, unit="rad/s")
    heading = value.get("initial_heading")
    if heading is not None:
        if rate is None:
            raise ScenarioError("field.initial_heading", "needs field.max_turn_rate (without a "
                                "turn rate the heading jumps)")
        heading = check_number(heading, "field.initial_heading", unit="radians")
    return FieldSettings(rate, heading, check_switch_cost(value.get("switch_cost", 0.0),
                                                          "field.switch_cost"))
