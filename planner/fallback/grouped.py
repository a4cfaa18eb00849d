"""Grouped legs: many robots moving together on a grid map, one shared heading.

With one heading at each instant, the robots that can move together are
those whose moves are parallel. On a grid map (robots at cell centres,
radius small enough, :func:`applicable`) every robot follows a path of
moves between neighbouring cell centres, each of one of four classes: along
x, along y, or along one of the two diagonals. A leg moves a group of
robots one cell each along one class, the others parked: the optimal steps
of the group's displacements (all parallel: one step, eta = 1, every mover
at the same speed, signed along the class's heading).

The paths: each robot's path of the one-at-a-time order
(:mod:`planner.fallback.prioritized`; corners at cell centres), traced
through the cells each segment crosses, or where a segment's cells hold a
robot parked in that order (the goals of the robots before it, the starts
of those after it), a grid path search around them.

Which moves do not interact (with ``2 r + margin <= c / sqrt(2)`` and
``r + margin < c / 2``, :func:`applicable`): a move ends in a cell no robot
ends in, and no two movers exchange cells. Everything else is far enough
apart by the geometry of the cell centres (a mover passes any other centre
at least ``c / sqrt(2)`` away; two movers of one leg that do not meet at a
cell and do not exchange stay at least that far apart).

Conflicts are resolved by waiting (prioritized planning along the paths):
legs take the classes in turn, and the robots are timed one after the other
in the order, each as early as the earlier ones allow. Waiting at its start
until every earlier robot is done and then going always works (its path
avoids their goals and the later robots' starts), so a plan is found
whenever the one-at-a-time order exists, and it is never slower than moving
along the same paths one robot at a time. Then legs that commute are
gathered so that twins merge into one row, and runs in which one robot
moves alone are pulled straight. The caller certifies the chain.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np

from .._geometry import point_segment_distance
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
    serial_cost: float = 0.0  #: moving along the same cells one robot at a time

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
        heap = [(0.0, -0.0, a)]
        pops = 0
        while heap:
            _, ga, u = heapq.heappop(heap)
            ga = -ga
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
                    heapq.heappush(heap, (gv + abs(bx - vx) + abs(by - vy), -gv, v))
        return None

    def trace(self, corners, parked: set, budget: Budget) -> list[int] | None:
        """A 4-connected path through the cells each segment between
        consecutive ``corners`` (flat cells) crosses, a segment through a
        corner point stepping along x first; a path search for a segment
        whose cells are not all free and unparked."""
        ny = self.ny
        out = [int(corners[0])]
        for a, b in zip(corners[:-1].tolist(), corners[1:].tolist()):
            ax, ay = divmod(a, ny)
            dx, dy = b // ny - ax, b % ny - ay
            sx, sy = (dx > 0) - (dx < 0), (dy > 0) - (dy < 0)
            kx = ky = 0
            piece = []
            while kx < abs(dx) or ky < abs(dy):  # the next x boundary at (kx + 1/2) / |dx| of the way
                if ky == abs(dy) or (kx < abs(dx) and (2 * kx + 1) * abs(dy) <= (2 * ky + 1) * abs(dx)):
                    kx += 1
                else:
                    ky += 1
                piece.append((ax + sx * kx) * ny + ay + sy * ky)
            if not all(self.free[u] and u not in parked for u in piece):
                budget.check(Stage.GROUPED)
                found = self.path(a, b, parked, budget)
                if found is None:
                    return None
                piece = found[1:]
            out.extend(piece)
        return out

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


def plan_grouped(scenario: Scenario, roadmap, order, *, budget: Budget, along=None) -> GroupedResult:
    """Grouped legs along grid paths in the one-at-a-time ``order``.

    Parameters
    ----------
    scenario : Scenario
    roadmap : planner.fallback.roadmap.Roadmap
        Its raster and walls (:func:`applicable` must hold).
    order : sequence of int
        A one-at-a-time order (:mod:`planner.fallback.prioritized`); the
        priority of the waiting rule.
    along : sequence of planner.fallback.roadmap.Path, optional
        The order's one-at-a-time paths (corners at cell centres): each
        robot's grid path follows them, segment by segment, through the
        cells each segment crosses (a path search for a segment whose cells
        hold a parked robot); without them, or where they are not at cell
        centres, a shortest grid path.
    budget : Budget
        Checked at every path search chunk and every leg
        (:class:`~planner.errors.DeadlineExceeded`, stage ``grouped legs``).

    Examples
    --------
    >>> from planner import Scenario, Workspace, PolygonObstacle
    >>> from planner.budget import Budget
    >>> from planner.fallback.roadmap import Roadmap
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
        budget.check(Stage.GROUPED)
        parked = {int(goals[j]) for j in order[:k]} | {int(starts[j]) for j in order[k + 1:]}
        corners = None if along is None or along[i] is None else grid.cells_of(along[i].points)
        path = grid.trace(corners, parked, budget) if corners is not None else None
        if path is None:
            path = grid.path(int(starts[i]), int(goals[i]), parked, budget)
        if path is None:
            return GroupedResult(None, f"grouped legs: robots[{i}] has no grid path in the order")
        paths[i] = path
    klass = [[grid.move_class(p[s], p[s + 1]) for s in range(len(p) - 1)] for p in paths]
    legs, cost = _schedule(paths, klass, order, np.asarray(scenario.max_speeds, float), budget)
    legs = _gather(paths, legs, budget)
    configs = _pull_lone(_configs(grid, paths, legs, budget), roadmap.raster, scenario.radii, roadmap.margin, budget)
    moves = sum(len(p) - 1 for p in paths)
    speeds = np.asarray(scenario.max_speeds, float)
    serial = float(sum(sum(math.sqrt(2.0) if c % 2 else 1.0 for c in k) / speeds[i] for i, k in enumerate(klass)))
    return GroupedResult(tuple(configs), f"grouped legs: {len(configs) - 1} legs, {moves} cell moves, "
                         f"duration {cost:.6g} before pulling (one at a time along the same cells: "
                         f"{serial:.6g})", len(configs) - 1, moves, serial)


