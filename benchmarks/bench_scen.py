"""MovingAI scenario files: the first N agents of random scens, planned and
measured against moving one robot at a time.

For every map with at least ``--min-free`` free cells (the shipped
benchmark maps of /work/shared/maps, and the maze, rooms and warehouse maps
``bench_big_maps.py`` draws, written to a temporary folder), each seed writes
one random scen (``planner.problem.generate.write_scen_file``: what
``planner generate scen`` writes) of as many agents as the largest N needs;
a scenario file ``map: M, scen: S, agents: N`` is read with
``load_scenario`` for N in ``--agents`` (default 1 2 4 8 16 32 64; N above a
quarter of the free cells skipped) and planned with
``planner.solve(sc, time_limit=T)`` (``--work-limit W``: that work limit
and a time limit that does not bind, a deterministic run).

Whether a one-at-a-time plan exists is decided independently for each
instance by ``bench_big_maps.py``'s breadth-first one-at-a-time planner on
the grid (robots move in turn along shortest 4-connected cell paths, the
others parked at their start or goal cells).

Printed per map and N: certified plans / instances where the BFS
one-at-a-time plan exists (and how many instances), the median planner cost /
BFS one-at-a-time cost over the certified ones, the worst overrun of solve()
past T (its start-up aside; with ``--work-limit``, the worst wall time); then totals by N, and every instance where a
one-at-a-time plan exists but no certified plan came back (map, seed, N, the
plan's stage, limits and message). A line per instance goes to stderr while
it runs.

    .venv/bin/python benchmarks/bench_scen.py                       # T = 10 s, 1 seed
    .venv/bin/python benchmarks/bench_scen.py --seeds 3 --time-limit 5
    .venv/bin/python benchmarks/bench_scen.py --work-limit 3000     # deterministic
    .venv/bin/python benchmarks/bench_scen.py --maps 8x8 maze --agents 4 16

Timings are wall clock on a shared machine: noisy.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from planner import certify, load_scenario, solve
from planner.problem.generate import write_scen_file
from planner.problem.maps import GridMap, load_map, movingai_text
from planner.problem.scen import read_scen

from bench_big_maps import bfs_one_at_a_time, maze, rooms, warehouse  # noqa: E402

MAPS = Path("/work/shared/maps")
SHIPPED = ("8x8", "empty-32-32", "random-32-32-10", "lak105d", "ost003d", "Paris_1_256")
DRAWN = {"maze": maze, "rooms": rooms, "warehouse": warehouse}
#: A time limit that does not bind (with --work-limit).
GENEROUS_S = 600.0


def map_files(names, folder: Path) -> dict[str, Path]:
    """The map file of each name: the shipped one, or a drawn map written to ``folder``."""
    out = {}
    for name in names:
        if name in DRAWN:
            out[name] = folder / f"{name}.map"
            out[name].write_text(movingai_text(DRAWN[name]().blocked))
        else:
            out[name] = MAPS / f"{name}.map"
    return out


def plan_one(path: Path, args) -> tuple:
    """(scenario, plan, wall seconds past the start-up) of one scenario file."""
    sc = load_scenario(path)
    limits = ({"work_limit": args.work_limit, "time_limit": GENEROUS_S} if args.work_limit
              else {"time_limit": args.time_limit})
    t0 = time.perf_counter()
    plan = solve(sc, seed=0, **limits)
    wall = time.perf_counter() - t0 - plan.stats.extra.get("startup_s", 0.0)
    return sc, plan, wall


def stage_of(plan) -> str:
    """Where the plan ended: its planner, and what stopped it."""
    extra = plan.stats.extra
    parts = [f"planner {plan.stats.planner or '-'}", f"stopped_by {extra.get('stopped_by')}",
             f"work {extra.get('work')}"]
    parts += [f"{key} {extra[key]}" for key in ("out_of_time", "one_at_a_time", "one_at_a_time_cost")
              if key in extra]
    return ", ".join(parts)


def _median(values) -> str:
    return f"{np.median(values):.3f}" if len(values) else "-"


def run_map(name: str, map_path: Path, folder: Path, args, by_n: dict, failures: list) -> None:
    grid: GridMap = load_map(map_path)
    free = int((~grid.blocked).sum())
    if free < args.min_free:
        print(f"{name:16s} skipped: {free} free cells", flush=True)
        return
    ns = [n for n in args.agents if n <= free // 4]
    rows = {n: {"ok": 0, "exists": 0, "count": 0, "ratios": [], "worst": -np.inf} for n in ns}
    for seed in range(args.seeds):
        scen_path = write_scen_file(map_path, folder / f"{name}-random-{seed}.scen", max(ns), seed)
        scen = read_scen(scen_path)
        for n in ns:
            path = folder / f"{name}-{seed}-{n}.yaml"
            path.write_text(f"map: {map_path}\nscen: {scen_path.name}\nagents: {n}\n")
            bfs = bfs_one_at_a_time(grid, [tuple(c) for c in scen.starts[:n, ::-1]],
                                    [tuple(c) for c in scen.goals[:n, ::-1]])
            sc, plan, wall = plan_one(path, args)
            ok = plan.success and certify(sc, plan.controls).ok
            limit = 0.0 if args.work_limit else args.time_limit  # work limit: the worst wall time
            row = rows[n]
            row["count"] += 1
            row["worst"] = max(row["worst"], wall - limit)
            if bfs is not None:
                row["exists"] += 1
                row["ok"] += ok
                if ok and bfs > 0:
                    row["ratios"].append(plan.cost / bfs)
                if not ok:
                    failures.append(f"{name} seed {seed} N {n}: {plan.status.value}; {stage_of(plan)}; "
                                    f"message: {plan.message}")
            print(f"  {name} seed {seed} N {n}: {plan.status.value} certified={ok} cost {plan.cost:.4g} "
                  f"BFS {bfs} wall {wall:.2f} s ({stage_of(plan)})" + ("" if ok or bfs is None else
                                                                      f"; FAILED: {plan.message}"),
                  file=sys.stderr, flush=True)
    for n, row in rows.items():
        total = by_n.setdefault(n, {"ok": 0, "exists": 0, "count": 0, "ratios": [], "worst": -np.inf})
        for key in ("ok", "exists", "count"):
            total[key] += row[key]
        total["ratios"] += row["ratios"]
        total["worst"] = max(total["worst"], row["worst"])
        print(f"{name:16s} {n:3d}  {row['ok']:3d}/{row['exists']:<3d} ({row['count']})  "
              f"{_median(row['ratios']):>8s}  {row['worst']:+8.3f}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maps", nargs="+", default=list(SHIPPED) + list(DRAWN),
                    choices=list(SHIPPED) + list(DRAWN))
    ap.add_argument("--agents", nargs="+", type=int, default=[1, 2, 4, 8, 16, 32, 64])
    ap.add_argument("--seeds", type=int, default=1, help="random scens per map")
    ap.add_argument("--time-limit", type=float, default=10.0, help="T, seconds per solve()")
    ap.add_argument("--work-limit", type=int, help="units of work per solve() instead (deterministic)")
    ap.add_argument("--min-free", type=int, default=30, help="maps with fewer free cells are skipped")
    args = ap.parse_args()
    mode = (f"work limit {args.work_limit} (time limit {GENEROUS_S:g} s)" if args.work_limit
            else f"T = {args.time_limit:g} s")
    print(f"{len(args.maps)} maps, {args.seeds} seed(s), {mode}")
    last = "worst wall s" if args.work_limit else "worst overrun s"
    print(f"{'map':16s} {'N':>3s}  certified/BFS exists (instances)  median cost/BFS  {last}")
    by_n: dict[int, dict] = {}
    failures: list[str] = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for name, path in map_files(args.maps, folder).items():
            run_map(name, path, folder, args, by_n, failures)
    for n, row in sorted(by_n.items()):
        print(f"total N = {n:3d}: {row['ok']}/{row['exists']} certified where one at a time exists "
              f"({row['count']} instances), median cost/BFS {_median(row['ratios'])}, "
              f"worst {'wall' if args.work_limit else 'overrun'} {row['worst']:+.3f} s")
    print(f"{len(failures)} instances with no certified plan where one at a time exists"
          + ("" if not failures else ":"))
    for line in failures:
        print(f"  {line}")


if __name__ == "__main__":
    main()
