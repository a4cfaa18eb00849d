"""Plan files: a self-contained JSON record of a :class:`planner.Plan`, and the
control table as CSV.

The JSON field names are a contract with controllers and other tools::

    format, version, status, message, name, description,
    cost, optimal_cost, lower_bound, worst_case_bound, optimality_gap,
    path_lower_bound, lower_bound_gap,
    model_cost {total, moving, rotating, switches, switch_cost},
    robots [{name, start, goal, radius, max_speed}], obstacles, workspace, planner, field,
    map, map_relative, cell, origin, map_sha256 (a scene from a map file),
    steps [{duration, heading, speeds}], schedule [{step, duration}],
    controls [{heading, duration, speeds, turn_rate}], stats {planner, time_s,
    collision_checks, switches, seed, ...}, legs, waypoints

``model_cost`` is the cost the stages ranked the plan by
(:mod:`planner.control.cost`, from the embedded ``field``): its total
seconds, the moving and rotating seconds, the heading switches and the
seconds charged per switch. Robots appear in the scenario's order throughout. The file embeds the whole
scenario, so :func:`read_plan` rebuilds the plan from it alone; it recomputes
the optimal steps and checks them against the stored ones.

A scene read from a map file (``map:``, :class:`planner.problem.maps.MapSource`)
is not embedded polygon by polygon (a map has tens of thousands, and writing
them took longer than planning): the file names the map instead (``map``:
its absolute path, ``map_relative``: its path relative to the plan file's
folder, ``cell``, ``origin``, ``map_sha256``: the hash of its bytes;
``version`` 2, which older readers refuse) and lists only the obstacles the
scenario listed itself. :func:`read_plan` rebuilds the polygons from the
map, found beside the plan file first (``map_relative``: a folder holding
both can be moved), then at ``map``, and refuses the file when the map is
missing or its bytes differ. Files of version 1 (every polygon listed) stay readable.

Every write is atomic: the text is produced in full first, written to a
temporary file in the target directory and moved into place with
:func:`os.replace`, so a reader never sees half a file and invalid input
leaves nothing behind.
"""

from __future__ import annotations

import enum
import json
import math
import os
from dataclasses import asdict, is_dataclass, replace
from pathlib import Path
from typing import Mapping

import numpy as np

from ._arrays import plain as _plain, real_array
from ._atomic import json_lines, number_table_csv, write_text_atomically
from ._checks import check_real, kind
from ._files import MAX_PLAN_BYTES, MAX_SCENARIO_BYTES, gc_paused, input_path, read_input_file
from .certificate import certify
from .errors import InputError, PlanFileError, ScenarioError
from .control.cost import CostModel
from .control.plan import Controls, Leg, Piece
from .result import Plan, Stats, Status
from .problem.maps import map_digest
from .problem.scenario import DiskObstacle, PolygonObstacle, Scenario, parse_scenario
from .control.steps import optimal_steps

__all__ = ["FORMAT", "VERSION", "MAP_VERSION", "written_obstacles", "plan_to_dict", "plan_from_dict", "write_plan", "read_plan",
           "write_controls_csv", "scenario_to_dict", "file_numbers", "plan_numbers", "table_only"]

FORMAT = "samedir-plan"
VERSION = 1
#: The version of a file that names its map instead of listing its polygons.
MAP_VERSION = 2

#: Relative tolerance when comparing stored steps with recomputed ones.
STEPS_TOL = 1e-9

_STATS_FIELDS = ("planner", "time_s", "collision_checks", "switches", "seed")
#: The keys that name a map (version 2).
_MAP_KEYS = ("map", "cell", "origin", "map_sha256")


def _floats(a) -> list:
    return np.asarray(a, dtype=float).tolist()


def _jsonable(value):
    """Plain JSON values for legs / waypoints / stats extras of any later shape;
    non-finite floats become null."""
    if is_dataclass(value) and not isinstance(value, type):
        return _jsonable(asdict(value))
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None  # JSON has no inf / nan; e.g. the clearance of a lone robot
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    return value


def written_obstacles(scenario: Scenario) -> tuple:
    """The obstacles a plan file lists: all of them, or with a map (a
    :class:`~planner.problem.maps.MapSource`) those listed before it."""
    source = scenario.map_source
    return scenario.obstacles if source is None else scenario.obstacles[:source.listed]


