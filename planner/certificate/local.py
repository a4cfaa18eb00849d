"""The scene in the certificate's own frame and units (:class:`_Local`):
its reference point, its unit (a power of two), the obstacles placed and
indexed once per scenario object (:func:`_local_of`)."""

from __future__ import annotations

import weakref

import numpy as np
import shapely

from ..deadline import Stage, check_deadline  # a clock, no planning code

#: Above this many robot-disk pairs in a row, only the disks within a
#: segment's reach are checked (found with a k-d tree of their centres); up
#: to it, all pairs.
_DISK_PAIRS_DENSE = 4096


#: Above this many polygons, those out of every segment's reach are skipped
#: (found with a shapely STRtree).
_POLYGONS_UNINDEXED = 8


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
