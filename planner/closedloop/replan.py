"""Closed loop around obstacles: measure, re-plan with a safety margin, apply.

The feedback law (:mod:`planner.closedloop.feedback`) rejects disturbances but ignores
obstacles; open-loop replay respects them but drifts. The replan policy does
both. Every ``period`` seconds it

1. measures every robot's position (the true position plus Gaussian noise of
   std ``measurement_noise`` per coordinate);
2. builds the *planning scene*: every robot radius and every obstacle grow by
   margin / 2 and the walls move in by margin / 2, so a plan the certificate
   accepts there keeps at least ``margin`` of true clearance between any two
   things for as long as the robots follow the model. The simulator's contact
   checks always use the true geometry;
3. warm-starts: the rest of the current plan, shifted to the measurement.
   The current leg's optimal steps are recomputed for the measured offsets
   (so the shifted plan ends exactly on the goals) and the remaining schedule
   keeps its order, each piece scaled to its step's new duration; new steps
   no old one matches (residuals of steps the model had finished) go first.
   If the independent certificate accepts it with the margin, or else with
   half of it (``MARGIN_SHARES``), it is applied with no search;
4. otherwise continues the current plan unchanged when the certificate
   still finds it collision-free from the measurement (``continue``; with
   the margin or half of it: the next replan corrects the goal error): one
   certificate call, where a search would take the whole time limit and,
   in clutter, rarely find a plan in it;
5. otherwise solves the planning scene from the measurement within what is
   left of ``time_limit`` seconds: an optimal plan (:func:`planner.solve` with
   ``optimal_only``) with the margin, then with half of it; if there is
   none, searches a waypoint detour with the rest of the
   time (``solved``), else stops every robot for one period (``stop``:
   obstacles are static, so standing still is safe) and keeps the plan, to
   be shifted again at the next measurement. ``continue`` and ``stop`` are
   recorded as fallbacks.

Between measurements the robots follow the applied plan open loop, at their
own speed gains. With ``estimate_gains`` (the default) the policy estimates
each gain from the measurements (:class:`_GainEstimate`) and runs the plan at
the pace of the slowest robot, each robot commanded in proportion, so the
robots keep to the certified paths instead of drifting off them by the gain
differences; without it, a margin spent period after period by two robots
drifting together can shrink to nothing (see below).

Near the goal, and wherever robots are close, the inflated robots may
overlap already in the measured (or the goal) configuration, which no plan
can start from. The margin is then shrunk to ``SHRINK`` times the smallest
clearance of the measured and the goal configurations, for that replan
only; each :class:`Replan` record says which margin was used. Between
replans the disturbance only acts for one period, so the shrunken margin
still covers the drift of a short remaining motion.

The first plan (t = 0) is made before the robots move, with the scenario's
time limit; only later replans must fit in the period. Planning is modelled
without latency: a new plan applies from the instant of its measurement,
and ``planning_time_s`` (wall clock) says whether a real loop would keep up.

With a ``field`` that turns at most W rad/s, the plans stay instant-jump
chains (what the shift above works on) and every applied table is their
stop-and-turn table from the heading the field has *now*
(:func:`planner.control.turning.stop_and_turn`): nobody moves while it
turns, so what the certificate accepted stays collision-free. New plans are
solved with the field and that initial heading, so the stages rank them by
the rotation still to make (:mod:`planner.control.cost`), and the residual
steps of a shifted plan are slotted where they add the least rotation. A
period that ends mid-rotation leaves the field there, and the next table
turns on from it.

When a plan comes back from the turning stage moving while turning
(:func:`planner.control.turning.plan_for_field`: robots travel arcs while the
field turns), the controller follows that table itself, not its
stop-and-turn version, so the loop runs as fast as the plan it was given: at
each replan the rest of the table is corrected to the measurement
(:func:`planner.control.turning.retarget`: speeds, straight rows stretched
as little as needed) and certified with the margin, or half of it; when
that fails, the policy falls back as above (the straight shift from the
measurement, a new plan, continue, stop).

:class:`Controller` is the policy as a lab calls it: ``step(t, positions)``
with the camera's positions returns the :class:`Command` to send (field
heading, turn rate, per-robot speeds, the table it follows and why it
replanned). ``simulate(..., policy="replan")`` (:func:`run_replan`) drives
the same controller.
"""

from __future__ import annotations

import math
import statistics
import time
from dataclasses import asdict, dataclass

import numpy as np
import shapely

from .._arrays import read_only as _ro, real_array
from .._enum import Choice
from ..certificate import certify
from ..errors import InputError
from .contact import ContactChecker, check_nonneg as _check_nonneg, check_positive as _check_positive
from ..control.plan import Controls, Piece, heading_integral
from ..result import Plan
from ..control.turning import retarget, stop_and_turn
from ..problem.scenario import (DiskObstacle, FieldSettings, PolygonObstacle, Scenario, Workspace,
                                check_seed, check_work_limit)
from ..control.steps import StepPlan, optimal_steps

__all__ = ["ReplanSettings", "Outcome", "Replan", "Command", "Controller", "replanning_summary",
           "run_replan"]

#: Share of the smaller of the measured and the goal configuration's
#: clearance that a shrunken margin may use (the rest keeps the inflated
#: start strictly free).
SHRINK = 0.9

#: Default margin per second of period: two robots whose speed gains are off
#: by 3 sigma = 0.15 in opposite directions drift 0.3 x period apart.
MARGIN_PER_PERIOD = 0.5

#: Shares of the margin at which the shifted plan is certified, and then an
#: optimal plan searched for, in turn, before the waypoint fallback: keeping
#: half the margin costs no time, a detour in a tight scene costs a lot.
MARGIN_SHARES = (1.0, 0.5)

#: Relative tolerance of the certificate here (its default is 1e-9): overlaps
#: are judged within 1e-7 of the scene scale, far below any margin.
CERT_TOL = 1e-7

