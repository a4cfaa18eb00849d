"""Waves: many robots at once, each close to its straight line.

A plan for swarms, between the optimal search (which, at hundreds of
robots, mostly proves that no optimal schedule exists) and one robot at a
time (whose cost grows with n). The robots move in *waves*: during wave w
the robots of W_w move from where they stand to their goals, the others
stand still, and the wave is one leg executed by the paper's controller:
the optimal steps of the wave's displacements, applied ``k`` times in a row
with durations T_j / k (k repetitions of the in-order schedule, a staircase
along the diagonal of the leg's box, so the leg is still time-optimal for its
own displacements).

Why that makes waves plannable without a search: after each repetition every
moving robot stands exactly on its straight segment s_i -> g_i, at the same
fraction of it, and within one repetition a robot travels at most
b_i T_w / k (T_w the wave's cost, at most the optimum T of all the robots
still to move), so it never strays farther than delta_i = b_i T / (2 k)
from that segment (a
point on a path of length L lies within L / 2 of one of its end points).
Hence, with x_i(s) = s_i + s (g_i - s_i):

* robot i may pass robot j standing at its start (its goal) when
  dist(s_j, segment_i) >= r_i + r_j + delta_i (dist(g_j, ...));
* robots i and j may move in the same wave when
  min_s |x_i(s) - x_j(s)| >= r_i + r_j + delta_i + delta_j;
* robot i may move at all when its segment keeps a disk of radius
  r_i + delta_i clear of the obstacles and walls.

These tests fix everything: "i passes j's start" means j moves no later than
i, "i passes j's goal" means i moves no later than j, and a conflicting pair
moves in different waves. The strongly connected components of that
precedence graph move together (a component holding a conflicting pair
cannot: its robots are *left over*); the components are given waves in
topological order, each the first wave not before its predecessors' that
holds none of its conflicting partners (a component with a conflict inside
leaves over its robot in most conflicts, until none is left). A robot left
over then joins a wave where it keeps its order with everybody it passes or
is passed by and conflicts with nobody, or moves alone (straight, so with no
drift) between two waves where it keeps that order; one that cannot stays at
its start, and so does everybody who must pass it there. The robots still
left over get waves of their own in a next round, around the others standing
at their goals, while rounds move somebody. The last ones get one-at-a-time
paths around everybody else (:mod:`planner.fallback.prioritized`) and follow
them corner to corner in rounds of waves, or one at a time when that stalls
or costs more; when no such paths are found, the waves give no plan.

The repetition count trades waves for control rows: a larger k lets robots
pass closer, so fewer waves (lower cost), but each wave has k eta_w rows.
The largest k whose plan fits the caller's row budget is kept (the
certificate's time grows with the rows). The same bound gives optimal plans
outright: when everybody fits in one wave, the in-order schedule repeated k
times is optimal (:func:`planner.optimal.straight_repetitions`, tried by
:func:`planner.optimal.solve_optimal` before its search). Every test above is
a bound, so the plan is collision-free by construction; the caller still
certifies it as a whole.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np

from .._arrays import read_only as _ro
from .._geometry import near_pairs, point_segment_distance as _point_segment_distance
from .._scene import MARGIN, JoinedObstacles, Obstacles as _Obstacles
from ..budget import Budget
from ..control.cost import CostModel
from ..control.plan import Leg, Piece, one_at_a_time_configs
from ..deadline import Stage, check_deadline
from ..errors import DeadlineExceeded
from ..problem.scenario import DiskObstacle, Scenario
from ..control.steps import StepPlan, optimal_steps
from .prioritized import plan_one_at_a_time

__all__ = ["WavesResult", "plan_waves", "REPETITIONS"]

#: Repetition counts tried (each wave uses at most this many; fewer when its
#: own optimum is below the whole plan's).
REPETITIONS = (4, 8, 16, 32, 64, 128)

#: At most this many control rows in a plan of waves (more rows cost the
#: certificate, the plan file and the hardware more than they gain).
MAX_ROWS = 4000

#: Waves of many robots a plan is expected to need (for choosing k).
WAVES_EXPECTED = 2


@dataclass(frozen=True)
class WavesResult:
    """A plan of waves, or why there is none.

    ``waves`` lists the robots of each wave (scenario order); ``left_over``
    the robots moved one at a time after them; ``legs`` and ``configs`` the
    chain (``configs[0]`` the starts, ``configs[-1]`` the goals);
    ``repetitions`` the k of the plan kept; ``cost`` its duration.
    """

    found: bool
    message: str
    legs: tuple[Leg, ...] = ()
    configs: tuple[np.ndarray, ...] = ()
    waves: tuple[tuple[int, ...], ...] = ()
    left_over: tuple[int, ...] = ()
    repetitions: int = 0
    cost: float = float("inf")
    tried: tuple[tuple[int, int, int, float, int], ...] = ()  #: (k, waves, left over, cost, rows)


# ------------------------------------------------------------------ geometry
class _Relations:
    """Distances between the robots' straight motions (minus the radii), for
    every pair close enough to matter at drift ``reach``: ``static`` (robot
    i's segment to the starts / goals j) and ``pairs`` (i and j moving
    together)."""

    def __init__(self, s: np.ndarray, g: np.ndarray, r: np.ndarray, reach: np.ndarray,
                 deadline: float | Budget | None):
        from scipy.spatial import cKDTree

        n = len(s)
        mid = 0.5 * (s + g)
        half = 0.5 * np.hypot(*(g - s).T)
        rmax = float(r.max(initial=0.0))
        # robot i vs robots standing at starts / goals: within half_i + r_i + r_max + reach_i
        self.static = []
        for pts in (s, g):
            tree = cKDTree(pts)
            lists = tree.query_ball_point(mid, half + r + rmax + reach)
            check_deadline(deadline, Stage.WAVES)
            counts = np.fromiter((len(x) for x in lists), int, n)
            i = np.repeat(np.arange(n), counts)
            j = np.fromiter((v for x in lists for v in x), int, int(counts.sum()))
            keep = i != j
            i, j = i[keep], j[keep]
            dist = _point_segment_distance(pts[j], s[i], g[i]) - r[i] - r[j]
            self.static.append((i, j, dist))
        # pairs moving together: both segments' midpoints within the sum of reaches
        i, j = near_pairs(mid, 2 * float((half + r + reach).max(initial=0.0)))
        check_deadline(deadline, Stage.WAVES)
        d0 = s[i] - s[j]
        w = (g[i] - g[j]) - d0
        dist = _point_segment_distance(np.zeros_like(d0), d0, d0 + w) - r[i] - r[j]
        self.pairs = (i, j, dist)


def _components(n: int, src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, int]:
    """Strongly connected components of the digraph src -> dst on n nodes:
    (label per node, component count)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    g = coo_matrix((np.ones(len(src)), (src, dst)), shape=(n, n)).tocsr()
    count, labels = connected_components(g, directed=True, connection="strong")
    return labels, count


