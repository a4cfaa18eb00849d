"""Monotone search through the coordination space, on OMPL.

The only module that imports :mod:`ompl`.

A schedule of the optimal steps is a monotone, axis-aligned staircase from
tau = 0 to tau = T in the box of :class:`~planner.coordination.space.CoordinationSpace`.
The search runs on an OMPL ``RealVectorStateSpace(eta)`` bounded by T, with

* a one-way motion validator: s1 -> s2 is valid only if s1 <= s2
  componentwise and the staircase between them (axis by axis, in index order
  when several coordinates change) is free, by the exact leg check;
* :class:`MonotoneRRT`, an ``ob.Planner`` subclass written here: two trees,
  from 0 and from T, each extended only toward samples its nodes dominate
  (start tree: node <= sample; goal tree: node >= sample), so no motion is
  ever rejected for going backward, which is what starves RRTConnect at
  eta >= 4. Each extension is a greedy staircase from the nearest such node
  (axes in random order, every leg as long as the closed-form first contact
  allows, stopping a hair short; two passes). After each extension the
  newest node walks the same way toward the nearest node of the other tree
  on its far side; arriving joins the trees. The first attempt of all is a
  staircase 0 -> T using each axis once, searched depth-first over orders.

Proved without sampling, and reported as ``infeasible`` with the reason:
eta = 0 and eta = 1 (one path, decided exactly), a start or goal in
collision, a start (goal) *boxed in* (every first / last leg blocked at
once) or *trapped* (:meth:`~planner.coordination.space.CoordinationSpace.trapping_regions`),
one convex region that every path meets
(:meth:`~planner.coordination.space.CoordinationSpace.blocking_region`), and,
after a short search, a cell grid with no free monotone chain of cells
(:meth:`~planner.coordination.space.CoordinationSpace.cells_prove_blocked`).
All are sound, none is complete: anything neither found nor proved within
``time_limit`` is a ``timeout``.

Among free schedules fewer heading switches are better: the found staircase
is shortened by replacing sub-staircases with ones of fewer legs (each
re-checked exactly) within the time left. The staircase returned is exactly
the one checked last, leg by leg, through OMPL's motion validator.

The plain-numpy parts live beside it: :mod:`planner.coordination.staircase`
(staircases and schedules, the counted exact leg checks, the shortcut) and
:mod:`planner.coordination.trees` (MonotoneRRT's two trees); this module
wires them into OMPL.
"""

from __future__ import annotations

import enum
import time
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from .._arrays import plain as _plain, read_only as _ro
from .._repr import summary_repr
from .space import CoordinationSpace
from .._enum import Choice
from .. import budget as split
from ..budget import Amount, Budget, Stage, check_deadline, past
from ..errors import BackendError, DeadlineExceeded, InputError
from ..control.plan import Piece, count_switches
from .staircase import (_canonical_staircase, _LegChecks, _shortcut, _staircase, corners_from_schedule,
                        schedule_from_corners)
from .trees import _Trees

__all__ = [
    "SearchStatus",
    "SearchPlanner",
    "SearchResult",
    "search",
    "schedule_from_corners",
    "corners_from_schedule",
]


class SearchStatus(str, enum.Enum):
    FOUND = "found"  #: a free monotone staircase, checked exactly
    INFEASIBLE = "infeasible"  #: proved: no free monotone staircase exists
    TIMEOUT = "timeout"  #: none found within the time limit (nothing proved)


class SearchPlanner(Choice):
    """Which planner runs in the box."""

    MONOTONE = "monotone"  #: :class:`MonotoneRRT` (exact legs)
    RRTCONNECT = "rrtconnect"  #: stock OMPL RRTConnect, sampled state checks (baseline)


@dataclass(frozen=True)
class SearchResult:
    """Outcome of :func:`search`.

    ``corners`` (m + 1, eta): the staircase from 0 to T (empty unless found);
    ``schedule`` its legs as pieces; ``collision_checks`` the number of exact
    leg checks (or sampled state checks for the baseline); ``switches`` the
    heading switches of the schedule.
    """

    status: SearchStatus
    message: str
    corners: np.ndarray
    schedule: tuple[Piece, ...]
    collision_checks: int
    switches: int
    time_s: float
    planner: str
    extra: Mapping[str, Any] = field(default_factory=dict)

    __repr__ = summary_repr("status", "message", "switches", "collision_checks", "time_s")

    @property
    def found(self) -> bool:
        return self.status is SearchStatus.FOUND


