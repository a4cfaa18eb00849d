"""Sweep: many robots moving at once, along the paths of a one-at-a-time plan.

Coordination along fixed paths (Simeon, Leroy and Laumond 2002) with the
shared heading: every robot keeps its path from the one-at-a-time plan and
the question is only when it moves along it. The plan becomes a chain of
legs; in each leg every robot still on its way (a prefix of the priority
order) advances by up to ``delta`` along its path, never past the path's
next corner, so its displacement lies on its path. The leg is executed by
the paper's optimal controller for those displacements: the optimal steps
of the leg, scheduled by the monotone search (:func:`planner.optimal.
solve_optimal`) on a sub-scenario holding the moving robots, the robots
standing still (as disk obstacles) and the obstacles within reach. The
staircase of the optimal steps strays from the straight displacement by at
most about ``delta``, so short legs are free when legs are short compared
with the clearance, and long ones are tried first:

* a leg the search certifies doubles ``delta`` for the next leg (up to
  ``MAX_DELTA`` lattice spacings);
* a leg it refuses is tried shorter (down to half the starting length),
  then with fewer robots (the first half of the movers in priority order;
  doubled again after a success), then, with the first robot alone,
  shorter again (down to ``MIN_DELTA``);
* a robot yields (stands still in this leg) when its step would come
  within reach of the rest of the path of a robot earlier in the priority
  order, so the others always stand where the first unfinished robot's
  one-at-a-time path was planned around (see :func:`_yielding`); when the
  sweep runs out of time, the rest is therefore travelled one robot at a
  time along the same paths, without a search.

Then consecutive legs are merged while the search still certifies the
merged leg and the cost model (:mod:`planner.control.cost`) ranks the chain
cheaper for it (the duration Q(z) = perim(conv{+-z_i}) / 4 is subadditive,
so a merge never takes longer; its rotations and switches may cost more).
The caller certifies the whole chain.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Iterator, Sequence

import numpy as np

from .. import budget as split
from ..budget import Amount, Budget, as_budget, past
from ..control.cost import CostModel
from ..control.plan import Leg, Piece, chain_legs
from ..problem.scenario import DiskObstacle, Obstacle, Scenario
from ..control.steps import optimal_steps
from ..errors import InputError
from ..optimal import solve_optimal

if TYPE_CHECKING:  # the sweep is handed them by the driver
    from .prioritized import PrioritizedResult
    from .roadmap import Path, Roadmap

__all__ = ["SweepResult", "sweep_legs"]

#: Leg length limits, in lattice spacings of the roadmap.
MIN_DELTA, START_DELTA, MAX_DELTA = 0.25, 2.0, 16.0


@dataclass(frozen=True)
class SweepResult:
    """A chain of legs (``configs`` None when the sweep found nothing better)."""

    configs: tuple[np.ndarray, ...] | None
    legs: tuple[Leg, ...]
    cost: float
    collision_checks: int
    summary: str


class _Paths:
    """Robots' polylines by arc length."""

    def __init__(self, paths: Sequence[Path]):
        self.points = [p.points for p in paths]
        self.cum = [np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
                    for p in self.points]
        self.length = np.array([c[-1] for c in self.cum])

    def at(self, i: int, s: float) -> np.ndarray:
        c, p = self.cum[i], self.points[i]
        if s >= c[-1]:
            return p[-1].copy()
        k = int(np.searchsorted(c, s, side="right") - 1)
        seg = c[k + 1] - c[k]
        lam = (s - c[k]) / seg if seg > 0 else 0.0
        return p[k] + lam * (p[k + 1] - p[k])

    def remaining(self, i: int, s: float):
        """The rest of robot i's path from arc length s, as a shapely geometry."""
        import shapely

        c, p = self.cum[i], self.points[i]
        rest = np.concatenate([[self.at(i, s)], p[c > s]])
        return shapely.LineString(rest) if len(rest) > 1 else shapely.Point(rest[0])

    def next_corner(self, i: int, s: float) -> float:
        c = self.cum[i]
        k = int(np.searchsorted(c, s, side="right"))
        return float(c[min(k, len(c) - 1)])


