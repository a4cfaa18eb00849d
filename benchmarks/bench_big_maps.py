"""Large and narrow grid maps: a certified plan whenever moving one robot at
a time works (issues 22 item 1 and 25).

Families: the shipped large maps (Paris_1_256, a 256 x 256 city; ost003d,
a 194 x 194 game map) and maps drawn here with fixed seeds: rooms (8 x 8
rooms with one-cell doors), warehouse (shelves one cell deep with
one-cell aisles between them), maze (a depth-first maze: corridors one cell
wide). n in {1, 2, 4, 8, 16, 32, 64}, robots of radius 0.3 at free cell
centres, goals within 3 cells (local) or 40 cells (cross) of the start in
its region (``generate_map_scenario``), ``planner.solve(time_limit=T)`` in
this process.

Whether a one-at-a-time plan exists is decided independently of the
planner by a breadth-first one-at-a-time planner on the grid (robots move in
turn along shortest 4-connected cell paths, the others parked at their
start or goal cells; the first robot in index order that can move does,
until all have or none can). For radius 0.3 < half a cell its moves are
collision-free: a robot on a segment between neighbouring cell centres is a
cell away from every other centre and half a cell from every blocked cell.

Printed per family, goals and n: certified plans / instances where the BFS
plan exists (and how many instances), the median planner cost / BFS
one-at-a-time cost over the certified ones, the median cost / the planner's
own certified one-at-a-time plan, the median cost / the lower bound
max(perim/4, max_i L_i / b_i), and the worst overrun of solve() past T (its
start-up, the imports it does not charge, aside); then those medians by n over all families, and for n >= 16 (issue 22 item 3). Run the same command with ``PYTHONPATH`` pointing at an older tree
for a before/after table.

    .venv/bin/python benchmarks/bench_big_maps.py                    # the full table, ~10 min
    .venv/bin/python benchmarks/bench_big_maps.py --families maze rooms --robots 8 16
    .venv/bin/python benchmarks/bench_big_maps.py --single 20        # one robot, far pairs
    .venv/bin/python benchmarks/bench_big_maps.py --write 10000      # writing a plan of 1e4 rows
    .venv/bin/python benchmarks/bench_big_maps.py --families ost003d --robots 64 --check-gaps

``--check-gaps`` also prints, per instance, the places whose gap between
two consecutive deadline checks took the most CPU time (``time.process_time``,
which the load hardly changes, unlike the overrun): a stage overruns by at
most its largest gap, so this is the load-independent measure of whether
every stage checks the budget often enough. The last gap (``solve
returned``) is from the last check to the return.

Timings are wall clock on a shared machine: noisy.
"""

from __future__ import annotations

import argparse
import contextlib
import time
from collections import deque
from pathlib import Path

import numpy as np

from planner import Scenario, certify, solve
from planner.budget import CheckGaps, tracing_checks
from planner.problem.generate import generate_map_scenario
from planner.problem.maps import GridMap, load_map

MAPS = Path("/work/shared/maps")
RADIUS = 0.3
FAMILIES = ("paris", "ost003d", "rooms", "warehouse", "maze")


def rooms(size: int = 64, room: int = 8, seed: int = 1) -> GridMap:
    """Rooms of ``room`` cells a side behind one-cell walls, a one-cell door in each wall."""
    rng = np.random.default_rng(seed)
    b = np.zeros((size, size), bool)
    b[::room, :] = True
    b[:, ::room] = True
    for r in range(0, size, room):
        for c in range(0, size, room):
            if r:  # a door in the wall above this room
                b[r, c + 1 + rng.integers(room - 1)] = False
            if c:  # and in the wall on its left
                b[r + 1 + rng.integers(room - 1), c] = False
    return GridMap(b)


def warehouse(width: int = 64, shelf: int = 10, rows: int = 12) -> GridMap:
    """Shelves one cell deep and ``shelf`` long, one-cell aisles between
    the rows of shelves, two-cell cross aisles between shelves, a border."""
    h = 2 * rows + 5
    b = np.zeros((h, width), bool)
    for r in range(3, 3 + 2 * rows, 2):
        for c in range(3, width - 3, shelf + 2):
            b[r, c:min(c + shelf, width - 3)] = True
    return GridMap(b)