def _make_monotone_rrt(ob, og):
    """Define the OMPL planner class (the module imports ompl lazily)."""

    class MonotoneRRT(ob.Planner):
        """Bidirectional RRT that only grows toward dominated samples (see
        the module docstring and :class:`_Trees`). ``solve`` may be called
        again: it resumes the same trees.

        Holds plain data only (no SpaceInformation reference), so OMPL
        objects die with the function that made them (no nanobind leaks).
        """

        def __init__(self, si, legs: _LegChecks, rng: np.random.Generator, budget: Budget):
            super().__init__(si, "MonotoneRRT")
            self.legs = legs
            self.rng = rng
            self.budget = budget  #: the slice of the current solve() call
            self.corners = None
            self.trees = None

        @property
        def iterations(self) -> int:
            return 0 if self.trees is None else self.trees.iterations

        def solve(self, ptc):
            corners = self._run(ptc)
            if corners is None:
                return ob.PlannerStatus(ob.PlannerStatus.TIMEOUT)
            self.corners = corners
            si = self.getSpaceInformation()
            path = og.PathGeometric(si)
            eta = corners.shape[1]
            for c in corners:
                s = si.allocState()
                for j in range(eta):
                    s[j] = float(c[j])
                path.append(s)
            self.getProblemDefinition().addSolutionPath(path)
            return ob.PlannerStatus(ob.PlannerStatus.EXACT_SOLUTION)

        def _run(self, ptc):
            if self.trees is None:  # a second solve() call resumes the same trees
                self.trees = _Trees(self.legs, self.rng)
                eta = self.trees.eta
                direct = _staircase(self.legs, np.zeros(eta), self.trees.T, 4 * eta)
                if direct is not None:
                    return np.array([np.zeros(eta)] + direct)
            return self.trees.run(ptc.eval, self.budget)

    return MonotoneRRT


def _setup(space: CoordinationSpace, ob, sampled: bool, counter: list):
    """OMPL state space, SpaceInformation and one-way validator for ``space``."""
    eta = space.eta
    T = np.array(space.bounds)
    ss = ob.RealVectorStateSpace(eta)
    bounds = ob.RealVectorBounds(eta)
    for j in range(eta):
        bounds.setLow(j, 0.0)
        bounds.setHigh(j, float(T[j]))
    ss.setBounds(bounds)
    si = ob.SpaceInformation(ss)

    def valid(state):
        counter[0] += 1
        return space._contact_at(np.array([state[j] for j in range(eta)])) is None

    step = 0.01 * float(np.linalg.norm(T))

    class OneWay(ob.MotionValidator):
        """s1 -> s2 only if s1 <= s2; then the canonical staircase, leg by leg."""

        def __init__(self, si_):
            super().__init__(si_)

        def checkMotion(self, s1, s2):
            a = np.array([s1[j] for j in range(eta)])
            b = np.array([s2[j] for j in range(eta)])
            counter[1] += 1
            if (b < a).any():
                counter[2] += 1
                return False
            p = a
            for j in np.flatnonzero(b > a):
                q = p.copy()
                q[j] = b[j]
                if sampled:
                    k = max(1, int(np.ceil((b[j] - a[j]) / step)))
                    for t in np.linspace(0.0, 1.0, k + 1)[1:]:
                        counter[0] += 1
                        if space._contact_at(p + t * (q - p)) is not None:
                            return False
                else:
                    counter[0] += 1
                    if space._first_contact(p, int(j), 1.0)[0] < b[j] - a[j] - space.leg_slack:
                        return False
                p = q
            return True

    si.setStateValidityChecker(valid)
    mv = OneWay(si)
    si.setMotionValidator(mv)
    si.setup()
    return ss, si, mv


def _states(si, eta, points):
    out = []
    for pt in points:
        s = si.allocState()
        for j in range(eta):
            s[j] = float(pt[j])
        out.append(s)
    return out


def _verify_with_ompl(si, eta, corners) -> bool:
    states = _states(si, eta, corners)
    return all(si.checkMotion(a, b) for a, b in zip(states[:-1], states[1:]))


def load_backend() -> None:
    """Import OMPL now (:func:`planner.warmup.warm_up`: before any clock starts)."""
    from ompl import base, geometric, util  # noqa: F401