def _sub_scenario(scenario: Scenario, a: np.ndarray, b: np.ndarray, movers, reach: float) -> Scenario:
    """The moving robots; the others and the obstacles within ``reach`` of
    their swept box as obstacles (standing robots become disks)."""
    movers = np.asarray(movers, int)
    lo = np.minimum(a[movers], b[movers]).min(axis=0) - reach
    hi = np.maximum(a[movers], b[movers]).max(axis=0) + reach
    still = np.setdiff1d(np.arange(scenario.n_robots), movers)
    near = still[np.all((a[still] >= lo) & (a[still] <= hi), axis=1)] if len(still) else still
    obstacles: list[Obstacle] = [DiskObstacle(a[j], scenario.radii[j]) for j in near if scenario.radii[j] > 0]
    for o in scenario.obstacles:
        if isinstance(o, DiskObstacle):
            olo, ohi = o.center - o.radius, o.center + o.radius
        else:
            olo, ohi = o.vertices.min(axis=0), o.vertices.max(axis=0)
        if np.all(olo <= hi) and np.all(ohi >= lo):
            obstacles.append(o)
    robots = tuple(replace(scenario.robots[i], start=a[i], goal=b[i]) for i in movers)
    return replace(scenario, robots=robots, obstacles=tuple(obstacles))


class _LegSearches:
    """Leg searches on sub-scenarios, counted."""

    def __init__(self, scenario: Scenario, seed: int, reach: float, budget: Budget, outer: Budget,
                 model: CostModel):
        self.scenario = scenario
        self.model = model
        self.seed = seed
        self.reach = reach
        self.budget = budget  #: the sweep's: the outer budget less the finishing time
        self.outer = outer  #: merging, after the sweep, may use the finishing time too
        self.within = budget  #: the one leg searches are cut from now
        self.searched = 0
        self.checks = 0
        self.rows = lambda chain: Amount(0.0, 0.0)  # projected certificate of a chain

    def room(self, budget: Budget, chain) -> bool:
        """Whether ``budget`` has more left than certifying ``chain`` needs."""
        return budget.measure(budget.left()) > budget.measure(self.rows(chain))

    def leg(self, a: np.ndarray, b: np.ndarray) -> Leg | None:
        """The leg a -> b if the monotone search finds a collision-free
        schedule of its optimal steps within :data:`planner.budget.LEG`, else None."""
        moving = np.flatnonzero(np.any(a != b, axis=1))
        budget = self.within.slice(split.LEG)
        if not len(moving) or budget.exhausted() is not None:
            return None
        # Along the optimal steps no robot strays farther from its start than
        # the leg's cost, at most (pi / 2) max |z_i|.
        piece = float(np.max(np.hypot(*(b[moving] - a[moving]).T)))
        sub = _sub_scenario(self.scenario, a, b, moving, 1.6 * piece + self.reach)
        self.searched += 1
        plan = solve_optimal(sub, budget=budget, seed=self.seed, cost_model=self.model)
        self.checks += plan.stats.collision_checks
        if not plan.success:
            return None
        steps = optimal_steps(a - b, self.scenario.max_speeds)
        # Robots standing still add no hull vertex: the full leg has the sub-leg's steps.
        if steps.eta != plan.steps.eta or not np.allclose(steps.headings, plan.steps.headings, atol=1e-12) \
                or not np.allclose(steps.durations, plan.steps.durations, rtol=1e-12, atol=0):
            return None
        schedule = tuple(Piece(p.step, p.duration) for p in plan.schedule)
        return Leg(a.copy(), b.copy(), steps, schedule)