#: A shifted plan may end this share of the arrival tolerance from the goals
#: (it is certified collision-free up to where it really ends): the optimal
#: steps of a nearly degenerate hull (one edge 1e-3 of the others) end up to
#: ~1e-5 from the goals, and the next measurement corrects that anyway.
GOAL_SLACK = 0.1

#: A followed move-while-turning table, corrected to the measurement, may
#: end this share of the arrival tolerance from the goals: past its last
#: rotation its straight rows cannot correct an error across their
#: headings, and turning back for a few millimetres would cost a rotation.
#: It is certified up to where it ends; the next replan corrects the rest.
FOLLOW_SLACK = 0.9

#: Weight of the gain estimate's prior (gain 1), in periods of full-speed
#: travel, and the range an estimate is clipped to.
GAIN_PRIOR = 0.5
GAIN_RANGE = (0.5, 2.0)

#: Default share of the period a replan may spend planning.
TIME_SHARE = 0.5

#: Most periods one run may take (over 3 Q(x(0))): each replan costs some
#: milliseconds whatever its time limit, so a tiny period would never end.
MAX_REPLANS = 10_000

#: A heading change (radians) above which the run counts a switch: a replan
#: re-solves the steps for the measurement, which nudges every heading a
#: little; those nudges are not switches.
SWITCH_ANGLE = 1e-2


@dataclass(frozen=True)
class ReplanSettings:
    """How the replan policy plans.

    Attributes
    ----------
    period : float
        Seconds between measurements (> 0). Default 0.2.
    margin : float, optional
        Clearance (>= 0, length) that plans keep between robots, obstacles
        and walls: each grows by margin / 2 for planning. Default
        ``MARGIN_PER_PERIOD * period`` (0.1 at the default period).
    measurement_noise : float
        Std (>= 0, length) of the Gaussian error of each measured coordinate.
    time_limit : float, optional
        Seconds (> 0, at most ``period``) one replan may take. Default
        ``TIME_SHARE * period``.
    initial_time_limit : float, optional
        Seconds for the first plan, made before the robots move. Default the
        scenario's ``planner.time_limit``.
    work_limit : int, optional
        Units of work (:mod:`planner.budget`) one replan's searches share,
        instead of the clock: the deterministic mode. Default the scenario's
        ``planner.work_limit`` (None: the clock, ``time_limit``). Every
        decision is then taken in work, so a run's records are the same on
        any machine at any load (only ``planning_time_s`` differs, which
        still says whether a real loop would keep up); each search keeps the
        scenario's ``planner.time_limit`` as its time limit. The first plan
        gets the scenario's ``planner.work_limit`` if set, else this.
    estimate_gains : bool
        Estimate each robot's speed gain from the measurements and run plans
        at the pace of the slowest robot, so that every robot keeps to the
        certified paths (default True).

    Examples
    --------
    >>> s = ReplanSettings(period=0.1)
    >>> s.margin, s.time_limit
    (0.05, 0.05)
    >>> ReplanSettings(period=0)
    Traceback (most recent call last):
    ...
    planner.errors.InputError: period: must be > 0, got 0
    """

    period: float = 0.2
    margin: float | None = None
    measurement_noise: float = 0.0
    time_limit: float | None = None
    initial_time_limit: float | None = None
    estimate_gains: bool = True
    work_limit: int | None = None

    def __post_init__(self):
        period = _check_positive("period", self.period)
        object.__setattr__(self, "period", period)
        margin = MARGIN_PER_PERIOD * period if self.margin is None else self.margin
        object.__setattr__(self, "margin", _check_nonneg("margin", margin))
        object.__setattr__(self, "measurement_noise",
                           _check_nonneg("measurement_noise", self.measurement_noise))
        limit = (TIME_SHARE * period if self.time_limit is None
                 else _check_positive("time_limit", self.time_limit))
        if limit > period:
            raise InputError(f"time_limit: a replan must fit in the period ({period:g} s), "
                             f"got {self.time_limit!r}")
        object.__setattr__(self, "time_limit", limit)
        if self.initial_time_limit is not None:
            object.__setattr__(self, "initial_time_limit",
                               _check_positive("initial_time_limit", self.initial_time_limit))
        if self.work_limit is not None:
            object.__setattr__(self, "work_limit", check_work_limit(self.work_limit, "work_limit"))


class Outcome(Choice):
    """What one replan applied."""

    PLANNED = "planned"  #: the first plan, solved before the robots move
    WARM = "warm"  #: the current plan shifted to the measurement, certified
    SOLVED = "solved"  #: a new plan from planner.solve
    CONTINUE = "continue"  #: fallback: the current plan, unchanged, still collision-free
    STOP = "stop"  #: fallback: every robot stopped for one period

    @property
    def fallback(self) -> bool:
        return self in (Outcome.CONTINUE, Outcome.STOP)


@dataclass(frozen=True)
class Replan:
    """One replanning period.

    ``time`` of the measurement (s), ``outcome``, wall-clock
    ``planning_time_s`` (warm start check, search and fallback checks),
    ``margin`` used (shrunk when the configuration is tighter), ``cost``: the
    duration of the plan applied from here (0 for a stop), ``message``: why.
    """

    time: float
    outcome: Outcome
    planning_time_s: float
    margin: float
    cost: float
    message: str

    def to_dict(self) -> dict:
        out = asdict(self)
        out["outcome"] = self.outcome.value
        return out


