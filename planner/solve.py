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


from .certificate import certify
from .deadline import Stage
from .errors import BackendError, DeadlineExceeded, InputError
from .control.cost import CostModel
from .control.plan import Controls, Piece, Plan, Stats, Status, count_switches
from .problem.scenario import PlannerSettings, Scenario, check_flag, check_seed, check_time_limit
from .control.steps import StepPlan, optimal_steps

__all__ = ["solve", "solve_optimal", "in_order_schedule", "count_switches"]


#: Share of the time limit the optimal search may use before the waypoint
#: fallback takes over (it stops earlier when it finds a plan or a proof).
OPTIMAL_SHARE = 0.3
#: Time kept back from the waypoint fallback for certifying its chain:
#: CHAIN_CERT_LEGS times the in-order certificate's time (plus 20 ms), at
#: most CHAIN_CERT_SHARE of the fallback's time.
CHAIN_CERT_LEGS = 8
CHAIN_CERT_SHARE = 0.2
#: Time kept back from the optimal search for certifying the schedule it
#: finds: CERT_RESERVE_S plus CERT_RESERVE_ROWS times the in-order
#: certificate's time; that certificate may run CERT_GRACE_S (at most 10% of
#: the limit) past the deadline rather than lose a found schedule.
CERT_RESERVE_S = 0.005
CERT_RESERVE_ROWS = 2.0
CERT_GRACE_S = 0.025
#: The in-order schedule repeated k times (k <= MAX_REPETITIONS) is tried
#: before the search when the straight motions allow it, its certificate in
#: at most REPEAT_CERT_SHARE of the time left.
MAX_REPETITIONS = 64
REPEAT_CERT_SHARE = 0.2


def in_order_schedule(steps: StepPlan) -> tuple[Piece, ...]:
    """The paper's schedule: each step once, in order of heading."""
    return tuple(Piece(j, float(t)) for j, t in enumerate(steps.durations))


def _settings(scenario, time_limit, seed, optimal_only=None) -> tuple[float, int, bool]:
    """The arguments of :func:`solve`, checked, with the scenario's defaults filled in."""
    if not isinstance(scenario, Scenario):
        raise InputError(f"scenario: expected a planner.Scenario, got {type(scenario).__name__}")
    settings = scenario.planner
    return (settings.time_limit if time_limit is None else check_time_limit(time_limit, "time_limit"),
            settings.seed if seed is None else check_seed(seed, "seed"),
            settings.optimal_only if optimal_only is None else check_flag(optimal_only, "optimal_only"))


