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
4. otherwise solves the planning scene from the measurement within
   ``time_limit`` seconds: an optimal plan (:func:`planner.solve` with
   ``optimal_only``) with the margin, then with half of it;
5. if there is none: continues the current plan unchanged when the
   certificate still finds it collision-free from the measurement
   (``continue``; with the margin or half of it: the next replan corrects
   the goal error), else searches a waypoint detour with the rest of the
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
"""

from __future__ import annotations

import math
import statistics
import time
from dataclasses import asdict, dataclass

import numpy as np
import shapely

from .._enum import Choice
from ..certificate import certify
from ..errors import InputError
from .feedback import _check_nonneg, _check_positive
from ..control.plan import Controls, Piece, Plan
from ..problem.scenario import DiskObstacle, PolygonObstacle, Scenario, Workspace
from ..control.steps import StepPlan, optimal_steps

__all__ = ["ReplanSettings", "Outcome", "Replan", "replanning_summary", "run_replan"]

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


def _controls(chain: list[_Leg], n: int) -> Controls:
    tables = [Controls.from_schedule(leg.steps, leg.pieces) for leg in chain if leg.pieces]
    return Controls.concatenate(tables) if tables else Controls([], [], np.zeros((0, n)))


def _advance(chain: list[_Leg], span: float) -> list[_Leg]:
    """The chain after ``span`` seconds of it have run (in the model)."""
    out = []
    for leg in chain:
        pieces = []
        for p in leg.pieces:
            if span >= p.duration:
                span -= p.duration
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


def _shifted(chain: list[_Leg], measured: np.ndarray, goals: np.ndarray,
             max_speeds=None) -> list[_Leg]:
    """The rest of ``chain`` run from ``measured``: the current leg re-solved
    for the measured offsets (robots' top speeds ``max_speeds``, default 1), its schedule
    order kept (see the module notes)."""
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
    pieces = [Piece(k, float(new.durations[k])) for k in range(new.eta) if k not in used]
    for p in leg.pieces:
        k = match.get(p.step)
        if k is not None:
            pieces.append(Piece(k, p.duration * float(new.durations[k]) / remaining[p.step]))
    pieces = [p for p in pieces if p.duration > 0]
    return [_Leg(leg.goal, new, pieces)] + chain[1:]


# --- the planning scene ---------------------------------------------------

def _inflated(scenario: Scenario, starts: np.ndarray, goals: np.ndarray, margin: float) -> Scenario:
    """``scenario`` from ``starts`` to ``goals`` with robots and obstacles grown
    by margin / 2 and walls moved in by margin / 2 (polygons: a mitred
    buffer, which contains the exact Minkowski sum)."""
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
    return Scenario.from_arrays(starts, goals, np.asarray(scenario.radii) + h, obstacles, ws,
                                name=scenario.name, planner=scenario.planner,
                                max_speeds=scenario.max_speeds)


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
        self.goal_clearance = checker.sweep(0.0, 0.0, self.goals, self.goals)[1]
        self.seed = seed
        self.chain: list[_Leg] = []
        self.count = 0
        self.stopped = False

    def margin_for(self, measured: np.ndarray) -> float:
        here = self.checker.sweep(0.0, 0.0, measured, measured)[1]
        return max(0.0, min(self.settings.margin, SHRINK * here, SHRINK * self.goal_clearance))

    def __call__(self, now: float, measured: np.ndarray) -> Replan:
        t0 = time.perf_counter()
        self.stopped = False
        first = self.count == 0
        self.count += 1
        limit = self.settings.time_limit
        if first:
            limit = self.settings.initial_time_limit or self.scenario.planner.time_limit
        margin = self.margin_for(measured)
        why = ""
        from ..solve import solve  # solve imports the search stack; keep this module light

        if not first:
            shifted = _shifted(self.chain, measured, self.goals, self.scenario.max_speeds)
            table = _controls(shifted, self.n)
            ends = measured + table.displacement()
            miss = float(np.max(np.hypot(*(ends - self.goals).T), initial=0.0))
            for share in MARGIN_SHARES:
                scene = _inflated(self.scenario, measured, ends, share * margin)
                cert = certify(scene, table, tol=CERT_TOL)
                if cert.ok and miss <= GOAL_SLACK * self.tolerance:
                    return self._apply(now, t0, Outcome.WARM, share * margin, shifted,
                                       "the current plan, shifted to the measurement, is certified")
            why = (f"shifted plan rejected: {cert.violations[0]}" if not cert.ok else
                   f"shifted plan rejected: it ends {miss:.3g} from the goals")
        deadline = t0 + limit
        # An optimal plan with the margin, then half of it; failing that, the
        # current plan if it can go on; only then a (slower) waypoint detour.
        tries = [(share * margin, True) for share in MARGIN_SHARES] + [(margin, False)]
        for k, (m, optimal_only) in enumerate(tries):
            left = deadline - time.perf_counter()
            if not optimal_only or left <= 0:  # tried once: the loop ends after it either way
                resumed = self._resume(now, t0, measured, margin, why)
                if resumed is not None:
                    return resumed
            if left <= 0:
                why = _join(why, f"no time left to search ({limit:.3g} s)")
                break
            plan = solve(_inflated(self.scenario, measured, self.goals, m),
                         time_limit=left / (len(tries) - k) if optimal_only else left,
                         seed=self.seed + self.count - 1, optimal_only=optimal_only)
            if plan.success:
                return self._apply(now, t0, Outcome.PLANNED if first else Outcome.SOLVED, m,
                                   _chain_of(plan), _join(why, f"{plan.status.value}: {plan.message}"))
        else:
            why = _join(why, f"no plan in {limit:.3g} s: {plan.message}")
        # Nothing runs this period; the plan stays, to be shifted again next time.
        self.stopped = True
        return self._apply(now, t0, Outcome.STOP, margin, self.chain,
                           _join(why, "stopped for one period"))

    def _resume(self, now, t0, measured, margin, why) -> Replan | None:
        """The current plan, unchanged, if it is still collision-free from the
        measurement with the margin or half of it (it then ends off the goals
        by the drift, which the next replan corrects)."""
        if not self.chain:
            return None
        current = _controls(self.chain, self.n)
        ends = measured + current.displacement()
        for share in MARGIN_SHARES:
            if certify(_inflated(self.scenario, measured, ends, share * margin), current,
                       tol=CERT_TOL).ok:
                return self._apply(now, t0, Outcome.CONTINUE, share * margin, self.chain,
                                   _join(why, "no optimal plan; the current plan is still "
                                              "collision-free, continued"))
        return None

    def applied(self) -> Controls:
        """The table to run until the next replan (empty after a stop)."""
        return Controls([], [], np.zeros((0, self.n))) if self.stopped else _controls(self.chain, self.n)

    def _apply(self, now, t0, outcome, margin, chain, message) -> Replan:
        self.chain = chain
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
        return Controls(table.headings, table.durations / pace, table.speeds * (pace / g)), pace

    def commanded(self, table: Controls, applied: float) -> None:
        """Record the displacement ``table`` commands over its first ``applied`` seconds."""
        ends = np.cumsum(table.durations)
        used = np.clip(np.minimum(ends, applied) - (ends - table.durations), 0.0, None)
        dirs = np.stack([np.cos(table.headings), np.sin(table.headings)], axis=1)
        self.sent = (table.speeds * used[:, None]).T @ dirs if len(table) else np.zeros_like(self.sent)


class _Log:
    """The sampled trajectory of a run, as the simulator reports it."""

    def __init__(self, x: np.ndarray, goals: np.ndarray):
        self.goals = goals
        self.times, self.xs, self.headings, self.speeds = [0.0], [x - goals], [], []
        self.switches, self.last_heading = 0, None

    def sample(self, t: float, x: np.ndarray, heading: float | None, speeds: np.ndarray) -> None:
        if heading is not None:  # moving: a new heading beyond a replan's nudge is a switch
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
    arrival; returns the true positions and the time applied."""
    keep = table.durations > 0
    rows_h, rows_v = table.headings[keep], table.speeds[keep]
    ends = np.cumsum(table.durations[keep])
    n = len(x)
    tau = 0.0
    while tau < span - 1e-12 and not arrived(x):
        row = int(np.searchsorted(ends, tau, side="right"))
        moving = row < len(ends)
        tau1 = min(span, tau + dt, float(ends[row]) if moving else math.inf)
        e_heading, jitter = noise.step()
        if moving:
            h, v = float(rows_h[row]), rows_v[row]
            velocity = noise.gains[:, None] * v[:, None] * np.array(
                [math.cos(h + e_heading), math.sin(h + e_heading)]) + jitter
        else:  # stopped (field off): nothing moves
            h, v, velocity = None, np.zeros(n), np.zeros((n, 2))
        x_next = x + (tau1 - tau) * velocity
        safety.add(t + tau, tau1 - tau, x, x_next)
        x, tau = x_next, tau1
        log.sample(t + tau, x, h, v)
    return x, tau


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
    records). Returns the runner tuple of the other policies (times, offsets,
    headings, speeds, switches, first contact) and the extra result fields."""
    settings = ReplanSettings() if settings is None else settings
    if not isinstance(settings, ReplanSettings):
        raise InputError(f"replan: expected a ReplanSettings, got {type(settings).__name__}")
    if scenario.field is not None:
        # Its plans carry rotation rows that the shifted schedules do not model.
        raise InputError("field: the replan policy does not support a bounded field turn rate "
                         "yet; use --policy feedback or open-loop")
    _check_bounded(settings, scenario, q0, dt)
    goals = np.asarray(scenario.goals, dtype=float).reshape(-1, 2)
    n = len(goals)
    measure_rng = rng.spawn(1)[0]  # after the disturbance's streams: same gains as other policies
    replanner = _Replanner(scenario, settings, safety.checker, seed, tol)
    x = np.asarray(x0, dtype=float) + goals  # true positions
    log = _Log(x, goals)
    safety.add(0.0, 0.0, x, x)
    replans: list[Replan] = []
    t, horizon = 0.0, math.inf

    def arrived(p):
        return np.max(np.hypot(*(p - goals).T), initial=0.0) <= tol

    gains = _GainEstimate(n, settings.period, scenario.max_speeds) if settings.estimate_gains else None
    while not arrived(x) and t < horizon - 1e-12:
        measured = x + settings.measurement_noise * measure_rng.standard_normal((n, 2))
        if gains is not None:
            gains.update(measured)
        replans.append(replanner(t, measured))
        if len(replans) == 1:
            horizon = 3.0 * max(q0, replans[0].cost)
        table, pace = replanner.applied(), 1.0
        if gains is not None:
            table, pace = gains.compensated(table)
        # Until the next period, or the plan's end if sooner (at least a sample).
        span = settings.period if not len(table) else min(settings.period, max(table.total_time, dt))
        x, applied = _run_period(table, min(span, horizon - t), t, x, dt=dt, noise=noise,
                                 safety=safety, log=log, arrived=arrived)
        if gains is not None:
            gains.commanded(table, applied)
        if not replanner.stopped:
            replanner.chain = _advance(replanner.chain, applied * pace)
        t += applied
    extra = {"plan_cost": replans[0].cost if replans else 0.0, "replans": tuple(replans),
             "settings": asdict(settings)}
    return (np.array(log.times), np.array(log.xs).reshape(-1, n, 2), np.array(log.headings),
            log.speeds, log.switches, safety.first), extra
