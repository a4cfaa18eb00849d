"""Solve: scenario -> optimal steps -> collision-free schedule -> certified plan.

:func:`solve` is the *solve* of the problem / solve / result trio. It never
returns a plan with status ``optimal`` or ``feasible`` that the independent
certificate (:mod:`planner.certificate`) has not accepted.
"""

from __future__ import annotations

import time
from dataclasses import replace
from functools import partial

from . import budget as split
from ._checks import check_gap
from ._files import gc_frozen
from .budget import Amount, Budget
from .certificate import certify
from .errors import DeadlineExceeded
from .control.cost import CostModel
from .control.plan import Controls, count_switches
from .control.turning import plan_for_field
from .fallback.driver import DEFAULT_GAP, plan_fallback, with_first_plan_time
from .fallback.waypoints import pieces_across, plan_through_waypoints
from .result import Plan, Stats, Status, relative_gap
from .optimal import checked_settings, optimal_stage, solve_optimal, unplanned
from .problem.scenario import PlannerSettings, Scenario
from .warmup import Stack, warm_up, warm_up_stack

__all__ = ["solve", "unplanned"]


def solve(scenario: Scenario, *, time_limit: float | None = None, seed: int | None = None,
          optimal_only: bool | None = None, gap: float | None = None,
          work_limit: int | None = None) -> Plan:
    """Plan the fastest collision-free motion for ``scenario``.

    First :func:`planner.optimal.solve_optimal`: a collision-free schedule of the optimal
    steps, status ``optimal``, searched for at most
    :data:`planner.budget.OPTIMAL_SHARE` of the budget (all of it with
    ``optimal_only``). If it finds none, or proves none exists, the rest
    goes to the fallbacks, unless the start or the goal configuration is
    itself in collision (``Scenario.from_arrays`` does not check them; the
    scenario files do): then no plan of any kind exists, and ``not_found``
    comes back at once, ``stats.extra["in_collision"]`` saying what meets what.
    First :mod:`planner.fallback.driver`: a one-at-a-time plan on a roadmap
    of the free space (status ``feasible``, ``stats.extra["one_at_a_time"]``),
    improved until the budget is spent or until within ``gap`` of the lower bound
    max(perim/4, max_i L_i / b_i) (``plan.lower_bound``). When no one-at-a-time
    order is found, the waypoint fallback (:mod:`planner.fallback.waypoints`):
    a chain of legs, each optimal for its own displacement, status
    ``feasible`` with ``optimality_gap`` = cost / optimal cost - 1,
    certified as a whole; anytime, the best chain
    found by the time limit is kept, and ``stats.extra["gap_history"]``
    lists (seconds, gap) at each improvement.

    With a ``field`` (bounded turn rate) the plan is made with instant jumps
    in ``1 - TURNING_SHARE`` of the budget, then
    :func:`planner.control.turning.plan_for_field` adds the rotations.
    Every stage ranks its candidates by the field's cost model
    (:class:`planner.control.cost.CostModel`): the duration, plus the
    stop-and-turn rotations under a turn rate, plus ``field.switch_cost``
    seconds per heading switch; without a field, the duration alone.

    The modules planning needs are imported first (:func:`planner.warmup.warm_up`),
    before the clock starts: ``stats.extra["startup_s"]``. The budget
    (:mod:`planner.budget`) holds both limits; ``stats.extra["work"]`` is
    the work spent and ``stats.extra["stopped_by"]`` which limit, if any,
    ended the run (``"time"`` or ``"work"``).

    Parameters
    ----------
    scenario : Scenario
    time_limit : float, optional
        Seconds for the whole call (> 0; above ``MAX_TIME_LIMIT``, 1e6 s, it
        is capped); defaults to ``scenario.planner.time_limit``. It applies
        with a work limit too: whichever is reached first ends the run.
    seed : int, optional
        In [0, 2**64); defaults to ``scenario.planner.seed``.
    optimal_only : bool, optional
        Skip the fallback; defaults to ``scenario.planner.optimal_only``.
    gap : float, optional
        Stop improving a fallback plan once its cost is within ``gap``
        (relative) of the lower bound; default
        :data:`planner.fallback.driver.DEFAULT_GAP` (0.05).
    work_limit : int, optional
        Units of work (:mod:`planner.budget`; :data:`planner.budget.DEFAULT_WORK_LIMIT`
        usually fits in 5 s here); defaults to ``scenario.planner.work_limit``
        (None: no work limit). Under a work limit no decision depends on the
        clock: the same scenario, seed and work limit give the same plan on
        any machine, unless the time limit comes first.

    Raises
    ------
    InputError
        Naming the argument: not a Scenario, a time limit <= 0 or not a
        number, a seed that is not an integer >= 0, ``optimal_only`` not a
        bool, a work limit that is not an integer >= 1.
        :class:`ScenarioError` when float64 cannot resolve the scene
        (see :class:`planner.problem.scenario.Frame`).

    Examples
    --------
    >>> import planner
    >>> sc = planner.Scenario.from_arrays([[0.0, 0.0]], [[1.0, 1.0]])
    >>> plan = planner.solve(sc)
    >>> plan.status.value, round(plan.cost, 6)
    ('optimal', 1.414214)
    """
    time_limit, seed, optimal_only, work_limit = checked_settings(scenario, time_limit, seed,
                                                                  optimal_only, work_limit)
    gap = DEFAULT_GAP if gap is None else check_gap(gap)
    # Every check works relative to the scene's reference point; a scene that
    # float64 cannot resolve to its touching tolerance is refused, not guessed.
    scenario.frame.check_resolution()
    startup_s = warm_up(scenario)
    budget = Budget.of(time_limit, work_limit)  # the clock starts after the imports
    with gc_frozen():  # the collector's passes leave the scene's objects out
        plan = _solve(scenario, budget, seed, optimal_only, gap, CostModel.of(scenario))
    stopped = budget.exhausted()
    extra = dict(plan.stats.extra, startup_s=startup_s + budget.postponed, work=int(budget.spent),
                 stopped_by=None if stopped is None else stopped.value)
    # The plan records the settings actually used, not the scenario's defaults.
    used = scenario.with_settings(planner=PlannerSettings(time_limit, seed, optimal_only, work_limit))
    return replace(plan, scenario=used, stats=replace(plan.stats, extra=extra))