def replanning_summary(replans) -> dict:
    """The ``replanning`` block of a result file: counts, planning times of
    the replans after the first (median, max), fallbacks and every event.

    Examples
    --------
    >>> r = [Replan(0.0, Outcome.PLANNED, 0.03, 0.1, 3.0, "optimal"),
    ...      Replan(0.2, Outcome.WARM, 0.001, 0.1, 2.8, "shifted"),
    ...      Replan(0.4, Outcome.STOP, 0.002, 0.1, 0.0, "no plan")]
    >>> s = replanning_summary(r)
    >>> s["replans"], s["planning_time_max_s"], s["fallbacks"], s["outcomes"]["warm"]
    (2, 0.002, 1, 1)
    """
    later = [r.planning_time_s for r in replans[1:]]
    return {
        "replans": len(later),
        "initial_planning_time_s": replans[0].planning_time_s if replans else None,
        "planning_time_median_s": statistics.median(later) if later else None,
        "planning_time_max_s": max(later) if later else None,
        "outcomes": {o.value: sum(r.outcome is o for r in replans) for o in Outcome},
        "fallbacks": sum(r.outcome.fallback for r in replans),
        "fallback_events": [r.to_dict() for r in replans if r.outcome.fallback],
        "min_margin": min((r.margin for r in replans), default=None),
        "events": [r.to_dict() for r in replans],
    }


# --- the plan being executed ---------------------------------------------

@dataclass
class _Leg:
    """A leg still to run (mutable, private): ``pieces`` of ``steps`` take the
    robots to ``goal`` (n, 2)."""

    goal: np.ndarray
    steps: StepPlan
    pieces: list


def _chain_of(plan: Plan) -> list[_Leg]:
    if plan.legs:
        return [_Leg(np.asarray(leg.goal, dtype=float), leg.steps, list(leg.schedule))
                for leg in plan.legs]
    return [_Leg(np.asarray(plan.scenario.goals, dtype=float), plan.steps, list(plan.schedule))]


def _moves_while_turning(table: Controls) -> bool:
    """Whether some robot moves while the field turns in ``table`` (a
    move-while-turning plan, which the controller follows as it is)."""
    turning = table.turn_rates != 0
    return bool(np.any(table.speeds[turning] != 0))


def _controls(chain: list[_Leg], n: int) -> Controls:
    tables = [Controls.from_schedule(leg.steps, leg.pieces) for leg in chain if leg.pieces]
    return Controls.concatenate(tables) if tables else Controls([], [], np.zeros((0, n)))


def _advance(chain: list[_Leg], span: float) -> list[_Leg]:
    """The chain after ``span`` seconds of it have run (in the model)."""
    out = []
    for leg in chain:
        pieces = []
        for p in leg.pieces:
            if span >= p.duration - 1e-12 * max(1.0, p.duration):  # no float crumbs left
                span = max(span - p.duration, 0.0)
            else:
                pieces.append(Piece(p.step, p.duration - span, p.leg))
                span = 0.0
        if pieces:
            out.append(_Leg(leg.goal, leg.steps, pieces))
    return out


def _heading_gap(a: float, b: float) -> float:
    """Angle between two headings as lines (mod pi)."""
    d = abs(a - b) % math.pi
    return min(d, math.pi - d)


def _least_rotation_slot(pieces: list, heading: float, headings, start: float | None,
                         first: int = 0) -> int:
    """Where, at ``first`` or later, a piece of heading ``heading`` goes
    among ``pieces`` (of steps with ``headings``) so that the field,
    starting at ``start`` (None: free), turns the least."""
    seq = [start] + [float(headings[p.step]) for p in pieces] + [None]

    def gap(a, b):
        return 0.0 if a is None or b is None else _heading_gap(a, b)

    added = np.array([gap(seq[i], heading) + gap(heading, seq[i + 1]) - gap(seq[i], seq[i + 1])
                      for i in range(len(pieces) + 1)])
    # ties go late: a step the field has just left is not turned back to first
    added[:first] = np.inf
    return int(np.flatnonzero(added <= added.min() + 1e-9)[-1])


def _shifted(chain: list[_Leg], measured: np.ndarray, goals: np.ndarray,
             max_speeds=None, heading: float | None = None, turning: bool = False) -> list[_Leg]:
    """The rest of ``chain`` run from ``measured``: the current leg re-solved
    for the measured offsets (robots' top speeds ``max_speeds``, default 1), its schedule
    order kept (see the module notes). New steps go first, or, when the
    field is ``turning`` (from ``heading``), after the others, where they
    add the least rotation: the residuals a measurement error leaves are
    re-made at every replan, and turning back for them now would be paid
    again and again."""
    leg = chain[0] if chain else _Leg(goals, optimal_steps(measured - goals, max_speeds), [])
    new = optimal_steps(measured - leg.goal, max_speeds)
    remaining = np.zeros(leg.steps.eta)
    for p in leg.pieces:
        remaining[p.step] += p.duration
    pairs = sorted((_heading_gap(float(leg.steps.headings[j]), float(new.headings[k])), j, k)
                   for j in np.flatnonzero(remaining > 0) for k in range(new.eta))
    match: dict[int, int] = {}
    used: set[int] = set()
    for _, j, k in pairs:
        if j not in match and k not in used:
            match[int(j)] = int(k)
            used.add(k)
    fresh = [Piece(k, float(new.durations[k])) for k in range(new.eta) if k not in used]
    kept = [Piece(match[p.step], p.duration * float(new.durations[match[p.step]]) / remaining[p.step])
            for p in leg.pieces if p.step in match]
    if turning:
        pieces = [p for p in kept if p.duration > 0]
        last = len(pieces)
        for p in (p for p in fresh if p.duration > 0):
            pieces.insert(_least_rotation_slot(pieces, float(new.headings[p.step]), new.headings,
                                               heading, first=last), p)
    else:
        pieces = [p for p in fresh + kept if p.duration > 0]
    return [_Leg(leg.goal, new, pieces)] + chain[1:]


# --- the planning scene ---------------------------------------------------

def _inflated(scenario: Scenario, starts: np.ndarray, goals: np.ndarray, margin: float,
              field: FieldSettings | None = None, grown=None) -> Scenario:
    """``scenario`` from ``starts`` to ``goals`` with robots and obstacles grown
    by margin / 2 and walls moved in by margin / 2 (polygons: a mitred
    buffer, which contains the exact Minkowski sum), and ``field``.
    ``grown``: the (obstacles, workspace) of :func:`_grown` for this margin,
    when the caller keeps them (a map's hundreds of polygons take longer to
    grow than a replan has)."""
    obstacles, ws = _grown(scenario, margin) if grown is None else grown
    return Scenario.from_arrays(starts, goals, np.asarray(scenario.radii) + 0.5 * margin, obstacles,
                                ws, name=scenario.name, planner=scenario.planner,
                                max_speeds=scenario.max_speeds, field=field)


