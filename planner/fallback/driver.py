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
   one-at-a-time plan); when kept, the sweep (5.) does not run;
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

from ..certificate import certify
from .. import budget as split
from ..budget import Amount, Budget, Stage, as_budget
from ..errors import DeadlineExceeded
from ..control.cost import CostModel
from ..control.plan import Controls, Leg, chain_controls, chain_legs, count_switches, one_at_a_time_configs
from ..result import Plan, Stats, Status, relative_gap
from ..problem.scenario import Scenario
from .grouped import plan_grouped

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
class _Waves:
    """A certified plan of waves (``legs`` None when there is none)."""

    legs: tuple[Leg, ...] | None
    configs: tuple
    controls: Controls | None
    cert: object
    cost: float
    found_at: float
    summary: str

    @property
    def found(self) -> bool:
        return self.legs is not None

    @classmethod
    def none(cls, why: str) -> "_Waves":
        """No plan of waves, and why."""
        return cls(None, (), None, None, float("inf"), time.perf_counter(), why)


def _waves_candidate(scenario: Scenario, budget: Budget, seed: int, row_cost,
                     model: CostModel | None = None) -> _Waves:
    """Plan waves and certify them within ``budget``: the planning gets half
    of it, the certificate the rest, and the plan only as many rows as
    the certificate checks in that half (``row_cost`` = the budget a row
    costs with many robots moving, and with one, in its measure (work under a
    work limit, else seconds); see :func:`_certificate_row_cost`)."""
    from .waves import plan_waves

    none = _Waves.none
    many, one = row_cost
    planning = budget.share(0.5)
    half = budget.measure(planning.initial)
    if many <= 0 or one <= 0 or half <= 0:
        return none("waves: no time to plan and certify them")

    def fits(sizes):
        return sum(rows * (one if moving == 1 else many) for rows, moving in sizes) <= 0.8 * half

    try:
        res = plan_waves(scenario, deadline=planning, seed=seed, fits=fits, model=model)
    except DeadlineExceeded as exc:
        return none(f"waves: timed out in the {exc.stage.value}")
    if not res.found:
        return none(f"waves: {res.message}")
    controls = chain_controls(res.legs)
    try:
        cert = certify(scenario, controls, deadline=budget)
    except DeadlineExceeded as exc:
        return none(f"waves: {res.message}, but timed out in the {exc.stage.value}")
    if not cert.ok:  # every test of the waves is a bound: a bug if it happens
        return none(f"waves: {res.message}, rejected by the certificate: {cert.violations[0]}")
    return _Waves(res.legs, res.configs, controls, cert, controls.total_time, time.perf_counter(),
                  f"waves: {res.message}")


#: Rows of the probe table that measures the certificate on a scene.
PROBE_ROWS = 8


def _grouped_candidate(scenario: Scenario, roadmap, first, budget: Budget) -> _Waves:
    """Grouped legs (:mod:`planner.fallback.grouped`) along grid paths in the
    one-at-a-time order of ``first``, certified within ``budget``."""
    none = _Waves.none
    try:
        res = plan_grouped(scenario, roadmap, first.order, budget=budget, along=first.paths)
        if not res.found:
            return none(res.message)
        legs = chain_legs(list(res.configs), scenario.max_speeds, budget)
        controls = chain_controls(legs, budget)
        cert = certify(scenario, controls, deadline=budget)
    except DeadlineExceeded as exc:
        return none(f"grouped legs: timed out in the {exc.stage.value}")
    if not cert.ok:  # every leg is a parallel move between free cell centres: a bug if it happens
        return none(f"{res.message}, rejected by the certificate: {cert.violations[0]}")
    return _Waves(legs, res.configs, controls, cert, controls.total_time, time.perf_counter(), res.message)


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


