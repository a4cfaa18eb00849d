"""The certificate's driver: :func:`certify` checks its arguments and the
table's limits, then integrates the control table row by row (or, when no
check looks inside a row, only to its end) and compares the end positions
with the goals."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .. import _arcs
from ..deadline import Stage, check_deadline  # a clock, no planning code
from ..errors import InputError
from .index import _ParkedIndex, _row_end
from .limits import _check_field_limits, _report_speed_limits, _scan_speeds, _speed_bounds
from .local import _local_of
from .obstacles import _check_disks, _check_polygons, _check_workspace, _moving
from .pairs import _check_robot_pairs, _pairs_checked
from .report import Certificate, _Report, _robot_label

if TYPE_CHECKING:  # type hints only: the certificate must not depend on planning code
    from ..budget import Budget
    from ..control.plan import Controls
    from ..problem.scenario import Scenario

#: From this many robots, a table in which at most one entry in _SPARSE moves
#: (one at a time, waves) checks a row's pairs only near its movers.
_INDEXED_FROM = 64
_SPARSE = 4


#: Speed-table entries integrated at once when only the end positions count.
_END_CHUNK = 1 << 22


#: Coordinates below this cannot overflow float64 in a row's arithmetic.
_NO_OVERFLOW = 1e300


def _rows_checked(local, turn_rates) -> bool:
    """Whether any check looks at the robots during a row (pairs, obstacles,
    walls, or a turning row's arcs)."""
    return bool(_pairs_checked(local) or local.disks or local.polygons or local.walls is not None
                or np.any(turn_rates != 0.0))


def _motion_to_end(headings, durations, speeds, deadline):
    """The motion of straight rows, (n, 2): sum_k speeds[k] durations[k]
    u(headings[k]), a few rows at a time (a deadline check between)."""
    moves = durations[:, None] * np.stack([np.cos(headings), np.sin(headings)], axis=1)
    rows = max(1, _END_CHUNK // max(speeds.shape[1], 1))
    total = np.zeros((2, speeds.shape[1]))
    for lo in range(0, len(moves), rows):
        check_deadline(deadline, Stage.CERTIFICATE)
        # einsum's own loop, not BLAS: its threads waking on a busy machine cost more
        total += np.einsum("kc,kn->cn", moves[lo:lo + rows], speeds[lo:lo + rows])
    return total.T


def certify(scenario: "Scenario", controls: "Controls", *, tol: float = 1e-9,
            deadline: float | Budget | None = None) -> Certificate:
    """Check exactly that ``controls`` drive ``scenario`` from starts to goals
    without a collision.

    Parameters
    ----------
    scenario : Scenario
    controls : Controls
        ``headings`` (m,), ``durations`` (m,), ``speeds`` (m, n), robots in
        scenario order.
    tol : float
        Relative tolerance: speeds may exceed each robot's ``max_speed`` by
        that fraction, overlaps and goal errors up to ``tol`` times the
        scene's extent are accepted.
    deadline : float, optional
        A :func:`time.perf_counter` value; past it
        :class:`~planner.errors.DeadlineExceeded` (stage ``certificate``) is
        raised: no verdict.

    Returns
    -------
    Certificate

    Examples
    --------
    >>> from planner import Scenario, Controls
    >>> sc = Scenario.from_arrays([[0, 0], [3, 0]], [[2, 0], [5, 0]], radii=0.5)
    >>> certify(sc, Controls([0.0], [2.0], [[1.0, 1.0]])).ok
    True
    >>> bad = certify(sc, Controls([0.0], [3.0], [[1.0, 0.0]]))
    >>> bad.ok, bad.violations[0].startswith("row 0: robots[0] (r1) and robots[1] (r2) overlap")
    (False, True)
    """
    return _certify(scenario, controls, tol=tol, deadline=deadline)


def _certify(scenario, controls, *, tol: float = 1e-9, deadline: float | Budget | None = None,
             indexed: bool = True) -> Certificate:
    """:func:`certify`; ``indexed=False`` checks every row's pairs among all
    robots even when most stand still (the reference the index is measured
    and tested against)."""
    _check_arguments(scenario, controls, tol)
    headings = np.asarray(controls.headings, dtype=float).reshape(-1)
    durations = np.asarray(controls.durations, dtype=float).reshape(-1)
    m, n = len(headings), scenario.n_robots
    speeds = np.asarray(controls.speeds, dtype=float).reshape(m, -1) if m else np.zeros((0, n))
    turn_rates = np.asarray(getattr(controls, "turn_rates", None) if getattr(controls, "turn_rates", None)
                            is not None else np.zeros(m), dtype=float).reshape(-1)
    report = _Report()
    if len(durations) != m or speeds.shape[1] != n:
        report.add(f"controls have {m} headings, {len(durations)} durations and speeds of "
                   f"shape {speeds.shape}; the scenario has {n} robots")
        return report.result(np.inf)
    local = _local_of(scenario, deadline)
    report.unit = local.unit
    if local.problem is not None:  # never certify what float64 cannot check
        report.add(f"float64 cannot check this scene: {local.problem}")
        return report.result(np.inf)
    atol = tol * local.extent

    # the whole table at once; rows are spelled out only where something is wrong
    bounds = _speed_bounds(scenario)
    allowed = bounds * (1.0 + tol)
    finite_speeds, too_fast, top = _scan_speeds(speeds, allowed)
    finite = np.isfinite(headings) & np.isfinite(durations) & finite_speeds
    for k in np.flatnonzero(~finite | (durations < 0)):
        if not finite[k]:
            report.add(f"row {k}: heading, duration or a speed is not finite")
        elif durations[k] < 0:
            report.add(f"row {k}: negative duration {durations[k]:.6g}")
    _report_speed_limits(scenario, report, speeds, too_fast, bounds)
    _check_field_limits(scenario, report, headings, durations, turn_rates, tol)
    if report.violations:  # positions are meaningless past a non-finite or negative row
        return report.result(np.inf)
    if not np.isfinite(local.scaled(top)):
        report.add(f"float64 cannot check this scene: speeds up to {top:.3g} are beyond "
                   f"its range in units of the scene's extent {local.raw_extent:.3g}")
        return report.result(np.inf)
    # Every |v| is <= max(allowed) now, so a row moves a robot by at most
    # max(allowed) * duration along each axis (its path length): no coordinate
    # of any row, summed in any order, gets beyond this bound, and below
    # _NO_OVERFLOW nothing can overflow float64, in the scene's units or in
    # its own coordinates (where the plan is read back and drawn).
    with np.errstate(over="ignore", invalid="ignore"):
        bound = 2.0 * (local.reach + float(local.scaled(allowed.max(initial=0.0)))
                       * float(np.sum(durations)))
    no_overflow = bound < _NO_OVERFLOW and local.unscaled(bound) < _NO_OVERFLOW

    index = None
    if (indexed and m > 1 and n >= _INDEXED_FROM and _pairs_checked(local) and no_overflow
            and np.count_nonzero(speeds) * _SPARSE <= m * n):
        index = _ParkedIndex(local, headings, durations, speeds, turn_rates, atol, deadline)
        index = index if index.finite else None
    pos = local.starts.copy()
    rows = range(m)
    if m == 0:  # nobody moves: the start configuration must already be free
        _check_static(scenario, local, report, pos, atol)
    elif no_overflow and not _rows_checked(local, turn_rates):
        # Nothing can touch anything during a row (point robots in a large
        # team, no obstacles, no walls, no turns): only the end positions count.
        with np.errstate(over="ignore", invalid="ignore"):
            pos += local.scaled(_motion_to_end(headings, durations, speeds, deadline))
        if not np.isfinite(pos).all():
            report.add("positions overflow float64")
            return report.result(np.inf)
        rows = range(0)
    table = (headings, durations, speeds, turn_rates)
    pos = _check_rows(scenario, local, report, pos, rows, table, atol, no_overflow, index, deadline)
    if pos is None:  # a row overflowed float64: no verdict on the rest
        return report.result(np.inf)

    err = np.hypot(*(pos - local.goals).T) if n else np.zeros(0)
    goal_error = float(err.max()) if n else 0.0
    bad_i = np.flatnonzero(err > atol + local.rounding)
    for i in bad_i[:report.room(len(bad_i))]:
        report.add(f"{_robot_label(scenario, int(i))} ends {report.length(err[i]):.3g} from its goal")
    return report.result(goal_error)


def _check_rows(scenario, local, report, pos, rows, table, atol, no_overflow, index, deadline):
    """Check ``rows`` of the control table one after another from ``pos``;
    the end positions, or None when a row overflows float64."""
    headings, durations, speeds, turn_rates = table
    # work (planner.budget): a row costs 3 units and one more per 128 robots
    # (a disk obstacle counts as 32; measured: about 3 ms a row at n = 1000 on
    # this loaded machine); a straight row the index integrated costs what
    # moves in it: a quarter unit and one more per 128 movers (its pairs were
    # tested with the index's). A polygon costs a quarter unit in each row
    # whose segments come within its reach (the spatial index finds those:
    # a map's thousands of far ones cost nothing), charged with the next row.
    disks = len(local.disks) // 4
    row_units = 3 + (len(speeds[0]) if len(speeds) else 0) // 128 + disks
    carry = 0.0  # units owed, below one: charged with a later row
    for k in rows:
        if index is not None and k > 0 and turn_rates[k] == 0.0:
            carry += 0.25 + np.count_nonzero(speeds[k]) / 128 + disks
            units = 0
        else:
            units = row_units
        units, carry = units + int(carry), carry - int(carry)
        check_deadline(deadline, Stage.CERTIFICATE, units)
        T = float(durations[k])
        if turn_rates[k] != 0.0:
            s = local.scaled(speeds[k])
            pos = _arcs.check_turning_row(local, report, k, pos, s, float(headings[k]),
                                          float(turn_rates[k]), T, atol,
                                          lambda i: _robot_label(scenario, i))
            if local.overflows(pos):
                report.add(f"row {k}: positions overflow float64 (duration {T:.6g})")
                return None
            continue
        u = np.array([np.cos(headings[k]), np.sin(headings[k])])
        if index is not None and k > 0:  # the index integrated the row already
            s, (who, end) = None, index.row_end(k, pos)
        else:
            s = local.scaled(speeds[k])
            end = _row_end(pos, s, float(headings[k]), 0.0, T)
            who = _moving(speeds[k], k)
        if not no_overflow and local.overflows(end):  # the checks below cannot judge it
            report.add(f"row {k}: positions overflow float64 (duration {T:.6g})")
            return None
        _check_robot_pairs(scenario, local, report, k, pos, s, u, T, atol, deadline,
                           index if k > 0 else None)
        _check_disks(scenario, local, report, k, pos, end, atol, who)
        carry += 0.25 * _check_polygons(scenario, local, report, k, pos, end, atol, who)
        if k == 0 or turn_rates[k - 1] != 0.0:  # else the row before checked its end
            _check_workspace(scenario, local, report, k, pos, atol, "start")
        _check_workspace(scenario, local, report, k, end, atol, "end", who)
        pos = end
    return pos


def _check_arguments(scenario, controls, tol) -> None:
    """The certificate's own argument checks (it imports no planning code)."""
    for name in ("starts", "goals", "radii", "obstacles", "workspace", "robots"):
        if not hasattr(scenario, name):
            raise InputError(f"scenario: expected a planner.Scenario, got {type(scenario).__name__}")
    for name in ("headings", "durations", "speeds"):
        if not hasattr(controls, name):
            raise InputError(f"controls: expected planner.Controls (headings, durations, speeds), "
                             f"got {type(controls).__name__}")
    if isinstance(tol, (bool, np.bool_)) or not isinstance(tol, (int, float, np.integer, np.floating)):
        raise InputError(f"tol: expected a number, got {type(tol).__name__}")
    if not (np.isfinite(tol) and 0 <= tol < 1):
        raise InputError(f"tol: must be a finite number in [0, 1), got {float(tol)!r}")


def _check_static(scenario, local, report, pos, atol):
    """The checks of one zero-length row, reported as row 0."""
    zero = np.zeros(len(pos))
    _check_robot_pairs(scenario, local, report, 0, pos, zero, np.array([1.0, 0.0]), 0.0, atol)
    _check_disks(scenario, local, report, 0, pos, pos, atol)
    _check_polygons(scenario, local, report, 0, pos, pos, atol)
    _check_workspace(scenario, local, report, 0, pos, atol, "start")