def _grown(scenario: Scenario, margin: float):
    """(obstacles, workspace) of ``scenario`` grown / moved in by margin / 2."""
    h = 0.5 * margin
    obstacles = []
    for obs in scenario.obstacles:
        if isinstance(obs, DiskObstacle):
            obstacles.append(DiskObstacle(obs.center, obs.radius + h))
        elif h > 0:
            grown = shapely.Polygon(obs.vertices).buffer(h, join_style="mitre")
            obstacles.append(PolygonObstacle(np.asarray(grown.exterior.coords)[:-1]))
        else:
            obstacles.append(obs)
    ws = scenario.workspace
    if ws is not None:
        ws = Workspace(ws.xmin + h, ws.ymin + h, ws.xmax - h, ws.ymax - h)
    return tuple(obstacles), ws


# --- one replan -----------------------------------------------------------

def _join(*reasons: str) -> str:
    return "; ".join(r for r in reasons if r)


class _Replanner:
    """Keeps the current chain and decides, at each measurement, what to apply."""

    def __init__(self, scenario: Scenario, settings: ReplanSettings, checker, seed: int,
                 tolerance: float):
        self.scenario = scenario
        self.tolerance = tolerance
        self.settings = settings
        self.goals = np.asarray(scenario.goals, dtype=float)
        self.n = scenario.n_robots
        self.checker = checker
        self.goal_clearance = checker.clearance(self.goals)
        self.seed = seed
        self.chain: list[_Leg] = []
        self.count = 0
        self.stopped = False
        self.heading: float | None = None  # the field's, set by the Controller before each call
        #: the move-while-turning table followed (its rest), when the plan is one
        self.field_table: Controls | None = None
        #: the least margin the chain's legs after the first were certified with
        self.tail_margin = -math.inf
        self._grown: dict[float, tuple] = {}  # margin -> grown obstacles and walls
        self.turning = scenario.field is not None and scenario.field.turning
        self.resume_failed = False  # this replan has found the current plan blocked

    def scene(self, starts, goals, margin: float, field: FieldSettings | None = None) -> Scenario:
        """The planning scene (see :func:`_inflated`), its obstacles grown once per margin."""
        if margin not in self._grown:
            if len(self._grown) > 16:  # shrunken margins near the goal vary: keep a few
                self._grown.clear()
            self._grown[margin] = _grown(self.scenario, margin)
        return _inflated(self.scenario, starts, goals, margin, field, self._grown[margin])

    def certify_chain(self, measured: np.ndarray, chain: list[_Leg], margin: float):
        """The certificate of ``chain`` run from ``measured`` in the scene grown
        by ``margin``, and whether it checked the first leg alone: the legs
        after it run between fixed waypoints, unchanged since a certificate
        accepted them with ``tail_margin`` (enough when >= ``margin``)."""
        head = len(chain) > 1 and self.tail_margin >= margin
        table = _controls(chain[:1] if head else chain, self.n)
        ends = measured + table.displacement()
        return certify(self.scene(measured, ends, margin), table, tol=CERT_TOL), head

    def planning_field(self) -> FieldSettings | None:
        """The field new plans are solved with: from the heading it has now."""
        f = self.scenario.field
        return FieldSettings(f.max_turn_rate, self.heading, f.switch_cost) if self.turning else f

    def work_limit(self, first: bool) -> int | None:
        """The work one replan's searches share (None: they share the clock)."""
        mine, scene = self.settings.work_limit, self.scenario.planner.work_limit
        return (scene or mine) if first else (mine or scene)

    def margin_for(self, measured: np.ndarray) -> float:
        here = self.checker.clearance(measured)
        return max(0.0, min(self.settings.margin, SHRINK * here, SHRINK * self.goal_clearance))

    def __call__(self, now: float, measured: np.ndarray) -> Replan:
        t0 = time.perf_counter()
        self.stopped = self.resume_failed = False
        first = self.count == 0
        self.count += 1
        limit = self.settings.time_limit
        if first:
            limit = self.settings.initial_time_limit or self.scenario.planner.time_limit
        margin = self.margin_for(measured)
        why = ""
        from ..pipeline import solve  # pipeline imports the search stack; keep this module light

        if not first and self.field_table is not None:
            followed = self._follow(now, t0, measured, margin)
            if followed is not None:
                return followed
            why = "the move-while-turning plan, corrected to the measurement, was rejected"
        if not first:
            shifted = _shifted(self.chain, measured, self.goals, self.scenario.max_speeds,
                               self.heading, self.turning)
            table = _controls(shifted, self.n)
            ends = measured + table.displacement()
            miss = float(np.max(np.hypot(*(ends - self.goals).T), initial=0.0))
            for share in MARGIN_SHARES:
                cert, head = self.certify_chain(measured, shifted, share * margin)
                if cert.ok and miss <= GOAL_SLACK * self.tolerance:
                    if not head:
                        self.tail_margin = share * margin
                    return self._apply(now, t0, Outcome.WARM, share * margin, shifted,
                                       "the current plan, shifted to the measurement, is certified")
            why = _join(why, f"shifted plan rejected: {cert.violations[0]}" if not cert.ok else
                        f"shifted plan rejected: it ends {miss:.3g} from the goals")
            resumed = self._resume(now, t0, measured, margin, why)
            if resumed is not None:
                return resumed
            self.resume_failed = True  # no second try below
        work = self.work_limit(first)  # not None: the deterministic mode, in work, not seconds
        deadline, spent = t0 + limit, 0
        # An optimal plan with the margin, then half of it; failing that, the
        # current plan if it can go on; only then a (slower) waypoint detour.
        tries = [(share * margin, True) for share in MARGIN_SHARES] + [(margin, False)]
        for k, (m, optimal_only) in enumerate(tries):
            left = deadline - time.perf_counter() if work is None else work - spent
            if not optimal_only or left <= 0:  # tried once: the loop ends after it either way
                resumed = self._resume(now, t0, measured, margin, why)
                if resumed is not None:
                    return resumed
            if left <= 0:
                why = _join(why, f"no plan: no time left to search ({limit:.3g} s)" if work is None
                            else f"no plan: no work left to search ({work} units)")
                break
            share = left / (len(tries) - k) if optimal_only else left
            plan = solve(self.scene(measured, self.goals, m, self.planning_field()),
                         seed=self.seed + self.count - 1, optimal_only=optimal_only,
                         **({"time_limit": share} if work is None else
                            {"time_limit": self.scenario.planner.time_limit, "work_limit": max(1, int(share))}))
            spent += int(plan.stats.extra.get("work", 0))
            # importing a stage's modules (the first search, the first fallback)
            # is start-up, outside solve's clock: not this replan's time either
            deadline += float(plan.stats.extra.get("startup_s", 0.0))
            if plan.success:
                self.tail_margin = m  # solve certified the whole plan in the scene grown by m
                table = plan.controls if _moves_while_turning(plan.controls) else None
                return self._apply(now, t0, Outcome.PLANNED if first else Outcome.SOLVED, m,
                                   [] if table is not None else _chain_of(plan),
                                   _join(why, f"{plan.status.value}: {plan.message}"), table)
        else:
            why = _join(why, f"no plan in {limit:.3g} s: {plan.message}" if work is None
                        else f"no plan in {work} units of work: {plan.message}")
        # Nothing runs this period; the plan stays, to be shifted again next time.
        self.stopped = True
        return self._apply(now, t0, Outcome.STOP, margin, self.chain,
                           _join(why, "stopped for one period"), self.field_table)

    def _follow(self, now, t0, measured, margin) -> Replan | None:
        """The rest of the move-while-turning table, corrected to end on the
        goals from ``measured``, if the certificate accepts it with the
        margin or half of it."""
        table = retarget(self.field_table, self.goals - measured, self.scenario.max_speeds,
                         FOLLOW_SLACK * self.tolerance)
        if table is None:
            return None
        ends = measured + table.displacement()
        for share in MARGIN_SHARES:
            if certify(self.scene(measured, ends, share * margin), table, tol=CERT_TOL).ok:
                return self._apply(now, t0, Outcome.WARM, share * margin, [],
                                   "the move-while-turning plan, corrected to the measurement, "
                                   "is certified", table)
        return None

    def _resume(self, now, t0, measured, margin, why) -> Replan | None:
        """The current plan, unchanged, if it is still collision-free from the
        measurement with the margin or half of it (it then ends off the goals
        by the drift, which the next replan corrects)."""
        if self.resume_failed or (not self.chain and self.field_table is None):
            return None
        for share in MARGIN_SHARES:
            if self.field_table is not None:
                ends = measured + self.field_table.displacement()
                ok = certify(self.scene(measured, ends, share * margin), self.field_table,
                             tol=CERT_TOL).ok
            else:
                cert, head = self.certify_chain(measured, self.chain, share * margin)
                ok = cert.ok
                if ok and not head:
                    self.tail_margin = share * margin
            if ok:
                return self._apply(now, t0, Outcome.CONTINUE, share * margin, self.chain,
                                   _join(why, "the current plan is still collision-free, "
                                              "continued"), self.field_table)
        return None

    def applied(self) -> Controls:
        """The table to run until the next replan (empty after a stop): the
        move-while-turning table when one is followed (its rotations are
        rows), else the chain's instant-jump table."""
        if self.stopped:
            return Controls([], [], np.zeros((0, self.n)))
        return self.field_table if self.field_table is not None else _controls(self.chain, self.n)

    def _apply(self, now, t0, outcome, margin, chain, message, table=None) -> Replan:
        self.chain, self.field_table = chain, table
        cost = self.applied().total_time
        return Replan(float(now), outcome, time.perf_counter() - t0, float(margin), float(cost), message)


