"""The budget of one planning call: a deadline, a work allowance, and who gets which slice.

A :class:`Budget` is made once (by :func:`planner.solve` or ``planner plan``)
from the time limit (seconds of wall time) and the work limit (units of work
that do not depend on the machine) and passed down; every stage asks it for
its slice (:meth:`Budget.share`, :meth:`Budget.slice`, :meth:`Budget.less`)
and spends work into it. Whichever limit is reached first stops the stage.

Work is counted in *units*: one exact leg check of the search, one chunk of
bounded work between two :func:`check_deadline` calls (a certificate chunk
of rows x robot pairs, a broad-phase chunk, a roadmap chunk, a proof step,
...), one order tried, one leg tried. The same scenario, seed and work limit
spend the same units in the same order on any machine, so under a work limit
no decision depends on the clock: every reservation and share below is taken
in work (the ``SECONDS`` of a reservation are converted at
:data:`WORK_PER_SECOND`), and the clock only stops a stage when the time
limit, which always applies too, comes first.

The split, in one place (docs/budget.md has the same table):

=====================  ===========================================================
name                   slice
=====================  ===========================================================
``optimal``            :data:`OPTIMAL_SHARE` of the limit for the optimal search
                       (all of it with ``optimal_only``); the rest to the fallbacks
``certificate``        kept back from the optimal search for certifying its schedule:
                       :data:`CERT_RESERVE` plus :data:`CERT_RESERVE_ROWS` x the
                       in-order certificate; it may overrun by :data:`CERT_GRACE`
``repeated``           :data:`REPEAT_CERT_SHARE` of what is left for the repeated
                       in-order schedule's certificate
``proof``              the search runs alone for :data:`PROOF_AFTER` (at most
                       :data:`PROOF_AFTER_SHARE` of its slice), then alternates with
                       the cell proof in doubling slices
``simplify``           at most :data:`SIMPLIFY_SHARE` of the search's slice
``verify``             :data:`VERIFY_RESERVE` kept for the search's final re-check
``bound``              :data:`BOUND_SHARE` of the fallbacks' time left: path bounds
``grouped``            :data:`GROUPED_SHARE` of the fallbacks' time left (less twice
                       the one-at-a-time plan's certificate and :data:`CHAIN_CERT`):
                       grouped legs on grid maps
``waves``              :data:`WAVES_SHARE` of the fallbacks' time left; a second
                       try needs :data:`SECOND_WAVES`
``leg``                one sweep leg: at most :data:`LEG`
``chain_certificate``  kept back for certifying the waypoint chain:
                       :data:`CHAIN_CERT_LEGS` x the in-order certificate plus
                       :data:`CHAIN_CERT`, at most :data:`CHAIN_CERT_SHARE`
``turning``            with a ``field``: :data:`TURNING_SHARE` of the limit
``writing``            ``planner plan`` keeps :data:`WRITE_RESERVE` plus
                       :data:`WRITE_PER_NUMBER` per number written (with a field
                       also :data:`WRITE_FIELD_SHARE` of the limit: the plan file's
                       certificate of the rotations)
=====================  ===========================================================
"""

from __future__ import annotations

import enum
import gc
import math
import sys
import time
from collections import deque
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Iterator

from .errors import DeadlineExceeded

__all__ = ["Amount", "Budget", "CheckGaps", "Limit", "Stage", "as_budget", "check_deadline",
           "deadline_after", "over", "past", "tracing_checks",
           "DEFAULT_WORK_LIMIT", "WORK_PER_SECOND"]


#: Units of work a second buys, nominally (benchmarks/bench_determinism.py
#: prints the rate: 400-450 units/s on the shared 2-core machines at a load
#: average of 10). Used only to express the reservations below in both
#: dimensions; no decision reads the clock through it.
WORK_PER_SECOND = 1_000.0
#: A work limit meant to fit in about 5 s here (most plans spend far less;
#: docs/budget.md has the measured figures).
DEFAULT_WORK_LIMIT = 3_000


