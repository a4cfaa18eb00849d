"""Checks of numbers at the public boundary, with one wording.

Every check names the offending item and says what was expected:
``gap: expected a finite number >= 0, got float -1.0``. A bad value raises
``error`` (:class:`planner.errors.InputError` for a library argument,
:class:`planner.errors.ScenarioError` for a scenario entry, which keeps the
field and the reason apart).
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from .errors import InputError, ScenarioError

__all__ = ["kind", "is_real", "is_finite", "check_real", "check_integer", "check_flag", "check_gap"]


def kind(value) -> str:
    """What ``value`` is, for a message: ``"float nan"``, ``"the string 'x'"``, ``"a list"``."""
    if isinstance(value, np.generic):  # plain numbers in messages, never np.float64(...)
        value = value.item()
    if isinstance(value, Mapping):
        return "a mapping"
    if isinstance(value, (list, tuple)):
        return "a list"
    if isinstance(value, str):
        return f"the string {value[:30]!r}"
    if value is None:
        return "nothing"
    return f"{type(value).__name__} {value!r}"[:60]


def is_real(value) -> bool:
    """An int or float (numpy's too), not a bool."""
    return (isinstance(value, (int, float, np.integer, np.floating))
            and not isinstance(value, (bool, np.bool_)))


def is_finite(value) -> bool:
    """A real number (not a bool) that converts to a finite float."""
    if not is_real(value):
        return False
    try:
        return math.isfinite(float(value))
    except OverflowError:  # an int beyond the float range
        return False


def _fail(error: type[InputError], where: str, reason: str):
    if issubclass(error, ScenarioError):
        return error(where, reason)
    return error(f"{where}: {reason}")


def _bounds(minimum, strict: bool, maximum) -> str:
    text = "" if minimum is None else f" {'>' if strict else '>='} {minimum:g}"
    if maximum is not None:
        text += f"{' and' if text else ''} <= {maximum:g}"
    return text


def check_real(value, where: str, *, minimum: float | None = None, strict: bool = False,
               maximum: float | None = None, unit: str = "",
               error: type[InputError] = InputError) -> float:
    """``value`` as a float: a finite number >= ``minimum`` (> with ``strict``)
    and <= ``maximum`` (each bound optional); ``unit`` is named in the message.

    Examples
    --------
    >>> check_real(0.5, "gap", minimum=0)
    0.5
    >>> check_real(-1, "gap", minimum=0)
    Traceback (most recent call last):
    ...
    planner.errors.InputError: gap: expected a finite number >= 0, got int -1
    """
    v = float(value) if is_finite(value) else math.nan
    if not (math.isfinite(v) and (minimum is None or v > minimum or (not strict and v == minimum))
            and (maximum is None or v <= maximum)):
        unit = f" ({unit})" if unit else ""
        raise _fail(error, where, f"expected a finite number{_bounds(minimum, strict, maximum)}{unit}, "
                                  f"got {kind(value)}")
    return v


def check_integer(value, where: str, *, minimum: int | None = None, maximum: int | None = None,
                  unit: str = "", error: type[InputError] = InputError) -> int:
    """``value`` as an int: an integer (not a bool) in [``minimum``, ``maximum``].

    Examples
    --------
    >>> check_integer(3, "robots", minimum=1)
    3
    """
    ok = isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))
    if not (ok and (minimum is None or value >= minimum) and (maximum is None or value <= maximum)):
        unit = f" ({unit})" if unit else ""
        raise _fail(error, where, f"expected an integer{_bounds(minimum, False, maximum)}{unit}, "
                                  f"got {kind(value)}")
    return int(value)


def check_flag(value, where: str, *, error: type[InputError] = InputError) -> bool:
    """A true / false option (a bool, not a string or a number)."""
    if not isinstance(value, (bool, np.bool_)):
        raise _fail(error, where, f"expected true or false, got {kind(value)}")
    return bool(value)


def check_gap(value, where: str = "gap") -> float:
    """A relative gap: a finite number >= 0."""
    return check_real(value, where, minimum=0.0)
