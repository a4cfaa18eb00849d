"""The replan policy run: :class:`Controller` (what a lab calls, step by
step: measurements in, commands out) and :func:`run_replan`, the simulated
run :func:`planner.closedloop.feedback.simulate` makes of it. What one
replan decides is :mod:`planner.closedloop.replan`'s; this module keeps the
clock, the table in hand, the field's heading and the gain estimate.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .._arrays import read_only as _ro, real_array
from .._checks import check_real
from ..errors import InputError
from .chain import _advance, _heading_gap
from .contact import ContactChecker, check_positive as _check_positive
from ..control.plan import Controls, heading_integral
from ..control.turning import stop_and_turn
from ..problem.scenario import Scenario, check_seed
from .replan import Outcome, Replan, ReplanSettings, _Replanner

__all__ = ["Command", "Controller", "run_replan"]

#: Weight of the gain estimate's prior (gain 1), in periods of full-speed
#: travel, and the range an estimate is clipped to.
GAIN_PRIOR = 0.5
GAIN_RANGE = (0.5, 2.0)

#: Most periods one run may take (over 3 Q(x(0))): each replan costs some
#: milliseconds whatever its time limit, so a tiny period would never end.
MAX_REPLANS = 10_000

#: A heading change (radians) above which the run counts a switch: a replan
#: re-solves the steps for the measurement, which nudges every heading a
#: little; those nudges are not switches.
SWITCH_ANGLE = 1e-2


# --- the run --------------------------------------------------------------

class _GainEstimate:
    """Each robot's speed gain, estimated from what it was told and what it
    did: the least-squares ratio of measured to commanded displacement over
    all periods so far, pulled towards 1 by a prior worth ``GAIN_PRIOR``
    periods of full-speed travel (so robots that barely moved keep gain 1).

    :meth:`compensated` runs each row of a plan at the pace of its slowest
    estimated robot: robot i is commanded ``v_i * pace / g_i`` (never above
    its top speed b_i in magnitude) and the row lasts ``duration / pace``.
    Robots then follow the planned paths, whose clearance the certificate
    has checked, instead of drifting off them at their own gains; a row
    that turns the field turns it more slowly when its slowest robot could
    not keep up at the planned rate.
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

    def compensated(self, table: Controls) -> Controls:
        """``table`` run row by row at the pace its slowest estimated robot
        allows: in row r, robot i is commanded ``v_ri * p_r / g_i`` and the
        row lasts ``T_r / p_r``, with p_r the largest pace that keeps every
        robot of the row within its top speed (at most 1 in a row that
        turns the field, whose rate scales with it: the field turns at most
        as fast as planned). Each row's motion is the planned one, only
        faster or slower, so the robots trace the certified paths, and the
        field the planned headings, whatever their gains."""
        if not len(table):
            return table
        g = self.gains
        v = np.abs(table.speeds)  # (rows, n)
        with np.errstate(divide="ignore"):
            room = np.where(v > 0, g * self.top / np.where(v > 0, v, 1.0), np.inf)
        pace = room.min(axis=1)
        pace = np.where(np.isfinite(pace), pace, 1.0)  # a row nobody moves in keeps its time
        turning = table.turn_rates != 0
        pace = np.where(turning, np.minimum(pace, 1.0), pace)
        speeds = np.clip(table.speeds * (pace[:, None] / g), -self.top, self.top)
        return Controls(table.headings, table.durations / pace, speeds, table.turn_rates * pace)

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
        self.times, self.xs = [0.0], [x - goals]
        self.headings: list[float] = []
        self.speeds: list[np.ndarray] = []
        self.switches = 0
        self.last_heading: float | None = None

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
    call of :meth:`step` replans from the positions given, as :mod:`planner.closedloop.replan`
    describes: the current plan shifted to them and certified, else a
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
        self._rate = None if field is None else field.max_turn_rate  # None: the heading jumps
        self._replanner.heading = None if field is None or self._rate is None else field.initial_heading
        self._gains = (_GainEstimate(scenario.n_robots, self.settings.period, scenario.max_speeds)
                       if self.settings.estimate_gains else None)
        self._table = Controls([], [], np.zeros((0, scenario.n_robots)))
        #: the table as planned (rotation rows included): ``_table`` runs its rows at their paces
        self._planned = self._table
        self._start = 0.0  # time of the last replan (or hold)
        self._running = False  # a replan or a hold has happened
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
        if not self._running:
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
        into = _planned_time(self._planned, self._table, elapsed)  # seconds of the planned rows
        if self._replanner.stopped:
            pass
        elif followed is not None:  # the table planned (its rows run at their own pace)
            self._replanner.field_table = _rest_of(followed, into)
        else:
            self._replanner.chain = _advance(self._replanner.chain, _moving_time(self._planned, into))
        if len(self._table):
            self._replanner.heading = self._heading_at(elapsed)

    def _hold(self, t: float) -> None:
        """Stand still from ``t`` (the plan is kept, to be shifted when a
        later measurement is off the goals again)."""
        if self._running:
            self._catch_up(t)
        self._replanner.stopped = True
        self._running = True
        self._table, self._start = Controls([], [], np.zeros((0, self.scenario.n_robots))), float(t)
        self._planned = self._table

    def _replan(self, t: float, measured: np.ndarray) -> Replan:
        if self._running:
            self._catch_up(t)
        self._running = True
        if self._gains is not None:
            self._gains.update(measured)
        record = self._replanner(t, measured)
        planned = self._replanner.applied()
        if self._rate is not None and len(planned) and self._replanner.field_table is None:
            planned = stop_and_turn(planned, self._rate, self.heading)
        table = planned if self._gains is None else self._gains.compensated(planned)
        self._planned, self._table, self._start = planned, table, float(t)
        record = Replan(record.time, record.outcome, record.planning_time_s, record.margin,
                        float(table.total_time), record.message)
        self.replans.append(record)
        return record

    def step(self, t, positions) -> Command:
        """The command at time ``t`` (seconds, never decreasing) given the
        robots' measured ``positions`` (n, 2), replanning first when due."""
        t = check_real(t, "t", unit="seconds")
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
    # 3 x Q(x(0)) while no plan is found (robots stand still), then 3 x the
    # larger of Q(x(0)) and the first plan's cost from when it was found
    t, horizon, planned = 0.0, 3.0 * q0, False

    def arrived(p):
        return np.max(np.hypot(*(p - goals).T), initial=0.0) <= tol

    while not arrived(x) and t < horizon - 1e-12:
        measured = x + settings.measurement_noise * measure_rng.standard_normal((n, 2))
        cmd = controller.step(t, measured)
        if not planned and cmd.replan is not None and cmd.replan.outcome is Outcome.PLANNED:
            horizon, planned = t + 3.0 * max(q0, cmd.replan.cost), True
        table = _rest_of(cmd.plan, t - cmd.plan_start)
        # Until the next period, or the plan's end if sooner (at least a sample).
        span = settings.period if not len(table) else min(settings.period, max(table.total_time, dt))
        x, applied = _run_period(table, min(span, horizon - t), t, x, dt=dt, noise=noise,
                                 safety=safety, log=log, arrived=arrived)
        t += applied
    replans = controller.replans
    first = next((r.cost for r in replans if r.outcome is Outcome.PLANNED), 0.0)
    extra = {"plan_cost": first, "replans": tuple(replans),
             "settings": asdict(settings)}
    return (np.array(log.times), np.array(log.xs).reshape(-1, n, 2), np.array(log.headings),
            log.speeds, log.switches, safety.first), extra
