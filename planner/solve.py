"""Solve: scenario -> optimal steps -> collision-free schedule -> certified plan.

:func:`solve` is the *solve* of the problem / solve / result trio. It never
returns a plan with status ``optimal`` or ``feasible`` that the independent
certificate (:mod:`planner.certificate`) has not accepted.
"""

from __future__ import annotations

import time

from .certificate import certify
from .plan import Controls, Piece, Plan, Stats, Status
from .scenario import Scenario
from .steps import StepPlan, optimal_steps

__all__ = ["solve", "in_order_schedule", "count_switches"]


def in_order_schedule(steps: StepPlan) -> tuple[Piece, ...]:
    """The paper's schedule: each step once, in order of heading."""
    return tuple(Piece(j, float(t)) for j, t in enumerate(steps.durations))


def count_switches(schedule) -> int:
    """Heading switches: changes of step between consecutive pieces."""
    return sum(1 for a, b in zip(schedule, schedule[1:]) if a.step != b.step)


def solve(scenario: Scenario, *, time_limit: float | None = None, seed: int | None = None) -> Plan:
    """Plan a minimum-time, collision-free motion for ``scenario``.

    Parameters
    ----------
    scenario : Scenario
    time_limit : float, optional
        Seconds; defaults to ``scenario.planner.time_limit``.
    seed : int, optional
        Defaults to ``scenario.planner.seed``.

    Returns
    -------
    Plan
        Status ``optimal`` when a collision-free schedule of the optimal steps
        was found and certified, ``not_found`` otherwise (``message`` says
        why; ``controls`` then hold the in-order schedule).
    """
    time_limit = scenario.planner.time_limit if time_limit is None else float(time_limit)
    seed = scenario.planner.seed if seed is None else int(seed)
    t0 = time.perf_counter()
    steps = optimal_steps(scenario.displacements)
    schedule = in_order_schedule(steps)
    controls = Controls.from_schedule(steps, schedule)
    cert = certify(scenario, controls)
    elapsed = time.perf_counter() - t0
    stats = Stats(planner="in-order", time_s=elapsed, collision_checks=0,
                  switches=count_switches(schedule), seed=seed)
    if cert.ok:
        return Plan(Status.OPTIMAL, "the paper's in-order schedule is collision-free",
                    scenario, steps, schedule, controls, stats)
    return Plan(Status.NOT_FOUND, f"in-order schedule collides: {cert.violations[0]}",
                scenario, steps, schedule, controls, stats)
