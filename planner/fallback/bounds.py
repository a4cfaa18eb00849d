"""Bounds: how fast can any plan be?

Two lower bounds on the duration of every collision-free plan:

* perim(conv{+-z_i}) / 4, the obstacle-free optimum (obstacles only slow
  robots down);
* L_i, robot i's shortest collision-free path length on its own: at
  |v_i| <= 1 it needs at least L_i seconds, whatever the others do.

:func:`path_lower_bounds` computes each L_i exactly for a *relaxed* free
space that contains the true one, so the result can only be lower than the
true shortest path: every obstacle is inflated by the robot's radius with
round joins approximated by inscribed polygons (their chords lie inside the
true inflated obstacle), and the walls are left out. In a polygonal free
space the shortest path bends only at obstacle vertices, so an A* search
over the visibility graph, with edges tested lazily for the nodes it
expands and vertices outside the ellipse |s - v| + |v - g| <= an upper
bound (the roadmap path) discarded, is exact.
"""

from __future__ import annotations

import heapq

import numpy as np
import shapely

from ..problem.scenario import DiskObstacle, Scenario
from ..budget import Budget
from ..deadline import over, past

__all__ = ["path_lower_bounds", "RelaxedSpace"]

#: Segments per quarter circle of the inscribed round joins.
QUAD_SEGS = 2
#: Segments tested for visibility per pass of a path search step (the clock is read between).
VISIBLE_PER_PASS = 256

#: Segment-obstacle pairs of a visibility test that make a unit of work.
PAIRS_PER_UNIT = 16