def _seed_ompl_once(seed: int):
    from ompl import util as ou

    global _OMPL_SEEDED
    if not _OMPL_SEEDED:
        ou.RNG.setSeed(int(seed) % (2**31 - 1) or 1)
        _OMPL_SEEDED = True


_OMPL_SEEDED = False


def search(space: CoordinationSpace, *, time_limit: float = 5.0, seed: int = 0,
           planner="monotone", simplify: bool = True,
           budget: Budget | None = None, rank=None) -> SearchResult:
    """A free monotone staircase through ``space``, or why there is none.

    Parameters
    ----------
    space : CoordinationSpace
    time_limit : float
        Seconds of wall time for the whole call, simplification included.
    seed : int
        The search is deterministic for a given seed (when it is not cut
        short by the time limit).
    planner : {"monotone", "rrtconnect"}
        ``"rrtconnect"`` is the baseline: OMPL's stock RRTConnect with a
        one-way validator that samples states along each motion (it may
        return staircases that collide; the result then says so in
        ``extra["exact_ok"]`` and the status is ``timeout``).
    simplify : bool
        Shorten the staircase to fewer heading switches (time permitting).
    budget : Budget, optional
        Replaces ``time_limit``: a slice of the caller's budget
        (:mod:`planner.budget`). One exact leg check and one iteration are a
        unit of work each; under a work limit no decision reads the clock.
    rank : callable, optional
        ``rank(axes) -> float`` of the sequence of axes (steps) a
        staircase's legs run along: simplifying keeps a shortcut only when it
        lowers it (:meth:`planner.control.cost.CostModel.order_rank`: the
        rotation and switch cost of a field). Default: fewer legs.

    Examples
    --------
    >>> from planner.problem.scenario import Scenario
    >>> sc = Scenario.from_arrays([[0, 0], [3, 0]], [[2, 1], [3, 3]], radii=0.4)
    >>> res = search(CoordinationSpace.from_plan(sc), time_limit=1.0)
    >>> res.status.value, len(res.schedule)
    ('found', 2)
    """
    t0 = time.perf_counter()
    if not isinstance(space, CoordinationSpace):
        raise InputError(f"space: expected a CoordinationSpace, got {type(space).__name__}")
    if budget is None:
        time_limit = float(time_limit)
        if not time_limit > 0:
            raise InputError(f"time_limit: must be > 0, got {_plain(time_limit)!r}")
        budget = Budget.of(time_limit)
    kind = SearchPlanner.parse(planner, "planner")
    # Searching and simplifying stop a little early: the final exact
    # re-check of the staircase must fit in the budget too.
    whole = budget.initial
    deadline = budget.less(Amount(min(0.05 * whole.seconds, split.VERIFY_RESERVE.seconds),
                                  min(0.05 * whole.work, split.VERIFY_RESERVE.work)))
    legs = _LegChecks(space, deadline)
    eta = space.eta
    name = "monotone-rrt" if kind is SearchPlanner.MONOTONE else "rrtconnect-sampled"

    def result(status, message, corners=None, extra=None, checks=None):
        corners = np.zeros((0, eta)) if corners is None else np.asarray(corners, float)
        sched = schedule_from_corners(corners) if len(corners) else ()
        return SearchResult(status, message, _ro(corners), sched,
                            legs.n if checks is None else checks, count_switches(sched),
                            time.perf_counter() - t0, name, dict(extra or {}))

    try:
        return _search(space, kind, seed, budget, simplify, deadline, legs, result, rank)
    except DeadlineExceeded as exc:
        return result(SearchStatus.TIMEOUT, f"timed out after {budget.describe()} in the "
                      f"{exc.stage.value}", extra={"out_of_time": exc.stage.value})