def scenario_to_dict(scenario: Scenario, *, by_reference: bool = False) -> dict:
    """The scenario in the schema of a scenario YAML file (plain lists).

    With ``by_reference`` a scene from a map names the map (``map``: its
    absolute path, ``cell``, ``origin``, and ``map_sha256``) instead of
    listing its polygons."""
    source = scenario.map_source if by_reference else None
    listed = scenario.obstacles if source is None else written_obstacles(scenario)
    obstacles: list = [None] * len(listed)
    polys = []
    verts = []
    for k, obs in enumerate(listed):
        if isinstance(obs, DiskObstacle):
            obstacles[k] = {"center": _floats(obs.center), "radius": float(obs.radius)}
        else:
            polys.append(k)
            verts.append(obs.vertices)
    if polys:  # every vertex to a list at once (a map has tens of thousands of polygons)
        flat = _floats(np.concatenate(verts))
        start = 0
        for k, v in zip(polys, verts):
            obstacles[k] = {"polygon": flat[start:start + len(v)]}
            start += len(v)
    ws = scenario.workspace
    reference = {} if source is None else {"map": source.path, "cell": float(source.cell),
                                           "origin": [float(v) for v in source.origin],
                                           "map_sha256": source.sha256}
    return {
        "name": scenario.name,
        "description": scenario.description,
        "robots": [{"name": r.name, "start": a, "goal": b, "radius": q, "max_speed": v}
                   for r, a, b, q, v in zip(scenario.robots, _floats(scenario.starts),
                                            _floats(scenario.goals), _floats(scenario.radii),
                                            _floats(scenario.max_speeds))],
        "obstacles": obstacles,
        "workspace": None if ws is None else [float(v) for v in ws.bounds],
        "planner": {"time_limit": float(scenario.planner.time_limit),
                    "seed": int(scenario.planner.seed),
                    "optimal_only": bool(scenario.planner.optimal_only),
                    **({} if scenario.planner.work_limit is None else
                       {"work_limit": int(scenario.planner.work_limit)}),
                    **({} if scenario.planner.portfolio == 1 else
                       {"portfolio": int(scenario.planner.portfolio)})},
        "field": _field_to_dict(scenario.field),
        **reference,
    }


def _field_to_dict(settings):
    if settings is None:
        return None
    return {"max_turn_rate": None if settings.max_turn_rate is None else float(settings.max_turn_rate),
            "initial_heading": None if settings.initial_heading is None
            else float(settings.initial_heading),
            "switch_cost": float(settings.switch_cost)}


def plan_to_dict(plan: Plan, *, folder=None) -> dict:
    """The plan file content as plain JSON values.

    ``folder``: where the file will be (:func:`write_plan`); a map the plan
    names is then also recorded relative to it (``map_relative``), so a
    folder holding both the plan and its map can be moved or copied."""
    if not isinstance(plan, Plan):
        raise InputError(f"plan: expected a planner.Plan, got {type(plan).__name__}")
    steps, ctl = plan.steps, plan.controls
    sc = scenario_to_dict(plan.scenario, by_reference=True)
    stats = {"planner": plan.stats.planner, "time_s": float(plan.stats.time_s),
             "collision_checks": int(plan.stats.collision_checks),
             "switches": int(plan.stats.switches), "seed": int(plan.stats.seed)}
    for key, value in plan.stats.extra.items():
        if key in stats:
            raise InputError(f"plan.stats.extra[{key!r}]: clashes with a standard stats field")
        stats[str(key)] = _jsonable(value)
    return {
        "format": FORMAT,
        "version": VERSION if "map" not in sc else MAP_VERSION,
        "status": plan.status.value,
        "message": plan.message,
        "name": sc["name"],
        "description": sc["description"],
        "cost": plan.cost,
        "optimal_cost": plan.optimal_cost,
        "lower_bound": plan.lower_bound,
        "worst_case_bound": plan.worst_case_bound,
        "optimality_gap": plan.optimality_gap,
        "path_lower_bound": float(plan.path_bound),
        "lower_bound_gap": plan.lower_bound_gap,
        "model_cost": CostModel.of(plan.scenario).breakdown(ctl).as_dict(),
        "robots": sc["robots"],
        "obstacles": sc["obstacles"],
        "workspace": sc["workspace"],
        "planner": sc["planner"],
        "field": sc["field"],
        **{key: sc[key] for key in _MAP_KEYS if key in sc},
        **_relative_map(sc.get("map"), folder),
        "steps": _steps_rows(steps),
        "schedule": [{"step": int(p.step), "duration": float(p.duration), "leg": int(p.leg)}
                     for p in plan.schedule],
        "controls": [{"heading": float(h), "duration": float(d), "speeds": _floats(s),
                      "turn_rate": float(w)}
                     for h, d, s, w in zip(ctl.headings, ctl.durations, ctl.speeds, ctl.turn_rates)],
        "stats": stats,
        "legs": [{"start": _floats(leg.start), "goal": _floats(leg.goal), "cost": leg.cost,
                  "steps": _steps_rows(leg.steps),
                  "schedule": [{"step": int(p.step), "duration": float(p.duration)}
                               for p in leg.schedule]} for leg in plan.legs],
        "waypoints": _jsonable(list(plan.waypoints)),
    }