def _solve(scenario: Scenario, budget: Budget, seed: int, optimal_only: bool, gap: float,
           model: CostModel) -> Plan:
    """Every stage ranks its candidates by ``model`` (:mod:`planner.control.cost`)."""
    t0 = time.perf_counter()
    if scenario.field is not None and scenario.field.turning:
        # plan with instant jumps, ranked by their stop-and-turn time; then add the rotations
        instant = _solve(scenario.with_settings(field=None),
                         budget.slice((1 - split.TURNING_SHARE) * budget.initial),
                         seed, optimal_only, gap, model)
        return plan_for_field(replace(instant, scenario=scenario), certify=certify, budget=budget)
    # With the fallback on, an optimal search that finds nothing and proves
    # nothing must leave it time: it gets at most OPTIMAL_SHARE of the budget.
    share = 1.0 if optimal_only else split.OPTIMAL_SHARE
    optimal = budget.slice(share * budget.initial)  # a share of the limit
    limit_text = (budget.describe() if optimal_only else
                  f"{optimal.describe()} (its share of the {budget.describe()} limit)")
    plan = optimal_stage(scenario, optimal, seed, limit_text, model)
    optimal_s = time.perf_counter() - t0
    if plan.success or optimal_only:
        return plan
    if "in_collision" in plan.stats.extra:  # the start or the goal: no fallback can help
        return replace(plan, message=f"proved impossible: {plan.stats.extra['in_collision']}, so "
                                     f"no plan of any kind exists (no fallback tried)")
    if budget.exhausted():
        return _no_time_left(plan, "fallbacks")
    budget.postpone(warm_up_stack(Stack.FALLBACKS))  # imports are not the fallbacks' time
    fallback = plan_fallback(scenario, plan, deadline=budget, seed=seed, gap=gap, model=model)
    if fallback.plan is not None:
        return with_first_plan_time(fallback.plan, optimal_s)
    plan = replace(plan, message=f"{plan.message}; {fallback.message}")
    if budget.exhausted():
        return _no_time_left(plan, "waypoint fallback")
    return _solve_through_waypoints(scenario, plan, budget, seed, t0, model)


