"""The control table and schedules a plan is made of: :class:`Controls`,
:class:`Piece`, :class:`Leg` and the leg helpers (the result types,
:class:`~planner.result.Plan` and its status and stats, are in
:mod:`planner.result`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .._arrays import read_only as _ro, real_array
from .._repr import summary_repr
from ..budget import Budget, Stage
from ..problem.scenario import Scenario
from .steps import StepPlan, optimal_steps

__all__ = ["Piece", "Leg", "Controls", "count_switches", "heading_integral", "in_order_schedule",
           "chain_legs", "chain_controls", "one_at_a_time_configs"]


@dataclass(frozen=True)
class Piece:
    """One schedule entry: apply optimal step ``step`` (0-based) for ``duration``.

    ``leg`` says whose steps: 0 for an optimal plan (the plan's own steps);
    in a waypoint plan, the index of the :class:`Leg`.
    """

    step: int
    duration: float
    leg: int = 0


def count_switches(schedule) -> int:
    """Heading switches of a schedule: consecutive pieces of different steps
    (or legs); each is a field rotation on the real system."""
    return sum(1 for a, b in zip(schedule, schedule[1:]) if (a.leg, a.step) != (b.leg, b.step))


@dataclass(frozen=True)
class Leg:
    """One leg of a waypoint plan: optimal for its own displacement.

    All robots move from configuration ``start`` (n, 2) to ``goal`` (n, 2)
    with the optimal steps of ``start - goal`` in the order ``schedule``.
    """

    start: np.ndarray
    goal: np.ndarray
    steps: "StepPlan"
    schedule: tuple[Piece, ...]

    @property
    def cost(self) -> float:
        return self.steps.cost


def in_order_schedule(steps: StepPlan) -> tuple[Piece, ...]:
    """The paper's schedule: each step once, in order of heading."""
    return tuple(Piece(j, float(t)) for j, t in enumerate(steps.durations))


def chain_legs(configs, max_speeds=None, budget: Budget | None = None,
               stage: Stage = Stage.GROUPED, units: int = 1) -> tuple[Leg, ...]:
    """Legs between consecutive configurations (each (n, 2)), each executed by
    its own optimal steps (robots' top speeds ``max_speeds``) in the paper's
    order; ``budget``, when given, is checked (for ``stage``) at every leg,
    charged ``units`` of work each (0: the clock alone)."""
    legs = []
    for a, b in zip(configs[:-1], configs[1:]):
        if budget is not None:
            budget.check(stage, units)
        steps = optimal_steps(a - b, max_speeds)
        legs.append(Leg(a, b, steps, in_order_schedule(steps)))
    return tuple(legs)


def chain_controls(legs, budget: Budget | None = None, stage: Stage = Stage.GROUPED,
                   units: int = 1) -> "Controls":
    """The control table of a chain of legs, one after the other; ``budget``,
    when given, is checked (for ``stage``) at every leg, as in :func:`chain_legs`."""
    def table(leg):
        if budget is not None:
            budget.check(stage, units)
        return Controls.from_schedule(leg.steps, leg.schedule)

    return Controls.concatenate(table(leg) for leg in legs)


def one_at_a_time_configs(scenario: Scenario, moves) -> list[np.ndarray]:
    """Configurations after each segment of each move (robot i, its path with
    ``.points``), the moves one after the other."""
    pos = np.array(scenario.starts, dtype=float)
    configs = [pos.copy()]
    for i, path in moves:
        pts = path.points
        for p in pts[1:]:
            if np.array_equal(p, pos[i]):
                continue
            pos[i] = p
            configs.append(pos.copy())
    return configs


def heading_integral(headings, turn_rates, t) -> np.ndarray:
    """The integral of u(h + w tau) over tau in [0, t], shape (..., 2).

    A robot with constant signed speed s in a row of heading h and turn rate
    w moves by s times this vector after t seconds: a straight segment for
    w = 0, a circular arc of radius |s / w| otherwise. Written as
    t sinc(w t / 2) u(h + w t / 2), which is exact at w = 0 and loses no
    digits for small w t.

    Examples
    --------
    >>> heading_integral(0.0, 0.0, 2.0).tolist()
    [2.0, 0.0]
    >>> [round(float(c), 5) for c in heading_integral(0.0, np.pi, 1.0)]  # a half turn
    [0.0, 0.63662]
    """
    h, w, t = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (headings, turn_rates, t)))
    half = 0.5 * w * t
    length = t * np.sinc(half / np.pi)
    mid = h + half
    return np.stack([length * np.cos(mid), length * np.sin(mid)], axis=-1)