def _waves_plan_or_failure(waves: _Waves, scenario: Scenario, failed: Plan, seed: int, t0: float,
                             why: str) -> FallbackResult:
    """The plan of waves when there is one (one at a time failed: ``why``)."""
    if not waves.found:
        return FallbackResult(None, f"{why}; {waves.summary}")
    lower = failed.steps.cost
    lb_gap = relative_gap(waves.cost, lower)
    extra = dict(failed.stats.extra)
    extra.update(optimal_search=failed.message, one_at_a_time=False, one_at_a_time_cost=None,
                 time_to_first_s=None, stage_time_to_first_s=waves.found_at - t0,
                 lower_bound_gap=lb_gap, waves=waves.summary, improver="none",
                 gap_history=[[waves.found_at - t0, lb_gap]],
                 min_clearance=waves.cert.min_clearance)
    from .waypoints import pieces_across

    schedule = pieces_across(waves.legs)
    stats = Stats(planner="waves", time_s=time.perf_counter() - t0,
                  collision_checks=failed.stats.collision_checks,
                  switches=count_switches(schedule), seed=seed, extra=extra)
    message = (f"feasible, many robots at once: cost {waves.cost:.6g} ({100 * lb_gap:.1f}% above "
               f"the lower bound {lower:.6g}; {waves.summary}; {why}; {failed.message})")
    plan = Plan(Status.FEASIBLE, message, scenario, failed.steps, schedule, waves.controls, stats,
                waves.legs, tuple(waves.configs), 0.0)
    return FallbackResult(plan, message)


