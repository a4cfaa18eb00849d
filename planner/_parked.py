"""Which robots a row's movers can reach (the certificate's own index).

Used only by :mod:`planner.certificate`, and like it shares no code with the
planning modules. In a one-at-a-time or waves plan most robots stand still in
most rows. A robot that stands still keeps its position from the end of one
row it moves in to the start of the next (a *stay*, over a span of rows), so
in row k two robots can touch only if

* one moves in row k and its segment comes within reach of a stay of the
  other whose span holds k, or
* both move in row k, at different speeds, and their segments come within
  reach of each other (at equal speeds they keep their distance).

For the first, segments are covered by balls (a long move is cut in pieces,
so that its balls hug it) and the stays binned in a grid of square cells
twice as wide as the largest ball; each ball is compared only with the stays
of the 2 x 2 cells it overlaps. For the second, a sweep across each row's
heading (see :func:`_same_row_pairs`). The cost grows with the moves and the
robots near them, not with the robots times the rows.
"""

from __future__ import annotations

import numpy as np

#: A mover's segment is queried in pieces no longer than this many times its
#: reach (radius + largest radius + tolerances), at most _MAX_PIECES of them.
_PIECE_REACHES = 4.0
_MAX_PIECES = 256

#: At most this many grid cells along an axis (coarser cells, more candidates).
_MAX_CELLS = 4096

_NONE = np.zeros(0, np.int64)


def _stays(n, m, rows, movers, ends, starts):
    """Every robot's spans of rows standing still: robot (s,), first and one
    past the last row (s,), and the position (s, 2). Events (rows, movers,
    ends) are the (row, robot) entries with a non-zero speed, by row."""
    by_robot = np.lexsort((rows, movers))
    r, i, e = rows[by_robot], movers[by_robot], ends[by_robot]
    last = np.ones(len(i), dtype=bool)
    last[:-1] = i[1:] != i[:-1]
    after = np.where(last, m, np.roll(r, -1))  # the robot's next moving row
    first = np.full(n, m, dtype=np.int64)
    np.minimum.at(first, i, r)
    robot = np.concatenate([np.arange(n), i])
    lo = np.concatenate([np.zeros(n, np.int64), r + 1])
    hi = np.concatenate([first, after])
    pos = np.concatenate([starts, e])
    keep = lo < hi
    return robot[keep], lo[keep], hi[keep], pos[keep]


