"""Lazy lattices: the free space of one robot radius as a graph, built only
where a search looks.

A lattice is a regular grid of points (spacing h) joined to its 8
neighbours; a point is a node when a disk of the radius placed there keeps
clear of every obstacle and wall, an edge when the segment does. Nodes and
edges are computed a tile (``TILE`` x ``TILE`` points) at a time, the first
time a search expands a point of the tile, so the cost grows with what the
search touches, not with the map.

On a grid map (blocked cells become polygons, :mod:`planner.problem.maps`)
the lattice is the cell centres and the tests are exact stencils on the
raster of blocked cells (:class:`Raster`): a point or segment is clear iff
no blocked cell lies within the radius of it, and which cells those are
depends only on the radius (:func:`stencils`). For a robot of radius below
half a cell this graph is complete: two free cells are joined in it exactly
when the free space joins them (a path leaving a cell crosses an edge
between two free cells, or a corner of four). Other obstacles (disks, other
polygons, or all of them in scenes without a map) are tested with shapely
near where they are.

:func:`astar` searches a lattice from a few seed nodes to a goal point;
robots parked at points block the nodes and edges near them
(:meth:`Lattice.parked_blocks`).
"""

from __future__ import annotations

import heapq
import math
from functools import lru_cache

import numpy as np
import shapely

from .._geometry import point_segment_distance, rings, stacked_rings
from ..deadline import Stage, check_deadline

__all__ = ["Raster", "Lattice", "astar", "stencils", "rasterize", "rings", "stacked_rings", "DIRS"]

#: The 8 directions, counter-clockwise from +x; direction d and (d + 4) % 8 are opposite.
DIRS = ((1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1))

#: Lattice points per tile side.
TILE = 32

#: For each byte of edge flags, the directions whose bit is set.
_SET_BITS = tuple(tuple(d for d in range(8) if b >> d & 1) for b in range(256))

#: Decimals (in lattice spacings) the search keeps of the terminals' positions.
_ROUND = 7

#: Half the diagonal of a unit square (a bit more: a safe prefilter).
_HALF_DIAGONAL = 0.5 * math.sqrt(2) * (1 + 1e-9)

#: Expansions between deadline checks.
_CHECK_EVERY = 1024


def rasterize(polygons, lo: np.ndarray, c: float, shape: tuple[int, int], ringed=None) -> np.ndarray:
    """The cells (i, j) (x = lo_x + c i, y = lo_y + c j) inside any of the
    rectilinear ``polygons`` whose vertices lie on the grid: a winding number
    summed from the vertical edges, O(vertices + cells).

    Examples
    --------
    >>> sq = np.array([[1, 1], [3, 1], [3, 2], [1, 2]], float)
    >>> rasterize([sq], np.zeros(2), 1.0, (4, 3)).astype(int).T[::-1].tolist()   # rows, top first
    [[0, 0, 0, 0], [0, 1, 1, 0], [0, 0, 0, 0]]
    """
    nx, ny = shape
    acc = np.zeros((nx + 1, ny + 1), np.int64)
    if not len(polygons if ringed is None else ringed[3]):
        return np.zeros(shape, bool)
    verts, nxt, start, sizes = rings(polygons) if ringed is None else ringed
    v = np.round((verts - lo) / c).astype(np.int64)
    a, b = v, v[nxt]
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    orient = np.sign(np.add.reduceat(cross, start))  # +1: counter-clockwise
    orient = np.repeat(orient, sizes)
    vert = (a[:, 0] == b[:, 0]) & (a[:, 1] != b[:, 1])
    x = np.clip(a[vert, 0], 0, nx)
    y0, y1 = a[vert, 1], b[vert, 1]
    s = np.where(y1 < y0, 1, -1) * orient[vert]  # a left edge of a ccw ring goes down
    ylo = np.clip(np.minimum(y0, y1), 0, ny)
    yhi = np.clip(np.maximum(y0, y1), 0, ny)
    np.add.at(acc, (x, ylo), s)
    np.add.at(acc, (x, yhi), -s)
    w = acc.cumsum(axis=1).cumsum(axis=0)[:nx, :ny]
    return w > 0


