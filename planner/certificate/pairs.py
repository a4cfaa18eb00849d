"""Robot pairs in a straight row: the closed-form closest approach, the
candidate pairs (all of them, or a sweep across the heading for large
teams) and their check."""

from __future__ import annotations

import functools

import numpy as np

from ..deadline import Stage, check_deadline  # a clock, no planning code
from .report import _robot_label

#: Robot pairs processed at once, to bound memory for large teams.
_PAIR_CHUNK = 200_000


#: Above this many robots, pairs that cannot meet are discarded by a sweep first.
_ALL_PAIRS_UP_TO = 512


def _pair_min_distance(a: np.ndarray, s: np.ndarray, u: np.ndarray, T: float,
                       i: np.ndarray, j: np.ndarray):
    """Exact minimum over t in [0, T] of |(a_i - a_j) + (s_i - s_j) t u| and its argmin."""
    return _closest_approach(a[i] - a[j], s[i] - s[j], u, T)


def _closest_approach(d0, ds, u, T):
    """min over t in [0, T] of |d0 + ds t u| and its argmin: d0 (p, 2), ds (p,),
    u (2,) or (p, 2), T a number or (p,)."""
    along = (d0 * u).sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # clipped next
        t = np.where(ds != 0.0, -along / ds, 0.0)
    t = np.clip(t, 0.0, T) + 0.0  # + 0.0: never -0 (a report says t=0 either way round)
    d = d0 + (ds * t)[:, None] * u
    return np.hypot(d[:, 0], d[:, 1]), t


@functools.lru_cache(maxsize=4)
def _all_pairs(n: int):
    iu, ju = np.triu_indices(n, 1)
    iu.setflags(write=False)
    ju.setflags(write=False)
    return iu, ju


def _candidate_pairs(a, s, u, T, radii, tol, deadline, moving_apart=False):
    """Robot pairs (i < j) that can come within reach during the row, in chunks.

    With ``moving_apart`` only pairs with different speeds: two robots at the
    same speed (both standing still, say) keep their distance through the
    row, which the row before measured at its end.

    Small teams: every pair (so ``min_clearance`` is exact). Large teams: in a
    row every robot moves along the heading u, so its coordinate across u,
    w_i = a_i . u_perp, is fixed: two robots can touch only if |w_i - w_j| <
    r_i + r_j + tol, and only if their intervals along u, inflated by the
    radii, overlap. Robots are put in bands across u as wide as the largest
    such reach (partners are in the same or a neighbouring band) and ranked
    by where their interval starts; for each robot, the later-ranked robots
    of the three bands whose interval starts before its own ends are two
    ``searchsorted`` bounds. O(n log n + candidate pairs), memory linear.
    """
    n = len(a)
    if n <= _ALL_PAIRS_UP_TO:
        iu, ju = _all_pairs(n)
        if moving_apart:
            keep = s[iu] != s[ju]
            iu, ju = iu[keep], ju[keep]
        for lo in range(0, len(iu), _PAIR_CHUNK):
            yield iu[lo:lo + _PAIR_CHUNK], ju[lo:lo + _PAIR_CHUNK]
        return
    w = a @ np.array([-u[1], u[0]])
    along = a @ u
    ends = along + s * T
    lo_u = np.minimum(along, ends) - radii - tol
    hi_u = np.maximum(along, ends) + radii + tol
    width = (2.0 * float(radii.max()) + tol) * (1.0 + 1e-6)  # rounding never skips a band
    band = np.floor((w - w.min()) / width).astype(np.int64)
    by_start = np.argsort(lo_u, kind="stable")
    rank = np.empty(n, np.int64)
    rank[by_start] = np.arange(n)
    # robots ranked below `reach` start before robot i's interval ends
    reach = np.searchsorted(lo_u[by_start], hi_u, side="left")
    key = band * n + rank
    by_key = np.argsort(key)
    keys = key[by_key]
    # queries in key order (searchsorted is much faster on sorted queries)
    band, rank, reach = band[by_key], rank[by_key], reach[by_key]
    found_i, found_j = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)]
    for shift in (-1, 0, 1):
        first = np.searchsorted(keys, (band + shift) * n + rank + 1, side="left")
        last = np.searchsorted(keys, (band + shift) * n + reach, side="left")
        count = np.maximum(last - first, 0)
        total = np.cumsum(count)
        p = 0
        while p < n:
            check_deadline(deadline, Stage.CERTIFICATE)
            q = int(np.searchsorted(total, (total[p - 1] if p else 0) + _PAIR_CHUNK, side="right"))
            q = min(max(q, p + 1), n)
            c = count[p:q]
            i = by_key[np.repeat(np.arange(p, q), c)]
            j = by_key[np.repeat(first[p:q], c) + np.arange(len(i)) - np.repeat(np.cumsum(c) - c, c)]
            near = ((np.abs(w[i] - w[j]) < radii[i] + radii[j] + tol)
                    & (lo_u[i] < hi_u[j]) & (lo_u[j] < hi_u[i]))
            i, j = i[near], j[near]
            found_i.append(np.minimum(i, j))
            found_j.append(np.maximum(i, j))
            p = q
    i, j = np.concatenate(found_i), np.concatenate(found_j)
    if moving_apart:
        keep = s[i] != s[j]
        i, j = i[keep], j[keep]
    order = np.lexsort((j, i))  # the all-pairs order, so reports do not depend on n
    for lo in range(0, len(order), _PAIR_CHUNK):
        yield i[order[lo:lo + _PAIR_CHUNK]], j[order[lo:lo + _PAIR_CHUNK]]


def _pairs_checked(local) -> bool:
    """Whether robot pairs are measured: not for fewer than two robots, nor for
    large teams of point robots (never closer than 0: no pair can overlap)."""
    n = len(local.radii)
    return n >= 2 and (n <= _ALL_PAIRS_UP_TO or local.largest_radius > 0)


def _check_robot_pairs(scenario, local, report, k, a, s, u, T, tol, deadline=None, index=None):
    """Every pair of robots that can touch in row k, by the exact closed form:
    with ``index`` (a :class:`_ParkedIndex`) the pairs of a mover and a
    parked robot near it (tested for all rows at once) and the movers among
    themselves, else the candidate pairs of all robots."""
    if not _pairs_checked(local):
        return
    radii = local.radii
    # after the first row, a pair at equal speeds keeps the distance the row
    # before ended with (and measured)
    if index is None:
        tested = (_tested(i, j, a, s, u, T, radii) for i, j in
                  _candidate_pairs(a, s, u, T, radii, tol, deadline, moving_apart=k > 0))
    else:
        tested = index.tested(k)
    for i, j, gap, t in tested:
        if not len(i):
            continue
        report.work += len(i)
        report.clearance(gap.min())
        bad = np.flatnonzero(~(gap >= -tol))  # a gap that is not a number, too
        for p in bad[:report.room(len(bad))]:
            report.add(f"row {k}: {_robot_label(scenario, int(i[p]))} and "
                       f"{_robot_label(scenario, int(j[p]))} overlap by {report.length(-gap[p]):.3g} "
                       f"at t={t[p]:.6g} into the row")


def _tested(i, j, a, s, u, T, radii):
    """Pairs (i, j) of one row with their exact gaps and the times of closest approach."""
    dist, t = _pair_min_distance(a, s, u, T, i, j)
    return i, j, dist - radii[i] - radii[j], t