# --- the run --------------------------------------------------------------

class _GainEstimate:
    """Each robot's speed gain, estimated from what it was told and what it
    did: the least-squares ratio of measured to commanded displacement over
    all periods so far, pulled towards 1 by a prior worth ``GAIN_PRIOR``
    periods of full-speed travel (so robots that barely moved keep gain 1).

    :meth:`compensated` runs a plan at the pace of the slowest estimated
    robot: robot i is commanded ``v_i * pace / g_i`` (never above its top
    speed b_i in magnitude) and every row lasts ``duration / pace``. Robots then follow
    the planned paths, whose clearance the certificate has checked, instead
    of drifting off them at their own gains.
    """

    def __init__(self, n: int, period: float, max_speeds=1.0):
        self.top = np.broadcast_to(np.asarray(max_speeds, dtype=float), (n,))
        self.prior = (GAIN_PRIOR * period) ** 2
        self.s_md = np.zeros(n)
        self.s_dd = np.zeros(n)
        self.last: np.ndarray | None = None
        self.sent = np.zeros((n, 2))

    @property
    def gains(self) -> np.ndarray:
        g = (self.s_md + self.prior) / (self.s_dd + self.prior)
        return np.clip(g, GAIN_RANGE[0], GAIN_RANGE[1])

    def update(self, measured: np.ndarray) -> None:
        if self.last is not None:
            moved = measured - self.last
            self.s_md += np.einsum("ij,ij->i", moved, self.sent)
            self.s_dd += np.einsum("ij,ij->i", self.sent, self.sent)
        self.last = measured.copy()

    def compensated(self, table: Controls) -> tuple[Controls, float]:
        if not len(table):
            return table, 1.0
        g = self.gains
        peak = np.abs(table.speeds).max(axis=0)  # each robot's largest commanded speed
        moving = peak > 0
        pace = float(np.min(g[moving] * self.top[moving] / peak[moving])) if moving.any() else 1.0
        # Rows that turn the field keep their duration (the field's rate is
        # fixed): each robot's speed there is its planned one over its gain,
        # within its top speed; straight rows run at the pace.
        turning = (table.turn_rates != 0)[:, None]
        speeds = np.where(turning, np.clip(table.speeds / g, -self.top, self.top),
                          table.speeds * (pace / g))
        durations = np.where(turning[:, 0], table.durations, table.durations / pace)
        return Controls(table.headings, durations, speeds, table.turn_rates), pace

    def commanded(self, table: Controls, applied: float) -> None:
        """Record the displacement ``table`` commands over its first ``applied`` seconds."""
        ends = np.cumsum(table.durations)
        used = np.clip(np.minimum(ends, applied) - (ends - table.durations), 0.0, None)
        chords = heading_integral(table.headings, table.turn_rates, used).reshape(-1, 2)  # arcs too
        self.sent = table.speeds.T @ chords if len(table) else np.zeros_like(self.sent)