class Stage(str, enum.Enum):
    """The stages that honour a budget (their names appear in messages)."""

    CERTIFICATE = "certificate"
    BROAD_PHASE = "broad phase"
    COORDINATION_SPACE = "coordination space"
    BLOCKING_REGION = "blocking-region proof"
    TRAPPING_REGIONS = "trapping-region proof"
    SEARCH = "search"
    ROADMAP = "roadmap"
    WAVES = "waves"
    STRAIGHT_LINES = "straight-line check"  #: the repeated in-order schedule's test
    TURNING = "turning"
    GROUPED = "grouped legs"
    ONE_AT_A_TIME = "one-at-a-time legs"  #: building the found one-at-a-time plan's legs
    MAP_READING = "map reading"


class Limit(str, enum.Enum):
    """Which limit ended a run (``stats.stopped_by``)."""

    TIME = "time"
    WORK = "work"


@dataclass(frozen=True)
class Amount:
    """A quantity of budget in both dimensions: seconds and work units."""

    seconds: float
    work: float

    @classmethod
    def of_seconds(cls, seconds: float) -> "Amount":
        """``seconds``, and the work they buy at :data:`WORK_PER_SECOND`.

        >>> Amount.of_seconds(0.5).work == 0.5 * WORK_PER_SECOND
        True
        """
        return cls(float(seconds), float(seconds) * WORK_PER_SECOND)

    def __add__(self, other: "Amount") -> "Amount":
        return Amount(self.seconds + other.seconds, self.work + other.work)

    def __mul__(self, k: float) -> "Amount":
        return Amount(k * self.seconds, k * self.work)

    __rmul__ = __mul__


# ---------------------------------------------------------------- the split
OPTIMAL_SHARE = 0.3
CERT_RESERVE = Amount.of_seconds(0.005)
CERT_RESERVE_ROWS = 2.0
CERT_GRACE = Amount.of_seconds(0.025)  #: at most 10% of the limit
REPEAT_CERT_SHARE = 0.2
PROOF_AFTER = Amount.of_seconds(0.05)
PROOF_AFTER_SHARE = 0.25
SIMPLIFY_SHARE = 0.25
SIMPLIFY_MIN = Amount.of_seconds(0.1)
VERIFY_RESERVE = Amount.of_seconds(0.005)
BOUND_SHARE = 0.15
WAVES_SHARE = 0.6
SECOND_WAVES = Amount.of_seconds(0.2)
GROUPED_SHARE = 0.6  #: of what is left after one at a time (less twice its certificate): grouped legs
PROBE_SHARE = 0.25  #: of the fallbacks' budget, for the first one-at-a-time plan's probe
LEG = Amount.of_seconds(0.05)
CHAIN_CERT_LEGS = 8
CHAIN_CERT_SHARE = 0.2
CHAIN_CERT = Amount.of_seconds(0.02)
TURNING_SHARE = 0.2
WRITE_RESERVE = Amount.of_seconds(0.02)
WRITE_FIELD_SHARE = 0.1  #: with a field, of the limit: the plan file re-certifies the rotations
WRITE_PER_NUMBER = Amount.of_seconds(1.5e-6)