def maze(cells: int = 31, seed: int = 3) -> GridMap:
    """A depth-first maze: corridors one cell wide."""
    rng = np.random.default_rng(seed)
    size = 2 * cells + 1
    b = np.ones((size, size), bool)
    seen = np.zeros((cells, cells), bool)
    stack = [(0, 0)]
    seen[0, 0] = True
    b[1, 1] = False
    while stack:
        r, c = stack[-1]
        nxt = [(r + dr, c + dc) for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1))
               if 0 <= r + dr < cells and 0 <= c + dc < cells and not seen[r + dr, c + dc]]
        if not nxt:
            stack.pop()
            continue
        nr, nc = nxt[rng.integers(len(nxt))]
        seen[nr, nc] = True
        b[2 * nr + 1, 2 * nc + 1] = False
        b[r + nr + 1, c + nc + 1] = False
        stack.append((nr, nc))
    return GridMap(b)


def family_map(name: str) -> GridMap:
    return {"paris": lambda: load_map(MAPS / "Paris_1_256.map"),
            "ost003d": lambda: load_map(MAPS / "ost003d.map"),
            "rooms": rooms, "warehouse": warehouse, "maze": maze}[name]()


# --------------------------------------------------------------------- BFS
def bfs_path(blocked: np.ndarray, a, b):
    """Shortest 4-connected path of cells from a to b avoiding ``blocked``, or None."""
    h, w = blocked.shape
    prev = {a: None}
    q = deque([a])
    while q:
        u = q.popleft()
        if u == b:
            out = [u]
            while prev[out[-1]] is not None:
                out.append(prev[out[-1]])
            return out[::-1]
        r, c = u
        for v in ((r + 1, c), (r - 1, c), (r, c + 1), (r, c - 1)):
            if 0 <= v[0] < h and 0 <= v[1] < w and not blocked[v] and v not in prev:
                prev[v] = u
                q.append(v)
    return None


def bfs_one_at_a_time(grid: GridMap, starts, goals) -> float | None:
    """Cost (cells travelled) of the greedy BFS one-at-a-time plan, or None."""
    n = len(starts)
    at = [tuple(s) for s in starts]
    occupied = grid.blocked.copy()
    for s in at:
        occupied[s] = True
    pending, cost = list(range(n)), 0.0
    while pending:
        for i in pending:
            occupied[at[i]] = False
            path = bfs_path(occupied, at[i], tuple(goals[i]))
            if path is None:
                occupied[at[i]] = True
                continue
            at[i] = tuple(goals[i])
            occupied[at[i]] = True
            cost += len(path) - 1
            pending.remove(i)
            break
        else:
            return None
    return cost


def cell_of(grid: GridMap, p) -> tuple[int, int]:
    h = grid.shape[0]
    return h - 1 - int(np.floor((p[1] - grid.origin[1]) / grid.cell)), int(np.floor((p[0] - grid.origin[0]) / grid.cell))


# ---------------------------------------------------------------- the table
def instances(grid: GridMap, obstacles, n: int, local: int, seeds):
    for seed in seeds:
        try:
            rs = generate_map_scenario(grid, np.random.default_rng(seed), robots=n, local=local, radius=RADIUS)
        except Exception:  # noqa: BLE001 - too crowded for distinct goals
            continue
        sc = Scenario.from_arrays([r["start"] for r in rs], [r["goal"] for r in rs], RADIUS,
                                  obstacles=obstacles, workspace=grid.workspace)
        starts = [cell_of(grid, p) for p in sc.starts]
        goals = [cell_of(grid, p) for p in sc.goals]
        yield sc, bfs_one_at_a_time(grid, starts, goals)


#: Set by ``--check-gaps``: print the largest gaps between deadline checks.
GAPS = {"on": False, "worst": 0.0}


def print_gaps(gaps: CheckGaps, wall: float, limit: float, deadline: float) -> None:
    """The three places whose gap between deadline checks took the most CPU time."""
    worst = gaps.worst(3)
    GAPS["worst"] = max(GAPS["worst"], worst[0][1].cpu if worst else 0.0)
    print(f"    overrun {wall - limit:+.3f} s; largest gaps between deadline checks (cpu s / wall s):")
    for where, gap in worst:
        print(f"      {gap.cpu:7.3f} / {gap.wall:7.3f}  {gap.since} -> {where} ({gap.count} checks; "
              f"gc {gap.gc:.3f})")
    late = gaps.after(deadline)
    if late:
        print("    checked after the deadline (checks, cpu s since the deadline): "
              + "; ".join(f"{where} {count} {cpu:.3f}" for where, count, cpu in late))


