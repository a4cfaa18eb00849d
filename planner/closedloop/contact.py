"""Contacts along straight motions: the exact checks the simulator records
(:class:`ContactChecker`) and the number checks the closed loop's settings
share. Both :mod:`.feedback` (the simulation) and :mod:`.replan` (the
policy's clearance and margins) use them, so neither imports the other's
internals.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely

from .._checks import check_real
from ..problem.scenario import DiskObstacle, Scenario

__all__ = ["CONTACT_TOL", "Contact", "ContactChecker", "check_nonneg", "check_positive"]

#: Overlap (relative to the scene's extent, ``Scenario.frame``) below which disks only
#: touch: touching is allowed, as in :mod:`planner.certificate`.
CONTACT_TOL = 1e-9


def check_nonneg(name: str, value, maximum: float = math.inf, *, positive: bool = False) -> float:
    """A finite number >= 0 (> 0 when ``positive``), at most ``maximum`` (planner/_checks.py)."""
    return check_real(value, name, minimum=0.0, strict=positive,
                      maximum=None if maximum == math.inf else maximum)


def check_positive(name: str, value) -> float:
    return check_nonneg(name, value, positive=True)


@dataclass(frozen=True)
class Contact:
    """The first contact met along a simulated trajectory.

    ``kind`` is ``"robot-robot"``, ``"robot-obstacle"`` or ``"robot-workspace"``;
    ``first`` is a robot name and ``second`` a robot name, ``obstacles[k]`` or
    ``workspace``.
    """

    time: float
    kind: str
    first: str
    second: str

    def __str__(self) -> str:
        return f"{self.kind} contact {self.first} / {self.second} at t = {self.time:.6g}"




class ContactChecker:
    """Exact first-contact test along straight per-robot segments.

    Robot-robot and robot-disk distances along a sample are quadratics in
    time, so their first root is exact; polygon contacts use shapely on the
    swept segment and bisect the (monotone) prefix test; walls are linear.
    """

    def __init__(self, scenario: Scenario):
        self.names = [r.name for r in scenario.robots]
        self.radii = np.asarray(scenario.radii, dtype=float)
        self.workspace = scenario.workspace
        self.disks = [(k, o) for k, o in enumerate(scenario.obstacles) if isinstance(o, DiskObstacle)]
        self.polygons = [(k, shapely.Polygon(o.vertices)) for k, o in enumerate(scenario.obstacles)
                         if hasattr(o, "vertices")]
        for _, poly in self.polygons:
            shapely.prepare(poly)
        self._polys = np.array([poly for _, poly in self.polygons], dtype=object)
        self.tol = scenario.frame.tolerance(CONTACT_TOL)

    def clearance(self, p: np.ndarray) -> float:
        """The smallest gap of the configuration ``p`` (n, 2), as
        ``sweep(0, 0, p, p)[1]`` gives it, every polygon in one vectorized
        call (a replan reads it at every measurement)."""
        gaps = [math.inf]
        n = len(p)
        if n > 1:
            i, j = np.triu_indices(n, 1)
            gaps.append(float(np.min(np.hypot(*(p[i] - p[j]).T) - self.radii[i] - self.radii[j])))
        for _, obs in self.disks:
            gaps.append(float(np.min(np.hypot(*(p - obs.center).T) - self.radii - obs.radius)))
        if self.polygons:
            gaps.append(float(np.min(shapely.distance(shapely.points(p)[:, None], self._polys[None, :])
                                     - self.radii[:, None])))
        if self.workspace is not None:
            xmin, ymin, xmax, ymax = self.workspace.bounds
            gaps.append(float(np.min(np.stack([p[:, 0] - xmin, xmax - p[:, 0], p[:, 1] - ymin,
                                               ymax - p[:, 1]], axis=1) - self.radii[:, None])))
        return min(gaps)

    def first(self, t0: float, dt: float, p0: np.ndarray, p1: np.ndarray) -> Contact | None:
        """Earliest contact for motion p0 -> p1 (n, 2) over [t0, t0 + dt]."""
        contacts, _ = self.sweep(t0, dt, p0, p1)
        return min(contacts, key=lambda c: c.time) if contacts else None

    def sweep(self, t0: float, dt: float, p0: np.ndarray, p1: np.ndarray) -> tuple[list[Contact], float]:
        """Every pair in contact during motion p0 -> p1 over [t0, t0 + dt]
        (each at its first contact time), and the smallest gap of the motion."""
        hits: list[tuple[float, str, str, str]] = []
        gaps = [math.inf]
        d0, dv = p0, p1 - p0
        n = len(p0)
        # Robot-robot: |D + s E|^2 = R^2 for s in [0, 1].
        if n > 1:
            i, j = np.triu_indices(n, 1)
            reach = self.radii[i] + self.radii[j]
            s = _first_root(d0[i] - d0[j], dv[i] - dv[j], reach, self.tol)
            hits += [(s[k], "robot-robot", self.names[i[k]], self.names[j[k]])
                     for k in np.flatnonzero(np.isfinite(s))]
            gaps.append(float(np.min(_min_distance(d0[i] - d0[j], dv[i] - dv[j]) - reach)))
        for k, obs in self.disks:
            s = _first_root(d0 - obs.center, dv, self.radii + obs.radius, self.tol)
            hits += [(s[r], "robot-obstacle", self.names[r], f"obstacles[{k}]")
                     for r in np.flatnonzero(np.isfinite(s))]
            gaps.append(float(np.min(_min_distance(d0 - obs.center, dv) - self.radii - obs.radius)))
        if self.polygons:  # every robot against every polygon in one vectorized call
            seg = _segments(p0, p1)[:, None]
            dist = shapely.distance(seg, self._polys[None, :])  # (n, P)
            touching = (dist < self.radii[:, None] - self.tol) | (
                shapely.intersects(seg, self._polys[None, :])
                & ~shapely.touches(seg, self._polys[None, :]))
            for q, r in zip(*np.nonzero(touching.T)):  # polygon by polygon, as listed
                k, poly = self.polygons[q]
                hits.append((_bisect_polygon(p0[r], p1[r], self.radii[r], poly, self.tol),
                             "robot-obstacle", self.names[r], f"obstacles[{k}]"))
            gaps.append(float(np.min(dist - self.radii[:, None])))
        if self.workspace is not None:
            s = _first_wall(p0, p1, self.radii, self.workspace.bounds, self.tol)
            hits += [(s[r], "robot-workspace", self.names[r], "workspace")
                     for r in np.flatnonzero(np.isfinite(s))]
            xmin, ymin, xmax, ymax = self.workspace.bounds
            for p in (p0, p1):  # the box is convex: the ends of a segment are its worst points
                gaps.append(float(np.min(np.stack([p[:, 0] - xmin, xmax - p[:, 0], p[:, 1] - ymin,
                                                   ymax - p[:, 1]], axis=1) - self.radii[:, None])))
        return [Contact(float(t0 + s * dt), kind, a, b) for s, kind, a, b in hits], min(gaps)


def _segments(p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
    """Shapely segments p0_i -> p1_i, points where a robot did not move."""
    moved = np.any(p0 != p1, axis=1)
    geoms = shapely.points(p0)
    if moved.any():
        geoms[moved] = shapely.linestrings(np.stack([p0[moved], p1[moved]], axis=1))
    return geoms


def _min_distance(d: np.ndarray, e: np.ndarray) -> np.ndarray:
    """min over s in [0, 1] of |d + s e| (rows of (m, 2) arrays), exact."""
    a = np.einsum("ij,ij->i", e, e)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(a > 0, -np.einsum("ij,ij->i", d, e) / np.where(a > 0, a, 1.0), 0.0)
    q = d + np.clip(s, 0.0, 1.0)[:, None] * e
    return np.hypot(q[:, 0], q[:, 1])


def _first_root(d: np.ndarray, e: np.ndarray, reach: np.ndarray, tol: float) -> np.ndarray:
    """Smallest s in [0, 1] with |d + s e| < reach - tol, NaN if none. (m,)"""
    reach = np.broadcast_to(reach, (len(d),)) - tol
    a = np.einsum("ij,ij->i", e, e)
    b = 2.0 * np.einsum("ij,ij->i", d, e)
    c = np.einsum("ij,ij->i", d, d) - np.where(reach > 0, reach, 0.0) ** 2
    out = np.full(len(d), np.nan)
    inside = (c < 0) & (reach > 0)
    out[inside] = 0.0
    disc = b * b - 4 * a * c
    ok = ~inside & (reach > 0) & (a > 0) & (disc > 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = (-b - np.sqrt(np.where(ok, disc, 0.0))) / np.where(ok, 2 * a, 1.0)
    hit = ok & (s >= 0) & (s <= 1)
    out[hit] = s[hit]
    return out


def _first_wall(p0, p1, radii, bounds, tol) -> np.ndarray:
    """Smallest s in [0, 1] at which a disk leaves the box, NaN if none. (n,)"""
    xmin, ymin, xmax, ymax = bounds
    lo = np.array([xmin, ymin]) + radii[:, None] - tol
    hi = np.array([xmax, ymax]) - radii[:, None] + tol
    out = np.full(len(p0), np.nan)
    dv = p1 - p0
    with np.errstate(invalid="ignore", divide="ignore"):
        s_lo = np.where(p1 < lo, (lo - p0) / dv, np.inf)
        s_hi = np.where(p1 > hi, (hi - p0) / dv, np.inf)
    s_lo = np.where(p0 < lo, 0.0, s_lo)
    s_hi = np.where(p0 > hi, 0.0, s_hi)
    s = np.minimum(s_lo, s_hi).min(axis=1)
    hit = np.isfinite(s)
    out[hit] = np.clip(s[hit], 0.0, 1.0)
    return out


def _touches_polygon(geom, poly, radius, tol):
    """Disk of ``radius`` swept along ``geom`` overlaps ``poly`` by more than
    ``tol`` (a point robot overlaps when it enters the interior)."""
    return (shapely.distance(geom, poly) < radius - tol) | (
        shapely.intersects(geom, poly) & ~shapely.touches(geom, poly))


def _bisect_polygon(a, b, radius, poly, tol, iters: int = 40) -> float:
    """First s in [0, 1] at which the prefix a -> a + s (b - a) overlaps
    ``poly`` (the prefix test is monotone in s)."""
    def touches(s):
        end = a + s * (b - a)
        geom = shapely.Point(a) if s == 0 else shapely.LineString([a, end])
        return bool(_touches_polygon(geom, poly, radius, tol))

    if touches(0.0):
        return 0.0
    lo, hi = 0.0, 1.0
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if touches(mid) else (mid, hi)
    return hi