class Budget:
    """What one stage may spend: a deadline (a :func:`time.perf_counter`
    value, or None) and a work allowance (units, or None).

    Work spent in a slice is spent in every budget it was cut from, so the
    budget made by :func:`planner.solve` counts the whole call. A slice
    stops on its own limits only (a grace slice may outlast its parent).

    Examples
    --------
    >>> b = Budget.of(work_limit=100)
    >>> child = b.share(0.3)
    >>> child.charge(30); child.exhausted(), b.exhausted(), b.spent
    (<Limit.WORK: 'work'>, None, 30)
    >>> b.work_left
    70.0
    """

    __slots__ = ("deadline", "allowance", "spent", "initial", "postponed", "_parent")

    def __init__(self, deadline: float | None = None, allowance: float | None = None,
                 parent: "Budget | None" = None, seconds: float | None = None):
        self.deadline = deadline
        self.allowance = allowance
        self.spent = 0
        self.postponed = 0.0  #: seconds of imports not charged (:meth:`postpone`)
        self._parent = parent
        #: what this budget held when it was made (for shares "of the limit")
        self.initial = Amount(math.inf if deadline is None else
                              (deadline - time.perf_counter() if seconds is None else seconds),
                              math.inf if allowance is None else allowance)

    @classmethod
    def of(cls, time_limit: float | None = None, work_limit: float | None = None,
           start: float | None = None) -> "Budget":
        """A root budget: ``time_limit`` seconds from ``start`` (default now)
        and ``work_limit`` units (None: that dimension is unlimited)."""
        return cls(deadline_after(time_limit, start),
                   None if work_limit is None else float(work_limit),
                   seconds=None if time_limit is None else float(time_limit))

    # --------------------------------------------------------------- state
    @property
    def by_work(self) -> bool:
        """Whether decisions are taken in work (a work limit was given)."""
        return self.allowance is not None

    @property
    def seconds_left(self) -> float:
        return math.inf if self.deadline is None else self.deadline - time.perf_counter()

    @property
    def work_left(self) -> float:
        return math.inf if self.allowance is None else self.allowance - self.spent

    def left(self) -> Amount:
        return Amount(self.seconds_left, self.work_left)

    def exhausted(self) -> Limit | None:
        """Which of this budget's own limits is reached (work first: it is
        the one that does not depend on the machine), or None."""
        if _TRACE is not None:
            _TRACE.tick()
        if self.allowance is not None and self.spent >= self.allowance:
            return Limit.WORK
        if self.deadline is not None and time.perf_counter() > self.deadline:
            return Limit.TIME
        return None

    def charge(self, units: int = 1) -> None:
        """Spend ``units`` of work here and in every budget this was cut from."""
        b: Budget | None = self
        while b is not None:
            b.spent += units
            b = b._parent

    def check(self, stage: Stage, units: int = 1) -> None:
        """Spend ``units``; raise :class:`DeadlineExceeded` for ``stage`` if a
        limit is reached."""
        self.charge(units)
        if self.exhausted() is not None:
            raise DeadlineExceeded(stage)

    def postpone(self, seconds: float) -> None:
        """Move the deadline of this budget and of every budget it was cut
        from ``seconds`` later: time that is not the planning's (importing
        a stage's modules, :mod:`planner.warmup`)."""
        b: Budget | None = self
        while b is not None:
            if b.deadline is not None:
                b.deadline += seconds
            b.postponed += seconds
            b = b._parent

    def mark(self) -> tuple[float, int]:
        """A point to measure from (:meth:`since`)."""
        return time.perf_counter(), self.spent

    def since(self, mark: tuple[float, int]) -> Amount:
        """The seconds and work spent here since ``mark``."""
        return Amount(time.perf_counter() - mark[0], self.spent - mark[1])

    def describe(self) -> str:
        """How messages name this budget's limit: ``"1.5 s"``, ``"40000 units of work"``."""
        parts = []
        if self.deadline is not None:
            parts.append(f"{self.initial.seconds:g} s")
        if self.allowance is not None:
            parts.append(f"{self.initial.work:.0f} units of work")
        return " / ".join(parts) or "no limit"

    def measure(self, amount: Amount) -> float:
        """The dimension decisions are taken in: work under a work limit,
        else seconds."""
        return amount.work if self.by_work else amount.seconds

    # -------------------------------------------------------------- slices
    def _cut(self, seconds: float, work: float, grace: float = 0.0) -> "Budget":
        """A slice of ``seconds`` and ``work``. Under a work limit the slice
        is of work alone: its deadline stays this budget's (plus ``grace``),
        so the clock stops it only when the time limit itself is reached."""
        exact = None  # the seconds a time slice was given, for its messages
        if self.deadline is None:
            deadline = None
        elif self.allowance is None:
            exact = max(seconds, 0.0)
            deadline = time.perf_counter() + exact
        else:
            deadline = max(self.deadline, time.perf_counter()) + grace if grace else self.deadline
        allowance = None if self.allowance is None else max(work, 0.0)
        return Budget(deadline, allowance, self, exact)

    def share(self, fraction: float, keep: Amount | None = None) -> "Budget":
        """A slice of ``fraction`` of what is left (after ``keep``)."""
        left = self.left()
        if keep is not None:
            left = Amount(left.seconds - keep.seconds, left.work - keep.work)
        return self._cut(fraction * left.seconds, fraction * left.work)

    def less(self, keep: Amount) -> "Budget":
        """Everything left but ``keep``."""
        return self.share(1.0, keep)

    def slice(self, amount: Amount) -> "Budget":
        """At most ``amount`` (and at most what is left)."""
        left = self.left()
        return self._cut(min(amount.seconds, left.seconds), min(amount.work, left.work))

    def extended(self, grace: Amount) -> "Budget":
        """What is left (if anything) plus ``grace``: a slice that may
        outlast this budget (a found plan is not thrown away for want of
        its certificate's last milliseconds)."""
        left = self.left()
        return self._cut(max(left.seconds, 0.0) + grace.seconds, max(left.work, 0.0) + grace.work,
                         grace.seconds)

    def __repr__(self) -> str:
        return (f"Budget(seconds_left={self.seconds_left:.3g}, spent={self.spent}, "
                f"allowance={self.allowance})")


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


