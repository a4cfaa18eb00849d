"""Checks of numbers at the public boundary, with one wording.

Every check names the offending item, says what it must be and what came:
``gap: must be a finite number >= 0, got int -1``,
``planner.seed: must be an integer >= 0 and < 2**64, got float 1.5``,
``--dt: must be a finite number > 0, got the string 'x'``. A bad value raises
``error`` (:class:`planner.errors.InputError` for a library argument,
:class:`planner.errors.ScenarioError` for a scenario entry, which keeps the
field and the reason apart). :func:`real_reason` and :func:`integer_reason`
give the reason alone (the CLI's argparse types use them).

numpy is not imported (``planner --help`` stays light): numpy's scalars
register as :mod:`numbers` types, so they are checked the same way.
"""

from __future__ import annotations

import math
import numbers
from typing import Mapping

from .errors import InputError, ScenarioError

__all__ = ["kind", "is_real", "is_finite", "real_reason", "integer_reason", "check_real", "check_integer",
           "check_number", "check_flag", "check_gap", "check_portfolio", "check_seed", "check_switch_cost",
           "check_time_limit", "check_work_limit", "MAX_CANDIDATES", "MAX_TIME_LIMIT", "MAX_WORK_LIMIT",
           "SEED_BOUND"]


def _plain(value):
    """A numpy scalar as the Python value it holds (messages say ``float 1.5``,
    never ``np.float64(1.5)``); anything else as it is."""
    return value.item() if type(value).__module__ == "numpy" and hasattr(value, "item") else value


def kind(value) -> str:
    """What ``value`` is, for a message: ``"float nan"``, ``"the string 'x'"``, ``"a list"``."""
    value = _plain(value)
    if isinstance(value, Mapping):
        return "a mapping"
    if isinstance(value, (list, tuple)):
        return "a list"
    if isinstance(value, str):
        return f"the string {value[:30]!r}"
    if value is None:
        return "nothing"
    if isinstance(value, int) and abs(value) >= 10 ** 20:  # the repr of 10**5000 is refused
        return f"an int of about {int(abs(value).bit_length() * math.log10(2)) + 1} digits"
    return f"{type(value).__name__} {value!r}"[:60]


def is_real(value) -> bool:
    """A real number (numpy's too), not a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _is_integer(value) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def is_finite(value) -> bool:
    """A real number (not a bool) that converts to a finite float."""
    if not is_real(value):
        return False
    try:
        return math.isfinite(float(value))
    except OverflowError:  # an int beyond the float range
        return False


def _bounds(minimum, strict: bool, maximum) -> str:
    text = "" if minimum is None else f" {'>' if strict else '>='} {minimum:g}"
    if maximum is not None:
        text += f"{' and' if text else ''} <= {maximum:g}"
    return text


def _reason(what: str, bounds: str, unit: str, value) -> str:
    return f"must be {what}{bounds}{f' ({unit})' if unit else ''}, got {kind(value)}"


def real_reason(value, *, minimum: float | None = None, strict: bool = False,
                maximum: float | None = None, unit: str = "") -> str | None:
    """Why ``value`` is not a finite number >= ``minimum`` (> with ``strict``)
    and <= ``maximum`` (each bound optional), or None when it is one.

    Examples
    --------
    >>> real_reason("x", minimum=0, strict=True)
    "must be a finite number > 0, got the string 'x'"
    >>> real_reason(0.5, minimum=0) is None
    True
    """
    v = float(value) if is_finite(value) else math.nan
    if math.isfinite(v) and (minimum is None or v > minimum or (not strict and v == minimum)) \
            and (maximum is None or v <= maximum):
        return None
    return _reason("a finite number", _bounds(minimum, strict, maximum), unit, value)


def integer_reason(value, *, minimum: int | None = None, maximum: int | None = None, unit: str = "",
                   bounds: str | None = None) -> str | None:
    """Why ``value`` is not an integer (not a bool) in [``minimum``,
    ``maximum``], or None when it is one; ``bounds`` words the range instead
    (``">= 0 and < 2**64"``)."""
    if _is_integer(value) and (minimum is None or value >= minimum) and (maximum is None or value <= maximum):
        return None
    return _reason("an integer", _bounds(minimum, False, maximum) if bounds is None else f" {bounds}", unit,
                   value)


def _raise(error: type[InputError], where: str, reason: str):
    if issubclass(error, ScenarioError):
        raise error(where, reason)
    raise error(f"{where}: {reason}")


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
    planner.errors.InputError: gap: must be a finite number >= 0, got int -1
    """
    reason = real_reason(value, minimum=minimum, strict=strict, maximum=maximum, unit=unit)
    if reason is not None:
        _raise(error, where, reason)
    return float(value)


