"""Scene geometry shared by the planning modules (not by the certificate,
which keeps its own): the box they sample and grid, and which segments keep
a disk clear of the static obstacles and walls."""

from __future__ import annotations

import numpy as np
import shapely

from ._geometry import rings
from .budget import Budget, Stage, check_deadline
from .problem.scenario import DiskObstacle, PolygonObstacle, Scenario

__all__ = ["MARGIN", "JoinedObstacles", "Obstacles", "scene_box"]

#: Extra clearance of every sufficient test (waves, repetitions), relative
#: to the scene's extent, so that float rounding of the controls never turns
#: a touch into an overlap.
MARGIN = 1e-7


#: Polygons made per vectorized call (the clock is read between: about 10 ms each here).
POLYGONS_PER_PASS = 2048


def _polygons(vertices: np.ndarray, sizes: np.ndarray, deadline, stage: Stage) -> np.ndarray:
    """shapely polygons of stacked ``vertices``, ``sizes`` each, made
    :data:`POLYGONS_PER_PASS` at a time with the clock read between passes
    (no work counted: a map's tens of thousands)."""
    out = np.empty(len(sizes), dtype=object)
    ends = np.cumsum(sizes)
    for first in range(0, len(sizes), POLYGONS_PER_PASS):
        last = min(first + POLYGONS_PER_PASS, len(sizes))
        check_deadline(deadline, stage, 0)
        lo = int(ends[first - 1]) if first else 0
        ring = shapely.linearrings(vertices[lo:int(ends[last - 1])],
                                   indices=np.repeat(np.arange(last - first), sizes[first:last]))
        out[first:last] = shapely.polygons(ring)
    return out


def scene_box(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) corners of the box planning samples and grids: the walls, or
    the starts, goals and obstacles padded by a quarter of their extent plus
    the largest radius."""
    if scenario.workspace is not None:
        w = scenario.workspace
        return np.array([w.xmin, w.ymin]), np.array([w.xmax, w.ymax])
    parts = [scenario.starts, scenario.goals]
    for o in scenario.obstacles:
        parts.append(np.atleast_2d(o.vertices if isinstance(o, PolygonObstacle) else o.center))
    pts = np.concatenate(parts)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.25 * max(float(np.max(hi - lo)), 1e-9) + float(scenario.radii.max(initial=0.0))
    return lo - pad, hi + pad


class Obstacles:
    """Static obstacles (all of ``scenario``'s, or ``obstacles``) and walls:
    which segments keep a disk of radius r clear."""

    def __init__(self, scenario: Scenario, obstacles=None, *, deadline: "float | Budget | None" = None,
                 stage: Stage = Stage.ROADMAP):
        """``deadline`` is read (for ``stage``) between the passes that make
        the polygons."""
        obstacles = scenario.obstacles if obstacles is None else obstacles
        disk = np.array([isinstance(o, DiskObstacle) for o in obstacles], bool)
        geoms = np.empty(len(obstacles), dtype=object)
        self.ext = np.zeros(len(obstacles))
        for k in np.flatnonzero(disk):
            geoms[k] = shapely.Point(obstacles[k].center)
            self.ext[k] = obstacles[k].radius
        polys = np.flatnonzero(~disk)
        if len(polys):  # thousands on a map: one vectorized construction
            if obstacles is scenario.obstacles:  # stacked once per scenario
                _, sizes, v = scenario.polygon_stack
            else:
                v, _, _, sizes = rings([obstacles[k].vertices for k in polys])
            geoms[polys] = _polygons(v, sizes, deadline, stage)
        check_deadline(deadline, stage, 0)
        self.geoms = geoms
        self.tree = shapely.STRtree(self.geoms) if len(geoms) else None
        self.workspace = scenario.workspace

    def clear(self, a: np.ndarray, b: np.ndarray, r, margin: float, *, walls: bool = True) -> np.ndarray:
        """Bool (k,): segment a_k b_k keeps a disk of radius r (scalar or (k,))
        clear by ``margin`` (of the walls too unless ``walls`` is False)."""
        a = np.asarray(a, float).reshape(-1, 2)
        b = np.asarray(b, float).reshape(-1, 2)
        r = np.broadcast_to(np.asarray(r, float), (len(a),))
        ok = np.ones(len(a), bool)
        ws = self.workspace
        if ws is not None and walls:
            for p in (a, b):  # the walls' inside is convex: the end points decide
                ok &= ((p[:, 0] - r >= ws.xmin + margin) & (p[:, 0] + r <= ws.xmax - margin)
                       & (p[:, 1] - r >= ws.ymin + margin) & (p[:, 1] + r <= ws.ymax - margin))
        if self.tree is None or not ok.any():
            return ok
        idx = np.flatnonzero(ok)
        segs = shapely.linestrings(np.stack([a[idx], b[idx]], axis=1))
        reach = float(r.max(initial=0.0)) + margin + float(self.ext.max())
        si, gi = self.tree.query(segs, predicate="dwithin", distance=reach)
        if len(si):
            d = shapely.distance(segs[si], self.geoms[gi]) - self.ext[gi]
            hit = si[d < r[idx[si]] + margin]
            ok[idx[hit]] = False
        return ok


class JoinedObstacles:
    """Two sets of :class:`Obstacles` as one (the scene's, made once, and
    disks that change: robots standing still): a segment is clear when it is
    clear of both (the walls are the first set's)."""

    def __init__(self, first: Obstacles, second: Obstacles):
        self.first, self.second = first, second

    def clear(self, a: np.ndarray, b: np.ndarray, r, margin: float, *, walls: bool = True) -> np.ndarray:
        """:meth:`Obstacles.clear` of both sets."""
        return (self.first.clear(a, b, r, margin, walls=walls)
                & self.second.clear(a, b, r, margin, walls=False))