def sweep_legs(scenario: Scenario, first: PrioritizedResult, roadmap: Roadmap, *,
               deadline: float | Budget | None, seed: int,
               target: float, incumbent: float, finish_time: Amount | float = 0.0,
               cert_per_row: Amount | float = 0.0, model: CostModel | None = None) -> SweepResult:
    """Move many robots at once along the paths of ``first`` (a found
    :class:`planner.fallback.prioritized.PrioritizedResult`), until ``deadline``;
    merging stops early once the cost is at most ``target``. Returns the
    chain only when it is cheaper than ``incumbent``. Costs are those of
    ``model`` (default: the duration), and so are ``target`` and ``incumbent``. The sweep stops
    ``finish_time`` seconds before the deadline, leaving that long to
    finish the rest one at a time from where the robots stand, so a sweep
    cut short still gains what it swept. ``cert_per_row`` (seconds) is what
    certifying one control row costs: the sweep and the merging stop while
    the chain can still be certified by ``deadline``. ``deadline`` may be a
    :class:`planner.budget.Budget`; ``finish_time`` and ``cert_per_row`` are
    then :class:`planner.budget.Amount` (seconds and work)."""
    budget = as_budget(deadline)
    finish_time, cert_per_row = _amount(finish_time), _amount(cert_per_row)
    own = [p for p in first.paths[:scenario.n_robots] if p is not None]
    if len(own) < scenario.n_robots:
        raise InputError("sweep_legs: first is not a found one-at-a-time plan (a robot has no path)")
    paths = _Paths(own)
    order = list(first.order)
    h = roadmap.spacing
    reach = 2.0 * float(scenario.radii.max(initial=0.0)) + 1e-6 * scenario.scale
    model = CostModel() if model is None else model
    legs_search = _LegSearches(scenario, seed, reach, budget.less(finish_time), budget, model)
    first_rows = sum(max(len(p.points) - 1, 0) for p in own)
    legs_search.rows = lambda chain: (1.5 * (sum(len(x.schedule) for x in chain) + first_rows)
                                      ) * cert_per_row
    prog = np.zeros(scenario.n_robots)
    pos = np.array(scenario.starts, dtype=float)
    configs = [pos.copy()]
    legs: list[Leg] = []
    delta = START_DELTA * h
    count = scenario.n_robots  # movers per leg: halved on a refusal, doubled on success
    note = ""
    while True:
        movers = [i for i in order if prog[i] < paths.length[i]]
        if not movers:
            break
        count = min(max(count, 1), len(movers))
        leg = None
        remaining = [paths.remaining(i, prog[i]) for i in movers]
        while legs_search.room(legs_search.budget, legs):
            new = prog.copy()
            goal = pos.copy()
            for i in movers[:count]:
                new[i] = min(prog[i] + delta, paths.next_corner(i, prog[i]), paths.length[i])
                goal[i] = paths.at(i, new[i])
            for i in _yielding(scenario, movers[:count], remaining, pos, goal):
                new[i], goal[i] = prog[i], pos[i]  # waits: an earlier robot still needs the way
            leg = legs_search.leg(pos, goal)
            if leg is not None:
                break
            if delta > 0.5 * START_DELTA * h:  # a shorter leg strays less from the paths
                delta *= 0.5
            elif count > 1:  # then fewer robots
                count = (count + 1) // 2
            elif delta > MIN_DELTA * h:
                delta *= 0.5
            else:
                break
        if leg is None:  # out of sweep time: the rest one at a time along the same paths
            note = f", the rest one at a time from leg {len(legs)}"
            for cfg in _one_at_a_time_rest(paths, prog, order, pos):
                if past(budget.deadline):  # the clock alone at each of these legs (no work read)
                    return _none(legs_search, f"sweep: {len(legs)} legs swept, out of time finishing "
                                              f"the rest one at a time")
                legs.extend(chain_legs([configs[-1], cfg], scenario.max_speeds))
                configs.append(cfg)
            break
        legs.append(leg)
        pos, prog = goal, new
        configs.append(pos.copy())
        delta = min(2.0 * delta, MAX_DELTA * h)
        count *= 2
    swept = len(legs)
    legs, configs = _merge(legs, configs, legs_search, target)
    cost = model.cost_of_legs(legs)
    summary = (f"sweep: {swept} legs{note}, merged into {len(legs)}, {legs_search.searched} leg "
               f"searches")
    if cost >= incumbent:
        return SweepResult(None, (), cost, legs_search.checks, summary + " (no gain)")
    return SweepResult(tuple(configs), tuple(legs), cost, legs_search.checks, summary)