class _Log:
    """The sampled trajectory of a run, as the simulator reports it."""

    def __init__(self, x: np.ndarray, goals: np.ndarray):
        self.goals = goals
        self.times, self.xs, self.headings, self.speeds = [0.0], [x - goals], [], []
        self.switches, self.last_heading = 0, None

    def sample(self, t: float, x: np.ndarray, heading: float | None, speeds: np.ndarray,
               turning: bool = False) -> None:
        # moving: a new heading beyond a replan's nudge is a switch (a turning
        # field on its way counts once, at the heading it arrives at)
        if heading is not None and not turning:
            self.switches += (self.last_heading is not None
                              and _heading_gap(heading, self.last_heading) > SWITCH_ANGLE)
            self.last_heading = heading
        self.times.append(t)
        self.xs.append(x - self.goals)
        self.headings.append((self.last_heading or 0.0) if heading is None else heading)
        self.speeds.append(speeds)


def _run_period(table: Controls, span: float, t: float, x: np.ndarray, *, dt, noise, safety,
                log: _Log, arrived) -> tuple[np.ndarray, float]:
    """Apply ``table`` from time ``t`` for ``span`` seconds (standing still
    after its end), in samples of at most ``dt`` cut at its row ends so that
    every sample is one straight, exactly checked segment. Stops early on
    arrival; returns the true positions and the time applied. In a row that
    turns the field each sample moves along the heading at its middle (the
    replan policy's turning rows are stop-and-turn: only the disturbance
    moves the robots there)."""
    keep = table.durations > 0
    rows_h, rows_v, rows_w = table.headings[keep], table.speeds[keep], table.turn_rates[keep]
    ends = np.cumsum(table.durations[keep])
    begins = ends - table.durations[keep]
    n = len(x)
    tau = 0.0
    while tau < span - 1e-12 and not arrived(x):
        row = int(np.searchsorted(ends, tau, side="right"))
        moving = row < len(ends)
        tau1 = min(span, tau + dt, float(ends[row]) if moving else math.inf)
        e_heading, jitter = noise.step()
        if moving:
            w = float(rows_w[row])
            mid = 0.5 * (tau + tau1) - float(begins[row])
            h, v = float(rows_h[row]) + w * mid, rows_v[row]
            velocity = noise.gains[:, None] * v[:, None] * np.array(
                [math.cos(h + e_heading), math.sin(h + e_heading)]) + jitter
        else:  # stopped (field off): nothing moves
            h, v, velocity = None, np.zeros(n), np.zeros((n, 2))
        x_next = x + (tau1 - tau) * velocity
        safety.add(t + tau, tau1 - tau, x, x_next)
        x, tau = x_next, tau1
        log.sample(t + tau, x, h, v, moving and rows_w[row] != 0)
    return x, tau


# --- the controller a lab calls --------------------------------------------

@dataclass(frozen=True)
class Command:
    """What to send at ``time``: the field's ``heading`` (radians; None while
    it is free: nothing has moved and the scenario gives no initial heading)
    turning at ``turn_rate`` rad/s, and each robot's signed ``speeds`` (n,)
    along it. ``plan`` is the control table followed since ``plan_start``
    (rotation rows included, as the field executes them); ``replan`` the
    record of the replan this step made (None: none was due), whose
    ``message`` says why it applied what it did; ``arrived``: every measured
    robot within the tolerance of its goal."""

    time: float
    heading: float | None
    turn_rate: float
    speeds: np.ndarray
    plan: Controls
    plan_start: float
    replan: Replan | None
    arrived: bool

    @property
    def reason(self) -> str:
        """Why this step replanned ('' when it did not)."""
        return "" if self.replan is None else f"{self.replan.outcome.value}: {self.replan.message}"


def _moving_time(table: Controls, elapsed: float) -> float:
    """Seconds of ``table``'s straight rows within its first ``elapsed`` seconds."""
    ends = np.cumsum(table.durations)
    ran = np.clip(np.minimum(ends, elapsed) - (ends - table.durations), 0.0, None)
    return float(ran[table.turn_rates == 0].sum())


def _planned_time(planned: Controls, run: Controls, elapsed: float) -> float:
    """Seconds into ``planned`` that ``elapsed`` seconds of ``run`` (the same
    rows at other durations: the gain-compensated table) correspond to."""
    row, into = _row_at(run, elapsed)
    if row is None:
        return planned.total_time
    return float(planned.durations[:row].sum() + into * planned.durations[row] / run.durations[row])


def _row_at(table: Controls, tau: float):
    """(row, seconds into it) at ``tau`` seconds into ``table``; row None past its end."""
    ends = np.cumsum(table.durations)
    row = int(np.searchsorted(ends, tau, side="right"))
    if row >= len(table):
        return None, 0.0
    return row, tau - float(ends[row] - table.durations[row])