def past(deadline: "float | Budget | None") -> bool:
    """Whether ``deadline`` (a perf_counter value or a :class:`Budget`) has passed.

    Examples
    --------
    >>> past(None), past(deadline_after(-1.0)), past(deadline_after(60.0))
    (False, True, False)
    """
    if isinstance(deadline, Budget):
        return deadline.exhausted() is not None
    if _TRACE is not None and deadline is not None:
        _TRACE.tick()
    return deadline is not None and time.perf_counter() > deadline


def over(deadline: "float | Budget | None", units: int = 1) -> bool:
    """:func:`past`, after charging a :class:`Budget` ``units`` of work (for
    loops that stop on their own rather than raise).

    >>> b = Budget.of(work_limit=2)
    >>> over(b), over(b), over(None)
    (False, True, False)
    """
    if isinstance(deadline, Budget):
        deadline.charge(units)
    return past(deadline)


def as_budget(deadline: "float | Budget | None") -> Budget:
    """``deadline`` as a :class:`Budget` (a perf_counter value: a budget of
    time alone)."""
    return deadline if isinstance(deadline, Budget) else Budget(deadline, None)


def check_deadline(deadline: "float | Budget | None", stage: Stage, units: int = 1) -> None:
    """Raise :class:`~planner.errors.DeadlineExceeded` for ``stage`` if
    ``deadline`` has passed; a :class:`Budget` is charged ``units`` of work
    first (one chunk of bounded work between two checks).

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
    if isinstance(deadline, Budget):
        deadline.check(stage, units)
    elif deadline is not None and past(deadline):
        raise DeadlineExceeded(stage)


# ------------------------------------------------- gaps between deadline checks
@dataclass
class Gap:
    """The largest gap that ended at one place: the CPU seconds
    (:func:`time.process_time`, which other processes do not inflate much),
    the wall seconds, and where the gap began (``module:function:line``)."""

    cpu: float = 0.0
    wall: float = 0.0
    since: str = ""
    count: int = 0
    gc: float = 0.0  #: CPU seconds of the gap spent collecting garbage


@dataclass
class CheckGaps:
    """The time between consecutive deadline checks, by the place of the
    check that ended it (``module:function``; :func:`tracing_checks`).

    A stage stops within one gap of its deadline, so the largest gap bounds
    its overrun; the CPU seconds of a gap hardly depend on the load, unlike
    the overrun itself. ``tick(where)`` marks a point that is not a check
    (a benchmark's "solve returned").
    """

    gaps: dict[str, Gap] = field(default_factory=dict)
    #: the last checks: (perf_counter, process_time, place), oldest first
    recent: deque[tuple[float, float, str]] = field(default_factory=lambda: deque(maxlen=4096))
    _last: tuple[float, float, str] | None = None

    collecting: float = 0.0  #: CPU seconds of garbage collection so far
    _gc_start: float = 0.0
    _gc_at_last: float = 0.0

    def tick(self, where: str | None = None) -> None:
        wall, cpu = time.perf_counter(), time.process_time()
        if where is None:
            where, line = _caller()
        else:
            line = where
        if self._last is not None:
            gap = self.gaps.setdefault(where, Gap())
            gap.count += 1
            if cpu - self._last[1] > gap.cpu:
                gap.cpu, gap.wall, gap.since = cpu - self._last[1], wall - self._last[0], self._last[2]
                gap.gc = self.collecting - self._gc_at_last
        self._last = (wall, cpu, line)
        self._gc_at_last = self.collecting
        self.recent.append((wall, cpu, where))

    def _on_gc(self, phase: str, _info: dict) -> None:
        if phase == "start":
            self._gc_start = time.process_time()
        else:
            self.collecting += time.process_time() - self._gc_start

    def restart(self) -> None:
        """Start the next gap now (the time since the last check was not
        the planning's: :meth:`Budget.postpone`)."""
        if self._last is not None:
            since = self._last[2].removesuffix(" (after imports)") + " (after imports)"
            self._last = (time.perf_counter(), time.process_time(), since)
            self._gc_at_last = self.collecting

    def after(self, moment: float) -> list[tuple[str, int, float]]:
        """The places checked after ``moment`` (a perf_counter value, e.g.
        the deadline), in the order first reached: (place, checks, CPU
        seconds from ``moment``'s last check before to the place's last)."""
        marks = list(self.recent)
        k = next((i for i, m in enumerate(marks) if m[0] > moment), len(marks))
        if k == len(marks):
            return []
        base = marks[k - 1][1] if k else marks[k][1]
        out: dict[str, list] = {}
        for _, cpu, where in marks[k:]:
            entry = out.setdefault(where, [0, 0.0])
            entry[0] += 1
            entry[1] = cpu - base
        return [(where, count, cpu) for where, (count, cpu) in out.items()]

    def worst(self, k: int = 5) -> list[tuple[str, Gap]]:
        """The ``k`` places whose largest gap took the most CPU time."""
        return sorted(self.gaps.items(), key=lambda item: -item[1].cpu)[:k]


_TRACE: CheckGaps | None = None
_HERE = (__file__, __file__.replace("budget.py", "deadline.py"))


def _caller() -> tuple[str, str]:
    """``module:function`` of the first frame outside this module and
    :mod:`planner.deadline`, and the same with ``:line``."""
    frame = sys._getframe(2)
    while frame.f_back is not None and frame.f_code.co_filename in _HERE:
        frame = frame.f_back
    place = f"{frame.f_globals.get('__name__')}:{frame.f_code.co_name}"
    return place, f"{place}:{frame.f_lineno}"


def not_planning() -> None:
    """The time since the last deadline check was not the planning's
    (imports: :func:`planner.warmup.warm_up_stack`): a traced gap
    (:func:`tracing_checks`) starts again now."""
    if _TRACE is not None:
        _TRACE.restart()


@contextmanager
def tracing_checks() -> Iterator[CheckGaps]:
    """Record the gaps between deadline checks while the block runs (for
    benchmarks: ``bench_big_maps.py --check-gaps``; checks cost a few
    microseconds more meanwhile).

    >>> with tracing_checks() as gaps:
    ...     b = Budget.of(work_limit=10)
    ...     for _ in range(3):
    ...         _ = over(b)
    >>> [(where, gap.count) for where, gap in gaps.worst()]
    [('planner.budget:<module>', 2)]
    """
    global _TRACE
    previous, _TRACE = _TRACE, CheckGaps()
    trace = _TRACE
    gc.callbacks.append(trace._on_gc)
    try:
        yield trace
    finally:
        gc.callbacks.remove(trace._on_gc)
        _TRACE = previous