def _schedule_waves(n: int, before_src: np.ndarray, before_dst: np.ndarray, pass_src: np.ndarray,
                    pass_dst: np.ndarray, conflict_i: np.ndarray, conflict_j: np.ndarray,
                    bad: np.ndarray, deadline: float | Budget | None) -> tuple[np.ndarray, np.ndarray]:
    """Waves for precedence edges ``before`` (src moves no later than dst),
    of which ``pass`` (dst passes src's start) keep a left-over src's
    dependants left over, and conflicting pairs. Returns (wave per robot, -1
    for left over; left-over mask)."""
    labels, count, bad = _left_over(n, before_src, before_dst, pass_src, pass_dst, conflict_i,
                                    conflict_j, bad, deadline)
    wave = _waves_in_order(n, labels, count, ~bad, before_src, before_dst, conflict_i, conflict_j,
                           deadline)
    return wave, bad


def _left_over(n: int, before_src: np.ndarray, before_dst: np.ndarray, pass_src: np.ndarray,
               pass_dst: np.ndarray, conflict_i: np.ndarray, conflict_j: np.ndarray, bad: np.ndarray,
               deadline: float | Budget | None) -> tuple[np.ndarray, int, np.ndarray]:
    """The robots left over (a copy of ``bad`` grown), and the strongly
    connected components of the others' precedence graph (label per robot,
    count): robots are left over, in each component with a conflicting pair
    inside, the one in most of its conflicts, and whoever passes a left-over
    robot's start, until no component holds a conflict."""
    bad = bad.copy()
    # A left-over robot stays at its start: whoever passes it is left over too.
    order_pass = np.argsort(pass_src, kind="stable")
    ps, pd = pass_src[order_pass], pass_dst[order_pass]
    starts_at = np.searchsorted(ps, np.arange(n + 1))

    def spread(seed_mask: np.ndarray) -> None:
        stack: list[int] = np.flatnonzero(seed_mask).tolist()
        while stack:
            b = stack.pop()
            for d in pd[starts_at[b]:starts_at[b + 1]]:
                if not bad[d]:
                    bad[d] = True
                    stack.append(int(d))

    spread(bad)
    for _ in range(n + 1):
        check_deadline(deadline, Stage.WAVES)
        keep = ~bad[before_src] & ~bad[before_dst]
        labels, count = _components(n, before_src[keep], before_dst[keep])
        # a component with a conflicting pair inside cannot move together
        ck = ~bad[conflict_i] & ~bad[conflict_j]
        inside = ck & (labels[conflict_i] == labels[conflict_j])
        if not inside.any():
            break
        # leave over, in each such component, the robot in most of its conflicts
        ends = np.concatenate([conflict_i[inside], conflict_j[inside]])
        deg = np.bincount(ends, minlength=n)
        cand = np.flatnonzero(deg)
        cand = cand[np.lexsort((cand, -deg[cand], labels[cand]))]
        first = np.concatenate([[True], labels[cand][1:] != labels[cand][:-1]])
        newly = np.zeros(n, bool)
        newly[cand[first]] = True
        bad |= newly
        spread(newly)
    return labels, count, bad


