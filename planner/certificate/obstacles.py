"""Robots against the static scene in a straight row: disk obstacles (exact
point-segment distances), polygons (exact segment-polygon distances by
shapely) and the workspace walls (convex: a row's two ends)."""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import Polygon

from .local import _DISK_PAIRS_DENSE
from .pairs import _PAIR_CHUNK
from .report import _robot_label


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


def _check_polygons(scenario, local, report, k, a, b, tol, who=None) -> int:
    """Robot segments a_i b_i (all, or ``who``) against the polygons within
    their reach; returns how many polygons that was (the work done)."""
    polys = local.polygons
    if not polys:
        return 0
    radii = local.radii
    if who is not None:  # only these robots: the others stand where they were checked
        if not len(who):
            return 0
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
    near = local.near_polygons(segs, float(radii.max(initial=0.0)) + 2 * tol)
    for q in near:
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
    return len(near)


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