def run(sc: Scenario, limit: float, why: list | None = None, out: dict | None = None
        ) -> tuple[bool, float, float]:
    """Plan, re-certify; ``out`` gets the planner, the plan's lower bound
    and its own one-at-a-time cost (None when it did not certify one)."""
    with tracing_checks() if GAPS["on"] else _nothing() as gaps:
        t0 = time.perf_counter()
        plan = solve(sc, time_limit=limit, seed=0)
        if gaps is not None:
            gaps.tick("solve returned")
        # imports (the first plan to reach a stage) are outside the clock
        wall = time.perf_counter() - t0 - plan.stats.extra.get("startup_s", 0.0)
    if gaps is not None:
        print_gaps(gaps, wall, limit, t0 + plan.stats.extra.get("startup_s", 0.0) + limit)
    ok = plan.success and certify(sc, plan.controls).ok
    if not ok and why is not None:
        why.append(plan.message)
    if out is not None:
        out.update(planner=plan.stats.planner, lower=plan.lower_bound,
                   one=plan.stats.extra.get("one_at_a_time_cost"))
    return ok, plan.cost if ok else float("nan"), wall


@contextlib.contextmanager
def _nothing():
    yield None


def _median(values) -> str:
    return f"{np.median(values):.3f}" if len(values) else "-"


def table(args) -> None:
    """Per family, goals and n; then medians by n over all families: cost /
    the planner's own one-at-a-time plan (one robot moving at a time along
    its roadmap paths, the others parked) and cost / the lower bound
    max(perim/4, max_i L_i / b_i) (the plan's ``lower_bound``)."""
    print(f"{'family':10s} {'goals':5s} {'n':>3s}  certified/one-at-a-time exists (instances)  "
          f"median cost/BFS  cost/one-at-a-time  cost/lower bound  worst overrun s")
    total_ok = total_exists = 0
    worst_all = -np.inf
    by_n: dict[int, tuple[list, list, list]] = {}
    for name in args.families:
        grid = family_map(name)
        obstacles = grid.obstacles
        for goals, local in (("local", 3), ("cross", 40)):
            for n in args.robots:
                ok_count = exists = count = 0
                ratios, worst = [], -np.inf
                vs_bfs, vs_one, vs_lower = by_n.setdefault(n, ([], [], []))
                here_one, here_lower = [], []
                for sc, bfs in instances(grid, obstacles, n, local, range(args.seeds)):
                    count += 1
                    out: dict = {}
                    ok, cost, wall = run(sc, args.time_limit, out=out)
                    worst = max(worst, wall - args.time_limit)
                    if ok and out["one"]:
                        here_one.append(cost / out["one"])
                    if ok and out["lower"] > 0:
                        here_lower.append(cost / out["lower"])
                    if bfs is None:
                        continue
                    exists += 1
                    ok_count += ok
                    if ok and bfs > 0:
                        ratios.append(cost / bfs)
                vs_bfs.extend(ratios)
                vs_one.extend(here_one)
                vs_lower.extend(here_lower)
                total_ok += ok_count
                total_exists += exists
                worst_all = max(worst_all, worst)
                print(f"{name:10s} {goals:5s} {n:3d}  {ok_count:3d}/{exists:<3d} ({count})"
                      f"{'':27s}{_median(ratios):>6s}  {_median(here_one):>18s}  "
                      f"{_median(here_lower):>16s}  {worst:+.3f}", flush=True)
    print(f"total: {total_ok}/{total_exists} certified where a one-at-a-time plan exists; "
          f"worst overrun {worst_all:+.3f} s at T = {args.time_limit:g} s")
    big_bfs, big_one, big_lower = [], [], []
    for n, (vs_bfs, vs_one, vs_lower) in sorted(by_n.items()):
        print(f"n = {n:3d}: median cost/BFS one-at-a-time {_median(vs_bfs)} ({len(vs_bfs)} plans), "
              f"cost/own one-at-a-time {_median(vs_one)} ({len(vs_one)}), "
              f"cost/lower bound {_median(vs_lower)} ({len(vs_lower)})")
        if n >= 16:
            big_bfs += vs_bfs
            big_one += vs_one
            big_lower += vs_lower
    print(f"n >= 16: median cost/BFS one-at-a-time {_median(big_bfs)}, cost/own one-at-a-time "
          f"{_median(big_one)} (target <= 0.5), cost/lower bound {_median(big_lower)} (target < 2)")