def _waves_in_order(n: int, labels: np.ndarray, count: int, good: np.ndarray, before_src: np.ndarray,
                    before_dst: np.ndarray, conflict_i: np.ndarray, conflict_j: np.ndarray,
                    deadline: float | Budget | None) -> np.ndarray:
    """The wave of each ``good`` robot (-1 for the others): the components
    ``labels`` in topological order of the precedence edges between them
    (Kahn's algorithm on the condensation), each in the first wave not
    before its predecessors' that holds none of its conflicting partners."""
    keep = good[before_src] & good[before_dst]
    cs, cd = labels[before_src[keep]], labels[before_dst[keep]]
    cross = cs != cd
    cs, cd = cs[cross], cd[cross]
    indeg = np.bincount(cd, minlength=count)
    out_order = np.argsort(cs, kind="stable")
    out_dst = cd[out_order]
    out_at = np.searchsorted(cs[out_order], np.arange(count + 1))
    members_order = np.argsort(labels, kind="stable")
    members_at = np.searchsorted(labels[members_order], np.arange(count + 1))
    ck = good[conflict_i] & good[conflict_j]
    ci = np.concatenate([conflict_i[ck], conflict_j[ck]])
    cj = np.concatenate([conflict_j[ck], conflict_i[ck]])
    nb_order = np.argsort(ci, kind="stable")
    nb = cj[nb_order]
    nb_at = np.searchsorted(ci[nb_order], np.arange(n + 1))
    wave = np.full(n, -1)
    earliest = np.zeros(count, int)
    comp_has_good = np.zeros(count, bool)
    comp_has_good[labels[good]] = True
    ready: list[int] = np.flatnonzero((indeg == 0) & comp_has_good).tolist()
    done = 0
    while ready:
        if done % 512 == 0:
            check_deadline(deadline, Stage.WAVES)
        c = ready.pop()
        done += 1
        members = members_order[members_at[c]:members_at[c + 1]]
        members = members[good[members]]
        taken: set[int] = set()
        for m in members:
            ws = wave[nb[nb_at[m]:nb_at[m + 1]]]
            taken.update(ws[ws >= 0].tolist())
        w = int(earliest[c])
        while w in taken:
            w += 1
        wave[members] = w
        for d in out_dst[out_at[c]:out_at[c + 1]]:
            earliest[d] = max(earliest[d], w)
            indeg[d] -= 1
            if indeg[d] == 0:
                ready.append(int(d))
    return wave