def _pieces(a, b, reach):
    """Balls covering each segment a_e b_e inflated by reach_e: the owning
    segment (p,), centres (p, 2), radii (p,)."""
    d = b - a
    length = np.hypot(d[:, 0], d[:, 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        count = np.where(reach > 0, np.ceil(length / (_PIECE_REACHES * reach)), 1.0)
    count = np.clip(np.nan_to_num(count, nan=1.0), 1, _MAX_PIECES).astype(np.int64)
    owner = np.repeat(np.arange(len(a)), count)
    within = np.arange(len(owner)) - np.repeat(np.cumsum(count) - count, count)
    frac = (within + 0.5) / count[owner]
    centre = a[owner] + frac[:, None] * d[owner]
    return owner, centre, 0.5 * length[owner] / count[owner] + reach[owner]


def _unique_pairs(x, y):
    """Pairs (x, y) without repeats, in their first order of (x, y)."""
    order = np.lexsort((y, x))
    x, y = x[order], y[order]
    new = np.ones(len(x), dtype=bool)
    new[1:] = (x[1:] != x[:-1]) | (y[1:] != y[:-1])
    return x[new], y[new]


def _grid_pairs(pa, ra, la, pb, lb):
    """Every (x, y) with point pb[y] within ra[x] of pa[x] and in the same
    layer (la, lb: integers), and some farther: a grid of square cells of side
    2 max(ra), so that each ball pa[x] overlaps at most 2 x 2 cells, in which
    the points are looked up (sorting and searchsorted, no Python loop)."""
    g = 2.0 * float(ra.max(initial=0.0))
    both = np.concatenate([pa, pb])
    lo, hi = both.min(axis=0) - g, both.max(axis=0) + g
    g = max(g, float((hi - lo).max()) / _MAX_CELLS)  # cell numbers stay small
    cb = np.floor((pb - lo) / g).astype(np.int64)
    first_cell = np.floor((pa - ra[:, None] - lo) / g).astype(np.int64)
    spill = np.floor((pa + ra[:, None] - lo) / g).astype(np.int64) > first_cell  # (p, 2)
    w = int(max(first_cell.max(initial=0), cb.max(initial=0))) + 2
    keys = (lb * w + cb[:, 0]) * w + cb[:, 1]
    order = np.argsort(keys, kind="stable")
    keys = keys[order]
    base = (la * w + first_cell[:, 0]) * w + first_cell[:, 1]
    by_base = np.argsort(base, kind="stable")  # sorted queries: searchsorted is much faster
    base, spill = base[by_base], spill[by_base]
    found_x, found_y = [_NONE], [_NONE]
    for dx, dy in ((0, 0), (1, 0), (0, 1), (1, 1)):
        q = base + (dx * w + dy)
        first = np.searchsorted(keys, q, side="left")
        count = np.searchsorted(keys, q, side="right") - first
        if dx:
            count[~spill[:, 0]] = 0
        if dy:
            count[~spill[:, 1]] = 0
        at = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
        found_x.append(np.repeat(by_base, count))
        found_y.append(order[np.repeat(first, count) + at])
    return np.concatenate(found_x), np.concatenate(found_y)


def _same_row_pairs(rows, headings, a, b, r, r_max, v, reach):
    """Pairs (x, y), x < y, of segments a b of one row at different speeds
    that can come within ``reach`` of touching. In a row every robot moves
    along the row's heading u, so its offset across u, w = a . u_perp, is
    fixed: two can touch only if |w_x - w_y| < r_x + r_y + reach, and only if
    their intervals along u, widened by the radii, overlap. Sorted by (row,
    w) in one array (rows spaced farther apart than any w), each segment's
    partners are the next ones up to w + 2 r_max + reach: one searchsorted."""
    h = headings[rows]
    cos, sin = np.cos(h), np.sin(h)
    w = cos * a[:, 1] - sin * a[:, 0]
    along_a, along_b = cos * a[:, 0] + sin * a[:, 1], cos * b[:, 0] + sin * b[:, 1]
    lo = np.minimum(along_a, along_b) - r - 0.5 * reach
    hi = np.maximum(along_a, along_b) + r + 0.5 * reach
    width = 2.0 * r_max + reach
    wmin = float(w.min())
    key = rows * (float(w.max()) - wmin + 2.0 * width + 1.0) + (w - wmin)
    width += 4.0 * float(np.finfo(float).eps) * float(np.abs(key).max(initial=0.0))  # the keys' rounding
    order = np.argsort(key, kind="stable")
    key = key[order]
    last = np.searchsorted(key, key + width, side="right")
    count = last - np.arange(len(key)) - 1
    x = np.repeat(np.arange(len(key)), count)
    y = x + 1 + np.arange(len(x)) - np.repeat(np.cumsum(count) - count, count)
    x, y = order[x], order[y]
    keep = ((rows[x] == rows[y]) & (v[x] != v[y]) & (lo[x] < hi[y]) & (lo[y] < hi[x])
            & (np.abs(w[x] - w[y]) <= r[x] + r[y] + reach))
    x, y = x[keep], y[keep]
    return np.minimum(x, y), np.maximum(x, y)


def near_pairs(starts, radii, m, rows, movers, speeds, a, b, checked, reach, headings):
    """The pairs a row can bring within reach of touching.

    Parameters
    ----------
    starts : (n, 2) positions before row 0; radii : (n,); m : number of rows.
    rows, movers, speeds : (e,) the events, (row, robot, speed) with a
        non-zero speed, by row.
    a, b : (e, 2) the mover's position at the start and end of its row.
    checked : (e,) bool, the events whose row's pairs are wanted (straight
        rows; turning rows are checked whole elsewhere).
    reach : extra reach added to every pair's radii (tolerances and rounding).
    headings : (m,) the rows' headings.

    Returns
    -------
    moving : (p,) pairs of events (e1 < e2) of the same row, at different speeds.
    parked : (q,) events, the robots parked near them (q,) and their
        positions (q, 2).
    """
    n = len(starts)
    ev = np.flatnonzero(checked)
    if not len(ev):
        return (_NONE, _NONE), (_NONE, _NONE, np.zeros((0, 2)))
    owner, centre, ball = _pieces(a[ev], b[ev], radii[movers[ev]] + float(radii.max()) + reach)
    moving = _same_row_pairs(rows[ev], headings, a[ev], b[ev], radii[movers[ev]],
                             float(radii.max()), speeds[ev], reach)
    moving = ev[moving[0]], ev[moving[1]]
    # a mover near a stay whose span holds its row
    robot, lo, hi, pos = _stays(n, m, rows, movers, b, starts)
    piece, stay = _grid_pairs(centre, ball, np.zeros(len(centre), np.int64), pos,
                              np.zeros(len(pos), np.int64))
    event = ev[owner[piece]]
    k = rows[event]
    near = ((lo[stay] <= k) & (k < hi[stay])
            & (np.hypot(*(centre[piece] - pos[stay]).T) <= ball[piece]))
    event, stay = _unique_pairs(event[near], stay[near])
    return moving, (event, robot[stay], pos[stay])