def _yielding(scenario: Scenario, movers, remaining, pos, goal) -> list[int]:
    """Movers whose step would come within reach of the rest of the path of a
    robot earlier in the priority order (which still has to pass there).

    With them held back, the first robot never finds its way blocked by a
    robot that moved early: the others stand at their starts, their goals
    or off its remaining path, which is what its one-at-a-time path was
    planned around; so the sweep always makes progress."""
    import shapely

    if len(movers) < 2:
        return []
    k = len(movers)
    pieces = np.array([shapely.LineString([pos[i], goal[i]]) if np.any(pos[i] != goal[i])
                       else shapely.Point(pos[i]) for i in movers], dtype=object)
    rest = np.array(remaining[:k], dtype=object)
    later, earlier = np.nonzero(np.tri(k, k, -1, dtype=bool))  # pairs (later, earlier) in order
    radii = scenario.radii[np.asarray(movers)]
    reach = radii[later] + radii[earlier]
    near = shapely.dwithin(pieces[later], rest[earlier], reach)
    moving = np.array([np.any(pos[i] != goal[i]) for i in movers])
    bad = np.unique(later[near & moving[later]])
    return [movers[j] for j in bad]


def _amount(value) -> Amount:
    """Seconds as an Amount (their work equivalent); an Amount as it is."""
    return value if isinstance(value, Amount) else Amount.of_seconds(value)


def _none(legs_search: _LegSearches, why: str) -> SweepResult:
    return SweepResult(None, (), float("inf"), legs_search.checks, why)


def _merge(legs: Sequence[Leg], configs: Sequence[np.ndarray], legs_search: _LegSearches,
           target: float) -> tuple[list[Leg], list[np.ndarray]]:
    """Merge runs of consecutive legs into one while the search certifies
    it and the cost model ranks it cheaper, longest runs first from each
    leg, until nothing merges, the cost is at most ``target`` or the deadline."""
    model = legs_search.model
    legs, configs = list(legs), list(configs)
    legs_search.within = legs_search.outer

    def cheaper(leg, i, k) -> bool:
        """Leg ``leg`` in place of legs[i:k] costs less."""
        if model.is_time:
            return leg.cost < sum(x.cost for x in legs[i:k]) - 1e-12
        # the legs on either side count: the rotations into and out of the run change too
        before, after = legs[max(i - 1, 0):i], legs[k:k + 1]
        return model.cost_of_legs(before + [leg] + after) \
            < model.cost_of_legs(legs[max(i - 1, 0):k + 1]) - 1e-12

    span = 8
    while span >= 2:
        i = 0
        merged_any = False
        while i < len(legs) - 1:
            if not legs_search.room(legs_search.outer, legs) or model.cost_of_legs(legs) <= target:
                return legs, configs
            k = min(len(legs), i + span)
            leg = legs_search.leg(configs[i], configs[k]) if k - i >= 2 else None
            if leg is not None and cheaper(leg, i, k):
                legs[i:k] = [leg]
                configs[i + 1:k] = []
                merged_any = True
            i += 1
        if not merged_any:
            span //= 2
    return legs, configs


def _one_at_a_time_rest(paths: _Paths, prog: np.ndarray, order: Sequence[int],
                        pos: np.ndarray) -> Iterator[np.ndarray]:
    """Configurations moving each unfinished robot in turn along the rest of
    its path (the others standing): free by the yielding rule, see
    :func:`_yielding`."""
    pos = pos.copy()
    for i in order:
        c, p = paths.cum[i], paths.points[i]
        for q in p[c > prog[i]]:
            pos[i] = q
            yield pos.copy()
