"""Anytime planning in clutter: a first plan fast, then better ones.

The stage :func:`planner.solve` runs when no optimal plan was found:

1. a one-at-a-time plan (:mod:`planner.fallback.prioritized`) on the roadmap
   (:mod:`planner.fallback.roadmap`): it exists far more often than an
   optimal plan and takes milliseconds to find;
2. on a grid map, grouped legs (:mod:`planner.fallback.grouped`) along
   grid paths in the one-at-a-time order: every robot whose next cell move
   is of one class (x, y, a diagonal) moves in the same leg, timed one robot
   after the other as early as the earlier ones allow; planned and certified
   in ``GROUPED_SHARE`` of what is left (keeping time to certify the
   one-at-a-time plan), certified only when the cost model ranks them below
   the one-at-a-time plan; when kept, the sweep (5.) runs only when the
   cost is not the duration (a field, a switch cost);
3. waves (:mod:`planner.fallback.waves`), planned and certified in at most
   ``WAVES_SHARE`` of what is left (keeping time to certify the
   one-at-a-time plan): many robots at once, each close to its straight
   line, built without a search; for swarms far cheaper than one at a time.
   The cheapest is kept (the others need no certificate);
4. the lower bound max(perim/4, max_i L_i / b_i) (:mod:`planner.fallback.bounds`), so the
   plan file can say how far from optimal the plan may be;
5. improvement until the deadline or until within ``gap`` of the lower
   bound: legs that move many robots together (:mod:`planner.fallback.sweep`).

Every plan this module returns has been accepted by the certificate as a
whole.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from ..certificate import Certificate, certify
from .. import budget as split
from ..budget import Amount, Budget, Stage, as_budget
from ..errors import DeadlineExceeded
from ..control.cost import CostModel
from ..control.plan import Controls, Leg, chain_controls, chain_legs, count_switches, one_at_a_time_configs
from ..result import Plan, Stats, Status, relative_gap
from ..problem.scenario import Scenario
from .bounds import path_lower_bounds
from .grouped import plan_grouped
from .prioritized import PrioritizedResult, plan_one_at_a_time
from .roadmap import Roadmap
from .sweep import sweep_legs
from .waves import plan_waves
from .waypoints import pieces_across

__all__ = ["FallbackResult", "plan_fallback", "DEFAULT_GAP"]

#: Anytime improvement stops once cost <= (1 + gap) * lower bound.
DEFAULT_GAP = 0.05

#: One-at-a-time plans list their legs (one per path segment, each with its
#: own optimal steps) and waypoints while legs x robots stays below this;
#: larger ones carry the control table alone (schedule and legs empty).
MAX_LEG_ENTRIES = 200_000


@dataclass(frozen=True)
class FallbackResult:
    """The best certified plan of this stage (``plan`` None when there is
    none; ``message`` says why)."""

    plan: Plan | None
    message: str
    collision_checks: int = 0


@dataclass(frozen=True)
class _Candidate:
    """A certified plan of this stage: ``planner`` names it in the stats when
    kept; ``found_at`` is the :func:`time.perf_counter` value it was
    certified at; ``summary`` says what it is."""

    planner: str
    legs: tuple[Leg, ...]
    configs: tuple[np.ndarray, ...]
    controls: Controls
    cert: Certificate
    found_at: float
    summary: str

    @property
    def cost(self) -> float:
        return self.controls.total_time


@dataclass(frozen=True)
class _NoPlan:
    """No plan of one kind, and why."""

    summary: str


def _score(model: CostModel, candidate: _Candidate | _NoPlan) -> float:
    """What ``candidate`` is ranked by (infinite when there is no plan)."""
    return model.cost(candidate.controls) if isinstance(candidate, _Candidate) else float("inf")


def _waves_candidate(scenario: Scenario, budget: Budget, seed: int, row_cost: tuple[float, float],
                     model: CostModel | None = None) -> _Candidate | _NoPlan:
    """Plan waves and certify them within ``budget``: the planning gets half
    of it, the certificate the rest, and the plan only as many rows as
    the certificate checks in that half (``row_cost`` = the budget a row
    costs with many robots moving, and with one, in its measure (work under a
    work limit, else seconds); see :func:`_certificate_row_cost`)."""
    many, one = row_cost
    planning = budget.share(0.5)
    half = budget.measure(planning.initial)
    if many <= 0 or one <= 0 or half <= 0:
        return _NoPlan("waves: no time to plan and certify them")

    def fits(sizes: list[tuple[int, int]]) -> bool:
        return sum(rows * (one if moving == 1 else many) for rows, moving in sizes) <= 0.8 * half

    try:
        res = plan_waves(scenario, deadline=planning, seed=seed, fits=fits, model=model)
    except DeadlineExceeded as exc:
        return _NoPlan(f"waves: timed out in the {exc.stage.value}")
    if not res.found:
        return _NoPlan(f"waves: {res.message}")
    controls = chain_controls(res.legs)
    try:
        cert = certify(scenario, controls, deadline=budget)
    except DeadlineExceeded as exc:
        return _NoPlan(f"waves: {res.message}, but timed out in the {exc.stage.value}")
    if not cert.ok:  # every test of the waves is a bound: a bug if it happens
        return _NoPlan(f"waves: {res.message}, rejected by the certificate: {cert.violations[0]}")
    return _Candidate("waves", res.legs, res.configs, controls, cert, time.perf_counter(),
                      f"waves: {res.message}")


#: Rows of the probe table that measures the certificate on a scene.
PROBE_ROWS = 8


def _grouped_candidate(scenario: Scenario, roadmap: Roadmap, first: PrioritizedResult,
                       budget: Budget, model: CostModel, rival: float) -> _Candidate | _NoPlan:
    """Grouped legs (:mod:`planner.fallback.grouped`) along grid paths in the
    one-at-a-time order of ``first``, certified within ``budget`` when
    ``model`` ranks them below ``rival`` (the one-at-a-time plan's cost): a
    plan that cannot be kept is not worth its certificate's work."""
    try:
        res = plan_grouped(scenario, roadmap, first.order, budget=budget, along=first.paths)
        if res.configs is None:
            return _NoPlan(res.message)
        legs = chain_legs(list(res.configs), scenario.max_speeds, budget)
        controls = chain_controls(legs, budget)
        cost = model.cost(controls)
        if not cost < rival:
            return _NoPlan(f"{res.message}; not certified: cost {cost:.6g}, no less than one at "
                           f"a time ({rival:.6g})")
        cert = certify(scenario, controls, deadline=budget)
    except DeadlineExceeded as exc:
        return _NoPlan(f"grouped legs: timed out in the {exc.stage.value}")
    if not cert.ok:  # every leg is a parallel move between free cell centres: a bug if it happens
        return _NoPlan(f"{res.message}, rejected by the certificate: {cert.violations[0]}")
    return _Candidate("grouped", legs, res.configs, controls, cert, time.perf_counter(), res.message)


def _certificate_row_cost(scenario: Scenario, budget: Budget, movers: str = "all") -> Amount:
    """What the certificate costs per row on this scene (1.2 x; seconds and
    work), the slope between probe tables of PROBE_ROWS and 4 PROBE_ROWS
    short rows (so the certificate's set-up does not count) in which every
    robot moves at its own speed (``movers="all"``: every check runs, as in
    a big wave) or robot 0 alone moves (``"one"``: as one at a time). The
    verdicts are not used. Zero when the budget runs out first."""
    n = scenario.n_robots
    rng = np.random.default_rng(0)
    costs = []
    for rows in (PROBE_ROWS, 4 * PROBE_ROWS):
        speeds = rng.uniform(-1.0, 1.0, (rows, n)) * np.asarray(scenario.max_speeds)
        if movers == "one":
            speeds[:, 1:] = 0.0
        probe = Controls(np.linspace(0.0, np.pi, rows, endpoint=False),
                         np.full(rows, 1e-6 * scenario.scale), speeds)
        mark = budget.mark()
        try:
            certify(scenario, probe, deadline=budget)
        except DeadlineExceeded:
            return Amount(0.0, 0.0)
        costs.append(budget.since(mark))

    def per_row(small: float, big: float) -> float:
        return 1.2 * max((big - small) / (3 * PROBE_ROWS), 0.25 * big / (4 * PROBE_ROWS))

    return Amount(per_row(costs[0].seconds, costs[1].seconds), per_row(costs[0].work, costs[1].work))


def _waves_plan_or_failure(waves: _Candidate | _NoPlan, scenario: Scenario, failed: Plan, seed: int,
                           t0: float, why: str) -> FallbackResult:
    """The plan of waves when there is one (one at a time failed: ``why``)."""
    if isinstance(waves, _NoPlan):
        return FallbackResult(None, f"{why}; {waves.summary}")
    lower = failed.steps.cost
    lb_gap = relative_gap(waves.cost, lower)
    extra = dict(failed.stats.extra)
    extra.update(optimal_search=failed.message, one_at_a_time=False, one_at_a_time_cost=None,
                 time_to_first_s=None, stage_time_to_first_s=waves.found_at - t0,
                 lower_bound_gap=lb_gap, waves=waves.summary, improver="none",
                 gap_history=[[waves.found_at - t0, lb_gap]],
                 min_clearance=waves.cert.min_clearance)
    schedule = pieces_across(waves.legs)
    stats = Stats(planner="waves", time_s=time.perf_counter() - t0,
                  collision_checks=failed.stats.collision_checks,
                  switches=count_switches(schedule), seed=seed, extra=extra)
    message = (f"feasible, many robots at once: cost {waves.cost:.6g} ({100 * lb_gap:.1f}% above "
               f"the lower bound {lower:.6g}; {waves.summary}; {why}; {failed.message})")
    plan = Plan(Status.FEASIBLE, message, scenario, failed.steps, schedule, waves.controls, stats,
                waves.legs, tuple(waves.configs), 0.0)
    return FallbackResult(plan, message)


@dataclass(frozen=True)
class _First:
    """The one-at-a-time plan (not certified yet), the roadmap it was found
    on and what finding it took; ``configs`` and ``legs`` are empty when the
    plan is too large to list (:data:`MAX_LEG_ENTRIES`)."""

    found: PrioritizedResult
    roadmap: Roadmap
    configs: tuple[np.ndarray, ...]
    legs: tuple[Leg, ...]
    controls: Controls
    took: Amount


def _one_at_a_time(scenario: Scenario, budget: Budget, seed: int) -> _First | _NoPlan:
    """The one-at-a-time plan on the roadmap, or why there is none."""
    mark = budget.mark()
    try:
        roadmap = Roadmap(scenario, deadline=budget)
        first = plan_one_at_a_time(scenario, deadline=budget, seed=seed, roadmap=roadmap)
    except DeadlineExceeded as exc:
        return _NoPlan(f"no one-at-a-time plan: timed out in the {exc.stage.value}")
    if not first.found:
        return _NoPlan(f"no one-at-a-time plan: {first.message}")
    took = budget.since(mark)
    n_rows = sum(max(len(path.points) - 1, 0) for _, path in first.moves)
    if (n_rows + 1) * scenario.n_robots > MAX_LEG_ENTRIES:  # too large to list: the table alone
        return _First(first, roadmap, (), (), first.controls(scenario.n_robots), took)
    try:  # the clock read at every leg, no work counted (a plan of thousands of legs)
        configs = one_at_a_time_configs(scenario, first.moves)
        legs = chain_legs(configs, scenario.max_speeds, budget, Stage.ONE_AT_A_TIME, 0)
        controls = chain_controls(legs, budget, Stage.ONE_AT_A_TIME, 0)
    except DeadlineExceeded as exc:
        return _NoPlan(f"a one-at-a-time plan was found but timed out in the {exc.stage.value}")
    return _First(first, roadmap, tuple(configs), legs, controls, took)


def _grouped_along_first(scenario: Scenario, first: _First | _NoPlan, budget: Budget,
                         keep: Amount, model: CostModel) -> _Candidate | _NoPlan:
    """Grouped legs along the one-at-a-time paths, in what is left after
    twice ``keep`` (the room the one-at-a-time plan's certificate should
    need): a grouped plan cut short must not cost the plan that exists."""
    if isinstance(first, _NoPlan):
        return _NoPlan("grouped legs: no one-at-a-time order")
    if first.found.stepped_aside:  # grouped legs follow each robot's one path
        return _NoPlan("grouped legs: robots stepped aside")
    return _grouped_candidate(scenario, first.roadmap, first.found,
                              budget.share(split.GROUPED_SHARE, 2.0 * keep + split.CHAIN_CERT),
                              model, model.cost(first.controls))


def _certified_first(scenario: Scenario, budget: Budget,
                     first: _First) -> tuple[_Candidate, Amount] | str:
    """The one-at-a-time plan certified, and what certifying took per row
    (to keep room for an improved plan of about as many rows); or why not."""
    mark = budget.mark()
    try:
        cert = certify(scenario, first.controls, deadline=budget)
    except DeadlineExceeded as exc:
        return f"a one-at-a-time plan was found but timed out in the {exc.stage.value}"
    per_row = (1.0 / max(len(first.controls), 1)) * budget.since(mark)
    if not cert.ok:
        return f"the one-at-a-time plan was rejected by the certificate: {cert.violations[0]}"
    return _Candidate("prioritized", first.legs, first.configs, first.controls, cert,
                      time.perf_counter(), ""), per_row


def _exists(scenario: Scenario, budget: Budget, first: _First, keep: Amount) -> bool:
    """Whether the one-at-a-time plan passes the certificate, when there is
    room for it (it is not the plan kept: this only says it exists)."""
    reserve = split.CHAIN_CERT
    if budget.measure(budget.left()) <= budget.measure(2.0 * keep + reserve):
        return False
    try:
        return certify(scenario, first.controls, deadline=budget.less(reserve)).ok
    except DeadlineExceeded:
        return False


def _second_waves(scenario: Scenario, budget: Budget, waves: _NoPlan, seed: int,
                  row_cost: tuple[float, float], model: CostModel) -> _Candidate | _NoPlan:
    """A second chance for the waves with all that is left (the sweep, when
    it runs, starts from whichever plan is cheaper)."""
    second = _waves_candidate(scenario, budget.less(split.CHAIN_CERT), seed, row_cost, model)
    if isinstance(second, _Candidate):
        return second
    return _NoPlan(f"{waves.summary}; again: {second.summary}")


@dataclass(frozen=True)
class _Bound:
    """The lower bound: ``paths`` (each robot's shortest path length, at
    least), ``path_bound`` = max_i L_i / b_i, and ``lower`` = the larger of
    that and the optimal cost."""

    paths: np.ndarray
    path_bound: float
    lower: float


def _lower_bound(scenario: Scenario, failed: Plan, first: _First, budget: Budget) -> _Bound:
    # found: every robot has a free path
    upper = np.array([p.length for p in first.found.free_paths if p is not None])
    bounds = path_lower_bounds(scenario, upper, deadline=budget.share(split.BOUND_SHARE),
                               max_speeds=scenario.max_speeds)
    # At |v_i| <= b_i robot i needs at least L_i / b_i seconds.
    path_bound = float((bounds / scenario.max_speeds).max(initial=0.0))
    return _Bound(bounds, path_bound, max(failed.steps.cost, path_bound))


def _history(best: _Candidate, first_plan: _Candidate | None, waves: _Candidate | _NoPlan,
             t0: float) -> list[tuple[float, float]]:
    """(seconds since ``t0``, cost) of each plan that was the best so far
    (``first_plan``: the one-at-a-time plan, when certified)."""
    if best is not first_plan or not isinstance(waves, _Candidate):
        return [(best.found_at - t0, best.cost)]
    # certified first, then the cheaper one at a time
    history = sorted([(waves.found_at - t0, waves.cost), (best.found_at - t0, best.cost)])
    return [h for q, h in enumerate(history) if q == 0 or h[1] < history[0][1]]


def _sweep(scenario: Scenario, first: _First, budget: Budget, *, incumbent: float, target: float,
           cert_per_row: Amount, seed: int, model: CostModel) -> tuple[_Candidate | None, str, int]:
    """Legs that move many robots together along the one-at-a-time paths
    (:mod:`planner.fallback.sweep`), certified: (the plan when it is
    certified and beats ``incumbent``, else None; what the sweep did; its
    collision checks)."""
    better = sweep_legs(scenario, first.found, first.roadmap, deadline=budget.less(split.CHAIN_CERT),
                        seed=seed, target=target, incumbent=incumbent,
                        finish_time=2.0 * first.took + split.CHAIN_CERT, cert_per_row=cert_per_row,
                        model=model)
    checks, improver = better.collision_checks, better.summary
    if better.configs is None:
        return None, improver, checks
    controls = chain_controls(better.legs)
    try:
        cert = certify(scenario, controls, deadline=budget)
    except DeadlineExceeded:  # keep the certified first plan
        return None, improver + "; no time left to certify it", checks
    if not cert.ok:
        return None, improver + f"; rejected by the certificate: {cert.violations[0]}", checks
    if not model.cost(controls) < incumbent:  # certified, but no faster than the plan in hand
        return None, improver + "; not faster than the one-at-a-time plan", checks
    # the sweep along the one-at-a-time paths beat all
    return (_Candidate("prioritized+sweep", better.legs, better.configs, controls, cert,
                       time.perf_counter(), improver), improver, checks)


def plan_fallback(scenario: Scenario, failed: Plan, *, deadline: float | Budget, seed: int,
                  gap: float = DEFAULT_GAP, model: CostModel | None = None) -> FallbackResult:
    """A certified plan when some one-at-a-time order works, improved until
    ``deadline`` or within ``gap`` of the lower bound.

    Parameters
    ----------
    scenario : Scenario
    failed : Plan
        The optimal search's ``not_found`` plan (its steps, message, stats).
    deadline : float or Budget
        ``time.perf_counter()`` value, or the fallbacks' budget
        (:mod:`planner.budget`; every share below is taken from it).
    seed : int
    gap : float
        Stop improving once cost <= (1 + gap) * lower bound.
    model : CostModel, optional
        How one at a time, the waves and the sweep are ranked against each
        other (:mod:`planner.control.cost`); default: their duration. With a
        field, :func:`planner.solve` passes the field's model, which adds
        the rotations each instant-jump table needs, so a plan of many waves
        does not win by a hair and lose by its turns.
    """
    t0 = time.perf_counter()
    budget = as_budget(deadline)
    # One at a time is planned first (it exists most often), then waves (far
    # cheaper for swarms) are planned and certified in part of what is left,
    # keeping room to certify the one-at-a-time plan, which is certified only
    # when it is the one kept.
    probe = budget.share(split.PROBE_SHARE)
    row_cost = (_certificate_row_cost(scenario, probe, "all"),
                _certificate_row_cost(scenario, probe, "one"))
    measured = (budget.measure(row_cost[0]), budget.measure(row_cost[1]))
    first = _one_at_a_time(scenario, budget, seed)
    keep = len(first.controls) * row_cost[1] if isinstance(first, _First) else Amount(0.0, 0.0)
    model = CostModel() if model is None else model
    grouped = _grouped_along_first(scenario, first, budget, keep, model)
    left = budget.left()
    waves_budget = budget.slice(Amount(min(split.WAVES_SHARE * left.seconds, left.seconds - keep.seconds),
                                       min(split.WAVES_SHARE * left.work, left.work - keep.work)))
    waves = (_waves_candidate(scenario, waves_budget, seed, measured, model)
             if waves_budget.exhausted() is None else _NoPlan("waves: no time left"))
    if isinstance(first, _NoPlan):
        return _waves_plan_or_failure(waves, scenario, failed, seed, t0, first.summary)
    first_plan, cert_per_row = None, row_cost[0]
    if min(_score(model, waves), _score(model, grouped)) < model.cost(first.controls):
        # the waves or grouped legs are kept: the one-at-a-time plan is certified
        # only to say that it exists (stats one_at_a_time), when there is room for it
        first_certified = _exists(scenario, budget, first, keep)
    else:
        checked = _certified_first(scenario, budget, first)
        if isinstance(checked, str):
            return _waves_plan_or_failure(waves, scenario, failed, seed, t0, checked)
        first_plan, cert_per_row = checked
        first_certified = True
        if isinstance(waves, _NoPlan) and \
                budget.measure(budget.left()) > budget.measure(split.SECOND_WAVES):
            waves = _second_waves(scenario, budget, waves, seed, measured, model)
    bound = _lower_bound(scenario, failed, first, budget)
    # the first of the cheapest, in this order
    best = min((c for c in (first_plan, waves, grouped) if isinstance(c, _Candidate)),
               key=lambda c: model.cost(c.controls))
    history = _history(best, first_plan, waves, t0)
    improver, checks = "none", 0
    # the sweep follows each robot's one path: not after robots stepped aside;
    # after grouped legs only when the cost is not the duration (they are
    # never slower than one at a time along the same cells, but under a
    # field they may turn more than the sweep's merged legs)
    if first.legs and (best.planner != "grouped" or not model.is_time) and not first.found.stepped_aside \
            and model.cost(best.controls) > (1 + gap) * bound.lower \
            and budget.less(split.CHAIN_CERT).exhausted() is None:
        swept, improver, checks = _sweep(scenario, first, budget, incumbent=model.cost(best.controls),
                                         target=(1 + gap) * bound.lower, cert_per_row=cert_per_row,
                                         seed=seed, model=model)
        if swept is not None:
            best = swept
            history.append((swept.found_at - t0, swept.cost))
    notes = dict(improver=improver, waves=waves.summary, grouped=grouped.summary)
    return _feasible(scenario, failed, first, best, bound, history, first_certified=first_certified,
                     notes=notes, gap=gap, checks=checks, seed=seed, t0=t0, model=model)


def _feasible(scenario: Scenario, failed: Plan, first: _First, best: _Candidate, bound: _Bound,
              history: list[tuple[float, float]], *, first_certified: bool, notes: dict[str, str],
              gap: float, checks: int, seed: int, t0: float, model: CostModel) -> FallbackResult:
    """The plan of ``best``, its stats saying what else was found and tried
    (``notes``: the improver's, the waves' and the grouped legs' summaries)."""
    schedule = pieces_across(best.legs)
    moving = "one robot at a time" if best.planner == "prioritized" else "many robots at once"
    lower = bound.lower
    lb_gap = best.cost / lower - 1.0 if lower > 0 else 0.0
    first_cost = first.controls.total_time
    extra = dict(failed.stats.extra)
    extra.update(optimal_search=failed.message, one_at_a_time=first_certified,
                 # a cost claimed is a cost checked
                 one_at_a_time_cost=first_cost if first_certified else None,
                 one_at_a_time_model_cost=model.cost(first.controls) if first_certified else None,
                 order=list(first.found.order), orders_tried=first.found.orders_tried,
                 time_to_first_s=None, stage_time_to_first_s=history[0][0],
                 roadmap_nodes=int(len(first.roadmap.nodes)), roadmap_spacing=first.roadmap.spacing,
                 path_lower_bounds=bound.paths.tolist(), lower_bound_gap=lb_gap, gap_target=gap,
                 improver=notes["improver"], waves=notes["waves"], grouped=notes["grouped"],
                 gap_history=[[t, c / failed.steps.cost - 1.0 if failed.steps.cost > 0 else 0.0]
                              for t, c in history],
                 min_clearance=best.cert.min_clearance)
    stats = Stats(planner=best.planner,
                  time_s=time.perf_counter() - t0,
                  collision_checks=failed.stats.collision_checks + checks,
                  switches=count_switches(schedule), seed=seed, extra=extra)
    exists = ("a one-at-a-time plan exists" if first_certified
              else "a one-at-a-time plan was found (not certified: a cheaper plan was kept)")
    message = (f"feasible, {moving}: cost {best.cost:.6g} ({100 * lb_gap:.1f}% above the lower "
               f"bound {lower:.6g}; {exists}, cost {first_cost:.6g}; {failed.message})")
    plan = Plan(Status.FEASIBLE, message, scenario, failed.steps, schedule, best.controls, stats,
                best.legs, tuple(best.configs), bound.path_bound)
    return FallbackResult(plan, message, checks)


def with_first_plan_time(plan: Plan, offset: float) -> Plan:
    """``stats.extra['time_to_first_s']`` measured from the start of solve()."""
    extra = dict(plan.stats.extra)
    extra["time_to_first_s"] = offset + float(extra.get("stage_time_to_first_s", 0.0))
    return replace(plan, stats=replace(plan.stats, extra=extra))
