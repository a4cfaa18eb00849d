"""The exact outlines of collision regions in a 2-D slice of the coordination
box: ellipses and strips {t : |c + M t| < r}, polygons grown by a radius,
wall half-planes, clipped to a margin around the box. Plain numpy (and
shapely for polygons); nothing is drawn here."""

from __future__ import annotations

import numpy as np

__all__ = ["BOUNDARY_POINTS", "RANK_TOL", "region_boundary"]

#: Points on each closed region boundary.
BOUNDARY_POINTS = 181
#: A singular value this small relative to the largest makes M rank-deficient.
RANK_TOL = 1e-9


def region_boundary(c, M, r, *, points: int = BOUNDARY_POINTS, extent=None):
    """The region {t in R^2 : |c + M t| < r} for a 2x2 ``M``, exactly.

    Returns ``(shape, outline, boundary)``: ``shape`` is ``"ellipse"``
    (M invertible; the outline is the boundary, closed), ``"strip"`` (rank 1:
    between two parallel lines), ``"all"`` or ``"empty"`` (M = 0). Every point
    of each ``boundary`` curve satisfies |c + M t| = r up to rounding.
    Unbounded outlines are clipped to ``extent`` = (xmin, ymin, xmax, ymax).

    Examples
    --------
    >>> shape, outline, (curve,) = region_boundary([0.0, 0.0], [[2.0, 0.0], [0.0, 1.0]], 1.0)
    >>> shape, bool(abs(abs(curve @ [[2.0, 0.0], [0.0, 1.0]]).max(axis=0) - 1).max() < 1e-12)
    ('ellipse', True)
    """
    c = np.asarray(c, dtype=float).reshape(2)
    M = np.asarray(M, dtype=float).reshape(2, 2)
    r = float(r)
    U, S, Vt = np.linalg.svd(M)
    big = float(S[0])
    if big > 0 and S[1] > RANK_TOL * big:
        th = np.linspace(0.0, 2.0 * np.pi, points)
        circle = r * np.stack([np.cos(th), np.sin(th)], axis=1)
        t = np.linalg.solve(M, (circle - c).T).T
        t[-1] = t[0]
        return "ellipse", t, (t,)
    box = _extent_polygon(extent)
    if big == 0.0:
        if c @ c < r * r:
            return "all", box, ()
        return "empty", np.zeros((0, 2)), ()
    u, v = U[:, 0], Vt[0]
    a, b = float(c @ u), float(c @ U[:, 1])
    if abs(b) >= r:
        return "empty", np.zeros((0, 2)), ()
    h = np.sqrt(r * r - b * b)
    with np.errstate(over="ignore"):  # a nearly zero map: the strip spans the box (inf)
        s_lo, s_hi = (-a - h) / big, (-a + h) / big  # strip s_lo < v . t < s_hi
    outline = _clip_halfplane(box, v, s_lo, lower=True)
    outline = _clip_halfplane(outline, v, s_hi, lower=False)
    lines = tuple(line for line in (_line_in(box, v, s_lo), _line_in(box, v, s_hi)) if len(line))
    return "strip", outline, lines


def _extent_polygon(extent) -> np.ndarray:
    if extent is None:
        extent = (-1e3, -1e3, 1e3, 1e3)
    x0, y0, x1, y1 = map(float, extent)
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])


def _clip_halfplane(poly: np.ndarray, v, s, *, lower: bool) -> np.ndarray:
    """Sutherland-Hodgman: keep v.t >= s (lower) or v.t <= s of a convex polygon."""
    if not len(poly):
        return poly
    f = poly @ v - s
    if not lower:
        f = -f
    out = []
    for q in range(len(poly)):
        p0, p1, f0, f1 = poly[q], poly[(q + 1) % len(poly)], f[q], f[(q + 1) % len(poly)]
        if f0 >= 0:
            out.append(p0)
        if (f0 >= 0) != (f1 >= 0):
            out.append(p0 + (p1 - p0) * (f0 / (f0 - f1)))
    return np.array(out).reshape(-1, 2)


def _line_in(box: np.ndarray, v, s) -> np.ndarray:
    """The segment of the line v.t = s inside the convex polygon ``box``."""
    f = box @ v - s
    found = []
    for q in range(len(box)):
        p0, p1, f0, f1 = box[q], box[(q + 1) % len(box)], f[q], f[(q + 1) % len(box)]
        if f0 == 0:
            found.append(p0)
        elif (f0 < 0 < f1) or (f1 < 0 < f0):
            found.append(p0 + (p1 - p0) * (f0 / (f0 - f1)))
    if len(found) < 2:
        return np.zeros((0, 2))
    pts = np.array(found)
    d = np.array([-v[1], v[0]])
    proj = pts @ d
    return pts[[int(np.argmin(proj)), int(np.argmax(proj))]]


def _polygon_region_outline(region, origin, axes, extent):
    """(shape, outlines, boundary) in the slice of robot ``region.i`` meeting a
    polygon: the preimage of the polygon grown by the robot radius under
    t -> x. With a full-rank map the outline is that preimage and its points
    are exact boundary points; otherwise the region is a union of strips (or
    all / nothing) and no exact boundary is reported."""
    import shapely
    from shapely.geometry import Polygon as SPolygon, box as sbox

    b = region.b + region.A @ origin
    A = region.A[:, list(axes)]
    grown = SPolygon(region.vertices)
    if region.r > 0:
        grown = grown.buffer(region.r, quad_segs=32)
    U, S, Vt = np.linalg.svd(A)
    if S[0] > 0 and S[1] > RANK_TOL * S[0]:
        ring = np.asarray(grown.exterior.coords)
        t = np.linalg.solve(A, (ring - b).T).T
        return "polygon", [t], (t,)
    ext = sbox(*extent)
    if S[0] == 0:
        inside = grown.covers(shapely.Point(b))
        return ("all", [np.asarray(ext.exterior.coords)[:-1]], ()) if inside else ("empty", [], ())
    # Rank 1: x moves on a line as v.t varies; each piece of that line inside
    # the grown polygon is a strip of the slice.
    u, v = U[:, 0], Vt[0]
    corners = np.asarray(ext.exterior.coords)
    s_all = corners @ v
    line = shapely.LineString([b + S[0] * s_all.min() * u, b + S[0] * s_all.max() * u])
    hit = line.intersection(grown)
    outs = []
    for piece in getattr(hit, "geoms", [hit]):
        coords = np.asarray(shapely.get_coordinates(piece))
        if len(coords) < 2:
            continue
        s = (coords - b) @ u / S[0]
        out = _clip_halfplane(_extent_polygon(extent), v, float(s.min()), lower=True)
        outs.append(_clip_halfplane(out, v, float(s.max()), lower=False))
    return "strip", outs, ()


def _wall_region_outline(region, origin, axes, extent):
    g = float(region.g + region.a @ origin)
    a = np.asarray(region.a, dtype=float)[list(axes)]
    box = _extent_polygon(extent)
    if not np.any(a):
        return ("all", box) if g > 0 else ("empty", np.zeros((0, 2)))
    return "halfplane", _clip_halfplane(box, -a, g, lower=False)  # g + a.t > 0  <=>  -a.t < g
