"""The collision regions of the coordination space, as data, and the closed
form of the first contact along a straight motion (a disk's quadratic, an
edge capsule's slabs, the crossing parity of a polygon).

Each region is an open set of tau, robot ``i`` against a robot, an obstacle
or a wall; :mod:`planner.coordination.space` builds them and runs the
queries, vectorized over all regions at once.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Union

import numpy as np

from .._geometry import point_segment_distance as _point_segment_distance

__all__ = ["EllipticRegion", "PolygonRegion", "HalfSpaceRegion", "Region", "LegContact"]


@dataclass(frozen=True, eq=False)
class EllipticRegion:
    """{tau : |c + M tau| < r}: robot ``i`` meets robot / disk obstacle ``k``.

    ``kind`` is ``"robot"`` (``k`` a robot index) or ``"disk"`` (``k`` an
    index into ``scenario.obstacles``). ``c`` (2,), ``M`` (2, eta).
    """

    kind: str
    i: int
    k: int
    c: np.ndarray
    M: np.ndarray
    r: float

    def contains(self, tau) -> np.ndarray:
        """Whether tau (..., eta) lies in the open region."""
        d = self.c + np.asarray(tau, dtype=float) @ self.M.T
        return np.einsum("...k,...k->...", d, d) < self.r * self.r


@dataclass(frozen=True, eq=False)
class PolygonRegion:
    """Robot ``i`` (centre ``b + A tau``, radius ``r``) meets polygon ``k``
    (index into ``scenario.obstacles``; ``vertices`` (m, 2) counter-clockwise)."""

    i: int
    k: int
    vertices: np.ndarray
    b: np.ndarray
    A: np.ndarray
    r: float

    kind = "polygon"

    def contains(self, tau) -> np.ndarray:
        x = self.b + np.asarray(tau, dtype=float) @ self.A.T
        flat = x.reshape(-1, 1, 2)
        a, e = self.vertices, np.roll(self.vertices, -1, axis=0)
        inside = _crossing_parity(flat, a[None], e[None]).sum(axis=1) % 2 == 1
        dist = _point_segment_distance(flat, a[None], e[None]).min(axis=1)
        return (inside | (dist < self.r)).reshape(x.shape[:-1])


@dataclass(frozen=True, eq=False)
class HalfSpaceRegion:
    """{tau : g + a . tau > 0}: robot ``i`` crosses workspace wall ``wall``
    (``"xmin"``, ``"ymin"``, ``"xmax"`` or ``"ymax"``). ``a`` (eta,)."""

    i: int
    wall: str
    g: float
    a: np.ndarray

    kind = "wall"

    def contains(self, tau) -> np.ndarray:
        return self.g + np.asarray(tau, dtype=float) @ self.a > 0


Region = Union[EllipticRegion, PolygonRegion, HalfSpaceRegion]


@dataclass(frozen=True)
class LegContact:
    """Where a leg first enters a collision region.

    ``distance`` along the leg (``inf`` when it never does), and the region
    (``None`` when it never does).
    """

    distance: float
    region: Region | None


def _cross2(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _crossing_parity(p, a, e):
    """1 where the ray from p in +x crosses edge a->e (half-open rule)."""
    ya, ye = a[..., 1], e[..., 1]
    straddle = (ya > p[..., 1]) != (ye > p[..., 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = a[..., 0] + (p[..., 1] - ya) * (e[..., 0] - a[..., 0]) / (ye - ya)
    return (straddle & (xc > p[..., 0])).astype(int)


def _disk_entry(p, m, r2):
    """First s >= 0 with |p + s m|^2 < r2 (open disk), inf if none.

    Vectorized over leading axes; p, m (..., 2), r2 (...). Stable roots
    (no cancellation): for an approaching motion the entry is c / q.
    """
    a = np.einsum("...k,...k->...", m, m)
    b = 2.0 * np.einsum("...k,...k->...", p, m)
    c = np.einsum("...k,...k->...", p, p) - r2
    disc = b * b - 4.0 * a * c
    out = np.full(np.shape(c), np.inf)
    hit = (b < 0) & (disc > 0)
    q = 0.5 * (-b[hit] + np.sqrt(disc[hit]))  # > 0
    out[hit] = np.maximum(c[hit] / q, 0.0)
    out[c < 0] = 0.0
    return out


def _is_convex(vertices) -> bool:
    v = np.asarray(vertices, float)
    e = np.roll(v, -1, axis=0) - v
    return bool((_cross2(e, np.roll(e, -1, axis=0)) >= 0).all())


def _slab_interval(alpha, beta, lo, hi):
    """Open interval of s with lo < alpha + beta s < hi, as (s_lo, s_hi)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        s1 = (lo - alpha) / beta
        s2 = (hi - alpha) / beta
    s_lo = np.where(beta > 0, s1, s2)
    s_hi = np.where(beta > 0, s2, s1)
    still = beta == 0
    inside = (lo < alpha) & (alpha < hi)
    s_lo = np.where(still, np.where(inside, -np.inf, np.inf), s_lo)
    s_hi = np.where(still, np.where(inside, np.inf, -np.inf), s_hi)
    return s_lo, s_hi


def _capsule_entry(p, m, a, e, r):
    """First s >= 0 at which p + s m is within distance < r of segment a-e."""
    d = e - a
    length = np.hypot(d[..., 0], d[..., 1])
    t = d / length[..., None]
    nrm = np.stack([-t[..., 1], t[..., 0]], axis=-1)
    pa = p - a
    u_lo, u_hi = _slab_interval(np.einsum("...k,...k->...", pa, t),
                                np.einsum("...k,...k->...", m, t), 0.0, length)
    w_lo, w_hi = _slab_interval(np.einsum("...k,...k->...", pa, nrm),
                                np.einsum("...k,...k->...", m, nrm), -r, r)
    s_lo = np.maximum(np.maximum(u_lo, w_lo), 0.0)
    s_hi = np.minimum(u_hi, w_hi)
    rect = np.where(s_lo < s_hi, s_lo, np.inf)
    r2 = r * r
    return np.minimum(rect, np.minimum(_disk_entry(pa, m, r2), _disk_entry(p - e, m, r2)))
