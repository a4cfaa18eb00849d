"""The plan the replan policy executes, and the scene it plans in.

A *chain* is the list of legs still to run (:class:`_Leg`: pieces of one
leg's optimal steps to its goal); :func:`_shifted` re-solves its current leg
from a measurement (:mod:`planner.closedloop.replan`'s notes, step 3) and
:func:`_advance` runs it forward. :func:`_inflated` is the planning scene:
robots and obstacles grown by margin / 2, walls moved in by margin / 2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely

from ..control.plan import Controls, Piece
from ..control.steps import StepPlan, optimal_steps
from ..problem.scenario import DiskObstacle, FieldSettings, PolygonObstacle, Scenario, Workspace
from ..result import Plan

# --- the plan being executed ---------------------------------------------

@dataclass
class _Leg:
    """A leg still to run (mutable, private): ``pieces`` of ``steps`` take the
    robots to ``goal`` (n, 2)."""

    goal: np.ndarray
    steps: StepPlan
    pieces: list


def _chain_of(plan: Plan) -> list[_Leg]:
    if plan.legs:
        return [_Leg(np.asarray(leg.goal, dtype=float), leg.steps, list(leg.schedule))
                for leg in plan.legs]
    return [_Leg(np.asarray(plan.scenario.goals, dtype=float), plan.steps, list(plan.schedule))]


def _moves_while_turning(table: Controls) -> bool:
    """Whether some robot moves while the field turns in ``table`` (a
    move-while-turning plan, which the controller follows as it is)."""
    turning = table.turn_rates != 0
    return bool(np.any(table.speeds[turning] != 0))


def _table(leg: _Leg) -> Controls:
    """The leg's control table, from its steps' speeds (computed once per
    set of steps and kept: a replan builds the same legs' tables several
    times, and the tail's legs every period)."""
    idx = np.array([p.step for p in leg.pieces], dtype=int)
    return Controls(leg.steps.headings[idx], [p.duration for p in leg.pieces], leg.steps.speeds[:, idx].T)


def _controls(chain: list[_Leg], n: int) -> Controls:
    tables = [_table(leg) for leg in chain if leg.pieces]
    return Controls.concatenate(tables) if tables else Controls([], [], np.zeros((0, n)))


def _advance(chain: list[_Leg], span: float) -> list[_Leg]:
    """The chain after ``span`` seconds of it have run (in the model)."""
    out = []
    for leg in chain:
        pieces = []
        for p in leg.pieces:
            if span >= p.duration - 1e-12 * max(1.0, p.duration):  # no float crumbs left
                span = max(span - p.duration, 0.0)
            else:
                pieces.append(Piece(p.step, p.duration - span, p.leg))
                span = 0.0
        if pieces:
            out.append(_Leg(leg.goal, leg.steps, pieces))
    return out


def _heading_gap(a: float, b: float) -> float:
    """Angle between two headings as lines (mod pi)."""
    d = abs(a - b) % math.pi
    return min(d, math.pi - d)


def _least_rotation_slot(pieces: list, heading: float, headings, start: float | None,
                         first: int = 0) -> int:
    """Where, at ``first`` or later, a piece of heading ``heading`` goes
    among ``pieces`` (of steps with ``headings``) so that the field,
    starting at ``start`` (None: free), turns the least."""
    seq = [start] + [float(headings[p.step]) for p in pieces] + [None]

    def gap(a, b):
        return 0.0 if a is None or b is None else _heading_gap(a, b)

    added = np.array([gap(seq[i], heading) + gap(heading, seq[i + 1]) - gap(seq[i], seq[i + 1])
                      for i in range(len(pieces) + 1)])
    # ties go late: a step the field has just left is not turned back to first
    added[:first] = np.inf
    return int(np.flatnonzero(added <= added.min() + 1e-9)[-1])


def _shifted(chain: list[_Leg], measured: np.ndarray, goals: np.ndarray,
             max_speeds=None, heading: float | None = None, turning: bool = False,
             park: float = 0.0) -> list[_Leg]:
    """The rest of ``chain`` run from ``measured``: the current leg re-solved
    for the measured offsets (robots' top speeds ``max_speeds``, default 1), its schedule
    order kept (see :mod:`planner.closedloop.replan`). New steps go first, or, when the
    field is ``turning`` (from ``heading``), after the others, where they
    add the least rotation: the residuals a measurement error leaves are
    re-made at every replan, and turning back for them now would be paid
    again and again.

    A robot the rest of the leg does not move and that stands within
    ``park`` of the leg's goal stays where it is: re-solved with the others,
    its millimetres of residual would make it travel along every step and
    back (the optimal steps run every robot at full speed), into whatever
    its parked place is next to. The leg then ends up to ``park`` off its
    goal for that robot (:func:`_waypoint_error` says by how much)."""
    leg = chain[0] if chain else _Leg(goals, optimal_steps(measured - goals, max_speeds), [])
    remaining = np.zeros(leg.steps.eta)
    for p in leg.pieces:
        remaining[p.step] += p.duration
    offsets = measured - leg.goal
    still = ~np.any(leg.steps.speeds[:, remaining > 0] != 0, axis=1)
    offsets[still & (np.hypot(*offsets.T) <= park)] = 0.0
    new = optimal_steps(offsets, max_speeds)
    pairs = sorted((_heading_gap(float(leg.steps.headings[j]), float(new.headings[k])), j, k)
                   for j in np.flatnonzero(remaining > 0) for k in range(new.eta))
    match: dict[int, int] = {}
    used: set[int] = set()
    for _, j, k in pairs:
        if j not in match and k not in used:
            match[int(j)] = int(k)
            used.add(k)
    fresh = [Piece(k, float(new.durations[k])) for k in range(new.eta) if k not in used]
    kept = [Piece(match[p.step], p.duration * float(new.durations[match[p.step]]) / remaining[p.step])
            for p in leg.pieces if p.step in match]
    if turning:
        pieces = [p for p in kept if p.duration > 0]
        last = len(pieces)
        for p in (p for p in fresh if p.duration > 0):
            pieces.insert(_least_rotation_slot(pieces, float(new.headings[p.step]), new.headings,
                                               heading, first=last), p)
    else:
        pieces = [p for p in fresh + kept if p.duration > 0]
    return [_Leg(leg.goal, new, pieces)] + chain[1:]


def _waypoint_error(chain: list[_Leg], measured: np.ndarray, n: int) -> float:
    """How far (at most, over the robots) the first leg of ``chain`` run from
    ``measured`` ends from its goal: the legs after it, certified between
    the waypoints, then run translated by up to that much."""
    if not chain:
        return 0.0
    ends = measured + _controls(chain[:1], n).displacement()
    return float(np.max(np.hypot(*(ends - chain[0].goal).T), initial=0.0))


# --- the planning scene ---------------------------------------------------

def _inflated(scenario: Scenario, starts: np.ndarray, goals: np.ndarray, margin: float,
              field: FieldSettings | None = None, grown=None) -> Scenario:
    """``scenario`` from ``starts`` to ``goals`` with robots and obstacles grown
    by margin / 2 and walls moved in by margin / 2 (polygons: a mitred
    buffer, which contains the exact Minkowski sum), and ``field``.
    ``grown``: the (obstacles, workspace) of :func:`_grown` for this margin,
    when the caller keeps them (a map's hundreds of polygons take longer to
    grow than a replan has)."""
    obstacles, ws = _grown(scenario, margin) if grown is None else grown
    return Scenario.from_arrays(starts, goals, np.asarray(scenario.radii) + 0.5 * margin, obstacles,
                                ws, name=scenario.name, planner=scenario.planner,
                                max_speeds=scenario.max_speeds, field=field)


def _grown(scenario: Scenario, margin: float):
    """(obstacles, workspace) of ``scenario`` grown / moved in by margin / 2."""
    h = 0.5 * margin
    obstacles: list[DiskObstacle | PolygonObstacle] = []
    for obs in scenario.obstacles:
        if isinstance(obs, DiskObstacle):
            obstacles.append(DiskObstacle(obs.center, obs.radius + h))
        elif h > 0:
            grown = shapely.Polygon(obs.vertices).buffer(h, join_style="mitre")
            obstacles.append(PolygonObstacle(np.asarray(grown.exterior.coords)[:-1]))
        else:
            obstacles.append(obs)
    ws = scenario.workspace
    if ws is not None:
        ws = Workspace(ws.xmin + h, ws.ymin + h, ws.xmax - h, ws.ymax - h)
    return tuple(obstacles), ws