@dataclass(frozen=True, init=False)
class Controls:
    """The explicit control table a controller executes, one row per entry.

    ``headings`` (m,) radians, ``durations`` (m,) seconds, ``speeds`` (m, n)
    signed speeds (|speeds[k, i]| <= the robot's max_speed), robots in
    scenario order, ``turn_rates`` (m,) rad/s (default all 0). During row k
    the heading is ``headings[k] + turn_rates[k] * t`` (t from the row's
    start) and every robot i moves with velocity ``speeds[k, i]`` times the
    unit vector of that heading: straight when the turn rate is 0, a circular
    arc otherwise.
    """

    headings: np.ndarray
    durations: np.ndarray
    speeds: np.ndarray
    turn_rates: np.ndarray  # all 0 when not given

    __repr__ = summary_repr("total_time", "headings", "speeds")

    # Written out (not generated) so that the arguments may be any array-like
    # while the fields are always read-only float arrays.
    def __init__(self, headings: ArrayLike, durations: ArrayLike, speeds: ArrayLike,
                 turn_rates: ArrayLike | None = None):
        h = _ro(real_array(headings, "headings", copy=False)).reshape(-1)
        object.__setattr__(self, "headings", h)
        object.__setattr__(self, "durations",
                           _ro(real_array(durations, "durations", copy=False)).reshape(-1))
        s = real_array(speeds, "speeds", copy=False)  # _ro copies it (once)
        # An empty table keeps its robot count: reshape(0, -1) is ambiguous.
        cols = s.shape[-1] if len(h) == 0 and s.ndim == 2 else (0 if len(h) == 0 else -1)
        if not (s.ndim == 2 and len(h) and s.shape[0] == len(h)):  # a reshape is a view: a copy
            s = s.reshape(len(h), cols)
        object.__setattr__(self, "speeds", _ro(s))
        w = np.zeros(len(h)) if turn_rates is None else real_array(turn_rates, "turn_rates", copy=False)
        object.__setattr__(self, "turn_rates", _ro(w).reshape(-1))

    @property
    def turning(self) -> bool:
        """True when some row rotates the heading."""
        return bool(np.any(self.turn_rates != 0))

    @property
    def end_headings(self) -> np.ndarray:
        """Heading at the end of each row, shape (m,)."""
        return _ro(self.headings + self.turn_rates * self.durations)

    def __len__(self) -> int:
        return len(self.headings)

    @property
    def total_time(self) -> float:
        return float(np.sum(self.durations))

    @property
    def start_times(self) -> np.ndarray:
        """Start time of each row, shape (m,)."""
        return _ro(np.concatenate([[0.0], np.cumsum(self.durations)[:-1]]) if len(self) else [])

    def row_moves(self) -> np.ndarray:
        """Motion of each robot in each row, shape (m, n, 2)."""
        chord = heading_integral(self.headings, self.turn_rates, self.durations).reshape(-1, 2)
        return self.speeds[:, :, None] * chord[:, None, :]

    def displacement(self) -> np.ndarray:
        """Total motion of each robot over the table, shape (n, 2)."""
        chord = heading_integral(self.headings, self.turn_rates, self.durations).reshape(-1, 2)
        return self.speeds.T @ chord

    @classmethod
    def from_schedule(cls, steps: StepPlan, schedule) -> "Controls":
        """The table that applies ``schedule`` (pieces of ``steps``) in order."""
        idx = np.array([p.step for p in schedule], dtype=int)
        dur = np.array([p.duration for p in schedule], dtype=float)
        n = steps.n_robots
        # Straight from the compact speed profile: n may be 1e5.
        speeds = steps.step_speeds(idx).reshape(len(idx), n)
        if speeds.flags.owndata:
            speeds.setflags(write=False)  # fresh and ours: stored without a copy
        return cls(steps.headings[idx], dur, speeds)

    @classmethod
    def concatenate(cls, tables) -> "Controls":
        tables = list(tables)
        n = max((t.speeds.shape[1] for t in tables), default=0)
        return cls(
            np.concatenate([t.headings for t in tables]) if tables else [],
            np.concatenate([t.durations for t in tables]) if tables else [],
            np.concatenate([t.speeds for t in tables]) if tables else np.zeros((0, n)),
            np.concatenate([t.turn_rates for t in tables]) if tables else [],
        )
