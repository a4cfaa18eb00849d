"""Anytime planning in clutter: a first plan fast, then better ones.

The stage :func:`planner.solve` runs when no optimal plan was found:

1. waves (:mod:`planner.clutter.waves`), planned and certified in at most
   ``WAVES_SHARE`` of the stage's time: many robots at once, each close to its straight line, built
   without a search; for swarms far cheaper than one at a time;
2. a one-at-a-time plan (:mod:`planner.clutter.prioritized`) on the roadmap
   (:mod:`planner.clutter.roadmap`), certified: it exists far more often than an
   optimal plan and takes milliseconds to find; the cheaper of the two is kept;
3. the lower bound max(perim/4, max_i L_i) (:mod:`planner.clutter.bounds`), so the
   plan file can say how far from optimal the plan may be;
4. improvement until the deadline or until within ``gap`` of the lower
   bound: legs that move many robots together (:mod:`planner.clutter.sweep`).

Every plan this module returns has been accepted by the certificate as a
whole.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from ..certificate import certify
from ..errors import DeadlineExceeded
from ..control.plan import Controls, Leg, Piece, Plan, Stats, Status, count_switches
from ..problem.scenario import Scenario
from ..control.steps import optimal_steps

__all__ = ["DecoupledResult", "plan_decoupled", "chain_legs", "DEFAULT_GAP", "BOUND_SHARE",
           "WAVES_SHARE"]

#: Anytime improvement stops once cost <= (1 + gap) * lower bound.
DEFAULT_GAP = 0.05

#: One-at-a-time plans list their legs (one per path segment, each with its
#: own optimal steps) and waypoints while legs x robots stays below this;
#: larger ones carry the control table alone (schedule and legs empty).
MAX_LEG_ENTRIES = 200_000

#: Share of the time left after the first plan that the lower bound may use.
BOUND_SHARE = 0.15


@dataclass(frozen=True)
class DecoupledResult:
    """The best certified plan of this stage (``plan`` None when there is
    none; ``message`` says why)."""

    plan: Plan | None
    message: str
    collision_checks: int = 0


def chain_legs(configs, max_speeds=None) -> tuple[Leg, ...]:
    """Legs between consecutive configurations (each (n, 2)), each executed by
    its own optimal steps (robots' top speeds ``max_speeds``) in the paper's order."""
    legs = []
    for a, b in zip(configs[:-1], configs[1:]):
        steps = optimal_steps(a - b, max_speeds)
        legs.append(Leg(a, b, steps, tuple(Piece(j, float(t)) for j, t in enumerate(steps.durations))))
    return tuple(legs)


def _one_at_a_time_configs(scenario: Scenario, paths, order) -> list[np.ndarray]:
    """Configurations after each segment of each robot's path, in order."""
    pos = np.array(scenario.starts, dtype=float)
    configs = [pos.copy()]
    for i in order:
        pts = paths[i].points
        for p in pts[1:]:
            if np.array_equal(p, pos[i]):
                continue
            pos[i] = p
            configs.append(pos.copy())
    return configs


#: Share of the stage's time the waves (:mod:`planner.clutter.waves`) may
#: use, their certificate included; one at a time gets the rest.
WAVES_SHARE = 0.4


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


def _waves_candidate(scenario: Scenario, deadline: float, seed: int, cert_per_row: float) -> _Waves:
    """Plan waves and certify them by ``deadline``: the planning gets half
    the time, the certificate the rest, and the plan at most as many rows as
    the certificate (``cert_per_row`` seconds a row, measured on the
    in-order table) checks in that half."""
    from .waves import MAX_ROWS, plan_waves

    def none(why):
        return _Waves(None, (), None, None, float("inf"), time.perf_counter(), why)

    half = 0.5 * (deadline - time.perf_counter())
    rows = MAX_ROWS if cert_per_row <= 0 else int(min(MAX_ROWS, 0.8 * half / cert_per_row))
    if rows < 1:
        return none("waves: no time to certify even one row")
    try:
        res = plan_waves(scenario, deadline=time.perf_counter() + half, seed=seed, max_rows=rows)
    except DeadlineExceeded as exc:
        return none(f"waves: timed out in the {exc.stage.value}")
    if not res.found:
        return none(f"waves: {res.message}")
    controls = controls_of(res.legs)
    try:
        cert = certify(scenario, controls, deadline=deadline)
    except DeadlineExceeded as exc:
        return none(f"waves: {res.message}, but timed out in the {exc.stage.value}")
    if not cert.ok:  # every test of the waves is a bound: a bug if it happens
        return none(f"waves: {res.message}, rejected by the certificate: {cert.violations[0]}")
    return _Waves(res.legs, res.configs, controls, cert, controls.total_time, time.perf_counter(),
                  f"waves: {res.message}")


def _waves_or(waves: _Waves, scenario: Scenario, failed: Plan, seed: int, t0: float,
              why: str) -> DecoupledResult:
    """The plan of waves when there is one (one at a time failed: ``why``)."""
    if not waves.found:
        return DecoupledResult(None, f"{why}; {waves.summary}")
    lower = failed.steps.cost
    lb_gap = waves.cost / lower - 1.0 if lower > 0 else 0.0
    extra = dict(failed.stats.extra)
    extra.update(optimal_search=failed.message, one_at_a_time=False, one_at_a_time_cost=None,
                 time_to_first_s=None, stage_time_to_first_s=waves.found_at - t0,
                 lower_bound_gap=lb_gap, waves=waves.summary, improver="none",
                 gap_history=[[waves.found_at - t0, waves.cost / lower - 1.0 if lower > 0 else 0.0]],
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
    return DecoupledResult(plan, message)


def controls_of(legs) -> Controls:
    return Controls.concatenate(Controls.from_schedule(leg.steps, leg.schedule) for leg in legs)


def plan_decoupled(scenario: Scenario, failed: Plan, *, deadline: float, seed: int,
                   gap: float = DEFAULT_GAP) -> DecoupledResult:
    """A certified plan when some one-at-a-time order works, improved until
    ``deadline`` or within ``gap`` of the lower bound.

    Parameters
    ----------
    scenario : Scenario
    failed : Plan
        The optimal search's ``not_found`` plan (its steps, message, stats).
    deadline : float
        ``time.perf_counter()`` value.
    seed : int
    gap : float
        Stop improving once cost <= (1 + gap) * lower bound.
    """
    from .bounds import path_lower_bounds
    from .prioritized import plan_one_at_a_time
    from .roadmap import Roadmap
    from .waypoints import pieces_across

    t0 = time.perf_counter()
    # Waves first (fast, and far cheaper than one at a time for swarms), in
    # part of the time; then one at a time, which finds a plan more often.
    # the in-order certificate's time per row estimates the waves' certificate
    per_row = failed.stats.extra.get("certificate_s", 0.0) / max(failed.steps.eta, 1)
    waves = _waves_candidate(scenario, t0 + WAVES_SHARE * (deadline - t0), seed, per_row)
    try:
        roadmap = Roadmap(scenario, deadline=deadline)
        first = plan_one_at_a_time(scenario, deadline=deadline, seed=seed, roadmap=roadmap)
    except DeadlineExceeded as exc:
        return _waves_or(waves, scenario, failed, seed, t0,
                         f"no one-at-a-time plan: timed out in the {exc.stage.value}")
    if not first.found:
        return _waves_or(waves, scenario, failed, seed, t0, f"no one-at-a-time plan: {first.message}")
    n_rows = sum(max(len(first.paths[i].points) - 1, 0) for i in first.order)
    if (n_rows + 1) * scenario.n_robots <= MAX_LEG_ENTRIES:
        configs = _one_at_a_time_configs(scenario, first.paths, first.order)
        legs = chain_legs(configs, scenario.max_speeds)
        controls = controls_of(legs)
    else:  # too large to list every configuration: the control table alone
        configs, legs = [], ()
        controls = first.controls(scenario.n_robots)
    t_cert = time.perf_counter()
    try:
        cert = certify(scenario, controls, deadline=deadline)
    except DeadlineExceeded as exc:
        return _waves_or(waves, scenario, failed, seed, t0, f"a one-at-a-time plan was found but "
                         f"timed out in the {exc.stage.value}")
    # Keep time to certify an improved plan (about as many rows) by the deadline.
    cert_per_row = (time.perf_counter() - t_cert) / max(len(controls), 1)
    reserve = 0.02
    if not cert.ok:
        return _waves_or(waves, scenario, failed, seed, t0, f"the one-at-a-time plan was rejected "
                         f"by the certificate: {cert.violations[0]}")
    t_first = time.perf_counter()
    first_cost = controls.total_time
    upper = np.array([p.length for p in first.free_paths])
    left = deadline - time.perf_counter()
    bounds = path_lower_bounds(scenario, upper, deadline=time.perf_counter() + BOUND_SHARE * max(left, 0),
                               max_speeds=scenario.max_speeds)
    # At |v_i| <= b_i robot i needs at least L_i / b_i seconds.
    path_bound = float((bounds / scenario.max_speeds).max(initial=0.0))
    lower = max(failed.steps.cost, path_bound)

    best_legs, best_configs, best_cost = legs, configs, first_cost
    history = [(t_first - t0, first_cost)]
    if waves.found:  # certified plans in the order they were found, improvements only
        both = sorted([(waves.found_at - t0, waves.cost), (t_first - t0, first_cost)])
        history = [h for q, h in enumerate(both) if q == 0 or h[1] < both[0][1]]
    checks = 0
    improver = "none"
    planner = "prioritized"
    if waves.found and waves.cost < best_cost:
        best_legs, best_configs, best_cost = waves.legs, waves.configs, waves.cost
        controls, cert = waves.controls, waves.cert
        planner = "waves"
    if legs and best_cost > (1 + gap) * lower and time.perf_counter() < deadline - reserve:
        from .sweep import improve

        better = improve(scenario, first, roadmap, deadline=deadline - reserve, seed=seed,
                         target=(1 + gap) * lower, incumbent=best_cost,
                         finish_time=2.0 * first.time_s + 0.02, cert_per_row=cert_per_row)
        checks += better.collision_checks
        improver = better.summary
        if better.configs is not None:
            ctl2 = controls_of(better.legs)
            try:
                cert2 = certify(scenario, ctl2, deadline=deadline)
            except DeadlineExceeded:  # keep the certified first plan
                cert2 = None
                improver += "; no time left to certify it"
            if cert2 is None:
                pass
            elif cert2.ok and ctl2.total_time < best_cost:
                best_legs, best_configs, best_cost, controls, cert = \
                    better.legs, better.configs, ctl2.total_time, ctl2, cert2
                history.append((time.perf_counter() - t0, best_cost))
            elif not cert2.ok:
                improver += f"; rejected by the certificate: {cert2.violations[0]}"
            else:  # certified, but no faster than the plan in hand
                improver += "; not faster than the one-at-a-time plan"
    schedule = pieces_across(best_legs)
    moving = "one robot at a time" if best_cost == first_cost else "many robots at once"
    if best_cost != first_cost and best_legs is not waves.legs:
        planner = "prioritized+sweep"  # the sweep along the one-at-a-time paths beat both
    lb_gap = best_cost / lower - 1.0 if lower > 0 else 0.0
    extra = dict(failed.stats.extra)
    extra.update(optimal_search=failed.message, one_at_a_time=True, one_at_a_time_cost=first_cost,
                 order=list(first.order), orders_tried=first.orders_tried,
                 time_to_first_s=None, stage_time_to_first_s=history[0][0],
                 roadmap_nodes=int(len(roadmap.nodes)), roadmap_spacing=roadmap.spacing,
                 path_lower_bounds=bounds.tolist(), lower_bound_gap=lb_gap, gap_target=gap,
                 improver=improver, waves=waves.summary,
                 gap_history=[[t, c / failed.steps.cost - 1.0 if failed.steps.cost > 0 else 0.0]
                              for t, c in history],
                 min_clearance=cert.min_clearance)
    stats = Stats(planner=planner,
                  time_s=time.perf_counter() - t0,
                  collision_checks=failed.stats.collision_checks + checks,
                  switches=count_switches(schedule), seed=seed, extra=extra)
    message = (f"feasible, {moving}: cost {best_cost:.6g} ({100 * lb_gap:.1f}% above the lower "
               f"bound {lower:.6g}; a one-at-a-time plan exists, cost {first_cost:.6g}; "
               f"{failed.message})")
    plan = Plan(Status.FEASIBLE, message, scenario, failed.steps, schedule, controls, stats,
                best_legs, tuple(best_configs), path_bound)
    return DecoupledResult(plan, message, checks)


def with_time_to_first(plan: Plan, offset: float) -> Plan:
    """``stats.extra['time_to_first_s']`` measured from the start of solve()."""
    extra = dict(plan.stats.extra)
    extra["time_to_first_s"] = offset + float(extra.get("stage_time_to_first_s", 0.0))
    return replace(plan, stats=replace(plan.stats, extra=extra))
