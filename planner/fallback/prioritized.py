"""One robot at a time: a decoupled, prioritized plan that exists far more
often than an optimal one.

The model allows speed 0, so a plan may move one robot while the others are
parked: a control row with heading along the moving robot's path segment,
its speed 1 and every other speed 0. Robot i then only has to avoid the
static obstacles and the parked disks (robots not yet moved at their
starts, robots already moved at their goals), a single-robot shortest path
problem (:mod:`planner.fallback.roadmap`).

Which robot goes first matters: a robot parked at its goal may wall off
another's only way, a robot waiting at its start may block a third. The
order is built greedily (move any robot whose way is open, in a priority
order, until none is left or none can move). Four cheap priority orders
come first, each in a share of the time: a topological order of what the
free paths ask (a free path over j's start asks for j first, over j's goal
for j after; cycles broken as for a small feedback arc set), the one that
moves early the robots whose starts lie on the others' free paths and late
those whose goals do, the index order, and that one reversed (an order its
share stops is not thrown away: before the last gets all that is left, the
one furthest on resumes); then the robots stuck in the last attempt are put
first and the rest shuffled, for a few orders or until the deadline. When
the first order works, the second runs too, in its share, and its plan is
kept when it takes no longer: plans of one duration may differ in order
only, and the sweep (:mod:`planner.fallback.sweep`), which follows the
order, can fare far better along one of them.

Everything here is vectorized per robot; the robots parked on each free
path are found once for all (:meth:`Roadmap.blockers`), so a robot whose
free path is open costs a lookup; one that is blocked first tries a bend
around the disks in its way, then one A* search on the roadmap (its blocked
nodes and edges kept up to date as robots move) and one string pulling, so
n robots cost O(n) searches when the first order works.
"""

from __future__ import annotations

import heapq
import time
from dataclasses import dataclass

import numpy as np

from ..control.cost import CostModel
from ..control.plan import Controls
from .._geometry import point_segment_distance
from .roadmap import Path, Roadmap
from ..problem.scenario import Scenario
from ..deadline import over, past
from ..budget import Budget, as_budget

__all__ = ["PrioritizedResult", "plan_one_at_a_time", "one_at_a_time_controls"]

#: Orders tried before giving up (each after the first reshuffles the rest).
MAX_ORDERS = 8

#: Share of the time left each of the first, cheap orders (the priority
#: order, the index order, the priority order reversed) may use; the
#: reshuffled orders after them share all that is left.
ORDER_SHARE = 0.3

#: A stuck robot asks at most this many robots parked on its free path to
#: step aside, each to a free lattice node within ASIDE_REACH steps of it
#: (the ASIDE_SPOTS nearest tried).
ASIDE_BLOCKERS = 8
ASIDE_REACH = 12
ASIDE_SPOTS = 12

#: A parked-aware search first looks only this far (times the free path
#: length, plus a few lattice steps), then, when nobody can move, everywhere.
DETOUR_LIMIT = 4.0


@dataclass(frozen=True)
class PrioritizedResult:
    """A one-at-a-time plan, or why there is none.

    ``paths[i]`` is robot i's polyline (scenario order) and ``order`` the
    order in which robots move; ``free_paths[i]`` is robot i's path with
    nobody else present (its length bounds from above what robot i needs
    alone). ``found`` is False when no order worked (``message`` says why);
    ``orders_tried`` counts the priority orders tried.
    """

    found: bool
    message: str
    paths: tuple[Path | None, ...]
    order: tuple[int, ...]
    free_paths: tuple[Path | None, ...]
    orders_tried: int
    time_s: float
    max_speeds: np.ndarray | None = None  # (n,), each robot's top speed b_i; None: all 1
    #: Every move in turn, (robot, path): one per robot, or more when robots
    #: stepped aside (a robot parked in another's way moves off it and back).
    moves: tuple = ()

    @property
    def stepped_aside(self) -> bool:
        """Whether some robot moved more than once (stepped aside for another)."""
        return len(self.moves) > len(self.order)

    def _speed(self, i: int) -> float:
        return 1.0 if self.max_speeds is None else float(self.max_speeds[i])

    @property
    def cost(self) -> float:
        """Total duration: the moving robot always goes at its top speed."""
        if not self.found:
            return float("inf")
        return float(sum(p.length / self._speed(i) for i, p in self.moves))

    def controls(self, n_robots: int) -> Controls:
        return one_at_a_time_controls([p for _, p in self.moves], [i for i, _ in self.moves], n_robots,
                                      self.max_speeds)


