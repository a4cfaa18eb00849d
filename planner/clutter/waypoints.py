"""Waypoints: near-optimal collision-free plans when no optimal one exists.

The paper's own limit: an optimal trajectory need not be collision-free, and
it suggests its controller as "a strategy for local connection between
nearby waypoints ... by a higher-level planner". This module is that
planner. A plan becomes a sequence of legs between configurations (all
robots' positions); each leg is optimal for its own displacement (its steps
scheduled by the monotone search of :mod:`planner.coordination.search`), and the whole
table is certified against the original scenario.

Why not an OMPL planner over the 2n-dimensional joint space: OMPL's local
planner is straight-line interpolation with a cheap validity check, while
here one edge is a whole optimal-control problem plus a coordination search
(milliseconds, and it may fail without proving anything). What pays off is
spending those calls carefully: an RRT over configurations whose extension
is that steering, with goal connection attempts from every new node, and
then shortcutting (the cost Q(a - b) of a leg is subadditive, so skipping a
waypoint never costs more) for the rest of the time limit. The cost of a
candidate leg is known before its search runs (Q of its displacement), so
legs that cannot improve the best plan are never searched.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .._scene import scene_box
from ..errors import ScenarioError
from ..budget import Amount, Budget
from ..control.plan import Leg, Piece
from ..problem.scenario import Scenario, check_configuration
from ..control.steps import optimal_steps

__all__ = ["WaypointResult", "plan_through_waypoints"]


@dataclass(frozen=True)
class WaypointResult:
    """The best chain of legs found (``legs`` empty when none was found)."""

    legs: tuple[Leg, ...]
    waypoints: tuple[np.ndarray, ...]
    cost: float
    gap_history: tuple[tuple[float, float], ...]
    nodes: int
    legs_searched: int
    collision_checks: int

    @property
    def found(self) -> bool:
        return bool(self.legs)


def _leg_scenario(scenario: Scenario, a: np.ndarray, b: np.ndarray) -> Scenario:
    return scenario.with_positions(a, b)


#: Clearance a waypoint keeps from everything, relative to the scene's extent: a
#: waypoint merely touching a wall or an obstacle is valid for the scenario
#: (open sets) but leaves the leg search no room for rounding.
WAYPOINT_CLEARANCE = 1e-6


def _valid(scenario: Scenario, config: np.ndarray) -> bool:
    try:
        check_configuration(scenario, config, "waypoint", tol=-WAYPOINT_CLEARANCE)
    except ScenarioError:
        return False
    return True


class _Steering:
    """Optimal legs between configurations, memoized, each searched once."""

    def __init__(self, scenario: Scenario, solve_leg, seed: int):
        self.scenario = scenario
        self.solve_leg = solve_leg
        self.seed = seed
        self.searched = 0
        self.checks = 0
        self.memo: dict[tuple[bytes, bytes], Leg | None] = {}

    def cost(self, a: np.ndarray, b: np.ndarray) -> float:
        return optimal_steps(a - b, self.scenario.max_speeds).cost

    def leg(self, a: np.ndarray, b: np.ndarray, budget: Budget) -> Leg | None:
        key = (a.tobytes(), b.tobytes())
        if key in self.memo or budget.exhausted() is not None:
            return self.memo.get(key)
        self.searched += 1
        plan = self.solve_leg(_leg_scenario(self.scenario, a, b), budget=budget, seed=self.seed)
        self.checks += plan.stats.collision_checks
        leg = Leg(a.copy(), b.copy(), plan.steps, plan.schedule) if plan.success else None
        self.memo[key] = leg
        return leg


def plan_through_waypoints(scenario: Scenario, solve_leg, *, time_limit: float | None = None,
                           seed: int, optimal_cost: float, leg_time: float = 0.25,
                           budget: Budget | None = None) -> WaypointResult:
    """Anytime search for a chain of optimal legs from the starts to the goals.

    Parameters
    ----------
    scenario : Scenario
    solve_leg : callable
        ``solve_leg(leg_scenario, budget=, seed=) -> Plan``: the optimal
        stage alone, with no fallback (:func:`planner.optimal.solve_optimal`).
    time_limit : float
        Seconds; the search keeps improving the best chain until then
        (when no ``budget`` is given).
    seed : int
    optimal_cost : float
        Cost of the direct optimal steps, for the gap history.
    leg_time : float
        Search budget of one leg, seconds (and their work,
        :data:`planner.budget.WORK_PER_SECOND`).
    budget : Budget, optional
        Replaces ``time_limit``: the fallback's slice of the caller's budget.
        One unit of work per sample drawn, besides the legs' own.
    """
    t0 = time.perf_counter()
    budget = Budget.of(time_limit) if budget is None else budget
    per_leg = Amount.of_seconds(leg_time)
    rng = np.random.default_rng(seed)
    steer = _Steering(scenario, solve_leg, seed)
    start, goal = scenario.starts.copy(), scenario.goals.copy()
    n = len(start)
    lo, hi = scene_box(scenario)
    span = float(np.max(hi - lo))
    radii = scenario.radii + 2 * WAYPOINT_CLEARANCE * scenario.scale  # clip inside the walls
    step = 0.35 * span

    nodes = [start]
    parent = [-1]
    via = [None]  # the leg that reaches each node
    come = [0.0]
    best_cost, best_chain = np.inf, None
    history: list[tuple[float, float]] = []

    def left() -> float:
        return budget.measure(budget.left())

    def leg_budget() -> Budget:
        return budget.slice(per_leg)

    def chain_to(k: int, last: Leg) -> list[Leg]:
        legs = [last]
        while k > 0:
            legs.append(via[k])
            k = parent[k]
        return legs[::-1]

    def record(legs: list[Leg]):
        nonlocal best_cost, best_chain
        cost = sum(leg.cost for leg in legs)
        if cost < best_cost - 1e-12:
            best_cost, best_chain = cost, legs
            gap = cost / optimal_cost - 1.0 if optimal_cost > 0 else 0.0
            if not history or history[-1][1] - gap >= 1e-3:  # thin out tiny gains
                history.append((time.perf_counter() - t0, gap))

    def try_goal(k: int):
        bound = come[k] + steer.cost(nodes[k], goal)
        if bound >= best_cost - 1e-12:
            return
        leg = steer.leg(nodes[k], goal, leg_budget())
        if leg is not None:
            record(chain_to(k, leg))

    def sample() -> np.ndarray:
        u = rng.random()
        if u < 0.5:  # a detour around the straight-line interpolation
            lam = rng.uniform(0.15, 0.85)
            sigma = rng.choice([0.05, 0.15, 0.3]) * span
            pt = start + lam * (goal - start) + rng.normal(0.0, sigma, size=(n, 2))
        elif u < 0.6:
            pt = goal + rng.normal(0.0, 0.1 * span, size=(n, 2))
        else:
            pt = rng.uniform(lo, hi, size=(n, 2))
        return np.clip(pt, lo + radii[:, None], hi - radii[:, None])

    def refine():
        """Nudge one waypoint of the best chain; keep the nudge if both legs
        around it stay free and the chain gets cheaper."""
        q = int(rng.integers(1, len(best_chain)))
        before, after = best_chain[q - 1], best_chain[q]
        sigma = span * 0.1 * rng.random() ** 2
        moved = np.clip(before.goal + rng.normal(0.0, sigma, size=(n, 2)),
                        lo + radii[:, None], hi - radii[:, None])
        old = before.cost + after.cost
        if steer.cost(before.start, moved) + steer.cost(moved, after.goal) >= old - 1e-12:
            return
        if not _valid(scenario, moved):
            return
        first = steer.leg(before.start, moved, leg_budget())
        second = first and steer.leg(moved, after.goal, leg_budget())
        if second:
            record(best_chain[: q - 1] + [first, second] + best_chain[q + 1:])

    while left() > 0:
        budget.charge()  # a sample (samples that are no use still spend)
        if best_chain is not None and len(best_chain) > 1 and rng.random() < 0.5:
            refine()
            continue
        target = sample()
        dist = [float(np.max(np.hypot(*(target - q).T))) for q in nodes]
        k = int(np.argmin(dist))
        d = dist[k]
        new = target if d <= step else nodes[k] + (target - nodes[k]) * (step / d)
        if not _valid(scenario, new):
            continue
        through = come[k] + steer.cost(nodes[k], new)
        if through + steer.cost(new, goal) >= best_cost - 1e-12:
            continue  # cannot improve on the best chain
        leg = steer.leg(nodes[k], new, leg_budget())
        if leg is None:
            continue
        nodes.append(new)
        parent.append(k)
        via.append(leg)
        come.append(through)
        try_goal(len(nodes) - 1)
        if best_chain is not None:
            _shortcut(steer, best_chain, left, leg_budget, record)

    if best_chain is None:
        return WaypointResult((), (), float("inf"), tuple(history), len(nodes), steer.searched,
                              steer.checks)
    waypoints = tuple([best_chain[0].start] + [leg.goal for leg in best_chain])
    gap = best_cost / optimal_cost - 1.0 if optimal_cost > 0 else 0.0
    if history[-1][1] != gap:
        history.append((time.perf_counter() - t0, gap))
    return WaypointResult(tuple(best_chain), waypoints, float(best_cost), tuple(history),
                          len(nodes), steer.searched, steer.checks)


def _shortcut(steer: _Steering, legs: list[Leg], left, leg_budget, record) -> None:
    """Replace runs of legs by one direct leg where that leg is free."""
    points = [legs[0].start] + [leg.goal for leg in legs]
    for i in range(len(points) - 2):
        for k in range(len(points) - 1, i + 1, -1):
            if left() <= 0:
                return
            saved = sum(leg.cost for leg in legs[i:k]) - steer.cost(points[i], points[k])
            if saved <= 1e-12:
                continue
            leg = steer.leg(points[i], points[k], leg_budget())
            if leg is not None:
                record(legs[:i] + [leg] + legs[k:])
                return


def pieces_across(legs) -> tuple[Piece, ...]:
    """The schedule of a chain: each leg's pieces, tagged with the leg index."""
    return tuple(Piece(p.step, p.duration, q) for q, leg in enumerate(legs) for p in leg.schedule)