def check_integer(value, where: str, *, minimum: int | None = None, maximum: int | None = None,
                  unit: str = "", bounds: str | None = None, error: type[InputError] = InputError) -> int:
    """``value`` as an int: an integer (not a bool) in [``minimum``, ``maximum``].

    Examples
    --------
    >>> check_integer(3, "robots", minimum=1)
    3
    """
    reason = integer_reason(value, minimum=minimum, maximum=maximum, unit=unit, bounds=bounds)
    if reason is not None:
        _raise(error, where, reason)
    return int(value)


def check_number(value, where: str, *, minimum: float | None = None, strict: bool = False,
                 maximum: float | None = None, unit: str = "") -> float:
    """:func:`check_real` for a scenario entry (raises :class:`ScenarioError`)."""
    return check_real(value, where, minimum=minimum, strict=strict, maximum=maximum, unit=unit,
                      error=ScenarioError)


def check_gap(value, where: str = "gap") -> float:
    """A relative gap: a finite number >= 0."""
    return check_real(value, where, minimum=0.0)


#: Longest time limit honoured (seconds, about 11.6 days); larger ones are
#: capped to it, so every timer and deadline stays in range.
MAX_TIME_LIMIT = 1e6

#: Seeds are integers in [0, SEED_BOUND).
SEED_BOUND = 2 ** 64


def check_time_limit(value, where: str = "planner.time_limit") -> float:
    """A time limit in seconds: a finite number > 0, capped at :data:`MAX_TIME_LIMIT`."""
    return min(check_number(value, where, minimum=0.0, strict=True, unit="seconds"), MAX_TIME_LIMIT)


#: Work limits are capped to this (units of work, :mod:`planner.budget`).
MAX_WORK_LIMIT = 10 ** 15


def check_work_limit(value, where: str = "planner.work_limit") -> int:
    """A work limit: an integer >= 1 (units of work), capped at :data:`MAX_WORK_LIMIT`."""
    return min(check_integer(value, where, minimum=1, unit="units of work", error=ScenarioError),
               MAX_WORK_LIMIT)


#: Most candidates one portfolio may run (:mod:`planner.portfolio`).
MAX_CANDIDATES = 64


def check_portfolio(value, where: str = "planner.portfolio") -> int:
    """A number of portfolio candidates: an integer in [1, MAX_CANDIDATES] (1: none)."""
    return check_integer(value, where, minimum=1, maximum=MAX_CANDIDATES, unit="candidates",
                         error=ScenarioError)


def check_seed(value, where: str = "planner.seed") -> int:
    """A random seed: an integer in [0, 2**64).

    Examples
    --------
    >>> check_seed(-1)
    Traceback (most recent call last):
    ...
    planner.errors.ScenarioError: planner.seed: must be an integer >= 0 and < 2**64, got int -1
    """
    return check_integer(value, where, minimum=0, maximum=SEED_BOUND - 1, bounds=">= 0 and < 2**64",
                         error=ScenarioError)


def check_flag(value, where: str) -> bool:
    """A true / false option (a bool, not a string or a number)."""
    if not isinstance(_plain(value), bool):
        raise ScenarioError(where, f"must be true or false, got {kind(value)}")
    return bool(value)


def check_switch_cost(value, where: str = "switch_cost") -> float:
    """Seconds per heading switch: a finite number >= 0."""
    return check_number(value, where, minimum=0.0, unit="seconds")
