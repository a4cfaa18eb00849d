"""The cost model every stage ranks candidate plans by.

The paper's plans switch the heading instantly and cost their duration. The
hardware pays more: a field that turns at most W rad/s
(``field.max_turn_rate``) needs |delta| / W seconds for every change of
heading delta (folded into [-pi/2, pi/2): u and -u with negated speeds are
the same motion), and a lab may charge S seconds per heading switch
(``field.switch_cost``) for the settling that follows one. The model's cost
of a control table is

    cost = moving + rotating + S * switches

* ``moving``: seconds of rows that do not turn;
* ``rotating``: seconds of rows that turn the field, plus, for every jump of
  heading the table still makes, the stop-and-turn rotation that jump needs
  (0 without a turn rate);
* ``switches``: changes of heading between consecutive straight rows (and
  from ``initial_heading`` to the first).

An instant-jump table is thus ranked at its stop-and-turn time
(:func:`planner.control.turning.stop_and_turn`, which the certificate
always accepts when it accepts the table), a table made by the turning stage
at its own duration (its rotations are rows); without a field and with S = 0
the cost is the duration, the paper's objective, exactly.

The stages (the repeated in-order schedule, the waves, the sweep, the choice
among one at a time, waves, sweep and the waypoint chain) compare
candidates with :meth:`CostModel.cost`; the plan file reports
:meth:`CostModel.breakdown` of the plan it stores.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import check_real
from .plan import Controls

__all__ = ["Cost", "CostModel", "fold_angle", "reduced_angle", "rotation_time"]

#: Headings closer than this (radians, after folding) are one heading.
SAME_HEADING = 1e-9


def fold_angle(delta):
    """An angle difference folded into [-pi/2, pi/2) (headings are equal mod pi)."""
    return np.mod(np.asarray(delta, dtype=float) + 0.5 * np.pi, np.pi) - 0.5 * np.pi


def reduced_angle(angle: float | None) -> float | None:
    """The same direction as ``angle`` in [-pi, pi] (None stays None): sine
    and cosine reduce any angle exactly, where ``angle + turn`` near 1e9
    would round every heading after it by 1e-7 rad (goals missed by as much).

    Examples
    --------
    >>> round(reduced_angle(1e9), 12) == round(float(np.arctan2(np.sin(1e9), np.cos(1e9))), 12)
    True
    """
    return None if angle is None else float(np.arctan2(np.sin(angle), np.cos(angle)))


def check_rate(max_turn_rate) -> float:
    """A turn rate: a finite number > 0."""
    return check_real(max_turn_rate, "max_turn_rate", minimum=0.0, strict=True)


def _jumps(controls: Controls, initial_heading: float | None) -> np.ndarray:
    """|folded heading jump| into each row of positive duration from the end
    of the one before (from ``initial_heading`` into the first; 0 when it is
    None)."""
    keep = controls.durations > 0
    starts = controls.headings[keep]
    if len(starts) == 0:
        return np.zeros(0)
    ends = (controls.headings + controls.turn_rates * controls.durations)[keep]
    start = reduced_angle(initial_heading)
    first = 0.0 if start is None else abs(float(fold_angle(starts[0] - start)))
    return np.concatenate([[first], np.abs(fold_angle(starts[1:] - ends[:-1]))])


def rotation_time(controls: Controls, max_turn_rate: float, initial_heading: float | None = None) -> float:
    """Seconds of rotation :func:`planner.control.turning.stop_and_turn` adds to ``controls``.

    Examples
    --------
    >>> import numpy as np
    >>> ctl = Controls([0.0, 3 * np.pi / 4], [1.0, 1.0], [[1.0], [1.0]])
    >>> round(rotation_time(ctl, 2.0), 6)  # pi/4 (the other way round), at 2 rad/s
    0.392699
    """
    rate = check_rate(max_turn_rate)
    return float(_jumps(controls, initial_heading).sum() / rate)


def count_heading_switches(controls: Controls, initial_heading: float | None = None) -> int:
    """Changes of heading (mod pi) between consecutive straight rows of
    positive duration, and from ``initial_heading`` to the first: what the
    field has to turn for, whether it jumps or rotates in rows of its own."""
    straight = (controls.durations > 0) & (controls.turn_rates == 0)
    h = controls.headings[straight]
    if len(h) == 0:
        return 0
    if initial_heading is not None:
        h = np.concatenate([[reduced_angle(initial_heading)], h])
    return int(np.count_nonzero(np.abs(fold_angle(np.diff(h))) > SAME_HEADING))


@dataclass(frozen=True)
class Cost:
    """A table's cost under a :class:`CostModel` and its parts (seconds)."""

    total: float  #: moving + rotating + switch_cost * switches
    moving: float  #: rows that do not turn the field
    rotating: float  #: rows that turn it, and the rotations its jumps still need
    switches: int  #: heading switches
    switch_cost: float  #: seconds charged per switch

    def as_dict(self) -> dict:
        return {"total": self.total, "moving": self.moving, "rotating": self.rotating,
                "switches": self.switches, "switch_cost": self.switch_cost}


