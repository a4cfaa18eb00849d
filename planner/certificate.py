"""The exact certificate: does a control table really reach the goals without
a collision?

This module exists to disagree with the search, so it shares no code with
it: it imports nothing from :mod:`planner.control.steps`, the coordination
space, the search or the collision backend. It integrates the control table row by row
from the scenario's starts. During one row every robot moves on a straight
segment along the row's heading, so

* the distance of two robots is |d0 + (s_i - s_j) t u|, a quadratic under the
  root whose minimum over [0, duration] has a closed form;
* the distance of a robot to a disk obstacle is an exact point-segment
  distance;
* the distance of a robot to a polygon is the exact segment-polygon distance
  computed by shapely;
* the workspace is convex, so a row keeps a disk inside the walls exactly when
  both segment endpoints do.

A row that turns the field (``turn_rates[k] != 0``) moves every robot on a
circular arc; :mod:`planner._arcs` checks it with closed-form arc distances.
With a ``field`` in the scenario, turn rates are bounded by its
``max_turn_rate`` and headings are continuous between rows modulo pi.

When most robots stand still in most rows (one at a time, waves: at most one
speed-table entry in four moves, 64 robots or more), the rows after the
first check only the pairs a row can bring together, a mover and a robot
parked near it or two movers near each other, found for all rows at once by
an index over rows and space (:mod:`planner._parked`): the cost grows with
what moves. When no check looks inside a row (a team of more than 512 point
robots, no obstacles, no walls, no turning rows) only the end positions count, and they
are summed over all rows at once. A row moves a robot by at most its speed
bound times the duration along each axis, so a bound on every coordinate
proves, before integrating, that no row can overflow float64; only without
that proof are the positions tested for overflow row by row.

Regions are open sets: touching (clearance 0, up to ``tol``) is allowed,
overlap by more than ``tol`` is a violation.

Nothing depends on where the scene sits or how big it is: the certificate
moves the scene so that its own reference point (the mean of the start and
goal centres) is at the origin and divides every length (and speed) by the
power of two nearest the scene's extent (the spread of the starts and goals
and the robot diameters) before integrating, so its checks run on numbers
near 1 at any scale (a scene of extent 1e-200 squares nothing that
underflows), and its tolerances are relative to that extent, never to the
size of the coordinates. What float64 cannot hold in those units is never
certified. (It computes this frame itself rather
than use :attr:`Scenario.frame`, so that it shares nothing with the search.)
"""

from __future__ import annotations

import functools
import weakref
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import shapely
from shapely.geometry import Polygon

from .deadline import Stage, check_deadline  # a clock, no planning code

from . import _arcs, _parked
from .errors import InputError

if TYPE_CHECKING:  # type hints only: the certificate must not depend on planning code
    from .budget import Budget
    from .control.plan import Controls
    from .problem.scenario import Scenario

__all__ = ["Certificate", "certify"]

#: At most this many violations are spelled out; the rest are counted.
MAX_VIOLATIONS = 50

#: Robot pairs processed at once, to bound memory for large teams.
_PAIR_CHUNK = 200_000

#: Above this many robot-disk pairs in a row, only the disks within a
#: segment's reach are checked (found with a k-d tree of their centres); up
#: to it, all pairs.
_DISK_PAIRS_DENSE = 4096

#: Above this many polygons, those out of every segment's reach are skipped
#: (found with a shapely STRtree).
_POLYGONS_UNINDEXED = 8

#: Above this many robots, pairs that cannot meet are discarded by a sweep first.
_ALL_PAIRS_UP_TO = 512

#: From this many robots, a table in which at most one entry in _SPARSE moves
#: (one at a time, waves) checks a row's pairs only near its movers.
_INDEXED_FROM = 64
_SPARSE = 4

#: Speed-table entries integrated at once when only the end positions count.
_END_CHUNK = 1 << 22

#: Coordinates below this cannot overflow float64 in a row's arithmetic.
_NO_OVERFLOW = 1e300

#: The checks' unit is the scene's extent, unless obstacles reach beyond
#: 2**_FAR_EXPONENT of it: then 2**-_FAR_EXPONENT of their reach, so that
#: shapely's squared distances to them do not overflow (detail that fine
#: next to an obstacle that big is beyond float64 in any unit).
_FAR_EXPONENT = 450


def _stacked_vertices(scenario):
    """The polygon obstacles' indices, vertex counts and vertices stacked
    (N, 2), gathered once (a map has tens of thousands of polygons)."""
    found = [(o, getattr(obs, "vertices", None)) for o, obs in enumerate(scenario.obstacles)]
    ids = [o for o, v in found if v is not None]
    vertices = [v for _, v in found if v is not None]
    sizes = np.fromiter(map(len, vertices), dtype=int, count=len(vertices))
    stacked = np.concatenate(vertices, dtype=float).reshape(-1, 2) if ids else np.zeros((0, 2))
    return ids, sizes, stacked


def _disk_obstacles(scenario, polygon_ids) -> list:
    """(index, obstacle) of the disk obstacles: those not among
    ``polygon_ids`` (a map's tens of thousands of polygons are not looked at
    one by one)."""
    obstacles = scenario.obstacles
    if len(polygon_ids) == len(obstacles):
        return []
    is_polygon = np.zeros(len(obstacles), bool)
    is_polygon[np.asarray(polygon_ids, dtype=int)] = True
    return [(o, obstacles[o]) for o in np.flatnonzero(~is_polygon).tolist()
            if hasattr(obstacles[o], "center")]


def _obstacle_reach(scenario, disks, vertices, origin, shift) -> float:
    """How far the obstacles and walls reach from ``origin`` (coordinates
    divided by 2**shift, where they do not overflow); ``disks`` are the disk
    obstacles, ``vertices`` all the polygons' vertices, stacked (N, 2)."""
    disks = [o for _, o in disks]
    centres = np.array([o.center for o in disks], dtype=float).reshape(-1, 2)
    radii = np.array([o.radius for o in disks], dtype=float)
    ws = scenario.workspace
    corners = (np.zeros((0, 2)) if ws is None else
               np.array([[ws.xmin, ws.ymin], [ws.xmax, ws.ymax]], dtype=float))
    with np.errstate(over="ignore", invalid="ignore"):
        c = np.ldexp(centres, -shift) - origin
        v = np.ldexp(np.concatenate([vertices, corners]), -shift) - origin
        return max(float((np.hypot(c[:, 0], c[:, 1]) + np.ldexp(radii, -shift)).max(initial=0.0)),
                   float(np.hypot(v[:, 0], v[:, 1]).max(initial=0.0)))


#: Polygons made per pass of the certificate's set-up (the clock is read
#: between passes: about 10 ms each here).
_SETUP_CHUNK = 2048


