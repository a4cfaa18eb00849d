"""Broad phase: which robot-robot and robot-obstacle pairs can meet at all.

The only module that imports :mod:`fcl`.

Over the whole box tau in [0, T], robot i's centre sweeps the zonotope
s_i + A_i [0, T]. A pair can collide only if their swept sets, inflated by
the radii, overlap; the exact tests in :mod:`planner.coordination.space` then run
on these candidates only. Two interchangeable broad phases find them:

* ``"fcl"``: every robot's swept set as an axis-aligned box, disk obstacles
  as cylinders and polygons as convex prisms (of their convex hull), in
  FCL ``DynamicAABBTreeCollisionManager`` s, robot vs robot and robots vs
  obstacles;
* ``"numpy"``: the same boxes, paired on a uniform grid, vectorized;
* ``"auto"`` (the default): :func:`choose_method` picks one of the two.

Both are followed by one exact-for-boxes filter: for robots i, k the
*difference* x_i - x_k sweeps the zonotope (s_i - s_k) + (A_i - A_k)[0, T],
whose bounding box must come within r_i + r_k of the origin (tighter than
the overlap of the two swept sets, since both robots move with the same
tau). ``"none"`` keeps every pair.

Both find the robot pairs whose boxes overlap without looking at every
pair: FCL's DynamicAABBTree, and a vectorized uniform grid (cells about as
large as a typical box, each box entered in every cell it covers, a pair
made only in the cell holding the corner max(lo_i, lo_k) of the two boxes'
intersection; generated and filtered in numpy chunks). python-fcl 0.7
hands every overlapping box pair to a Python callback (there is no bulk
result), so FCL costs about 1.5 us per box pair plus about 10 us per
object. Measured (``benchmarks/bench_scale.py --only broad-phase``, eta =
4, 10 disk obstacles, moves of length 3, 2 shared cores, noisy; both on the
same instances in the same run):

=======  ==============  ===========  ========  =========
n        kept pairs      grid         FCL       FCL/grid
=======  ==============  ===========  ========  =========
50       85              0.6 ms       1.0 ms    1.7x
200      439             1.3 ms       12 ms     9x
1000     2545            9.7 ms       74 ms     8x
3000     8172            63 ms        371 ms    6x
10^4     26584           255 ms       2452 ms   10x
=======  ==============  ===========  ========  =========

So ``"auto"`` (the default, :func:`choose_method`) runs the grid, and FCL
where it pays: scenes with polygon obstacles, whose convex prisms it tests
exactly, as long as its callbacks stay few. Both keep the same robot-robot
and robot-disk pairs (``tests/test_scale.py`` checks them against brute
force); FCL may keep fewer robot-polygon pairs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..budget import Budget
from ..deadline import Stage, check_deadline, past
from ..errors import DeadlineExceeded
from ..problem.scenario import DiskObstacle, PolygonObstacle, Scenario

__all__ = ["CandidatePairs", "candidate_pairs", "choose_method", "PRUNE_CHOICES", "swept_boxes"]

PRUNE_CHOICES = ("auto", "numpy", "fcl", "none")

#: Box pairs handled per vectorized chunk (bounds memory and the time
#: between deadline checks).
_SWEEP_CHUNK = 1 << 18

#: The grid grows its cells until boxes cover at most this many cells each
#: on average.
_MAX_CELLS_PER_BOX = 16

#: ``"auto"`` uses FCL while its manager would call back into Python for at
#: most this many box pairs (about 2 us each, measured by
#: benchmarks/bench_scale.py --only broad-phase), the vectorized grid beyond.
FCL_MAX_CALLBACKS = 20_000

#: Height of every prism: all objects overlap in z, whatever their z offset.
_TALL = 1e7


@dataclass(frozen=True)
class CandidatePairs:
    """Index pairs that may collide: ``robot_pairs`` (i, k) with i < k,
    ``disk_pairs`` and ``polygon_pairs`` (robot, obstacle index)."""

    robot_pairs: np.ndarray
    disk_pairs: np.ndarray
    polygon_pairs: np.ndarray
    #: the broad phase that found them (``"auto"`` resolved)
    method: str = "numpy"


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


def _difference_filter(pairs, offsets, maps, bounds, radii, deadline):
    """Keep the pairs whose difference zonotope's box comes within reach."""
    out = [pairs[:0]]
    step = max(1, _SWEEP_CHUNK // max(1, maps.shape[2]))
    for a in range(0, len(pairs), step):
        check_deadline(deadline, Stage.BROAD_PHASE)
        p = pairs[a:a + step]
        i, k = p[:, 0], p[:, 1]
        lo, hi = _zonotope_box(offsets[i] - offsets[k], maps[i] - maps[k], bounds)
        reach = radii[i] + radii[k]
        out.append(p[_box_origin_gap2(lo, hi) < reach * reach])
    return np.concatenate(out)


def _obstacle_boxes(scenario: Scenario):
    """(k, 2) lower and upper corners of every obstacle's box, polygons all
    at once (a map has tens of thousands)."""
    obstacles = scenario.obstacles
    lo, hi = np.zeros((len(obstacles), 2)), np.zeros((len(obstacles), 2))
    disk = np.array([isinstance(ob, DiskObstacle) for ob in obstacles], bool)
    for k, ob in enumerate(obstacles):
        if isinstance(ob, DiskObstacle):
            lo[k], hi[k] = ob.center - ob.radius, ob.center + ob.radius
    polys = np.flatnonzero(~disk)
    if len(polys):
        verts = [ob.vertices for ob in obstacles if isinstance(ob, PolygonObstacle)]
        starts = np.concatenate([[0], np.cumsum([len(v) for v in verts])[:-1]])
        flat = np.concatenate(verts)
        lo[polys], hi[polys] = np.minimum.reduceat(flat, starts), np.maximum.reduceat(flat, starts)
    return lo, hi


def _x_overlap_count(lo, hi) -> int:
    """How many robot box pairs overlap in x (what the FCL manager would hand
    its Python callback, at most): sorted by lo_x, box i can only meet the
    run of later boxes with lo_x < hi_x(i)."""
    order = np.argsort(lo[:, 0], kind="stable")
    end = np.searchsorted(lo[order, 0], hi[order, 0], side="left")
    pos = np.arange(len(order))
    return int((np.maximum(end, pos + 1) - pos - 1).sum())


def _runs(count, deadline):
    """Chunks (first, offset) of the pairs (p, p + 1 + offset), offset <
    count[p], at most about _SWEEP_CHUNK at a time (deadline checked per chunk)."""
    total = np.cumsum(count)
    p, n = 0, len(count)
    while p < n:
        check_deadline(deadline, Stage.BROAD_PHASE)
        q = int(np.searchsorted(total, (total[p - 1] if p else 0) + _SWEEP_CHUNK, side="right"))
        q = min(max(q, p + 1), n)
        c = count[p:q]
        first = np.repeat(np.arange(p, q), c)
        yield first, np.arange(len(first)) - np.repeat(np.cumsum(c) - c, c)
        p = q


def _grid_robot_pairs(lo, hi, deadline):
    """Robot pairs (i < k) whose boxes overlap (strictly), by a uniform grid.

    Cells are about as large as a typical box; each box is entered in every
    cell it covers; two boxes are paired in the one cell that holds the
    corner max(lo_i, lo_k) of their intersection, so each pair is made once.
    Cost O(n log n + pairs sharing a cell), vectorized in chunks.
    """
    n = len(lo)
    if n < 2:
        return np.zeros((0, 2), int)
    base = np.array([lo[:, 0].min(), lo[:, 1].min()])
    extent = float(max(hi[:, 0].max() - base[0], hi[:, 1].max() - base[1]))
    cell = float(np.median((hi - lo).max(axis=1)))
    if not cell > 0:
        cell = extent / np.sqrt(n) if extent > 0 else 1.0
    while True:  # boxes much larger than a cell would fill too many cells
        c0 = np.floor((lo - base) / cell).astype(np.int64)
        c1 = np.floor((hi - base) / cell).astype(np.int64)
        nx, ny = c1[:, 0] - c0[:, 0] + 1, c1[:, 1] - c0[:, 1] + 1
        cover = nx * ny
        if cover.sum() <= _MAX_CELLS_PER_BOX * n:
            break
        cell *= 2.0
    check_deadline(deadline, Stage.BROAD_PHASE)
    box = np.repeat(np.arange(n), cover)
    local = np.arange(len(box)) - np.repeat(np.cumsum(cover) - cover, cover)
    cx = c0[box, 0] + local % nx[box]
    cy = c0[box, 1] + local // nx[box]
    key = cy * (int(c1[:, 0].max()) + 1) + cx
    order = np.argsort(key, kind="stable")
    key, box, cx, cy = key[order], box[order], cx[order], cy[order]
    new = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    size = np.diff(np.r_[new, len(key)])
    count = np.repeat(new + size, size) - np.arange(len(key)) - 1
    out = [np.zeros((0, 2), int)]
    for first, offset in _runs(count, deadline):
        second = first + 1 + offset
        i, k = box[first], box[second]
        ref = np.floor((np.maximum(lo[i], lo[k]) - base) / cell).astype(np.int64)
        keep = ((lo[i] < hi[k]) & (lo[k] < hi[i])).all(axis=1) \
            & (ref[:, 0] == cx[first]) & (ref[:, 1] == cy[first])
        i, k = i[keep], k[keep]
        out.append(np.stack([np.minimum(i, k), np.maximum(i, k)], axis=1))
    return np.concatenate(out)


def _box_obstacle_pairs(lo, hi, olo, ohi, deadline):
    """(robot, obstacle) pairs whose boxes overlap, in chunks of robots."""
    out = [np.zeros((0, 2), int)]
    step = max(1, _SWEEP_CHUNK // max(len(olo), 1))
    for a in range(0, len(lo) if len(olo) else 0, step):
        check_deadline(deadline, Stage.BROAD_PHASE)
        l, h = lo[a:a + step], hi[a:a + step]
        hit = ((l[:, None] < ohi[None]) & (olo[None] < h[:, None])).all(axis=2)
        found = np.argwhere(hit)
        found[:, 0] += a
        out.append(found)
    return np.concatenate(out)


def _numpy_candidates(scenario, lo, hi, deadline):
    robot = _grid_robot_pairs(lo, hi, deadline)
    olo, ohi = _obstacle_boxes(scenario)
    return robot, _box_obstacle_pairs(lo, hi, olo, ohi, deadline)


def _fcl_candidates(scenario, lo, hi, deadline):
    import fcl

    robots = []
    for q in range(len(lo)):
        size = np.maximum(hi[q] - lo[q], 1e-12 * scenario.frame.length)
        centre = np.append(0.5 * (lo[q] + hi[q]), 0.0)
        centre[2] = 2 * q  # python-fcl hands the callback fresh wrappers: z names the object
        robots.append(fcl.CollisionObject(fcl.Box(size[0], size[1], _TALL),
                                          fcl.Transform(centre)))
    obstacles = []
    # only obstacles whose boxes meet the robots' envelope can meet a robot
    # box (a map has tens of thousands of cells, most far from every robot)
    olo, ohi = _obstacle_boxes(scenario)
    if len(lo):
        near = ((olo < hi.max(axis=0)) & (lo.min(axis=0) < ohi)).all(axis=1)
    for count, k in enumerate(np.flatnonzero(near) if len(lo) else ()):
        if count % 1024 == 1023:
            check_deadline(deadline, Stage.BROAD_PHASE)
        elif count % 16 == 15:  # the clock alone: a polygon's convex prism takes about 0.3 ms
            check_deadline(deadline, Stage.BROAD_PHASE, 0)
        ob = scenario.obstacles[k]
        if isinstance(ob, DiskObstacle):
            geom = fcl.Cylinder(ob.radius, _TALL)
            tf = fcl.Transform(np.append(ob.center, 2.0 * k + 1))
        else:
            geom = _convex_prism(ob.vertices)
            tf = fcl.Transform(np.array([0.0, 0.0, 2.0 * k + 1]))
        obstacles.append(fcl.CollisionObject(geom, tf))
    check_deadline(deadline, Stage.BROAD_PHASE)

    found: list[tuple[float, float]] = []
    calls = [0, False]  # callbacks so far, deadline passed
    request, result = fcl.CollisionRequest(), fcl.CollisionResult()

    def stop() -> bool:
        calls[0] += 1
        if calls[0] % 2048 == 0 and past(deadline):
            calls[1] = True
        return calls[1]

    def robots_meet(o1, o2, _data):
        # Both are axis-aligned boxes: the manager's AABB test is the narrow
        # phase, so only the pair is recorded (every overlap is wanted).
        found.append((o1.getTranslation()[2], o2.getTranslation()[2]))
        return stop()

    def robot_meets_obstacle(o1, o2, _data):
        if fcl.collide(o1, o2, request, result):
            found.append((o1.getTranslation()[2], o2.getTranslation()[2]))
        return stop()

    rm = fcl.DynamicAABBTreeCollisionManager()
    rm.registerObjects(robots)
    rm.setup()
    robot = np.zeros((0, 2), int)
    if len(robots) > 1:
        rm.collide(None, robots_meet)
        robot = np.rint(np.array(found, float).reshape(-1, 2)).astype(int) // 2
        robot = np.unique(np.sort(robot, axis=1), axis=0)
    if calls[1]:
        raise DeadlineExceeded(Stage.BROAD_PHASE)
    found.clear()
    ob = np.zeros((0, 2), int)
    if obstacles and robots:
        om = fcl.DynamicAABBTreeCollisionManager()
        om.registerObjects(obstacles)
        om.setup()
        rm.collide(om, None, robot_meets_obstacle)
        z = np.rint(np.array(found, float).reshape(-1, 2)).astype(int)
        z = np.where((z[:, :1] % 2) == 0, z, z[:, ::-1])  # robot first
        ob = np.unique(z // 2, axis=0)
    if calls[1]:
        raise DeadlineExceeded(Stage.BROAD_PHASE)
    # The manager's AABB test counts touching boxes; keep the strict overlaps
    # the vectorized path keeps.
    if len(robot):
        i, k = robot[:, 0], robot[:, 1]
        robot = robot[((lo[i] < hi[k]) & (lo[k] < hi[i])).all(axis=1)]
    return robot, ob


def convex_hull(points) -> np.ndarray:
    """The corners of the convex hull of 2-D ``points``, counter-clockwise.

    Andrew's monotone chain in numpy and Python: no scipy, whose 0.5-1 s
    import would otherwise fall inside the broad phase's deadline. Points on
    an edge and duplicates are dropped.

    Examples
    --------
    >>> convex_hull([[0, 0], [2, 0], [1, 1], [2, 2], [0, 2], [1, 0]]).tolist()
    [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]]
    """
    p = np.unique(np.asarray(points, float), axis=0)  # sorted by x, then y
    if len(p) < 3:
        return p

    def chain(seq):
        out: list = []
        for q in seq:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (q[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (q[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(q)
        return out[:-1]

    rows = p.tolist()
    return np.array(chain(rows) + chain(rows[::-1]), dtype=float)


def _convex_prism(vertices):
    """A convex prism over the convex hull of a polygon (a conservative superset)."""
    import fcl

    v = np.asarray(vertices, float)
    v = convex_hull(v) if len(v) > 3 else v
    m = len(v)
    h = np.full(m, 0.5 * _TALL)
    verts = np.concatenate([np.c_[v, -h], np.c_[v, h]])
    faces = [m, *range(m - 1, -1, -1), m, *range(m, 2 * m)]
    for a in range(m):
        b = (a + 1) % m
        faces += [4, a, b, m + b, m + a]
    return fcl.Convex(verts, m + 2, np.array(faces, dtype=np.int64))


def load_backend() -> None:
    """Import FCL now (:func:`planner.warmup.warm_up`: before any clock starts)."""
    import fcl  # noqa: F401


def choose_method(scenario: Scenario, lo, hi) -> str:
    """The broad phase ``"auto"`` runs on the inflated swept boxes (lo, hi).

    ``"fcl"`` when the scene has polygon obstacles (FCL tests their convex
    prisms, not their boxes, so it keeps fewer robot-polygon pairs, and every
    leg check gets cheaper) and FCL's manager would hand its Python callback
    at most :data:`FCL_MAX_CALLBACKS` box pairs; else ``"numpy"``, which the
    measurements in the module docstring show to be faster at every size.

    Examples
    --------
    >>> from planner.problem.scenario import PolygonObstacle
    >>> sc = Scenario.from_arrays([[0, 0]], [[1, 0]])
    >>> lo, hi = np.array([[0.0, 0.0]]), np.array([[1.0, 0.0]])
    >>> choose_method(sc, lo, hi)
    'numpy'
    >>> choose_method(Scenario.from_arrays([[0, 0]], [[1, 0]], obstacles=[
    ...     PolygonObstacle([[3, 3], [4, 3], [4, 4]])]), lo, hi)
    'fcl'
    """
    if not any(hasattr(ob, "vertices") for ob in scenario.obstacles):
        return "numpy"
    est = _x_overlap_count(lo, hi) if len(lo) > 1 else 0
    if len(scenario.obstacles):
        olo, ohi = _obstacle_boxes(scenario)
        xs_lo, xs_hi = np.sort(lo[:, 0]), np.sort(hi[:, 0])
        # robots with lo_x < ohi_x, minus those wholly left of the obstacle
        est += int((np.searchsorted(xs_lo, ohi[:, 0], side="left")
                    - np.searchsorted(xs_hi, olo[:, 0], side="right")).clip(0).sum())
    return "fcl" if est <= FCL_MAX_CALLBACKS else "numpy"


def candidate_pairs(scenario: Scenario, offsets, maps, bounds, *, method: str = "auto",
                    deadline: float | Budget | None = None) -> CandidatePairs:
    """The pairs that may collide somewhere in the box [0, ``bounds``].

    ``offsets`` (n, 2) and ``maps`` (n, 2, eta) give x_i(tau) = offsets[i] +
    maps[i] @ tau. ``method`` is one of :data:`PRUNE_CHOICES` (``"auto"``:
    :func:`choose_method`). The result never misses a pair that collides; it
    may keep pairs that do not. ``deadline`` (a :func:`time.perf_counter`
    value): past it, :class:`~planner.errors.DeadlineExceeded` is raised.

    Examples
    --------
    >>> from planner.problem.scenario import Scenario
    >>> sc = Scenario.from_arrays([[0, 0], [3, 0], [9, 9]], [[3, 0], [0, 0], [9, 8]], radii=0.4)
    >>> A = np.array([[[3.0], [0.0]], [[-3.0], [0.0]], [[0.0], [-1.0]]])  # one step of length 1
    >>> candidate_pairs(sc, sc.starts, A, [1.0]).robot_pairs.tolist()
    [[0, 1]]
    """
    offsets = np.asarray(offsets, float).reshape(-1, 2)
    maps = np.asarray(maps, float).reshape(len(offsets), 2, -1)
    bounds = np.asarray(bounds, float)
    radii = np.asarray(scenario.radii, float).reshape(len(offsets))
    n = len(offsets)
    check_deadline(deadline, Stage.BROAD_PHASE)
    lo, hi = swept_boxes(offsets, maps, bounds)
    lo, hi = lo - radii[:, None], hi + radii[:, None]
    if method == "auto":
        method = choose_method(scenario, lo, hi)
    if method == "none":
        robot = np.stack(np.triu_indices(n, 1), axis=1)
        ob = np.array([(i, k) for i in range(n) for k in range(len(scenario.obstacles))],
                      int).reshape(-1, 2)
    elif method == "fcl":
        robot, ob = _fcl_candidates(scenario, lo, hi, deadline)
    else:
        robot, ob = _numpy_candidates(scenario, lo, hi, deadline)
    if method != "none":
        robot = _difference_filter(robot, offsets, maps, bounds, radii, deadline)
    is_disk = np.array([isinstance(scenario.obstacles[k], DiskObstacle) for k in ob[:, 1]], bool)
    disks = ob[is_disk] if len(ob) else ob
    if method != "none" and len(disks):
        centres = np.array([scenario.obstacles[k].center for k in disks[:, 1]])
        orad = np.array([scenario.obstacles[k].radius for k in disks[:, 1]])
        lo, hi = _zonotope_box(offsets[disks[:, 0]] - centres, maps[disks[:, 0]], bounds)
        reach = radii[disks[:, 0]] + orad
        disks = disks[_box_origin_gap2(lo, hi) < reach * reach]
    polys = ob[~is_disk] if len(ob) else ob
    # Pairs in one order whatever the method: sorted by (i, k).
    robot = robot[np.lexsort((robot[:, 1], robot[:, 0]))] if len(robot) else robot
    return CandidatePairs(_pairs(robot), _pairs(disks), _pairs(polys), method)