def _search(space, kind, seed, budget: Budget, simplify, deadline: Budget, legs, result, rank=None):
    """The body of :func:`search` (raises DeadlineExceeded when a proof runs out)."""
    start = budget.mark()
    decided = _decided_without_sampling(space, deadline, legs, result)
    if decided is not None:
        return decided
    eta = space.eta
    zero, T = np.zeros(eta), np.array(space.bounds)
    from ompl import base as ob, geometric as og, util as ou

    ou.setLogLevel(ou.LOG_WARN)
    # OMPL's RNG is process-wide and takes a seed only before its first use
    # (only the baseline draws from it; MonotoneRRT uses its own Generator).
    _seed_ompl_once(seed)
    counter = [0, 0, 0]  # state/leg checks, checkMotion calls, rejected as backward
    sampled = kind is SearchPlanner.RRTCONNECT
    ss, si, mv = _setup(space, ob, sampled, counter)
    pdef = ob.ProblemDefinition(si)
    start_state, goal_state = _states(si, eta, [zero, T])
    pdef.setStartAndGoalStates(start_state, goal_state)
    rng = np.random.default_rng(seed)
    if kind is SearchPlanner.MONOTONE:
        p = _make_monotone_rrt(ob, og)(si, legs, rng, deadline)
    else:
        p = og.RRTConnect(si)
    p.setProblemDefinition(pdef)
    p.setup()
    extra: dict = {}
    proved = _search_or_prove(space, ob, p, pdef, sampled, budget, deadline, legs, extra)
    if proved:
        return result(SearchStatus.INFEASIBLE, f"no chain of collision-free cells "
                      f"({proved} per axis) joins the start to the goal", extra=extra,
                      checks=legs.n + counter[0])
    extra["iterations"] = getattr(p, "iterations", 0)
    extra["motion_checks"], extra["backward_rejections"] = counter[1], counter[2]
    if not pdef.hasExactSolution():
        return result(SearchStatus.TIMEOUT, f"no free staircase found in {budget.describe()} "
                      f"and none proved impossible", extra=extra, checks=legs.n + counter[0])
    path = pdef.getSolutionPath()
    pts = np.array([[path.getState(i)[j] for j in range(eta)]
                    for i in range(path.getStateCount())])
    del path
    if sampled:
        corners = _canonical_staircase(pts)
        ok = space.path_is_free(corners)
        extra["exact_ok"] = bool(ok)
        if not ok:
            return result(SearchStatus.TIMEOUT, "RRTConnect's staircase collides when "
                          "checked exactly", corners, extra, checks=counter[0])
        return result(SearchStatus.FOUND, "found by RRTConnect (sampled checks), exact check "
                      "passed", corners, extra, checks=counter[0])
    corners = np.array(p.corners)
    corners[0], corners[-1] = zero, T
    if simplify:
        corners = _simplified(corners, budget, start, deadline, legs, extra, rank)
    if not (_verify_with_ompl(si, eta, corners) and space.path_is_free(corners)):
        raise BackendError("the staircase failed its own exact re-check (a planner bug)")
    return result(SearchStatus.FOUND, "found a free monotone staircase", corners, extra,
                  checks=legs.n + counter[0])


def _decided_without_sampling(space, deadline: Budget, legs, result):
    """The search's result when the ends alone decide it (a collision at
    the start or goal, eta <= 1, boxed in, trapped, one blocking region),
    else None."""
    eta = space.eta
    T = np.array(space.bounds)
    zero = np.zeros(eta)
    for end, tau in (("start", zero), ("goal", T)):
        hit = space._contact_at(tau)
        if hit is not None:  # no plan of any kind starts or ends there: extra says so
            why = f"the {end} is in collision ({_describe(space, hit)})"
            return result(SearchStatus.INFEASIBLE, why, extra={"in_collision": why})
    if eta == 0:
        return result(SearchStatus.FOUND, "nothing moves", np.zeros((1, 0)))
    if eta == 1:
        s, flat = space._first_contact(zero, 0, 1.0)
        legs.n += 1
        if s >= T[0]:
            return result(SearchStatus.FOUND, "the one optimal path (eta = 1) is free",
                          np.array([zero, T]))
        return result(SearchStatus.INFEASIBLE,
                      f"eta = 1 has one optimal path and it collides at tau = {s:.6g} "
                      f"({_describe(space, flat)})")
    check_deadline(deadline, Stage.SEARCH)
    if all(legs.contact(zero, j, 1.0) == 0.0 for j in range(eta)):
        return result(SearchStatus.INFEASIBLE, "the start is boxed in: every first leg "
                      "enters a collision at once")
    if all(legs.contact(T, j, -1.0) == 0.0 for j in range(eta)):
        return result(SearchStatus.INFEASIBLE, "the goal is boxed in: every last leg "
                      "enters a collision at once")
    for corner in ("start", "goal"):
        trap = space.trapping_regions(corner, deadline=deadline)
        if trap is not None:
            return result(SearchStatus.INFEASIBLE, f"the {corner} is trapped: every way out of "
                          f"the box around it enters a collision ("
                          + "; ".join(_describe_region(space, r) for r in trap) + ")")
    block = space.blocking_region(deadline=deadline)
    if block is not None:
        return result(SearchStatus.INFEASIBLE, f"every optimal schedule meets one collision "
                      f"region ({_describe_region(space, block)})")
    return None