class RelaxedSpace:
    """The obstacles inflated by ``radius`` (inscribed polygons), as a
    point-robot free space. ``vertices`` (V, 2) are its corners."""

    def __init__(self, scenario: Scenario, radius: float, region=None):
        geoms = _inflated(scenario, radius, region)
        self.parts = np.array([], dtype=object)
        self.vertices = np.zeros((0, 2))
        self.tree = None
        if len(geoms):
            union = shapely.union_all(geoms)
            self.parts = np.array([g for g in shapely.get_parts(union) if g.area > 0], dtype=object)
            rings = [np.asarray(r.coords)[:-1] for p in self.parts
                     for r in [p.exterior, *p.interiors]]
            self.vertices = np.unique(np.concatenate(rings), axis=0) if rings else np.zeros((0, 2))
            self.tree = shapely.STRtree(self.parts)

    def inside(self, points) -> np.ndarray:
        """Bool: the point lies in the interior of a relaxed obstacle."""
        pts = shapely.points(np.asarray(points, float).reshape(-1, 2))
        out = np.zeros(len(pts), bool)
        if self.tree is None:
            return out
        pi, gi = self.tree.query(pts, predicate="intersects")
        hit = shapely.relate_pattern(pts[pi], self.parts[gi], "0********")
        out[pi[hit]] = True
        return out

    def visible(self, p: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """Bool (k,): the segment p -> targets[k] misses every obstacle interior."""
        return self._visible(p, targets)[0]

    def _visible(self, p: np.ndarray, targets: np.ndarray) -> tuple[np.ndarray, int]:
        """:meth:`visible`, and how many segment-obstacle pairs it tested (the work)."""
        ok = np.ones(len(targets), bool)
        if self.tree is None or not len(targets):
            return ok, 0
        segs = shapely.linestrings(np.stack([np.broadcast_to(p, targets.shape), targets], axis=1))
        si, gi = self.tree.query(segs, predicate="intersects")
        if len(si):
            hit = shapely.relate_pattern(segs[si], self.parts[gi], "T********")
            ok[si[hit]] = False
        return ok, len(si)

    def shortest(self, s: np.ndarray, g: np.ndarray, upper: float,
                 deadline: float | Budget | None) -> float | None:
        """Exact shortest path length from s to g in this free space, or None
        (s or g inside an obstacle, no path shorter than ``upper``, or the
        deadline)."""
        s, g = np.asarray(s, float), np.asarray(g, float)
        direct = float(np.hypot(*(g - s)))
        if self.inside(np.stack([s, g])).any():
            return None
        if self.visible(s, g[None])[0]:
            return direct
        v = self.vertices
        keep = np.hypot(*(v - s).T) + np.hypot(*(v - g).T) <= upper * (1 + 1e-9) + 1e-12 \
            if np.isfinite(upper) else np.ones(len(v), bool)
        pts = np.concatenate([[s], v[keep], [g]])
        goal = len(pts) - 1
        h = np.hypot(*(pts - g).T)
        best = np.full(len(pts), np.inf)
        best[0] = 0.0
        closed = np.zeros(len(pts), bool)
        heap = [(h[0], 0)]
        tested = 0
        while heap:
            if over(deadline):
                return None
            f, u = heapq.heappop(heap)
            if closed[u]:
                continue
            if u == goal:
                return float(best[u])
            closed[u] = True
            cand = np.flatnonzero(~closed)
            d = best[u] + np.hypot(*(pts[cand] - pts[u]).T)
            better = d < best[cand]
            cand, d = cand[better], d[better]
            seen = np.zeros(len(cand), bool)
            for k in range(0, len(cand), VISIBLE_PER_PASS):
                if k and past(deadline):
                    return None
                seen[k:k + VISIBLE_PER_PASS], pairs = self._visible(pts[u], pts[cand[k:k + VISIBLE_PER_PASS]])
                # a unit of work per PAIRS_PER_UNIT pairs tested (a map's
                # visibility passes test hundreds: 0.1 ms each here)
                tested += pairs
                if tested >= PAIRS_PER_UNIT and over(deadline, tested // PAIRS_PER_UNIT):
                    return None
                tested %= PAIRS_PER_UNIT
            for w, dw in zip(cand[seen], d[seen]):
                best[w] = dw
                heapq.heappush(heap, (dw + h[w], int(w)))
        return None


def _inflated(scenario: Scenario, radius: float, region=None) -> np.ndarray:
    """The obstacles inflated by ``radius`` (inscribed round joins), all made
    at once; with ``region`` (centre (2,), reach), only those that come
    within ``reach`` of the centre (their bounding boxes do): leaving
    obstacles out only relaxes the free space further."""
    ids, sizes, flat = scenario.polygon_stack  # made once (a map has tens of thousands)
    disks = [o for o in scenario.obstacles if isinstance(o, DiskObstacle)] \
        if len(ids) < len(scenario.obstacles) else []
    centres = np.array([o.center for o in disks], dtype=np.float64).reshape(-1, 2)
    radii = np.array([o.radius for o in disks], dtype=np.float64)
    keep_disks = np.ones(len(disks), bool)
    keep_polys = np.ones(len(ids), bool)
    if region is not None and len(flat):
        centre, reach = np.asarray(region[0], float), float(region[1]) + radius
        starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        lo, hi = np.minimum.reduceat(flat, starts), np.maximum.reduceat(flat, starts)
        keep_polys = np.hypot(*np.maximum(np.maximum(lo - centre, centre - hi), 0.0).T) <= reach
    if region is not None and len(disks):
        keep_disks = np.hypot(*(centres - region[0]).T) - radii <= float(region[1]) + float(radius)
    geoms = [shapely.buffer(shapely.points(centres[keep_disks]), radii[keep_disks] + radius,
                            quad_segs=QUAD_SEGS)]
    if keep_polys.any():  # only the polygons kept are made
        kept = sizes[keep_polys]
        rings = shapely.linearrings(flat[np.repeat(keep_polys, sizes)],
                                    indices=np.repeat(np.arange(len(kept)), kept))
        made = shapely.polygons(rings)
        geoms.append(shapely.buffer(made, radius, quad_segs=QUAD_SEGS) if radius > 0 else made)
    return np.concatenate(geoms)


#: With more obstacles than this, each robot's relaxed space holds only the
#: obstacles within half its known path length of its start and goal's
#: midpoint (a path that long stays that near it): a map's tens of
#: thousands of cells are not merged for every robot radius.
LOCAL_FROM = 500


def path_lower_bounds(scenario: Scenario, upper, *, deadline: float | Budget | None, robots=None,
                      max_speeds=None) -> np.ndarray:
    """Lower bounds on each robot's shortest collision-free path length.

    Parameters
    ----------
    scenario : Scenario
    upper : (n,) array
        Lengths of known collision-free paths (e.g. the roadmap's), used to
        prune the search; ``inf`` where unknown.
    deadline : float or Budget or None
        ``time.perf_counter()`` value or :class:`planner.budget.Budget`;
        robots not reached by then keep |z_i|.
    robots : sequence of int, optional
        Robots to compute, in this order (default: by decreasing
        ``upper / max_speeds``, stopping once no remaining robot can raise
        the maximum of L_i / b_i, the time robot i needs alone).
    max_speeds : (n,) array, optional
        The robots' top speeds b_i, default 1: they only order and prune the
        search; the result is still in lengths.

    Returns
    -------
    (n,) array
        L_i >= |z_i| for the robots computed, |z_i| for the rest.

    Examples
    --------
    >>> import time
    >>> from planner import Scenario, PolygonObstacle
    >>> wall = PolygonObstacle([[1, -1], [2, -1], [2, 1], [1, 1]])
    >>> sc = Scenario.from_arrays([[0, 0]], [[3, 0]], 0.0, obstacles=[wall])
    >>> lb = path_lower_bounds(sc, [np.inf], deadline=time.perf_counter() + 5)
    >>> round(float(lb[0]), 4), round(2 * float(np.hypot(1, 1)) + 1, 4)   # over the wall corners
    (3.8284, 3.8284)
    """
    n = scenario.n_robots
    z = np.hypot(*np.asarray(scenario.displacements).reshape(-1, 2).T)
    out = z.copy()
    upper = np.broadcast_to(np.asarray(upper, float), (n,))
    if not scenario.obstacles:
        return out
    prune = robots is None
    rate = 1.0 / np.broadcast_to(np.asarray(1.0 if max_speeds is None else max_speeds, float), (n,))
    if robots is None:
        robots = np.argsort(-np.where(np.isfinite(upper), upper, z) * rate, kind="stable")
    spaces: dict[float, RelaxedSpace] = {}
    for i in robots:
        if over(deadline):
            break
        if prune and np.isfinite(upper[i]) and upper[i] * rate[i] <= (out * rate).max():
            break  # L_i / b_i <= upper_i / b_i cannot raise the maximum
        r = float(scenario.radii[i])
        bound = float(upper[i])
        if len(scenario.obstacles) > LOCAL_FROM and np.isfinite(bound):
            mid = 0.5 * (np.asarray(scenario.starts[i], float) + np.asarray(scenario.goals[i], float))
            space = RelaxedSpace(scenario, r, (mid, 0.5 * bound * (1 + 1e-9)))
        else:
            space = spaces[r] = spaces[r] if r in spaces else RelaxedSpace(scenario, r)
        L = space.shortest(scenario.starts[i], scenario.goals[i], bound, deadline)
        if L is not None:
            out[i] = max(out[i], min(L, bound))
    return out