def _polygon_geoms(placed, sizes, deadline) -> np.ndarray:
    """shapely polygons of the stacked vertices ``placed`` (N, 2), ``sizes``
    vertices each, :data:`_SETUP_CHUNK` at a time with the clock read between."""
    if not len(sizes):
        return np.empty(0, dtype=object)
    ends = np.cumsum(sizes)
    parts = []
    for k in range(0, len(sizes), _SETUP_CHUNK):
        if k:
            check_deadline(deadline, Stage.CERTIFICATE, 0)
        part = sizes[k:k + _SETUP_CHUNK]
        first = int(ends[k - 1]) if k else 0
        rings = shapely.linearrings(placed[first:int(ends[k + len(part) - 1])],
                                    indices=np.repeat(np.arange(len(part)), part))
        parts.append(shapely.polygons(rings))
    return parts[0] if len(parts) == 1 else np.concatenate(parts)


@dataclass(frozen=True)
class Certificate:
    """Verdict on a control table.

    Attributes
    ----------
    ok : bool
        True when no violation was found.
    violations : tuple of str
        One short sentence each, naming the robots or obstacle and the control
        row (0-based).
    min_clearance : float
        Smallest gap over the whole motion between two robot disks, a robot
        and an obstacle, or a robot and the workspace walls (negative when
        something overlaps; ``inf`` when there is nothing to collide with).
        For teams of more than 512 robots, pairs that cannot touch in a row
        (farther apart across the heading than their radii, or never
        overlapping along it) and pairs of point robots (never closer than
        0) are not measured, nor, when the index of parked robots is used,
        pairs that do not come near each other in a row after the first; so
        a positive value may then overstate the gap. The verdict is exact
        either way.
    goal_error : float
        Largest distance between a robot's final position and its goal.
    work : int
        How many exact robot-pair tests (one pair over one row) were run: a
        deterministic measure of the certificate's work.
    """

    ok: bool
    violations: tuple[str, ...]
    min_clearance: float
    goal_error: float
    work: int = 0

    def __bool__(self) -> bool:
        return self.ok

    def __repr__(self) -> str:  # not the violations in full (the certificate imports no planner helper)
        return (f"Certificate(ok={self.ok}, violations=<{len(self.violations)}>, "
                f"min_clearance={self.min_clearance:.6g}, goal_error={self.goal_error:.6g}, "
                f"work={self.work})")


class _Local:
    """The scene in its own units, as plain arrays: relative to the
    certificate's reference point and divided by ``unit``, the power of two
    nearest its extent (exact: a power of two only shifts exponents), so
    every squared distance of the checks is near 1 at any scale. Time is not
    scaled: speeds are divided by ``unit`` as well, durations and turn rates
    are kept. ``problem`` is None, or why float64 cannot check the scene."""

    def __init__(self, scenario, deadline=None):
        starts = np.asarray(scenario.starts, dtype=float).reshape(-1, 2)
        goals = np.asarray(scenario.goals, dtype=float).reshape(-1, 2)
        radii = np.asarray(scenario.radii, dtype=float).reshape(len(starts))
        both = np.concatenate([starts, goals])
        # column by column: numpy reduces an (N, 2) array along axis 0 slowly
        x, y = both[:, 0], both[:, 1]
        with np.errstate(over="ignore", invalid="ignore"):
            size = max(float(np.abs(x).max(initial=0.0)), float(np.abs(y).max(initial=0.0)))
        # first shift every coordinate below 1, so that no spread overflows
        shift = int(np.frexp(size)[1]) if 0.0 < size < np.inf else 0
        x, y = np.ldexp(x, -shift), np.ldexp(y, -shift)
        origin = np.array([x.mean(), y.mean()]) if len(both) else np.zeros(2)
        lo = np.array([x.min(), y.min()]) if len(both) else np.zeros(2)
        hi = np.array([x.max(), y.max()]) if len(both) else np.zeros(2)
        spread = float(np.hypot(*(hi - lo)))
        with np.errstate(over="ignore", invalid="ignore"):
            largest = float(np.ldexp(radii.max(initial=0.0), -shift))
            extent = max(spread, 2.0 * largest)
        # the scene's unit 2**e: its extent (1 for one point robot that stays),
        # unless an obstacle reaches so far that its squares would overflow
        e = shift + int(np.frexp(extent)[1]) if 0.0 < extent < np.inf else 0
        self.raw_extent = float(np.ldexp(extent, shift)) if extent else 1.0
        stack = getattr(scenario, "polygon_stack", None)  # made once per scenario
        polygon_ids, sizes, raw = _stacked_vertices(scenario) if stack is None else stack
        disks = _disk_obstacles(scenario, polygon_ids)
        far = _obstacle_reach(scenario, disks, raw, origin, shift)
        if 0.0 < far < np.inf:
            e = max(e, shift + int(np.frexp(far)[1]) - _FAR_EXPONENT)
        self.unit = float(np.ldexp(1.0, e))
        origin = np.ldexp(origin, shift)  # in the scene's coordinates again
        self.origin, self.shift = origin, e
        # Subtracting the origin rounds each start and goal by up to half a
        # float64 spacing of its absolute size: the goal check allows that.
        self.rounding = self.scaled(4.0 * float(np.spacing(size)))
        self.starts, self.goals = self.place(starts), self.place(goals)
        self.radii = self.scaled(radii)
        # a bound on every coordinate of self.starts (and goals), rounding included
        with np.errstate(over="ignore"):
            self.reach = 2.0 * float(np.abs(np.concatenate([self.starts, self.goals])).max(initial=0.0))
        self.largest_radius = float(self.radii.max(initial=0.0))
        self.extent = self.scaled(self.raw_extent) if extent else 1.0
        self.disks = [(o, self.place(obs.center), float(self.scaled(obs.radius))) for o, obs in disks]
        self.disk_centres = np.array([c for _, c, _ in self.disks], float).reshape(-1, 2)
        self.disk_radii = np.array([r for _, _, r in self.disks], float)
        check_deadline(deadline, Stage.CERTIFICATE, 0)  # the clock alone, between the set-up's passes
        placed = self.place(raw)
        with np.errstate(over="ignore", invalid="ignore"):
            self.polygon_reach = float(np.hypot(placed[:, 0], placed[:, 1]).max(initial=0.0))
        ws = scenario.workspace
        self.walls = None if ws is None else tuple(
            float(v) for v in np.concatenate([self.place([ws.xmin, ws.ymin]),
                                              self.place([ws.xmax, ws.ymax])]))
        self.problem = self._problem(polygon_ids, sizes, placed)
        if self.problem is not None:
            return
        # a map's tens of thousands of polygons: the clock is read between passes (no work counted)
        check_deadline(deadline, Stage.CERTIFICATE, 0)
        self.disk_tree = None
        if len(self.disks) * len(starts) > _DISK_PAIRS_DENSE:
            from scipy.spatial import cKDTree

            self.disk_tree = cKDTree(self.disk_centres)
        # the polygons made by shapely's vectorised constructors, a chunk at a
        # time, and indexed once per certificate: each row checks only those near it
        self.polygon_geoms = _polygon_geoms(placed, sizes, deadline)
        check_deadline(deadline, Stage.CERTIFICATE, 0)
        self.polygons = list(zip(polygon_ids, self.polygon_geoms))
        self.polygon_tree = (shapely.STRtree(self.polygon_geoms)
                             if len(self.polygons) > _POLYGONS_UNINDEXED else None)

    def near_polygons(self, geoms, reach: float) -> np.ndarray:
        """Positions in ``polygons`` (ascending) of those within ``reach`` of
        some geometry of ``geoms``: all of them when there are few."""
        if self.polygon_tree is None:
            return np.arange(len(self.polygons))
        _, q = self.polygon_tree.query(geoms, predicate="dwithin", distance=reach)
        return np.unique(q)

    def scaled(self, length):
        """A length (or speed) of the scene in its units."""
        with np.errstate(over="ignore", under="ignore"):
            return np.ldexp(length, -self.shift)

    def unscaled(self, length):
        """A length in the checks' units, in the scene's."""
        with np.errstate(over="ignore", invalid="ignore"):
            return np.ldexp(length, self.shift)

    def overflows(self, points) -> bool:
        """Whether points in the checks' units overflow float64 in them or in
        the scene's own coordinates."""
        with np.errstate(over="ignore", invalid="ignore"):
            return not (np.isfinite(points).all()
                        and np.isfinite(self.unscaled(np.abs(points).max(initial=0.0))
                                        + np.abs(self.origin).max()))

    def place(self, points) -> np.ndarray:
        """Points of the scene (..., 2) in its units."""
        with np.errstate(over="ignore", invalid="ignore"):
            return self.scaled(np.asarray(points, dtype=float) - self.origin)

    def _problem(self, polygon_ids, sizes, placed) -> str | None:
        arrays = [("robots", self.starts), ("robots", self.goals), ("robots", self.radii),
                  ("workspace", np.asarray(self.walls or ()))]
        arrays += [(f"obstacles[{o}]", np.append(c, r)) for o, c, r in self.disks]
        if len(placed) and not np.isfinite(placed).all():  # the first polygon that does not fit
            row = int(np.flatnonzero(~np.isfinite(placed).all(axis=1))[0])
            o = polygon_ids[int(np.searchsorted(np.cumsum(sizes), row, side="right"))]
            arrays.append((f"obstacles[{o}]", np.array([np.inf])))
        for what, values in arrays:
            if not np.isfinite(values).all():
                return (f"{what} do not fit float64 in the scene's units (its extent is "
                        f"{self.raw_extent:.3g})")
        return None


