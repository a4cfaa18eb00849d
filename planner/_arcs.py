"""Exact checks of a control row that turns the field (the certificate's own).

Used only by :mod:`planner.certificate`, and like it shares no code with the
planning modules. During a row with heading h, turn rate w != 0 and duration
T, robot i with speed s_i is at

    p_i(t) = a_i + s_i C(t),   C(t) = K + (1/w) (sin phi, -cos phi),
    K = (1/w) (-sin h, cos h),  phi = h + w t,

a circular arc of radius |s_i / w| about a_i + s_i K. The relative position
of two robots, a_i - a_j + (s_i - s_j) C(t), is again such an arc, and so is
a robot's centre against a fixed point. Every distance below is a closed
form over an arc (centre Q, radius r >= 0, points Q + r (cos th, sin th) for
th = th0 + lam * sweep, lam in [0, 1]): to a point, to a segment, and the
extent along a direction (for the workspace's walls).
"""

from __future__ import annotations

import numpy as np

_TWO_PI = 2.0 * np.pi


def row_chord(h: float, w: float, T: float) -> np.ndarray:
    """C(T) - C(0): the motion of a unit-speed robot over the row, (2,)."""
    if w == 0.0:
        return T * np.array([np.cos(h), np.sin(h)])
    half = 0.5 * w * T
    length = T * np.sinc(half / np.pi)  # 2 sin(wT/2) / w, without 0/0 for tiny w
    return length * np.array([np.cos(h + half), np.sin(h + half)])


def motion_arcs(a: np.ndarray, c: np.ndarray, h: float, w: float, T: float):
    """The arcs traced by a + c C(t) for rows of start points a (p, 2) and
    coefficients c (p,): centres (p, 2), radii (p,), start angles (p,), and
    the common signed sweep w T."""
    K = np.array([-np.sin(h), np.cos(h)]) / w
    ratio = c / w
    centre = a + c[:, None] * K[None, :]
    theta0 = np.where(ratio >= 0, h - 0.5 * np.pi, h + 0.5 * np.pi)
    return centre, np.abs(ratio), theta0, w * T


def _in_sweep(alpha, theta0, sweep):
    """Is angle alpha on the arc from theta0 over the signed sweep?"""
    if abs(sweep) >= _TWO_PI:
        return np.ones(np.broadcast(alpha, theta0).shape, dtype=bool)
    off = np.mod((alpha - theta0) * np.sign(sweep or 1.0), _TWO_PI)
    return off <= abs(sweep)


def _lam_of(alpha, theta0, sweep):
    """Arc parameter in [0, 1] of an angle on the arc."""
    if sweep == 0:
        return np.zeros(np.shape(alpha))
    off = np.mod((alpha - theta0) * np.sign(sweep), _TWO_PI)
    with np.errstate(over="ignore"):  # a subnormal sweep: the arc is a point
        return np.clip(off / abs(sweep), 0.0, 1.0)


def arc_points(centre, r, theta0, sweep, lam):
    """Points at arc parameter lam (broadcast), shape (..., 2)."""
    th = theta0 + sweep * np.asarray(lam, dtype=float)
    return centre + r[..., None] * np.stack([np.cos(th), np.sin(th)], axis=-1)


def arc_point_distance(centre, r, theta0, sweep, point):
    """Minimum distance from ``point`` (2,) or (p, 2) to each arc, and its
    arc parameter."""
    d = np.asarray(point, dtype=float) - centre
    rho = np.hypot(d[..., 0], d[..., 1])
    alpha = np.arctan2(d[..., 1], d[..., 0])
    inside = _in_sweep(alpha, theta0, sweep) | (rho == 0) | (r == 0)
    e0 = arc_points(centre, r, theta0, sweep, 0.0)
    e1 = arc_points(centre, r, theta0, sweep, 1.0)
    d0 = np.hypot(*np.moveaxis(point - e0, -1, 0))
    d1 = np.hypot(*np.moveaxis(point - e1, -1, 0))
    dist = np.where(inside, np.abs(rho - r), np.minimum(d0, d1))
    lam = np.where(inside, _lam_of(alpha, theta0, sweep), np.where(d0 <= d1, 0.0, 1.0))
    return dist, lam


def _point_segment(p, A, B):
    ab = B - A
    L2 = float(ab @ ab)
    lam = np.clip(((p - A) @ ab) / L2, 0.0, 1.0) if L2 > 0 else np.zeros(len(p))
    q = A + lam[:, None] * ab
    return np.hypot(*(p - q).T)