# ------------------------------------------------------------------ the plan
def _wave_leg(a: np.ndarray, b: np.ndarray, max_speeds: np.ndarray | None, k_max: int,
              full_cost: float) -> Leg:
    """The leg a -> b: its optimal steps applied k times (k at most k_max,
    fewer when the wave's own optimum is below ``full_cost``: a robot's
    drift bound b_i cost / (2 k) only has to stay below b_i full_cost / (2 k_max))."""
    steps = _leg_steps(a, b, max_speeds)
    k = max(1, int(np.ceil(k_max * steps.cost / full_cost - 1e-12))) if full_cost > 0 else 1
    if steps.eta <= 1:
        k = 1  # one heading: every robot moves on its straight segment
    one = [Piece(j, float(t) / k) for j, t in enumerate(steps.durations)]
    return Leg(a, b, steps, tuple(one * k))  # configurations are never changed in place


def _leg_steps(a: np.ndarray, b: np.ndarray, max_speeds: np.ndarray | None) -> StepPlan:
    """optimal_steps(a - b, max_speeds), computed on the moving robots only
    (robots standing still add no hull vertex and get speed 0 throughout:
    level, kink and bump 0); ``max_speeds`` None means all 1."""
    z = a - b
    moving = np.flatnonzero(np.any(z != 0, axis=1))
    if len(moving) == len(z):
        return optimal_steps(z, max_speeds)
    sub = optimal_steps(z[moving], None if max_speeds is None else max_speeds[moving])

    def spread(values, dtype):
        out = np.zeros(len(z), dtype)
        out[moving] = values
        out.setflags(write=False)
        return out

    z.setflags(write=False)
    return replace(sub, displacements=z, hull_robots=_ro(moving[sub.hull_robots]),
                   speed_level=spread(sub.speed_level, float),
                   speed_kink=spread(sub.speed_kink, sub.speed_kink.dtype),
                   speed_bump=spread(sub.speed_bump, float),
                   max_speeds=None if max_speeds is None else _ro(np.asarray(max_speeds, float)))


def plan_waves(scenario: Scenario, *, deadline: float | Budget | None, seed: int = 0,
               repetitions=REPETITIONS, max_rows: int = MAX_ROWS, fits=None,
               model: CostModel | None = None) -> WavesResult:
    """A chain of waves for ``scenario``, the cheapest over ``repetitions``.

    Rounds: the robots left over by one round's waves (standing at their
    starts, everyone else at their goals) get waves of their own in the next
    round, around the others as standing disks, while a round still moves
    somebody; the last ones left move one at a time.

    Parameters
    ----------
    scenario : Scenario
    deadline : float or Budget or None
        ``time.perf_counter()`` value or :class:`planner.budget.Budget`;
        raises :class:`DeadlineExceeded` (stage ``waves``) past it.
    seed : int
        For the one-at-a-time part.
    repetitions : sequence of int
        Repetition counts k to try, largest first; the first plan found with
        at most ``max_rows`` control rows is kept.
    max_rows : int
        Plans with more control rows are not kept (their certificate, plan
        file and execution cost more).
    fits : callable, optional
        ``fits(sizes)``, sizes a list of (rows, moving robots) per leg:
        whether such a plan may be kept (say, whether the certificate can
        check it in time); k whose waves of many robots alone would not fit
        are not tried.
    model : CostModel, optional
        How plans are ranked (:mod:`planner.control.cost`; default: their
        duration). With the duration, the first k that gives a plan is kept
        (larger k is never slower); when the model charges for switches or
        rotations (k eta rows per wave), every k is tried by the deadline and
        the cheapest plan under the model is kept.

    Examples
    --------
    >>> import time
    >>> from planner import Scenario
    >>> sc = Scenario.from_arrays([[0, 0], [1, 0], [5, 0]], [[0, 2], [1, 2], [5, -2]], radii=0.3)
    >>> res = plan_waves(sc, deadline=time.perf_counter() + 5)
    >>> res.found, [list(w) for w in res.waves], res.left_over
    (True, [[0, 1, 2]], ())
    """
    t0 = time.perf_counter()
    if scenario.n_robots == 0:
        return WavesResult(False, "no robots")
    best: WavesResult | None = None
    best_score = float("inf")
    tried: list[tuple[int, int, int, float, int]] = []
    reasons: list[str] = []
    # Larger k: less drift, fewer waves, more rows; the first plan within
    # max_rows from the top is kept. A wave of many robots has about k eta
    # rows (most of the hull), and plans have a few such waves: k whose
    # WAVES_EXPECTED waves would pass max_rows are skipped.
    eta = optimal_steps(scenario.displacements, scenario.max_speeds).eta
    ks = sorted({int(k) for k in repetitions if int(k) >= 1}, reverse=True)
    ks = [k for k in ks if WAVES_EXPECTED * k * eta <= max_rows] or ks[-1:]
    if fits is not None:
        n = scenario.n_robots
        ks = [k for k in ks if fits([(k * eta, n)] * WAVES_EXPECTED)] or ks[-1:]
    for k in ks:
        try:
            res = _rounds(scenario, k, deadline, seed)
        except DeadlineExceeded:
            if tried:
                break
            raise
        rows = sum(len(leg.schedule) for leg in res.legs)
        tried.append((k, len(res.waves), len(res.left_over), res.cost, rows))
        reasons.append(f"k={k}: " + (f"{rows} rows" if res.found else res.message))
        if res.found and rows <= max_rows and (fits is None or fits(_sizes(res.legs))):
            if model is None or model.is_time:
                best = res
                break
            score = model.cost_of_legs(res.legs)
            if score < best_score:
                best, best_score = res, score
    if best is None:
        return WavesResult(False, f"no plan of waves that fits ({'; '.join(reasons)})",
                           tried=tuple(tried))
    # under a work limit the plan says nothing that depends on the machine
    by_work = isinstance(deadline, Budget) and deadline.by_work
    took = "" if by_work else f" (found in {time.perf_counter() - t0:.3g} s)"
    return replace(best, tried=tuple(tried), message=best.message + took)


