"""Roadmap: shortest paths of single robots through the free space.

A lattice of the free space, searched lazily (:mod:`planner.fallback.lattice`):
only the tiles a search expands are built, so the size of the map is no
limit. On a grid map the lattice is the cell centres (8-connected, exact
tests on the raster of blocked cells), which keeps every one-cell corridor;
for a robot of radius below half a cell it is complete, so a failed search
there proves that the robot cannot reach its goal. In other scenes (and for
larger robots) the lattice has ``DEFAULT_RESOLUTION`` points a side (grid
maps: the cell centres), refined (spacing halved, up to ``MAX_REFINE``
times) for a robot whose search fails while the free space may still join
its start and goal; :meth:`Roadmap.unreachable` says which, and why. Each
robot's start and goal are joined to the lattice points around them; the A*
path is then shortened by string pulling (jump to the farthest later point
the straight segment to which is clear; exact segment tests with shapely).

Parked robots (disks at start or goal points) block the lattice nodes and
edges near them (:meth:`planner.fallback.lattice.Lattice.parked_blocks`,
cached per point), and the pulled segments are tested against them exactly.

The clearance tests here are plain predicates; the certificate re-checks
every plan independently.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

from .._arrays import read_only
from .._geometry import point_segment_distance as _point_segment_distance, stacked_rings
from ..budget import Budget
from ..deadline import Stage, check_deadline, past
from ..problem.scenario import DiskObstacle, Scenario
from .._scene import Obstacles as _Obstacles, scene_box as _scene_box
from .lattice import Lattice, Raster, astar, rasterize

__all__ = ["Roadmap", "Path", "lattice_spacing"]

#: Clearance kept beyond touching, relative to the scene scale, so a path
#: does not depend on the certificate accepting contact up to rounding.
MARGIN = 1e-7

#: Lattice points per workspace side when the scene is not a grid map.
DEFAULT_RESOLUTION = 64

#: Times the spacing may be halved for a robot whose search fails.
MAX_REFINE = 3

#: Largest lattice (points) a refinement may make (its flags take 2 bytes a point).
MAX_LATTICE = 1 << 24

#: Later path points one string-pulling step looks at (one vectorized test).
PULL_WINDOW = 48

#: String-pulling passes at most (each on the previous pass's corners).
PULL_PASSES = 3

#: Disks parked on a straight line a one-bend detour tries to pass.
DETOUR_BLOCKERS = 3

#: Path segments tested against every terminal at once (memory: chunk x 2n).
BLOCKER_CHUNK = 128


@dataclass(frozen=True)
class Path:
    """A polyline ``points`` (k, 2) from a start to a goal; ``length`` its length."""

    points: np.ndarray
    length: float

    def __post_init__(self):
        object.__setattr__(self, "points", read_only(self.points).reshape(-1, 2))
        object.__setattr__(self, "length", float(self.length))


def _grid_cell(scenario: Scenario, lo: np.ndarray) -> float | None:
    """The side c of a grid all polygon vertices lie on (relative to ``lo``),
    when there is one: the scene was made from a grid map."""
    ids, sizes, stacked = scenario.polygon_stack  # made once (a map has tens of thousands)
    if not ids:
        return None
    v, nxt, _, _ = stacked_rings(stacked, sizes)
    edges = np.abs(v[nxt] - v).ravel()
    tol = 1e-9 * scenario.scale
    edges = edges[edges > tol]
    if not len(edges):
        return None
    c = float(edges.min())
    q = (v - lo) / c
    if np.max(np.abs(q - np.round(q))) > 1e-6:
        return None
    return c


def _scene_raster(scenario: Scenario, lo: np.ndarray, hi: np.ndarray) -> Raster | None:
    """The blocked cells of a grid map scene: every polygon rectilinear with
    its vertices on one grid of side c from ``lo``; None otherwise."""
    c = _grid_cell(scenario, lo)
    if c is None:
        return None
    _, sizes, stacked = scenario.polygon_stack
    ringed = stacked_rings(stacked, sizes)
    v, nxt = ringed[0], ringed[1]
    d = v[nxt] - v
    if np.any((d[:, 0] != 0) & (d[:, 1] != 0)):
        return None
    nx, ny = (int(k) for k in np.ceil((hi - lo) / c - 1e-9))
    return Raster(rasterize((), lo, c, (nx, ny), ringed), lo, c)


def lattice_spacing(scenario: Scenario) -> tuple[float, float]:
    """Spacing h of the first lattice and the offset of its first point from
    the scene box's lower-left corner: the cell side and half of it on a grid
    map (the cell centres), else ``DEFAULT_RESOLUTION`` points a side.

    Examples
    --------
    >>> from planner import Scenario, Workspace, PolygonObstacle
    >>> sc = Scenario.from_arrays([[0.5, 0.5]], [[3.5, 0.5]], 0.3, workspace=Workspace(0, 0, 4, 2),
    ...                           obstacles=[PolygonObstacle([[1, 1], [2, 1], [2, 2], [1, 2]])])
    >>> lattice_spacing(sc)
    (1.0, 0.5)
    """
    lo, hi = _scene_box(scenario)
    c = _grid_cell(scenario, lo)
    if c is not None:
        return c, c / 2
    return float(np.max(hi - lo)) / DEFAULT_RESOLUTION, 0.0


class Roadmap:
    """Shortest paths of the robots of ``scenario``, each for its own radius.

    Examples
    --------
    >>> from planner import Scenario, Workspace, PolygonObstacle
    >>> wall = PolygonObstacle([[1, 0], [2, 0], [2, 2], [1, 2]])
    >>> sc = Scenario.from_arrays([[0.5, 0.5]], [[2.5, 0.5]], 0.3, workspace=Workspace(0, 0, 3, 3),
    ...                           obstacles=[wall])
    >>> rm = Roadmap(sc)
    >>> path = rm.shortest_path(0)
    >>> round(path.length, 2), len(path.points)   # over the wall by the cell centres (taut: about 4.9)
    (6.0, 4)
    """

    def __init__(self, scenario: Scenario, *, deadline: float | Budget | None = None):
        check_deadline(deadline, Stage.ROADMAP)
        self.scenario = scenario
        self.deadline = deadline
        self.radius = float(scenario.radii.max(initial=0.0))
        self.margin = MARGIN * scenario.scale
        self.obstacles = _Obstacles(scenario, deadline=deadline)
        check_deadline(deadline, Stage.ROADMAP, 0)  # each a pass over every obstacle (a map's thousands)
        lo, hi = _scene_box(scenario)
        self._box = (lo, hi)
        self.raster = _scene_raster(scenario, lo, hi)
        check_deadline(deadline, Stage.ROADMAP, 0)
        h, off = lattice_spacing(scenario)
        self.spacing = h
        self._offset = off
        ws = scenario.workspace
        self._walls = None if ws is None else (np.array([ws.xmin, ws.ymin]), np.array([ws.xmax, ws.ymax]))
        self._disks = _Obstacles(scenario, scenario.disk_obstacles)
        # Terminals: 2i is robot i's start, 2i + 1 its goal.
        n = scenario.n_robots
        self.terminals = np.empty((2 * n, 2))
        self.terminals[0::2], self.terminals[1::2] = scenario.starts, scenario.goals
        self.owner = np.repeat(np.arange(n), 2)  # the robot of each terminal
        self._lattices: dict[tuple[float, int], Lattice] = {}
        self._level: dict[int, int] = {}
        self._why: dict[int, tuple[bool, str]] = {}
        # per lattice: which terminals' blocks are counted, and the counts
        self._blocked: dict[tuple[float, float], tuple[np.ndarray, dict, dict]] = {}

    # -------------------------------------------------------------- lattices
    def _grid(self, level: int) -> tuple[np.ndarray, float, np.ndarray]:
        """Origin, spacing and shape (nodes along x and y) of the lattices at
        refinement ``level``."""
        lo, hi = self._box
        h = self.spacing / 2 ** level
        origin = lo + self._offset % h
        return origin, h, np.floor((hi - origin) / h + 1e-9).astype(int) + 1

    def refinable(self, level: int) -> bool:
        """Whether lattices at refinement ``level`` are allowed (at most
        ``MAX_LATTICE`` nodes; level 0 always is)."""
        return not level or int(np.prod(self._grid(level)[2])) <= MAX_LATTICE

    def lattice(self, radius: float, level: int = 0) -> Lattice:
        """The lattice for disks of ``radius`` at refinement ``level`` (spacing
        halved ``level`` times; only where :meth:`refinable`)."""
        key = (float(radius), int(level))
        if key not in self._lattices:
            origin, h, shape = self._grid(level)
            exact = self.raster is not None and level == 0
            self._lattices[key] = Lattice(origin, h, shape, radius, self.margin, walls=self._walls,
                                          raster=self.raster if exact else None,
                                          others=self._disks if exact else self.obstacles,
                                          deadline=self.deadline)
        return self._lattices[key]

    @property
    def nodes(self) -> np.ndarray:
        """(k, 2) the lattice nodes built so far (all lattices)."""
        out = [lat.points(np.flatnonzero(np.frombuffer(lat.node, np.uint8))) for lat in self._lattices.values()]
        return np.concatenate([np.zeros((0, 2)), *out])

    @property
    def expanded(self) -> int:
        """Lattice nodes expanded by all searches so far: the work a budget can charge."""
        return sum(lat.expanded for lat in self._lattices.values())

    def radius_of(self, robots) -> np.ndarray:
        return np.asarray(self.scenario.radii)[robots]

    # ---------------------------------------------------------------- queries
    def shortest_path(self, robot: int, *, parked=None, limit: float | None = None) -> Path | None:
        """Shortest path of ``robot`` from its start to its goal, string-pulled,
        avoiding robots parked at ``parked`` (indices of start / goal points:
        2j for robot j's start, 2j + 1 for its goal; robot ``robot``'s own
        points are ignored), of length at most ``limit``. ``None`` when none
        is found; with no parked robots and no limit, :meth:`unreachable`
        then says whether that is proved.

        Raises DeadlineExceeded (stage roadmap) at the deadline."""
        a, b = self.terminals[2 * robot], self.terminals[2 * robot + 1]
        own = np.asarray([] if parked is None else parked, int)
        own = own[self.owner[own] != robot]
        if not len(own) and limit is None and not np.array_equal(a, b):
            if self._segments_clear(a[None], b[None], robot, None)[0]:
                return Path(np.stack([a, b]), float(np.hypot(*(b - a))))
            return self._free_path(robot)
        return self.path_between(robot, a, b, parked=own, limit=limit)

    def path_between(self, robot: int, a, b, *, parked=None, limit: float | None = None) -> Path | None:
        """Shortest path of ``robot`` from point ``a`` to point ``b`` (say, to a
        spot where it steps aside), avoiding the disks parked at ``parked``
        (terminal indices; the robot's own are ignored), of length at most
        ``limit``: the straight segment, one bend around the disks on it, or
        the lattice search. ``None`` when none is found."""
        a, b = np.asarray(a, float), np.asarray(b, float)
        own = np.asarray([] if parked is None else parked, int)
        own = own[self.owner[own] != robot]
        if np.array_equal(a, b):
            return Path(a[None], 0.0)
        clear = self._segments_clear(a[None], b[None], robot, None)[0]
        if clear and self._parked_clear(a[None], b[None], robot, own)[0]:
            return Path(np.stack([a, b]), float(np.hypot(*(b - a))))
        limit = np.inf if limit is None else limit
        bent = self._around_parked(robot, a, b, own, limit) if clear and len(own) else None
        if bent is not None:
            return bent
        lat = self.lattice(float(self.radius_of(robot)), self._level.get(robot, 0))
        return self._search(lat, robot, a, b, own, limit)

    def add_terminal(self, robot: int, point) -> int:
        """A new point where ``robot`` may park (a spot it steps aside to):
        its index, for ``parked``."""
        self.terminals = np.concatenate([self.terminals, np.asarray(point, float).reshape(1, 2)])
        self.owner = np.append(self.owner, robot)
        return len(self.terminals) - 1

    def straight(self) -> list[Path | None]:
        """Each robot's straight segment from start to goal as its path alone
        when it is clear of the obstacles and walls (None where not): all
        robots tested at once, a chunk per radius."""
        n = self.scenario.n_robots
        a, b = self.terminals[0::2], self.terminals[1::2]
        radii = np.asarray(self.scenario.radii, float)
        ok = np.zeros(n, bool)
        for r in np.unique(radii):
            same = np.flatnonzero(radii == r)
            for lo in range(0, len(same), BLOCKER_CHUNK):
                idx = same[lo:lo + BLOCKER_CHUNK]
                check_deadline(self.deadline, Stage.ROADMAP)
                ok[idx] = self._segments_clear(a[idx], b[idx], int(idx[0]), None)
        return [(Path(a[i][None], 0.0) if np.array_equal(a[i], b[i]) else
                 Path(np.stack([a[i], b[i]]), float(np.hypot(*(b[i] - a[i]))))) if ok[i] else None
                for i in range(n)]

    def _around_parked(self, robot: int, a, b, parked: np.ndarray, limit: float) -> Path | None:
        """A path with one bend around the disks parked on the robot's
        straight line (clear of the obstacles), when one of a few bends
        beside them (1.2, 2 and 3.5 times the clearance, either side of each
        of the first ``DETOUR_BLOCKERS``) is clear and no longer than
        ``limit``: in open space one test instead of a lattice search."""
        seg, hit, t = self.touching(a[None], b[None], robot, parked)
        t = t[hit][:DETOUR_BLOCKERS]
        u = (b - a) / np.hypot(*(b - a))
        normal = np.array([-u[1], u[0]])
        clearance = float(self.scenario.radii[robot]) + self.scenario.radii[self.owner[t]] + self.margin
        side = np.array([-1.0, 1.0])[:, None, None] * np.array([1.2, 2.0, 3.5])[None, :, None]
        via = (self.terminals[t][None, None, :, :]
               + (side * clearance[None, None, :])[..., None] * normal).reshape(-1, 2)
        ends = np.concatenate([np.repeat(a[None], len(via), axis=0), via])
        tips = np.concatenate([via, np.repeat(b[None], len(via), axis=0)])
        ok = self._segments_clear(ends, tips, robot, parked)
        ok = ok[:len(via)] & ok[len(via):]
        length = np.hypot(*(via - a).T) + np.hypot(*(b - via).T)
        ok &= length <= limit
        if not ok.any():
            return None
        k = int(np.flatnonzero(ok)[np.argmin(length[ok])])
        return Path(np.stack([a, via[k], b]), float(length[k]))

    def _free_path(self, robot: int) -> Path | None:
        """The robot alone: level 0, then (unless proved impossible) finer lattices."""
        r = float(self.radius_of(robot))
        none = np.zeros(0, int)
        start, goal = self.terminals[2 * robot:2 * robot + 2]
        lat = self.lattice(r, 0)
        path = self._search(lat, robot, start, goal, none, np.inf)
        if path is not None:
            self._level[robot] = 0
            return path
        if self._complete(lat, robot):
            self._why[robot] = (True, f"its start and goal lie in different 4-connected regions of free "
                                      f"cells, the exact free space of a robot of radius {r:g} < half a "
                                      f"cell {lat.h:g}")
            return None
        if _superset_disconnected(self.scenario, robot, self.margin):
            self._why[robot] = (True, f"its start and goal lie in different connected parts of the free "
                                      f"space at radius {r:g}")
            return None
        level = 0
        for level in range(1, MAX_REFINE + 1):
            if past(self.deadline):
                break
            if not self.refinable(level):
                level -= 1
                break
            lat = self.lattice(r, level)
            path = self._search(lat, robot, start, goal, none, np.inf)
            if path is not None:
                self._level[robot] = level
                return path
        self._why[robot] = (False, f"the search gave up: no path on lattices down to spacing "
                                   f"{self.spacing / 2 ** level:g}, while the free space at radius "
                                   f"{r:g} may join its start and goal through a narrower passage")
        return None

    def unreachable(self, robot: int) -> tuple[bool, str]:
        """After a failed :meth:`shortest_path` of ``robot`` alone: (True,
        why) when a complete search of the free space at its radius shows it
        cannot reach its goal, else (False, why the search gave up)."""
        return self._why.get(robot, (False, "the search gave up before it was complete"))

    def _complete(self, lat: Lattice, robot: int) -> bool:
        """Whether a failed search of ``lat`` from the robot's own cell to its
        goal's proves there is no path: the exact raster lattice, no other
        obstacles, radius below half a cell, the map border as the walls."""
        if lat.raster is None or self._disks.tree is not None or self._walls is None:
            return False
        lo, hi = self._box
        c = lat.raster.c
        size = np.array(lat.raster.blocked.shape) * c
        if lat.radius + self.margin >= c / 2 or np.any(np.abs(size - (hi - lo)) > 1e-9 * self.scenario.scale):
            return False
        for p in self.terminals[[2 * robot, 2 * robot + 1]]:
            cell = np.clip(np.floor((p - lo) / c).astype(int), 0, np.array(lat.raster.blocked.shape) - 1)
            u = int(cell[0]) * lat.ny + int(cell[1])
            lat.ensure(u)
            if not lat.node[u] or not self._segments_clear(p[None], lat.point(u)[None], robot, None)[0]:
                return False
        return True

    def _search(self, lat: Lattice, robot: int, a, b, parked: np.ndarray, limit: float) -> Path | None:
        pnodes, pedges = self._parked_sets(lat, parked)
        seeds = self._attach(lat, a, robot, parked, pnodes)
        if not seeds:
            return None
        goals = dict(self._attach(lat, b, robot, parked, pnodes))
        if not goals:
            return None
        chain = astar(lat, seeds, goals, b, blocked_nodes=pnodes, blocked_edges=pedges, limit=limit,
                      deadline=self.deadline)
        if chain is None:
            return None
        pts = np.concatenate([a[None], _corners(lat.points(chain)), b[None]])
        return self._pull(pts, robot, parked)

    def _parked_sets(self, lat: Lattice, parked: np.ndarray) -> tuple[dict, dict]:
        """The lattice nodes and edges the robots parked at ``parked`` block,
        as counts (key -> how many parked disks block it). Kept per lattice
        and updated by what changed since the last call: one at a time moves
        one robot between calls, so a search costs its own expansions, not
        the n parked robots' blocks again."""
        key = (lat.radius, lat.h)
        if key not in self._blocked:
            self._blocked[key] = (np.zeros(len(self.terminals), bool), {}, {})
        was, nodes, edges = self._blocked[key]
        was = np.concatenate([was, np.zeros(len(self.terminals) - len(was), bool)])  # added ones
        now = np.zeros(len(self.terminals), bool)
        now[np.asarray(parked, int)] = True
        radii = self.scenario.radii[self.owner]
        added = np.flatnonzero(now & ~was)
        lat.cache_parked_blocks(added.tolist(), self.terminals[added], radii[added])
        for p, step in [(p, 1) for p in np.flatnonzero(now & ~was).tolist()] + \
                [(p, -1) for p in np.flatnonzero(was & ~now).tolist()]:
            bn, be = lat.parked_blocks(p, self.terminals[p], float(radii[p]))
            for counts, keys in ((nodes, bn), (edges, be)):
                for u in keys.tolist():
                    c = counts.get(u, 0) + step
                    if c:
                        counts[u] = c
                    else:
                        del counts[u]
        self._blocked[key] = (now, nodes, edges)
        return nodes, edges

    def _attach(self, lat: Lattice, p: np.ndarray, robot: int, parked, pnodes) -> list[tuple[int, float]]:
        """Lattice nodes within two spacings of ``p`` joined to it by a clear
        segment, with its length (just the node when ``p`` is one)."""
        us = lat.around(p, 2)
        lat.ensure_all(us)
        node = np.frombuffer(lat.node, np.uint8)
        us = us[node[us] == 1]
        us = us[[u not in pnodes for u in us.tolist()]] if pnodes else us
        if not len(us):
            return []
        pts = lat.points(us)
        d = np.hypot(*(pts - p).T)
        on = d <= 1e-9 * self.scenario.scale
        if on.any():
            return [(int(us[np.argmax(on)]), 0.0)]
        near = d <= 2.0 * lat.h * (1 + 1e-9)
        us, pts, d = us[near], pts[near], d[near]
        ok = self._segments_clear(np.repeat(p[None], len(us), axis=0), pts, robot, parked)
        return [(int(u), float(x)) for u, x in zip(us[ok], d[ok])]

    def _segments_clear(self, a, b, robot, parked) -> np.ndarray:
        """Exact clearance of segments for ``robot``: on a grid map the raster
        of its cells (the polygons are exactly those) and shapely for the
        disks, elsewhere shapely for all obstacles; then the parked robots."""
        r = float(self.scenario.radii[robot])
        if self.raster is None:
            ok = self.obstacles.clear(a, b, r, self.margin)
        else:
            ok = self._disks.clear(a, b, r, self.margin) if self._disks.tree is not None else \
                self._walls_clear(np.asarray(a).reshape(-1, 2), np.asarray(b).reshape(-1, 2), r)
            if ok.any():
                ok[ok] = self.raster.segments_clear(np.asarray(a).reshape(-1, 2)[ok], np.asarray(b).reshape(-1, 2)[ok],
                                                    r + self.margin)
        return self._parked_clear(a, b, robot, parked, ok)

    def _walls_clear(self, a: np.ndarray, b: np.ndarray, r: float) -> np.ndarray:
        """Bool (k,): both ends (so the segment: the inside is convex) at
        least r from the walls, by the margin."""
        if self._walls is None:
            return np.ones(len(a), bool)
        lo, hi = self._walls
        reach = r + self.margin
        return np.all((a - reach >= lo) & (a + reach <= hi) & (b - reach >= lo) & (b + reach <= hi), axis=1)

    def _parked_clear(self, a, b, robot, parked, ok=None) -> np.ndarray:
        """Bool (k,): ``ok`` (default all) and segment a_k b_k keeps ``robot``
        clear of the disks parked at ``parked``."""
        ok = np.ones(len(a), bool) if ok is None else ok
        if parked is None or not len(parked) or not ok.any():
            return ok
        idx = np.flatnonzero(ok)
        a, b = np.asarray(a, float).reshape(-1, 2)[idx], np.asarray(b, float).reshape(-1, 2)[idx]
        seg, hit, _ = self.touching(a, b, robot, np.asarray(parked, int))
        ok[idx[seg[hit]]] = False
        return ok

    def touching(self, a, b, robot, terminals):
        """Pairs (segment k, terminal t) of segments a_k b_k and ``terminals``
        (not robot's own) whose disks are near, and which of them touch:
        only the terminals in the segments' box, grown by the reach, are
        measured (a one-at-a-time search tests a few segments among n)."""
        terminals = terminals[self.owner[terminals] != robot]
        if not len(a):
            return np.zeros(0, int), np.zeros(0, bool), np.zeros(0, int)
        r = float(self.scenario.radii[robot])
        reach = r + self.radius + self.margin
        c = self.terminals[terminals]
        inside = np.all((c >= np.minimum(a.min(axis=0), b.min(axis=0)) - reach)
                        & (c <= np.maximum(a.max(axis=0), b.max(axis=0)) + reach), axis=1)
        terminals, c = terminals[inside], c[inside]
        seg = np.repeat(np.arange(len(a)), len(terminals))
        t = np.tile(terminals, len(a))
        d = _point_segment_distance(np.tile(c, (len(a), 1)), a[seg], b[seg])
        return seg, d < r + self.scenario.radii[self.owner[t]] + self.margin, t

    def blockers(self, robots, paths) -> list[np.ndarray]:
        """For each of ``robots`` and its path in ``paths``, the terminals
        (2j: robot j's start, 2j + 1: its goal) whose parked disk the path
        would touch: a path avoids the robots parked at ``parked`` iff none
        of them is in it. All at once, in chunks of segments (a box test
        against every terminal, then the exact distance to those inside)."""
        robots = np.asarray(robots, int)
        pts = [p.points if len(p.points) > 1 else np.repeat(p.points, 2, axis=0) for p in paths]
        owner = np.repeat(robots, [len(p) - 1 for p in pts])
        a = np.concatenate([p[:-1] for p in pts]) if pts else np.zeros((0, 2))
        b = np.concatenate([p[1:] for p in pts]) if pts else np.zeros((0, 2))
        radii = np.asarray(self.scenario.radii, float)
        n2 = 2 * self.scenario.n_robots  # starts and goals (not spots robots stepped aside to)
        c, rc, own = self.terminals[:n2], radii[self.owner[:n2]], self.owner[:n2]
        found_o, found_t = [np.zeros(0, int)], [np.zeros(0, int)]
        for lo in range(0, len(a), BLOCKER_CHUNK):
            sl = slice(lo, lo + BLOCKER_CHUNK)
            r = radii[owner[sl]]
            reach = (r + self.radius + self.margin)[:, None, None]
            box_lo = np.minimum(a[sl], b[sl])[:, None, :] - reach
            box_hi = np.maximum(a[sl], b[sl])[:, None, :] + reach
            k, t = np.nonzero(np.all((c[None] >= box_lo) & (c[None] <= box_hi), axis=2)
                              & (own[None, :] != owner[sl][:, None]))
            d = _point_segment_distance(c[t], a[sl][k], b[sl][k])
            near = d < r[k] + rc[t] + self.margin
            found_o.append(owner[sl][k[near]])
            found_t.append(t[near])
        o, t = np.concatenate(found_o), np.concatenate(found_t)
        by = np.lexsort((t, o))
        o, t = o[by], t[by]
        at = np.searchsorted(o, robots, side="left"), np.searchsorted(o, robots, side="right")
        return [np.unique(t[x:y]) for x, y in zip(*at)]

    def avoids_parked(self, robot: int, path: Path, parked) -> bool:
        """Whether ``path`` (clear of the obstacles) keeps ``robot`` clear of
        the disks parked at ``parked``: then it needs no new search."""
        pts = path.points if len(path.points) > 1 else np.repeat(path.points, 2, axis=0)
        return bool(self._parked_clear(pts[:-1], pts[1:], robot, parked).all())

    def _pull(self, pts: np.ndarray, robot: int, parked) -> Path:
        """String pulling, repeated on the corners while it removes points."""
        out = self._pull_once(pts, robot, parked)
        for _ in range(PULL_PASSES - 1):
            if len(out) <= 2:
                break
            again = self._pull_once(out, robot, parked)
            if len(again) >= len(out):
                break
            out = again
        return Path(out, float(np.hypot(*np.diff(out, axis=0).T).sum()))

    def _pull_once(self, pts: np.ndarray, robot: int, parked) -> np.ndarray:
        """From each point, jump to the farthest of the next ``PULL_WINDOW``
        points in sight (consecutive points always are); on a grid map to the
        last of the points in sight one after the other (each test is one
        segment on the raster)."""
        keep = [0]
        i, last = 0, len(pts) - 1
        while i < last:
            check_deadline(self.deadline, Stage.ROADMAP)
            cand = np.arange(min(last, i + PULL_WINDOW), i + 1, -1)
            if len(cand) and self.raster is not None:  # one segment at a time: walk on while in sight
                j = i + 1
                while j < cand[0] and self._segments_clear(pts[i][None], pts[j + 1][None], robot, parked)[0]:
                    j += 1
            elif len(cand):
                ok = self._segments_clear(np.repeat(pts[i][None], len(cand), axis=0), pts[cand],
                                          robot, parked)
                j = int(cand[np.argmax(ok)]) if ok.any() else i + 1
            else:
                j = i + 1
            keep.append(j)
            i = j
        out = pts[keep]
        # drop zero-length hops (a terminal on a lattice point)
        step = np.hypot(*np.diff(out, axis=0).T)
        out = out[np.concatenate([[True], step > 0])]
        if len(out) == 1:
            out = np.stack([pts[0], pts[-1]])
        return out


def _corners(pts: np.ndarray) -> np.ndarray:
    """A lattice path without the points inside its straight runs (the run is
    the union of its clear edges, so it is clear)."""
    if len(pts) <= 2:
        return pts
    d = np.diff(pts, axis=0)
    d = d / np.maximum(np.abs(d).max(axis=1, keepdims=True), 1e-300)  # lattice steps: unit components
    turn = np.any(np.abs(d[1:] - d[:-1]) > 1e-9, axis=1)
    return pts[np.concatenate([[True], turn, [True]])]


def _superset_disconnected(scenario: Scenario, robot: int, margin: float) -> bool:
    """Whether robot's start and goal lie in different parts of a superset of
    its free space: the obstacles grown by its radius less ``margin``
    (shapely's arcs are chords inside the true ones), the walls moved in by
    it. True proves that no path exists."""
    r = max(float(scenario.radii[robot]) - margin, 0.0)
    grown = []
    for o in scenario.obstacles:
        if isinstance(o, DiskObstacle):
            grown.append(shapely.Point(o.center).buffer(max(o.radius + r, 0.0)))
        else:
            grown.append(shapely.Polygon(o.vertices).buffer(r) if r > 0 else shapely.Polygon(o.vertices))
    start, goal = scenario.starts[robot], scenario.goals[robot]
    ws = scenario.workspace
    if ws is not None:
        room = shapely.box(ws.xmin + r, ws.ymin + r, ws.xmax - r, ws.ymax - r)
    else:
        lo, hi = _scene_box(scenario)
        room = shapely.box(*(lo - 1.0 - hi + lo), *(hi + 1.0 + hi - lo))  # around every obstacle
    free = room.difference(shapely.union_all(grown)) if grown else room
    parts = shapely.get_parts(free)
    near_start = shapely.distance(parts, shapely.Point(start)) <= margin
    near_goal = shapely.distance(parts, shapely.Point(goal)) <= margin
    # both must be found (rounding could lose one), and in no common part
    return bool(near_start.any() and near_goal.any() and not np.any(near_start & near_goal))