def plan_fallback(scenario: Scenario, failed: Plan, *, deadline: "float | Budget", seed: int,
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
    from .bounds import path_lower_bounds
    from .prioritized import plan_one_at_a_time
    from .roadmap import Roadmap
    from .waypoints import pieces_across

    t0 = time.perf_counter()
    budget = as_budget(deadline)
    # One at a time is planned first (it exists most often), then waves (far
    # cheaper for swarms) are planned and certified in part of what is left,
    # keeping room to certify the one-at-a-time plan, which is certified only
    # when it is the one kept.
    probe = budget.share(split.PROBE_SHARE)
    row_cost = (_certificate_row_cost(scenario, probe, "all"),
                _certificate_row_cost(scenario, probe, "one"))
    first, why = None, ""
    mark = budget.mark()
    try:
        roadmap = Roadmap(scenario, deadline=budget)
        first = plan_one_at_a_time(scenario, deadline=budget, seed=seed, roadmap=roadmap)
        if not first.found:
            first, why = None, f"no one-at-a-time plan: {first.message}"
    except DeadlineExceeded as exc:
        why = f"no one-at-a-time plan: timed out in the {exc.stage.value}"
    first_took = budget.since(mark)
    if first is not None:
        n_rows = sum(max(len(path.points) - 1, 0) for _, path in first.moves)
        if (n_rows + 1) * scenario.n_robots <= MAX_LEG_ENTRIES:
            try:  # the clock read at every leg, no work counted (a plan of thousands of legs)
                configs = one_at_a_time_configs(scenario, first.moves)
                legs = chain_legs(configs, scenario.max_speeds, budget, Stage.ONE_AT_A_TIME, 0)
                controls = chain_controls(legs, budget, Stage.ONE_AT_A_TIME, 0)
            except DeadlineExceeded as exc:
                first, why = None, f"a one-at-a-time plan was found but timed out in the {exc.stage.value}"
        else:  # too large to list every configuration: the control table alone
            configs, legs = [], ()
            controls = first.controls(scenario.n_robots)
    keep = len(controls) * row_cost[1] if first is not None else Amount(0.0, 0.0)
    # twice the room the one-at-a-time plan's certificate should need: a
    # grouped plan cut short must not cost the plan that exists
    if first is None or first.stepped_aside:  # grouped legs follow each robot's one path
        grouped = _Waves.none("grouped legs: " + ("robots stepped aside" if first else "no one-at-a-time order"))
    else:
        grouped = _grouped_candidate(scenario, roadmap, first,
                                     budget.share(split.GROUPED_SHARE, 2.0 * keep + split.CHAIN_CERT))
    left = budget.left()
    waves_budget = budget.slice(Amount(min(split.WAVES_SHARE * left.seconds, left.seconds - keep.seconds),
                                       min(split.WAVES_SHARE * left.work, left.work - keep.work)))
    model = CostModel() if model is None else model
    waves = (_waves_candidate(scenario, waves_budget, seed, tuple(budget.measure(c) for c in row_cost),
                              model)
             if waves_budget.exhausted() is None else _Waves.none("waves: no time left"))
    if first is None:
        return _waves_plan_or_failure(waves, scenario, failed, seed, t0, why)
    first_cost = controls.total_time
    first_score = model.cost(controls)  # what the candidates are ranked by
    waves_score = model.cost(waves.controls) if waves.found else float("inf")
    grouped_score = model.cost(grouped.controls) if grouped.found else float("inf")
    reserve = split.CHAIN_CERT
    cert_per_row = row_cost[0]
    if min(waves_score, grouped_score) < first_score:
        # the waves or grouped legs are kept: the one-at-a-time plan is certified
        # only to say that it exists (stats one_at_a_time), when there is room for it
        cert = None
        t_first = waves.found_at if waves_score < grouped_score else grouped.found_at
        first_certified = False
        if budget.measure(budget.left()) > budget.measure(2.0 * keep + reserve):
            try:
                first_certified = certify(scenario, controls, deadline=budget.less(reserve)).ok
            except DeadlineExceeded:
                pass
    else:
        mark = budget.mark()
        try:
            cert = certify(scenario, controls, deadline=budget)
        except DeadlineExceeded as exc:
            return _waves_plan_or_failure(waves, scenario, failed, seed, t0,
                                          f"a one-at-a-time plan was found "
                                          f"but timed out in the {exc.stage.value}")
        # Keep room to certify an improved plan (about as many rows) in the budget.
        cert_per_row = (1.0 / max(len(controls), 1)) * budget.since(mark)
        if not cert.ok:
            return _waves_plan_or_failure(waves, scenario, failed, seed, t0,
                                          f"the one-at-a-time plan was rejected "
                                          f"by the certificate: {cert.violations[0]}")
        t_first = time.perf_counter()
        first_certified = True
        if not waves.found and budget.measure(budget.left()) > budget.measure(split.SECOND_WAVES):
            # a second chance with all that is left (the sweep, when it
            # runs, starts from whichever plan is cheaper)
            second = _waves_candidate(scenario, budget.less(reserve), seed,
                                      tuple(budget.measure(c) for c in row_cost), model)
            if second.found:
                waves, waves_score = second, model.cost(second.controls)
            else:
                waves = replace(waves, summary=f"{waves.summary}; again: {second.summary}")
    upper = np.array([p.length for p in first.free_paths])
    bounds = path_lower_bounds(scenario, upper, deadline=budget.share(split.BOUND_SHARE),
                               max_speeds=scenario.max_speeds)
    # At |v_i| <= b_i robot i needs at least L_i / b_i seconds.
    path_bound = float((bounds / scenario.max_speeds).max(initial=0.0))
    lower = max(failed.steps.cost, path_bound)

    best_legs, best_configs, best_cost, best_score = legs, configs, first_cost, first_score
    history = [(t_first - t0, first_cost)]
    checks = 0
    improver = "none"
    planner = "prioritized"
    if waves_score < best_score:
        best_legs, best_configs, best_cost, best_score = waves.legs, waves.configs, waves.cost, \
            waves_score
        controls, cert = waves.controls, waves.cert
        planner = "waves"
        history = [(waves.found_at - t0, waves.cost)]
    elif waves.found:  # certified first, then the cheaper one at a time
        history = sorted([(waves.found_at - t0, waves.cost), (t_first - t0, first_cost)])
        history = [h for q, h in enumerate(history) if q == 0 or h[1] < history[0][1]]
    if grouped_score < best_score:
        best_legs, best_configs, best_cost, best_score = grouped.legs, grouped.configs, grouped.cost, \
            grouped_score
        controls, cert, planner = grouped.controls, grouped.cert, "grouped"
        history = [(grouped.found_at - t0, grouped.cost)]
    # the sweep follows each robot's one path: not after robots stepped aside
    if legs and planner != "grouped" and not first.stepped_aside and best_score > (1 + gap) * lower \
            and budget.less(reserve).exhausted() is None:
        from .sweep import sweep_legs

        better = sweep_legs(scenario, first, roadmap, deadline=budget.less(reserve), seed=seed,
                            target=(1 + gap) * lower, incumbent=best_score,
                            finish_time=2.0 * first_took + split.CHAIN_CERT, cert_per_row=cert_per_row,
                            model=model)
        checks += better.collision_checks
        improver = better.summary
        if better.configs is not None:
            ctl2 = chain_controls(better.legs)
            try:
                cert2 = certify(scenario, ctl2, deadline=budget)
            except DeadlineExceeded:  # keep the certified first plan
                cert2 = None
                improver += "; no time left to certify it"
            if cert2 is None:
                pass
            elif cert2.ok and model.cost(ctl2) < best_score:
                best_legs, best_configs, best_cost, best_score, controls, cert = \
                    better.legs, better.configs, ctl2.total_time, model.cost(ctl2), ctl2, cert2
                planner = "prioritized+sweep"  # the sweep along the one-at-a-time paths beat all
                history.append((time.perf_counter() - t0, best_cost))
            elif not cert2.ok:
                improver += f"; rejected by the certificate: {cert2.violations[0]}"
            else:  # certified, but no faster than the plan in hand
                improver += "; not faster than the one-at-a-time plan"
    schedule = pieces_across(best_legs)
    moving = "one robot at a time" if best_legs is legs else "many robots at once"
    lb_gap = best_cost / lower - 1.0 if lower > 0 else 0.0
    extra = dict(failed.stats.extra)
    first_cost_known = first_cost if first_certified else None  # a cost claimed is a cost checked
    extra.update(optimal_search=failed.message, one_at_a_time=first_certified,
                 one_at_a_time_cost=first_cost_known,
                 one_at_a_time_model_cost=first_score if first_certified else None,
                 order=list(first.order), orders_tried=first.orders_tried,
                 time_to_first_s=None, stage_time_to_first_s=history[0][0],
                 roadmap_nodes=int(len(roadmap.nodes)), roadmap_spacing=roadmap.spacing,
                 path_lower_bounds=bounds.tolist(), lower_bound_gap=lb_gap, gap_target=gap,
                 improver=improver, waves=waves.summary, grouped=grouped.summary,
                 gap_history=[[t, c / failed.steps.cost - 1.0 if failed.steps.cost > 0 else 0.0]
                              for t, c in history],
                 min_clearance=cert.min_clearance)
    stats = Stats(planner=planner,
                  time_s=time.perf_counter() - t0,
                  collision_checks=failed.stats.collision_checks + checks,
                  switches=count_switches(schedule), seed=seed, extra=extra)
    exists = ("a one-at-a-time plan exists" if first_certified
              else "a one-at-a-time plan was found (not certified: a cheaper plan was kept)")
    message = (f"feasible, {moving}: cost {best_cost:.6g} ({100 * lb_gap:.1f}% above the lower "
               f"bound {lower:.6g}; {exists}, cost {first_cost:.6g}; {failed.message})")
    plan = Plan(Status.FEASIBLE, message, scenario, failed.steps, schedule, controls, stats,
                best_legs, tuple(best_configs), path_bound)
    return FallbackResult(plan, message, checks)


def with_first_plan_time(plan: Plan, offset: float) -> Plan:
    """``stats.extra['time_to_first_s']`` measured from the start of solve()."""
    extra = dict(plan.stats.extra)
    extra["time_to_first_s"] = offset + float(extra.get("stage_time_to_first_s", 0.0))
    return replace(plan, stats=replace(plan.stats, extra=extra))