def _relative_map(path: str | None, folder) -> dict:
    """``{"map_relative": ...}``: the map's path relative to ``folder``
    (with ``/``), or nothing (no map, no folder, or another drive)."""
    if path is None or folder is None:
        return {}
    try:
        return {"map_relative": Path(os.path.relpath(path, os.path.abspath(folder))).as_posix()}
    except ValueError:  # Windows: the map is on another drive
        return {}


def _steps_rows(steps) -> list:
    speeds = np.asarray(steps.speeds).reshape(steps.n_robots, steps.eta)
    return [{"duration": float(steps.durations[j]), "heading": float(steps.headings[j]),
             "speeds": _floats(speeds[:, j])} for j in range(steps.eta)]


def _check_leaves_certified(plan: Plan) -> None:
    if plan.status.collision_free:
        cert = certify(plan.scenario, plan.controls)
        if not cert.ok:
            raise InputError(f"plan: status is {plan.status.value} but the certificate rejects "
                             f"its controls: {cert.violations[0]}")


def file_numbers(scenario: Scenario, *, eta: int, rows: int, pieces: int = 0, legs=(),
                 waypoints: int = 0, csv: bool = False) -> int:
    """How many numbers a plan file holds (and its CSV table with ``csv``):
    the robots, obstacle vertices, ``eta`` steps, ``pieces`` of schedule,
    ``rows`` controls, the ``legs`` and ``waypoints``. What writing costs."""
    n = scenario.n_robots
    verts = sum(len(o.vertices) if isinstance(o, PolygonObstacle) else 1.5 for o in written_obstacles(scenario))
    in_legs = sum(4 * n + leg.steps.eta * (n + 2) + 2 * len(leg.schedule) for leg in legs)
    numbers = 5 * n + 2 * verts + eta * (n + 2) + 3 * pieces + rows * (n + 3) + in_legs + 2 * n * waypoints
    return int(numbers + (rows * (n + 4) if csv else 0))


def plan_numbers(plan: Plan, csv: bool = False) -> int:
    """:func:`file_numbers` of ``plan``."""
    return file_numbers(plan.scenario, eta=plan.steps.eta, rows=len(plan.controls), pieces=len(plan.schedule),
                        legs=plan.legs, waypoints=len(plan.waypoints), csv=csv)


def table_only(plan: Plan) -> Plan:
    """A feasible plan without its legs, schedule and waypoints: the control
    table alone, which the certificate still judges (the smallest file a
    feasible plan can be written as)."""
    if plan.status is not Status.FEASIBLE or not len(plan.controls):
        return plan
    return replace(plan, legs=(), schedule=(), waypoints=())


def write_plan(plan: Plan, path, *, certified: bool = False) -> None:
    """Write ``plan`` as a JSON plan file, atomically.

    A plan whose status claims it is collision-free is re-certified first
    (unless ``certified``: the caller has it from :func:`planner.solve`,
    which returns no such plan the certificate has not accepted); if the
    certificate rejects it nothing is written.

    Raises
    ------
    InputError
        For a non-plan, non-finite numbers, a plan whose status the
        certificate contradicts, or a path in a missing directory.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from planner import Scenario, solve
    >>> plan = solve(Scenario.from_arrays([[0, 0]], [[1, 1]]))
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "plan.json"
    >>> write_plan(plan, path)
    >>> read_plan(path).status.value
    'optimal'
    """
    data = plan_to_dict(plan, folder=os.path.dirname(os.path.abspath(path)))
    if not certified:
        _check_leaves_certified(plan)
    try:
        text = json_lines(data)
    except (TypeError, ValueError) as exc:
        raise InputError(f"plan: cannot be written as JSON ({exc})") from None
    write_text_atomically(path, text + "\n")