def _class_cycle(klass) -> list[int]:
    """The classes legs take in turn: x and y, and a diagonal where a path needs one."""
    used = {c for k in klass for c in k}
    return [c for c in (0, 2, 1, 3) if c in used]


def _schedule(paths, klass, order, speeds: np.ndarray, budget: Budget) -> tuple[list[list[int]], float]:
    """The robots moved by each leg (each one cell along its path) and the
    legs' total duration (empty legs dropped).

    Legs take the classes of :func:`_class_cycle` in turn. Robots are timed
    one after the other in ``order`` along their paths (prioritized
    planning): each moves as early as it can without entering a cell that an
    earlier robot occupies at the end of the leg, without exchanging cells
    with one, and reaching its goal only once no earlier robot still passes
    there. Waiting at its start until every earlier robot is done, then
    going, always works (its path avoids the earlier robots' goals and the
    later robots' starts), so every robot is timed."""
    cycle = _class_cycle(klass)
    occupied: dict[int, list[tuple[int, float]]] = {}  # cell -> [t0, t1) when an earlier robot is there
    crossing: dict[tuple[int, int], list[int]] = {}  # (cell, cell) -> legs in which one moves so
    moves: dict[int, list[int]] = {}  # leg -> robots moving in it
    done = 0  # every robot timed so far is at its goal from this time on
    for i in order:
        budget.check(Stage.GROUPED)
        p = paths[i]
        if len(p) < 2:
            occupied.setdefault(p[0], []).append((0, math.inf))
            continue
        times = _time_path(p, klass[i], cycle, occupied, crossing, done, budget)
        for s, t in enumerate(times[1:]):
            moves.setdefault(t - 1, []).append(i)
            crossing.setdefault((p[s], p[s + 1]), []).append(t - 1)
        for s, t in enumerate(times):
            occupied.setdefault(p[s], []).append((t, times[s + 1] if s + 1 < len(times) else math.inf))
        done = max(done, times[-1])
    legs: list[list[int]] = []
    total = 0.0
    for t in sorted(moves):
        group = moves[t]
        length = math.sqrt(2.0) if cycle[t % len(cycle)] % 2 else 1.0
        legs.append(group)
        total += length / float(speeds[group].min())
    return legs, total


def _time_path(p, klass, cycle, occupied, crossing, done: int, budget: Budget) -> list[int]:
    """When a robot on path ``p`` (cells) enters each of its cells (time =
    legs done), as early as the robots timed before it allow: a
    breadth-first search over (time, step) with the steps reachable at each
    time as the bits of an int."""
    m = len(p)
    horizon = done + len(cycle) * m + 1
    goal_busy = max((b for a, b in occupied.get(p[-1], ())), default=0)
    horizon = max(horizon, int(goal_busy) + len(cycle) * m + 1)
    occ = [0] * (horizon + 1)
    for s, u in enumerate(p):
        if s % 16 == 15:  # the clock alone (no work): the times earlier robots hold these cells
            budget.check(Stage.GROUPED, 0)
        for a, b in occupied.get(u, ()):
            for t in range(int(a), int(min(b, horizon + 1))):
                occ[t] |= 1 << s
    swap = [0] * (horizon + 1)
    for s in range(m - 1):
        for t in crossing.get((p[s + 1], p[s]), ()):
            if t <= horizon:
                swap[t] |= 1 << s
    along = [0] * 4  # steps s whose move s -> s + 1 is of each class
    for s, c in enumerate(klass):
        along[c] |= 1 << s
    last = 1 << (m - 1)
    reach = [1]
    for t in range(horizon):
        if t % 256 == 0:
            budget.check(Stage.GROUPED)
        r = reach[-1]
        moved = (r & along[cycle[t % len(cycle)]] & ~swap[t]) << 1
        nxt = (r | moved) & ~occ[t + 1]
        reach.append(nxt)
        if nxt & last and t + 1 >= goal_busy:
            return _backtrack(reach, occ, m)
    raise RuntimeError("grouped legs: a robot could not be timed")  # waiting, then going, works