def _sizes(legs: Sequence[Leg]) -> list[tuple[int, int]]:
    """(rows, moving robots) of each leg."""
    return [(len(leg.schedule), int(np.any(leg.start != leg.goal, axis=1).sum())) for leg in legs]


#: Rounds of waves before the rest move one at a time.
MAX_ROUNDS = 8


def _rounds(scenario: Scenario, k: int, deadline: float | Budget | None, seed: int) -> WavesResult:
    """Rounds of waves at repetition count k, then the rest along
    one-at-a-time paths (many at a time where they can)."""
    chain = _Chain(scenario, k)
    try:
        return _rounds_of(chain, scenario, k, deadline, seed)
    except _TooManyLegs:
        return WavesResult(False, f"more than {chain.max_legs} legs", repetitions=k)


def _rounds_of(chain: _Chain, scenario: Scenario, k: int, deadline: float | Budget | None,
               seed: int) -> WavesResult:
    G = np.array(scenario.goals, float)
    active = np.flatnonzero(np.any(np.array(scenario.starts, float) != G, axis=1))
    rounds = 0
    while len(active) and rounds < MAX_ROUNDS:
        rounds += 1
        check_deadline(deadline, Stage.WAVES)
        moved = chain.round(active, G, deadline)
        if not moved.any():
            break
        active = active[~moved]
    how: str | None = ""
    if len(active):
        how = _tail(chain, active, deadline, seed)
        if how is None:
            return WavesResult(False, f"{len(active)} robots left over after {rounds} rounds and "
                                      f"no one-at-a-time order for them", waves=tuple(chain.waves),
                               left_over=tuple(active.tolist()), repetitions=k)
    waves = chain.waves
    sizes = ", ".join(str(len(x)) for x in waves[:8]) + (", ..." if len(waves) > 8 else "")
    message = (f"{len(waves)} waves" + (f" ({sizes} robots)" if waves else "")
               + f" in {rounds} round(s) at {k} repetitions"
               + (f", {len(chain.alone)} robots alone between them" if chain.alone else "")
               + (f", then {len(active)} robots {how}" if len(active) else ""))
    return WavesResult(True, message, tuple(chain.legs), tuple(chain.configs), tuple(waves),
                       tuple(int(i) for i in active), k, chain.cost)


#: A chain holds at most max(MIN_LEGS, LEG_ENTRIES / n) legs (each stores
#: two configurations of n robots; the plan file lists them).
LEG_ENTRIES = 4_000_000
MIN_LEGS = 64