def write_controls_csv(plan, path) -> None:
    """Write the control table as CSV ``t_start,t_end,heading,turn_rate,v_1,...,v_n``,
    atomically (the heading during a row is heading + turn_rate * (t - t_start)).

    ``plan`` is a :class:`Plan` or a :class:`Controls`. Numbers are written
    with full precision (``repr``), so the file round-trips exactly. A
    ``not_found`` plan has no table a controller may execute (its controls
    are the colliding in-order schedule) and is refused; pass
    ``plan.controls`` to write that table anyway.
    """
    if isinstance(plan, Plan) and not plan.status.collision_free:
        raise InputError(f"plan: status {plan.status.value}: its controls collide, so no control "
                         f"table is written")
    ctl = plan.controls if isinstance(plan, Plan) else plan
    if not isinstance(ctl, Controls):
        raise InputError(f"plan: expected a planner.Plan or Controls, got {type(plan).__name__}")
    n = ctl.speeds.shape[1]
    starts = ctl.start_times
    ends = np.cumsum(ctl.durations) if len(ctl) else np.zeros(0)
    table = np.column_stack([starts, ends, ctl.headings, ctl.turn_rates, ctl.speeds]) \
        if len(ctl) else np.zeros((0, n + 4))
    bad = np.flatnonzero(~np.isfinite(table).all(axis=1))
    if len(bad):
        raise InputError(f"controls[{bad[0]}]: not finite")
    header = ["t_start", "t_end", "heading", "turn_rate"] + [f"v_{i + 1}" for i in range(n)]
    write_text_atomically(path, number_table_csv(header, table))


# ---------------------------------------------------------------------------
# Reading.


def _get(data: Mapping, key: str, where: str = ""):
    if key not in data:
        raise PlanFileError(f"{where}{key}: missing")
    return data[key]


def _fail(where: str, reason: str) -> PlanFileError:
    return PlanFileError(f"{where}: {reason}")


def _num_list(value, where: str, length: int | None = None) -> np.ndarray:
    if not isinstance(value, list):
        raise PlanFileError(f"{where}: expected a list of numbers")
    arr = real_array(value, where, _fail)
    if arr.ndim != 1 or (length is not None and len(arr) != length):
        raise PlanFileError(f"{where}: expected a list of {length} numbers")
    if not np.isfinite(arr).all():
        raise PlanFileError(f"{where}: not finite")
    return arr


def _points(value, where: str, n: int) -> np.ndarray:
    """An (n, 2) list of finite points."""
    if not isinstance(value, list) or len(value) != n:
        raise PlanFileError(f"{where}: expected {n} points [x, y]")
    return np.array([_num_list(p, f"{where}[{i}]", 2) for i, p in enumerate(value)]).reshape(n, 2)


def _num(value, where: str) -> float:
    if not isinstance(value, (int, float)):  # JSON's numbers, not numpy's
        raise PlanFileError(f"{where}: must be a finite number, got {kind(value)}")
    return check_real(value, where, error=PlanFileError)


def _count(value, where: str) -> int:
    """A non-negative integer that fits in 63 bits."""
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < 2 ** 63:
        raise PlanFileError(f"{where}: expected an integer >= 0")
    return value


def _rows(data, key: str) -> list:
    rows = _get(data, key)
    if not isinstance(rows, list) or not all(isinstance(r, Mapping) for r in rows):
        raise PlanFileError(f"{key}: expected a list of mappings")
    return rows


