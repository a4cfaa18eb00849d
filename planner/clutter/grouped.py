"""Grouped legs: many robots moving together on a grid map, one shared heading.

With one heading at each instant, the robots that can move together are
those whose next moves are parallel. On a grid map (robots at cell centres,
radius small enough, :func:`applicable`) every robot gets a path of moves
between neighbouring cell centres, each of one of four classes: along x,
along y, or along one of the two diagonals. A leg then picks one class and
the group of robots whose next move is of that class and whose moves do not
interact; they all move one cell at once (signed speeds along the class's
heading), the others stay parked. That leg is the optimal steps of the
group's displacements (all parallel: one step, eta = 1, every mover at the
same speed, so their motions keep their offsets or close head-on along a
line); consecutive legs that move the same robots the same way are one leg.

Which moves do not interact (with ``2 r + margin <= c / sqrt(2)`` and
``r + margin < c / 2``, :func:`applicable`): a move ends in a cell no robot
ends in, and no two movers swap cells. Everything else is far enough apart
by the geometry of the cell centres (a mover passes any other centre at
least ``c / sqrt(2)`` away; two movers of one leg that do not meet at a cell
and do not swap stay at least that far apart).

Conflicts are resolved by waiting, with a priority order that cannot
deadlock (prioritized planning along fixed paths, as in the sweep): the
paths are those of a one-at-a-time order (robot ``order[k]`` plans around
the goals of ``order[:k]`` and the starts of ``order[k + 1:]``, shortest on
the 4-connected grid, diagonals only where needed), and a robot never
enters a cell that an earlier robot in the order still has to pass. So the
first unfinished robot always finds its next cell free, every leg moves at
least one robot one cell, and the plan ends after at most the sum of the
path lengths legs. The caller certifies the chain.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np

from ..budget import Budget, Stage
from ..problem.scenario import Scenario

__all__ = ["GroupedResult", "applicable", "plan_grouped"]

#: The four move classes: x, the diagonal (1, 1), y, the diagonal (-1, 1).
CLASS_DIRECTIONS = ((1, 0), (1, 1), (0, 1), (-1, 1))

#: Cost of a diagonal move in the path search: above two straight moves,
#: so a diagonal (a leg class of its own) is used only where no 4-connected
#: way around exists.
DIAGONAL_COST = 2.001

#: Path-search expansions per unit of work (one budget check each).
EXPANSIONS_PER_UNIT = 1024

_NEIGHBOURS = tuple((dx, dy) for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1))) + \
    ((1, 1), (-1, -1), (-1, 1), (1, -1))


@dataclass(frozen=True)
class GroupedResult:
    """Configurations (each (n, 2), scene coordinates) from the starts to the
    goals, consecutive ones joined by one parallel move of a group of robots;
    ``configs`` None when there is no such plan (``message`` says why)."""

    configs: tuple[np.ndarray, ...] | None
    message: str
    legs: int = 0
    moves: int = 0

    @property
    def found(self) -> bool:
        return self.configs is not None


class _Grid:
    """The free cells of a raster (``blocked[i, j]``, x index i, y index j)
    in which a robot's disk at the centre stays clear of the walls."""

    def __init__(self, raster, walls, reach: float):
        self.blocked = raster.blocked
        self.nx, self.ny = raster.blocked.shape
        self.lo, self.c = raster.lo, raster.c
        free = ~raster.blocked
        if walls is not None:
            lo, hi = walls
            xs = self.lo[0] + self.c * (np.arange(self.nx) + 0.5)
            ys = self.lo[1] + self.c * (np.arange(self.ny) + 0.5)
            free &= ((xs - reach >= lo[0]) & (xs + reach <= hi[0]))[:, None]
            free &= ((ys - reach >= lo[1]) & (ys + reach <= hi[1]))[None, :]
        self.free = free.ravel().tolist()

    def cells_of(self, points: np.ndarray) -> np.ndarray | None:
        """Flat cell indices of ``points`` when each lies at a free cell's centre."""
        q = (np.asarray(points, float) - self.lo) / self.c - 0.5
        k = np.round(q)
        if np.max(np.abs(q - k), initial=0.0) > 1e-9:
            return None
        k = k.astype(int)
        if np.any(k < 0) or np.any(k[:, 0] >= self.nx) or np.any(k[:, 1] >= self.ny):
            return None
        flat = k[:, 0] * self.ny + k[:, 1]
        return flat if all(self.free[u] for u in flat.tolist()) else None

    def centres(self, flat) -> np.ndarray:
        flat = np.asarray(flat, int)
        return self.lo + self.c * (np.stack([flat // self.ny, flat % self.ny], axis=-1) + 0.5)

    def path(self, a: int, b: int, parked: set, budget: Budget) -> list[int] | None:
        """A* from cell a to cell b avoiding ``parked`` cells: straight moves
        cost 1, diagonals (both side cells free of obstacles) ``DIAGONAL_COST``."""
        ny, free = self.ny, self.free
        bx, by = divmod(b, ny)
        g = {a: 0.0}
        prev = {a: -1}
        heap = [(0.0, 0.0, a)]
        pops = 0
        while heap:
            _, ga, u = heapq.heappop(heap)
            if u == b:
                out = [u]
                while prev[out[-1]] >= 0:
                    out.append(prev[out[-1]])
                return out[::-1]
            if ga > g[u]:
                continue
            pops += 1
            if pops % EXPANSIONS_PER_UNIT == 0:
                budget.check(Stage.GROUPED)
            ux, uy = divmod(u, ny)
            for dx, dy in _NEIGHBOURS:
                vx, vy = ux + dx, uy + dy
                if not (0 <= vx < self.nx and 0 <= vy < ny):
                    continue
                v = vx * ny + vy
                if not free[v] or v in parked:
                    continue
                if dx and dy:
                    if not (free[ux * ny + vy] and free[vx * ny + uy]):
                        continue
                    gv = ga + DIAGONAL_COST
                else:
                    gv = ga + 1.0
                if gv < g.get(v, math.inf):
                    g[v] = gv
                    prev[v] = u
                    heapq.heappush(heap, (gv + abs(bx - vx) + abs(by - vy), gv, v))
        return None

    def move_class(self, u: int, v: int) -> int:
        """The class (index into CLASS_DIRECTIONS) of the move u -> v."""
        dx, dy = v // self.ny - u // self.ny, v % self.ny - u % self.ny
        if dy < 0 or (dy == 0 and dx < 0):
            dx, dy = -dx, -dy
        return CLASS_DIRECTIONS.index((dx, dy))


def applicable(scenario: Scenario, roadmap) -> str | None:
    """None when grouped legs apply to ``scenario`` (a grid map, no disk
    obstacles, radii small enough), else why not."""
    if roadmap.raster is None or scenario.disk_obstacles:
        return "not a grid map"
    r = float(scenario.radii.max(initial=0.0))
    c = roadmap.raster.c
    if 2 * r + roadmap.margin > c / math.sqrt(2) or r + roadmap.margin >= c / 2:
        return f"radius {r:g} too large for cell {c:g}"
    return None


def plan_grouped(scenario: Scenario, roadmap, order, *, budget: Budget) -> GroupedResult:
    """Grouped legs along grid paths in the one-at-a-time ``order``.

    Parameters
    ----------
    scenario : Scenario
    roadmap : planner.clutter.roadmap.Roadmap
        Its raster and walls (:func:`applicable` must hold).
    order : sequence of int
        A one-at-a-time order (:mod:`planner.clutter.prioritized`); the
        priority of the waiting rule.
    budget : Budget
        Checked at every path search chunk and every leg
        (:class:`~planner.errors.DeadlineExceeded`, stage ``grouped legs``).

    Examples
    --------
    >>> from planner import Scenario, Workspace, PolygonObstacle
    >>> from planner.budget import Budget
    >>> from planner.clutter.roadmap import Roadmap
    >>> wall = PolygonObstacle([[0, 1], [4, 1], [4, 2], [0, 2]])    # a row of blocked cells
    >>> sc = Scenario.from_arrays([[0.5, 0.5], [0.5, 2.5]], [[3.5, 0.5], [3.5, 2.5]], 0.3,
    ...                           workspace=Workspace(0, 0, 4, 3), obstacles=[wall])
    >>> res = plan_grouped(sc, Roadmap(sc), [0, 1], budget=Budget())
    >>> res.found, res.legs, res.moves    # both robots in one leg of three cells
    (True, 1, 6)
    """
    why = applicable(scenario, roadmap)
    if why is not None:
        return GroupedResult(None, f"grouped legs: {why}")
    r = float(scenario.radii.max(initial=0.0))
    grid = _Grid(roadmap.raster, roadmap._walls, r + roadmap.margin)
    starts, goals = grid.cells_of(scenario.starts), grid.cells_of(scenario.goals)
    if starts is None or goals is None:
        return GroupedResult(None, "grouped legs: a start or goal is not at a free cell centre")
    order = [int(i) for i in order]
    n = scenario.n_robots
    paths: list[list[int]] = [[] for _ in range(n)]
    for k, i in enumerate(order):
        parked = {int(goals[j]) for j in order[:k]} | {int(starts[j]) for j in order[k + 1:]}
        path = grid.path(int(starts[i]), int(goals[i]), parked, budget)
        if path is None:
            return GroupedResult(None, f"grouped legs: robots[{i}] has no grid path in the order")
        paths[i] = path
    steps = _schedule(grid, paths, order, np.asarray(scenario.max_speeds, float), budget)
    configs = _configs(grid, paths, steps)
    moves = sum(len(p) - 1 for p in paths)
    return GroupedResult(tuple(configs), f"grouped legs: {len(configs) - 1} legs, {moves} cell moves "
                         f"(one at a time: {moves})", len(configs) - 1, moves)


def _schedule(grid: _Grid, paths, order, speeds: np.ndarray, budget: Budget) -> list[list[int]]:
    """The robots moved by each leg (each one cell along its path)."""
    n = len(paths)
    rank = [0] * n
    for k, i in enumerate(order):
        rank[i] = k
    at = [0] * n
    where = {p[0]: i for i, p in enumerate(paths)}  # cell -> robot standing there
    claims: dict[int, list[int]] = {}  # cell -> ranks of robots that still have to enter it
    for i, p in enumerate(paths):
        for u in p[1:]:
            claims.setdefault(u, []).append(rank[i])
    klass = [[grid.move_class(p[s], p[s + 1]) for s in range(len(p) - 1)] for p in paths]
    pending = sorted((i for i in range(n) if len(paths[i]) > 1), key=rank.__getitem__)
    legs: list[list[int]] = []
    last = -1
    while pending:
        budget.check(Stage.GROUPED)
        by_class: dict[int, list[int]] = {}
        for i in pending:
            by_class.setdefault(klass[i][at[i]], []).append(i)
        best, best_score, best_class = [], -1.0, -1
        for c, cands in sorted(by_class.items()):
            group = _group(cands, paths, at, where, claims, rank)
            length = math.sqrt(2.0) if c % 2 else 1.0
            score = len(group) * float(speeds[group].min(initial=1.0)) / length if group else 0.0
            if score > best_score + 1e-12 or (abs(score - best_score) <= 1e-12 and c == last):
                best, best_score, best_class = group, score, c
        if not best:
            raise RuntimeError("grouped legs: no robot can move")  # the waiting rule forbids it
        for i in best:
            del where[paths[i][at[i]]]
        for i in best:
            at[i] += 1
            u = paths[i][at[i]]
            where[u] = i
            claims[u].remove(rank[i])
        legs.append(best)
        last = best_class
        pending = [i for i in pending if at[i] < len(paths[i]) - 1]
    return legs


def _group(cands, paths, at, where, claims, rank) -> list[int]:
    """The candidates (in priority order) that move together: each enters a
    cell no earlier robot still has to enter, that is empty or left by a
    mover (not in exchange), and that no other mover enters."""
    accepted: list[int] = []
    moving: set[int] = set()
    entered: set[int] = set()
    left = list(cands)
    changed = True
    while changed and left:
        changed = False
        rest = []
        for i in left:
            u, v = paths[i][at[i]], paths[i][at[i] + 1]
            if v in entered or any(k < rank[i] for k in claims[v]):
                continue  # never movable in this leg
            j = where.get(v)
            if j is not None and (j not in moving or paths[j][at[j] + 1] == u):
                if j not in moving:
                    rest.append(i)  # may move once j does
                continue
            accepted.append(i)
            moving.add(i)
            entered.add(v)
            changed = True
        left = rest
    return accepted


def _configs(grid: _Grid, paths, legs) -> list[np.ndarray]:
    """Configurations after each leg, consecutive legs that move the same
    robots the same way merged (the same motion, one row)."""
    n = len(paths)
    at = [0] * n
    cells = np.array([p[0] for p in paths])
    configs = [grid.centres(cells)]
    prev = None
    for group in legs:
        move = np.zeros(n, int)  # each robot's cell step (flat index difference)
        for i in group:
            at[i] += 1
            move[i] = paths[i][at[i]] - cells[i]
            cells[i] = paths[i][at[i]]
        if prev is not None and np.array_equal(move, prev):
            configs[-1] = grid.centres(cells)
        else:
            configs.append(grid.centres(cells))
        prev = move
    return configs
