"""Arrays at the public boundary: read-only copies, and numbers checked to be numbers."""

from __future__ import annotations

from typing import Callable

import numpy as np

from .errors import InputError

__all__ = ["read_only", "real_array", "plain"]


def plain(value):
    """``value`` with numpy scalars turned into Python ones, so that messages
    show ``1.5``, never ``np.float64(1.5)``."""
    return value.item() if isinstance(value, np.generic) else value


def read_only(a, dtype=float) -> np.ndarray:
    """A read-only copy of ``a`` as an array of ``dtype`` (``a`` itself when it
    is already a read-only array of ``dtype`` owning its memory: no one can
    change it, and a control table of 1e5 robots is not copied again)."""
    if isinstance(a, np.ndarray) and a.dtype == dtype and a.flags.owndata and not a.flags.writeable:
        return a
    arr = np.array(a, dtype=dtype)
    arr.setflags(write=False)
    return arr


def _input_error(where: str, reason: str) -> Exception:
    return InputError(f"{where}: {reason}")


def real_array(value, where: str, fail: Callable[[str, str], Exception] = _input_error, *,
               copy: bool = True) -> np.ndarray:
    """``value`` as a float array, refusing what only looks like numbers.

    Strings (``"1"``), booleans, complex numbers, masked arrays (the mask would
    be dropped silently), ragged lists and integers beyond the float range
    (``10**400``) raise ``fail(where, reason)`` (an :class:`InputError` by
    default). Finiteness is the caller's to check, naming the row. With
    ``copy=False`` a float array is returned as it is.

    Examples
    --------
    >>> real_array([[1, 2], [3, 4.5]], "z").tolist()
    [[1.0, 2.0], [3.0, 4.5]]
    >>> real_array([["1", "0"]], "z")
    Traceback (most recent call last):
    ...
    planner.errors.InputError: z: not an array of numbers (strings)
    """
    if isinstance(value, np.ma.MaskedArray):
        raise fail(where, "not an array of numbers (a masked array: fill or drop the masked entries)")
    if isinstance(value, (str, bytes)):
        raise fail(where, "not an array of numbers (a string)")
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError, OverflowError):
        raise fail(where, "not an array of numbers (ragged or not numeric)") from None
    kind = arr.dtype.kind
    if kind in "US":
        raise fail(where, "not an array of numbers (strings)")
    if kind == "b":
        raise fail(where, "not an array of numbers (booleans)")
    if kind == "c":
        raise fail(where, "not an array of numbers (complex)")
    if kind == "O":
        for x in arr.ravel():
            if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, float, np.integer, np.floating)):
                raise fail(where, f"not an array of numbers ({type(x).__name__})")
    elif kind not in "iuf":
        raise fail(where, f"not an array of numbers ({arr.dtype})")
    try:
        return np.array(arr, dtype=float) if copy else np.asarray(arr, dtype=float)
    except OverflowError:
        raise fail(where, "not an array of numbers (a number too large for float64)") from None
    except (TypeError, ValueError):
        raise fail(where, "not an array of numbers (ragged or not numeric)") from None