def arc_segment_crossings(centre, r, theta0, sweep, A, B):
    """Arc parameters (p, 2) where each arc meets segment AB (NaN: no meeting)."""
    ab = B - A
    L = float(np.hypot(*ab))
    out = np.full((len(centre), 2), np.nan)
    if L == 0:
        return out
    t_hat = ab / L
    n_hat = np.array([-t_hat[1], t_hat[0]])
    delta = (centre - A) @ n_hat
    foot = centre - delta[:, None] * n_hat
    with np.errstate(invalid="ignore"):
        half = np.sqrt(r * r - delta * delta)
    for k, sgn in enumerate((-1.0, 1.0)):
        x = foot + (sgn * half)[:, None] * t_hat
        mu = ((x - A) @ t_hat) / L
        v = x - centre
        alpha = np.arctan2(v[:, 1], v[:, 0])
        hit = (np.abs(delta) <= r) & (mu >= 0) & (mu <= 1) & _in_sweep(alpha, theta0, sweep) & (r > 0)
        out[hit, k] = _lam_of(alpha, theta0, sweep)[hit]
    return out


def arc_segment_distance(centre, r, theta0, sweep, A, B):
    """Exact minimum distance between each arc (p,) and segment AB.

    The minimum of two disjoint curves is at an endpoint of one of them or at
    a pair of interior points whose connecting line is normal to both: the
    arc point in direction +-n (segment normal) from the centre. A meeting
    gives 0.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    e0 = arc_points(centre, r, theta0, sweep, 0.0)
    e1 = arc_points(centre, r, theta0, sweep, 1.0)
    best = np.minimum(_point_segment(e0, A, B), _point_segment(e1, A, B))
    best = np.minimum(best, arc_point_distance(centre, r, theta0, sweep, A)[0])
    best = np.minimum(best, arc_point_distance(centre, r, theta0, sweep, B)[0])
    ab = B - A
    L = float(np.hypot(*ab))
    if L == 0:
        return best
    t_hat = ab / L
    n_hat = np.array([-t_hat[1], t_hat[0]])
    for sgn in (-1.0, 1.0):
        p = centre + (sgn * r)[:, None] * n_hat
        mu = ((p - A) @ t_hat) / L
        ok = _in_sweep(np.arctan2(sgn * n_hat[1], sgn * n_hat[0]), theta0, sweep) & (mu >= 0) & (mu <= 1)
        best = np.where(ok, np.minimum(best, np.abs((p - A) @ n_hat)), best)
    met = ~np.isnan(arc_segment_crossings(centre, r, theta0, sweep, A, B)).all(axis=1)
    return np.where(met, 0.0, best)


def arc_min_along(centre, r, theta0, sweep, direction):
    """min over each arc of direction . p (direction a unit vector (2,))."""
    e = np.asarray(direction, dtype=float)
    base = centre @ e
    back = np.arctan2(-e[1], -e[0])
    lo = np.minimum(arc_points(centre, r, theta0, sweep, 0.0) @ e,
                    arc_points(centre, r, theta0, sweep, 1.0) @ e)
    return np.where(_in_sweep(back, theta0, sweep), np.minimum(lo, base - r), lo)


def rounding_bound(centre, r, reach=0.0) -> np.ndarray:
    """A bound on the float64 error of a distance computed from an arc's
    centre and radius, (p,): the closed forms subtract numbers as large as
    |centre| + r (+ ``reach``, the size of what the arc is compared with), so
    a slowly turning row (radius |s / w| huge) loses digits. Gaps are reduced
    by it, so such a row is judged conservatively, never leniently."""
    with np.errstate(over="ignore", invalid="ignore"):
        size = np.hypot(centre[..., 0], centre[..., 1]) + r + reach
        return 16.0 * np.spacing(np.where(np.isfinite(size), size, np.inf))


def _by(gap) -> str:
    """How deep an overlap is, in words a reader can trust."""
    return f"{-gap:.3g}" if np.isfinite(gap) else "an amount float64 cannot resolve"


def _bad(gap, tol) -> np.ndarray:
    """Violations: gaps below -tol, and any gap that is not a number."""
    return ~(gap >= -tol)


def check_turning_row(local, report, k, a, s, h, w, T, tol, label):
    """All checks of one turning row: robot pairs, disks, polygons, walls.

    ``local`` is the certificate's scene in its own frame (``radii``,
    ``disks`` [(index, centre, radius)], ``polygons`` [(index, Polygon)],
    ``near_polygons(geoms, reach)`` (positions in ``polygons``) and
    ``polygon_reach`` (the largest vertex norm),
    ``walls`` (xmin, ymin, xmax, ymax) or None); ``report`` collects
    violations and clearances (``add``, ``clearance``); ``label(i)`` names
    robot i. Returns the end positions (n, 2).

    A row turning so slowly that its arcs' centres overflow gives non-finite
    gaps, which count as violations (never as clear), so numpy's overflow
    flags are silenced here.
    """
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        return _check_turning_row(local, report, k, a, s, h, w, T, tol, label)


def _near_polygons(local, a, s, T, arcs, tol):
    """The polygons a row's arcs can come near: a robot stays within its arc
    length |s| T of its start, so only polygons within that, its radius and
    the rounding bound of the start points can touch or be reported (all of
    them when that reach is not finite)."""
    import shapely

    reach = (np.abs(s) * T + local.radii
             + rounding_bound(arcs[0], arcs[1], local.polygon_reach)).max(initial=0.0)
    if not np.isfinite(reach):
        return local.polygons
    near = local.near_polygons(shapely.points(a), float(reach) * (1.0 + 1e-9) + 2.0 * tol)
    return [local.polygons[q] for q in near]


def _check_turning_row(local, report, k, a, s, h, w, T, tol, label):
    import shapely

    n = len(a)
    radii = local.radii
    end = a + s[:, None] * row_chord(h, w, T)[None, :]
    if n >= 2:
        iu, ju = np.triu_indices(n, 1)
        for lo in range(0, len(iu), 200_000):
            i, j = iu[lo:lo + 200_000], ju[lo:lo + 200_000]
            arcs = motion_arcs(a[i] - a[j], s[i] - s[j], h, w, T)
            dist, lam = arc_point_distance(*arcs, np.zeros(2))
            gap = dist - radii[i] - radii[j] - rounding_bound(arcs[0], arcs[1])
            report.clearance(gap.min())
            for p in np.flatnonzero(_bad(gap, tol)):
                report.add(f"row {k}: {label(int(i[p]))} and {label(int(j[p]))} overlap by "
                           f"{_by(report.length(gap[p]))} at t={lam[p] * T:.6g} into the row (turning)")
    arcs = motion_arcs(a, s, h, w, T)
    for o, centre, radius in local.disks:
        centre = np.asarray(centre, float)
        gap = (arc_point_distance(*arcs, centre)[0] - radii - radius
               - rounding_bound(arcs[0], arcs[1], float(np.hypot(*centre))))
        report.clearance(gap.min())
        for i in np.flatnonzero(_bad(gap, tol)):
            report.add(f"row {k}: {label(int(i))} overlaps obstacles[{o}] (disk) by "
                       f"{_by(report.length(gap[i]))} (turning)")
    for o, poly in _near_polygons(local, a, s, T, arcs, tol):
        verts = np.asarray(poly.exterior.coords, dtype=float)[:-1]
        edges = list(zip(verts, np.roll(verts, -1, axis=0)))
        dist = np.min([arc_segment_distance(*arcs, A, B) for A, B in edges], axis=0)
        dist = dist - rounding_bound(arcs[0], arcs[1], float(np.hypot(*verts.T).max()))
        core = poly.buffer(-tol, join_style="mitre") if tol > 0 else poly
        # The arc is split by its meetings with the boundary into pieces each
        # wholly inside or outside: test the start and each piece's midpoint.
        cuts = np.concatenate([arc_segment_crossings(*arcs, A, B) for A, B in edges], axis=1)
        inside = shapely.contains(core, shapely.points(a))
        for i in np.flatnonzero(dist <= tol):
            lam = np.unique(np.concatenate([[0.0, 1.0], cuts[i][~np.isnan(cuts[i])]]))
            mids = arc_points(arcs[0][i], arcs[1][i], arcs[2][i], arcs[3], 0.5 * (lam[:-1] + lam[1:]))
            inside[i] |= bool(np.any(shapely.contains(core, shapely.points(mids.reshape(-1, 2)))))
        gap = np.where(inside, -radii - np.maximum(dist, tol), dist - radii)
        report.clearance(gap.min())
        for i in np.flatnonzero(inside | _bad(gap, tol)):
            report.add(f"row {k}: {label(int(i))} overlaps obstacles[{o}] (polygon) by "
                       f"{_by(report.length(min(gap[i], 0.0)))} (turning)")
    if local.walls is not None:
        xmin, ymin, xmax, ymax = local.walls
        lows = [arc_min_along(*arcs, e) - off for e, off in
                (((1.0, 0.0), xmin), ((-1.0, 0.0), -xmax), ((0.0, 1.0), ymin), ((0.0, -1.0), -ymax))]
        reach = float(np.abs(local.walls).max())
        gaps = np.min(lows, axis=0) - radii - rounding_bound(arcs[0], arcs[1], reach)
        report.clearance(gaps.min())
        for i in np.flatnonzero(_bad(gaps, tol)):
            report.add(f"row {k}: {label(int(i))} leaves the workspace by {_by(report.length(gaps[i]))} "
                       f"during the row (turning)")
    return end
