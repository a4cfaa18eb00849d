"""Solve: scenario -> optimal steps -> collision-free schedule -> certified plan.

:func:`solve` is the *solve* of the problem / solve / result trio. It never
returns a plan with status ``optimal`` or ``feasible`` that the independent
certificate (:mod:`planner.certificate`) has not accepted.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from functools import partial


from . import budget as split
from .budget import Amount, Budget, Stage
from .certificate import certify
from .errors import BackendError, DeadlineExceeded, InputError
from .control.cost import CostModel
from .control.plan import Controls, Piece, Plan, Stats, Status, count_switches
from .problem.scenario import (PlannerSettings, Scenario, check_flag, check_seed, check_time_limit,
                               check_work_limit)
from .control.steps import StepPlan, optimal_steps
from .warmup import Stack, warm_up, warm_up_stack

__all__ = ["solve", "solve_optimal", "in_order_schedule", "count_switches", "unplanned"]


#: The in-order schedule repeated k times (k <= MAX_REPETITIONS) is tried
#: before the search when the straight motions allow it (its certificate's
#: slice: :data:`planner.budget.REPEAT_CERT_SHARE`).
MAX_REPETITIONS = 64


def in_order_schedule(steps: StepPlan) -> tuple[Piece, ...]:
    """The paper's schedule: each step once, in order of heading."""
    return tuple(Piece(j, float(t)) for j, t in enumerate(steps.durations))


def _settings(scenario, time_limit, seed, optimal_only=None, work_limit=None):
    """The arguments of :func:`solve`, checked, with the scenario's defaults
    filled in: (time_limit, seed, optimal_only, work_limit)."""
    if not isinstance(scenario, Scenario):
        raise InputError(f"scenario: expected a planner.Scenario, got {type(scenario).__name__}")
    if scenario.map_source is not None and not scenario.map_source.complete:
        raise InputError(f"scenario: its map {scenario.map_source.path} was not read in full (the "
                         f"reading stopped at its limit): it cannot be planned")
    settings = scenario.planner
    return (settings.time_limit if time_limit is None else check_time_limit(time_limit, "time_limit"),
            settings.seed if seed is None else check_seed(seed, "seed"),
            settings.optimal_only if optimal_only is None else check_flag(optimal_only, "optimal_only"),
            settings.work_limit if work_limit is None else check_work_limit(work_limit, "work_limit"))


