"""Assertion helpers for users' own tests (like :mod:`shapely.testing`).

Each helper raises :class:`AssertionError` with a message that says what is
wrong, so it reads well in a pytest report. They never use ``assert``
statements, so they also work under ``python -O``.

Examples
--------
>>> from planner import Scenario, solve
>>> from planner.testing import assert_certified, assert_reaches_goals
>>> plan = solve(Scenario.from_arrays([[0, 0], [3, 0]], [[1, 1], [4, 1]], radii=0.5))
>>> assert_certified(plan).min_clearance
2.0
>>> assert_reaches_goals(plan)
"""

from __future__ import annotations

import numpy as np

from .certificate import Certificate, certify
from .result import Plan

__all__ = ["assert_certified", "assert_reaches_goals", "assert_valid_schedule",
           "certify", "Certificate"]


def _plan(plan) -> Plan:
    if not isinstance(plan, Plan):
        raise TypeError(f"expected a planner.Plan, got {type(plan).__name__}")
    return plan


def assert_certified(plan, *, tol: float = 1e-9) -> Certificate:
    """Re-run the exact certificate on ``plan.controls``; raise on any violation.

    Returns the :class:`Certificate` so tests can look at ``min_clearance``.
    """
    plan = _plan(plan)
    cert = certify(plan.scenario, plan.controls, tol=tol)
    if not cert.ok:
        listed = "\n  ".join(cert.violations)
        raise AssertionError(f"plan {plan.scenario.name!r} ({plan.status.value}) fails the "
                             f"certificate:\n  {listed}")
    return cert


def assert_reaches_goals(plan, tol: float | None = None) -> None:
    """Every robot ends within ``tol`` of its goal (default 1e-9 times the
    scene's extent, ``scenario.frame.length``)."""
    plan = _plan(plan)
    sc = plan.scenario
    tol = 1e-9 * sc.frame.length if tol is None else float(tol)
    final = sc.frame.local(sc.starts) + plan.controls.displacement()
    err = np.hypot(*(final - sc.frame.local(sc.goals)).T)
    bad = np.flatnonzero(err > tol)
    if len(bad):
        lines = [f"robots[{i}] ({sc.robots[i].name}) ends {err[i]:.3g} from its goal" for i in bad[:10]]
        raise AssertionError(f"{len(bad)} robot(s) miss their goals (tol {tol:.3g}):\n  "
                             + "\n  ".join(lines))


def assert_valid_schedule(plan, *, tol: float = 1e-9) -> None:
    """The schedule is made of pieces of the optimal steps: valid 0-based step
    indices, durations >= 0, the pieces of each step summing to its duration;
    and, when the control table has one row per piece (and no rotation rows), each row applies its
    piece (heading, duration and speeds of that step). For a waypoint plan
    the same holds leg by leg, each piece naming its leg."""
    plan = _plan(plan)
    legs = [leg.steps for leg in plan.legs] or [plan.steps]
    problems = []
    used = [np.zeros(steps.eta) for steps in legs]
    for k, piece in enumerate(plan.schedule):
        if not 0 <= piece.leg < len(legs):
            problems.append(f"schedule[{k}].leg = {piece.leg!r} is not a leg of the plan")
            continue
        eta = legs[piece.leg].eta
        if not (isinstance(piece.step, (int, np.integer)) and 0 <= piece.step < eta):
            problems.append(f"schedule[{k}].step = {piece.step!r} is not in [0, {eta})")
            continue
        if not piece.duration >= 0:
            problems.append(f"schedule[{k}].duration = {piece.duration!r} is negative")
        used[piece.leg][piece.step] += piece.duration
    for q, steps in enumerate(legs):
        scale = max(steps.cost, 1.0)
        where = f"leg {q}, " if plan.legs else ""
        for j in np.flatnonzero(np.abs(used[q] - steps.durations) > tol * scale):
            problems.append(f"{where}step {j}: pieces sum to {used[q][j]:.12g}, its duration is "
                            f"{steps.durations[j]:.12g}")
    ctl = plan.controls
    if len(ctl) == len(plan.schedule) and not ctl.turning and not problems:
        for k, piece in enumerate(plan.schedule):
            steps, j = legs[piece.leg], piece.step
            scale = max(steps.cost, 1.0)
            if (abs(ctl.headings[k] - steps.headings[j]) > tol
                    or abs(ctl.durations[k] - piece.duration) > tol * scale
                    or np.max(np.abs(ctl.speeds[k] - steps.speeds[:, j]), initial=0.0) > tol):
                problems.append(f"controls[{k}] does not apply schedule[{k}] (step {j})")
    if problems:
        raise AssertionError("invalid schedule:\n  " + "\n  ".join(problems))
