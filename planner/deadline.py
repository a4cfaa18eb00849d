"""Deadlines: every stage of planning stops when the time limit is reached.

A deadline is a :func:`time.perf_counter` value (``None``: no deadline).
Long stages call :func:`check_deadline` between chunks of bounded work, so
they stop within a chunk of the deadline; a stage that runs out raises
:class:`~planner.errors.DeadlineExceeded` naming itself, and
:func:`planner.solve` turns that into a ``not_found`` plan whose message
says which stage ran out.
"""

from __future__ import annotations

import enum
import time

from .errors import DeadlineExceeded

__all__ = ["Stage", "check_deadline", "deadline_after", "past"]


class Stage(str, enum.Enum):
    """The stages that honour a deadline (their names appear in messages)."""

    CERTIFICATE = "certificate"
    BROAD_PHASE = "broad phase"
    COORDINATION_SPACE = "coordination space"
    BLOCKING_REGION = "blocking-region proof"
    TRAPPING_REGIONS = "trapping-region proof"
    SEARCH = "search"
    ROADMAP = "roadmap"
    WAVES = "waves"
    STRAIGHT_LINES = "straight-line check"  #: the repeated in-order schedule's test


def deadline_after(seconds: float | None, start: float | None = None) -> float | None:
    """The deadline ``seconds`` after ``start`` (default: now); None stays None.

    Examples
    --------
    >>> deadline_after(None) is None
    True
    >>> deadline_after(2.0, start=10.0)
    12.0
    """
    if seconds is None:
        return None
    return (time.perf_counter() if start is None else start) + float(seconds)


def past(deadline: float | None) -> bool:
    """Whether ``deadline`` has passed.

    Examples
    --------
    >>> past(None), past(deadline_after(-1.0)), past(deadline_after(60.0))
    (False, True, False)
    """
    return deadline is not None and time.perf_counter() > deadline


def check_deadline(deadline: float | None, stage: Stage) -> None:
    """Raise :class:`~planner.errors.DeadlineExceeded` for ``stage`` if
    ``deadline`` has passed.

    Examples
    --------
    >>> import time
    >>> from planner.errors import DeadlineExceeded
    >>> check_deadline(None, Stage.SEARCH)  # no deadline: never raises
    >>> try:
    ...     check_deadline(time.perf_counter() - 1.0, Stage.BROAD_PHASE)
    ... except DeadlineExceeded as exc:
    ...     print(exc.stage.value)
    broad phase
    """
    if deadline is not None and time.perf_counter() > deadline:
        raise DeadlineExceeded(stage)