def solve(scenario: Scenario, *, time_limit: float | None = None, seed: int | None = None,
          optimal_only: bool | None = None, gap: float | None = None) -> Plan:
    """Plan the fastest collision-free motion for ``scenario``.

    First :func:`solve_optimal`: a collision-free schedule of the optimal
    steps, status ``optimal``, searched for at most ``OPTIMAL_SHARE`` of
    ``time_limit`` (all of it with ``optimal_only``). If it finds none, or
    proves none exists, the rest of ``time_limit`` goes to the fallbacks.
    First :mod:`planner.clutter.anytime`: a one-at-a-time plan on a roadmap
    of the free space (status ``feasible``, ``stats.extra["one_at_a_time"]``),
    improved until ``time_limit`` or until within ``gap`` of the lower bound
    max(perim/4, max_i L_i / b_i) (``plan.lower_bound``). When no one-at-a-time
    order is found, the waypoint fallback (:mod:`planner.clutter.waypoints`):
    a chain of legs, each optimal for its own displacement, status
    ``feasible`` with ``optimality_gap`` = cost / optimal cost - 1,
    certified as a whole; anytime, the best chain
    found by the time limit is kept, and ``stats.extra["gap_history"]``
    lists (seconds, gap) at each improvement.

    With a ``field`` (bounded turn rate) the plan is made with instant jumps
    in ``1 - TURNING_SHARE`` of the time limit, then
    :func:`planner.control.turning.plan_for_field` adds the rotations.
    Every stage ranks its candidates by the field's cost model
    (:class:`planner.control.cost.CostModel`): the duration, plus the
    stop-and-turn rotations under a turn rate, plus ``field.switch_cost``
    seconds per heading switch; without a field, the duration alone.

    Parameters
    ----------
    scenario : Scenario
    time_limit : float, optional
        Seconds for the whole call (> 0; above ``MAX_TIME_LIMIT``, 1e6 s, it
        is capped); defaults to ``scenario.planner.time_limit``.
    seed : int, optional
        In [0, 2**64); defaults to ``scenario.planner.seed``.
    optimal_only : bool, optional
        Skip the fallback; defaults to ``scenario.planner.optimal_only``.
    gap : float, optional
        Stop improving a fallback plan once its cost is within ``gap``
        (relative) of the lower bound; default
        :data:`planner.clutter.anytime.DEFAULT_GAP` (0.05).

    Raises
    ------
    InputError
        Naming the argument: not a Scenario, a time limit <= 0 or not a
        number, a seed that is not an integer >= 0, ``optimal_only`` not a
        bool. :class:`ScenarioError` when float64 cannot resolve the scene
        (see :class:`planner.problem.scenario.Frame`).

    Examples
    --------
    >>> import planner
    >>> sc = planner.Scenario.from_arrays([[0.0, 0.0]], [[1.0, 1.0]])
    >>> plan = planner.solve(sc)
    >>> plan.status.value, round(plan.cost, 6)
    ('optimal', 1.414214)
    """
    time_limit, seed, optimal_only = _settings(scenario, time_limit, seed, optimal_only)
    from .clutter.anytime import DEFAULT_GAP

    gap = DEFAULT_GAP if gap is None else check_gap(gap)
    # Every check works relative to the scene's reference point; a scene that
    # float64 cannot resolve to its touching tolerance is refused, not guessed.
    scenario.frame.check_resolution()
    plan = _solve(scenario, time_limit, seed, optimal_only, gap, CostModel.of(scenario))
    # The plan records the settings actually used, not the scenario's defaults.
    used = scenario.with_settings(planner=PlannerSettings(time_limit, seed, optimal_only))
    return replace(plan, scenario=used)