def solve(scenario: Scenario, *, time_limit: float | None = None, seed: int | None = None,
          optimal_only: bool | None = None, gap: float | None = None,
          work_limit: int | None = None) -> Plan:
    """Plan the fastest collision-free motion for ``scenario``.

    First :func:`solve_optimal`: a collision-free schedule of the optimal
    steps, status ``optimal``, searched for at most
    :data:`planner.budget.OPTIMAL_SHARE` of the budget (all of it with
    ``optimal_only``). If it finds none, or proves none exists, the rest
    goes to the fallbacks.
    First :mod:`planner.clutter.anytime`: a one-at-a-time plan on a roadmap
    of the free space (status ``feasible``, ``stats.extra["one_at_a_time"]``),
    improved until the budget is spent or until within ``gap`` of the lower bound
    max(perim/4, max_i L_i / b_i) (``plan.lower_bound``). When no one-at-a-time
    order is found, the waypoint fallback (:mod:`planner.clutter.waypoints`):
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
        :data:`planner.clutter.anytime.DEFAULT_GAP` (0.05).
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
    time_limit, seed, optimal_only, work_limit = _settings(scenario, time_limit, seed, optimal_only,
                                                           work_limit)
    from .clutter.anytime import DEFAULT_GAP

    gap = DEFAULT_GAP if gap is None else check_gap(gap)
    # Every check works relative to the scene's reference point; a scene that
    # float64 cannot resolve to its touching tolerance is refused, not guessed.
    scenario.frame.check_resolution()
    startup_s = warm_up(scenario)
    budget = Budget.of(time_limit, work_limit)  # the clock starts after the imports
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
        from .control.turning import plan_for_field

        instant = _solve(scenario.with_settings(field=None),
                         budget.slice((1 - split.TURNING_SHARE) * budget.initial),
                         seed, optimal_only, gap, model)
        return plan_for_field(replace(instant, scenario=scenario), budget=budget)
    # With the fallback on, an optimal search that finds nothing and proves
    # nothing must leave it time: it gets at most OPTIMAL_SHARE of the budget.
    share = 1.0 if optimal_only else split.OPTIMAL_SHARE
    optimal = budget.slice(share * budget.initial)  # a share of the limit
    limit_text = (budget.describe() if optimal_only else
                  f"{optimal.describe()} (its share of the {budget.describe()} limit)")
    plan = _solve_optimal(scenario, optimal, seed, limit_text, model)
    optimal_s = time.perf_counter() - t0
    if plan.success or optimal_only:
        return plan
    if budget.exhausted():
        return _no_time_left(plan, "fallbacks")
    budget.postpone(warm_up_stack(Stack.FALLBACKS))  # imports are not the fallbacks' time
    from .clutter.anytime import plan_decoupled, with_time_to_first

    decoupled = plan_decoupled(scenario, plan, deadline=budget, seed=seed, gap=gap, model=model)
    if decoupled.plan is not None:
        return with_time_to_first(decoupled.plan, optimal_s)
    plan = replace(plan, message=f"{plan.message}; {decoupled.message}")
    if budget.exhausted():
        return _no_time_left(plan, "waypoint fallback")
    return _solve_through_waypoints(scenario, plan, budget, seed, t0, model)


def _solve_through_waypoints(scenario: Scenario, plan: Plan, budget: Budget, seed: int,
                             t0: float, model: CostModel) -> Plan:
    """The waypoint fallback after ``plan`` (the optimal search's not_found plan)."""
    from .clutter.waypoints import pieces_across, plan_through_waypoints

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
    gap = found.cost / plan.steps.cost - 1.0
    message = (f"feasible through {len(found.legs) - 1} waypoint(s), {100 * gap:.1f}% above the "
               f"optimum ({plan.message})")
    return Plan(Status.FEASIBLE, message, scenario, plan.steps, schedule, controls, stats,
                found.legs, found.waypoints)


def _spent_text(budget: Budget, seconds: float) -> str:
    """What the fallback had: its work under a work limit (no clock in messages), else seconds."""
    return budget.describe() if budget.by_work else f"{seconds:.3g} s"


def _no_time_left(plan: Plan, stage: str) -> Plan:
    return replace(plan, message=f"{plan.message}; no time left for the {stage}")


def check_gap(value, where: str = "gap") -> float:
    """A relative gap: a finite number >= 0."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or value < 0:
        raise InputError(f"{where}: expected a finite number >= 0, got {value!r}")
    return float(value)


def solve_optimal(scenario: Scenario, *, time_limit: float | None = None,
                  seed: int | None = None, work_limit: int | None = None,
                  budget: Budget | None = None, cost_model: CostModel | None = None) -> Plan:
    """Plan a minimum-time, collision-free motion for ``scenario``.

    The paper's in-order schedule is tried first (one certificate call); if
    it collides, the in-order schedule repeated k times (durations T_j / k,
    every robot within b_i T / (2 k) of its straight segment) when the
    robots' straight motions leave room for it
    (:func:`planner.clutter.waves.straight_repetitions`, one more
    certificate call); then the monotone search (:func:`planner.coordination.search.search`) looks
    for another schedule of the same optimal steps within what is left of
    the budget. Whatever it returns is re-checked by the independent
    certificate before being called optimal.

    Parameters
    ----------
    scenario : Scenario
    time_limit : float, optional
        Seconds for the whole call; defaults to ``scenario.planner.time_limit``.
    seed : int, optional
        Defaults to ``scenario.planner.seed``. Same seed, same plan (unless
        the time limit cuts the search short).
    work_limit : int, optional
        Units of work (:mod:`planner.budget`); defaults to
        ``scenario.planner.work_limit``.
    budget : Budget, optional
        A slice of a caller's budget (the fallbacks' leg searches); replaces
        both limits.
    cost_model : CostModel, optional
        How schedules are ranked; defaults to ``CostModel.of(scenario)``.
        When it charges for switches or rotations, a certified repeated
        in-order schedule (k eta rows) does not end the call: the search's
        schedule is kept instead when the model ranks it cheaper.

    Returns
    -------
    Plan
        Status ``optimal`` when a collision-free schedule of the optimal steps
        was found and certified, ``not_found`` otherwise; ``message`` says
        which: found, proved impossible (and why), or timed out. For
        ``not_found`` the ``controls`` hold the in-order schedule.
        ``stats.switches`` counts heading switches of the schedule.
    """
    time_limit, seed, _, work_limit = _settings(scenario, time_limit, seed, None, work_limit)
    if cost_model is not None and not isinstance(cost_model, CostModel):
        raise InputError(f"cost_model: expected a planner.control.cost.CostModel, got "
                         f"{type(cost_model).__name__}")
    if budget is None:
        budget = Budget.of(time_limit, work_limit)
    return _solve_optimal(scenario, budget, seed, budget.describe(),
                          CostModel.of(scenario) if cost_model is None else cost_model)


def _cheaper(model: CostModel, plan: Plan, other: Plan | None) -> Plan:
    """``plan``, or ``other`` when the model ranks it strictly cheaper."""
    if other is not None and model.cost(other.controls) < model.cost(plan.controls):
        return other
    return plan


def unplanned(scenario: Scenario, message: str, seed: int = 0, extra: dict | None = None) -> Plan:
    """The ``not_found`` plan of a scenario that was not planned at all (its
    reading took the limit, ``message`` says so): the in-order table, as
    every not_found plan holds."""
    steps = optimal_steps(scenario.displacements, scenario.max_speeds)
    schedule = in_order_schedule(steps)
    return _failed(scenario, steps, schedule, Controls.from_schedule(steps, schedule), seed,
                   time.perf_counter(), message, dict(extra or {}))


def _failed(scenario, steps, schedule, controls, seed, t0, message, extra, found=None) -> Plan:
    """The not_found plan of the optimal stage (the in-order table)."""
    stats = Stats(planner=found.planner if found else "in-order", time_s=time.perf_counter() - t0,
                  collision_checks=found.collision_checks if found else 0,
                  switches=count_switches(schedule), seed=seed, extra=extra)
    return Plan(Status.NOT_FOUND, message, scenario, steps, schedule, controls, stats)


def _solve_optimal(scenario: Scenario, budget: Budget, seed: int, limit_text: str,
                   model: CostModel) -> Plan:
    """:func:`solve_optimal` on checked arguments; ``limit_text`` is how its
    messages name the limit; schedules are ranked by ``model``."""
    t0 = time.perf_counter()
    steps = optimal_steps(scenario.displacements, scenario.max_speeds)
    schedule = in_order_schedule(steps)
    controls = Controls.from_schedule(steps, schedule)

    def out_of_time(exc: DeadlineExceeded, extra: dict) -> Plan:
        return _failed(scenario, steps, schedule, controls, seed, t0, f"timed out after "
                       f"{limit_text} in the {exc.stage.value}", dict(extra, out_of_time=exc.stage.value))

    mark = budget.mark()
    try:
        cert = certify(scenario, controls, deadline=budget)
    except DeadlineExceeded as exc:
        return out_of_time(exc, {})
    cert_cost = budget.since(mark)
    # Keep room to certify the search's schedule too, so the whole call
    # stays within its budget: it has more rows than the in-order one (one
    # per heading switch), so keep CERT_RESERVE_ROWS times the in-order certificate.
    cert_reserve = split.CERT_RESERVE + split.CERT_RESERVE_ROWS * cert_cost
    cert_extra = {"certificate_s": cert_cost.seconds, "certificate_work": int(cert_cost.work)}
    if cert.ok:
        stats = Stats(planner="in-order", time_s=time.perf_counter() - t0, collision_checks=0,
                      switches=count_switches(schedule), seed=seed,
                      extra={"in_order_collides": False, "min_clearance": cert.min_clearance,
                             **cert_extra})
        return Plan(Status.OPTIMAL, "the paper's in-order schedule is collision-free",
                    scenario, steps, schedule, controls, stats)
    in_order_reason = cert.violations[0] if cert.violations else "collides"
    extra = {"in_order_collides": True, "in_order_violation": in_order_reason, **cert_extra}
    try:
        repeated = _repeated_in_order(scenario, steps, schedule, budget, cert_cost, cert_reserve,
                                      extra)
    except DeadlineExceeded as exc:
        return out_of_time(exc, extra)
    repeated_plan = None  # a certified repeated in-order plan the search may still beat
    if repeated is not None:
        k, pieces, table, cert_k = repeated
        stats = Stats(planner="repeated-in-order", time_s=time.perf_counter() - t0,
                      collision_checks=0, switches=count_switches(pieces), seed=seed,
                      extra=dict(extra, min_clearance=cert_k.min_clearance, repetitions=k))
        repeated_plan = Plan(Status.OPTIMAL, f"the in-order schedule repeated {k} times (every "
                             f"robot near its straight line) is collision-free; once, it collides: "
                             f"{in_order_reason}", scenario, steps, pieces, table, stats)
        if model.is_time:  # as fast as any schedule: no search needed
            return repeated_plan
        extra["repeated_in_order"] = f"{k} times: certified, {len(pieces)} rows"

    budget.postpone(warm_up_stack(Stack.SEARCH))  # imports are not the search's time
    from .coordination.space import CoordinationSpace

    searching = budget.less(cert_reserve)
    try:
        space = CoordinationSpace.from_plan(scenario, steps, deadline=searching)
    except DeadlineExceeded as exc:
        return repeated_plan or out_of_time(exc, extra)
    if searching.exhausted() is not None:
        return repeated_plan or _failed(scenario, steps, schedule, controls, seed, t0, f"timed out "
                                        f"after {limit_text} in the {Stage.SEARCH.value}: no time "
                                        f"left to start it", extra)
    found = _search_optimal(scenario, steps, schedule, controls, seed, t0, space, budget, searching,
                            limit_text, in_order_reason, extra)
    if repeated_plan is None:
        return found
    # the search's schedule when it is certified and the model ranks it no dearer
    return _cheaper(model, found, repeated_plan) if found.success else repeated_plan


def _repeated_in_order(scenario, steps, schedule, budget: Budget, cert_cost: Amount,
                       cert_reserve: Amount, extra: dict):
    """(k, pieces, table, certificate) of the in-order schedule repeated k
    times when it is collision-free, else None (``extra`` says why).

    The in-order schedule repeated k times (durations T_j / k) keeps every
    robot within b_i T / (2 k) of its straight segment: when the straight
    motions keep that far apart and off the obstacles, that staircase along
    the box's diagonal is an optimal plan, found without a search.
    """
    from .clutter.waves import straight_repetitions

    # at most REPEAT_CERT_SHARE of what is left for its certificate
    share = budget.share(split.REPEAT_CERT_SHARE)
    rows_k = max(1, int(budget.measure(share.initial) / max(budget.measure(cert_cost), 1e-6)))
    k = straight_repetitions(scenario, steps.cost, k_max=min(MAX_REPETITIONS, rows_k),
                             deadline=budget.less(cert_reserve))
    if k is None:
        return None
    pieces = tuple(Piece(p.step, p.duration / k) for _ in range(k) for p in schedule)
    table = Controls.from_schedule(steps, pieces)
    try:  # out of its share: the search still gets the rest
        cert_k = certify(scenario, table, deadline=budget.slice(2.0 * share.initial))
    except DeadlineExceeded:
        extra["repeated_in_order"] = f"{k} times: its certificate ran out of time"
        return None
    if not cert_k.ok:
        extra["repeated_in_order"] = f"{k} times: {cert_k.violations[0]}"
        return None
    return k, pieces, table, cert_k


def _search_optimal(scenario, steps, schedule, controls, seed, t0, space, budget: Budget,
                    searching: Budget, limit_text, in_order_reason, extra) -> Plan:
    """The monotone search's schedule of the optimal steps, certified."""
    from .coordination.search import SearchStatus, search

    try:
        found = search(space, budget=searching, seed=seed)
    except BackendError as exc:  # a planner bug must not take the user's run down
        extra["search_error"] = str(exc)
        return _failed(scenario, steps, schedule, controls, seed, t0,
                       f"the search failed ({exc}); please report this scenario", extra)
    extra.update(found.extra)
    extra["search"] = found.status.value
    if found.status is SearchStatus.FOUND:
        table = Controls.from_schedule(steps, found.schedule)
        try:
            # A schedule in hand is not thrown away for a few ms: its
            # certificate may use part of the allowed overrun.
            grace = Amount(min(split.CERT_GRACE.seconds, 0.1 * budget.initial.seconds),
                           min(split.CERT_GRACE.work, 0.1 * budget.initial.work))
            cert = certify(scenario, table, deadline=budget.extended(grace))
        except DeadlineExceeded as exc:
            return _failed(scenario, steps, schedule, controls, seed, t0, f"timed out after "
                           f"{limit_text} in the {exc.stage.value}",
                           dict(extra, out_of_time=exc.stage.value), found)
        extra["min_clearance"] = cert.min_clearance
        if cert.ok:
            stats = Stats(planner=found.planner, time_s=time.perf_counter() - t0,
                          collision_checks=found.collision_checks, switches=found.switches,
                          seed=seed, extra=extra)
            return Plan(Status.OPTIMAL, f"found a collision-free schedule of the optimal "
                        f"steps ({found.switches} heading switches; the in-order schedule "
                        f"collides: {in_order_reason})",
                        scenario, steps, found.schedule, table, stats)
        message = (f"the search's schedule was rejected by the certificate: "
                   f"{cert.violations[0] if cert.violations else 'rejected'}")
    elif found.status is SearchStatus.INFEASIBLE:
        message = f"proved impossible: no collision-free optimal schedule exists ({found.message})"
        extra["proved_after_s"] = time.perf_counter() - t0  # the fallbacks may follow
    elif "out_of_time" in found.extra:
        message = f"timed out after {budget.describe()} in the {found.extra['out_of_time']}"
    else:
        message = (f"timed out after {limit_text}: no collision-free optimal schedule "
                   f"found and no proof that none exists (in-order collides: {in_order_reason})")
    return _failed(scenario, steps, schedule, controls, seed, t0, message, extra, found)