def _check_steps(steps, stored, key: str, tol: float) -> None:
    """The stored step rows must be the recomputed optimal steps."""
    if len(stored) != steps.eta:
        raise PlanFileError(f"{key}: {len(stored)} stored, but the embedded scenario has "
                            f"{steps.eta} optimal steps")
    n = steps.n_robots
    speeds = np.asarray(steps.speeds).reshape(n, steps.eta)
    for j, row in enumerate(stored):
        where = f"{key}[{j}]."
        checks = (("duration", _num(_get(row, "duration", where), where + "duration"), steps.durations[j]),
                  ("heading", _num(_get(row, "heading", where), where + "heading"), steps.headings[j]))
        for name, got, want in checks:
            if abs(got - want) > tol:
                raise PlanFileError(f"{where}{name}: {got!r} does not match the optimal steps "
                                    f"of the embedded scenario ({float(want)!r})")
        v = _num_list(_get(row, "speeds", where), where + "speeds", n)
        if np.max(np.abs(v - speeds[:, j]), initial=0.0) > 1e-9:
            raise PlanFileError(f"{where}speeds: do not match the optimal steps of the embedded scenario")


def _pieces(rows, key: str, eta_of) -> tuple[Piece, ...]:
    """Schedule rows -> pieces; ``eta_of(leg)`` is the step count of a leg (None: no such leg)."""
    out = []
    for k, row in enumerate(rows):
        where = f"{key}[{k}]."
        leg = row.get("leg", 0)
        if isinstance(leg, bool) or not isinstance(leg, int) or eta_of(leg) is None:
            raise PlanFileError(f"{where}leg: not a leg of this plan")
        eta = eta_of(leg)
        step = _get(row, "step", where)
        if isinstance(step, bool) or not isinstance(step, int) or not 0 <= step < eta:
            raise PlanFileError(f"{where}step: expected an integer in [0, {eta})")
        out.append(Piece(step, _num(_get(row, "duration", where), where + "duration"), leg))
    return tuple(out)


def plan_from_dict(data: Mapping, *, folder=None) -> Plan:
    """Rebuild a :class:`Plan` from plan file content (see :func:`read_plan`).

    ``folder``: the plan file's folder; a map the file names is looked for
    there first, at ``map_relative`` (see :func:`_map_candidates`)."""
    status, message = _header(data)
    scenario = _embedded_scenario(data, _scenario_mapping(data), folder)
    n = scenario.n_robots
    steps = optimal_steps(scenario.displacements, scenario.max_speeds)
    _check_steps(steps, _rows(data, "steps"), "steps", STEPS_TOL * scenario.scale)
    legs = _legs(data, scenario)
    if legs:
        def eta_of(leg):
            if not 0 <= leg < len(legs):
                return None
            return legs[leg].steps.eta
    else:
        def eta_of(leg):
            return steps.eta if leg == 0 else None
    schedule = _pieces(_rows(data, "schedule"), "schedule", eta_of)
    controls = _controls(_rows(data, "controls"), n)
    stats = _stats(data.get("stats") or {})
    raw_waypoints = data.get("waypoints") or []
    if not isinstance(raw_waypoints, list):
        raise PlanFileError("waypoints: expected a list of configurations")
    waypoints = tuple(_points(w, f"waypoints[{k}]", n) for k, w in enumerate(raw_waypoints))
    path_bound = _num(data.get("path_lower_bound", 0.0), "path_lower_bound")
    _check_consistent(data, status, scenario, steps, legs, schedule, controls, waypoints,
                      path_bound)
    plan = Plan(status, message, scenario, steps, schedule, controls, stats,
                legs, waypoints, path_bound)
    if status.collision_free:
        cert = certify(scenario, controls)
        if not cert.ok:
            raise PlanFileError(f"status: {status.value}, but the certificate rejects the controls: "
                                f"{cert.violations[0]}")
    return plan


def _header(data) -> tuple[Status, str]:
    """The format, version, status and message of plan file content."""
    if not isinstance(data, Mapping):
        raise PlanFileError("expected a JSON object at the top level")
    if data.get("format", FORMAT) != FORMAT:
        raise PlanFileError(f"format: expected {FORMAT!r}, got {_plain(data.get('format'))!r}")
    version = data.get("version", VERSION)
    if version not in (VERSION, MAP_VERSION) or isinstance(version, bool):
        raise PlanFileError(f"version: expected {VERSION} or {MAP_VERSION}, got {_plain(version)!r}")
    if (version == MAP_VERSION) != ("map" in data):
        raise PlanFileError(f"version: {version}, but the file " + ("names no map" if version == MAP_VERSION
                                                                   else "names a map (version 2)"))
    status_text = _get(data, "status")
    try:
        status = Status(status_text)
    except ValueError:
        choices = ", ".join(s.value for s in Status)
        raise PlanFileError(f"status: {_plain(status_text)!r} is not one of {choices}") from None
    message = _get(data, "message")
    if not isinstance(message, str):
        raise PlanFileError("message: expected a string")
    return status, message