class Controller:
    """The replan policy step by step: measurements in, commands out.

    Every ``period`` seconds (and when the table in hand ends sooner) a
    call of :meth:`step` replans from the positions given, as the module
    notes describe: the current plan shifted to them and certified, else a
    new plan in ``time_limit`` seconds, else the current plan continued or a
    stop. Between replans a call only reads the table in hand at its time.

    Parameters
    ----------
    scenario : Scenario
        The true scene; its ``field`` (turn rate, initial heading, switch
        cost) is the field the commands drive.
    period, margin, time_limit, initial_time_limit, estimate_gains, work_limit
        As in :class:`ReplanSettings`.
    tolerance : float
        Arrival tolerance (> 0, length): a shifted plan may end GOAL_SLACK of it
        from the goals.
    hold_at_goal : bool
        Once every measured robot is within ``tolerance`` of its goal, stop
        (speeds 0, the field still) instead of chasing the measurement
        noise; the next due step looks again. Default True.
    seed : int, optional
        Seed of the planner's searches; default ``scenario.planner.seed``.

    Examples
    --------
    >>> import planner
    >>> sc = planner.Scenario.from_arrays([[0.0, 0.0]], [[1.0, 1.0]])
    >>> ctl = planner.Controller(sc, period=0.5)
    >>> cmd = ctl.step(0.0, [[0.0, 0.0]])
    >>> cmd.replan.outcome.value, cmd.speeds.tolist(), round(cmd.plan.total_time, 6)
    ('planned', [1.0], 1.414214)
    >>> ctl.step(0.25, [[0.2, 0.2]]).replan is None  # not due: the table in hand
    True
    """

    def __init__(self, scenario: Scenario, *, period: float = 0.2, margin: float | None = None,
                 time_limit: float | None = None, initial_time_limit: float | None = None,
                 estimate_gains: bool = True, tolerance: float = 1e-2, hold_at_goal: bool = True,
                 seed: int | None = None, work_limit: int | None = None):
        if not isinstance(scenario, Scenario):
            raise InputError(f"scenario: expected a planner.Scenario, got {type(scenario).__name__}")
        self.settings = ReplanSettings(period=period, margin=margin, time_limit=time_limit,
                                       initial_time_limit=initial_time_limit,
                                       estimate_gains=estimate_gains, work_limit=work_limit)
        self.scenario = scenario
        self.tolerance = _check_positive("tolerance", tolerance)
        if not isinstance(hold_at_goal, bool):
            raise InputError(f"hold_at_goal: expected True or False, got {hold_at_goal!r}")
        self.hold_at_goal = hold_at_goal
        seed = scenario.planner.seed if seed is None else check_seed(seed, "seed")
        self._replanner = _Replanner(scenario, self.settings, ContactChecker(scenario), seed,
                                     self.tolerance)
        field = scenario.field
        self._rate = field.max_turn_rate if field is not None and field.turning else None
        self._replanner.heading = None if self._rate is None else field.initial_heading
        self._gains = (_GainEstimate(scenario.n_robots, self.settings.period, scenario.max_speeds)
                       if self.settings.estimate_gains else None)
        self._table = Controls([], [], np.zeros((0, scenario.n_robots)))
        self._pace = 1.0
        self._start: float | None = None  # time of the last replan
        self._last = -math.inf
        self.replans: list[Replan] = []

    @classmethod
    def from_settings(cls, scenario: Scenario, settings: ReplanSettings, *, tolerance: float = 1e-2,
                      hold_at_goal: bool = True, seed: int | None = None) -> "Controller":
        """A controller with the planning settings of ``settings`` (its
        ``measurement_noise`` belongs to the simulated camera, not here)."""
        if not isinstance(settings, ReplanSettings):
            raise InputError(f"replan: expected a ReplanSettings, got {type(settings).__name__}")
        return cls(scenario, period=settings.period, margin=settings.margin,
                   time_limit=settings.time_limit, initial_time_limit=settings.initial_time_limit,
                   estimate_gains=settings.estimate_gains, tolerance=tolerance,
                   hold_at_goal=hold_at_goal, seed=seed, work_limit=settings.work_limit)

    @property
    def heading(self) -> float | None:
        """The field's heading at the last step (None while free)."""
        return self._replanner.heading

    def _due(self, t: float) -> bool:
        if self._start is None:
            return True
        row, _ = _row_at(self._table, t - self._start)
        if row is not None and self._table.turn_rates[row] != 0 and not self._table.speeds[row].any():
            return False  # nobody moves while the field turns: measure once it has arrived
        span = self.settings.period if not len(self._table) else min(self.settings.period,
                                                                       self._table.total_time)
        return t >= self._start + span - 1e-9 * max(1.0, self.settings.period)

    def _heading_at(self, tau: float) -> float | None:
        row, into = _row_at(self._table, tau)
        if row is None:
            return float(self._table.end_headings[-1]) if len(self._table) else self.heading
        return float(self._table.headings[row] + self._table.turn_rates[row] * into)

    def _catch_up(self, t: float) -> None:
        """Account for the table run since the last replan: the chain
        advances by its straight rows, the field stands where it turned to."""
        elapsed = t - self._start
        if self._gains is not None:
            self._gains.commanded(self._table, elapsed)
        followed = self._replanner.field_table
        if self._replanner.stopped:
            pass
        elif followed is not None:  # the same rows as the table run, at their own pace
            self._replanner.field_table = _rest_of(followed, _planned_time(followed, self._table,
                                                                           elapsed))
        else:
            self._replanner.chain = _advance(self._replanner.chain,
                                             _moving_time(self._table, elapsed) * self._pace)
        if len(self._table):
            self._replanner.heading = self._heading_at(elapsed)

    def _hold(self, t: float) -> None:
        """Stand still from ``t`` (the plan is kept, to be shifted when a
        later measurement is off the goals again)."""
        if self._start is not None:
            self._catch_up(t)
        self._replanner.stopped = True
        self._table, self._start = Controls([], [], np.zeros((0, self.scenario.n_robots))), float(t)

    def _replan(self, t: float, measured: np.ndarray) -> Replan:
        if self._start is not None:
            self._catch_up(t)
        if self._gains is not None:
            self._gains.update(measured)
        record = self._replanner(t, measured)
        table, self._pace = self._replanner.applied(), 1.0
        if self._gains is not None:
            table, self._pace = self._gains.compensated(table)
        if self._rate is not None and len(table) and self._replanner.field_table is None:
            table = stop_and_turn(table, self._rate, self.heading)
        self._table, self._start = table, float(t)
        record = Replan(record.time, record.outcome, record.planning_time_s, record.margin,
                        float(table.total_time), record.message)
        self.replans.append(record)
        return record

    def step(self, t, positions) -> Command:
        """The command at time ``t`` (seconds, never decreasing) given the
        robots' measured ``positions`` (n, 2), replanning first when due."""
        if isinstance(t, bool) or not isinstance(t, (int, float, np.floating)) or not math.isfinite(t):
            raise InputError(f"t: expected a finite number of seconds, got {t!r}")
        if t < self._last:
            raise InputError(f"t: {t!r} is before the previous step's {self._last!r}")
        measured = real_array(positions, "positions")
        n = self.scenario.n_robots
        if measured.shape != (n, 2) or not np.all(np.isfinite(measured)):
            raise InputError(f"positions: expected {n} finite (x, y) pairs, got shape "
                             f"{measured.shape}")
        self._last = float(t)
        arrived = bool(np.max(np.hypot(*(measured - self._replanner.goals).T), initial=0.0)
                       <= self.tolerance)
        record = None
        if self._due(float(t)):
            if arrived and self.hold_at_goal:
                self._hold(float(t))
            else:
                record = self._replan(float(t), measured)
        row, into = _row_at(self._table, float(t) - self._start)
        if row is None:
            heading, rate, speeds = self._heading_at(math.inf), 0.0, np.zeros(n)
        else:
            heading = float(self._table.headings[row] + self._table.turn_rates[row] * into)
            rate, speeds = float(self._table.turn_rates[row]), self._table.speeds[row].copy()
        return Command(float(t), heading, rate, _ro(speeds), self._table, self._start, record, arrived)


