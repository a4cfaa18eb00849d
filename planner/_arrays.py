"""Read-only arrays: every array a frozen result stores is made with this."""

from __future__ import annotations

import numpy as np

__all__ = ["read_only"]


def read_only(a, dtype=float) -> np.ndarray:
    """A read-only copy of ``a`` as an array of ``dtype``."""
    arr = np.array(a, dtype=dtype)
    arr.setflags(write=False)
    return arr
