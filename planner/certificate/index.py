"""The index of parked robots (:class:`_ParkedIndex`): when most robots
stand still in most rows, every pair that rows 1, 2, ... can bring together,
tested for all rows at once; and the row arithmetic it shares with the row
loop (:func:`_row_end`)."""

from __future__ import annotations

import numpy as np

from .. import _arcs, _parked
from ..deadline import Stage, check_deadline  # a clock, no planning code
from .pairs import _closest_approach


class _ParkedIndex:
    """Every pair that rows 1, 2, ... can bring together when most robots
    stand still in most rows (see :mod:`planner._parked`), tested by the
    exact closed form for all rows at once. The movers' segments are
    integrated here with the row loop's own arithmetic, so positions agree
    with it to the last bit."""

    def __init__(self, local, headings, durations, speeds, turn_rates, tol, deadline):
        m = len(headings)
        rows, movers = np.nonzero(speeds)  # by row
        v = local.scaled(speeds[rows, movers])
        steps = np.zeros((m, 2))
        for k in np.unique(rows):
            steps[k] = _row_step(float(headings[k]), float(turn_rates[k]), float(durations[k]))
        check_deadline(deadline, Stage.CERTIFICATE)
        a, b = _event_segments(local.starts, m, rows, movers, v, steps)
        cut = np.searchsorted(rows, np.arange(m + 1))
        self.finite = bool(np.isfinite(b).all())
        self._cut, self._movers, self._ends = cut, movers, b
        if not self.finite:
            return
        check_deadline(deadline, Stage.CERTIFICATE)
        radii = local.radii
        size = max(float(np.abs(b).max(initial=0.0)), local.reach)
        slack = 64.0 * float(np.finfo(float).eps) * size  # the distances' own rounding
        (e1, e2), (event, parked, where) = _parked.near_pairs(
            local.starts, radii, m, rows, movers, v, a, b,
            (turn_rates[rows] == 0.0) & (rows > 0), 2.0 * tol + slack, headings)
        # each pair as the all-pairs check orients it: i < j, d0 = a_i - a_j
        mover = movers[event]
        first = mover < parked
        sign = np.where(first, 1.0, -1.0)
        swap = movers[e1] > movers[e2]
        e1, e2 = np.where(swap, e2, e1), np.where(swap, e1, e2)
        k = np.concatenate([rows[e1], rows[event]])
        i = np.concatenate([movers[e1], np.where(first, mover, parked)])
        j = np.concatenate([movers[e2], np.where(first, parked, mover)])
        d0 = np.concatenate([a[e1] - a[e2], sign[:, None] * (a[event] - where)])
        ds = np.concatenate([v[e1] - v[e2], sign * v[event]])
        h = headings[k]
        dist, t = _closest_approach(d0, ds, np.stack([np.cos(h), np.sin(h)], axis=1), durations[k])
        order = np.lexsort((j, i, k))
        self.k, self.i, self.j, self.t = k[order], i[order], j[order], t[order]
        self.gap = (dist - radii[i] - radii[j])[order]

    def row_end(self, k, pos):
        """Row k's movers and where every robot ends the row (from ``pos``)."""
        lo, hi = self._cut[k], self._cut[k + 1]
        who = self._movers[lo:hi]
        end = pos.copy()
        end[who] = self._ends[lo:hi]
        return who, end

    def tested(self, k):
        """Row k's pairs (i < j) with their gaps and times, in the all-pairs order."""
        lo, hi = np.searchsorted(self.k, [k, k + 1])
        yield self.i[lo:hi], self.j[lo:hi], self.gap[lo:hi], self.t[lo:hi]


def _row_step(h, w, T) -> np.ndarray:
    """The motion of a unit-speed robot over a row (h, w, T), (2,)."""
    if w != 0.0:
        return _arcs.row_chord(h, w, T)
    u = np.array([np.cos(h), np.sin(h)])
    return np.array([T * u[0], T * u[1]])


def _row_end(a, s, h, w, T):
    """Where robots at ``a`` with speeds ``s`` end a row (h, w, T): the row
    loop's arithmetic (also the turning row's, in :mod:`planner._arcs`), for
    any subset of the robots."""
    with np.errstate(over="ignore", invalid="ignore"):
        end = s[:, None] * _row_step(h, w, T)[None, :]
        end += a
    return end


def _event_segments(starts, m, rows, movers, v, steps):
    """Start and end (e, 2) of every event (row, mover, speed v), each robot's
    events summed in row order from its start: one cumulative sum per robot,
    the same additions as the row loop's (a table where one robot moves far
    more often than the others is integrated row by row instead)."""
    n = len(starts)
    inc = v[:, None] * steps[rows]
    order = np.lexsort((rows, movers))  # by robot, then row
    who = movers[order]
    counts = np.bincount(who, minlength=n)
    width = int(counts.max(initial=0)) + 1
    a, b = np.empty((len(rows), 2)), np.empty((len(rows), 2))
    if n * width <= 4 * (len(rows) + n):
        slot = np.arange(len(who)) - (np.cumsum(counts) - counts)[who] + 1
        lanes = np.zeros((n, width, 2))
        lanes[:, 0] = starts
        lanes[who, slot] = inc[order]
        with np.errstate(over="ignore", invalid="ignore"):
            np.cumsum(lanes, axis=1, out=lanes)  # sequential along each robot's lane
        a[order], b[order] = lanes[who, slot - 1], lanes[who, slot]
        return a, b
    cut = np.searchsorted(rows, np.arange(m + 1))
    pos = starts.copy()
    for k in np.flatnonzero(cut[1:] > cut[:-1]):
        lo, hi = cut[k], cut[k + 1]
        a[lo:hi] = pos[movers[lo:hi]]
        with np.errstate(over="ignore", invalid="ignore"):
            b[lo:hi] = inc[lo:hi] + a[lo:hi]
        pos[movers[lo:hi]] = b[lo:hi]
    return a, b