def _rest_of(table: Controls, offset: float) -> Controls:
    """``table`` from ``offset`` seconds in (a row cut there turns on from
    where it stood)."""
    row, into = _row_at(table, offset)
    if row is None:
        return Controls([], [], np.zeros((0, table.speeds.shape[1])))
    h = table.headings[row:].copy()
    d = table.durations[row:].copy()
    h[0] += table.turn_rates[row] * into
    d[0] -= into
    return Controls(h, d, table.speeds[row:], table.turn_rates[row:])


def _check_bounded(settings: ReplanSettings, scenario: Scenario, q0: float, dt: float) -> None:
    """Refuse settings whose run would not end: a period shorter than a
    sample (replans without motion between them), more than ``MAX_REPLANS``
    periods in 3 Q(x(0)), or measurements noisier than the scene is large
    (they say nothing, and the horizon grows with the plans made from them)."""
    period = settings.period
    if period < dt:
        raise InputError(f"period: {period:g} s is shorter than dt ({dt:g} s); a replan needs at least "
                         f"one sample")
    if 3.0 * q0 / period > MAX_REPLANS:
        raise InputError(f"period: {period:g} s would replan {3.0 * q0 / period:.3g} times over "
                         f"{3.0 * q0:.6g} s (at most {MAX_REPLANS}); use period >= "
                         f"{3.0 * q0 / MAX_REPLANS:.3g}")
    extent = scenario.frame.length
    if settings.measurement_noise > extent:
        raise InputError(f"measurement_noise: {settings.measurement_noise:g} is more than the scene's "
                         f"extent ({extent:.6g}): measurements would say nothing of the positions")


def run_replan(scenario: Scenario, settings: ReplanSettings | None, *, x0, q0, dt, tol, noise,
               safety, rng: np.random.Generator, seed: int):
    """The replan policy's run for :func:`planner.closedloop.feedback.simulate` (which
    validates the common settings and owns the disturbance and the contact
    records): a :class:`Controller` measured every period through a camera
    with ``measurement_noise``. Returns the runner tuple of the other
    policies (times, offsets, headings, speeds, switches, first contact) and
    the extra result fields."""
    settings = ReplanSettings() if settings is None else settings
    # the run itself ends on the true positions' arrival
    controller = Controller.from_settings(scenario, settings, tolerance=tol, hold_at_goal=False,
                                          seed=seed)
    _check_bounded(settings, scenario, q0, dt)
    goals = np.asarray(scenario.goals, dtype=float).reshape(-1, 2)
    n = len(goals)
    measure_rng = rng.spawn(1)[0]  # after the disturbance's streams: same gains as other policies
    x = np.asarray(x0, dtype=float) + goals  # true positions
    log = _Log(x, goals)
    safety.add(0.0, 0.0, x, x)
    t, horizon = 0.0, math.inf

    def arrived(p):
        return np.max(np.hypot(*(p - goals).T), initial=0.0) <= tol

    while not arrived(x) and t < horizon - 1e-12:
        measured = x + settings.measurement_noise * measure_rng.standard_normal((n, 2))
        cmd = controller.step(t, measured)
        if len(controller.replans) == 1:
            horizon = 3.0 * max(q0, controller.replans[0].cost)
        table = _rest_of(cmd.plan, t - cmd.plan_start)
        # Until the next period, or the plan's end if sooner (at least a sample).
        span = settings.period if not len(table) else min(settings.period, max(table.total_time, dt))
        x, applied = _run_period(table, min(span, horizon - t), t, x, dt=dt, noise=noise,
                                 safety=safety, log=log, arrived=arrived)
        t += applied
    replans = controller.replans
    extra = {"plan_cost": replans[0].cost if replans else 0.0, "replans": tuple(replans),
             "settings": asdict(settings)}
    return (np.array(log.times), np.array(log.xs).reshape(-1, n, 2), np.array(log.headings),
            log.speeds, log.switches, safety.first), extra