def _search_or_prove(space, ob, p, pdef, sampled: bool, budget: Budget, deadline: Budget, legs,
                     extra: dict) -> int:
    """Alternate: search a slice, try to prove there is nothing to find for a
    slice, double the slice. The planner resumes its trees and the proof
    its grid resolution, so nothing is lost by stopping. The proof's
    resolution when it proves that no schedule exists, else 0."""
    whole = budget.initial
    slice_ = Amount(min(split.PROOF_AFTER.seconds, split.PROOF_AFTER_SHARE * whole.seconds),
                    min(split.PROOF_AFTER.work, split.PROOF_AFTER_SHARE * whole.work))
    proof = _CellProof(space)
    while not pdef.hasExactSolution():
        if past(deadline):
            break
        if sampled:
            p.solve(_termination(ob, deadline))
            break
        p.budget = legs.budget = deadline.slice(slice_)
        p.solve(_termination(ob, p.budget))
        legs.budget = deadline
        if pdef.hasExactSolution() or proof.exhausted:
            continue
        N = proof.run(deadline.slice(slice_))
        if N:
            extra["proof_resolution"] = N
            return N
        slice_ = 2.0 * slice_
    return 0


def _simplified(corners, budget: Budget, start, deadline: Budget, legs, extra: dict, rank=None):
    """``corners`` with fewer legs (:func:`_shortcut`, ranked by ``rank``). Simplifying gets as
    much as the search took (at least SIMPLIFY_MIN), at most SIMPLIFY_SHARE
    of the budget; it stops early once nothing shortens. The final re-check
    walks every leg twice: keep room for it, at the cost per check seen so
    far (an upper bound: it includes overhead)."""
    whole = budget.initial
    took = budget.since(start)
    per_check = (1.0 / max(legs.n, 1)) * took
    wanted = Amount(min(split.SIMPLIFY_SHARE * whole.seconds, max(split.SIMPLIFY_MIN.seconds,
                                                                   took.seconds)),
                    min(split.SIMPLIFY_SHARE * whole.work, max(split.SIMPLIFY_MIN.work, took.work)))
    before = len(schedule_from_corners(corners))
    legs.budget = deadline.less((2 * len(corners)) * per_check).slice(wanted)
    corners = _shortcut(legs, corners, legs.budget, 4 * corners.shape[1], rank=rank)
    legs.budget = deadline
    extra["legs_before_simplify"] = before
    return corners


class _CellProof:
    """Finer and finer cell grids (2, 3, 4, 6, 9, ... per axis), resumable."""

    MAX_RESOLUTION = 1 << 12

    def __init__(self, space: CoordinationSpace):
        self.space = space
        self.N = 2
        self.exhausted = space.eta == 0

    def run(self, end: Budget) -> int:
        """Try grids until ``end`` is spent; the resolution that proves infeasibility, or 0."""
        while not past(end) and not self.exhausted:
            verdict = self.space.cells_prove_blocked(self.N, deadline=end)
            if verdict:
                return self.N
            if verdict is None:
                return 0  # cut short: this resolution is tried again next time
            self.N += max(1, self.N // 2)
            self.exhausted = self.N > self.MAX_RESOLUTION
        return 0


def _termination(ob, budget: Budget):
    """OMPL's termination condition for a slice: its seconds (MonotoneRRT's
    own loop stops on the slice's work). Without a deadline, the baseline
    RRTConnect, which cannot count work, gets the work's worth of seconds."""
    seconds = budget.seconds_left
    if seconds == float("inf"):
        seconds = budget.work_left / split.WORK_PER_SECOND
    return ob.timedPlannerTerminationCondition(min(max(seconds, 0.0), 1e9))




def _describe(space: CoordinationSpace, flat) -> str:
    if flat is None:
        return "no contact"
    return _describe_region(space, space.regions[flat])


def _describe_region(space: CoordinationSpace, reg) -> str:
    names = [r.name for r in space.scenario.robots]
    if reg.kind == "robot":
        return f"{names[reg.i]} meets {names[reg.k]}"
    if reg.kind == "wall":
        return f"{names[reg.i]} meets wall {reg.wall}"
    return f"{names[reg.i]} meets obstacles[{reg.k}]"
