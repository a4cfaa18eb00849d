"""Closed loop: the optimal law as state feedback, and an honest simulator.

The paper (Sec. V-1) turns its optimal control into a state-feedback policy:
at each sample take the symmetric hull of {+-x_i} (x_i = position - goal),
steer along its longest edge, and give every robot the speed that the step
of that edge prescribes. The hull and the speeds come from
:func:`planner.optimal_steps` of the *current* offsets, so the open-loop plan
and the feedback law share one piece of code: steering along step j with
speeds ``V[:, j]`` is the law.

Why it is optimal: every step j makes the Hamiltonian vanish (Lemma 6), so
along it Q(x) = perim(conv{+-x_i}) / 4 falls at unit rate: hull robots before
the edge (on the side of a, cut by the line through the origin and the
edge's midpoint p) move with +1, the others with -1, and the two ends of the
edge close at rate 2. Robots inside the hull keep their Lemma-5 coordinates
on their wedge of hull vertices, so they stay inside and arrive with the
rest. Any hull edge would do; the longest one is the paper's choice.

Sampling: the control is held over each sample of length ``dt``. When the
chosen edge needs less than ``dt`` to close (T_j < dt), the speeds are scaled
by T_j / dt so the sample ends exactly where the step ends instead of
overshooting; that is still |v_i| <= 1.

Chattering: once the longest edges have equal length, the longest one flips
every sample. ``hysteresis`` (keep the current edge until another is longer
by the factor 1 + h) and ``min_dwell`` (keep it at least that long) stop it.
Because every edge gives dQ/dt = -1, neither costs time without disturbances.

The simulator integrates each sample exactly (piecewise-constant velocity),
applies the :class:`Disturbance` model, and checks robot-robot, robot-obstacle
and workspace contacts along every straight sample segment, though the policy
itself ignores obstacles.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from dataclasses import asdict, dataclass, field
from typing import Any, Mapping

import numpy as np

from .._arrays import plain as _plain, read_only as _ro
from .._atomic import compact_number_lists, write_all_or_none, write_text_atomically
from .._repr import summary_repr
from .._enum import Choice
from ..errors import InputError
from ..control.plan import Controls, heading_integral
from ..control.cost import fold_angle as _fold, reduced_angle as _reduced
from ..problem.scenario import Scenario
from ..pipeline import solve
from ..control.steps import StepPlan, hull_perimeter_value, optimal_steps
from .contact import (Contact, ContactChecker as _ContactChecker, check_nonneg as _check_nonneg,
                      check_positive as _check_positive)
from .controller import run_replan
from .replan import replanning_summary

__all__ = [
    "Policy",
    "Disturbance",
    "Contact",
    "SimulationResult",
    "feedback_control",
    "simulate",
    "write_simulation",
]

class Policy(Choice):
    """How the simulated controller picks its inputs."""

    FEEDBACK = "feedback"  #: state feedback on the hull of the current offsets
    OPEN_LOOP = "open-loop"  #: replay of the plan's control table
    REPLAN = "replan"  #: periodic re-planning around obstacles (:mod:`planner.closedloop.replan`)


#: Largest speed-gain spread and velocity jitter simulated (length / time):
#: beyond it the disturbed motion says nothing and can leave the float range.
MAX_DISTURBANCE = 1e6

#: Most samples one simulation takes (dt is refused when it would need more).
MAX_SAMPLES = 1_000_000


@dataclass(frozen=True)
class Disturbance:
    """What the simulated robots do differently from the model.

    Attributes
    ----------
    gain_sigma : float
        Standard deviation of each robot's speed gain around 1, drawn once per
        run: actual speed = gain_i x commanded speed (gains are clipped at 0;
        a robot never runs backwards).
    jitter : float
        Standard deviation of an additive velocity error, drawn per robot,
        per axis and per sample (length / time).
    heading_sigma : float
        Standard deviation (radians) of the error of the common heading,
        drawn per sample.

    Examples
    --------
    >>> Disturbance(gain_sigma=0.05).is_zero
    False
    >>> Disturbance().is_zero
    True
    """

    gain_sigma: float = 0.0
    jitter: float = 0.0
    heading_sigma: float = 0.0

    def __post_init__(self):
        for name in ("gain_sigma", "jitter", "heading_sigma"):
            limit = math.inf if name == "heading_sigma" else MAX_DISTURBANCE
            object.__setattr__(self, name, _check_nonneg(f"disturbance.{name}", getattr(self, name), limit))

    @property
    def is_zero(self) -> bool:
        return self.gain_sigma == 0 and self.jitter == 0 and self.heading_sigma == 0


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """One simulated run.

    Attributes
    ----------
    scenario : Scenario
        The problem that was simulated.
    policy : Policy
    times : (k + 1,) array
        Sample times, from 0.
    positions : (k + 1, n, 2) array
        Robot centres at the sample times (world frame).
    headings : (k,) array
        Commanded heading in [0, pi) during each sample (the first row's
        heading during an open-loop sample that spans several rows).
    speeds : (k, n) array
        Commanded speeds, |v_i| <= b_i, during each sample (open loop: the
        time-average over the sample).
    time_to_goal : float or None
        First sample time at which every robot is within ``tolerance`` of its
        goal; None if that did not happen within 3 x ``value_at_start``.
    final_error : float
        Largest distance to goal at the last sample.
    value_at_start : float
        Q(x(0)) = perim(conv{+-x_i(0)}) / 4, the minimum time.
    switches : int
        Heading switches: changes of the selected hull edge (feedback) or of
        the table row's heading (open loop).
    first_collision : Contact or None
    parameters : mapping
        The settings of the run (policy, dt, tolerance, seed, disturbance, ...).
    contacts : int
        Contact events: a pair (robot-robot, robot-obstacle, robot-workspace)
        that overlaps during a sample and did not during the sample before.
    min_clearance : float
        Smallest gap over the run between two robots, a robot and an
        obstacle, or a robot and the walls (true geometry, exact along each
        straight sample; negative on contact, ``inf`` with nothing to meet).
    plan_cost : float
        The time the run is planned to take: the table's duration (open
        loop), the first plan's cost (replan), Q(x(0)) (feedback).
    replans : tuple of planner.closedloop.replan.Replan
        Replan policy only: one record per replanning period.
    """

    scenario: Scenario
    policy: Policy
    times: np.ndarray
    positions: np.ndarray
    headings: np.ndarray
    speeds: np.ndarray
    time_to_goal: float | None
    final_error: float
    value_at_start: float
    switches: int
    first_collision: Contact | None
    parameters: Mapping[str, Any] = field(default_factory=dict)
    contacts: int = 0
    min_clearance: float = math.inf
    plan_cost: float = math.nan
    replans: tuple = ()

    __repr__ = summary_repr("policy", "time_to_goal", "final_error", "value_at_start", "switches",
                            "contacts")

    @property
    def reached(self) -> bool:
        return self.time_to_goal is not None

    @property
    def time_to_goal_ratio(self) -> float | None:
        """time_to_goal / plan_cost (None if the goal was not reached)."""
        if self.time_to_goal is None or not self.plan_cost > 0:
            return None
        return self.time_to_goal / self.plan_cost

    @property
    def offsets(self) -> np.ndarray:
        """x_i(t) = position - goal at the sample times, (k + 1, n, 2)."""
        return _ro(self.positions - self.scenario.goals[None])

    def values(self) -> np.ndarray:
        """Q(x(t)) at every sample time, (k + 1,): one hull per sample."""
        return _ro([hull_perimeter_value(x, self.scenario.max_speeds) for x in self.offsets])

    def to_dict(self, trajectory: bool = True) -> dict:
        """Plain JSON-ready mapping (lists, floats, None)."""
        out = {
            "scenario": self.scenario.name,
            "policy": self.policy.value,
            "parameters": dict(self.parameters),
            "time_to_goal": self.time_to_goal,
            "final_error": self.final_error,
            "value_at_start": self.value_at_start,
            "switches": self.switches,
            "first_collision": None if self.first_collision is None else asdict(self.first_collision),
            "contacts": {"count": self.contacts,
                         "first": None if self.first_collision is None else asdict(self.first_collision)},
            "min_clearance": _finite_or_none(self.min_clearance),
            "plan_cost": _finite_or_none(self.plan_cost),
            "time_to_goal_ratio": self.time_to_goal_ratio,
            "robots": [r.name for r in self.scenario.robots],
        }
        if self.policy is Policy.REPLAN:

            out["replanning"] = replanning_summary(self.replans)
        if trajectory:
            out["trajectory"] = {
                "times": self.times.tolist(),
                "positions": self.positions.tolist(),
                "headings": self.headings.tolist(),
                "speeds": self.speeds.tolist(),
            }
        return out


def _finite_or_none(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


# --- the policy ----------------------------------------------------------

def _edge_key(steps: StepPlan, j: int) -> tuple[int, int, int, int]:
    """The hull edge of step j by its end robots, the same for its mirror."""
    eta = steps.eta
    ia, sa = int(steps.hull_robots[j]), int(steps.hull_signs[j])
    if j + 1 < eta:
        ib, sb = int(steps.hull_robots[j + 1]), int(steps.hull_signs[j + 1])
    else:
        ib, sb = int(steps.hull_robots[0]), -int(steps.hull_signs[0])
    if sa < 0:  # the mirror edge (-a, -b) is the same step
        sa, sb = -sa, -sb
    return (ia, sa, ib, sb)


@dataclass
class _EdgeMemory:
    """What the sampled controller remembers between samples (mutable, private)."""

    key: tuple | None = None
    since: float = 0.0


def _select_step(steps: StepPlan, memory: _EdgeMemory | None, now: float,
                 hysteresis: float, min_dwell: float, dt: float = 0.0) -> int:
    """Index of the step to apply: the longest edge, unless the current edge
    still exists and hysteresis or dwell says keep it. An edge that closes
    within one sample (T_j < dt) is not held: holding it would spend whole
    samples on a sliver that disturbances keep from closing exactly."""
    longest = int(np.argmax(steps.durations))
    if memory is None or memory.key is None:
        return longest
    keys = [_edge_key(steps, j) for j in range(steps.eta)]
    if memory.key not in keys:
        return longest
    current = keys.index(memory.key)
    if steps.durations[current] < dt:
        return longest
    if now - memory.since < min_dwell:
        return current
    if steps.durations[current] * (1.0 + hysteresis) >= steps.durations[longest]:
        return current
    return longest


def _step_speeds(steps: StepPlan, j: int) -> np.ndarray:
    return steps.speeds_for(np.arange(steps.n_robots))[:, j]


def feedback_control(x, max_speeds=None) -> tuple[float, np.ndarray]:
    """The paper's state-feedback law for offsets x (position minus goal).

    Parameters
    ----------
    x : array_like, shape (n, 2)
        Current positions relative to the goals.
    max_speeds : array_like, shape (n,), optional
        Per-robot speed bounds b_i (default 1): the law of the scaled offsets
        x_i / b_i, speeds scaled back by b_i.

    Returns
    -------
    heading : float
        u in [0, pi): the direction of the longest edge of conv{+-x_i}
        (0 when every robot is at its goal).
    speeds : (n,) array
        v_i in [-1, 1]; robot i moves with velocity v_i (cos u, sin u). Hull
        robots get +-1 by their side of the line through the origin and the
        edge's midpoint; robots inside the hull get their Lemma-5 speeds.
        Along the law, Q(x) falls at unit rate.

    Notes
    -----
    Sign convention, checked by dQ/dt = -1 in the tests: with (a, b) the
    longest edge counter-clockwise, p = (a + b)/|a + b| and x^T R p =
    p_x y - p_y x, a hull robot has v_i = -sign(x_i^T R p) * s, where s = +1
    when b - a already points into [0, pi) and s = -1 when u is the folded
    heading angle(b - a) - pi (folding the heading flips every speed). So
    the robots on a's side move towards b and those on b's side towards a.

    Raises
    ------
    InputError
        If x is not (n, 2) or not finite.

    Examples
    --------
    >>> u, v = feedback_control([[1.0, 0.0], [0.0, 1.0]])
    >>> round(u, 6), v.tolist()
    (0.785398, [-1.0, -1.0])
    """
    steps = optimal_steps(x, max_speeds)
    if steps.eta == 0:
        return 0.0, _ro(np.zeros(steps.n_robots))
    j = _select_step(steps, None, 0.0, 0.0, 0.0)
    return float(steps.headings[j]), _ro(_step_speeds(steps, j))


# --- the simulator -------------------------------------------------------

def _direction(h: float) -> np.ndarray:
    return np.array([math.cos(h), math.sin(h)])


class _Safety:
    """What the simulator records about contacts along a run: the first
    contact, the number of contact events, the smallest clearance."""

    def __init__(self, checker: _ContactChecker):
        self.checker = checker
        self.first: Contact | None = None
        self.count = 0
        self.min_clearance = math.inf
        self._touching: set[tuple[str, str, str]] = set()

    def add(self, t0: float, dt: float, p0: np.ndarray, p1: np.ndarray) -> None:
        contacts, gap = self.checker.sweep(t0, dt, p0, p1)
        self.min_clearance = min(self.min_clearance, gap)
        now = {(c.kind, c.first, c.second) for c in contacts}
        self.count += len(now - self._touching)
        self._touching = now
        if contacts and self.first is None:
            self.first = min(contacts, key=lambda c: c.time)


class _Noise:
    """Disturbance draws, from one Generator, in a fixed order so that two
    policies run with the same seed meet the same gains and step noise."""

    def __init__(self, disturbance: Disturbance, n: int, rng: np.random.Generator):
        gain_rng, step_rng = rng.spawn(2)
        self.d = disturbance
        self.gains = np.maximum(0.0, 1.0 + disturbance.gain_sigma * gain_rng.standard_normal(n))
        self.rng = step_rng
        self.n = n

    def step(self) -> tuple[float, np.ndarray]:
        """(heading error, velocity jitter (n, 2)) for one sample."""
        e = self.rng.standard_normal(1 + 2 * self.n)
        return self.d.heading_sigma * float(e[0]), self.d.jitter * e[1:].reshape(self.n, 2)


def _resolve_rng(seed, scenario: Scenario) -> tuple[np.random.Generator, Any]:
    if seed is None:
        seed = scenario.planner.seed
    if isinstance(seed, np.random.Generator):
        return seed, None
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed: must be an integer >= 0 or a numpy Generator, got {_plain(seed)!r}")
    return np.random.default_rng(int(seed)), int(seed)


def simulate(
    scenario: Scenario,
    policy: Policy | str = Policy.FEEDBACK,
    *,
    dt: float = 0.01,
    disturbance: Disturbance | None = None,
    tolerance: float = 1e-2,
    seed: int | np.random.Generator | None = None,
    min_dwell: float = 0.0,
    hysteresis: float = 0.0,
    controls: Controls | None = None,
    replan=None,
) -> SimulationResult:
    """Simulate ``scenario`` under a sampled policy and a disturbance model.

    Parameters
    ----------
    scenario : Scenario
    policy : Policy or {"feedback", "open-loop", "replan"}
        ``feedback``: :func:`feedback_control` re-evaluated every ``dt``, with
        chattering control. ``open-loop``: replay ``controls`` (by default
        ``planner.solve(scenario).controls``), integrated exactly across row
        changes inside a sample. ``replan``: measure, re-plan around the
        obstacles with a safety margin and apply the new plan, every
        ``replan.period`` (:mod:`planner.closedloop.replan`).
    dt : float
        Sample time (> 0).
    disturbance : Disturbance, optional
        Default: none.
    tolerance : float
        Distance to goal (> 0) at which a robot counts as arrived. The
        feedback controller stops once every robot has arrived.
    seed : int or numpy.random.Generator, optional
        Source of all disturbance draws; default ``scenario.planner.seed``.
    min_dwell : float
        Feedback only: keep a selected hull edge at least this long (s).
    hysteresis : float
        Feedback only: keep the current edge unless another is longer by the
        factor ``1 + hysteresis``.
    controls : Controls, optional
        Open loop only: the table to replay instead of solving.
    replan : planner.closedloop.replan.ReplanSettings, optional
        Replan only: period, margin, measurement noise, time limits
        (default ``ReplanSettings()``).

    Returns
    -------
    SimulationResult
        The run stops when the feedback controller has arrived, when the
        open-loop table is exhausted, or at 3 x Q(x(0)) (replan: 3 x the
        larger of Q(x(0)) and the first plan's cost, from when it is found).

    Raises
    ------
    InputError
        For a bad setting (the message names it).

    Examples
    --------
    >>> sc = Scenario.from_arrays([[1.0, 0.0], [0.0, 1.0]], [[0.0, 0.0], [0.0, 0.0]])
    >>> res = simulate(sc, "feedback", dt=0.01, tolerance=1e-6)
    >>> round(res.value_at_start, 4), round(res.time_to_goal, 2), res.final_error < 1e-6
    (1.4142, 1.42, True)
    """
    kind: Policy = Policy.parse(policy, "policy")
    dt = _check_positive("dt", dt)
    tolerance = _check_positive("tolerance", tolerance)
    min_dwell = _check_nonneg("min_dwell", min_dwell)
    hysteresis = _check_nonneg("hysteresis", hysteresis)
    disturbance = Disturbance() if disturbance is None else disturbance
    if not isinstance(disturbance, Disturbance):
        raise InputError(f"disturbance: expected a Disturbance, got {type(disturbance).__name__}")
    rng, seed_value = _resolve_rng(seed, scenario)
    if replan is not None and kind is not Policy.REPLAN:
        raise InputError(f"replan: settings are for the replan policy only, not {kind.value}")
    given = controls is not None
    if kind is Policy.OPEN_LOOP and controls is None:
        controls = solve(scenario).controls
    if controls is not None and kind is Policy.OPEN_LOOP and controls.speeds.shape[1] != scenario.n_robots \
            and len(controls):
        raise InputError(f"controls: speeds have {controls.speeds.shape[1]} columns, "
                         f"scenario has {scenario.n_robots} robots")

    params = {"policy": kind.value, "dt": dt, "tolerance": tolerance, "seed": seed_value,
              "min_dwell": min_dwell, "hysteresis": hysteresis,
              "disturbance": asdict(disturbance)}
    if kind is Policy.OPEN_LOOP:
        params["controls"] = "given" if given else "solved"  # replayed as given, or solve(scenario)
    goals = np.asarray(scenario.goals, dtype=float).reshape(-1, 2)
    x0 = np.asarray(scenario.starts, dtype=float).reshape(-1, 2) - goals
    q0 = hull_perimeter_value(x0, scenario.max_speeds)
    _check_samples(kind, scenario, q0, dt, controls)
    noise = _Noise(disturbance, scenario.n_robots, rng)
    # Contacts are found relative to the scene's reference point: where the
    # scene sits must not change what touches.
    local = scenario.centered()
    safety = _Safety(_ContactChecker(local))
    if kind is Policy.REPLAN:
        (times, xs, headings, speeds, switches, contact), extra = run_replan(
            local, replan, x0=x0, q0=q0, dt=dt, tol=tolerance, noise=noise, safety=safety,
            rng=rng, seed=scenario.planner.seed if seed_value is None else seed_value)
        params["replan"] = extra.pop("settings")
    else:
        run = _run_feedback if kind is Policy.FEEDBACK else _run_open_loop
        field = scenario.field  # one with only a switch cost lets headings jump
        times, xs, headings, speeds, switches, contact = run(
            x0, q0, dt, tolerance, noise, safety, local.goals.reshape(-1, 2),
            controls=controls, min_dwell=min_dwell, hysteresis=hysteresis,
            bounds=scenario.max_speeds, field_settings=field if field is not None and field.turning else None)
        extra = {"plan_cost": float(q0) if kind is Policy.FEEDBACK or controls is None
                 else controls.total_time}

    errors = np.hypot(xs[..., 0], xs[..., 1]).max(axis=1) if scenario.n_robots else np.zeros(len(xs))
    arrived = np.flatnonzero(errors <= tolerance)
    return SimulationResult(
        scenario=scenario, policy=kind,
        times=_ro(times), positions=_ro(xs + goals[None]),
        headings=_ro(headings), speeds=_ro(np.asarray(speeds).reshape(len(headings), scenario.n_robots)),
        time_to_goal=float(times[arrived[0]]) if len(arrived) else None,
        final_error=float(errors[-1]), value_at_start=float(q0),
        switches=int(switches), first_collision=contact, parameters=params,
        contacts=safety.count, min_clearance=float(safety.min_clearance), **extra)


def _check_samples(kind: Policy, scenario: Scenario, q0: float, dt: float,
                   controls: Controls | None) -> None:
    """Refuse a ``dt`` that would take more than ``MAX_SAMPLES`` samples over
    the run's horizon; the bound includes the rotations (at max_turn_rate
    1e-300 the run never ended)."""
    horizon = (_feedback_horizon(q0, scenario.field) if kind is Policy.FEEDBACK
               else 3.0 * q0 if controls is None else controls.total_time)
    if horizon / dt > MAX_SAMPLES:
        field = scenario.field
        turns = ("" if kind is not Policy.FEEDBACK or field is None or field.max_turn_rate is None else
                 f", {horizon - 3.0 * q0:.3g} s of it for turns at field.max_turn_rate "
                 f"{field.max_turn_rate:g} rad/s")
        raise InputError(f"dt: {dt:g} would take {horizon / dt:.3g} samples over {horizon:.6g} s{turns} "
                         f"(at most {MAX_SAMPLES:g}); use dt >= {horizon / MAX_SAMPLES:.3g}")


def _feedback_horizon(q0: float, field_settings) -> float:
    """Seconds the feedback law may run: 3 Q(x(0)), and with a rate-limited
    field room for a few turns (each up to pi / (2 W))."""
    turning = field_settings is not None and field_settings.turning
    slack = 2.0 * np.pi / field_settings.max_turn_rate if turning else 0.0
    return 3.0 * (q0 + slack)


def _nearest_step(steps: StepPlan, heading: float | None, dt: float) -> int:
    """The step whose heading is nearest (mod pi) to the field's, among the
    steps not yet used up (duration >= dt); the longest while the field's
    heading is free. With a rate-limited field this keeps the field on a
    step until it is done instead of chattering between edges."""
    longest = int(np.argmax(steps.durations))
    if heading is None:
        return longest
    live = np.flatnonzero(steps.durations >= dt)
    if not len(live):
        return longest
    return int(live[np.argmin(np.abs(_fold(steps.headings[live] - heading)))])


#: A rate-limited field moves the robots only once it is within this angle of
#: the law's heading (projected speeds); farther off they wait. Moving far off
#: the step's direction turns the residual hull's edges along with the field,
#: a chase that need not end; pi/8 measured best of pi/8, pi/4, pi/3 and
#: "only on arrival" on the hardware scenario and five random ones at W = 0.5.
MOVE_WITHIN = np.pi / 8


def _rate_limited(heading: float, target: float, v: np.ndarray, rate: float, dt: float):
    """One sample of a field at ``heading`` turning towards ``target`` (mod pi,
    the short way) at most ``rate`` rad/s. Returns the sample's start heading,
    the speeds along the rotating heading and the turn rate: the law's speeds
    ``v`` projected on the mid-sample heading (u + pi negates them) when the
    field is within ``MOVE_WITHIN`` of the target, else 0."""
    delta = float(_fold(target - heading))
    turn = float(np.clip(delta, -rate * dt, rate * dt))
    if abs(delta) > MOVE_WITHIN:
        return heading, np.zeros_like(v), turn / dt
    return heading, v * np.cos(heading + 0.5 * turn - target), turn / dt


def _run_feedback(x0, q0, dt, tol, noise, safety, goals, *, controls, min_dwell, hysteresis, bounds,
                  field_settings):
    x = x0.copy()
    times, xs, headings, speeds = [0.0], [x.copy()], [], []
    safety.add(0.0, 0.0, x + goals, x + goals)
    memory = _EdgeMemory()
    switches = 0
    heading = None if field_settings is None else _reduced(field_settings.initial_heading)
    for k in range(int(math.ceil(_feedback_horizon(q0, field_settings) / dt - 1e-9))):
        t = k * dt
        if np.max(np.hypot(x[:, 0], x[:, 1]), initial=0.0) <= tol:
            break
        steps = optimal_steps(x, bounds)
        if steps.eta == 0:
            break
        if field_settings is None:
            j = _select_step(steps, memory, t, hysteresis, min_dwell, dt)
        else:  # every step order is optimal: take the one the field is closest to
            j = _nearest_step(steps, heading, dt)
        key = _edge_key(steps, j)
        if key != memory.key:
            switches += memory.key is not None
            memory.key, memory.since = key, t
        u = float(steps.headings[j])
        v = _step_speeds(steps, j) * min(1.0, float(steps.durations[j]) / dt)
        e_heading, jitter = noise.step()
        if field_settings is None:
            velocity = noise.gains[:, None] * v[:, None] * _direction(u + e_heading) + jitter
            x_next = x + dt * velocity
        else:  # the field turns towards u at most W dt per sample
            heading = u if heading is None else heading
            u, v, rate = _rate_limited(heading, u, v, field_settings.max_turn_rate, dt)
            chord = heading_integral(u + e_heading, rate, dt)
            x_next = x + noise.gains[:, None] * v[:, None] * chord + dt * jitter
            heading = u + rate * dt
        safety.add(t, dt, x + goals, x_next + goals)
        x = x_next
        times.append((k + 1) * dt)
        xs.append(x.copy())
        headings.append(u)
        speeds.append(v)
    return np.array(times), np.array(xs), np.array(headings), speeds, switches, safety.first


def _run_open_loop(x0, q0, dt, tol, noise, safety, goals, *, controls, min_dwell, hysteresis, bounds,
                   field_settings):
    x = x0.copy()
    n = len(x0)
    times, xs, headings, speeds = [0.0], [x.copy()], [], []
    safety.add(0.0, 0.0, x + goals, x + goals)
    keep = controls.durations > 0
    rows_h = np.asarray(controls.headings)[keep]
    rows_t = np.asarray(controls.durations)[keep]
    rows_v = np.asarray(controls.speeds).reshape(len(controls), n)[keep]
    rows_w = np.asarray(controls.turn_rates)[keep]
    ends = np.cumsum(rows_t)
    total = float(ends[-1]) if len(ends) else 0.0
    switches = (int(np.count_nonzero(rows_w)) if np.any(rows_w)
                else int(np.count_nonzero(np.diff(rows_h) != 0)))
    starts = ends - rows_t
    t, k = 0.0, 0
    while t < total - 1e-12:
        t1 = min((k + 1) * dt, total)
        e_heading, jitter = noise.step()
        # Overlap of each row with [t, t1]: the commanded motion is exact.
        overlap = np.clip(np.minimum(ends, t1) - np.maximum(starts, t), 0.0, None)
        into = np.clip(t - starts, 0.0, rows_t)  # how far into each row the sample starts
        chords = (heading_integral(rows_h + e_heading, rows_w, into + overlap)
                  - heading_integral(rows_h + e_heading, rows_w, into)).reshape(-1, 2)
        commanded = rows_v.T @ chords  # (n, 2); arcs in turning rows
        x_next = x + noise.gains[:, None] * commanded + (t1 - t) * jitter
        safety.add(t, t1 - t, x + goals, x_next + goals)
        row = int(np.searchsorted(ends, t, side="right"))
        row = min(row, len(rows_h) - 1)
        headings.append(float(rows_h[row] + rows_w[row] * max(t - starts[row], 0.0)))
        speeds.append((rows_v * overlap[:, None]).sum(axis=0) / (t1 - t))
        x = x_next
        t = t1
        k += 1
        times.append(t)
        xs.append(x.copy())
    return np.array(times), np.array(xs).reshape(-1, n, 2), np.array(headings), speeds, switches, safety.first


def _trajectory_csv(result: SimulationResult) -> str:
    """``t, heading, <robot>_x, <robot>_y, ...``: one row per sample; the
    heading is the one applied from that sample on (empty on the last row)."""
    buf = io.StringIO()
    out = csv.writer(buf, lineterminator="\n")
    names = [r.name for r in result.scenario.robots]
    out.writerow(["t", "heading"] + [f"{nm}_{axis}" for nm in names for axis in ("x", "y")])
    for k, t in enumerate(result.times):
        heading = repr(float(result.headings[k])) if k < len(result.headings) else ""
        out.writerow([repr(float(t)), heading, *(repr(float(c)) for c in result.positions[k].ravel())])
    return buf.getvalue()


def write_simulation(result: SimulationResult, path, *, csv_path=None) -> None:
    """Write ``result`` as JSON (and the trajectory as CSV), atomically.

    Without ``csv_path`` the JSON holds the sampled trajectory; with it the
    trajectory goes to the CSV and the JSON names that file (relative to the
    JSON's directory) under ``trajectory_csv``. Both texts are built before
    either file is written, and either both files appear or neither does.
    """
    if not isinstance(result, SimulationResult):
        raise InputError(f"result: expected a SimulationResult, got {type(result).__name__}")
    data = result.to_dict(trajectory=csv_path is None)
    csv_text = None
    if csv_path is not None:
        base = os.path.dirname(os.path.abspath(os.fspath(path)))
        data["trajectory_csv"] = os.path.relpath(os.path.abspath(os.fspath(csv_path)), base)
        csv_text = _trajectory_csv(result)
    try:
        text = json.dumps(data, indent=2, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise InputError(f"result: cannot be written as JSON ({exc})") from None
    json_text = compact_number_lists(text) + "\n"
    outputs = [(path, lambda tmp: write_text_atomically(tmp, json_text))]
    if csv_text is not None:
        outputs.append((csv_path, lambda tmp: write_text_atomically(tmp, csv_text)))
    write_all_or_none(outputs)  # both files or neither
