"""Step-aside parking (issue 22 item 1): maps where parking at the start blocks everyone.

Families drawn here with fixed seeds, robots of radius 0.3 at cell centres:

* bays: a one-cell corridor with a one-cell bay above some of its cells;
  ``workers`` robots stand in the corridor below bays (goal = start, or the
  next cell), ``travellers`` start in a room at the left end and go to a
  room at the right end;
* doors: a row of rooms joined by one-cell doors; a robot stands in each
  door (goal = the door), travellers cross from the first room to the last;
* aisles: warehouse aisles one cell wide, open at a cross aisle (two cells
  wide) on the left only; a worker stands in each aisle, a traveller waiting
  in the cross aisle goes to each aisle's far end.

For each instance: whether the BFS one-at-a-time plan with robots parked at
their starts or goals exists (``bench_big_maps.bfs_one_at_a_time``, which
shares no code with the planner), whether ``plan_one_at_a_time`` finds a
plan without stepping aside (``ASIDE_BLOCKERS = 0``) and with it, both
under the work limit, and ``planner.solve(time_limit=T)``: certified or
not, its planner, overrun.

    .venv/bin/python benchmarks/bench_step_aside.py
    .venv/bin/python benchmarks/bench_step_aside.py --time-limit 5 --seeds 3
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_big_maps import bfs_one_at_a_time  # noqa: E402

from planner import Scenario, certify, solve  # noqa: E402
from planner.budget import Budget  # noqa: E402
from planner.fallback import prioritized  # noqa: E402
from planner.problem.maps import GridMap  # noqa: E402
from planner.warmup import warm_up  # noqa: E402

RADIUS = 0.3


def bays(rng, length=40, workers=6, travellers=3):
    """Rows: wall, bays, corridor, wall; rooms of 4 x 4 at both ends."""
    h, w = 6, length + 10
    b = np.ones((h, w), bool)
    b[1:5, 1:5] = False  # left room
    b[1:5, w - 5:w - 1] = False  # right room
    b[3, 5:w - 5] = False  # the corridor, row 3
    cols = np.sort(rng.choice(np.arange(7, w - 7), workers, replace=False))
    b[2, cols] = False  # a bay above each worker
    starts = [(3, c) for c in cols] + [(1 + k % 4, 1 + k // 4) for k in range(travellers)]
    goals = [(3, c + int(rng.integers(0, 2))) if c + 1 not in cols else (3, c) for c in cols]
    goals += [(1 + k % 4, w - 2 - k // 4) for k in range(travellers)]
    return b, starts, goals


def doors(rng, rooms=5, size=5, travellers=3):
    w = rooms * (size + 1) + 1
    b = np.ones((size + 2, w), bool)
    for k in range(rooms):
        b[1:size + 1, 1 + k * (size + 1):1 + k * (size + 1) + size] = False
    rows = 1 + rng.integers(0, size, rooms - 1)
    doors_at = [(int(r), (k + 1) * (size + 1)) for k, r in enumerate(rows)]
    for r, c in doors_at:
        b[r, c] = False
    starts = list(doors_at) + [(1 + k, 1) for k in range(travellers)]
    goals = list(doors_at) + [(1 + k, w - 2) for k in range(travellers)]
    return b, starts, goals


def aisles(rng, count=4, length=20):
    h, w = 2 * count + 3, length + 4
    b = np.ones((h, w), bool)
    b[1:h - 1, 1:3] = False  # the cross aisle, two cells wide
    starts, goals = [], []
    for k in range(count):
        r = 2 + 2 * k
        b[r, 3:w - 1] = False
        c = int(rng.integers(4, w - 6))
        starts.append((r, c))  # the worker
        goals.append((r, c))
    for k in range(count):
        starts.append((1 + 2 * k, 1))  # travellers wait in the cross aisle
        goals.append((2 + 2 * k, w - 2))
    return b, starts, goals


FAMILIES = {"bays": bays, "doors": doors, "aisles": aisles}


def scenario(blocked, starts, goals) -> Scenario:
    grid = GridMap(blocked)
    h = blocked.shape[0]

    def at(rc):
        return [rc[1] + 0.5, h - 1 - rc[0] + 0.5]

    return Scenario.from_arrays([at(s) for s in starts], [at(g) for g in goals], RADIUS,
                                obstacles=grid.obstacles, workspace=grid.workspace)


def found_with(sc, blockers: int, work: int) -> bool:
    saved = prioritized.ASIDE_BLOCKERS
    prioritized.ASIDE_BLOCKERS = blockers
    try:
        res = prioritized.plan_one_at_a_time(sc, deadline=Budget.of(300.0, work))
    finally:
        prioritized.ASIDE_BLOCKERS = saved
    return res.found and certify(sc, res.controls(sc.n_robots)).ok


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--time-limit", type=float, default=5.0)
    ap.add_argument("--work", type=int, default=3000, help="work limit of the one-at-a-time runs")
    args = ap.parse_args(argv)
    warm_up()
    print(f"radius {RADIUS}; one at a time under work {args.work}; solve at {args.time_limit:g} s; "
          f"load {os.getloadavg()[0]:.1f}")
    print(f"{'instance':>10} {'n':>3} {'BFS start-park':>14} {'no aside':>8} {'aside':>6} "
          f"{'solve':>9} {'planner':>12} {'over s':>7}")
    totals = np.zeros(4, int)
    count = 0
    for name, make in FAMILIES.items():
        for seed in range(args.seeds):
            blocked, starts, goals = make(np.random.default_rng(seed))
            sc = scenario(blocked, starts, goals)
            bfs = bfs_one_at_a_time(GridMap(blocked), starts, goals) is not None
            plain, aside = found_with(sc, 0, args.work), found_with(sc, prioritized.ASIDE_BLOCKERS, args.work)
            t = time.perf_counter()
            plan = solve(sc, time_limit=args.time_limit, seed=seed)
            over = time.perf_counter() - t - plan.stats.extra.get("startup_s", 0.0) - args.time_limit
            ok = plan.success and certify(sc, plan.controls).ok
            totals += [bfs, plain, aside, ok]
            count += 1
            print(f"{name + ' #' + str(seed):>10} {sc.n_robots:>3} {str(bfs):>14} {str(plain):>8} "
                  f"{str(aside):>6} {plan.status.value:>9} {plan.stats.planner:>12} {over:>7.2f}")
    print(f"of {count}: BFS with start parking {totals[0]}, one at a time without stepping aside "
          f"{totals[1]}, with {totals[2]}, solve certified {totals[3]}; load {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