def _scenario_mapping(data: Mapping) -> dict:
    """The embedded scenario's keys, as a scenario file has them."""
    mapping = {"name": _get(data, "name"), "robots": _get(data, "robots"),
               "obstacles": data.get("obstacles") or [], "workspace": data.get("workspace")}
    if data.get("description"):
        mapping["description"] = data["description"]
    for key in ("planner", "field"):
        if data.get(key) is not None:
            mapping[key] = data[key]
    return mapping


def _legs(data: Mapping, scenario: Scenario) -> tuple[Leg, ...]:
    """The ``legs``, each leg's steps recomputed and checked."""
    legs = []
    n = scenario.n_robots
    for q, row in enumerate(_rows(data, "legs") if data.get("legs") else []):
        where = f"legs[{q}]."
        a = _points(_get(row, "start", where), f"{where}start", n)
        b = _points(_get(row, "goal", where), f"{where}goal", n)
        leg_steps = optimal_steps(a - b, scenario.max_speeds)
        _check_steps(leg_steps, _rows(row, "steps"), where + "steps", STEPS_TOL * scenario.scale)
        leg_pieces = _pieces(_rows(row, "schedule"), where + "schedule", lambda _, eta=leg_steps.eta: eta)
        legs.append(Leg(a, b, leg_steps, leg_pieces))
    return tuple(legs)


def _controls(rows: list, n: int) -> Controls:
    """The ``controls`` rows of ``n`` robots."""
    headings, durations, table, rates = [], [], [], []
    for k, row in enumerate(rows):
        where = f"controls[{k}]."
        headings.append(_num(_get(row, "heading", where), where + "heading"))
        durations.append(_num(_get(row, "duration", where), where + "duration"))
        table.append(_num_list(_get(row, "speeds", where), where + "speeds", n))
        rates.append(_num(row.get("turn_rate", 0.0), where + "turn_rate"))
    return Controls(headings, durations, np.array(table).reshape(len(rows), n), rates)


def _stats(raw_stats) -> Stats:
    """The ``stats`` mapping: the standard fields checked, the rest kept as extras."""
    if not isinstance(raw_stats, Mapping):
        raise PlanFileError("stats: expected a mapping")
    extra = {k: v for k, v in raw_stats.items() if k not in _STATS_FIELDS}
    planner_name = raw_stats.get("planner", "")
    if not isinstance(planner_name, str):
        raise PlanFileError("stats.planner: expected a string")
    time_s = _num(raw_stats.get("time_s", 0.0), "stats.time_s")
    if time_s < 0:
        raise PlanFileError("stats.time_s: must be >= 0")
    return Stats(planner=planner_name, time_s=time_s,
                 collision_checks=_count(raw_stats.get("collision_checks", 0), "stats.collision_checks"),
                 switches=_count(raw_stats.get("switches", 0), "stats.switches"),
                 seed=_count(raw_stats.get("seed", 0), "stats.seed"), extra=extra)


def _embedded_scenario(data: Mapping, mapping: dict, folder=None) -> Scenario:
    """The scenario of a plan file; a map it names is read again, and must
    be there with the same bytes."""
    if "map" in data:
        mapping.update({key: data[key] for key in _MAP_KEYS[:3] if key in data})
        mapping["map"] = _find_map(data, folder)
        mapping.pop("workspace", None)  # the map's border
    try:
        scenario = parse_scenario(mapping)
    except ScenarioError as exc:
        if exc.field == "map":
            raise PlanFileError(f"map: {exc.reason} (the plan file names this map for its "
                                f"obstacles)") from None
        raise PlanFileError(f"embedded scenario: {exc}") from None
    source = scenario.map_source
    if source is not None and source.sha256 != data.get("map_sha256"):
        raise PlanFileError(f"map: {source.path} is not the map this plan was made on (its sha256 "
                            f"{source.sha256[:12]}... differs from map_sha256 "
                            f"{str(_plain(data.get('map_sha256')))[:12]}...)")
    ws, border = data.get("workspace"), scenario.workspace
    if source is not None and ws is not None and border is not None \
            and ws != [float(v) for v in border.bounds]:
        raise PlanFileError("workspace: is not the border of the map the file names")
    return scenario