@lru_cache(maxsize=32)
def stencils(rho: float) -> tuple[np.ndarray, ...]:
    """Cell offsets (k, 2) within distance < ``rho`` (cell units) of the
    centre of cell (0, 0), then of each segment from it to the centre of
    cell ``DIRS[d]``: a disk of that radius there is clear iff none of those
    cells is blocked."""
    k = int(math.ceil(rho)) + 2
    grid_i, grid_j = np.meshgrid(np.arange(-k, k + 1), np.arange(-k, k + 1), indexing="ij")
    di, dj = grid_i.ravel(), grid_j.ravel()
    boxes = shapely.box(di, dj, di + 1.0, dj + 1.0)
    geoms = [shapely.Point(0.5, 0.5)] + [shapely.LineString([(0.5, 0.5), (0.5 + ex, 0.5 + ey)])
                                          for ex, ey in DIRS]
    out = []
    for g in geoms:
        near = shapely.distance(boxes, g) < rho
        out.append(np.stack([di[near], dj[near]], axis=1))
    return tuple(out)


class Raster:
    """Blocked cells on a grid of side ``c`` from ``lo``: ``blocked[i, j]``
    covers x in lo_x + c [i, i + 1], y in lo_y + c [j, j + 1]."""

    def __init__(self, blocked: np.ndarray, lo: np.ndarray, c: float):
        self.blocked = np.asarray(blocked, bool)
        self.lo = np.asarray(lo, float)
        self.c = float(c)
        self._pad: dict[int, np.ndarray] = {}
        self._flat: bytes | None = None  #: ``blocked`` as bytes, made when first needed

    def free_padded(self, k: int) -> np.ndarray:
        """~blocked padded by k free cells on every side (outside the raster
        only walls can block, and they are tested separately)."""
        if k not in self._pad:
            self._pad[k] = np.pad(~self.blocked, k, constant_values=True)
        return self._pad[k]

    def segments_clear(self, a: np.ndarray, b: np.ndarray, reach: float) -> np.ndarray:
        """Bool (k,): no blocked cell within ``reach`` (scene units, exclusive)
        of segment a_k b_k: the exact distance to each cell of the segment's
        box grown by ``reach``."""
        a = (np.asarray(a, float).reshape(-1, 2) - self.lo) / self.c
        b = (np.asarray(b, float).reshape(-1, 2) - self.lo) / self.c
        rho = reach / self.c
        out = np.ones(len(a), bool)
        nx, ny = self.blocked.shape
        for k in range(len(a)):
            lo = np.floor(np.minimum(a[k], b[k]) - rho).astype(int)
            hi = np.floor(np.maximum(a[k], b[k]) + rho).astype(int) + 1
            lo, hi = np.maximum(lo, 0), np.minimum(hi, [nx, ny])
            if np.any(hi <= lo):
                continue
            if self._crosses_blocked(a[k], b[k]):
                out[k] = False
                continue
            cells = np.argwhere(self.blocked[lo[0]:hi[0], lo[1]:hi[1]]) + lo
            if not len(cells):
                continue
            # a square is within rho of the segment only if its centre is within rho + sqrt(2) / 2
            centre = point_segment_distance(cells + 0.5, a[k], b[k])
            if np.any(centre < rho - _HALF_DIAGONAL):
                out[k] = False
                continue
            cells = cells[centre < rho + _HALF_DIAGONAL]
            if len(cells):
                out[k] = bool(np.all(_box_segment_distance(cells, a[k], b[k]) >= rho))
        return out

    def _crosses_blocked(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Whether a point every half cell along segment a b (cell units) lies
        in a blocked cell: then the segment meets it (plain Python, it is
        the common early answer)."""
        flat = self._flat
        if flat is None:
            flat = self._flat = self.blocked.tobytes()
        nx, ny = self.blocked.shape
        ax, ay = float(a[0]), float(a[1])
        dx, dy = float(b[0]) - ax, float(b[1]) - ay
        m = int(math.hypot(dx, dy) * 2) + 1
        for q in range(m + 1):
            i, j = math.floor(ax + dx * q / m), math.floor(ay + dy * q / m)
            if 0 <= i < nx and 0 <= j < ny and flat[i * ny + j]:
                return True
        return False

    def clear_block(self, offsets: np.ndarray, i0: int, i1: int, j0: int, j1: int) -> np.ndarray:
        """Bool (i1 - i0, j1 - j0): no blocked cell at (i, j) + any offset."""
        k = int(np.abs(offsets).max(initial=0)) + 1
        fp = self.free_padded(max(k, 4))
        k = max(k, 4)
        out = np.ones((i1 - i0, j1 - j0), bool)
        for di, dj in offsets:
            out &= fp[i0 + k + di:i1 + k + di, j0 + k + dj:j1 + k + dj]
        return out


def _box_segment_distance(cells: np.ndarray, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Distance from segment p q to each unit square [i, i + 1] x [j, j + 1]
    (``cells`` (k, 2)): 0 where they meet (slab clipping), else the least of
    the end points' distances to the square and the corners' to the segment
    (two disjoint convex sets are closest at a vertex of one of them)."""
    lo, hi = cells.astype(float), cells + 1.0
    d = q - p
    t0, t1 = np.zeros(len(cells)), np.ones(len(cells))
    meets = np.ones(len(cells), bool)
    for ax in range(2):
        if d[ax] == 0:
            meets &= (p[ax] >= lo[:, ax]) & (p[ax] <= hi[:, ax])
        else:
            ta, tb = (lo[:, ax] - p[ax]) / d[ax], (hi[:, ax] - p[ax]) / d[ax]
            t0 = np.maximum(t0, np.minimum(ta, tb))
            t1 = np.minimum(t1, np.maximum(ta, tb))
    meets &= t0 <= t1
    ends = [np.hypot(*np.maximum(np.maximum(lo - e, e - hi), 0.0).T) for e in (p, q)]
    corners = [point_segment_distance(np.stack([x, y], axis=1), p, q)
               for x in (lo[:, 0], hi[:, 0]) for y in (lo[:, 1], hi[:, 1])]
    dist = np.min(np.stack(ends + corners), axis=0)
    return np.where(meets, 0.0, dist)


class Lattice:
    """The lattice origin + h (i, j), 0 <= i < nx, 0 <= j < ny, for disks of
    ``radius``: nodes and edges computed a tile at a time.

    ``bits[u]`` (u = i ny + j) has bit d set when the edge from u in
    direction ``DIRS[d]`` is clear (both ends nodes); ``node[u]`` is 1 for a
    node. Both are valid once u's tile is computed (:meth:`ensure`).
    ``raster`` (with h its cell side and origin its first cell centre) tests
    the grid map's cells; ``others`` (:class:`planner._scene.Obstacles`
    or None) every other obstacle; ``walls`` (lo, hi) or None the arena.
    """

    def __init__(self, origin, h: float, shape, radius: float, margin: float, *, walls=None,
                 raster: Raster | None = None, others=None, deadline=None):
        self.origin = np.asarray(origin, float)
        self.h = float(h)
        self.nx, self.ny = int(shape[0]), int(shape[1])
        self.radius, self.margin = float(radius), float(margin)
        self.walls, self.raster, self.others = walls, raster, others
        self.deadline = deadline
        n = self.nx * self.ny
        self.node = bytearray(n)
        self.bits = bytearray(n)
        self.tx = -(-self.nx // TILE)
        self._done = bytearray(self.tx * -(-self.ny // TILE))
        self.tiles = 0
        self.expanded = 0  # nodes expanded by searches: the work a budget can charge
        self.offsets = tuple(di * self.ny + dj for di, dj in DIRS)
        self.weights = tuple(self.h * math.hypot(di, dj) for di, dj in DIRS)
        # per byte of edge flags: (direction, id offset, length, di, dj) of each open edge
        self.moves = tuple(tuple((d, self.offsets[d], self.weights[d], *DIRS[d]) for d in _SET_BITS[b])
                           for b in range(256))
        self._parked: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
        if raster is not None:
            self._stencils = stencils((self.radius + self.margin) / raster.c)

    # ------------------------------------------------------------- geometry
    def point(self, u: int) -> np.ndarray:
        return self.origin + self.h * np.array(divmod(int(u), self.ny), float)

    def points(self, us) -> np.ndarray:
        us = np.asarray(us, np.int64)
        return self.origin + self.h * np.stack([us // self.ny, us % self.ny], axis=-1)

    def around(self, p, k: int) -> np.ndarray:
        """Ids of the lattice points within k steps (Chebyshev) of the point nearest p."""
        c = np.round((np.asarray(p, float) - self.origin) / self.h).astype(np.int64)
        i = np.arange(max(c[0] - k, 0), min(c[0] + k + 1, self.nx))
        j = np.arange(max(c[1] - k, 0), min(c[1] + k + 1, self.ny))
        return (i[:, None] * self.ny + j[None, :]).ravel()

    # ---------------------------------------------------------------- tiles
    def ensure(self, u: int) -> None:
        i, j = divmod(u, self.ny)
        t = (i // TILE) + self.tx * (j // TILE)
        if not self._done[t]:
            self._tile(i // TILE, j // TILE)
            self._done[t] = 1

    def ensure_all(self, us) -> None:
        for u in np.asarray(us).ravel().tolist():
            self.ensure(u)

    def _tile(self, ti: int, tj: int) -> None:
        """Nodes of the tile and one point around it, then the tile's edges."""
        check_deadline(self.deadline, Stage.ROADMAP)
        self.tiles += 1
        i0, i1 = ti * TILE, min((ti + 1) * TILE, self.nx)
        j0, j1 = tj * TILE, min((tj + 1) * TILE, self.ny)
        a0, a1, b0, b1 = i0 - 1, i1 + 1, j0 - 1, j1 + 1  # with a halo (may leave the lattice)
        ii, jj = np.meshgrid(np.arange(a0, a1), np.arange(b0, b1), indexing="ij")
        inside = (ii >= 0) & (ii < self.nx) & (jj >= 0) & (jj < self.ny)
        pts = self.origin + self.h * np.stack([ii, jj], axis=-1)
        ok = inside & self._wall_ok(pts)
        if self.raster is not None:
            ok &= self.raster.clear_block(self._stencils[0], a0, a1, b0, b1)
        ok &= self._others_clear(pts, pts, ok)
        inner = ok[1:-1, 1:-1]
        ids = (ii[1:-1, 1:-1] * self.ny + jj[1:-1, 1:-1]).ravel()
        self._store(self.node, ids, inner.ravel().astype(np.uint8))
        bits = np.zeros(inner.shape, np.uint8)
        for d, (ex, ey) in enumerate(DIRS):
            e = inner & ok[1 + ex:ok.shape[0] - 1 + ex, 1 + ey:ok.shape[1] - 1 + ey]
            if self.raster is not None and e.any():
                e &= self.raster.clear_block(self._stencils[1 + d], i0, i1, j0, j1)
            if e.any():
                p = pts[1:-1, 1:-1]
                e &= self._others_clear(p, p + self.h * np.array([ex, ey], float), e)
            bits |= e.astype(np.uint8) << d
        self._store(self.bits, ids, bits.ravel())

    @staticmethod
    def _store(buf: bytearray, ids: np.ndarray, values: np.ndarray) -> None:
        view = np.frombuffer(buf, np.uint8)
        view[ids] = values

    def _wall_ok(self, p: np.ndarray) -> np.ndarray:
        if self.walls is None:
            return np.ones(p.shape[:-1], bool)
        lo, hi = self.walls
        r = self.radius + self.margin
        return np.all((p - r >= lo) & (p + r <= hi), axis=-1)

    def _others_clear(self, a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """Bool like mask: segments a b (points when a is b) clear of the other obstacles."""
        out = np.ones(mask.shape, bool)
        if self.others is None or self.others.tree is None or not mask.any():
            return out
        sel = np.flatnonzero(mask.ravel())
        a2, b2 = a.reshape(-1, 2)[sel], b.reshape(-1, 2)[sel]
        box = shapely.box(*np.minimum(a2.min(axis=0), b2.min(axis=0)), *np.maximum(a2.max(axis=0), b2.max(axis=0)))
        reach = self.radius + self.margin + float(self.others.ext.max(initial=0.0))
        if not len(self.others.tree.query(box, predicate="dwithin", distance=reach)):
            return out
        flat = out.ravel()
        flat[sel] = self.others.clear(a2, b2, self.radius, self.margin, walls=False)
        return flat.reshape(mask.shape)

    # --------------------------------------------------------------- parked
    def parked_blocks(self, key, q, rq: float) -> tuple[np.ndarray, np.ndarray]:
        """Node ids and edge keys (u * 8 + d) a disk of radius ``rq`` at
        ``q`` blocks for this lattice's radius; cached under ``key``."""
        if key in self._parked:
            return self._parked[key]
        reach = self.radius + rq + self.margin
        k = int(math.ceil(reach / self.h + math.sqrt(2))) + 1
        us = self.around(q, k)
        p = self.points(us)
        q = np.asarray(q, float)
        nodes = us[np.hypot(*(p - q).T) < reach]
        dirs = np.array(DIRS, float) * self.h
        b = p[:, None, :] + dirs[None, :, :]
        d = point_segment_distance(q[None, None, :], p[:, None, :], b)
        ui, di = np.nonzero(d < reach)
        edges = us[ui] * 8 + di
        self._parked[key] = (nodes, edges)
        return nodes, edges


    def cache_parked_blocks(self, keys, qs, rqs) -> None:
        """:meth:`parked_blocks` of many disks (keys, centres (m, 2), radii
        (m,)) at once, for those not cached yet: one vectorized pass."""
        todo = [q for q, key in enumerate(keys) if key not in self._parked]
        if not todo:
            return
        qs, rqs = np.asarray(qs, float)[todo], np.asarray(rqs, float)[todo]
        reach = self.radius + rqs + self.margin
        k = int(math.ceil(float(reach.max()) / self.h + math.sqrt(2))) + 1
        c = np.round((qs - self.origin) / self.h).astype(np.int64)
        di, dj = np.meshgrid(np.arange(-k, k + 1), np.arange(-k, k + 1), indexing="ij")
        ii, jj = c[:, 0, None] + di.ravel(), c[:, 1, None] + dj.ravel()  # (m, w)
        inside = (ii >= 0) & (ii < self.nx) & (jj >= 0) & (jj < self.ny)
        us = ii * self.ny + jj
        p = self.origin + self.h * np.stack([ii, jj], axis=-1)
        node = inside & (np.hypot(*(p - qs[:, None, :]).transpose(2, 0, 1)) < reach[:, None])
        dirs = np.array(DIRS, float) * self.h
        d = point_segment_distance(qs[:, None, None, :], p[:, :, None, :], p[:, :, None, :] + dirs)
        edge = inside[:, :, None] & (d < reach[:, None, None])
        edge_ids = us[:, :, None] * 8 + np.arange(8)
        for row, key in enumerate(keys[q] for q in todo):
            self._parked[key] = (us[row][node[row]], edge_ids[row][edge[row]])

def astar(lat: Lattice, seeds, goals: dict, goal_point, *, blocked_nodes=frozenset(),
          blocked_edges=frozenset(), limit: float = math.inf, deadline=None) -> list[int] | None:
    """Cheapest lattice path from one of ``seeds`` ((node, cost) pairs) to
    the goal point through one of ``goals`` (node -> cost of its last leg),
    avoiding ``blocked_nodes`` and ``blocked_edges`` (u * 8 + d); octile
    distance to the goal point as the heuristic. Node ids from seed to goal
    node, or None (no path of cost <= ``limit``)."""
    ny, h = lat.ny, lat.h
    # in lattice units, rounded: ties do not depend on where the scene sits
    gi, gj = (round(x, _ROUND) for x in ((np.asarray(goal_point, float) - lat.origin) / h).tolist())
    diag = math.sqrt(2) - 1

    def heur(u):
        i, j = divmod(u, ny)
        dx, dy = abs(i - gi), abs(j - gj)
        return h * (dx + diag * dy if dx > dy else dy + diag * dx)

    g: dict[int, float] = {}
    parent: dict[int, int] = {}
    heap: list[tuple[float, float, int]] = []  # (f, -g, node)
    for u, c in seeds:
        c = h * round(c / h, _ROUND)
        if u not in blocked_nodes and c < g.get(u, math.inf):
            g[u], parent[u] = c, -1
            heapq.heappush(heap, (c + heur(u), -c, u))
    goals = {u: h * round(c / h, _ROUND) for u, c in goals.items()}
    best_goal, best_end = math.inf, -1
    moves, bits, done, tx = lat.moves, lat.bits, lat._done, lat.tx
    check = bool(blocked_nodes or blocked_edges)
    count = 0
    while heap:
        f, neg, u = heapq.heappop(heap)
        if f >= best_goal or f > limit:
            break
        gu = -neg
        if gu > g[u]:
            continue
        count += 1
        if not count % _CHECK_EVERY:
            check_deadline(deadline, Stage.ROADMAP)
        if u in goals and gu + goals[u] < best_goal:
            best_goal, best_end = gu + goals[u], u
        i, j = divmod(u, ny)
        if not done[i // TILE + tx * (j // TILE)]:
            lat.ensure(u)
        for d, off, w, ex, ey in moves[bits[u]]:
            v = u + off
            if check and (v in blocked_nodes or u * 8 + d in blocked_edges):
                continue
            ng = gu + w
            if ng < g.get(v, math.inf):
                g[v], parent[v] = ng, u
                dx, dy = abs(i + ex - gi), abs(j + ey - gj)
                heapq.heappush(heap, (ng + h * (dx + diag * dy if dx > dy else dy + diag * dx), -ng, v))
    lat.expanded += count
    if best_end < 0 or best_goal > limit:
        return None
    chain = [best_end]
    while parent[chain[-1]] >= 0:
        chain.append(parent[chain[-1]])
    return chain[::-1]
