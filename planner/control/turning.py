"""A field that turns at a bounded rate (the paper's Sec. V-2: u' = w, |w| <= W).

The paper's plans switch the heading instantly. On hardware the field turns
at most W rad/s, so between two rows of headings h_a and h_b the table needs
a rotation row. Because u and -u with negated speeds are the same motion,
the next heading is taken as h_a + delta with delta = h_b - h_a folded into
[-pi/2, pi/2): no switch needs more than pi/2 of rotation, and the heading
stays continuous.

Two ways to spend the rotation time:

* **stop and turn** (:func:`stop_and_turn`): speeds 0 while rotating. Always
  available, and as collision-free as the instant-jump table (nobody moves
  while the field turns).
* **move while turning** (:func:`move_while_turning`): during a rotation row
  robot i moves with a constant speed e_i along the rotating heading, a
  circular arc whose chord is e_i c_k (c_k = integral of u over the
  rotation). The headings and the rotations stay; a linear program picks
  e_ik in [-b_i, b_i], the straight rows' durations T_j and per-robot
  displacements d_ij (|d_ij| <= b_i T_j) that reach every goal in the least
  total time. Blends lam * LP + (1 - lam) * stop-and-turn (the feasible set
  is convex) move the paths continuously back towards the certified table;
  :func:`plan_for_field` keeps the fastest blend the certificate accepts
  (lam = 1, else a bisection). The walls are linear constraints of the LP
  (row ends, and the exact extent of each rotation's arcs); obstacles and
  other robots are left to the certificate.

:func:`plan_for_field` also chooses among schedules by their total time with
rotations (cyclic shifts and the reverse of the paper's in-order schedule,
and the search's schedule), since rotation time, not the number of
switches, is what the hardware pays. The instant-jump optimum stays the
lower bound; the gap to it is reported.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, replace
from typing import Callable, Protocol, Sequence

import numpy as np

from .._enum import Choice
from .. import budget as split
from ..budget import Amount, Budget, past
from ..errors import DeadlineExceeded
from .cost import CostModel, check_rate as _check_rate, fold_angle, reduced_angle, rotation_time
from .plan import Controls, Piece, heading_integral
from ..result import Plan, Status
from ..problem.scenario import Scenario

__all__ = ["TurnMode", "TurningResult", "stop_and_turn", "move_while_turning", "plan_for_field", "retarget",
           "rotation_time"]

#: Best-ranked schedules (by stop-and-turn time) also tried moving while turning.
MWT_CANDIDATES = 3

class Verdict(Protocol):
    """What a certifier returns: ``ok``, else the ``violations`` found."""

    @property
    def ok(self) -> bool: ...

    @property
    def violations(self) -> Sequence[object]: ...


#: The independent exact certificate (:func:`planner.certificate.certify`),
#: handed in by the caller (the pipeline): control/ stays below it.
Certify = Callable[..., Verdict]

#: Seconds to budget for loading scipy's LP solver on first use.
SOLVER_LOAD_S = 0.5

#: Certificate calls spent on blends of the move-while-turning LP with
#: stop-and-turn: lam = 1, then bisection towards the certified lam = 0.
BISECTIONS = 6


class TurnMode(Choice):
    """How a turning table spends its rotation rows."""

    STOP_AND_TURN = "stop-and-turn"
    MOVE_WHILE_TURNING = "move-while-turning"


def stop_and_turn(controls: Controls, max_turn_rate: float,
                  initial_heading: float | None = None) -> Controls:
    """The instant-jump table ``controls`` with a rotation row (speeds 0, rate
    +-W) before each change of heading, each rotation at most pi/2.

    Straight rows whose heading is reached as h + pi get negated speeds (the
    same motion). Zero-duration rows are dropped.

    Examples
    --------
    >>> import numpy as np
    >>> ctl = Controls([0.0, 3 * np.pi / 4], [1.0, 1.0], [[1.0], [1.0]])
    >>> out = stop_and_turn(ctl, 2.0)
    >>> out.turn_rates.tolist(), out.speeds[:, 0].tolist()
    ([0.0, -2.0, 0.0], [1.0, 0.0, -1.0])
    >>> bool(np.allclose(out.displacement(), ctl.displacement()))
    True
    """
    rate = _check_rate(max_turn_rate)
    keep = controls.durations > 0
    n = controls.speeds.shape[1]
    heads, durs, speeds, rates = [], [], [], []
    prev = reduced_angle(initial_heading)
    for h, T, v in zip(controls.headings[keep], controls.durations[keep], controls.speeds[keep]):
        h = float(h)
        if prev is None:
            at = h
        else:
            delta = float(fold_angle(h - prev))
            if delta != 0.0:
                w = rate if delta > 0 else -rate
                heads.append(prev)
                durs.append(abs(delta) / rate)
                speeds.append(np.zeros(n))
                rates.append(w)
            at = prev + (w * (abs(delta) / rate) if delta != 0.0 else 0.0)
        flip = -1.0 if np.cos(at - h) < 0 else 1.0
        heads.append(at)
        durs.append(float(T))
        speeds.append(flip * v)
        rates.append(0.0)
        prev = at
    return Controls(heads, durs, np.array(speeds).reshape(len(heads), n), rates)


#: Arc extremes are measured on this many points per rotation row; the
#: sampling error (at most r (1 - cos(sweep / 2 / ARC_SAMPLES))) is added as
#: a margin, so walls respected in the LP are respected by the exact arcs.
ARC_SAMPLES = 256


def _lp_move_while_turning(table: Controls, max_speeds: np.ndarray, time_limit: float, box=None,
                           target=None):
    """Solve the LP of :func:`move_while_turning` on a stop-and-turn table
    (or any table whose rotations are kept), for the displacement ``target``
    (n, 2; default the table's own).

    ``box`` (lo, hi), each (n, 2): the offsets from its start each robot's
    centre must stay within (the walls); kept at every row boundary and, in
    rotation rows, over the whole arc. Returns (T, d, e) for the straight
    rows (T (m,), d (n, m)) and the rotation rows (e (n, r)), or None when
    the solver fails or times out.
    """
    from scipy.optimize import linprog
    from scipy.sparse import coo_matrix, csr_matrix, hstack, identity, kron, vstack

    turning = table.turn_rates != 0
    S, R = np.flatnonzero(~turning), np.flatnonzero(turning)
    n, m, r, K = table.speeds.shape[1], len(S), len(R), len(table)
    if r == 0 or m == 0:
        return None
    u = np.stack([np.cos(table.headings[S]), np.sin(table.headings[S])], axis=1)  # (m, 2)
    c = heading_integral(table.headings[R], table.turn_rates[R], table.durations[R]).reshape(r, 2)
    # (n, 2): by default the motion the stop-and-turn table makes
    target = table.displacement() if target is None else np.asarray(target, dtype=float).reshape(n, 2)
    nv = m + n * m + n * r
    # Variables: T (m), d (n*m, robot-major), e (n*r, robot-major).
    eye_n = identity(n, format="csr")
    A_eq = vstack([hstack([coo_matrix((n, m)), kron(eye_n, coo_matrix(u[:, a][None, :])),
                           kron(eye_n, coo_matrix(c[:, a][None, :]))]) for a in (0, 1)]).tocsr()
    b_eq = np.concatenate([target[:, 0], target[:, 1]])
    # |d_ij| <= b_i T_j  <=>  +-d_ij - b_i T_j <= 0
    bT = kron(coo_matrix(max_speeds[:, None]), identity(m))  # (n*m, m)
    zeros_e = coo_matrix((n * m, n * r))
    blocks = [hstack([-bT, identity(n * m), zeros_e]), hstack([-bT, -identity(n * m), zeros_e])]
    rhs = [np.zeros(2 * n * m)]
    if box is not None:
        lo, hi = (np.asarray(x, dtype=float).reshape(n, 2) for x in box)
        # Column of each (robot, table row) among the variables.
        slot = np.empty(K, dtype=int)
        slot[S], slot[R] = np.arange(m), np.arange(r)
        base = np.where(turning, m + n * m, m)[None, :] + np.arange(n)[:, None] * np.where(turning, r, m)[None, :]
        cols = (base + slot[None, :]).ravel()
        select = csr_matrix((np.ones(n * K), (np.arange(n * K), cols)), shape=(n * K, nv))
        direction = np.zeros((K, 2))
        direction[S], direction[R] = u, c
        after, before = np.tril(np.ones((K, K))), np.tril(np.ones((K, K)), -1)
        # Extremes of each rotation's unit arc C(t), t in [0, tau], per axis.
        t = np.linspace(0.0, 1.0, ARC_SAMPLES + 1)[None, :] * table.durations[R][:, None]
        arc = heading_integral(table.headings[R][:, None], table.turn_rates[R][:, None], t)
        sweep = np.abs(table.turn_rates[R] * table.durations[R])
        pad = (1.0 - np.cos(0.5 * sweep / ARC_SAMPLES)) / np.abs(table.turn_rates[R])
        lo_arc, hi_arc = arc.min(axis=1) - pad[:, None], arc.max(axis=1) + pad[:, None]  # (r, 2)
        e_col = (m + n * m + np.arange(n)[:, None] * r + np.arange(r)[None, :]).ravel()
        for a in (0, 1):
            pos_after = kron(eye_n, csr_matrix(after * direction[:, a][None, :])) @ select
            blocks += [pos_after, -pos_after]
            rhs += [np.repeat(hi[:, a], K), -np.repeat(lo[:, a], K)]
            start_of = kron(eye_n, csr_matrix((before * direction[:, a][None, :])[R])) @ select
            for ext in (lo_arc[:, a], hi_arc[:, a]):
                bulge = csr_matrix((np.tile(ext, n), (np.arange(n * r), e_col)), shape=(n * r, nv))
                blocks += [start_of + bulge, -(start_of + bulge)]
                rhs += [np.repeat(hi[:, a], r), -np.repeat(lo[:, a], r)]
    A_ub = vstack(blocks).tocsr()
    b_ub = np.concatenate(rhs)
    bounds = ([(0, None)] * m + [(None, None)] * (n * m)
              + [(-b, b) for b in np.repeat(max_speeds, r)])
    cost = np.concatenate([np.ones(m), np.zeros(n * m + n * r)])
    res = linprog(cost, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq, bounds=bounds, method="highs",
                  options={"time_limit": max(time_limit, 1e-3), "primal_feasibility_tolerance": 1e-10,
                           "dual_feasibility_tolerance": 1e-10})
    if res.status != 0 or res.x is None:
        return None
    x = res.x
    return x[:m], x[m:m + n * m].reshape(n, m), x[m + n * m:].reshape(n, r)


def move_while_turning(table: Controls, max_speeds, *, blend: float = 1.0,
                       time_limit: float = 5.0, box=None) -> Controls | None:
    """A stop-and-turn ``table`` whose robots move during the rotation rows.

    Parameters
    ----------
    table : Controls
        A table from :func:`stop_and_turn` (its rotations and headings are kept).
    max_speeds : array_like (n,)
        Speed bounds b_i.
    blend : float in (0, 1]
        lam: the result is lam * (LP optimum) + (1 - lam) * ``table``.
    time_limit : float
        Seconds for the LP.
    box : (lo, hi), optional
        Each (n, 2): the offsets from its start that robot i's centre must
        stay within (walls shrunk by the radius), along the arcs too.

    Returns
    -------
    Controls or None
        Same total displacement as ``table`` (up to rounding) and no longer;
        None if there is nothing to gain (no rotation) or the LP failed.
    """
    b = np.asarray(max_speeds, dtype=float).reshape(-1)
    found = _lp_move_while_turning(table, b, time_limit, box)
    return None if found is None else _blend(table, found, b, blend)


def _blend(table: Controls, found, b: np.ndarray, blend: float, target=None) -> Controls:
    """lam * (LP optimum ``found``) + (1 - lam) * ``table`` as a control table
    (its rotation rows' speeds: lam times the LP's), closed onto ``target``
    (default the table's displacement)."""
    T_lp, d_lp, e_lp = found
    turning = table.turn_rates != 0
    S, R = np.flatnonzero(~turning), np.flatnonzero(turning)
    T0 = table.durations[S]
    d0 = (table.speeds[S] * T0[:, None]).T  # (n, m)
    T = blend * T_lp + (1 - blend) * T0
    d = blend * d_lp + (1 - blend) * d0
    e = np.clip(blend * e_lp, -b[:, None], b[:, None])
    with np.errstate(divide="ignore", invalid="ignore"):
        v = np.where(T[None, :] > 0, d / T[None, :], 0.0)
    v = np.clip(v, -b[:, None], b[:, None])
    speeds = np.array(table.speeds, dtype=float)
    durations = np.array(table.durations, dtype=float)
    speeds[S] = v.T
    durations[S] = T
    speeds[R] = e.T
    out = Controls(table.headings, durations, speeds, table.turn_rates)
    out = _close_goal_gap(out, table.displacement() if target is None else target, b)
    keep = (out.durations > 0) | turning
    return Controls(out.headings[keep], out.durations[keep], out.speeds[keep], out.turn_rates[keep])


def _close_goal_gap(ctl: Controls, target: np.ndarray, b: np.ndarray) -> Controls:
    """Remove the LP's rounding residual: each robot's minimum-norm correction
    over the rows where it has speed to spare (rows of positive duration)."""
    chord = heading_integral(ctl.headings, ctl.turn_rates, ctl.durations).reshape(-1, 2)  # (K, 2)
    residual = target - ctl.speeds.T @ chord  # (n, 2)
    speeds = np.array(ctl.speeds)
    live = ctl.durations > 0
    for i in np.flatnonzero(np.abs(residual).max(axis=1) > 0):
        room = live & (np.abs(speeds[:, i]) < b[i])
        M = chord[room].T  # (2, k)
        if M.shape[1] == 0:
            continue
        dv = np.linalg.lstsq(M, residual[i], rcond=None)[0]  # the minimum-norm correction
        speeds[room, i] = np.clip(speeds[room, i] + dv, -b[i], b[i])
    return Controls(ctl.headings, ctl.durations, speeds, ctl.turn_rates)


#: Factors by which :func:`retarget` may stretch the straight rows (their
#: robots then have speed to spare for the correction), tried in turn.
STRETCH = (1.0, 1.02, 1.05, 1.1, 1.2, 1.35, 1.5)

#: Seconds for :func:`retarget`'s linear program (a few rows of a few robots).
RETARGET_LP_S = 0.05


def retarget(table: Controls, target, max_speeds, tol: float, lp: bool = True) -> Controls | None:
    """``table`` (rotation rows and headings kept) corrected to make the
    displacement ``target`` (n, 2) to within ``tol``: each robot's
    minimum-norm speed correction, over the straight rows stretched by the
    least factor in :data:`STRETCH` that leaves the speed for it. When
    none does (an error across the last headings, robots at top speed), the
    least-time table with the same headings and rotations that makes
    ``target`` (the linear program of :func:`move_while_turning`: straight
    rows' durations and displacements, speeds while turning), once scipy's
    solver is loaded and ``lp``; None when that fails too. A closed loop uses it to
    keep following a move-while-turning table from a measured position.

    Examples
    --------
    >>> import numpy as np
    >>> ctl = Controls([0.0, 0.0], [1.0, 1.0], [[1.0], [0.0]], [0.0, 1.0])
    >>> out = retarget(ctl, [[1.1, 0.0]], [1.0], 1e-9)  # robot at top speed: rows stretch
    >>> bool(np.allclose(out.displacement(), [[1.1, 0.0]])), round(float(out.durations[0]), 2)
    (True, 1.1)
    """
    b = np.asarray(max_speeds, dtype=float).reshape(-1)
    target = np.asarray(target, dtype=float).reshape(-1, 2)
    straight = table.turn_rates == 0
    for s in STRETCH:
        durations = np.where(straight, table.durations * s, table.durations)
        speeds = np.where(straight[:, None], table.speeds / s, table.speeds)
        out = _close_goal_gap(Controls(table.headings, durations, speeds, table.turn_rates), target, b)
        if np.max(np.hypot(*(out.displacement() - target).T), initial=0.0) <= tol:
            return out
    if not lp or "scipy.optimize" not in sys.modules:  # loading it would take a replan's period
        return None
    table = _with_turn_ends(table)
    found = _lp_move_while_turning(table, b, RETARGET_LP_S, target=target)
    if found is None:
        return None
    out = _blend(table, found, b, 1.0, target)
    return out if np.max(np.hypot(*(out.displacement() - target).T), initial=0.0) <= tol else None


def _with_turn_ends(table: Controls) -> Controls:
    """``table`` with a straight row of no duration at both ends of every
    rotation row that has none there: the linear program of
    :func:`retarget` may give them time (a correction along the heading a
    turn starts or ends at, where the rows next to it move along others);
    :func:`_blend` drops the ones it leaves at zero.

    >>> ctl = Controls([0.0], [0.5], [[1.0]], [2.0])
    >>> out = _with_turn_ends(ctl)
    >>> out.turn_rates.tolist(), out.durations.tolist(), out.end_headings.tolist()
    ([0.0, 2.0, 0.0], [0.0, 0.5, 0.0], [0.0, 1.0, 1.0])
    """
    n = table.speeds.shape[1]
    h, d, w, ends = table.headings, table.durations, table.turn_rates, table.end_headings
    rows: list[tuple[float, float, np.ndarray, float]] = []
    for k in range(len(table)):
        if w[k] != 0 and not (rows and rows[-1][3] == 0 and rows[-1][0] == h[k]):
            rows.append((float(h[k]), 0.0, np.zeros(n), 0.0))
        rows.append((float(h[k]), float(d[k]), table.speeds[k], float(w[k])))
        if w[k] != 0 and not (k + 1 < len(table) and w[k + 1] == 0 and h[k + 1] == ends[k]):
            rows.append((float(ends[k]), 0.0, np.zeros(n), 0.0))
    return Controls([r[0] for r in rows], [r[1] for r in rows], np.array([r[2] for r in rows]),
                    [r[3] for r in rows])


#: Multiples of the side step's least-cost angle sqrt(c W) that
#: :func:`side_step` tries (c: the seconds its worst robot needs across the
#: last heading at top speed), and the slack on its row's duration.
SIDE_ANGLES = (1.0, 0.5, 2.0)
SIDE_SLACK = 1.25


def side_step(table: Controls, target, max_speeds, max_turn_rate: float,
              tol: float) -> Controls | None:
    """``table`` with a small turn at its end (delta, at ``max_turn_rate``)
    and a short straight row at the heading it reaches, corrected by
    :func:`retarget` to make ``target`` within ``tol``: the cheapest way
    to correct an error of a few millimetres across the last heading. A
    full turn to the optimal steps' heading costs up to pi / 2 / W;
    turning delta costs delta / W plus the row, c / sin(delta) for an
    error that takes c seconds across, least near delta = sqrt(c W).
    The fastest of the angles tried (by stretching only: no linear
    program, a dozen of which would not fit in a replan), or None."""
    b = np.asarray(max_speeds, dtype=float).reshape(-1)
    target = np.asarray(target, dtype=float).reshape(-1, 2)
    if not len(table):
        return None
    end = float(table.end_headings[-1])
    along, normal = np.array([np.cos(end), np.sin(end)]), np.array([-np.sin(end), np.cos(end)])
    residual = target - table.displacement()
    c = float(np.max(np.abs(residual @ normal) / b))
    # a row at the last heading first, for when the table has none to stretch
    base = Controls([end], [SIDE_SLACK * float(np.max(np.abs(residual @ along) / b))],
                    np.zeros((1, len(b))))
    best: Controls | None = None
    for k in SIDE_ANGLES:
        delta = min(k * np.sqrt(c * max_turn_rate), np.pi / 2)
        for sign in (1.0, -1.0) if delta > 0 else ():
            extra = Controls([end, end + sign * delta],
                             [delta / max_turn_rate, SIDE_SLACK * c / np.sin(delta)],
                             np.zeros((2, len(b))), [sign * max_turn_rate, 0.0])
            for head in ([table], [table, base]):
                out = retarget(Controls.concatenate(head + [extra]), target, b, tol, lp=False)
                if out is not None and (best is None or out.total_time < best.total_time):
                    best = out
    return best


@dataclass(frozen=True)
class TurningResult:
    """What :func:`plan_for_field` compared (seconds)."""

    instant_cost: float  #: the chosen schedule with instant jumps
    rotation_time: float
    stop_and_turn_cost: float
    move_while_turning_cost: float | None  #: best certified blend; None if none
    mode: TurnMode
    blend: float
    candidates: int  #: schedules compared


def _move_while_turning_certified(scenario: Scenario, st_table: Controls, b: np.ndarray,
                                  budget: Budget, certify: Certify):
    """(table, mode, blend): the fastest certified blend of the LP optimum
    with ``st_table`` (lam = 1 first, then bisection between the largest
    accepted and the smallest rejected lam), or ``st_table`` itself."""
    final, mode, used = st_table, TurnMode.STOP_AND_TURN, 0.0
    left = budget.seconds_left
    # Loading the LP solver takes about half a second the first time: with
    # less time left than that, keep stop-and-turn rather than overrun
    # (planner.solve imports it before its clock starts).
    if "scipy.optimize" not in sys.modules and left < SOLVER_LOAD_S:
        return final, mode, used
    # The LP is one unit of work per table entry; it runs only when that fits.
    lp_work = len(st_table) * st_table.speeds.shape[1]
    if left <= 0 or budget.work_left < lp_work:
        return final, mode, used
    budget.charge(lp_work)
    found = _lp_move_while_turning(st_table, b, min(left, 1e6), _wall_box(scenario))
    if found is None:
        return final, mode, used
    lam, good, bad = 1.0, 0.0, None
    for _ in range(BISECTIONS):
        if past(budget):
            break
        cand = _blend(st_table, found, b, lam)
        if not cand.total_time < final.total_time * (1 - 1e-9):
            break
        if _certified(certify, scenario, cand, budget):
            final, mode, used, good = cand, TurnMode.MOVE_WHILE_TURNING, lam, lam
            if bad is None:
                break
        else:
            bad = lam
        lam = 0.5 * (good + bad)
    return final, mode, used


def _certified(certify: Certify, scenario: Scenario, table: Controls,
               deadline: "float | Budget") -> bool:
    """The certificate's verdict, False when it runs out of time."""
    try:
        return certify(scenario, table, deadline=deadline).ok
    except DeadlineExceeded:
        return False


def _wall_box(scenario: Scenario):
    """Per-robot offsets from its start that keep its disk inside the walls."""
    ws = scenario.workspace
    if ws is None:
        return None
    r = scenario.radii[:, None]
    lo = np.array([ws.xmin, ws.ymin])[None, :] + r - scenario.starts
    hi = np.array([ws.xmax, ws.ymax])[None, :] - r - scenario.starts
    return lo, hi


def _first_grace(budget: Budget) -> Amount:
    """The overrun the stop-and-turn certificate of the plan in hand may use:
    :data:`planner.budget.TURNING_SHARE` of the limit (this stage's share,
    which a loaded machine's instant stages may have eaten into), at least
    :data:`planner.budget.CERT_GRACE`. That table is as collision-free as the
    certified instant plan (nobody moves while the field turns): a plan in
    hand is not thrown away for want of its re-check."""
    whole = budget.initial
    return Amount(max(split.CERT_GRACE.seconds, split.TURNING_SHARE * whole.seconds),
                  max(split.CERT_GRACE.work, split.TURNING_SHARE * whole.work))


def _candidate_tables(plan: Plan) -> list[tuple[tuple[Piece, ...], Controls]]:
    """(schedule, table) pairs: the plan's own, and for a plan of one set of
    optimal steps the cyclic shifts of the in-order schedule and their
    reverses."""
    tables = [(plan.schedule, plan.controls)]
    steps = plan.steps
    if plan.legs or steps.eta < 2:
        return tables
    for first in range(steps.eta):
        order = list(range(first, steps.eta)) + list(range(first))
        for seq in (order, order[::-1]):
            if seq == list(range(steps.eta)):
                continue
            sched = tuple(Piece(j, float(steps.durations[j])) for j in seq)
            tables.append((sched, Controls.from_schedule(steps, sched)))
    return tables


def plan_for_field(plan: Plan, *, certify: Certify, time_limit: float = 1.0,
                   budget: Budget | None = None) -> Plan:
    """The certified plan ``plan`` made executable by a field that turns at
    most ``scenario.field.max_turn_rate`` rad/s.

    Candidates (the plan's table; for optimal plans also the cyclic shifts and
    reverses of the in-order schedule that the certificate accepts) are
    ranked by their stop-and-turn time, rotations included. The best
    ``MWT_CANDIDATES`` are then tried moving while turning (blends of the LP
    optimum, each certified); the fastest certified table wins. The reported
    stop-and-turn time is that of the schedule finally used. The result's status is
    ``feasible`` when rotations add time (``optimality_gap`` is the gap to
    the instant-jump optimum, the lower bound), ``stats.extra["field"]``
    holds a :class:`TurningResult` as a mapping.

    Stop-and-turn of the plan's own table is always computed, and certified
    within the budget plus :data:`planner.budget.TURNING_SHARE` of the limit
    (this stage's share, which the instant stages may have overrun; a plan
    of many rotations that cannot be certified even then is ``not_found``);
    the other candidates and the LP only within the budget.
    ``budget`` (:mod:`planner.budget`) replaces ``time_limit``. ``certify``
    is the independent certificate (:func:`planner.certificate.certify`,
    called as ``certify(scenario, table, deadline=...)``): the caller hands
    it in, so that control/ never imports it; every table this returns has
    passed it.
    """
    scenario = plan.scenario
    settings = scenario.field
    if settings is None or settings.max_turn_rate is None or not plan.success:
        return plan
    model = CostModel.of(scenario)
    t0 = time.perf_counter()
    budget = Budget.of(float(time_limit)) if budget is None else budget
    W, H = settings.max_turn_rate, settings.initial_heading
    b = scenario.max_speeds
    instant = replace(scenario, field=None)  # candidates are instant-jump tables
    ranked = []
    for k, (schedule, table) in enumerate(_candidate_tables(plan)):
        if k and past(budget):
            break
        if k and not _certified(certify, instant, table, budget):
            continue
        ranked.append((model.cost(table), k, schedule, table))  # its stop-and-turn time
    ranked.sort(key=lambda item: (item[0], item[1]))
    #: (total time, rank, schedule, instant table, stop-and-turn, final, mode, blend)
    best: tuple[float, int, tuple[Piece, ...], Controls, Controls, Controls, TurnMode, float] | None = None
    for rank, (_, _, schedule, table) in enumerate(ranked[:MWT_CANDIDATES]):
        if rank and past(budget):
            break
        st_table = stop_and_turn(table, W, H)
        if not rank:
            try:
                cert = certify(scenario, st_table, deadline=budget.extended(_first_grace(budget)))
            except DeadlineExceeded:
                return replace(plan, status=Status.NOT_FOUND, message=f"the stop-and-turn table "
                               f"({len(st_table)} rows) could not be certified within "
                               f"{budget.describe()} ({plan.message})")
            if not cert.ok:  # cannot happen for a certified instant table; never claim it
                return replace(plan, status=Status.NOT_FOUND, message=f"stop-and-turn table "
                               f"rejected by the certificate: {cert.violations[0]}")
        elif not _certified(certify, scenario, st_table, budget):
            continue
        final, mode, lam = _move_while_turning_certified(scenario, st_table, b, budget, certify)
        if best is None or model.cost(final) < best[0] * (1 - 1e-12):
            best = (model.cost(final), rank, schedule, table, st_table, final, mode, lam)
    if best is None:  # rank 0 returns or sets it: never; a failure as data, not a claim
        return replace(plan, status=Status.NOT_FOUND, message="no stop-and-turn candidate")
    _, _, schedule, chosen, st_table, final, mode, used_blend = best
    mwt_cost = final.total_time if mode is TurnMode.MOVE_WHILE_TURNING else None
    rot = rotation_time(chosen, W, H)
    result = TurningResult(float(chosen.total_time), rot, float(st_table.total_time),
                           mwt_cost, mode, used_blend, len(ranked))
    extra = dict(plan.stats.extra)
    extra["field"] = {"max_turn_rate": W, "initial_heading": H, "instant_cost": result.instant_cost,
                      "lower_bound": plan.steps.cost, "rotation_time": rot,
                      "stop_and_turn_cost": result.stop_and_turn_cost,
                      "move_while_turning_cost": mwt_cost, "mode": mode.value, "blend": used_blend,
                      "candidates": result.candidates, "time_s": time.perf_counter() - t0}
    switches = int(np.count_nonzero(final.turn_rates))
    stats = replace(plan.stats, time_s=plan.stats.time_s + time.perf_counter() - t0,
                    switches=switches, extra=extra)
    gap = final.total_time / plan.steps.cost - 1.0 if plan.steps.cost else 0.0
    status = plan.status if final.total_time <= plan.steps.cost * (1 + 1e-12) else Status.FEASIBLE
    message = (f"{mode.value} at max_turn_rate {W:g} rad/s: {final.total_time:.6g} s with "
               f"{rot:.3g} s of rotation, {100 * gap:.1f}% above the instant-jump optimum "
               f"{plan.steps.cost:.6g} s (stop-and-turn {st_table.total_time:.6g} s; {plan.message})")
    return replace(plan, status=status, message=message, schedule=tuple(schedule), controls=final,
                   stats=stats)