def _robot_label(scenario, i: int) -> str:
    return f"robots[{i}] ({scenario.robots[i].name})"


class _Report:
    """Collects violations and the running minimum clearance."""

    def __init__(self, unit: float = 1.0):
        self.unit = unit  # the checks' length unit, in the scene's
        self.violations: list[str] = []
        self.hidden = 0
        self.work = 0  # exact robot-pair tests run
        self.min_clearance = np.inf

    def add(self, text: str) -> None:
        if len(self.violations) < MAX_VIOLATIONS:
            self.violations.append(text)
        else:
            self.hidden += 1

    def room(self, count: int) -> int:
        """How many of ``count`` new violations get spelled out; the rest are
        counted as hidden at once (so a crowd costs no string formatting)."""
        keep = max(0, min(count, MAX_VIOLATIONS - len(self.violations)))
        self.hidden += count - keep
        return keep

    def length(self, value) -> float:
        """A length of the checks in the scene's units (for reports)."""
        return float(value) * self.unit

    def clearance(self, value: float) -> None:
        value = float(value)
        # a gap float64 could not compute is no evidence of clearance
        self.min_clearance = min(self.min_clearance, value if value == value else -np.inf)

    def result(self, goal_error: float) -> Certificate:
        v = list(self.violations)
        if self.hidden:
            v.append(f"... and {self.hidden} more violations")
        return Certificate(not v, tuple(v), self.length(self.min_clearance),
                           self.length(goal_error), self.work)


def _pair_min_distance(a: np.ndarray, s: np.ndarray, u: np.ndarray, T: float,
                       i: np.ndarray, j: np.ndarray):
    """Exact minimum over t in [0, T] of |(a_i - a_j) + (s_i - s_j) t u| and its argmin."""
    return _closest_approach(a[i] - a[j], s[i] - s[j], u, T)


def _closest_approach(d0, ds, u, T):
    """min over t in [0, T] of |d0 + ds t u| and its argmin: d0 (p, 2), ds (p,),
    u (2,) or (p, 2), T a number or (p,)."""
    along = (d0 * u).sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # clipped next
        t = np.where(ds != 0.0, -along / ds, 0.0)
    t = np.clip(t, 0.0, T) + 0.0  # + 0.0: never -0 (a report says t=0 either way round)
    d = d0 + (ds * t)[:, None] * u
    return np.hypot(d[:, 0], d[:, 1]), t


def _point_segment_distance(c: np.ndarray, a: np.ndarray, b: np.ndarray):
    """Distance from point c (2,) to each segment a_k b_k, and the parameter in [0, 1]."""
    ab = b - a
    length = np.hypot(ab[:, 0], ab[:, 1])  # no squares: nothing underflows or overflows
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        e = np.where(length[:, None] > 0, ab / length[:, None], 0.0)
        along = np.clip(((c - a) * e).sum(axis=1), 0.0, length)
        lam = np.where(length > 0, along / length, 0.0)
    q = a + along[:, None] * e
    return np.hypot(*(q - c).T), lam


@functools.lru_cache(maxsize=4)
def _all_pairs(n: int):
    iu, ju = np.triu_indices(n, 1)
    iu.setflags(write=False)
    ju.setflags(write=False)
    return iu, ju


