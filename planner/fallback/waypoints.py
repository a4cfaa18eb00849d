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
from ..result import relative_gap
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
    budget = Budget.of(time_limit) if budget is None else budget
    tree = _Tree(scenario, _Steering(scenario, solve_leg, seed), budget, np.random.default_rng(seed),
                 optimal_cost, Amount.of_seconds(leg_time))
    while tree.left() > 0:
        budget.charge()  # a sample (samples that are no use still spend)
        if tree.best_chain is not None and len(tree.best_chain) > 1 and tree.rng.random() < 0.5:
            tree.refine(tree.best_chain)
            continue
        if tree.grow() and tree.best_chain is not None:
            _shortcut(tree.steer, tree.best_chain, tree.left, tree.leg_budget, tree.record)
    return tree.result()


class _Tree:
    """The waypoint search's state: a tree of configurations from the starts,
    each reached by an optimal leg, and the best chain to the goals so far."""

    def __init__(self, scenario: Scenario, steer: _Steering, budget: Budget,
                 rng: np.random.Generator, optimal_cost: float, per_leg: Amount):
        self.t0 = time.perf_counter()
        self.scenario, self.steer, self.budget, self.rng = scenario, steer, budget, rng
        self.optimal_cost, self.per_leg = optimal_cost, per_leg
        self.start, self.goal = scenario.starts.copy(), scenario.goals.copy()
        self.n = len(self.start)
        self.lo, self.hi = scene_box(scenario)
        self.span = float(np.max(self.hi - self.lo))
        self.radii = scenario.radii + 2 * WAYPOINT_CLEARANCE * scenario.scale  # clip inside the walls
        self.step = 0.35 * self.span
        self.nodes = [self.start]
        self.parent = [-1]
        self.via: list = [None]  # the leg that reaches each node
        self.come = [0.0]
        self.best_cost: float = np.inf
        self.best_chain: list[Leg] | None = None
        self.history: list[tuple[float, float]] = []

    def left(self) -> float:
        return self.budget.measure(self.budget.left())

    def leg_budget(self) -> Budget:
        return self.budget.slice(self.per_leg)

    def chain_to(self, k: int, last: Leg) -> list[Leg]:
        legs = [last]
        while k > 0:
            legs.append(self.via[k])
            k = self.parent[k]
        return legs[::-1]

    def _gap(self, cost: float) -> float:
        return relative_gap(cost, self.optimal_cost)

    def record(self, legs: list[Leg]) -> None:
        cost = sum(leg.cost for leg in legs)
        if cost < self.best_cost - 1e-12:
            self.best_cost, self.best_chain = cost, legs
            gap = self._gap(cost)
            if not self.history or self.history[-1][1] - gap >= 1e-3:  # thin out tiny gains
                self.history.append((time.perf_counter() - self.t0, gap))

    def try_goal(self, k: int) -> None:
        bound = self.come[k] + self.steer.cost(self.nodes[k], self.goal)
        if bound >= self.best_cost - 1e-12:
            return
        leg = self.steer.leg(self.nodes[k], self.goal, self.leg_budget())
        if leg is not None:
            self.record(self.chain_to(k, leg))

    def _clip(self, pt: np.ndarray) -> np.ndarray:
        return np.clip(pt, self.lo + self.radii[:, None], self.hi - self.radii[:, None])

    def sample(self) -> np.ndarray:
        rng, n, span = self.rng, self.n, self.span
        u = rng.random()
        if u < 0.5:  # a detour around the straight-line interpolation
            lam = rng.uniform(0.15, 0.85)
            sigma = rng.choice([0.05, 0.15, 0.3]) * span
            pt = self.start + lam * (self.goal - self.start) + rng.normal(0.0, sigma, size=(n, 2))
        elif u < 0.6:
            pt = self.goal + rng.normal(0.0, 0.1 * span, size=(n, 2))
        else:
            pt = rng.uniform(self.lo, self.hi, size=(n, 2))
        return self._clip(pt)

    def refine(self, best: list[Leg]) -> None:
        """Nudge one waypoint of ``best`` (the best chain); keep the nudge if
        both legs around it stay free and the chain gets cheaper."""
        rng, steer = self.rng, self.steer
        q = int(rng.integers(1, len(best)))
        before, after = best[q - 1], best[q]
        sigma = self.span * 0.1 * rng.random() ** 2
        moved = self._clip(before.goal + rng.normal(0.0, sigma, size=(self.n, 2)))
        old = before.cost + after.cost
        if steer.cost(before.start, moved) + steer.cost(moved, after.goal) >= old - 1e-12:
            return
        if not _valid(self.scenario, moved):
            return
        first = steer.leg(before.start, moved, self.leg_budget())
        if first is None:
            return
        second = steer.leg(moved, after.goal, self.leg_budget())
        if second is not None:
            self.record(best[: q - 1] + [first, second] + best[q + 1:])

    def grow(self) -> bool:
        """One step of the tree toward a sample; whether a node was added."""
        target = self.sample()
        dist = [float(np.max(np.hypot(*(target - q).T))) for q in self.nodes]
        k = int(np.argmin(dist))
        d = dist[k]
        new = target if d <= self.step else self.nodes[k] + (target - self.nodes[k]) * (self.step / d)
        if not _valid(self.scenario, new):
            return False
        through = self.come[k] + self.steer.cost(self.nodes[k], new)
        if through + self.steer.cost(new, self.goal) >= self.best_cost - 1e-12:
            return False  # cannot improve on the best chain
        leg = self.steer.leg(self.nodes[k], new, self.leg_budget())
        if leg is None:
            return False
        self.nodes.append(new)
        self.parent.append(k)
        self.via.append(leg)
        self.come.append(through)
        self.try_goal(len(self.nodes) - 1)
        return True

    def result(self) -> WaypointResult:
        steer, history, best = self.steer, self.history, self.best_chain
        if best is None:
            return WaypointResult((), (), float("inf"), tuple(history), len(self.nodes),
                                  steer.searched, steer.checks)
        waypoints = tuple([best[0].start] + [leg.goal for leg in best])
        gap = self._gap(self.best_cost)
        if history[-1][1] != gap:
            history.append((time.perf_counter() - self.t0, gap))
        return WaypointResult(tuple(best), waypoints, float(self.best_cost), tuple(history),
                              len(self.nodes), steer.searched, steer.checks)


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