@dataclass(frozen=True)
class CostModel:
    """How candidate plans are ranked: time with the field's rotations, plus
    ``switch_cost`` seconds per heading switch.

    Examples
    --------
    >>> import numpy as np
    >>> ctl = Controls([0.0, np.pi / 2], [1.0, 1.0], [[1.0], [1.0]])
    >>> CostModel().cost(ctl)  # the paper's objective: the duration
    2.0
    >>> CostModel(switch_cost=0.5).cost(ctl)
    2.5
    >>> c = CostModel(max_turn_rate=2.0).breakdown(ctl)  # a quarter turn at 2 rad/s
    >>> round(c.total, 6), round(c.rotating, 6), c.switches
    (2.785398, 0.785398, 1)
    """

    max_turn_rate: float | None = None
    initial_heading: float | None = None
    switch_cost: float = 0.0

    @classmethod
    def of(cls, scenario) -> "CostModel":
        """The model of ``scenario.field`` (the duration when it has none)."""
        f = scenario.field
        if f is None:
            return cls()
        return cls(f.max_turn_rate, f.initial_heading if f.turning else None, float(f.switch_cost))

    @property
    def is_time(self) -> bool:
        """True when the cost is the duration (no turn rate, no switch cost):
        the stages then rank plans as the paper does."""
        return self.max_turn_rate is None and self.switch_cost == 0

    def breakdown(self, controls: Controls) -> Cost:
        """The cost of ``controls`` and its parts."""
        turns = controls.turn_rates != 0
        turning_rows = float(np.sum(controls.durations[turns]))
        still_to_turn = (rotation_time(controls, self.max_turn_rate, self.initial_heading)
                         if self.max_turn_rate is not None else 0.0)
        switches = count_heading_switches(controls, self.initial_heading)
        total = controls.total_time + still_to_turn + self.switch_cost * switches
        return Cost(float(total), float(controls.total_time - turning_rows),
                    turning_rows + still_to_turn, switches, self.switch_cost)

    def cost(self, controls: Controls) -> float:
        """``breakdown(controls).total``; the duration itself when :attr:`is_time`."""
        if self.is_time:
            return controls.total_time
        return self.breakdown(controls).total

    def order_rank(self, headings):
        """How the search ranks orders of the same steps (headings ``headings``):
        ``rank(order)`` is the rotation and switch cost of running the steps
        in ``order`` (the moving time is the same for every order), or None
        when the model is the duration (then fewer legs, the paper's habit).

        Examples
        --------
        >>> import numpy as np
        >>> rank = CostModel(max_turn_rate=1.0).order_rank(np.array([0.0, 0.5, 1.0]))
        >>> round(rank([0, 2, 1]), 6), round(rank([0, 1, 2]), 6)  # back and forth turns more
        (1.5, 1.0)
        >>> CostModel().order_rank([0.0, 1.0]) is None
        True
        """
        if self.is_time:
            return None
        h = np.asarray(headings, dtype=float)
        rate, cost = self.max_turn_rate, self.switch_cost

        def rank(order) -> float:
            seq = h[np.asarray(order, dtype=int)]
            turns = np.abs(fold_angle(np.diff(seq)))
            switches = int(np.count_nonzero(turns > SAME_HEADING))
            return (float(turns.sum()) / rate if rate is not None else 0.0) + cost * switches

        return rank

    def cost_of_legs(self, legs) -> float:
        """The cost of a chain of legs (:class:`planner.control.plan.Leg`),
        applied in order; the sum of their durations when :attr:`is_time`."""
        legs = list(legs)
        if self.is_time:
            return float(sum(leg.cost for leg in legs))
        return self.cost(Controls.concatenate(Controls.from_schedule(leg.steps, leg.schedule)
                                              for leg in legs))