def _candidate_pairs(a, s, u, T, radii, tol, deadline, moving_apart=False):
    """Robot pairs (i < j) that can come within reach during the row, in chunks.

    With ``moving_apart`` only pairs with different speeds: two robots at the
    same speed (both standing still, say) keep their distance through the
    row, which the row before measured at its end.

    Small teams: every pair (so ``min_clearance`` is exact). Large teams: in a
    row every robot moves along the heading u, so its coordinate across u,
    w_i = a_i . u_perp, is fixed: two robots can touch only if |w_i - w_j| <
    r_i + r_j + tol, and only if their intervals along u, inflated by the
    radii, overlap. Robots are put in bands across u as wide as the largest
    such reach (partners are in the same or a neighbouring band) and ranked
    by where their interval starts; for each robot, the later-ranked robots
    of the three bands whose interval starts before its own ends are two
    ``searchsorted`` bounds. O(n log n + candidate pairs), memory linear.
    """
    n = len(a)
    if n <= _ALL_PAIRS_UP_TO:
        iu, ju = _all_pairs(n)
        if moving_apart:
            keep = s[iu] != s[ju]
            iu, ju = iu[keep], ju[keep]
        for lo in range(0, len(iu), _PAIR_CHUNK):
            yield iu[lo:lo + _PAIR_CHUNK], ju[lo:lo + _PAIR_CHUNK]
        return
    w = a @ np.array([-u[1], u[0]])
    along = a @ u
    ends = along + s * T
    lo_u = np.minimum(along, ends) - radii - tol
    hi_u = np.maximum(along, ends) + radii + tol
    width = (2.0 * float(radii.max()) + tol) * (1.0 + 1e-6)  # rounding never skips a band
    band = np.floor((w - w.min()) / width).astype(np.int64)
    by_start = np.argsort(lo_u, kind="stable")
    rank = np.empty(n, np.int64)
    rank[by_start] = np.arange(n)
    # robots ranked below `reach` start before robot i's interval ends
    reach = np.searchsorted(lo_u[by_start], hi_u, side="left")
    key = band * n + rank
    by_key = np.argsort(key)
    keys = key[by_key]
    # queries in key order (searchsorted is much faster on sorted queries)
    band, rank, reach = band[by_key], rank[by_key], reach[by_key]
    found_i, found_j = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)]
    for shift in (-1, 0, 1):
        first = np.searchsorted(keys, (band + shift) * n + rank + 1, side="left")
        last = np.searchsorted(keys, (band + shift) * n + reach, side="left")
        count = np.maximum(last - first, 0)
        total = np.cumsum(count)
        p = 0
        while p < n:
            check_deadline(deadline, Stage.CERTIFICATE)
            q = int(np.searchsorted(total, (total[p - 1] if p else 0) + _PAIR_CHUNK, side="right"))
            q = min(max(q, p + 1), n)
            c = count[p:q]
            i = by_key[np.repeat(np.arange(p, q), c)]
            j = by_key[np.repeat(first[p:q], c) + np.arange(len(i)) - np.repeat(np.cumsum(c) - c, c)]
            near = ((np.abs(w[i] - w[j]) < radii[i] + radii[j] + tol)
                    & (lo_u[i] < hi_u[j]) & (lo_u[j] < hi_u[i]))
            i, j = i[near], j[near]
            found_i.append(np.minimum(i, j))
            found_j.append(np.maximum(i, j))
            p = q
    i, j = np.concatenate(found_i), np.concatenate(found_j)
    if moving_apart:
        keep = s[i] != s[j]
        i, j = i[keep], j[keep]
    order = np.lexsort((j, i))  # the all-pairs order, so reports do not depend on n
    for lo in range(0, len(order), _PAIR_CHUNK):
        yield i[order[lo:lo + _PAIR_CHUNK]], j[order[lo:lo + _PAIR_CHUNK]]


def _pairs_checked(local) -> bool:
    """Whether robot pairs are measured: not for fewer than two robots, nor for
    large teams of point robots (never closer than 0: no pair can overlap)."""
    n = len(local.radii)
    return n >= 2 and (n <= _ALL_PAIRS_UP_TO or local.largest_radius > 0)


def _rows_checked(local, turn_rates) -> bool:
    """Whether any check looks at the robots during a row (pairs, obstacles,
    walls, or a turning row's arcs)."""
    return bool(_pairs_checked(local) or local.disks or local.polygons or local.walls is not None
                or np.any(turn_rates != 0.0))


