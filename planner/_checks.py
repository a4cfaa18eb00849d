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

__all__ = ["kind", "is_real", "is_finite", "check_real", "check_integer", "check_number", "check_flag",
           "check_gap", "check_portfolio", "check_seed", "check_switch_cost", "check_time_limit", "check_work_limit",
           "MAX_CANDIDATES", "MAX_TIME_LIMIT", "MAX_WORK_LIMIT", "SEED_BOUND"]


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


def check_gap(value, where: str = "gap") -> float:
    """A relative gap: a finite number >= 0."""
    return check_real(value, where, minimum=0.0)


def check_number(value, where: str) -> float:
    """A finite number (a scenario entry or a limit)."""
    if not is_real(value):
        raise ScenarioError(where, f"expected a number, got {kind(value)}")
    if not is_finite(value):
        raise ScenarioError(where, "must be finite")
    return float(value)


#: Longest time limit honoured (seconds, about 11.6 days); larger ones are
#: capped to it, so every timer and deadline stays in range.
MAX_TIME_LIMIT = 1e6

#: Seeds are integers in [0, SEED_BOUND).
SEED_BOUND = 2 ** 64


def check_time_limit(value, where: str = "planner.time_limit") -> float:
    """A time limit in seconds: a finite number > 0, capped at :data:`MAX_TIME_LIMIT`."""
    t = check_number(value, where)
    if not t > 0:
        raise ScenarioError(where, "must be > 0")
    return min(t, MAX_TIME_LIMIT)


#: Work limits are capped to this (units of work, :mod:`planner.budget`).
MAX_WORK_LIMIT = 10 ** 15


def check_work_limit(value, where: str = "planner.work_limit") -> int:
    """A work limit: an integer >= 1 (units of work), capped at :data:`MAX_WORK_LIMIT`."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ScenarioError(where, f"expected an integer (units of work), got {kind(value)}")
    if value < 1:
        raise ScenarioError(where, "must be >= 1")
    return int(min(value, MAX_WORK_LIMIT))


#: Most candidates one portfolio may run (:mod:`planner.portfolio`).
MAX_CANDIDATES = 64


def check_portfolio(value, where: str = "planner.portfolio") -> int:
    """A number of portfolio candidates: an integer in [1, MAX_CANDIDATES] (1: none)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ScenarioError(where, f"expected an integer (candidates), got {kind(value)}")
    if not 1 <= value <= MAX_CANDIDATES:
        raise ScenarioError(where, f"must be in [1, {MAX_CANDIDATES}]")
    return int(value)


def check_seed(value, where: str = "planner.seed") -> int:
    """A random seed: an integer in [0, 2**64)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ScenarioError(where, f"expected an integer, got {kind(value)}")
    if value < 0:
        raise ScenarioError(where, "must be >= 0")
    if value >= SEED_BOUND:
        raise ScenarioError(where, "must be < 2**64")
    return int(value)


def check_flag(value, where: str) -> bool:
    """A true / false option (a bool, not a string or a number)."""
    if not isinstance(value, (bool, np.bool_)):
        raise ScenarioError(where, f"expected true or false, got {kind(value)}")
    return bool(value)


def check_switch_cost(value, where: str = "switch_cost") -> float:
    """Seconds per heading switch: a finite number >= 0."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or value < 0:
        raise ScenarioError(where, f"expected a finite number >= 0 (seconds), got {value!r}")
    return float(value)
