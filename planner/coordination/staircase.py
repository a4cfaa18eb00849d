"""Staircases in the coordination box, exactly: the schedule of a staircase
and back, leg checks counted against the budget, a free staircase that uses
each axis once (searched depth-first over axis orders), and the shortcut
that replaces sub-staircases by ones of fewer legs. Plain numpy: the OMPL
search (:mod:`planner.coordination.search`) runs on these."""

from __future__ import annotations

import numpy as np

from ..budget import Budget, past
from ..control.plan import Piece
from ..errors import InputError
from .space import CoordinationSpace

__all__ = ["schedule_from_corners", "corners_from_schedule"]


def schedule_from_corners(corners) -> tuple[Piece, ...]:
    """Pieces of a staircase (m + 1, eta): one per leg, same-axis legs merged."""
    corners = np.asarray(corners, dtype=float)
    pieces: list[Piece] = []
    for a, b in zip(corners[:-1], corners[1:]):
        d = b - a
        moved = np.flatnonzero(d)
        if len(moved) == 0:
            continue
        if len(moved) > 1 or d[moved[0]] < 0:
            raise InputError("corners: not a monotone axis-aligned staircase")
        j = int(moved[0])
        if pieces and pieces[-1].step == j:
            pieces[-1] = Piece(j, pieces[-1].duration + float(d[j]))
        else:
            pieces.append(Piece(j, float(d[j])))
    return tuple(pieces)


def corners_from_schedule(schedule, eta: int) -> np.ndarray:
    """The staircase (m + 1, eta) that applies ``schedule`` from tau = 0."""
    out = np.zeros((len(schedule) + 1, eta))
    for q, p in enumerate(schedule):
        out[q + 1] = out[q]
        out[q + 1, p.step] += p.duration
    return out



class _LegChecks:
    """Exact leg checks on one coordination space, counted (each charged
    to ``budget`` as :attr:`CoordinationSpace.leg_check_units` says)."""

    def __init__(self, space: CoordinationSpace, budget: Budget):
        self.space = space
        self.budget = budget
        self.n = 0
        self.units = space.leg_check_units

    def contact(self, p: np.ndarray, axis: int, sign: float) -> float:
        self.n += 1
        self.budget.charge(self.units)
        return self.space._first_contact(p, axis, sign)[0]

    def free(self, p: np.ndarray, axis: int, length: float) -> bool:
        return self.contact(p, axis, 1.0) >= length - self.space.leg_slack


def _staircase(legs: _LegChecks, a: np.ndarray, b: np.ndarray, budget: int, first=None, rank=None):
    """A free staircase a -> b (a <= b) using each moving axis once.

    Depth-first over axis orders; the point after a set of axes is fixed by
    the set, so dead sets are remembered. ``first`` is tried first (it
    merges with the leg before); with ``rank`` (see :func:`_shortcut`) the
    other axes in the order of the turn from the leg before. Returns
    corners (without ``a``) or None.
    """
    d = b - a
    axes = [int(j) for j in np.flatnonzero(d > 0)]
    if not axes:
        return []
    if first in axes:
        axes.remove(first)
        axes.insert(0, first)
    dead: set[frozenset] = set()
    spent = 0
    path: list[np.ndarray] = []

    def dfs(p, done: frozenset, prev):
        nonlocal spent
        if len(done) == len(axes):
            return True
        order = [j for j in axes if j not in done]
        if rank is not None and prev is not None:
            order.sort(key=lambda j: rank([prev, j]))
        if prev in order:  # keep going along the same axis if it is still open
            order.remove(prev)
            order.insert(0, prev)
        for j in order:
            nxt = done | {j}
            if nxt in dead or spent >= budget:
                continue
            spent += 1
            if legs.free(p, j, d[j]):
                q = p.copy()
                q[j] = b[j]
                path.append(q)
                if dfs(q, nxt, j):
                    return True
                path.pop()
            dead.add(nxt)
        return False

    if dfs(a.copy(), frozenset(), first):
        path[-1] = b.copy()
        return path
    return None


def _shortcut(legs: _LegChecks, corners: np.ndarray, deadline: Budget, budget: int,
              patience: int = 3, rank=None) -> np.ndarray:
    """Fewer legs: replace sub-staircases by free ones using each axis once.

    From each corner i, scan k = i + 2, i + 3, ... and keep the farthest k
    whose sub-staircase i -> k can be replaced by fewer legs (each new leg
    checked exactly); stop scanning after ``patience`` failed attempts in a
    row. Such passes repeat while they improve; then one pass tries every k
    from the far end down (slower, finds long shortcuts), time permitting.

    ``rank`` (a function of the sequence of axes the legs run along, e.g.
    the rotation a field needs for those headings) vetoes a replacement that
    ranks the staircase higher, the legs on either side included (their
    turns change too): fewer legs, never more rotation.
    """
    pts = [c.copy() for c in corners]

    def legs_between(i, k):
        return len(schedule_from_corners(np.array(pts[i:k + 1])))

    def lower(i, k, sub) -> bool:
        if rank is None:
            return True  # fewer legs: checked before the staircase was searched
        lo, hi = max(i - 1, 0), min(k + 2, len(pts))
        old = [p.step for p in schedule_from_corners(np.array(pts[lo:hi]))]
        new = [p.step for p in schedule_from_corners(np.array(pts[lo:i + 1] + sub + pts[k + 1:hi]))]
        return rank(new) <= rank(old) + 1e-12

    def one_pass(farthest_first: bool) -> bool:
        nonlocal pts
        improved = False
        i = 0
        while i < len(pts) - 2 and not past(deadline):
            prev = None
            if i > 0:
                dd = pts[i] - pts[i - 1]
                prev = int(np.argmax(dd)) if dd.max() > 0 else None
            best, fails = None, 0
            ks = range(len(pts) - 1, i + 1, -1) if farthest_first else range(i + 2, len(pts))
            for k in ks:
                if past(deadline):
                    break
                if np.count_nonzero(pts[k] - pts[i] > 0) >= legs_between(i, k):
                    continue
                sub = _staircase(legs, pts[i], pts[k], budget, first=prev, rank=rank)
                if sub is not None:
                    if lower(i, k, sub):  # fewer legs that rank higher are no failure
                        best, fails = (k, sub), 0
                        if farthest_first:
                            break
                elif not farthest_first:
                    fails += 1
                    if fails >= patience:
                        break
            if best is not None:
                k, sub = best
                pts = pts[: i + 1] + sub + pts[k + 1:]
                improved = True
            i += 1
        return improved

    # Cheap forward passes first, then one thorough farthest-first pass.
    while not past(deadline) and one_pass(False):
        pass
    one_pass(True)
    return np.array(pts)


def _canonical_staircase(points: np.ndarray) -> np.ndarray:
    """Turn a monotone polyline into a staircase (axes in index order per segment)."""
    out = [points[0]]
    for a, b in zip(points[:-1], points[1:]):
        p = a.copy()
        for j in np.flatnonzero(b != a):
            p = p.copy()
            p[j] = b[j]
            out.append(p)
    return np.array(out)