class _TooManyLegs(Exception):
    """The chain outgrew its leg budget (internal: the attempt is dropped)."""


class _Chain:
    """The chain being built: configurations in the scene's coordinates (so
    the last one is the goals exactly) and the legs between them."""

    def __init__(self, scenario: Scenario, k: int):
        self.scenario = scenario
        self.k = k
        self.local = scenario.centered()
        self.origin = np.asarray(scenario.frame.origin, float)
        self.r = np.array(self.local.radii, float)
        self.b = np.array(self.local.max_speeds, float)
        self.speeds = None if np.all(self.b == 1.0) else self.b
        self.margin = MARGIN * self.local.scale
        self.pos = np.array(scenario.starts, float)
        self.pos.setflags(write=False)
        self.configs: list[np.ndarray] = [self.pos]
        self.legs: list[Leg] = []
        self.waves: list[tuple[int, ...]] = []  #: the robots of each wave
        self.alone: list[tuple[int, ...]] = []  #: the robots moving alone between them
        # every leg stores two configurations: bound the memory for big teams
        self.max_legs = max(MIN_LEGS, LEG_ENTRIES // max(scenario.n_robots, 1))
        self.static: dict[str, _Obstacles] = {}  # the scene's own obstacles, shared by copies

    def copy(self) -> "_Chain":
        out = object.__new__(_Chain)
        out.__dict__.update(self.__dict__)
        for name in ("configs", "legs", "waves", "alone"):
            setattr(out, name, list(getattr(self, name)))
        return out

    @property
    def cost(self) -> float:
        return float(sum(leg.cost for leg in self.legs))

    def append(self, nxt: np.ndarray, k: int, full_cost: float, members: np.ndarray | None = None,
               is_wave: bool = False) -> None:
        if len(self.legs) >= self.max_legs:
            raise _TooManyLegs
        nxt.setflags(write=False)
        self.legs.append(_wave_leg(self.pos, nxt, self.speeds, k, full_cost))
        self.pos = nxt
        self.configs.append(nxt)
        if members is not None:
            (self.waves if is_wave else self.alone).append(tuple(int(i) for i in members))

    def round(self, active: np.ndarray, target: np.ndarray, deadline: float | Budget | None) -> np.ndarray:
        """One round of waves moving robots ``active`` from where they stand to
        ``target`` (n, 2), the others standing as disks; which of them moved."""
        parked = np.setdiff1d(np.arange(len(self.pos)), active)
        here = self.pos - self.origin  # the scene's own reference point, as everywhere
        there = target - self.origin
        r, b = self.r, self.b
        disks = tuple(DiskObstacle(here[j], r[j]) for j in parked if r[j] > 0)
        if "static" not in self.static:  # made once for the chain and its copies (a map's thousands)
            self.static["static"] = _Obstacles(self.local, deadline=deadline, stage=Stage.WAVES)
        obstacles = JoinedObstacles(self.static["static"], _Obstacles(self.local, disks))
        s, g = here[active], there[active]
        cost = optimal_steps(s - g, b[active]).cost
        delta = b[active] * cost / (2.0 * self.k) + self.margin  # drift bound of each robot
        groups, left = _one_round(s, g, r[active], delta, obstacles, self.margin, deadline)
        for members, is_wave in groups:
            members = active[members]
            nxt = self.pos.copy()
            nxt[members] = target[members]
            self.append(nxt, self.k if is_wave else 1, cost, members, is_wave)
        return ~left


#: Rounds along the left-over robots' paths, per corner of the longest path.
TAIL_ROUNDS_PER_CORNER = 3


def _tail(chain: _Chain, rest: np.ndarray, deadline: float | Budget | None, seed: int) -> str | None:
    """Move the robots ``rest`` to their goals along one-at-a-time paths
    (planned around everybody else standing): in rounds of waves from
    corner to corner where that works and is cheaper, else one at a time.
    Extends ``chain``; says how, or None when there are no such paths."""
    scenario, pos = chain.scenario, chain.pos
    others = np.setdiff1d(np.arange(scenario.n_robots), rest)
    obstacles = tuple(scenario.obstacles) + tuple(
        DiskObstacle(pos[j], scenario.radii[j]) for j in others if scenario.radii[j] > 0)
    robots = tuple(replace(scenario.robots[i], start=pos[i], goal=scenario.goals[i]) for i in rest)
    sub = replace(scenario, robots=robots, obstacles=obstacles)
    found = plan_one_at_a_time(sub, deadline=deadline, seed=seed)
    if not found.found:
        return None
    plain = chain.copy()
    for cfg in one_at_a_time_configs(sub, found.moves)[1:]:
        full = plain.pos.copy()
        full[rest] = cfg
        plain.append(full, 1, 0.0)
    if found.stepped_aside:  # a robot's one path is not all it does: one at a time
        chain.__dict__.update(plain.__dict__)
        return "one at a time"
    # the same paths, many robots at a time: each round moves whoever can to its next corner
    pts = []
    for path in found.paths:
        if path is None:  # found: every robot has its path
            return None
        p = np.asarray(path.points, float)
        keep = np.concatenate([[True], np.any(p[1:] != p[:-1], axis=1)])
        pts.append(p[keep])
    hop = np.zeros(len(rest), int)
    last = np.array([len(p) - 1 for p in pts])
    attempt = chain.copy()
    try:
        for _ in range(TAIL_ROUNDS_PER_CORNER * int(last.max(initial=0)) + 2):
            todo = np.flatnonzero(hop < last)
            if not len(todo):
                break
            target = attempt.pos.copy()
            target[rest[todo]] = [pts[q][hop[q] + 1] for q in todo]
            moved = attempt.round(rest[todo], target, deadline)
            if not moved.any():
                break
            hop[todo[moved]] += 1
    except _TooManyLegs:
        hop[:] = -1  # dropped: one at a time
    if np.all(hop == last) and attempt.cost < plain.cost:
        chain.__dict__.update(attempt.__dict__)
        return "along detours, many at a time"
    chain.__dict__.update(plain.__dict__)
    return "one at a time"


def _one_round(s: np.ndarray, g: np.ndarray, r: np.ndarray, delta: np.ndarray, obstacles: _Obstacles | JoinedObstacles,
               margin: float, deadline: float | Budget | None) -> tuple[list[tuple[np.ndarray, bool]], np.ndarray]:
    """One round: waves, then the robots they leave over inserted one by one
    between them where they can go alone (straight, so with no drift).

    Returns the groups in order, each (members, whether a wave), indices
    into this round's robots, and the mask of robots still left over."""
    n = len(s)
    rel = _Relations(s, g, r, delta, deadline)
    (si, sj, sd), (gi, gj, gd) = rel.static
    hit_s, hit_g = sd < delta[si], gd < delta[gi]
    pi, pj, pdist = rel.pairs
    conflict = pdist < delta[pi] + delta[pj]
    blocked = ~obstacles.clear(s, g, r + delta, 0.0)
    # "i passes j's start": j no later than i; "i passes j's goal": i no later than j
    before_src = np.concatenate([sj[hit_s], gi[hit_g]])
    before_dst = np.concatenate([si[hit_s], gj[hit_g]])
    wave, left = _schedule_waves(n, before_src, before_dst, sj[hit_s], si[hit_s], pi[conflict],
                                 pj[conflict], blocked, deadline)
    alone_ok = obstacles.clear(s, g, r + margin, 0.0)
    pos, singleton = _place_alone(n, rel, delta, margin, wave, (pi[conflict], pj[conflict]),
                                  left & ~blocked, left & alone_ok, deadline)
    # Somebody left at its start for good blocks whoever passes it there.
    drift = np.where(singleton, margin, delta)
    while True:
        stuck = np.isnan(pos)
        passes = stuck[sj] & ~stuck[si] & (sd < drift[si])
        if not passes.any():
            break
        pos[si[passes]] = np.nan
    groups: list[tuple[np.ndarray, bool]] = []
    for x in np.unique(pos[~np.isnan(pos)]):
        members = np.flatnonzero(pos == x)
        if singleton[members[0]]:  # unrelated robots may share a place: still one at a time
            groups.extend((members[q:q + 1], False) for q in range(len(members)))
        else:
            groups.append((members, True))
    return groups, np.isnan(pos)


def _place_alone(n: int, rel: _Relations, delta: np.ndarray, margin: float, wave: np.ndarray,
                 conflict: tuple[np.ndarray, np.ndarray], may_join: np.ndarray, may_go_alone: np.ndarray,
                 deadline: float | Budget | None) -> tuple[np.ndarray, np.ndarray]:
    """Places on the time line for the robots the waves left over: wave w
    sits at w; a robot joins a wave when it keeps its order with everybody it
    passes or is passed by (at its drift) and conflicts with nobody in it,
    else it moves alone (straight: no drift) at a fraction between two waves
    where it keeps that order; NaN where neither works. Passes repeat while
    they place somebody (a placed robot frees those that pass its start).
    Returns the places and the mask of robots moving alone."""
    pos = np.where(wave >= 0, wave.astype(float), np.nan)
    singleton = np.zeros(n, bool)
    last_wave = float(wave.max(initial=-1))
    by = {}
    for name, (i, j, d) in (("s", rel.static[0]), ("g", rel.static[1])):
        o = np.argsort(i, kind="stable")
        by[name, "mover"] = (j[o], d[o], np.searchsorted(i[o], np.arange(n + 1)))
        o = np.argsort(j, kind="stable")
        by[name, "point"] = (i[o], d[o], np.searchsorted(j[o], np.arange(n + 1)))
    ci, cj = conflict
    both_i, both_j = np.concatenate([ci, cj]), np.concatenate([cj, ci])
    o = np.argsort(both_i, kind="stable")
    partners, partners_at = both_j[o], np.searchsorted(both_i[o], np.arange(n + 1))

    def bounds(i, own):
        """[lo, hi] over placed robots, i drifting by ``own``: the latest
        place of those i must not move before and the earliest of those it
        must not move after (-1 and inf when none); a bound set by a wave
        may be met."""
        lo, hi = [-1.0], [np.inf]
        for name in ("s", "g"):
            pts, d, at = by[name, "mover"]
            sl = slice(at[i], at[i + 1])
            j = pts[sl][d[sl] < own]  # i passes their start (they first) / goal (they after)
            (lo if name == "s" else hi).append(j)
            movers, d, at = by[name, "point"]
            sl = slice(at[i], at[i + 1])
            j = movers[sl]
            j = j[d[sl] < np.where(singleton[j], margin, delta[j])]  # they pass i's start / goal
            (hi if name == "s" else lo).append(j)
        out = []
        for side, pick in ((lo, np.max), (hi, np.min)):
            idx = np.concatenate([np.asarray(x, int) for x in side[1:]]) if len(side) > 1 else np.zeros(0, int)
            x = pos[idx] if len(idx) else np.zeros(0)
            x = x[~np.isnan(x)]
            out.append(float(pick(x)) if len(x) else side[0])
        return out

    todo = list(np.flatnonzero((may_join | may_go_alone) & np.isnan(pos)))
    while todo:
        placed_any = False
        rest = []
        for count, i in enumerate(todo):
            if count % 256 == 0:
                check_deadline(deadline, Stage.WAVES)
            lo, hi = bounds(i, delta[i]) if may_join[i] else (0.0, -1.0)
            taken = pos[partners[partners_at[i]:partners_at[i + 1]]]
            w = max(np.ceil(lo), 0.0)
            while w <= min(hi, last_wave) and (w in taken or (w == lo and not _is_wave_place(lo, pos, singleton))
                                              or (w == hi and not _is_wave_place(hi, pos, singleton))):
                w += 1.0
            if w <= min(hi, last_wave):
                pos[i] = w
                placed_any = True
                continue
            lo, hi = bounds(i, margin) if may_go_alone[i] else (0.0, -1.0)
            top = min(hi, np.floor(lo) + 1.0)  # between two waves
            if top > lo:
                pos[i] = 0.5 * (lo + top)
                singleton[i] = True
                placed_any = True
                continue
            rest.append(i)
        if not placed_any:
            break
        todo = rest
    return pos, singleton


def _is_wave_place(x: float, pos: np.ndarray, singleton: np.ndarray) -> bool:
    """Whether place x is held by a wave (robots moving together may meet
    their order bounds with equality) rather than a robot alone."""
    return bool(np.any((pos == x) & ~singleton))
