"""A portfolio on both cores vs one solve (issue 22 item 4): is it worth its pool?

Instances: the drawn maps of ``bench_big_maps.py`` (rooms, warehouse, maze;
n robots, goals anywhere within 40 cells) and swarms of ``swarm.py``. Each
is planned by ``planner.solve`` and by ``planner.portfolio.solve_portfolio``
with K candidates on a pool of 2 processes (started once, its start-up
printed apart), under the same limit: ``--work-limit W`` (deterministic:
the portfolio's plan is never worse, candidate 0 is the plain solve) or
``--time-limit S`` (both share the machine's 2 cores with whatever else
runs). Printed per instance: status and model cost of each, the ratio, the
candidate kept, wall seconds of each; then the share improved, the median
ratio, and the wall time the portfolio adds.

    .venv/bin/python benchmarks/bench_portfolio.py --work-limit 3000
    .venv/bin/python benchmarks/bench_portfolio.py --time-limit 5 --candidates 2

Timings are wall clock on a shared machine: the load is printed with them.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_big_maps import instances, maze, rooms, warehouse  # noqa: E402
from swarm import swarm  # noqa: E402

from planner import solve  # noqa: E402
from planner.control.cost import CostModel  # noqa: E402
from planner.portfolio import Pool, solve_portfolio  # noqa: E402
from planner.warmup import warm_up  # noqa: E402


def scenes(count: int):
    """(name, scenario) of the instances, a few of each family."""
    for name, make in (("rooms", rooms), ("warehouse", warehouse), ("maze", maze)):
        grid = make()
        obstacles = grid.obstacles
        for n in (8, 16):
            for k, (sc, _) in enumerate(instances(grid, obstacles, n, 40, range(count))):
                yield f"{name} n={n} #{k}", sc
    for seed in range(count):
        yield f"swarm n=200 #{seed}", swarm(np.random.default_rng(seed), 200, 6, radius=0.05)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work-limit", type=int, default=None)
    ap.add_argument("--time-limit", type=float, default=5.0)
    ap.add_argument("--candidates", type=int, default=2)
    ap.add_argument("--count", type=int, default=2, help="instances per family and n")
    args = ap.parse_args(argv)
    limit = 300.0 if args.work_limit else args.time_limit
    warm_up()
    with Pool() as pool:
        print(f"pool of {pool.workers} started in {pool.startup_s:.2f} s (not counted); "
              f"{args.candidates} candidates; "
              + (f"work limit {args.work_limit}" if args.work_limit else f"time limit {limit:g} s")
              + f"; load {os.getloadavg()[0]:.1f}")
        print(f"{'instance':>18} {'single':>9} {'cost':>9} {'portfolio':>9} {'cost':>9} {'ratio':>6} "
              f"{'kept':>4} {'wall 1':>7} {'wall K':>7}")
        ratios, walls = [], []
        for name, sc in scenes(args.count):
            model = CostModel.of(sc)
            t = time.perf_counter()
            one = solve(sc, time_limit=limit, seed=0, work_limit=args.work_limit)
            w1 = time.perf_counter() - t
            t = time.perf_counter()
            many = solve_portfolio(sc, candidates=args.candidates, time_limit=limit, seed=0,
                                   work_limit=args.work_limit, pool=pool)
            wk = time.perf_counter() - t
            c1 = model.cost(one.controls) if one.success else float("inf")
            ck = model.cost(many.controls) if many.success else float("inf")
            ratio = ck / c1 if np.isfinite(c1) and np.isfinite(ck) else float("nan")
            if np.isfinite(ratio):
                ratios.append(ratio)
            walls.append((w1, wk))
            print(f"{name:>18} {one.status.value:>9} {c1:>9.4g} {many.status.value:>9} {ck:>9.4g} "
                  f"{ratio:>6.3f} {many.stats.extra['portfolio']['kept']:>4} {w1:>7.2f} {wk:>7.2f}")
        r = np.array(ratios)
        w = np.array(walls)
        print(f"improved {int(np.sum(r < 1 - 1e-9))}/{len(r)}, worse {int(np.sum(r > 1 + 1e-9))}, "
              f"median ratio {np.median(r) if len(r) else float('nan'):.3f}, mean "
              f"{np.mean(r) if len(r) else float('nan'):.3f}; wall single {w[:, 0].sum():.1f} s, "
              f"portfolio {w[:, 1].sum():.1f} s (+ start-up {pool.startup_s:.1f} s once); "
              f"load {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
