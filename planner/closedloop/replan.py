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
each gain from the measurements (``controller._GainEstimate``) and runs the plan at
the pace of each row's slowest robot, each robot commanded in proportion, so the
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
time limit; only later replans must fit in the period. Until a first plan is
found (a loaded machine may miss it in its time limit) the robots stand
still, and every replan tries the first plan again, with the same limit:
nothing moves, so nothing needs to fit in a period yet. Planning is modelled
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

Near the goals, what a measurement leaves to correct is a few millimetres,
often across the field's heading: the optimal steps for it would turn the
field by up to pi / 2 (0.79 s at 2 rad/s) each time. Under a turning
field, the pieces at the end of a shifted plan that each need a turn for
such a correction (:data:`TRIM_SLACK`) are dropped and, once the plan ends
by the next replan (:data:`ARRIVE_SHARE`), replaced by a small turn and a
short row (:func:`planner.control.turning.side_step`) when that is faster,
rotation included; the same when a followed move-while-turning table can no
longer be corrected along its last heading. An old step whose re-solved
heading moved by more than :data:`planner.closedloop.chain.MATCH_ANGLE` is a
residual, not kept in its place at the head of the plan.

When a plan comes back from the turning stage moving while turning
(:func:`planner.control.turning.plan_for_field`: robots travel arcs while the
field turns), the controller follows that table itself, not its
stop-and-turn version, so the loop runs as fast as the plan it was given: at
each replan the rest of the table is corrected to the measurement
(:func:`planner.control.turning.retarget`: speeds, straight rows stretched
as little as needed; else the least-time table with its rotations, or a
small turn at its end, the cheaper) and certified with the margin, or half
of it. When that correction costs more than the rest of the table by
:data:`WARM_CHECK`, or fails, the straight shift from the measurement is
made too and the cheaper of the two under the cost model
(:class:`planner.control.cost.CostModel`, from the field's heading now) is
applied; failing both, the policy falls back as above (a new plan,
continue, stop). The gain compensation
(:meth:`planner.closedloop.controller._GainEstimate.compensated`) runs each
row at its own slowest robot's pace, rows that turn the field too, so a
slow robot at top speed does not fall behind while the field turns.

:class:`planner.closedloop.controller.Controller` is the policy as a lab
calls it: ``step(t, positions)`` with the camera's positions returns the
``Command`` to send (field heading, turn rate, per-robot speeds, the table it
follows and why it replanned). ``simulate(..., policy="replan")``
(:func:`planner.closedloop.controller.run_replan`) drives the same
controller. This module holds the settings, the records and what one replan
decides (:class:`_Replanner`); :mod:`planner.closedloop.chain` the plan being
executed and the planning scene.
"""

from __future__ import annotations

import math
import statistics
import time
from dataclasses import asdict, dataclass

import numpy as np

from .._enum import Choice
from ..certificate import certify
from ..errors import InputError
from ..pipeline import solve
from .chain import (_chain_of, _controls, _grown, _inflated, _Leg, _moves_while_turning, _shifted,
                    _trim_tail, _waypoint_error)
from .contact import check_nonneg as _check_nonneg, check_positive as _check_positive
from ..control.cost import CostModel
from ..control.plan import Controls
from ..control.turning import retarget, side_step, stop_and_turn
from ..problem.scenario import FieldSettings, Scenario, check_work_limit

__all__ = ["ReplanSettings", "Outcome", "Replan", "replanning_summary"]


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

#: A robot that the rest of its leg does not move, standing within this
#: share of the arrival tolerance of the leg's goal, is left there by the
#: shift (:func:`planner.closedloop.chain._shifted`): correcting a few
#: millimetres with the leg's steps would send it along all of them and back.
#: The shifted plan may end this far from the goals for such robots.
PARK_SLACK = 0.5

#: A followed move-while-turning table, corrected to the measurement, may
#: end this share of the arrival tolerance from the goals: past its last
#: rotation its straight rows cannot correct an error across their
#: headings, and turning back for a few millimetres would cost a rotation.
#: It is certified up to where it ends; the next replan corrects the rest.
FOLLOW_SLACK = 0.9

#: With a turning field, the pieces at the end of a shifted plan that each
#: need a turn for a correction of at most this share of the arrival
#: tolerance (per robot, in all) are left out
#: (:func:`planner.closedloop.chain._trim_tail`): a few millimetres at a
#: heading far from the field's cost a rotation of up to pi / 2 each time
#: the measurement re-makes them. The plan may end this far from the goals.
TRIM_SLACK = 5.0

#: A shifted plan's last turns for millimetres are kept when, without
#: them, every robot would end within this share of the arrival tolerance
#: (it then most likely arrives on the way, and never pays them).
ARRIVE_SHARE = 0.5

#: Seconds by which the followed move-while-turning table, corrected to the
#: measurement, may cost more than its rest before the shifted plan is
#: also made and the cheaper of the two applied (each costs a certificate).
WARM_CHECK = 0.02

#: The record's message when the followed table is corrected and applied.
FOLLOWED = "the move-while-turning plan, corrected to the measurement, is certified"

#: Default share of the period a replan may spend planning.
TIME_SHARE = 0.5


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
        row by row at the pace of the slowest robot, so that every robot keeps to the
        certified paths (default True).

    Examples
    --------
    >>> s = ReplanSettings(period=0.1)
    >>> s.margin, s.time_limit
    (0.05, 0.05)
    >>> ReplanSettings(period=0)
    Traceback (most recent call last):
    ...
    planner.errors.InputError: period: must be a finite number > 0, got int 0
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
        self.planned = False  # a first plan has been found (until then nothing moves)
        self.stopped = False
        self.heading: float | None = None  # the field's, set by the Controller before each call
        #: the move-while-turning table followed (its rest), when the plan is one
        self.field_table: Controls | None = None
        #: the least margin the chain's legs after the first were certified with
        self.tail_margin = -math.inf
        self._grown: dict[float, tuple] = {}  # margin -> grown obstacles and walls
        self.turning = scenario.field is not None and scenario.field.turning
        #: the field's rate when it turns (None: no field, or headings jump)
        self.rate: float | None = (scenario.field.max_turn_rate if scenario.field is not None
                                   and scenario.field.turning else None)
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
        accepted them with ``tail_margin``; the first leg may end off its
        waypoint by some error e (drift, a parked robot's residual), which
        translates the tail by up to e per robot and takes at most 2 e of any
        clearance: enough when ``tail_margin`` >= ``margin`` + 2 e."""
        head = (len(chain) > 1
                and self.tail_margin >= margin + 2.0 * _waypoint_error(chain, measured, self.n))
        table = _controls(chain[:1] if head else chain, self.n)
        ends = measured + table.displacement()
        return certify(self.scene(measured, ends, margin), table, tol=CERT_TOL), head

    def planning_field(self) -> FieldSettings | None:
        """The field new plans are solved with: from the heading it has now."""
        f = self.scenario.field
        if f is None or not f.turning:
            return f
        return FieldSettings(f.max_turn_rate, self.heading, f.switch_cost)

    def time_limit(self, first: bool) -> float:
        """Seconds this replan may take: the first plan's limit, else the
        period's share (:class:`ReplanSettings` has filled it in)."""
        limit = None if first else self.settings.time_limit
        return self.settings.initial_time_limit or self.scenario.planner.time_limit if limit is None else limit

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
        first = not self.planned
        self.count += 1
        limit = self.time_limit(first)
        margin = self.margin_for(measured)
        why = ""
        if not first and self.field_table is not None:
            followed, why = self._follow_or_warm(now, t0, measured, margin)
            if followed is not None:
                return followed
        elif not first:
            warm, why = self._warm(now, t0, measured, margin, why)
            if warm is not None:
                return warm
        if not first:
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
                mwt = plan.controls if _moves_while_turning(plan.controls) else None
                return self._apply(now, t0, Outcome.PLANNED if first else Outcome.SOLVED, m,
                                   [] if mwt is not None else _chain_of(plan),
                                   _join(why, f"{plan.status.value}: {plan.message}"), mwt)
        else:
            why = _join(why, f"no plan in {limit:.3g} s: {plan.message}" if work is None
                        else f"no plan in {work} units of work: {plan.message}")
        # Nothing runs this period; the plan stays, to be shifted again next time.
        self.stopped = True
        return self._apply(now, t0, Outcome.STOP, margin, self.chain,
                           _join(why, "stopped for one period"), self.field_table)

    def _warm(self, now, t0, measured, margin, why) -> tuple[Replan | None, str]:
        """The current plan shifted to the measurement (:func:`_shifted`), if
        it ends on the goals (robots the first leg leaves parked: within
        ``PARK_SLACK``, the others within ``GOAL_SLACK`` of the tolerance) and
        the certificate accepts it with the margin or half of it; else None
        and why not."""
        shifted = _shifted(self.chain, measured, self.goals, self.scenario.max_speeds,
                           self.heading, self.turning, PARK_SLACK * self.tolerance)
        parked = ~np.any(_controls(shifted[:1], self.n).speeds != 0, axis=0)
        slack = np.where(parked, PARK_SLACK, GOAL_SLACK) * self.tolerance
        if self.turning:
            sidestep = self._side_stepped(now, t0, measured, margin, shifted)
            if sidestep is not None:
                return sidestep, why
        ends = measured + _controls(shifted, self.n).displacement()
        miss = np.hypot(*(ends - self.goals).T)
        if np.any(miss > slack):
            return None, _join(why, f"shifted plan rejected: it ends {float(miss.max()):.3g} from "
                                    f"the goals")
        share, cert = self._chain_share(measured, shifted, margin)
        if share is not None:
            return self._apply(now, t0, Outcome.WARM, share, shifted,
                               "the current plan, shifted to the measurement, is certified"), why
        return None, _join(why, f"shifted plan rejected: {cert.violations[0]}")

    def _last_period(self, table: Controls) -> bool:
        """Whether ``table`` ends by the next replan: what is left to correct
        after it is then known (the robots may still pass within the
        tolerance on the way, which a turn at the end would then not pay)."""
        return table.total_time <= self.settings.period * (1.0 + 1e-9)

    def _side_stepped(self, now, t0, measured, margin, shifted) -> Replan | None:
        """``shifted`` without the last turns it makes for a few millimetres
        (:func:`_trim_tail`), those corrected by a small turn at its end
        (:func:`side_step`), followed as a table when the cost model ranks
        it above the shifted plan's stop-and-turn table (what the field
        pays, rotation and switches included) and certified."""
        trimmed = _trim_tail(shifted, self.heading, TRIM_SLACK * self.tolerance)
        rate = self.rate
        if trimmed is shifted or self.heading is None or rate is None:
            return None
        rest = stop_and_turn(_controls(trimmed, self.n), rate, self.heading)
        if not len(rest):  # the turn starts from the field's heading
            rest = Controls([self.heading], [0.0], np.zeros((1, self.n)))
        miss = np.hypot(*(measured + rest.displacement() - self.goals).T)
        if not self._last_period(rest) or np.all(miss <= ARRIVE_SHARE * self.tolerance):
            return None  # not yet known whether the turns will be needed
        full = stop_and_turn(_controls(shifted, self.n), rate, self.heading)
        table = side_step(rest, self.goals - measured, self.scenario.max_speeds, rate,
                          GOAL_SLACK * self.tolerance)
        if table is None or self._model().cost(table) >= self._model().cost(full):
            return None
        return self._follow_table(now, t0, measured, margin, table,
                                  "the current plan, shifted to the measurement, its last turns "
                                  "for millimetres replaced by a small one, is certified")

    def _model(self) -> CostModel:
        """What the field pays from where it stands now (the stages' model)."""
        f = self.scenario.field
        return CostModel() if f is None else CostModel(self.rate, self.heading, float(f.switch_cost))

    def _follow_or_warm(self, now, t0, measured, margin) -> tuple[Replan | None, str]:
        """The followed move-while-turning table corrected to the measurement
        (:meth:`_follow`) or, when that costs more than the rest of the table
        by :data:`WARM_CHECK` or is rejected, also the shifted plan
        (:meth:`_warm`): the one the cost model ranks first."""
        assert self.field_table is not None
        rest = self._model().cost(self.field_table)
        follow = self._follow(measured, margin, rest + WARM_CHECK)
        if follow is not None and follow[2] <= rest + WARM_CHECK:
            return self._apply(now, t0, Outcome.WARM, follow[1], [], FOLLOWED, follow[0]), ""
        held = self.chain, self.field_table, self.tail_margin
        why = "" if follow is not None else ("the move-while-turning plan, corrected to the "
                                             "measurement, was rejected")
        warm, why = self._warm(now, t0, measured, margin, why)
        if follow is not None and (warm is None or self._model().cost(self.applied()) > follow[2]):
            self.chain, self.field_table, self.tail_margin = held
            return self._apply(now, t0, Outcome.WARM, follow[1], [], FOLLOWED, follow[0]), ""
        return warm, why

    def _follow(self, measured, margin, enough: float) -> tuple[Controls, float, float] | None:
        """The rest of the move-while-turning table corrected to end on the
        goals from ``measured`` (its rows stretched; failing that, the
        least-time table with its rotations and, unless that costs at most
        ``enough``, a small turn at its end: the cheaper), with the margin
        share the certificate accepts it with and its cost; None if there
        is none."""
        followed = self.field_table
        assert followed is not None  # called while a move-while-turning table is followed
        target, b = self.goals - measured, self.scenario.max_speeds
        slack = FOLLOW_SLACK * self.tolerance
        model = self._model()
        tables = [retarget(followed, target, b, slack, lp=False)]
        if tables[0] is None:
            tables = [retarget(followed, target, b, slack)]
            if self.rate is not None and (tables[0] is None or model.cost(tables[0]) > enough):
                # an error across the last heading: a small turn
                tables.append(side_step(followed, target, b, self.rate, slack))
        for table in sorted((t for t in tables if t is not None), key=model.cost):
            share = self._certified_share(measured, margin, table)
            if share is not None:
                return table, share, model.cost(table)
        return None

    def _chain_share(self, measured, chain: list[_Leg], margin):
        """The first share of the margin (:data:`MARGIN_SHARES`) with which
        :meth:`certify_chain` accepts ``chain`` from ``measured``, or None,
        and the last certificate; a check of the whole chain records its
        margin as ``tail_margin``."""
        for share in MARGIN_SHARES:
            cert, head = self.certify_chain(measured, chain, share * margin)
            if cert.ok:
                if not head:
                    self.tail_margin = share * margin
                return share * margin, cert
        return None, cert

    def _certified_share(self, measured, margin, table: Controls) -> float | None:
        """The first share of the margin (:data:`MARGIN_SHARES`) with which
        the certificate accepts ``table`` run from ``measured``, or None."""
        ends = measured + table.displacement()
        for share in MARGIN_SHARES:
            if certify(self.scene(measured, ends, share * margin), table, tol=CERT_TOL).ok:
                return share * margin
        return None

    def _follow_table(self, now, t0, measured, margin, table: Controls, message: str) -> Replan | None:
        """Apply ``table``, to be followed as it is, if the certificate accepts
        it from ``measured`` with the margin or half of it."""
        share = self._certified_share(measured, margin, table)
        return None if share is None else self._apply(now, t0, Outcome.WARM, share, [], message, table)

    def _resume(self, now, t0, measured, margin, why) -> Replan | None:
        """The current plan, unchanged, if it is still collision-free from the
        measurement with the margin or half of it (it then ends off the goals
        by the drift, which the next replan corrects)."""
        if self.resume_failed or (not self.chain and self.field_table is None):
            return None
        share = (self._certified_share(measured, margin, self.field_table) if self.field_table is not None
                 else self._chain_share(measured, self.chain, margin)[0])
        if share is None:
            return None
        return self._apply(now, t0, Outcome.CONTINUE, share, self.chain,
                           _join(why, "the current plan is still collision-free, continued"),
                           self.field_table)

    def applied(self) -> Controls:
        """The table to run until the next replan (empty after a stop): the
        move-while-turning table when one is followed (its rotations are
        rows), else the chain's instant-jump table."""
        if self.stopped:
            return Controls([], [], np.zeros((0, self.n)))
        return self.field_table if self.field_table is not None else _controls(self.chain, self.n)

    def _apply(self, now, t0, outcome, margin, chain, message, table=None) -> Replan:
        self.chain, self.field_table = chain, table
        self.planned = self.planned or outcome is Outcome.PLANNED
        cost = self.applied().total_time
        return Replan(float(now), outcome, time.perf_counter() - t0, float(margin), float(cost), message)
