"""Collision-free start and goal configurations: robot disks pairwise
disjoint, clear of every obstacle and inside the workspace."""

from __future__ import annotations

import numpy as np

from .._geometry import near_pairs
from ..errors import ScenarioError
from .scene import Scenario
from .schema import TOUCH_TOL, Workspace

__all__ = ["check_configurations", "check_configuration"]


def check_configurations(scenario: Scenario, *, tol: float = TOUCH_TOL) -> None:
    """Raise :class:`ScenarioError` unless the start and the goal configuration
    are collision-free: robot disks pairwise disjoint, clear of every obstacle
    and inside the workspace (touching within ``tol`` times the scene's extent
    is allowed; regions are open sets). The checks run in coordinates
    relative to the scene's reference point (:attr:`Scenario.frame`)."""
    check_configuration(scenario, scenario.starts, "start", tol=tol)
    check_configuration(scenario, scenario.goals, "goal", tol=tol)


def check_configuration(scenario: Scenario, points, when: str, *, tol: float = TOUCH_TOL) -> None:
    """:func:`check_configurations` for one configuration of the robots,
    ``points`` (n, 2) in the scene's coordinates; ``when`` names it in the
    error (``start``, ``goal``, ``waypoint``).

    Examples
    --------
    >>> sc = Scenario.from_arrays([[0, 0], [3, 0]], [[1, 0], [4, 0]], radii=0.5)
    >>> check_configuration(sc, [[0, 0], [2, 0]], "waypoint")  # clear: no error
    >>> try:
    ...     check_configuration(sc, [[0, 0], [0.5, 0]], "waypoint")
    ... except ScenarioError as exc:
    ...     print(exc.field)
    robots[0]
    """
    # relative to the frame's origin, moving only what is checked (not a
    # centred copy of every obstacle: a map has tens of thousands)
    frame = scenario.frame
    pts = frame.local(np.asarray(points, dtype=float).reshape(-1, 2))
    atol = frame.tolerance(tol)
    _check_pairs(scenario, pts, when, atol)
    _check_obstacles(scenario, pts, when, atol, frame.origin)
    _check_walls(scenario, pts, when, atol, frame.origin)


def _overlap(where: str, sentence: str) -> ScenarioError:
    """An error whose message is a whole sentence naming both things."""
    err = ScenarioError("", sentence)
    err.field, err.reason = where, sentence
    return err


def _label(scenario: Scenario, i: int) -> str:
    return f"robots[{i}] ({scenario.robots[i].name})"


def _check_pairs(scenario, pts, when, atol):
    if len(pts) < 2:
        return
    radii = scenario.radii
    # the pairs that may overlap, in robot order (the first one is named)
    i, j = near_pairs(pts, 2.0 * float(radii.max()) + atol)
    if not len(i):
        return
    gap = np.hypot(*(pts[i] - pts[j]).T) - radii[i] - radii[j]
    bad = np.flatnonzero(gap < -atol)
    if len(bad):
        a, b = int(i[bad[0]]), int(j[bad[0]])
        raise _overlap(f"robots[{a}]", f"{_label(scenario, a)} and {_label(scenario, b)} overlap at {when}")


def _check_obstacles(scenario, pts, when, atol, origin):
    """The first obstacle (in order) a robot overlaps, and its first robot;
    polygons through an index (a map has thousands). ``pts`` and the checks
    are relative to ``origin``."""
    radii = scenario.radii
    worst = None  # (obstacle, robot)
    is_disk = np.ones(len(scenario.obstacles), bool)
    is_disk[list(scenario.polygon_stack[0])] = False
    for o in np.flatnonzero(is_disk).tolist():
        obs = scenario.obstacles[o]
        gap = np.hypot(*(pts - (obs.center - origin)).T) - radii - obs.radius
        bad = np.flatnonzero(gap < -atol)
        if len(bad):
            worst = (o, int(bad[0]))
            break
    hit = _polygon_overlaps(scenario, pts, atol, origin)
    if hit is not None and (worst is None or hit < worst):
        worst = hit
    if worst is not None:
        o, i = worst
        raise _overlap(f"robots[{i}]", f"{_label(scenario, i)} and obstacles[{o}] overlap at {when}")


#: Up to this many robot x polygon pairs, polygons whose bounding box is
#: beyond every robot's reach are left out before shapely sees them.
_BOX_PAIRS = 1_000_000


def _polygon_overlaps(scenario, pts, atol, origin):
    """(obstacle, robot) of the first polygon obstacle a robot disk
    overlaps, or None; relative to ``origin``."""
    import shapely

    index, sizes, stacked = scenario.polygon_stack
    if not index or not len(pts):
        return None
    radii = scenario.radii
    reach = float(radii.max()) + atol
    stacked = stacked - origin
    if len(pts) * len(index) <= _BOX_PAIRS:  # a box farther than any robot reaches: left out
        first = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        lo = np.stack([np.minimum.reduceat(stacked[:, a], first) for a in (0, 1)], axis=1)
        hi = np.stack([np.maximum.reduceat(stacked[:, a], first) for a in (0, 1)], axis=1)
        gap = np.maximum(np.maximum(lo[None] - pts[:, None], pts[:, None] - hi[None]), 0.0)
        near = np.flatnonzero((np.hypot(gap[..., 0], gap[..., 1]) <= 2.0 * reach).any(axis=0))
        keep = np.repeat(np.isin(np.arange(len(index)), near), sizes)
        index, sizes, stacked = [index[k] for k in near.tolist()], sizes[near], stacked[keep]
        if not index:
            return None
    rings = shapely.linearrings(stacked, indices=np.repeat(np.arange(len(sizes)), sizes))
    polys = shapely.polygons(rings)
    points = shapely.points(pts)
    pi, gi = shapely.STRtree(polys).query(points, predicate="dwithin", distance=reach)
    if not len(pi):
        return None
    # A point robot on an edge touches; one inside (deeper than atol) overlaps.
    core = shapely.buffer(polys[gi], -atol, join_style="mitre") if atol > 0 else polys[gi]
    bad = (shapely.distance(polys[gi], points[pi]) < radii[pi] - atol) | shapely.contains(core, points[pi])
    if not bad.any():
        return None
    o = np.asarray(index)[gi[bad]]
    first = np.lexsort((pi[bad], o))[0]
    return int(o[first]), int(pi[bad][first])


def _check_walls(scenario, pts, when, atol, origin):
    ws = scenario.workspace
    if ws is None:
        return
    ws = Workspace(ws.xmin - origin[0], ws.ymin - origin[1], ws.xmax - origin[0], ws.ymax - origin[1])
    r = scenario.radii
    inside = ((pts[:, 0] - r >= ws.xmin - atol) & (pts[:, 0] + r <= ws.xmax + atol)
              & (pts[:, 1] - r >= ws.ymin - atol) & (pts[:, 1] + r <= ws.ymax + atol))
    bad = np.flatnonzero(~inside)
    if len(bad):
        i = int(bad[0])
        raise _overlap(f"robots[{i}]", f"{_label(scenario, i)} is not inside the workspace at {when}")
