"""The optimal stage: a collision-free schedule of the optimal steps.

:func:`solve_optimal` tries the paper's in-order schedule
(:func:`planner.control.plan.in_order_schedule`, one certificate call), then
that schedule repeated k times when the robots' straight motions leave room
for it (:func:`straight_repetitions`, one more certificate call), then the
monotone search (:func:`planner.coordination.search.search`) for another
schedule of the same steps. Whatever it returns as ``optimal`` has been
accepted by the independent certificate. It sits below the fallbacks
(:mod:`planner.fallback` plans its legs with it) and :func:`planner.solve`
runs it first.
"""

from __future__ import annotations

import time

import numpy as np

from . import budget as split
from ._checks import check_flag, check_seed, check_time_limit, check_work_limit
from ._geometry import near_pairs, point_segment_distance as _point_segment_distance
from ._scene import MARGIN, Obstacles
from .budget import Amount, Budget, Stage
from .certificate import certify
from .control.cost import CostModel
from .control.plan import Controls, Piece, count_switches, in_order_schedule
from .result import Plan, Stats, Status
from .control.steps import optimal_steps
from .coordination.search import SearchStatus, search
from .coordination.space import CoordinationSpace
from .deadline import check_deadline
from .errors import BackendError, DeadlineExceeded, InputError
from .problem.scenario import Scenario
from .warmup import Stack, warm_up_stack

__all__ = ["solve_optimal", "straight_repetitions", "unplanned", "MAX_REPETITIONS"]

#: The in-order schedule repeated k times (k <= MAX_REPETITIONS) is tried
#: before the search when the straight motions allow it (its certificate's
#: slice: :data:`planner.budget.REPEAT_CERT_SHARE`).
MAX_REPETITIONS = 64


def checked_settings(scenario, time_limit, seed, optimal_only=None, work_limit=None):
    """The arguments of :func:`planner.solve` (and of :func:`solve_optimal`), checked, with the scenario's defaults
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


def solve_optimal(scenario: Scenario, *, time_limit: float | None = None,
                  seed: int | None = None, work_limit: int | None = None,
                  budget: Budget | None = None, cost_model: CostModel | None = None) -> Plan:
    """Plan a minimum-time, collision-free motion for ``scenario``.

    The paper's in-order schedule is tried first (one certificate call); if
    it collides, the in-order schedule repeated k times (durations T_j / k,
    every robot within b_i T / (2 k) of its straight segment) when the
    robots' straight motions leave room for it
    (:func:`straight_repetitions`, one more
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
    time_limit, seed, _, work_limit = checked_settings(scenario, time_limit, seed, None, work_limit)
    if cost_model is not None and not isinstance(cost_model, CostModel):
        raise InputError(f"cost_model: expected a planner.control.cost.CostModel, got "
                         f"{type(cost_model).__name__}")
    if budget is None:
        budget = Budget.of(time_limit, work_limit)
    return optimal_stage(scenario, budget, seed, budget.describe(),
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


def optimal_stage(scenario: Scenario, budget: Budget, seed: int, limit_text: str,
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
                            limit_text, in_order_reason, extra, model.order_rank(steps.headings))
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
                    searching: Budget, limit_text, in_order_reason, extra, rank=None) -> Plan:
    """The monotone search's schedule of the optimal steps, certified (its
    simplification ranks orders by ``rank``: :meth:`CostModel.order_rank`)."""
    try:
        ranked = {} if rank is None else {"rank": rank}  # the paper's call when time is the cost
        found = search(space, budget=searching, seed=seed, **ranked)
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


#: straight_repetitions gives up (None) when it would measure more pairs.
MAX_PAIRS = 500_000

#: straight_repetitions measures the pairs within reach at this k (its
#: answer is then at least this k, or k_max when smaller).
K_QUERY = 8


def straight_repetitions(scenario: Scenario, cost: float, *, k_max: int,
                         deadline: float | Budget | None = None) -> int | None:
    """The fewest repetitions k <= ``k_max`` of a plan of cost ``cost`` that
    keep every robot far enough from the others and the obstacles when all
    move at once: the straight motions x_i(s) = s_i + s (g_i - s_i) of each
    pair stay r_i + r_j + delta_i + delta_j apart, each segment r_i + delta_i
    clear of the obstacles and walls, delta_i = b_i cost / (2 k). None when
    no such k exists (some straight motions come closer than the radii, or
    k would pass ``k_max``); at least min(k_max, K_QUERY). A sufficient test, like the waves': the
    certificate decides.

    Examples
    --------
    >>> from planner import Scenario
    >>> sc = Scenario.from_arrays([[0, 0], [2, 0]], [[0, 1], [2.5, 1]], radii=0.4)
    >>> straight_repetitions(sc, 1.0, k_max=64)  # at least K_QUERY
    8
    """
    local = scenario.centered()
    s, g = np.array(local.starts, float), np.array(local.goals, float)
    r, b = np.array(local.radii, float), np.array(local.max_speeds, float)
    margin = MARGIN * local.scale
    # pairs farther apart than the reach at k_query pass at any k >= k_query:
    # only the nearer ones are measured (a small k_query would measure many)
    k_min = float(min(max(k_max, 2), K_QUERY))
    if len(s) > 1:
        reach = b * cost / (2.0 * k_min) + margin
        mid, half = 0.5 * (s + g), 0.5 * np.hypot(*(g - s).T)
        radius = 2 * float((half + r + reach).max())
        if not np.isfinite(radius):
            return None  # a drift bound beyond float64: no k fits
        # long moves in a crowd: too many pairs to measure (and little hope);
        # the share of the box within reach as ratios (<= 1), so that no
        # square over- or underflows at any scale or speed ratio
        box = np.ptp(mid, axis=0) + radius
        near = np.pi * float(radius / box[0]) * float(radius / box[1]) if radius > 0 else 0.0
        if len(s) ** 2 * min(1.0, near) > MAX_PAIRS:
            return None
        i, j = near_pairs(mid, radius)
        check_deadline(deadline, Stage.STRAIGHT_LINES)
        d0 = s[i] - s[j]
        room = _point_segment_distance(np.zeros_like(d0), d0, d0 + (g[i] - g[j]) - d0) - r[i] - r[j] \
            - 2 * margin
        if len(room) and room.min() <= 0:
            return None
        need = (b[i] + b[j]) * cost / (2 * room) if len(room) else np.zeros(0)
        k_min = max(k_min, float(need.max(initial=0.0)))
    if not k_min <= k_max:
        return None  # also an overflowing need (fast robots, little room)
    k = int(np.ceil(k_min - 1e-12))
    obstacles = Obstacles(local)
    while k <= k_max:
        check_deadline(deadline, Stage.STRAIGHT_LINES)
        if obstacles.clear(s, g, r + b * cost / (2.0 * k) + margin, 0.0).all():
            return k
        k *= 2
    return None
