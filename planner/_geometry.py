"""Small planar geometry shared by the planning modules (not by the
certificate, which keeps its own so that it shares no code with them)."""

from __future__ import annotations

import numpy as np

__all__ = ["point_segment_distance"]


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
