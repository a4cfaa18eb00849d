"""Scene geometry shared by the planning modules (not by the certificate,
which keeps its own): the box they sample and grid, and which segments keep
a disk clear of the static obstacles and walls."""

from __future__ import annotations

import numpy as np
import shapely

from ._geometry import rings
from .problem.scenario import DiskObstacle, PolygonObstacle, Scenario

__all__ = ["MARGIN", "Obstacles", "scene_box"]

#: Extra clearance of every sufficient test (waves, repetitions), relative
#: to the scene's extent, so that float rounding of the controls never turns
#: a touch into an overlap.
MARGIN = 1e-7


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

    def __init__(self, scenario: Scenario, obstacles=None):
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
            geoms[polys] = shapely.polygons(shapely.linearrings(v, indices=np.repeat(np.arange(len(polys)), sizes)))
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