def _map_candidates(data: Mapping, folder) -> list[str]:
    """Where the map a plan file names may be, in the order tried: its path
    relative to the plan file's ``folder`` (``map_relative``, which
    :func:`write_plan` records), then its absolute path (``map``)."""
    relative = data.get("map_relative")
    if relative is not None and (not isinstance(relative, str) or not relative.strip()):
        raise PlanFileError("map_relative: expected a path relative to the plan file's folder")
    candidates = [] if relative is None or folder is None else [os.path.join(folder, relative)]
    if isinstance(data["map"], str):
        candidates.append(data["map"])
    return candidates


def _find_map(data: Mapping, folder):
    """The first of :func:`_map_candidates` that holds the map with the
    recorded ``map_sha256``; else the first that exists (then, or when
    none does, reading or the hash check refuses the file, naming it)."""
    existing = [path for path in _map_candidates(data, folder) if os.path.isfile(path)]
    for path in existing:
        try:  # read as the map reader would: a regular file within its size limit
            raw = read_input_file(path, MAX_SCENARIO_BYTES, lambda _where, reason: PlanFileError(reason),
                                  "map file")
        except PlanFileError:
            continue
        if map_digest(raw) == data.get("map_sha256"):
            return path
    return existing[0] if existing else data["map"]


def _check_consistent(data, status, scenario, steps, legs, schedule, controls, waypoints,
                      path_bound: float = 0.0) -> None:
    """A plan file must not contradict itself: the controls are the schedule's
    rows, the schedule applies every step in full, the legs join the starts
    to the goals through the waypoints, and the stored costs are the derived
    ones. Each failure names the field."""
    scale = scenario.frame.length
    tol = STEPS_TOL * scale
    # With a turning field the controls are the schedule's rows with rotation
    # rows in between and re-timed (planner.control.turning): only the certificate
    # can judge them, and rotations alone make a plan feasible.
    turning = scenario.field is not None and scenario.field.turning
    # A feasible plan too large to list its legs (planner.fallback.driver's
    # MAX_LEG_ENTRIES) carries the control table alone, with no schedule:
    # then, as with turning, only the certificate judges it.
    table_only = status is Status.FEASIBLE and not legs and not schedule and len(controls) > 0
    if status is Status.FEASIBLE and not legs and not (turning or table_only):
        raise PlanFileError("legs: a feasible plan is a chain of legs, and none is listed")
    turning = turning or table_only
    if status is Status.OPTIMAL and legs:
        raise PlanFileError("legs: an optimal plan applies the optimal steps alone, but legs are listed")
    if not turning and len(controls) != len(schedule):
        raise PlanFileError(f"controls: {len(controls)} rows, but the schedule has {len(schedule)} "
                            f"pieces (one row per piece)")
    owners = [leg.steps for leg in legs] if legs else [steps]
    if any(b.leg < a.leg for a, b in zip(schedule, schedule[1:])):
        raise PlanFileError("schedule: legs must be applied in order")
    n = scenario.n_robots
    for k, piece in enumerate(schedule):
        own = owners[piece.leg]
        heading, speeds = own.headings[piece.step], np.asarray(own.speeds).reshape(n, own.eta)[:, piece.step]
        if not turning and (abs(controls.headings[k] - heading) > 1e-9
                            or abs(controls.durations[k] - piece.duration) > tol
                            or np.max(np.abs(controls.speeds[k] - speeds), initial=0.0) > 1e-9):
            raise PlanFileError(f"controls[{k}]: does not match schedule[{k}] (step {piece.step}"
                                + (f" of leg {piece.leg}" if legs else "") + ")")
        if piece.duration < 0:
            raise PlanFileError(f"schedule[{k}].duration: must be >= 0")
    # Each leg's pieces, in one pass (a plan of many legs stays linear).
    by_leg: list[list] = [[] for _ in owners]
    for piece in schedule:
        by_leg[piece.leg].append((piece.step, piece.duration))
    for q, own in enumerate(owners if not table_only else ()):
        used = np.zeros(own.eta)
        for step, duration in by_leg[q]:
            used[step] += duration
        where = f"legs[{q}] " if legs else ""
        for j in np.flatnonzero(np.abs(used - own.durations) > tol * max(1.0, own.cost)):
            raise PlanFileError(f"schedule: applies step {j} {where}for {used[j]:.6g} s, but the step "
                                f"lasts {float(own.durations[j]):.6g} s")
    for q, leg in enumerate(legs):
        if by_leg[q] != [(p.step, p.duration) for p in leg.schedule]:
            raise PlanFileError(f"legs[{q}].schedule: does not match the plan's schedule for leg {q}")
    if legs:
        chain = [scenario.starts] + [leg.goal for leg in legs]
        for q, leg in enumerate(legs):
            if np.max(np.abs(leg.start - chain[q]), initial=0.0) > tol:
                raise PlanFileError(f"legs[{q}].start: " + ("is not the scenario's starts" if q == 0
                                                             else f"is not where legs[{q - 1}] ends"))
        if np.max(np.abs(legs[-1].goal - scenario.goals), initial=0.0) > tol:
            raise PlanFileError(f"legs[{len(legs) - 1}].goal: is not the scenario's goals")
        if waypoints:
            if len(waypoints) != len(legs) + 1:
                raise PlanFileError(f"waypoints: {len(waypoints)} configurations for {len(legs)} legs "
                                    f"(expected {len(legs) + 1})")
            for k, (w, c) in enumerate(zip(waypoints, chain)):
                if np.max(np.abs(w - c), initial=0.0) > tol:
                    raise PlanFileError(f"waypoints[{k}]: is not where the legs meet")
    elif waypoints:
        raise PlanFileError("waypoints: listed, but the plan has no legs")
    derived = {"cost": controls.total_time, "optimal_cost": steps.cost,
               "lower_bound": max(steps.cost, path_bound), "worst_case_bound": steps.worst_case_bound}
    if status.collision_free and steps.cost > 0:
        derived["optimality_gap"] = max(controls.total_time / steps.cost - 1.0, 0.0)
    for key, want in derived.items():
        got = data.get(key)
        if got is None:
            continue
        got = _num(got, key)
        if abs(got - want) > 1e-9 * max(1.0, abs(want)):
            raise PlanFileError(f"{key}: {got:.6g} stored, but the plan gives {want:.6g}")
    _check_model_cost(data.get("model_cost"), CostModel.of(scenario).breakdown(controls))