def one_at_a_time_controls(paths, robots, n_robots: int, max_speeds=None) -> Controls:
    """The control table moving ``robots[k]`` along ``paths[k]`` in turn at
    its top speed (``max_speeds``, (n_robots,), default 1), the others at
    speed 0; collinear consecutive segments of one robot share a row.

    Examples
    --------
    >>> from planner.fallback.roadmap import Path
    >>> ctl = one_at_a_time_controls([Path([[0, 0], [1, 0], [2, 0], [2, 1]], 3.0)], [1], 2)
    >>> ctl.durations.tolist(), ctl.speeds.tolist()
    ([2.0, 1.0], [[0.0, 1.0], [0.0, 1.0]])
    """
    heads, durs, who = [], [], []
    for path, i in zip(paths, robots):
        d = np.diff(path.points, axis=0)
        length = np.hypot(d[:, 0], d[:, 1])
        d, length = d[length > 0], length[length > 0]
        if not len(d):
            continue
        h = np.arctan2(d[:, 1], d[:, 0])
        # merge runs of the same heading (string pulling leaves few)
        new = np.concatenate([[True], np.abs(np.diff(h)) > 1e-12])
        run = np.cumsum(new) - 1
        heads.append(h[new])
        durs.append(np.bincount(run, weights=length))
        who.append(np.full(int(new.sum()), i))
    if not heads:
        return Controls(np.zeros(0), np.zeros(0), np.zeros((0, n_robots)))
    head, dur, mover = np.concatenate(heads), np.concatenate(durs), np.concatenate(who)
    top = np.ones(n_robots) if max_speeds is None else np.asarray(max_speeds, float)
    speeds = np.zeros((len(head), n_robots))
    speeds[np.arange(len(head)), mover] = top[mover]
    return Controls(head, dur / top[mover], speeds)


