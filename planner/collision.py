"""Broad phase: which robot-robot and robot-obstacle pairs can meet at all.

The only module that imports :mod:`fcl`.

Over the whole box tau in [0, T], robot i's centre sweeps the zonotope
s_i + A_i [0, T]. A pair can collide only if their swept sets, inflated by
the radii, overlap; the exact tests in :mod:`planner.coordination` then run
on these candidates only. Two interchangeable broad phases find them:

* ``"fcl"``: every robot's swept set as an axis-aligned box, disk obstacles
  as cylinders and polygons as convex prisms (of their convex hull), in
  FCL ``DynamicAABBTreeCollisionManager`` s, robot vs robot and robots vs
  obstacles;
* ``"numpy"``: the same boxes, all pairs at once, vectorized.

Both are followed by one exact-for-boxes filter: for robots i, k the
*difference* x_i - x_k sweeps the zonotope (s_i - s_k) + (A_i - A_k)[0, T],
whose bounding box must come within r_i + r_k of the origin (tighter than
the overlap of the two swept sets, since both robots move with the same
tau). ``"none"`` keeps every pair.

Measured (``benchmarks/bench_search.py``, eta = 4, 2 shared cores): the
pruning pays off, the FCL broad phase does not at these sizes.

==========  ============  ==========  ===============================
n, obst.    numpy prune   FCL prune   one exact leg check, all -> kept
==========  ============  ==========  ===============================
5, 5        0.13 ms       0.90 ms     16.0 us (35) -> 13.6 us (2)
20, 20      0.20 ms       0.61 ms     25.2 us (590) -> 16.2 us (8)
50, 20      0.33 ms       0.77 ms     42.0 us (2225) -> 16.5 us (26)
==========  ============  ==========  ===============================

Pruning runs once per coordination space, leg checks thousands of times,
so the kept-pair count is what matters; FCL is 2-7x slower than the
vectorized boxes here because every object and every candidate pair crosses
into Python, but that is well under a millisecond once per plan, so
``"fcl"`` is the default, as the design asks. ``"numpy"`` keeps the same
pairs (FCL may keep fewer robot-polygon pairs: it tests the convex prism,
not its box) and every query answers the same.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .scenario import DiskObstacle, Scenario

__all__ = ["CandidatePairs", "candidate_pairs", "PRUNE_CHOICES", "swept_boxes"]

PRUNE_CHOICES = ("numpy", "fcl", "none")

#: Height of every prism: all objects overlap in z, whatever their z offset.
_TALL = 1e7


@dataclass(frozen=True)
class CandidatePairs:
    """Index pairs that may collide: ``robot_pairs`` (i, k) with i < k,
    ``disk_pairs`` and ``polygon_pairs`` (robot, obstacle index)."""

    robot_pairs: np.ndarray
    disk_pairs: np.ndarray
    polygon_pairs: np.ndarray


def _pairs(rows) -> np.ndarray:
    arr = np.array(rows, dtype=int).reshape(-1, 2)
    arr.setflags(write=False)
    return arr


def _zonotope_box(c, M, T):
    """Bounding box (lo, hi) of c + M [0, T]; c (..., 2), M (..., 2, eta)."""
    g = M * T
    return c + np.minimum(g, 0).sum(axis=-1), c + np.maximum(g, 0).sum(axis=-1)


def swept_boxes(offsets, maps, bounds):
    """Bounding boxes (lo, hi), each (n, 2), of every robot centre's swept set."""
    return _zonotope_box(np.asarray(offsets), np.asarray(maps), np.asarray(bounds))


def _box_origin_gap2(lo, hi):
    """Squared distance from the origin to boxes [lo, hi]."""
    gap = np.maximum(np.maximum(lo, -hi), 0.0)
    return np.einsum("...k,...k->...", gap, gap)


def _difference_filter(pairs, offsets, maps, bounds, reach):
    """Keep the pairs whose difference zonotope's box comes within reach."""
    if len(pairs) == 0:
        return pairs
    i, k = pairs[:, 0], pairs[:, 1]
    lo, hi = _zonotope_box(offsets[i] - offsets[k], maps[i] - maps[k], bounds)
    return pairs[_box_origin_gap2(lo, hi) < reach * reach]


def _obstacle_boxes(scenario: Scenario):
    los, his = [], []
    for ob in scenario.obstacles:
        if isinstance(ob, DiskObstacle):
            los.append(ob.center - ob.radius)
            his.append(ob.center + ob.radius)
        else:
            los.append(ob.vertices.min(axis=0))
            his.append(ob.vertices.max(axis=0))
    return np.array(los).reshape(-1, 2), np.array(his).reshape(-1, 2)


def _numpy_candidates(scenario, offsets, maps, bounds, radii):
    n = len(offsets)
    lo, hi = swept_boxes(offsets, maps, bounds)
    lo, hi = lo - radii[:, None], hi + radii[:, None]
    iu, ku = np.triu_indices(n, 1)
    overlap = ((lo[iu] < hi[ku]) & (lo[ku] < hi[iu])).all(axis=1)
    robot = np.stack([iu[overlap], ku[overlap]], axis=1)
    olo, ohi = _obstacle_boxes(scenario)
    hit = ((lo[:, None] < ohi[None]) & (olo[None] < hi[:, None])).all(axis=2)
    ob = np.argwhere(hit)
    return robot, ob