def _solve(scenario: Scenario, time_limit: float, seed: int, optimal_only: bool, gap: float,
           model: CostModel) -> Plan:
    """Every stage ranks its candidates by ``model`` (:mod:`planner.control.cost`)."""
    t0 = time.perf_counter()
    if scenario.field is not None and scenario.field.turning:
        # plan with instant jumps, ranked by their stop-and-turn time; then add the rotations
        from .control.turning import TURNING_SHARE, plan_for_field

        instant = _solve(scenario.with_settings(field=None), (1 - TURNING_SHARE) * time_limit,
                         seed, optimal_only, gap, model)
        left = time_limit - (time.perf_counter() - t0)
        return plan_for_field(replace(instant, scenario=scenario), time_limit=left)
    # With the fallback on, an optimal search that finds nothing and proves
    # nothing must leave it time: it gets at most OPTIMAL_SHARE of the limit.
    share = 1.0 if optimal_only else OPTIMAL_SHARE
    limit_text = (f"{time_limit:g} s" if optimal_only else
                  f"{share * time_limit:g} s (its share of the {time_limit:g} s time limit)")
    plan = _solve_optimal(scenario, share * time_limit, seed, limit_text, model)
    if plan.success or optimal_only:
        return plan
    remaining = time_limit - (time.perf_counter() - t0)
    if remaining <= 0:
        return _no_time_left(plan, "fallbacks")
    from .clutter.anytime import plan_decoupled, with_time_to_first

    decoupled = plan_decoupled(scenario, plan, deadline=t0 + time_limit, seed=seed, gap=gap,
                               model=model)
    if decoupled.plan is not None:
        return with_time_to_first(decoupled.plan, time_limit - remaining)
    plan = replace(plan, message=f"{plan.message}; {decoupled.message}")
    remaining = time_limit - (time.perf_counter() - t0)
    if remaining <= 0:
        return _no_time_left(plan, "waypoint fallback")
    from .clutter.waypoints import pieces_across, plan_through_waypoints

    # Keep room to certify the chain as a whole: a few legs' worth of the
    # in-order certificate's time, at most CHAIN_CERT_SHARE of what is left.
    reserve = min(CHAIN_CERT_SHARE * remaining,
                  0.02 + CHAIN_CERT_LEGS * plan.stats.extra.get("certificate_s", 0.0))
    legs_by_model = partial(solve_optimal, cost_model=model)
    found = plan_through_waypoints(scenario, legs_by_model, time_limit=remaining - reserve,
                                   seed=seed, optimal_cost=plan.steps.cost)
    searched = f"{found.legs_searched} legs searched, {found.nodes - 1} waypoints kept"
    failed = replace(plan.stats, time_s=time.perf_counter() - t0,
                     collision_checks=plan.stats.collision_checks + found.collision_checks)
    if not found.found:
        return replace(plan, stats=failed, message=f"{plan.message}; the waypoint fallback "
                       f"found no collision-free plan in {remaining:.3g} s ({searched})")
    schedule = pieces_across(found.legs)
    controls = Controls.concatenate(Controls.from_schedule(leg.steps, leg.schedule)
                                    for leg in found.legs)
    # The chain was found: the certificate keeps its reserve even when the
    # anytime fallback handed the chain back late (a loaded machine), rather
    # than throwing a found plan away for want of a millisecond's check.
    cert_deadline = max(t0 + time_limit, time.perf_counter() + reserve)
    try:
        cert = certify(scenario, controls, deadline=cert_deadline)
    except DeadlineExceeded as exc:
        return replace(plan, stats=failed, message=f"{plan.message}; the waypoint plan was found "
                       f"but timed out after {time_limit:g} s in the {exc.stage.value}")
    if not cert.ok:
        return replace(plan, stats=failed, message=f"{plan.message}; the waypoint plan was "
                       f"rejected by the certificate: {cert.violations[0]}")
    extra = dict(plan.stats.extra)
    optimal_phase = time_limit - remaining
    extra.update(optimal_search=plan.message, gap_history=[list(g) for g in found.gap_history],
                 time_to_first_s=optimal_phase + found.gap_history[0][0],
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


def _no_time_left(plan: Plan, stage: str) -> Plan:
    return replace(plan, message=f"{plan.message}; no time left for the {stage}")


def check_gap(value, where: str = "gap") -> float:
    """A relative gap: a finite number >= 0."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or value < 0:
        raise InputError(f"{where}: expected a finite number >= 0, got {value!r}")
    return float(value)


def solve_optimal(scenario: Scenario, *, time_limit: float | None = None,
                  seed: int | None = None, cost_model: CostModel | None = None) -> Plan:
    """Plan a minimum-time, collision-free motion for ``scenario``.

    The paper's in-order schedule is tried first (one certificate call); if
    it collides, the in-order schedule repeated k times (durations T_j / k,
    every robot within b_i T / (2 k) of its straight segment) when the
    robots' straight motions leave room for it
    (:func:`planner.clutter.waves.straight_repetitions`, one more
    certificate call); then the monotone search (:func:`planner.coordination.search.search`) looks
    for another schedule of the same optimal steps within what is left of
    ``time_limit``. Whatever it returns is re-checked by the independent
    certificate before being called optimal.

    Parameters
    ----------
    scenario : Scenario
    time_limit : float, optional
        Seconds for the whole call; defaults to ``scenario.planner.time_limit``.
    seed : int, optional
        Defaults to ``scenario.planner.seed``. Same seed, same plan (unless
        the time limit cuts the search short).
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
    time_limit, seed, _ = _settings(scenario, time_limit, seed)
    if cost_model is not None and not isinstance(cost_model, CostModel):
        raise InputError(f"cost_model: expected a planner.control.cost.CostModel, got "
                         f"{type(cost_model).__name__}")
    return _solve_optimal(scenario, time_limit, seed, f"{time_limit:g} s",
                          CostModel.of(scenario) if cost_model is None else cost_model)


def _cheaper(model: CostModel, plan: Plan, other: Plan | None) -> Plan:
    """``plan``, or ``other`` when the model ranks it strictly cheaper."""
    if other is not None and model.cost(other.controls) < model.cost(plan.controls):
        return other
    return plan


def _solve_optimal(scenario: Scenario, time_limit: float, seed: int, limit_text: str,
                   model: CostModel) -> Plan:
    """:func:`solve_optimal` on checked arguments; ``limit_text`` is how its
    messages name the time limit."""
    t0 = time.perf_counter()
    deadline = t0 + time_limit
    steps = optimal_steps(scenario.displacements, scenario.max_speeds)
    schedule = in_order_schedule(steps)
    controls = Controls.from_schedule(steps, schedule)

    repeated_plan = None  # a certified repeated in-order plan the search may still beat

    def out_of_time(exc: DeadlineExceeded, extra: dict) -> Plan:
        if repeated_plan is not None:
            return repeated_plan
        extra = dict(extra, out_of_time=exc.stage.value)
        stats = Stats(planner="in-order", time_s=time.perf_counter() - t0, collision_checks=0,
                      switches=count_switches(schedule), seed=seed, extra=extra)
        return Plan(Status.NOT_FOUND, f"timed out after {limit_text} in the "
                    f"{exc.stage.value}", scenario, steps, schedule, controls, stats)

    t_cert = time.perf_counter()
    try:
        cert = certify(scenario, controls, deadline=deadline)
    except DeadlineExceeded as exc:
        return out_of_time(exc, {})
    # Keep room to certify the search's schedule too, so the whole call
    # stays within time_limit.
    cert_s = time.perf_counter() - t_cert
    # The search's schedule has more rows than the in-order one (one per
    # heading switch): keep CERT_RESERVE_ROWS times the in-order certificate.
    cert_reserve = CERT_RESERVE_S + CERT_RESERVE_ROWS * cert_s
    if cert.ok:
        stats = Stats(planner="in-order", time_s=time.perf_counter() - t0, collision_checks=0,
                      switches=count_switches(schedule), seed=seed,
                      extra={"in_order_collides": False, "min_clearance": cert.min_clearance,
                             "certificate_s": cert_s})
        return Plan(Status.OPTIMAL, "the paper's in-order schedule is collision-free",
                    scenario, steps, schedule, controls, stats)
    in_order_reason = cert.violations[0] if cert.violations else "collides"
    # The in-order schedule repeated k times (durations T_j / k) keeps every
    # robot within b_i T / (2 k) of its straight segment: when the straight
    # motions keep that far apart and off the obstacles, that staircase along
    # the box's diagonal is an optimal plan, found without a search.
    from .clutter.waves import straight_repetitions

    extra = {"in_order_collides": True, "in_order_violation": in_order_reason,
             "certificate_s": cert_s}
    try:
        # at most REPEAT_CERT_SHARE of the time left for its certificate
        share = REPEAT_CERT_SHARE * (deadline - time.perf_counter())
        rows_k = max(1, int(share / max(cert_s, 1e-6)))
        k = straight_repetitions(scenario, steps.cost, k_max=min(MAX_REPETITIONS, rows_k),
                                 deadline=deadline - cert_reserve)
    except DeadlineExceeded as exc:
        return out_of_time(exc, extra)
    if k is not None:
        repeated = tuple(Piece(p.step, p.duration / k) for _ in range(k) for p in schedule)
        table = Controls.from_schedule(steps, repeated)
        try:  # out of its share: the search still gets the rest
            cert_k = certify(scenario, table, deadline=time.perf_counter() + 2.0 * share)
        except DeadlineExceeded:
            cert_k = None
            extra["repeated_in_order"] = f"{k} times: its certificate ran out of time"
        if cert_k is not None:
            if cert_k.ok:
                stats = Stats(planner="repeated-in-order", time_s=time.perf_counter() - t0,
                              collision_checks=0, switches=count_switches(repeated), seed=seed,
                              extra=dict(extra, min_clearance=cert_k.min_clearance, repetitions=k))
                repeated_plan = Plan(Status.OPTIMAL, f"the in-order schedule repeated {k} times "
                                     f"(every robot near its straight line) is collision-free; once, "
                                     f"it collides: {in_order_reason}", scenario, steps, repeated,
                                     table, stats)
                if model.is_time:  # as fast as any schedule: no search needed
                    return repeated_plan
                extra["repeated_in_order"] = f"{k} times: certified, {len(repeated)} rows"
            else:
                extra["repeated_in_order"] = f"{k} times: {cert_k.violations[0]}"

    from .coordination.space import CoordinationSpace
    from .coordination.search import SearchStatus, search

    try:
        space = CoordinationSpace.from_plan(scenario, steps, deadline=deadline - cert_reserve)
    except DeadlineExceeded as exc:
        return out_of_time(exc, extra)
    remaining = time_limit - (time.perf_counter() - t0) - cert_reserve
    if remaining <= 0:
        found = None
        message = (f"timed out after {limit_text} in the {Stage.SEARCH.value}: no time "
                   f"left to start it")
    else:
        try:
            found = search(space, time_limit=remaining, seed=seed)
        except BackendError as exc:  # a planner bug must not take the user's run down
            found = None
            message = f"the search failed ({exc}); please report this scenario"
            extra["search_error"] = str(exc)
        if found is not None:
            extra.update(found.extra)
            extra["search"] = found.status.value
            if found.status is SearchStatus.FOUND:
                table = Controls.from_schedule(steps, found.schedule)
                try:
                    # A schedule in hand is not thrown away for a few ms: its
                    # certificate may use part of the allowed overrun.
                    cert = certify(scenario, table,
                                   deadline=deadline + min(CERT_GRACE_S, 0.1 * time_limit))
                except DeadlineExceeded as exc:
                    return out_of_time(exc, extra)
                extra["min_clearance"] = cert.min_clearance
                stats = Stats(planner=found.planner, time_s=time.perf_counter() - t0,
                              collision_checks=found.collision_checks, switches=found.switches,
                              seed=seed, extra=extra)
                if cert.ok:
                    return _cheaper(model, Plan(
                        Status.OPTIMAL, f"found a collision-free schedule of the optimal steps "
                        f"({found.switches} heading switches; the in-order schedule collides: "
                        f"{in_order_reason})", scenario, steps, found.schedule, table, stats),
                        repeated_plan)
                message = (f"the search's schedule was rejected by the certificate: "
                           f"{cert.violations[0] if cert.violations else 'rejected'}")
            elif found.status is SearchStatus.INFEASIBLE:
                message = f"proved impossible: no collision-free optimal schedule exists ({found.message})"
                extra["proved_after_s"] = time.perf_counter() - t0  # the fallbacks may follow
            elif "out_of_time" in found.extra:
                message = f"timed out after {time_limit:g} s in the {found.extra['out_of_time']}"
            else:
                message = (f"timed out after {limit_text}: no collision-free optimal schedule "
                           f"found and no proof that none exists (in-order collides: {in_order_reason})")
    if repeated_plan is not None:
        return repeated_plan
    stats = Stats(planner=found.planner if found else "in-order", time_s=time.perf_counter() - t0,
                  collision_checks=found.collision_checks if found else 0,
                  switches=count_switches(schedule), seed=seed, extra=extra)
    return Plan(Status.NOT_FOUND, message, scenario, steps, schedule, controls, stats)
