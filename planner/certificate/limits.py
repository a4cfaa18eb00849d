"""Limits of the whole control table, checked before any row is integrated:
each robot's speed bound, and with a ``field`` its turn rate and the
continuity of headings between rows."""

from __future__ import annotations

import numpy as np

from .report import _robot_label

#: Speed-table entries scanned at once (bounded temporaries stay in cache).
_SPEED_CHUNK = 1 << 16


def _speed_bounds(scenario) -> np.ndarray:
    """b_i, the robots' ``max_speed``, shape (n,)."""
    bounds = getattr(scenario, "max_speeds", None)  # an array, made once per scenario
    if bounds is None:
        bounds = [float(getattr(r, "max_speed", 1.0)) for r in scenario.robots]
    return np.asarray(bounds, dtype=float).reshape(len(scenario.robots))


def _scan_speeds(speeds, allowed):
    """One pass over the table, a few rows at a time (a table of 1e6 robots
    makes no big temporaries): which rows are finite, and the (row, robot)
    entries with |v| above ``allowed`` (NaN included), in row-major order, and
    the largest |v|."""
    m, n = speeds.shape
    rows = max(1, _SPEED_CHUNK // max(n, 1))
    size = np.empty((min(rows, m), n))
    within = np.empty(size.shape, dtype=bool)
    finite = np.ones(m, dtype=bool)
    fast = [np.zeros((0, 2), dtype=np.int64)]
    loose = not np.isfinite(allowed).all()  # an infinite bound would let inf through
    top = 0.0
    for lo in range(0, m, rows):
        block = np.abs(speeds[lo:lo + rows], out=size[:min(rows, m - lo)])
        top = max(top, float(block.max(initial=0.0)))
        ok = np.less_equal(block, allowed, out=within[:len(block)])
        bad = not ok.all()
        if bad or loose:  # else every entry is finite: it is within a finite bound
            finite[lo:lo + len(block)] = np.isfinite(block).all(axis=1)
        if bad:
            fast.append(np.argwhere(~ok) + [lo, 0])
    return finite, np.concatenate(fast), top


def _report_speed_limits(scenario, report, speeds, fast, bounds) -> None:
    """|v_i| <= b_i (the robot's ``max_speed``) in every row, up to a relative tol."""
    for k, i in fast[:report.room(len(fast))]:
        report.add(f"row {k}: {_robot_label(scenario, int(i))} has speed {speeds[k, i]:.6g}, "
                   f"|v| must be <= {bounds[i]:.6g}")


def _heading_jumps(headings, turns, initial, tol):
    """The jump (radians, in [0, pi/2]) from the heading before each row (the
    initial heading, then the end of the row before: its heading turned by
    its turn rate x duration) to the row's heading, modulo pi, and the
    tolerance of each. Compared as unit vectors, whose sine and cosine
    reduce any heading exactly: an angle difference of headings near 1e12
    keeps no digit below 1e-4, and the old tolerance, relative to the
    largest heading, let every jump pass. The tolerance grows only by the
    rounding of the turn before; where that rounding alone passes ``tol``
    (a turn of more than ~5e5 rad) or the end heading is not a number, the
    jump is unknown and counts as infinite (a violation)."""
    with np.errstate(invalid="ignore", over="ignore"):
        u = np.stack([np.cos(headings), np.sin(headings)], axis=1)
        c, s = np.cos(turns), np.sin(turns)
        ends = np.stack([u[:, 0] * c - u[:, 1] * s, u[:, 1] * c + u[:, 0] * s], axis=1)
        start = np.full((1, 2), np.nan) if initial is None else np.array([[np.cos(initial), np.sin(initial)]])
        before = np.concatenate([start, ends[:-1]])
        cross = before[:, 0] * u[:, 1] - before[:, 1] * u[:, 0]
        dot = before[:, 0] * u[:, 0] + before[:, 1] * u[:, 1]
        jump = np.arctan2(np.abs(cross), np.abs(dot))
        lost = 8.0 * np.finfo(float).eps * np.abs(np.concatenate([[0.0], turns[:-1]]))
    known = np.ones(len(jump), bool)
    known[:1] = initial is not None  # no initial heading: the first row starts anywhere
    unknown = known & ~((jump >= 0) & (lost <= tol))
    return np.where(unknown, np.inf, np.where(known, jump, 0.0)), np.where(unknown, tol, tol + lost)


def _check_field_limits(scenario, report, headings, durations, turn_rates, tol):
    """Turn rates finite and, with a ``field``, within its max_turn_rate;
    headings continuous between rows modulo pi (u and -u with negated speeds
    are the same motion) and starting at its initial_heading when given."""
    bad = np.flatnonzero(~np.isfinite(turn_rates))
    for k in bad:
        report.add(f"row {k}: turn rate is not finite")
    if len(turn_rates) != len(headings):
        report.add(f"controls have {len(headings)} headings and {len(turn_rates)} turn rates")
        return
    settings = getattr(scenario, "field", None)
    if getattr(settings, "max_turn_rate", None) is None or len(bad):  # no field, or headings jump
        return
    limit = float(settings.max_turn_rate)
    for k in np.flatnonzero(~(np.abs(turn_rates) <= limit * (1.0 + tol))):
        report.add(f"row {k}: turn rate {turn_rates[k]:.6g} rad/s, |w| must be <= {limit:.6g}")
    jump, atol = _heading_jumps(headings, turn_rates * durations, settings.initial_heading, tol)
    for k in np.flatnonzero(jump > atol):
        where = "the initial heading" if k == 0 else f"the end of row {k - 1}"
        amount = f"{jump[k]:.6g} rad" if np.isfinite(jump[k]) else "an amount float64 cannot resolve"
        report.add(f"row {k}: heading jumps by {amount} from {where} "
                   f"(max_turn_rate {limit:.6g} allows no jumps)")