def _fcl_candidates(scenario, offsets, maps, bounds, radii):
    import fcl

    lo, hi = swept_boxes(offsets, maps, bounds)
    lo, hi = lo - radii[:, None], hi + radii[:, None]
    robots = []
    for q in range(len(offsets)):
        size = np.maximum(hi[q] - lo[q], 1e-12 * scenario.frame.length)
        centre = np.append(0.5 * (lo[q] + hi[q]), 0.0)
        centre[2] = 2 * q  # python-fcl hands the callback fresh wrappers: z names the object
        robots.append(fcl.CollisionObject(fcl.Box(size[0], size[1], _TALL),
                                          fcl.Transform(centre)))
    obstacles = []
    for ob in scenario.obstacles:
        if isinstance(ob, DiskObstacle):
            geom = fcl.Cylinder(ob.radius, _TALL)
            tf = fcl.Transform(np.append(ob.center, 2.0 * len(obstacles) + 1))
        else:
            geom = _convex_prism(ob.vertices)
            tf = fcl.Transform(np.array([0.0, 0.0, 2.0 * len(obstacles) + 1]))
        obstacles.append(fcl.CollisionObject(geom, tf))

    def owner(o):
        z = int(round(o.getTranslation()[2]))
        return z // 2, z % 2 == 0

    found: list[tuple[int, int]] = []

    def collect(o1, o2, _data):
        # Every overlap is wanted, so never stop early.
        (a, a_robot), (b, _) = owner(o1), owner(o2)
        found.append((a, b) if a_robot else (b, a))
        return False

    rm = fcl.DynamicAABBTreeCollisionManager()
    rm.registerObjects(robots)
    rm.setup()
    robot, ob = [], []
    if len(robots) > 1:
        rm.collide(None, _narrow(collect))
        robot = [(min(a, b), max(a, b)) for a, b in found]
    found.clear()
    if obstacles and robots:
        om = fcl.DynamicAABBTreeCollisionManager()
        om.registerObjects(obstacles)
        om.setup()
        rm.collide(om, None, _narrow(collect))
        ob = found[:]
    return np.array(sorted(set(robot)), int).reshape(-1, 2), np.array(sorted(set(ob)), int).reshape(-1, 2)


def _narrow(collect):
    """An FCL manager callback running the narrow phase and collecting overlaps."""
    import fcl

    def callback(o1, o2, data):
        if fcl.collide(o1, o2, fcl.CollisionRequest(), fcl.CollisionResult()):
            return collect(o1, o2, data)
        return False

    return callback


def _convex_prism(vertices):
    """A convex prism over the convex hull of a polygon (a conservative superset)."""
    import fcl
    from scipy.spatial import ConvexHull

    v = np.asarray(vertices, float)
    v = v[ConvexHull(v).vertices] if len(v) > 3 else v
    m = len(v)
    h = np.full(m, 0.5 * _TALL)
    verts = np.concatenate([np.c_[v, -h], np.c_[v, h]])
    faces = [m, *range(m - 1, -1, -1), m, *range(m, 2 * m)]
    for a in range(m):
        b = (a + 1) % m
        faces += [4, a, b, m + b, m + a]
    return fcl.Convex(verts, m + 2, np.array(faces, dtype=np.int64))


def candidate_pairs(scenario: Scenario, offsets, maps, bounds, *, method: str = "numpy") -> CandidatePairs:
    """The pairs that may collide somewhere in the box [0, ``bounds``].

    ``offsets`` (n, 2) and ``maps`` (n, 2, eta) give x_i(tau) = offsets[i] +
    maps[i] @ tau. ``method`` is one of :data:`PRUNE_CHOICES`. The result
    never misses a pair that collides; it may keep pairs that do not.
    """
    offsets = np.asarray(offsets, float).reshape(-1, 2)
    maps = np.asarray(maps, float).reshape(len(offsets), 2, -1)
    bounds = np.asarray(bounds, float)
    radii = np.asarray(scenario.radii, float).reshape(len(offsets))
    n = len(offsets)
    if method == "none":
        robot = np.stack(np.triu_indices(n, 1), axis=1)
        ob = np.array([(i, k) for i in range(n) for k in range(len(scenario.obstacles))],
                      int).reshape(-1, 2)
    elif method == "fcl":
        robot, ob = _fcl_candidates(scenario, offsets, maps, bounds, radii)
    else:
        robot, ob = _numpy_candidates(scenario, offsets, maps, bounds, radii)
        robot = _difference_filter(robot, offsets, maps, bounds, radii[robot[:, 0]] + radii[robot[:, 1]])
    if method == "fcl":
        robot = _difference_filter(robot, offsets, maps, bounds, radii[robot[:, 0]] + radii[robot[:, 1]])
    is_disk = np.array([isinstance(scenario.obstacles[k], DiskObstacle) for k in ob[:, 1]], bool)
    disks = ob[is_disk] if len(ob) else ob
    if method != "none" and len(disks):
        centres = np.array([scenario.obstacles[k].center for k in disks[:, 1]])
        orad = np.array([scenario.obstacles[k].radius for k in disks[:, 1]])
        lo, hi = _zonotope_box(offsets[disks[:, 0]] - centres, maps[disks[:, 0]], bounds)
        reach = radii[disks[:, 0]] + orad
        disks = disks[_box_origin_gap2(lo, hi) < reach * reach]
    polys = ob[~is_disk] if len(ob) else ob
    return CandidatePairs(_pairs(robot), _pairs(disks), _pairs(polys))