def _solve_through_waypoints(scenario: Scenario, plan: Plan, budget: Budget, seed: int,
                             t0: float, model: CostModel) -> Plan:
    """The waypoint fallback after ``plan`` (the optimal search's not_found plan)."""
    # Keep room to certify the chain as a whole: a few legs' worth of the
    # in-order certificate, at most CHAIN_CERT_SHARE of what is left.
    in_order = Amount(plan.stats.extra.get("certificate_s", 0.0),
                      plan.stats.extra.get("certificate_work", 0))
    wanted = split.CHAIN_CERT + split.CHAIN_CERT_LEGS * in_order
    left = budget.left()
    reserve = Amount(min(split.CHAIN_CERT_SHARE * left.seconds, wanted.seconds),
                     min(split.CHAIN_CERT_SHARE * left.work, wanted.work))
    remaining, phase_s = left.seconds, time.perf_counter() - t0
    legs_by_model = partial(solve_optimal, cost_model=model)
    found = plan_through_waypoints(scenario, legs_by_model, budget=budget.less(reserve),
                                   seed=seed, optimal_cost=plan.steps.cost)
    searched = f"{found.legs_searched} legs searched, {found.nodes - 1} waypoints kept"
    failed = replace(plan.stats, time_s=time.perf_counter() - t0,
                     collision_checks=plan.stats.collision_checks + found.collision_checks)
    if not found.found:
        return replace(plan, stats=failed, message=f"{plan.message}; the waypoint fallback "
                       f"found no collision-free plan in {_spent_text(budget, remaining)} ({searched})")
    schedule = pieces_across(found.legs)
    controls = Controls.concatenate(Controls.from_schedule(leg.steps, leg.schedule)
                                    for leg in found.legs)
    # The chain was found: the certificate keeps its reserve even when the
    # anytime fallback handed the chain back late (a loaded machine), rather
    # than throwing a found plan away for want of a millisecond's check.
    try:
        cert = certify(scenario, controls, deadline=budget.extended(reserve)
                       if budget.exhausted() else budget)
    except DeadlineExceeded as exc:
        return replace(plan, stats=failed, message=f"{plan.message}; the waypoint plan was found "
                       f"but timed out after {budget.describe()} in the {exc.stage.value}")
    if not cert.ok:
        return replace(plan, stats=failed, message=f"{plan.message}; the waypoint plan was "
                       f"rejected by the certificate: {cert.violations[0]}")
    extra = dict(plan.stats.extra)
    extra.update(optimal_search=plan.message, gap_history=[list(g) for g in found.gap_history],
                 time_to_first_s=phase_s + found.gap_history[0][0],
                 legs_searched=found.legs_searched, min_clearance=cert.min_clearance)
    stats = Stats(planner="waypoints", time_s=time.perf_counter() - t0,
                  collision_checks=plan.stats.collision_checks + found.collision_checks,
                  switches=count_switches(schedule), seed=seed,
                  extra=extra)
    gap = relative_gap(found.cost, plan.steps.cost)
    message = (f"feasible through {len(found.legs) - 1} waypoint(s), {100 * gap:.1f}% above the "
               f"optimum ({plan.message})")
    return Plan(Status.FEASIBLE, message, scenario, plan.steps, schedule, controls, stats,
                found.legs, found.waypoints)


def _spent_text(budget: Budget, seconds: float) -> str:
    """What the fallback had: its work under a work limit (no clock in messages), else seconds."""
    return budget.describe() if budget.by_work else f"{seconds:.3g} s"


def _no_time_left(plan: Plan, stage: str) -> Plan:
    return replace(plan, message=f"{plan.message}; no time left for the {stage}")
