"""Small planar geometry shared by the planning modules (not by the
certificate, which keeps its own so that it shares no code with them)."""

from __future__ import annotations

import numpy as np

__all__ = ["ALL_PAIRS_UP_TO", "near_pairs", "point_segment_distance", "rings", "stacked_rings"]

#: Up to this many points, :func:`near_pairs` measures every pair (no k-d
#: tree, so no scipy.spatial import, which costs start-up time).
ALL_PAIRS_UP_TO = 256


def point_segment_distance(p, a, e) -> np.ndarray:
    """Distance from points ``p`` to segments ``a e``, (..., 2) each,
    broadcasting over the leading axes; a zero-length segment is its point.

    Examples
    --------
    >>> float(point_segment_distance(np.array([1.0, 1.0]), np.zeros(2), np.array([2.0, 0.0])))
    1.0
    """
    d = e - a
    L2 = np.einsum("...k,...k->...", d, d)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(L2 > 0, np.einsum("...k,...k->...", p - a, d) / L2, 0.0)
    t = np.clip(t, 0.0, 1.0)
    q = a + t[..., None] * d
    return np.sqrt(np.einsum("...k,...k->...", p - q, p - q))


def near_pairs(points, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Index arrays (i < j, in lexicographic order) of the pairs of
    ``points`` (n, 2) closer than ``radius``.

    Examples
    --------
    >>> i, j = near_pairs(np.array([[0.0, 0.0], [1.0, 0.0], [5.0, 0.0]]), 2.0)
    >>> i.tolist(), j.tolist()
    ([0], [1])
    """
    n = len(points)
    if n <= ALL_PAIRS_UP_TO:
        i, j = np.triu_indices(n, 1)
        keep = np.hypot(*(points[i] - points[j]).T) < radius
        return i[keep], j[keep]
    from scipy.spatial import cKDTree

    pairs = cKDTree(points).query_pairs(radius, output_type="ndarray").reshape(-1, 2)
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
    return pairs[:, 0], pairs[:, 1]


def rings(polygons) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """All vertices of ``polygons`` (a list of (m_k, 2) arrays) in one array,
    the index of each vertex's successor on its ring, and each ring's first
    index and size: edges of thousands of polygons at once."""
    sizes = np.array([len(p) for p in polygons], dtype=np.int64)
    verts = np.concatenate(polygons) if len(polygons) else np.zeros((0, 2))
    return stacked_rings(verts, sizes)


def stacked_rings(verts: np.ndarray, sizes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`rings` of polygons already stacked: ``verts`` (N, 2), ``sizes`` (k,)
    (``Scenario.polygon_stack``: a map's, made once)."""
    sizes = np.asarray(sizes, dtype=np.int64)
    start = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    nxt = np.arange(len(verts)) + 1
    nxt[start + sizes - 1] = start
    return verts, nxt, start, sizes
