"""Roadmap: shortest paths of single robots through the free space.

A lattice of points over the workspace, kept where a disk of the robots'
radius fits, joined to its 8 neighbours where the straight segment keeps the
disk clear of every obstacle and wall; each robot's start and goal are
joined to the lattice points around them. Shortest paths are Dijkstra
searches on this graph (:mod:`scipy.sparse.csgraph`), then shortened by
string pulling: from each path point, jump to the farthest later point the
straight segment to which is clear.

Why a lattice and not a visibility graph: building a visibility graph of
the inflated obstacles costs O(V^2) segment tests for V vertices (V is in
the hundreds on a 32 x 32 map with 10% blocked cells and grows with the
map), while the lattice costs O(cells) and its paths, once string-pulled,
are within a few percent of the shortest (measured in
``benchmarks/bench_maps.py``). On a grid map (polygon vertices on a
common grid of side c), the lattice has spacing c / 2 and includes every
cell centre, where generated robots start and stop.

Parked robots (disks at fixed points) can be added to the obstacles of a
query: :class:`Roadmap` keeps, for every edge, the start and goal points
that block it, so blocking a set of points is one vectorized update of the
edge weights, not a rebuild.

The clearance tests here are plain segment-distance predicates (shapely
STRtree); the certificate re-checks every plan independently.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

from .._arrays import read_only
from .._geometry import point_segment_distance as _point_segment_distance
from ..deadline import Stage, check_deadline
from ..problem.scenario import DiskObstacle, Scenario
from .waypoints import _sampling_box as _scene_box  # the same box the waypoint fallback samples

__all__ = ["Roadmap", "Path", "lattice_spacing"]

#: Clearance kept beyond touching, relative to the scene scale, so a path
#: does not depend on the certificate accepting contact up to rounding.
MARGIN = 1e-7

#: Largest lattice (points) before the spacing grows.
MAX_NODES = 60_000

#: Lattice points per workspace side when the scene is not a grid map.
DEFAULT_RESOLUTION = 64

#: Passes of corner pulling after string pulling.
TIGHTEN_PASSES = 0

#: Weight of a zero-length edge (csgraph drops explicit zeros).
_TINY = 1e-12

#: Parked points per STRtree query between deadline checks.
_BLOCKER_CHUNK = 1024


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
    polys = scenario.polygon_obstacles
    if not polys:
        return None
    v = np.concatenate([p.vertices for p in polys]) - lo
    edges = np.concatenate([np.abs(np.roll(p.vertices, -1, axis=0) - p.vertices).ravel() for p in polys])
    tol = 1e-9 * scenario.scale
    edges = edges[edges > tol]
    if not len(edges):
        return None
    c = float(edges.min())
    q = v / c
    if np.max(np.abs(q - np.round(q))) > 1e-6:
        return None
    return c


def lattice_spacing(scenario: Scenario) -> tuple[float, float]:
    """Spacing h of the lattice and the offset of its first point from the
    scene box's lower-left corner.

    Grid maps of cell c: h = c / 2 (offset 0: cell centres and corners),
    or h = c (offset c / 2: centres only) on maps too large for c / 2.
    Other scenes: ``DEFAULT_RESOLUTION`` points per side. Never more than
    ``MAX_NODES`` points.

    Examples
    --------
    >>> from planner import Scenario, Workspace, PolygonObstacle
    >>> sc = Scenario.from_arrays([[0.5, 0.5]], [[3.5, 0.5]], 0.3, workspace=Workspace(0, 0, 4, 2),
    ...                           obstacles=[PolygonObstacle([[1, 1], [2, 1], [2, 2], [1, 2]])])
    >>> lattice_spacing(sc)
    (0.5, 0.0)
    """
    lo, hi = _scene_box(scenario)
    area = float(np.prod(hi - lo))
    floor = float(np.sqrt(area / MAX_NODES))
    c = _grid_cell(scenario, lo)
    if c is not None:
        if c / 2 >= floor:
            return c / 2, 0.0
        if c >= floor:
            return c, c / 2
    h = max(float(np.max(hi - lo)) / DEFAULT_RESOLUTION, floor)
    return h, 0.0


class _Obstacles:
    """Static obstacles and walls: which segments keep a disk of radius r clear."""

    def __init__(self, scenario: Scenario):
        geoms, ext = [], []
        for o in scenario.obstacles:
            if isinstance(o, DiskObstacle):
                geoms.append(shapely.Point(o.center))
                ext.append(o.radius)
            else:
                geoms.append(shapely.Polygon(o.vertices))
                ext.append(0.0)
        self.geoms = np.array(geoms, dtype=object)
        self.ext = np.array(ext, dtype=float)
        self.tree = shapely.STRtree(self.geoms) if geoms else None
        self.workspace = scenario.workspace

    def clear(self, a: np.ndarray, b: np.ndarray, r, margin: float) -> np.ndarray:
        """Bool (k,): segment a_k b_k keeps a disk of radius r (scalar or (k,))
        clear by ``margin``."""
        a = np.asarray(a, float).reshape(-1, 2)
        b = np.asarray(b, float).reshape(-1, 2)
        r = np.broadcast_to(np.asarray(r, float), (len(a),))
        ok = np.ones(len(a), bool)
        ws = self.workspace
        if ws is not None:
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


#: Segments tested against the obstacles at once while building (a deadline
#: check between chunks).
_CLEAR_CHUNK = 8192


class Roadmap:
    """A lattice roadmap of ``scenario`` for disks of the largest robot radius.

    Robots of different radii share it (built for the largest), so a small
    robot may miss a passage only it could take; every path is still exact
    for its own robot (the clearance tests use its radius after string
    pulling, and the certificate re-checks).

    Examples
    --------
    >>> from planner import Scenario, Workspace, PolygonObstacle
    >>> wall = PolygonObstacle([[1, 0], [2, 0], [2, 2], [1, 2]])
    >>> sc = Scenario.from_arrays([[0.5, 0.5]], [[2.5, 0.5]], 0.3, workspace=Workspace(0, 0, 3, 3),
    ...                           obstacles=[wall])
    >>> rm = Roadmap(sc)
    >>> path = rm.shortest_path(0)
    >>> round(path.length, 2), len(path.points)   # around the wall (the taut path: about 4.9)
    (5.41, 6)
    """

    def __init__(self, scenario: Scenario, *, deadline: float | None = None):
        self.scenario = scenario
        self.deadline = deadline
        n = scenario.n_robots
        self.radius = float(scenario.radii.max(initial=0.0))
        self.margin = MARGIN * scenario.scale
        self.obstacles = _Obstacles(scenario)
        lo, hi = _scene_box(scenario)
        h, off = lattice_spacing(scenario)
        self.spacing = h
        xs = np.arange(lo[0] + off, hi[0] + 0.5 * h, h)
        ys = np.arange(lo[1] + off, hi[1] + 0.5 * h, h)
        gx, gy = np.meshgrid(xs, ys, indexing="ij")  # node (i, j) -> i * len(ys) + j
        pts = np.stack([gx.ravel(), gy.ravel()], axis=1)
        r = self.radius
        valid = self.obstacles.clear(pts, pts, r, self.margin)
        index = np.full(len(pts), -1)
        index[valid] = np.arange(int(valid.sum()))
        self.nodes = read_only(pts[valid])
        shape = gx.shape
        us, vs = [], []
        for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
            i0, i1 = max(0, -di), shape[0] - max(0, di)
            j0, j1 = max(0, -dj), shape[1] - max(0, dj)
            a = (np.arange(i0, i1)[:, None] * shape[1] + np.arange(j0, j1)[None, :]).ravel()
            b = a + di * shape[1] + dj
            keep = valid[a] & valid[b]
            us.append(index[a[keep]])
            vs.append(index[b[keep]])
        u, v = np.concatenate(us), np.concatenate(vs)
        check_deadline(deadline, Stage.ROADMAP)
        ok = self._clear(self.nodes[u], self.nodes[v], r, deadline)
        u, v = u[ok], v[ok]
        m = len(self.nodes)
        # Terminals: node m + 2i is robot i's start, m + 2i + 1 its goal;
        # starts only leave, goals are only entered, so no path passes through them.
        self.terminals = np.empty((2 * n, 2))
        self.terminals[0::2], self.terminals[1::2] = scenario.starts, scenario.goals
        self._grid = (np.array([xs[0], ys[0]]), gx.shape, index)
        check_deadline(deadline, Stage.ROADMAP)
        tu, tv = self._attach(m, deadline)
        src = np.concatenate([u, v, tu])
        dst = np.concatenate([v, u, tv])
        pos = np.concatenate([self.nodes, self.terminals])
        w = np.maximum(np.hypot(*(pos[src] - pos[dst]).T), _TINY)
        self._pos = pos
        self._src, self._dst, self._w = src, dst, w
        order = np.lexsort((dst, src))
        self._src, self._dst, self._w = src[order], dst[order], w[order]
        from scipy.sparse import csr_matrix

        self.graph = csr_matrix((self._w.copy(), (self._src, self._dst)), shape=(len(pos), len(pos)))
        if not np.array_equal(self.graph.indices, self._dst):  # data[k] must be edge k
            raise RuntimeError("roadmap: unexpected CSR layout")
        self._blockers = None

    # ------------------------------------------------------------------ build
    def _attach(self, m: int, deadline):
        """Edges from each start terminal to the lattice points around it
        (within two spacings), and from those around each goal to the goal
        terminal."""
        first, shape, index = self._grid
        h = self.spacing
        cell = np.round((self.terminals - first) / h).astype(int)  # nearest lattice point
        d = np.arange(-2, 3)
        di, dj = np.meshgrid(d, d, indexing="ij")
        ci = cell[:, None, 0] + di.ravel()[None, :]
        cj = cell[:, None, 1] + dj.ravel()[None, :]
        inside = (ci >= 0) & (ci < shape[0]) & (cj >= 0) & (cj < shape[1])
        flat = np.where(inside, np.clip(ci, 0, shape[0] - 1) * shape[1] + np.clip(cj, 0, shape[1] - 1), 0)
        lat = np.where(inside, index[flat], -1)
        t, col = np.nonzero(lat >= 0)
        lat = lat[t, col]
        near = np.hypot(*(self.terminals[t] - self.nodes[lat]).T) <= 2.0 * h * (1 + 1e-9)
        t, lat = t[near], lat[near]
        ok = self._clear(self.terminals[t], self.nodes[lat], self.radius_of(t // 2), deadline)
        t, lat = t[ok], lat[ok]
        is_start = t % 2 == 0
        tu = np.where(is_start, m + t, lat)
        tv = np.where(is_start, lat, m + t)
        return tu, tv

    def _clear(self, a, b, r, deadline) -> np.ndarray:
        """``obstacles.clear`` on many segments, a chunk at a time (the
        deadline checked between chunks)."""
        r = np.broadcast_to(np.asarray(r, float), (len(a),))
        out = np.empty(len(a), bool)
        for lo in range(0, len(a), _CLEAR_CHUNK):
            check_deadline(deadline, Stage.ROADMAP)
            hi = lo + _CLEAR_CHUNK
            out[lo:hi] = self.obstacles.clear(a[lo:hi], b[lo:hi], r[lo:hi], self.margin)
        return out

    def radius_of(self, robots) -> np.ndarray:
        return np.asarray(self.scenario.radii)[robots]

    # -------------------------------------------------------------- blocking
    def _build_blockers(self):
        """For every start / goal point p (index 2i / 2i + 1), the edges a
        robot of the largest radius cannot use while a robot is parked at p.
        Built on the first search that needs it (straight paths need none),
        in chunks of points between deadline checks (DeadlineExceeded)."""
        pts = shapely.points(self.terminals)
        segs = shapely.linestrings(np.stack([self._pos[self._src], self._pos[self._dst]], axis=1))
        tree = shapely.STRtree(segs)
        radii = np.repeat(self.scenario.radii, 2)
        reach = self.radius + float(radii.max(initial=0.0)) + self.margin
        found_p, found_e = [], []
        for lo in range(0, len(pts), _BLOCKER_CHUNK):
            check_deadline(self.deadline, Stage.ROADMAP)
            pi, ei = tree.query(pts[lo:lo + _BLOCKER_CHUNK], predicate="dwithin", distance=reach)
            pi = pi + lo
            d = shapely.distance(pts[pi], segs[ei])
            keep = d < self.radius + radii[pi] + self.margin
            found_p.append(pi[keep])
            found_e.append(ei[keep])
        none = np.zeros(0, dtype=int)
        self._blockers = (np.concatenate([none, *found_p]), np.concatenate([none, *found_e]))

    def _block(self, parked) -> None:
        """Edge weights with the edges near the ``parked`` points removed (inf)."""
        if not len(parked):
            self.graph.data[:] = self._w
            return
        if self._blockers is None:
            self._build_blockers()
        pi, ei = self._blockers
        active = np.zeros(len(self.terminals), bool)
        active[np.asarray(parked, int)] = True
        data = self._w.copy()
        data[ei[active[pi]]] = np.inf
        self.graph.data[:] = data

    # ---------------------------------------------------------------- queries
    def shortest_path(self, robot: int, *, parked=None, limit: float | None = None) -> Path | None:
        """Shortest roadmap path of ``robot`` from its start to its goal,
        string-pulled, avoiding robots parked at ``parked`` (indices of
        start / goal points: 2j for robot j's start, 2j + 1 for its goal;
        robot ``robot``'s own points are ignored). ``None`` when there is no
        path."""
        from scipy.sparse.csgraph import dijkstra

        m = len(self.nodes)
        s, g = m + 2 * robot, m + 2 * robot + 1
        a, b = self._pos[s], self._pos[g]
        if np.array_equal(a, b):
            return Path(a[None], 0.0)
        if self._segments_clear(a[None], b[None], robot, parked)[0]:
            return Path(np.stack([a, b]), float(np.hypot(*(b - a))))
        own = np.asarray([] if parked is None else parked, int)
        self._block(own[own // 2 != robot])
        kw = {} if limit is None else {"limit": limit}
        dist, pred = dijkstra(self.graph, directed=True, indices=s, return_predecessors=True, **kw)
        if not np.isfinite(dist[g]):
            return None
        chain = [g]
        while chain[-1] != s:
            chain.append(int(pred[chain[-1]]))
        pts = self._pos[np.array(chain[::-1])]
        return self._pull(pts, robot, parked)

    def _segments_clear(self, a, b, robot, parked) -> np.ndarray:
        r = float(self.scenario.radii[robot])
        ok = self.obstacles.clear(a, b, r, self.margin)
        if parked is None or not len(parked) or not ok.any():
            return ok
        parked = np.asarray(parked, int)
        parked = parked[parked // 2 != robot]
        if not len(parked):
            return ok
        c = self.terminals[parked]
        rad = self.scenario.radii[parked // 2]
        idx = np.flatnonzero(ok)
        for lo in range(0, len(idx), 256):  # bounded memory: (segments, parked) blocks
            sel = idx[lo:lo + 256]
            d = _point_segment_distance(c[None, :, :], a[sel, None, :], b[sel, None, :])
            ok[sel] &= np.all(d >= r + rad[None, :] + self.margin, axis=1)
        return ok

    def _pull(self, pts: np.ndarray, robot: int, parked) -> Path:
        """String pulling, then corner pulling (:meth:`_tighten`)."""
        out = self._pull_once(pts, robot, parked)
        if len(out) > 2 and TIGHTEN_PASSES:  # corners to wrap around obstacles: subdivide, tighten, pull
            out = self._tighten(_subdivide(out, 0.5 * self.spacing), robot, parked)
            out = self._pull_once(out, robot, parked)
        return Path(out, float(np.hypot(*np.diff(out, axis=0).T).sum()))

    def _pull_once(self, pts: np.ndarray, robot: int, parked) -> np.ndarray:
        """String pulling: from each point, jump to the farthest later point in sight."""
        keep = [0]
        i, last = 0, len(pts) - 1
        while i < last:
            cand = np.arange(last, i + 1, -1)
            if len(cand):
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

    def _tighten(self, pts: np.ndarray, robot: int, parked, passes: int | None = None) -> np.ndarray:
        """Pull the corners of a polyline towards the chords of their
        neighbours while both segments around each stay clear: the lattice's
        8 directions give way to the taut path around the obstacles."""
        passes = TIGHTEN_PASSES if passes is None else passes
        pts = pts.copy()
        length = np.hypot(*np.diff(pts, axis=0).T).sum()
        for _ in range(passes):
            moved = False
            for parity in (1, 0):
                k = np.arange(1, len(pts) - 1)
                k = k[k % 2 == parity]
                for t in (1.0, 0.5, 0.25, 0.125, 0.0625):
                    if not len(k):
                        break
                    mid = 0.5 * (pts[k - 1] + pts[k + 1])
                    cand = pts[k] + t * (mid - pts[k])
                    ok = self._segments_clear(np.concatenate([pts[k - 1], cand]),
                                              np.concatenate([cand, pts[k + 1]]), robot, parked)
                    ok = ok[:len(k)] & ok[len(k):]
                    pts[k[ok]] = cand[ok]
                    moved |= bool(ok.any())
                    k = k[~ok]
            before, length = length, np.hypot(*np.diff(pts, axis=0).T).sum()
            if not moved or before - length < 1e-4 * before:
                break
        step = np.hypot(*np.diff(pts, axis=0).T)
        return pts[np.concatenate([[True], step > 1e-12 * self.scenario.scale])] if len(pts) > 2 else pts


def _subdivide(pts: np.ndarray, longest: float) -> np.ndarray:
    """The polyline with points added so no segment is longer than ``longest``."""
    out = [pts[:1]]
    for a, b in zip(pts[:-1], pts[1:]):
        k = max(1, int(np.ceil(np.hypot(*(b - a)) / longest)))
        out.append(a + (b - a) * (np.arange(1, k + 1) / k)[:, None])
    return np.concatenate(out)