def _backtrack(reach, occ, m: int) -> list[int]:
    """Times of entering each step, from the reachable sets (wait when one can)."""
    t, s = len(reach) - 1, m - 1
    enter = [0] * m
    while t > 0:
        if reach[t - 1] >> s & 1:  # stood at s already
            t -= 1
            continue
        enter[s] = t
        s -= 1
        t -= 1
    return enter


#: How many legs back :func:`_gather` looks for a leg's twin.
GATHER_BACK = 32


def _gather(paths, legs, budget: Budget) -> list[list[int]]:
    """The legs reordered so that a leg follows an earlier twin (the same
    robots, each making the same cell step) when it may move before the
    legs between them: no robot in common, and it enters no cell their
    robots leave. Then they merge into one leg (:func:`_configs`); the
    duration is the same, the rows fewer. Each robot's own moves keep their
    order, and a leg moved earlier meets its robots where it did."""
    step = [0] * len(paths)
    moves = []  # per leg: robot -> (from, to)
    for group in legs:
        moves.append({i: (paths[i][step[i]], paths[i][step[i] + 1]) for i in group})
        for i in group:
            step[i] += 1
    out: list[dict] = []
    for k, leg in enumerate(moves):
        if k % 256 == 0:
            budget.check(Stage.GROUPED)
        shape = {i: v - u for i, (u, v) in leg.items()}
        enters = {v for _, v in leg.values()}
        at = len(out)
        for j in range(len(out) - 1, max(len(out) - GATHER_BACK, 0) - 1, -1):
            other = out[j]
            if other.keys() == leg.keys() and all(v - u == shape[i] for i, (u, v) in other.items()):
                at = j + 1
                break
            if other.keys() & leg.keys() or enters & {u for u, _ in other.values()}:
                break
        out.insert(at, leg)
    return [list(leg) for leg in out]


def _configs(grid: _Grid, paths, legs, budget: Budget) -> list[np.ndarray]:
    """Configurations after each leg, consecutive legs that move the same
    robots the same way merged (the same motion, one row)."""
    n = len(paths)
    at = [0] * n
    cells = np.array([p[0] for p in paths])
    configs = [grid.centres(cells)]
    prev = None
    for k, group in enumerate(legs):
        if k % 256 == 0:
            budget.check(Stage.GROUPED)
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


def _pull_lone(configs, raster, radii, margin: float, budget: Budget) -> list[np.ndarray]:
    """Runs of legs in which one robot moves alone, string-pulled: from each
    kept position, on to the farthest later one of the run that the straight
    segment reaches clear of the blocked cells and of the robots standing
    still (shorter, and fewer rows than the cell by cell staircase)."""
    moving = [np.flatnonzero(np.any(b != a, axis=1)) for a, b in zip(configs[:-1], configs[1:])]
    out = [configs[0]]
    k = 0
    while k < len(moving):
        if len(moving[k]) != 1:
            out.append(configs[k + 1])
            k += 1
            continue
        i = int(moving[k][0])
        end = k
        while end + 1 < len(moving) and len(moving[end + 1]) == 1 and moving[end + 1][0] == i:
            end += 1
        budget.check(Stage.GROUPED)
        still = np.delete(configs[k], i, axis=0)
        reach = radii[i] + np.delete(radii, i) + margin
        a = k  # the run's positions are configs[k .. end + 1][i]
        while a <= end:
            b = a + 1
            while b <= end and _clear(configs[a][i], configs[b + 1][i], raster, radii[i] + margin, still, reach):
                b += 1
            out.append(configs[b])
            a = b
        k = end + 1
    return out


def _clear(p, q, raster, reach: float, still, still_reach) -> bool:
    """Whether the segment p q keeps ``reach`` from every blocked cell and
    ``still_reach`` from the robots standing at ``still``."""
    if not raster.segments_clear(p[None], q[None], reach)[0]:
        return False
    return bool(np.all(point_segment_distance(still, p, q) >= still_reach))