def _first_order(roadmap: Roadmap, free: list[Path], scenario: Scenario) -> np.ndarray:
    """Robots whose starts block others' free paths first, whose goals do last."""
    import shapely

    n = scenario.n_robots
    lines = np.array([shapely.LineString(p.points if len(p.points) > 1 else np.repeat(p.points, 2, axis=0))
                      for p in free], dtype=object)
    pts = shapely.points(roadmap.terminals)
    tree = shapely.STRtree(pts)
    reach = 2.0 * float(scenario.radii.max(initial=0.0)) + roadmap.margin
    li, pi = tree.query(lines, predicate="dwithin", distance=reach)
    other = (pi // 2) != li
    li, pi = li[other], pi[other]
    blocks_as_start = np.bincount(pi[pi % 2 == 0] // 2, minlength=n)
    blocks_as_goal = np.bincount(pi[pi % 2 == 1] // 2, minlength=n)
    key = blocks_as_goal - blocks_as_start
    return np.lexsort((np.arange(n), key))


def _precedence_order(blockers, n: int) -> np.ndarray:
    """An order that keeps as many free paths open as it can: robot i's free
    path touching robot j's start asks for j before i, touching its goal
    for i before j. Sources first (Kahn); on a cycle, the robot whose
    constraints ask most for it to go early (out-degree minus in-degree,
    as in the Eades-Lin-Smyth heuristic for the feedback arc set), lowest
    index on ties."""
    succ: list[set] = [set() for _ in range(n)]
    for i in range(n):
        t = blockers[i]
        for j in (t[t % 2 == 0] // 2).tolist():
            succ[j].add(i)
        for j in (t[t % 2 == 1] // 2).tolist():
            succ[i].add(j)
    pred: list[set] = [set() for _ in range(n)]
    for i in range(n):
        for j in succ[i]:
            pred[j].add(i)
    indeg = [len(p) for p in pred]
    outdeg = [len(x) for x in succ]
    heap = [((indeg[i] > 0), indeg[i] - outdeg[i], i) for i in range(n)]
    heapq.heapify(heap)
    done = np.zeros(n, bool)
    order = []
    while heap:
        blocked, key, i = heapq.heappop(heap)
        if done[i] or (blocked, key) != ((indeg[i] > 0), indeg[i] - outdeg[i]):
            continue  # a stale entry
        done[i] = True
        order.append(i)
        for j in succ[i]:
            if not done[j]:
                indeg[j] -= 1
                heapq.heappush(heap, ((indeg[j] > 0), indeg[j] - outdeg[j], j))
        for j in pred[i]:
            if not done[j]:
                outdeg[j] -= 1
                heapq.heappush(heap, ((indeg[j] > 0), indeg[j] - outdeg[j], j))
    return np.array(order, dtype=int)


def plan_one_at_a_time(scenario: Scenario, *, deadline: float | Budget | None, seed: int = 0,
                       roadmap: Roadmap | None = None, max_orders: int = MAX_ORDERS
                       ) -> PrioritizedResult:
    """Find an order and paths that move the robots one at a time.

    Parameters
    ----------
    scenario : Scenario
    deadline : float or Budget or None
        ``time.perf_counter()`` value or :class:`planner.budget.Budget` by
        which to return.
    seed : int
        For the reshuffled orders.
    roadmap : Roadmap, optional
        Reused when given.

    Returns
    -------
    PrioritizedResult

    Examples
    --------
    >>> import time
    >>> from planner import Scenario, Workspace, certify
    >>> sc = Scenario.from_arrays([[0.5, 0.5], [0.5, 1.5]], [[2.5, 1.5], [2.5, 0.5]], 0.4,
    ...                           workspace=Workspace(0, 0, 3, 2))      # crossing paths
    >>> res = plan_one_at_a_time(sc, deadline=time.perf_counter() + 5)
    >>> res.found, certify(sc, res.controls(2)).ok
    (True, True)
    >>> swap = Scenario.from_arrays([[0.5, 0.5], [2.5, 0.5]], [[2.5, 0.5], [0.5, 0.5]], 0.4,
    ...                             workspace=Workspace(0, 0, 3, 2))    # each goal is the other's start
    >>> plan_one_at_a_time(swap, deadline=time.perf_counter() + 5).found
    False
    """
    t0 = time.perf_counter()
    n = scenario.n_robots
    rng = np.random.default_rng(seed)
    roadmap = Roadmap(scenario, deadline=deadline) if roadmap is None else roadmap

    def fail(message, tried=0, free=()):
        return PrioritizedResult(False, message, (None,) * n, (), tuple(free) or (None,) * n, tried,
                                 time.perf_counter() - t0, scenario.max_speeds)

    path_units = 1 + len(roadmap.nodes) // 1000  # work of one shortest path (planner.budget)
    free, done = _free_paths(roadmap, deadline, path_units)
    if done < n:
        return fail(f"timed out after the free paths of {done} of {n} robots")
    stuck = [i for i in range(n) if free[i] is None]
    if stuck:
        k = stuck[0]
        proved, why = roadmap.unreachable(k)
        claim = "cannot reach its goal even alone" if proved else "has no path found alone"
        return fail(f"robots[{k}] ({scenario.robots[k].name}) {claim} ({why})", 0, free)
    blockers = roadmap.blockers(np.arange(n), free)  # the terminals each free path touches
    first = _first_order(roadmap, free, scenario)
    # tried early, each in a share of the time
    cheap = [_precedence_order(blockers, n), first, np.arange(n), first[::-1]]
    h = roadmap.spacing
    tried = 0
    last = ""
    order = cheap[0]
    paused: list = []  # the cheap orders their share stopped, to resume (none is thrown away)
    while tried < max_orders and not over(deadline):
        tried += 1
        # the cheap orders first, each in a share of what is left (of work under a work limit)
        by = as_budget(deadline).share(ORDER_SHARE) if tried < len(cheap) else deadline
        if tried == len(cheap) and paused:
            # before an order gets all that is left, the cheap one furthest on goes on
            state = max(paused, key=lambda st: len(st.moved))
            paused.remove(state)
            order = state.order
        else:
            state = _Greedy(order, n)
        ok = _greedy(roadmap, state, free, blockers, h, by, path_units)
        moved, left = state.moved, state.pending
        if ok:
            found = _found(scenario, state, free, tried, t0)
            if tried > 1 or np.array_equal(order, first):
                return found
            # the sweep follows the order found and may fare far better or
            # worse along another of one duration: the count order's plan (the
            # order tried first until 14c1d28) is kept when it takes no longer.
            # Ranked by duration, not by a field's model: the later stages
            # re-time and turn the robots anew, so the rotations between these
            # rows do not say what they reach (clusters/1-speeds of
            # bench_cost_model.py at W = 2: 38.6 along the precedence order's
            # plan of fewer rotations, 28.2 along the count order's)
            count = _Greedy(first, n)
            if not _greedy(roadmap, count, free, blockers, h, as_budget(deadline).share(ORDER_SHARE),
                           path_units):
                return found
            other, duration = _found(scenario, count, free, 2, t0), CostModel()
            return other if duration.cost(other.controls(n)) <= duration.cost(found.controls(n)) + 1e-9 \
                else found
        if past(by):
            last = f"timed out in order {tried} after {len(moved)} of {n} robots"
            if by is not deadline:
                paused.append(state)
        else:
            last = (f"{len(left)} robot(s) could not move after {len(moved)} others "
                    f"(first: robots[{left[0]}] ({scenario.robots[left[0]].name}))")
        if tried < len(cheap):
            order = cheap[tried]
            continue
        held = set(left)
        rest = np.array([i for i in order if i not in held], dtype=int)
        order = np.concatenate([np.array(left, dtype=int), rng.permutation(rest)])
    if not tried and max_orders > 0:
        return fail("timed out after the free paths, before trying a one-at-a-time order", 0, free)
    return fail(f"no one-at-a-time order found in {tried} order(s): {last}", tried, free)


def _found(scenario: Scenario, state: "_Greedy", free, tried: int, t0: float) -> PrioritizedResult:
    """The plan of a greedy pass that moved every robot (``tried`` orders)."""
    aside = len(state.moves) - len(state.moved)
    return PrioritizedResult(True, f"one robot at a time, order found in {tried} attempt(s)"
                             + (f", {aside} moves stepping aside" if aside else ""),
                             tuple(state.paths), tuple(state.moved), tuple(free), tried,
                             time.perf_counter() - t0, scenario.max_speeds, tuple(state.moves))


def _free_paths(roadmap: Roadmap, deadline, path_units: int) -> tuple[list, int]:
    """Each robot's path with nobody else present (the straight ones all at
    once) and how many robots got one before the deadline."""
    free: list[Path | None] = roadmap.straight()
    for i in range(len(free)):
        if free[i] is not None:
            continue
        if over(deadline, path_units):
            return free, i
        free[i] = roadmap.shortest_path(i)
    return free, len(free)


class _Greedy:
    """Where a greedy pass over ``order`` stands: who is parked where (2i:
    robot i at its start, 2i + 1: at its goal), the paths so far, who moved
    and who is still to move; a pass stopped by its share goes on from here."""

    def __init__(self, order, n: int):
        self.order = order
        self.parked = np.zeros(2 * n, bool)
        self.parked[0::2] = True  # everybody waits at the start
        self.paths: list[Path | None] = [None] * n
        self.moved: list[int] = []
        self.pending = [int(i) for i in order]
        self.unlimited = False
        self.moves: list[tuple[int, Path]] = []  # (robot, path) in turn


def _greedy(roadmap: Roadmap, state: _Greedy, free, blockers, h, deadline, path_units: int = 1) -> bool:
    """Move, pass after pass, every robot whose way is open, in ``state``'s
    order, from where ``state`` stands (updated); whether all moved.
    ``blockers[i]``: the terminals whose parked disk robot i's free path touches."""
    parked = state.parked
    while state.pending:
        progress = False
        for i in list(state.pending):
            open_way = not parked[blockers[i]].any()  # a lookup: no path tried, no work
            if over(deadline, 0 if open_way else path_units):
                return False
            limit = None if state.unlimited else DETOUR_LIMIT * free[i].length + 8 * h
            path = free[i] if open_way else roadmap.shortest_path(i, parked=np.flatnonzero(parked),
                                                                  limit=limit)
            if path is None:
                continue
            parked[2 * i], parked[2 * i + 1] = False, True
            state.paths[i] = path
            state.moved.append(i)
            state.moves.append((i, path))
            state.pending.remove(i)
            progress = True
        if not progress and state.unlimited:
            # nobody can move even by a detour: robots parked in a way step aside
            progress = any(_step_aside(roadmap, state, free, blockers, i, deadline, path_units)
                           for i in list(state.pending))
            if not progress:
                return False
        state.unlimited = not progress
    return True


def _step_aside(roadmap: Roadmap, state: _Greedy, free, blockers, i: int, deadline,
                path_units: int) -> bool:
    """Move robot i past the robots parked on its free path: each steps aside
    to a free spot near it (:func:`_aside_spot`), i goes, they come back in
    the reverse order; then ``state`` records the moves and True. False (and
    ``state`` unchanged) when a step has no path."""
    parked = state.parked
    on = blockers[i][parked[blockers[i]]]
    if not len(on) or len(on) > ASIDE_BLOCKERS:
        return False
    now = parked.copy()
    aside: list[int] = []  # the spots' terminals
    moves: list[tuple[int, Path]] = []
    for t in on.tolist():
        now[t] = False
        found = _aside_spot(roadmap, int(roadmap.owner[t]), t, free[i], i,
                            np.concatenate([np.flatnonzero(now), aside]).astype(int), deadline, path_units)
        if found is None:
            return False
        aside.append(roadmap.add_terminal(int(roadmap.owner[t]), found.points[-1]))
        moves.append((int(roadmap.owner[t]), found))
    if over(deadline, path_units):
        return False
    occupied = np.concatenate([np.flatnonzero(now), aside]).astype(int)
    a, b = roadmap.terminals[2 * i], roadmap.terminals[2 * i + 1]
    path = free[i] if roadmap.avoids_parked(i, free[i], occupied) else roadmap.path_between(
        i, a, b, parked=occupied)
    if path is None:
        return False
    now[2 * i], now[2 * i + 1] = False, True
    back = []
    for k in range(len(aside) - 1, -1, -1):  # the last aside comes back first
        j, t = int(roadmap.owner[aside[k]]), int(on[k])
        if over(deadline, path_units):
            return False
        home = roadmap.path_between(j, roadmap.terminals[aside[k]], roadmap.terminals[t],
                                    parked=np.concatenate([np.flatnonzero(now), aside[:k]]).astype(int))
        if home is None:
            return False
        now[t] = True
        back.append((j, home))
    parked[:] = now
    state.paths[i] = path
    state.moved.append(i)
    state.pending.remove(i)
    state.moves.extend(moves + [(i, path)] + back)
    return True


def _aside_spot(roadmap: Roadmap, j: int, t: int, way: Path, i: int, occupied, deadline,
                path_units: int) -> Path | None:
    """A path of robot j from terminal t to a lattice node near it (within
    ``ASIDE_REACH`` steps, nearest first, at most ``ASIDE_SPOTS`` tried)
    where its disk is off robot i's path ``way`` and i's goal and clear of
    the disks at ``occupied``; None when there is none."""
    p = roadmap.terminals[t]
    r = float(roadmap.scenario.radii[j])
    lat = roadmap.lattice(r, 0)
    if lat is None:  # no lattice for this radius: no spot on it
        return None
    us = lat.around(p, ASIDE_REACH)
    lat.ensure_all(us)
    us = us[np.frombuffer(lat.node, np.uint8)[us] == 1]
    q = lat.points(us)
    pts = way.points if len(way.points) > 1 else np.repeat(way.points, 2, axis=0)
    reach = r + float(roadmap.scenario.radii[i]) + roadmap.margin
    off = np.all(point_segment_distance(q[:, None, :], pts[None, :-1], pts[None, 1:]) >= reach, axis=1)
    off &= np.hypot(*(q - roadmap.terminals[2 * i + 1]).T) >= reach
    q = q[off]
    seg, hit, _ = roadmap.touching(q, q, j, occupied)
    q = np.delete(q, np.unique(seg[hit]), axis=0)
    q = q[np.argsort(np.hypot(*(q - p).T), kind="stable")][:ASIDE_SPOTS]
    for spot in q:
        if over(deadline, path_units):
            return None
        path = roadmap.path_between(j, p, spot, parked=occupied)
        if path is not None:
            return path
    return None
