"""The result: a frozen :class:`Plan`, its :class:`Status` and :class:`Stats`.

A plan is what :func:`planner.solve` returns and what a plan file stores.
Failure is a plan too (status ``not_found`` with a ``message``), never
``None``. The control table and schedule it carries are in
:mod:`planner.control.plan`.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from ._repr import summary_repr
from .control.plan import Controls, Piece
from .control.steps import StepPlan
from .problem.scenario import Scenario

__all__ = ["Status", "Stats", "Plan", "relative_gap"]


class Status(str, enum.Enum):
    """Outcome of planning."""

    OPTIMAL = "optimal"  #: collision-free, cost equal to the obstacle-free optimum
    FEASIBLE = "feasible"  #: collision-free but slower (waypoint fallback)
    NOT_FOUND = "not_found"  #: no collision-free plan; ``message`` says why

    @property
    def collision_free(self) -> bool:
        return self is not Status.NOT_FOUND


def relative_gap(cost: float, bound: float) -> float:
    """How far ``cost`` is above ``bound``, relative: cost / bound - 1 (0 when
    the bound is 0, as for a scene where nobody moves).

    Examples
    --------
    >>> relative_gap(1.5, 1.0), relative_gap(0.0, 0.0)
    (0.5, 0.0)
    """
    return cost / bound - 1.0 if bound > 0 else 0.0


@dataclass(frozen=True)
class Stats:
    """How the plan was found."""

    planner: str = ""
    time_s: float = 0.0
    collision_checks: int = 0
    switches: int = 0
    seed: int = 0
    extra: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Plan:
    """A planning result.

    ``steps`` is the optimal step plan of the whole displacement, ``schedule``
    the order in which pieces of those steps are applied (optimal plans), and
    ``controls`` the table to execute, valid for every status (for
    ``not_found`` it is the paper's in-order schedule, which collides).
    ``cost`` is the duration of ``controls``; ``optimal_cost`` = ``steps.cost``,
    the obstacle-free optimum perim(conv{+-z_i}) / 4; ``path_bound`` the
    largest time a robot alone needs along its shortest collision-free path
    at its top speed, L_i / b_i
    (:mod:`planner.fallback.bounds`; 0 when not computed); ``lower_bound`` =
    max(``optimal_cost``, ``path_bound``): no plan can be faster.
    """

    status: Status
    message: str
    scenario: Scenario
    steps: StepPlan
    schedule: tuple[Piece, ...]
    controls: Controls
    stats: Stats = field(default_factory=Stats)
    legs: tuple[Any, ...] = ()
    waypoints: tuple[np.ndarray, ...] = ()
    path_bound: float = 0.0

    __repr__ = summary_repr("status", "cost", "optimal_cost", "message", "scenario")

    @property
    def cost(self) -> float:
        return self.controls.total_time

    @property
    def optimal_cost(self) -> float:
        return self.steps.cost

    @property
    def lower_bound(self) -> float:
        """max(perim(conv{+-z_i / b_i}) / 4, max_i L_i / b_i): obstacles only slow
        robots down, and no robot beats its own shortest path at its top speed."""
        return max(self.steps.cost, float(self.path_bound))

    @property
    def lower_bound_gap(self) -> float:
        """cost / lower_bound - 1."""
        return relative_gap(self.cost, self.lower_bound)

    @property
    def worst_case_bound(self) -> float:
        return self.steps.worst_case_bound

    @property
    def optimality_gap(self) -> float | None:
        """cost / optimal cost - 1: exactly 0 for optimal plans, >= 0 for
        feasible ones, None for ``not_found`` (there is no plan to compare)."""
        if self.status is Status.NOT_FOUND:
            return None
        if self.status is Status.OPTIMAL or self.steps.cost == 0:
            return 0.0
        return max(relative_gap(self.cost, self.steps.cost), 0.0)

    @property
    def success(self) -> bool:
        return self.status.collision_free