def _motion_to_end(headings, durations, speeds, deadline):
    """The motion of straight rows, (n, 2): sum_k speeds[k] durations[k]
    u(headings[k]), a few rows at a time (a deadline check between)."""
    moves = durations[:, None] * np.stack([np.cos(headings), np.sin(headings)], axis=1)
    rows = max(1, _END_CHUNK // max(speeds.shape[1], 1))
    total = np.zeros((2, speeds.shape[1]))
    for lo in range(0, len(moves), rows):
        check_deadline(deadline, Stage.CERTIFICATE)
        # einsum's own loop, not BLAS: its threads waking on a busy machine cost more
        total += np.einsum("kc,kn->cn", moves[lo:lo + rows], speeds[lo:lo + rows])
    return total.T


def _check_robot_pairs(scenario, local, report, k, a, s, u, T, tol, deadline=None, index=None):
    """Every pair of robots that can touch in row k, by the exact closed form:
    with ``index`` (a :class:`_ParkedIndex`) the pairs of a mover and a
    parked robot near it (tested for all rows at once) and the movers among
    themselves, else the candidate pairs of all robots."""
    if not _pairs_checked(local):
        return
    radii = local.radii
    # after the first row, a pair at equal speeds keeps the distance the row
    # before ended with (and measured)
    if index is None:
        tested = (_tested(i, j, a, s, u, T, radii) for i, j in
                  _candidate_pairs(a, s, u, T, radii, tol, deadline, moving_apart=k > 0))
    else:
        tested = index.tested(k)
    for i, j, gap, t in tested:
        if not len(i):
            continue
        report.work += len(i)
        report.clearance(gap.min())
        bad = np.flatnonzero(~(gap >= -tol))  # a gap that is not a number, too
        for p in bad[:report.room(len(bad))]:
            report.add(f"row {k}: {_robot_label(scenario, int(i[p]))} and "
                       f"{_robot_label(scenario, int(j[p]))} overlap by {report.length(-gap[p]):.3g} "
                       f"at t={t[p]:.6g} into the row")


def _tested(i, j, a, s, u, T, radii):
    """Pairs (i, j) of one row with their exact gaps and the times of closest approach."""
    dist, t = _pair_min_distance(a, s, u, T, i, j)
    return i, j, dist - radii[i] - radii[j], t


class _ParkedIndex:
    """Every pair that rows 1, 2, ... can bring together when most robots
    stand still in most rows (see :mod:`planner._parked`), tested by the
    exact closed form for all rows at once. The movers' segments are
    integrated here with the row loop's own arithmetic, so positions agree
    with it to the last bit."""

    def __init__(self, local, headings, durations, speeds, turn_rates, tol, deadline):
        m = len(headings)
        rows, movers = np.nonzero(speeds)  # by row
        v = local.scaled(speeds[rows, movers])
        steps = np.zeros((m, 2))
        for k in np.unique(rows):
            steps[k] = _row_step(float(headings[k]), float(turn_rates[k]), float(durations[k]))
        check_deadline(deadline, Stage.CERTIFICATE)
        a, b = _event_segments(local.starts, m, rows, movers, v, steps)
        cut = np.searchsorted(rows, np.arange(m + 1))
        self.finite = bool(np.isfinite(b).all())
        self._cut, self._movers, self._ends = cut, movers, b
        if not self.finite:
            return
        check_deadline(deadline, Stage.CERTIFICATE)
        radii = local.radii
        size = max(float(np.abs(b).max(initial=0.0)), local.reach)
        slack = 64.0 * float(np.finfo(float).eps) * size  # the distances' own rounding
        (e1, e2), (event, parked, where) = _parked.near_pairs(
            local.starts, radii, m, rows, movers, v, a, b,
            (turn_rates[rows] == 0.0) & (rows > 0), 2.0 * tol + slack, headings)
        # each pair as the all-pairs check orients it: i < j, d0 = a_i - a_j
        mover = movers[event]
        first = mover < parked
        sign = np.where(first, 1.0, -1.0)
        swap = movers[e1] > movers[e2]
        e1, e2 = np.where(swap, e2, e1), np.where(swap, e1, e2)
        k = np.concatenate([rows[e1], rows[event]])
        i = np.concatenate([movers[e1], np.where(first, mover, parked)])
        j = np.concatenate([movers[e2], np.where(first, parked, mover)])
        d0 = np.concatenate([a[e1] - a[e2], sign[:, None] * (a[event] - where)])
        ds = np.concatenate([v[e1] - v[e2], sign * v[event]])
        h = headings[k]
        dist, t = _closest_approach(d0, ds, np.stack([np.cos(h), np.sin(h)], axis=1), durations[k])
        order = np.lexsort((j, i, k))
        self.k, self.i, self.j, self.t = k[order], i[order], j[order], t[order]
        self.gap = (dist - radii[i] - radii[j])[order]

    def row_end(self, k, pos):
        """Row k's movers and where every robot ends the row (from ``pos``)."""
        lo, hi = self._cut[k], self._cut[k + 1]
        who = self._movers[lo:hi]
        end = pos.copy()
        end[who] = self._ends[lo:hi]
        return who, end

    def tested(self, k):
        """Row k's pairs (i < j) with their gaps and times, in the all-pairs order."""
        lo, hi = np.searchsorted(self.k, [k, k + 1])
        yield self.i[lo:hi], self.j[lo:hi], self.gap[lo:hi], self.t[lo:hi]


def _row_step(h, w, T) -> np.ndarray:
    """The motion of a unit-speed robot over a row (h, w, T), (2,)."""
    if w != 0.0:
        return _arcs.row_chord(h, w, T)
    u = np.array([np.cos(h), np.sin(h)])
    return np.array([T * u[0], T * u[1]])


def _row_end(a, s, h, w, T):
    """Where robots at ``a`` with speeds ``s`` end a row (h, w, T): the row
    loop's arithmetic (also the turning row's, in :mod:`planner._arcs`), for
    any subset of the robots."""
    with np.errstate(over="ignore", invalid="ignore"):
        end = s[:, None] * _row_step(h, w, T)[None, :]
        end += a
    return end


def _event_segments(starts, m, rows, movers, v, steps):
    """Start and end (e, 2) of every event (row, mover, speed v), each robot's
    events summed in row order from its start: one cumulative sum per robot,
    the same additions as the row loop's (a table where one robot moves far
    more often than the others is integrated row by row instead)."""
    n = len(starts)
    inc = v[:, None] * steps[rows]
    order = np.lexsort((rows, movers))  # by robot, then row
    who = movers[order]
    counts = np.bincount(who, minlength=n)
    width = int(counts.max(initial=0)) + 1
    a, b = np.empty((len(rows), 2)), np.empty((len(rows), 2))
    if n * width <= 4 * (len(rows) + n):
        slot = np.arange(len(who)) - (np.cumsum(counts) - counts)[who] + 1
        lanes = np.zeros((n, width, 2))
        lanes[:, 0] = starts
        lanes[who, slot] = inc[order]
        with np.errstate(over="ignore", invalid="ignore"):
            np.cumsum(lanes, axis=1, out=lanes)  # sequential along each robot's lane
        a[order], b[order] = lanes[who, slot - 1], lanes[who, slot]
        return a, b
    cut = np.searchsorted(rows, np.arange(m + 1))
    pos = starts.copy()
    for k in np.flatnonzero(cut[1:] > cut[:-1]):
        lo, hi = cut[k], cut[k + 1]
        a[lo:hi] = pos[movers[lo:hi]]
        with np.errstate(over="ignore", invalid="ignore"):
            b[lo:hi] = inc[lo:hi] + a[lo:hi]
        pos[movers[lo:hi]] = b[lo:hi]
    return a, b


def _moving(speeds, k: int):
    """Robots to check against the static obstacles in row k: all of them in
    the first row, then only those that move (a robot standing still stays
    where the row before checked it, at that row's end)."""
    return None if k == 0 else np.flatnonzero(speeds)


def _check_disks(scenario, local, report, k, a, b, tol, who=None):
    """Robot segments a_i b_i against every disk obstacle, all pairs at once
    (robots in chunks); with many pairs, only those a k-d tree of the disk
    centres finds within reach of a segment."""
    if not local.disks:
        return
    radii = local.radii
    label = np.arange(len(a)) if who is None else who
    if who is not None:  # only these robots: the others stand where they were checked
        a, b, radii = a[who], b[who], radii[who]
    centres, R = local.disk_centres, local.disk_radii
    m, n = len(R), len(a)
    if not n:
        return
    found = []
    if local.disk_tree is None or n * m <= _DISK_PAIRS_DENSE:
        step = max(1, _PAIR_CHUNK // m)
        for lo in range(0, n, step):
            i = np.repeat(np.arange(lo, min(n, lo + step)), m)
            o = np.tile(np.arange(m), len(i) // m)
            found.append(_disk_gaps(i, o, a, b, radii, centres, R, report))
    else:
        mid, half = 0.5 * (a + b), 0.5 * np.hypot(*(b - a).T)
        lists = local.disk_tree.query_ball_point(mid, half + radii + float(R.max()) + 2 * tol)
        counts = np.fromiter((len(x) for x in lists), int, n)
        i = np.repeat(np.arange(n), counts)
        o = np.fromiter((v for x in lists for v in x), int, int(counts.sum()))
        if len(i):
            found.append(_disk_gaps(i, o, a, b, radii, centres, R, report))
    if not found:
        return
    i = np.concatenate([f[0] for f in found])
    o = np.concatenate([f[1] for f in found])
    gap = np.concatenate([f[2] for f in found])
    bad = np.flatnonzero(~(gap >= -tol))  # a gap that is not a number, too
    bad = bad[np.lexsort((i[bad], o[bad]))]  # by obstacle, then robot
    for q in bad[:report.room(len(bad))]:
        report.add(f"row {k}: {_robot_label(scenario, int(label[i[q]]))} overlaps "
                   f"obstacles[{local.disks[o[q]][0]}] (disk) by {report.length(-gap[q]):.3g}")


def _disk_gaps(i, o, a, b, radii, centres, R, report):
    """Gaps of robot segments i to disks o (index arrays of equal length)."""
    dist, _ = _point_segment_distance(centres[o], a[i], b[i])
    gap = dist - radii[i] - R[o]
    report.clearance(gap.min(initial=np.inf))
    return i, o, gap


def _polygon_depth(seg, poly: Polygon) -> float:
    """How deep ``seg`` reaches into ``poly``: a lower bound on the largest distance
    from a point of the segment inside the polygon to its boundary (sampled at the
    vertices and midpoints of the intersection). Only used for the reported
    clearance; the verdict uses an exact predicate."""
    try:
        inside = seg.intersection(poly)
    except shapely.errors.GEOSException:  # an overlay can fail on nearly degenerate input
        return 0.0
    pts: list[np.ndarray] = []
    for g in getattr(inside, "geoms", [inside]):
        c = np.asarray(g.coords) if not g.is_empty and g.geom_type in ("LineString", "Point") else None
        if c is None or len(c) == 0:
            continue
        pts.extend(c)
        if len(c) >= 2:
            pts.extend(0.5 * (c[:-1] + c[1:]))
    if not pts:
        return 0.0
    return float(np.max(shapely.distance(poly.exterior, shapely.points(np.asarray(pts)))))


def _check_polygons(scenario, local, report, k, a, b, tol, who=None):
    polys = local.polygons
    if not polys:
        return
    radii = local.radii
    if who is not None:  # only these robots: the others stand where they were checked
        if not len(who):
            return
        a, b, radii = a[who], b[who], radii[who]
        label = who
    else:
        label = np.arange(len(a))
    # GEOS misjudges segments whose squared length underflows; a segment no
    # longer than tol is taken as its start point, conservatively widened by
    # its length.
    length = np.hypot(*(b - a).T)
    moved = length > tol
    slack = np.where(moved, 0.0, length)
    segs = np.empty(len(a), dtype=object)
    segs[moved] = shapely.linestrings(np.stack([a[moved], b[moved]], axis=1))
    segs[~moved] = shapely.points(a[~moved])
    # Many polygons (a map): only those within reach of some segment can be
    # met; a polygon farther than the largest radius is clear of all.
    for q in local.near_polygons(segs, float(radii.max(initial=0.0)) + 2 * tol):
        o, poly = polys[q]
        with np.errstate(divide="ignore", invalid="ignore"):  # GEOS's benign flags on short segments
            dist = shapely.distance(poly, segs)
        gap = dist - radii - slack
        touching = dist <= 0.0
        if touching.any():
            # Eroding by tol makes "touching within tol" allowed for point robots,
            # where a plain distance test could not tell touching from crossing.
            core = poly.buffer(-tol, join_style="mitre") if tol > 0 else poly
            crosses = (shapely.intersects(core, segs) if tol > 0
                       else shapely.relate_pattern(segs, poly, "T********"))
        bad = ~(gap >= -tol)
        for i in np.flatnonzero(touching):
            gap[i] = -radii[i] - _polygon_depth(segs[i], poly)
            bad[i] = radii[i] > tol or bool(crosses[i])
        report.clearance(gap.min())
        bad_i = np.flatnonzero(bad)
        for i in bad_i[:report.room(len(bad_i))]:
            report.add(f"row {k}: {_robot_label(scenario, int(label[i]))} overlaps obstacles[{o}] "
                       f"(polygon) by {report.length(max(-gap[i], 0.0)):.3g}")


def _check_workspace(scenario, local, report, k, a, tol, where, who=None):
    """Robots (all, or ``who``) at positions ``a`` inside the walls."""
    if local.walls is None:
        return
    xmin, ymin, xmax, ymax = local.walls
    r = local.radii
    if who is not None:  # only these robots: the others stand where they were checked
        a, r = a[who], r[who]
    label = np.arange(len(a)) if who is None else who
    gaps = np.stack([a[:, 0] - r - xmin, xmax - a[:, 0] - r,
                     a[:, 1] - r - ymin, ymax - a[:, 1] - r], axis=1).min(axis=1)
    report.clearance(gaps.min(initial=np.inf))
    bad_i = np.flatnonzero(~(gaps >= -tol))
    for i in bad_i[:report.room(len(bad_i))]:
        report.add(f"row {k}: {_robot_label(scenario, int(label[i]))} leaves the workspace "
                   f"by {report.length(-gaps[i]):.3g} at the {where} of the row")


#: Speed-table entries scanned at once (bounded temporaries stay in cache).
_SPEED_CHUNK = 1 << 16


def _speed_bounds(scenario) -> np.ndarray:
    """b_i, the robots' ``max_speed``, shape (n,)."""
    bounds = getattr(scenario, "max_speeds", None)  # an array, made once per scenario
    if bounds is None:
        bounds = [float(getattr(r, "max_speed", 1.0)) for r in scenario.robots]
    return np.asarray(bounds, dtype=float).reshape(len(scenario.robots))


def _scan_speeds(speeds, allowed):
    """One pass over the table, a few rows at a time (a table of 1e6 robots
    makes no big temporaries): which rows are finite, and the (row, robot)
    entries with |v| above ``allowed`` (NaN included), in row-major order, and
    the largest |v|."""
    m, n = speeds.shape
    rows = max(1, _SPEED_CHUNK // max(n, 1))
    size = np.empty((min(rows, m), n))
    within = np.empty(size.shape, dtype=bool)
    finite = np.ones(m, dtype=bool)
    fast = [np.zeros((0, 2), dtype=np.int64)]
    loose = not np.isfinite(allowed).all()  # an infinite bound would let inf through
    top = 0.0
    for lo in range(0, m, rows):
        block = np.abs(speeds[lo:lo + rows], out=size[:min(rows, m - lo)])
        top = max(top, float(block.max(initial=0.0)))
        ok = np.less_equal(block, allowed, out=within[:len(block)])
        bad = not ok.all()
        if bad or loose:  # else every entry is finite: it is within a finite bound
            finite[lo:lo + len(block)] = np.isfinite(block).all(axis=1)
        if bad:
            fast.append(np.argwhere(~ok) + [lo, 0])
    return finite, np.concatenate(fast), top


def _report_speed_limits(scenario, report, speeds, fast, bounds) -> None:
    """|v_i| <= b_i (the robot's ``max_speed``) in every row, up to a relative tol."""
    for k, i in fast[:report.room(len(fast))]:
        report.add(f"row {k}: {_robot_label(scenario, int(i))} has speed {speeds[k, i]:.6g}, "
                   f"|v| must be <= {bounds[i]:.6g}")


def _heading_jumps(headings, turns, initial, tol):
    """The jump (radians, in [0, pi/2]) from the heading before each row (the
    initial heading, then the end of the row before: its heading turned by
    its turn rate x duration) to the row's heading, modulo pi, and the
    tolerance of each. Compared as unit vectors, whose sine and cosine
    reduce any heading exactly: an angle difference of headings near 1e12
    keeps no digit below 1e-4, and the old tolerance, relative to the
    largest heading, let every jump pass. The tolerance grows only by the
    rounding of the turn before; where that rounding alone passes ``tol``
    (a turn of more than ~5e5 rad) or the end heading is not a number, the
    jump is unknown and counts as infinite (a violation)."""
    with np.errstate(invalid="ignore", over="ignore"):
        u = np.stack([np.cos(headings), np.sin(headings)], axis=1)
        c, s = np.cos(turns), np.sin(turns)
        ends = np.stack([u[:, 0] * c - u[:, 1] * s, u[:, 1] * c + u[:, 0] * s], axis=1)
        start = np.full((1, 2), np.nan) if initial is None else np.array([[np.cos(initial), np.sin(initial)]])
        before = np.concatenate([start, ends[:-1]])
        cross = before[:, 0] * u[:, 1] - before[:, 1] * u[:, 0]
        dot = before[:, 0] * u[:, 0] + before[:, 1] * u[:, 1]
        jump = np.arctan2(np.abs(cross), np.abs(dot))
        lost = 8.0 * np.finfo(float).eps * np.abs(np.concatenate([[0.0], turns[:-1]]))
    known = np.ones(len(jump), bool)
    known[:1] = initial is not None  # no initial heading: the first row starts anywhere
    unknown = known & ~((jump >= 0) & (lost <= tol))
    return np.where(unknown, np.inf, np.where(known, jump, 0.0)), np.where(unknown, tol, tol + lost)


def _check_field_limits(scenario, report, headings, durations, turn_rates, tol):
    """Turn rates finite and, with a ``field``, within its max_turn_rate;
    headings continuous between rows modulo pi (u and -u with negated speeds
    are the same motion) and starting at its initial_heading when given."""
    bad = np.flatnonzero(~np.isfinite(turn_rates))
    for k in bad:
        report.add(f"row {k}: turn rate is not finite")
    if len(turn_rates) != len(headings):
        report.add(f"controls have {len(headings)} headings and {len(turn_rates)} turn rates")
        return
    settings = getattr(scenario, "field", None)
    if getattr(settings, "max_turn_rate", None) is None or len(bad):  # no field, or headings jump
        return
    limit = float(settings.max_turn_rate)
    for k in np.flatnonzero(~(np.abs(turn_rates) <= limit * (1.0 + tol))):
        report.add(f"row {k}: turn rate {turn_rates[k]:.6g} rad/s, |w| must be <= {limit:.6g}")
    jump, atol = _heading_jumps(headings, turn_rates * durations, settings.initial_heading, tol)
    for k in np.flatnonzero(jump > atol):
        where = "the initial heading" if k == 0 else f"the end of row {k - 1}"
        amount = f"{jump[k]:.6g} rad" if np.isfinite(jump[k]) else "an amount float64 cannot resolve"
        report.add(f"row {k}: heading jumps by {amount} from {where} "
                   f"(max_turn_rate {limit:.6g} allows no jumps)")


def certify(scenario: "Scenario", controls: "Controls", *, tol: float = 1e-9,
            deadline: float | Budget | None = None) -> Certificate:
    """Check exactly that ``controls`` drive ``scenario`` from starts to goals
    without a collision.

    Parameters
    ----------
    scenario : Scenario
    controls : Controls
        ``headings`` (m,), ``durations`` (m,), ``speeds`` (m, n), robots in
        scenario order.
    tol : float
        Relative tolerance: speeds may exceed each robot's ``max_speed`` by
        that fraction, overlaps and goal errors up to ``tol`` times the
        scene's extent are accepted.
    deadline : float, optional
        A :func:`time.perf_counter` value; past it
        :class:`~planner.errors.DeadlineExceeded` (stage ``certificate``) is
        raised: no verdict.

    Returns
    -------
    Certificate

    Examples
    --------
    >>> from planner import Scenario, Controls
    >>> sc = Scenario.from_arrays([[0, 0], [3, 0]], [[2, 0], [5, 0]], radii=0.5)
    >>> certify(sc, Controls([0.0], [2.0], [[1.0, 1.0]])).ok
    True
    >>> bad = certify(sc, Controls([0.0], [3.0], [[1.0, 0.0]]))
    >>> bad.ok, bad.violations[0].startswith("row 0: robots[0] (r1) and robots[1] (r2) overlap")
    (False, True)
    """
    return _certify(scenario, controls, tol=tol, deadline=deadline)


#: id(scenario) -> (weak reference to it, its _Local), while it lives.
_LOCALS: dict[int, tuple[weakref.ref, _Local]] = {}


def _local_of(scenario, deadline) -> _Local:
    """:class:`_Local` of ``scenario``, made once per scenario object (it is
    immutable; a map's tens of thousands of polygons are placed and indexed
    once, not at every call); ``deadline`` is checked between its passes.
    Kept beside the scenario, not in it, so a scenario pickles as before."""
    key = id(scenario)
    hit = _LOCALS.get(key)
    if hit is not None and hit[0]() is scenario:
        return hit[1]
    local = _Local(scenario, deadline)

    def forget(_ref) -> None:  # the scenario is gone: so is its entry
        _LOCALS.pop(key, None)

    try:
        ref = weakref.ref(scenario, forget)
    except TypeError:  # not weakly referable: not cached
        return local
    _LOCALS[key] = (ref, local)
    return local


def _certify(scenario, controls, *, tol: float = 1e-9, deadline: float | Budget | None = None,
             indexed: bool = True) -> Certificate:
    """:func:`certify`; ``indexed=False`` checks every row's pairs among all
    robots even when most stand still (the reference the index is measured
    and tested against)."""
    _check_arguments(scenario, controls, tol)
    headings = np.asarray(controls.headings, dtype=float).reshape(-1)
    durations = np.asarray(controls.durations, dtype=float).reshape(-1)
    m, n = len(headings), scenario.n_robots
    speeds = np.asarray(controls.speeds, dtype=float).reshape(m, -1) if m else np.zeros((0, n))
    turn_rates = np.asarray(getattr(controls, "turn_rates", None) if getattr(controls, "turn_rates", None)
                            is not None else np.zeros(m), dtype=float).reshape(-1)
    report = _Report()
    if len(durations) != m or speeds.shape[1] != n:
        report.add(f"controls have {m} headings, {len(durations)} durations and speeds of "
                   f"shape {speeds.shape}; the scenario has {n} robots")
        return report.result(np.inf)
    local = _local_of(scenario, deadline)
    report.unit = local.unit
    if local.problem is not None:  # never certify what float64 cannot check
        report.add(f"float64 cannot check this scene: {local.problem}")
        return report.result(np.inf)
    atol = tol * local.extent

    # the whole table at once; rows are spelled out only where something is wrong
    bounds = _speed_bounds(scenario)
    allowed = bounds * (1.0 + tol)
    finite_speeds, too_fast, top = _scan_speeds(speeds, allowed)
    finite = np.isfinite(headings) & np.isfinite(durations) & finite_speeds
    for k in np.flatnonzero(~finite | (durations < 0)):
        if not finite[k]:
            report.add(f"row {k}: heading, duration or a speed is not finite")
        elif durations[k] < 0:
            report.add(f"row {k}: negative duration {durations[k]:.6g}")
    _report_speed_limits(scenario, report, speeds, too_fast, bounds)
    _check_field_limits(scenario, report, headings, durations, turn_rates, tol)
    if report.violations:  # positions are meaningless past a non-finite or negative row
        return report.result(np.inf)
    if not np.isfinite(local.scaled(top)):
        report.add(f"float64 cannot check this scene: speeds up to {top:.3g} are beyond "
                   f"its range in units of the scene's extent {local.raw_extent:.3g}")
        return report.result(np.inf)
    # Every |v| is <= max(allowed) now, so a row moves a robot by at most
    # max(allowed) * duration along each axis (its path length): no coordinate
    # of any row, summed in any order, gets beyond this bound, and below
    # _NO_OVERFLOW nothing can overflow float64, in the scene's units or in
    # its own coordinates (where the plan is read back and drawn).
    with np.errstate(over="ignore", invalid="ignore"):
        bound = 2.0 * (local.reach + float(local.scaled(allowed.max(initial=0.0)))
                       * float(np.sum(durations)))
    no_overflow = bound < _NO_OVERFLOW and local.unscaled(bound) < _NO_OVERFLOW

    index = None
    if (indexed and m > 1 and n >= _INDEXED_FROM and _pairs_checked(local) and no_overflow
            and np.count_nonzero(speeds) * _SPARSE <= m * n):
        index = _ParkedIndex(local, headings, durations, speeds, turn_rates, atol, deadline)
        index = index if index.finite else None
    pos = local.starts.copy()
    rows = range(m)
    if m == 0:  # nobody moves: the start configuration must already be free
        _check_static(scenario, local, report, pos, atol)
    elif no_overflow and not _rows_checked(local, turn_rates):
        # Nothing can touch anything during a row (point robots in a large
        # team, no obstacles, no walls, no turns): only the end positions count.
        with np.errstate(over="ignore", invalid="ignore"):
            pos += local.scaled(_motion_to_end(headings, durations, speeds, deadline))
        if not np.isfinite(pos).all():
            report.add("positions overflow float64")
            return report.result(np.inf)
        rows = range(0)
    table = (headings, durations, speeds, turn_rates)
    pos = _check_rows(scenario, local, report, pos, rows, table, atol, no_overflow, index, deadline)
    if pos is None:  # a row overflowed float64: no verdict on the rest
        return report.result(np.inf)

    err = np.hypot(*(pos - local.goals).T) if n else np.zeros(0)
    goal_error = float(err.max()) if n else 0.0
    bad_i = np.flatnonzero(err > atol + local.rounding)
    for i in bad_i[:report.room(len(bad_i))]:
        report.add(f"{_robot_label(scenario, int(i))} ends {report.length(err[i]):.3g} from its goal")
    return report.result(goal_error)


def _check_rows(scenario, local, report, pos, rows, table, atol, no_overflow, index, deadline):
    """Check ``rows`` of the control table one after another from ``pos``;
    the end positions, or None when a row overflows float64."""
    headings, durations, speeds, turn_rates = table
    # work (planner.budget): a row costs 3 units and one more per 128 robots
    # (an obstacle counts as 32; measured: about 3 ms a row at n = 1000 on
    # this loaded machine); a straight row the index integrated costs what
    # moves in it: a quarter unit and one more per 128 movers (its pairs were
    # tested with the index's)
    row_units = 3 + (len(speeds[0]) if len(speeds) else 0) // 128 + len(scenario.obstacles) // 4
    indexed = 0.0
    for k in rows:
        if index is not None and k > 0 and turn_rates[k] == 0.0:
            indexed += 0.25 + np.count_nonzero(speeds[k]) / 128 + len(scenario.obstacles) // 4
            units, indexed = int(indexed), indexed - int(indexed)
        else:
            units = row_units
        check_deadline(deadline, Stage.CERTIFICATE, units)
        T = float(durations[k])
        if turn_rates[k] != 0.0:
            s = local.scaled(speeds[k])
            pos = _arcs.check_turning_row(local, report, k, pos, s, float(headings[k]),
                                          float(turn_rates[k]), T, atol,
                                          lambda i: _robot_label(scenario, i))
            if local.overflows(pos):
                report.add(f"row {k}: positions overflow float64 (duration {T:.6g})")
                return None
            continue
        u = np.array([np.cos(headings[k]), np.sin(headings[k])])
        if index is not None and k > 0:  # the index integrated the row already
            s, (who, end) = None, index.row_end(k, pos)
        else:
            s = local.scaled(speeds[k])
            end = _row_end(pos, s, float(headings[k]), 0.0, T)
            who = _moving(speeds[k], k)
        if not no_overflow and local.overflows(end):  # the checks below cannot judge it
            report.add(f"row {k}: positions overflow float64 (duration {T:.6g})")
            return None
        _check_robot_pairs(scenario, local, report, k, pos, s, u, T, atol, deadline,
                           index if k > 0 else None)
        _check_disks(scenario, local, report, k, pos, end, atol, who)
        _check_polygons(scenario, local, report, k, pos, end, atol, who)
        if k == 0 or turn_rates[k - 1] != 0.0:  # else the row before checked its end
            _check_workspace(scenario, local, report, k, pos, atol, "start")
        _check_workspace(scenario, local, report, k, end, atol, "end", who)
        pos = end
    return pos


def _check_arguments(scenario, controls, tol) -> None:
    """The certificate's own argument checks (it imports no planning code)."""
    for name in ("starts", "goals", "radii", "obstacles", "workspace", "robots"):
        if not hasattr(scenario, name):
            raise InputError(f"scenario: expected a planner.Scenario, got {type(scenario).__name__}")
    for name in ("headings", "durations", "speeds"):
        if not hasattr(controls, name):
            raise InputError(f"controls: expected planner.Controls (headings, durations, speeds), "
                             f"got {type(controls).__name__}")
    if isinstance(tol, (bool, np.bool_)) or not isinstance(tol, (int, float, np.integer, np.floating)):
        raise InputError(f"tol: expected a number, got {type(tol).__name__}")
    if not (np.isfinite(tol) and 0 <= tol < 1):
        raise InputError(f"tol: must be a finite number in [0, 1), got {float(tol)!r}")


def _check_static(scenario, local, report, pos, atol):
    """The checks of one zero-length row, reported as row 0."""
    zero = np.zeros(len(pos))
    _check_robot_pairs(scenario, local, report, 0, pos, zero, np.array([1.0, 0.0]), 0.0, atol)
    _check_disks(scenario, local, report, 0, pos, pos, atol)
    _check_polygons(scenario, local, report, 0, pos, pos, atol)
    _check_workspace(scenario, local, report, 0, pos, atol, "start")