def _check_model_cost(stored, want) -> None:
    """``model_cost`` (optional: older files lack it) must be the breakdown
    the embedded field's cost model gives the controls."""
    if stored is None:
        return
    if not isinstance(stored, Mapping):
        raise PlanFileError("model_cost: expected a mapping")
    for key, value in want.as_dict().items():
        where = f"model_cost.{key}"
        got = _count(_get(stored, key, "model_cost."), where) if key == "switches" \
            else _num(_get(stored, key, "model_cost."), where)
        if abs(got - value) > 1e-9 * max(1.0, abs(value)):
            raise PlanFileError(f"{where}: {got:.6g} stored, but the plan gives {value:.6g}")


def read_plan(path) -> Plan:
    """Read a plan file written by :func:`write_plan`.

    The scenario is rebuilt from the embedded robots, obstacles and workspace
    and validated; the optimal steps are recomputed and must match the stored
    ones; a plan whose status says collision-free must pass the certificate.

    Raises
    ------
    PlanFileError
        Naming the file and the offending field.
    """
    path = input_path(path, _fail)
    raw = read_input_file(path, MAX_PLAN_BYTES, _fail, "plan file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise PlanFileError(f"{path}: not a text file (not UTF-8)") from None
    with gc_paused():
        return _plan_from_text(text, path)


def _plan_from_text(text: str, path: str) -> Plan:
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise PlanFileError(f"{path}: not valid JSON (line {exc.lineno}, column {exc.colno})") from None
    except ValueError as exc:  # e.g. an integer of more than 4300 digits
        raise PlanFileError(f"{path}: not a plan file ({exc})") from None
    except RecursionError:
        raise PlanFileError(f"{path}: nested too deeply to be a plan file") from None
    try:
        return plan_from_dict(data, folder=os.path.dirname(os.path.abspath(path)))
    except PlanFileError as exc:
        raise PlanFileError(f"{path}: {exc}") from None
    except RecursionError:
        raise PlanFileError(f"{path}: nested too deeply to be a plan file") from None