def single(args) -> None:
    """One robot between far free cells of one region of the shipped large maps."""
    rng = np.random.default_rng(25)
    from scipy import ndimage

    for name in ("paris", "ost003d"):
        grid = family_map(name)
        obstacles = grid.obstacles
        labels, _ = ndimage.label(~grid.blocked)
        free = grid.free_cells()
        ok_count, worst = 0, -np.inf
        for _ in range(args.single):
            while True:
                s, g = free[rng.choice(len(free), 2, replace=False)]
                if labels[tuple(s)] == labels[tuple(g)]:
                    break
            sc = Scenario.from_arrays([grid.centre(*s)], [grid.centre(*g)], RADIUS, obstacles=obstacles,
                                      workspace=grid.workspace)
            why = []
            ok, _, wall = run(sc, args.time_limit, why)
            ok_count += ok
            if not ok:
                print(f"  missed {tuple(s)} -> {tuple(g)}: {why[0][:300]}")
            worst = max(worst, wall - args.time_limit)
        print(f"{name}: one robot, far pairs in one region: {ok_count}/{args.single} certified, "
              f"worst overrun {worst:+.3f} s at T = {args.time_limit:g} s", flush=True)


def write_times(args) -> None:
    """Writing a one-at-a-time plan of ``--write`` rows (robots far apart,
    each moving back and forth in turn): write_plan with its own
    certificate (before) and with certified=True (the CLI's plans from
    solve()), the certificate alone for comparison."""
    import tempfile

    from planner.control.plan import Controls
    from planner.result import Plan, Stats, Status
    from planner.control.steps import optimal_steps
    from planner.planfile import write_plan

    rows = args.write
    for n in (8, 64):
        rng = np.random.default_rng(0)
        who = np.arange(rows) % n
        head, dur = rng.uniform(-np.pi, np.pi, rows), rng.uniform(0.1, 0.5, rows)
        speeds = np.zeros((rows, n))
        speeds[np.arange(rows), who] = 1.0
        ctl = Controls(head, dur, speeds)
        starts = np.stack([np.arange(n) * 100.0, np.zeros(n)], axis=1)
        step = dur[:, None] * np.stack([np.cos(head), np.sin(head)], axis=1)
        goals = starts + np.stack([step[who == i].sum(axis=0) for i in range(n)])
        sc = Scenario.from_arrays(starts, goals, 0.3)
        plan = Plan(Status.FEASIBLE, "bench", sc, optimal_steps(sc.displacements), (), ctl, Stats())
        path = Path(tempfile.mkdtemp()) / "plan.json"
        t0 = time.perf_counter()
        ok = certify(sc, ctl).ok
        t1 = time.perf_counter()
        write_plan(plan, path)
        t2 = time.perf_counter()
        write_plan(plan, path, certified=True)
        t3 = time.perf_counter()
        print(f"rows {rows} n {n}: certificate {t1 - t0:.2f} s (ok {ok}); write_plan {t2 - t1:.2f} s; "
              f"write_plan(certified=True) {t3 - t2:.2f} s ({(t2 - t1) / (t3 - t2):.1f}x)", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--families", nargs="+", default=list(FAMILIES), choices=FAMILIES)
    ap.add_argument("--robots", nargs="+", type=int, default=[1, 2, 4, 8, 16, 32, 64])
    ap.add_argument("--seeds", type=int, default=1, help="instances per family, goals and n")
    ap.add_argument("--time-limit", type=float, default=5.0)
    ap.add_argument("--single", type=int, default=0, help="instead: this many one-robot far pairs per large map")
    ap.add_argument("--write", type=int, default=0, help="instead: write a plan of this many rows")
    ap.add_argument("--check-gaps", action="store_true",
                    help="also print each plan's largest CPU gaps between deadline checks")
    args = ap.parse_args()
    GAPS["on"] = args.check_gaps
    if args.write:
        write_times(args)
    elif args.single:
        single(args)
    else:
        table(args)
    if args.check_gaps:
        print(f"largest CPU gap between two deadline checks: {GAPS['worst']:.3f} s")


if __name__ == "__main__":
    main()
