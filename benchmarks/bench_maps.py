"""Plans on grid maps of the multi-agent path-finding benchmark (issue 12).

Families (MovingAI maps in /work/shared/maps, plus a random 32 x 32 map at
20% blocked drawn here with a fixed seed): random 10%, random 20%, empty,
small 8 x 8, corridors (tunnel and corners, where robots must swap through
pockets); n in {2, 4, 8, 16, 32} (as many as the map holds); goals within 3
cells (local) or anywhere in the start's region (wide). Robots of radius 0.3
at free cell centres, ``planner.solve(time_limit=T)`` per instance.

Printed per family and n: the share of instances with a certified plan, the
share with a one-at-a-time plan, time to the first certified plan (median,
p95; optimal plans count their planning time), the cost against the
one-at-a-time plan (the baseline: :func:`planner.fallback.prioritized.plan_one_at_a_time`
run on its own in the same process, certified), and the gap cost / lower_bound - 1 with lower_bound =
max(perim/4, max_i L_i). ``--baseline`` also runs the pre-issue pipeline
(optimal search for half the limit, then the waypoint RRT) on the same
instances and prints its share of certified plans.

    .venv/bin/python benchmarks/bench_maps.py --quick        # about 3 minutes
    .venv/bin/python benchmarks/bench_maps.py                # the full table
    .venv/bin/python benchmarks/bench_maps.py --baseline --families random10 --robots 2 4 8

Timings are wall clock on a shared machine: noisy.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from planner import Scenario, certify
from planner.problem.generate import generate_map_scenario
from planner.problem.maps import GridMap, load_map

MAPS = Path("/work/shared/maps")


def random_grid(size: int, density: float, seed: int) -> GridMap:
    """A random map like the benchmark's random-32-32-20 (drawn here)."""
    rng = np.random.default_rng(seed)
    blocked = np.zeros(size * size, bool)
    blocked[rng.choice(size * size, int(round(density * size * size)), replace=False)] = True
    return GridMap(blocked.reshape(size, size))


def families(names):
    out = {
        "random10": [load_map(MAPS / "random-32-32-10.map")],
        "random20": [random_grid(32, 0.2, 2020)],
        "empty": [load_map(MAPS / "empty-32-32.map")],
        "small8x8": [load_map(MAPS / "8x8.map")],
        "corridors": [load_map(MAPS / "tunnel.map"), load_map(MAPS / "corners.map")],
    }
    return {k: v for k, v in out.items() if k in names}


def instance(grid: GridMap, n: int, local, seed: int) -> Scenario | None:
    if len(grid.free_cells()) < 2 * n:
        return None
    try:
        rs = generate_map_scenario(grid, np.random.default_rng(seed), robots=n, local=local)
    except Exception:  # noqa: BLE001 - too crowded for distinct goals
        return None
    return Scenario.from_arrays([r["start"] for r in rs], [r["goal"] for r in rs], 0.3,
                                obstacles=grid.obstacles, workspace=grid.workspace)


def old_pipeline(sc: Scenario, time_limit: float, seed: int) -> bool:
    """The planner before issue 12: optimal search, then the waypoint RRT."""
    from planner.control.plan import Controls
    from planner.optimal import solve_optimal
    from planner.fallback.waypoints import plan_through_waypoints

    t0 = time.perf_counter()
    plan = solve_optimal(sc, time_limit=0.5 * time_limit, seed=seed)
    if plan.success:
        return True
    found = plan_through_waypoints(sc, solve_optimal, time_limit=time_limit - (time.perf_counter() - t0),
                                   seed=seed, optimal_cost=plan.steps.cost)
    if not found.found:
        return False
    table = Controls.concatenate(Controls.from_schedule(leg.steps, leg.schedule) for leg in found.legs)
    return certify(sc, table).ok


def pct(values, q):
    return float(np.percentile(values, q)) if len(values) else float("nan")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 instances per cell, n <= 8, limit 2 s")
    ap.add_argument("--count", type=int, default=3, help="instances per (family, n, goals)")
    ap.add_argument("--time-limit", type=float, default=5.0)
    ap.add_argument("--robots", type=int, nargs="+", default=[2, 4, 8, 16, 32])
    ap.add_argument("--families", nargs="+",
                    default=["random10", "random20", "empty", "small8x8", "corridors"])
    ap.add_argument("--baseline", action="store_true", help="also run the pre-issue pipeline")
    args = ap.parse_args(argv)
    if args.quick:
        args.count, args.time_limit = 2, 2.0
        args.robots = [n for n in args.robots if n <= 8]
    from planner import solve
    from planner.fallback.prioritized import plan_one_at_a_time

    print(f"time limit {args.time_limit:g} s, {args.count} instance(s) per map, family, n and goals")
    header = (f"{'family':10} {'goals':5} {'n':>3} {'runs':>4} {'certified':>9} {'1-at-a-time':>11} "
              f"{'first med':>9} {'first p95':>9} {'cost/1aat':>9} {'gap med':>8}"
              + (f" {'old cert.':>9}" if args.baseline else ""))
    print(header)
    totals = {"runs": 0, "certified": 0, "exists": 0, "exists_certified": 0, "over_limit": 0,
              "above_1aat": 0}
    ratios_n4, gaps_wide = [], []
    by_planner: dict[str, int] = {}
    for fam, grids in families(args.families).items():
        for local, goals in ((3, "local"), (None, "wide")):
            for n in args.robots:
                rows = []
                for g, grid in enumerate(grids):
                    for k in range(args.count):
                        sc = instance(grid, n, local, seed=1000 * g + k)
                        if sc is None:
                            continue
                        t = time.perf_counter()
                        plan = solve(sc, time_limit=args.time_limit, seed=k)
                        wall = time.perf_counter() - t
                        ok = plan.success and certify(sc, plan.controls).ok
                        extra = plan.stats.extra
                        first = extra.get("time_to_first_s")
                        if first is None:
                            first = wall if ok else None
                        # the baseline: a one-at-a-time plan, certified, in the same process
                        base = plan_one_at_a_time(sc, deadline=time.perf_counter() + args.time_limit)
                        oaat = base.cost if base.found and certify(sc, base.controls(n)).ok else None
                        old = old_pipeline(sc, args.time_limit, k) if args.baseline else None
                        by_planner[plan.stats.planner if ok else "none"] = \
                            by_planner.get(plan.stats.planner if ok else "none", 0) + 1
                        rows.append(dict(ok=ok, first=first, oaat=oaat, cost=plan.cost,
                                         gap=plan.lower_bound_gap if ok else None, wall=wall,
                                         optimal=plan.status.value == "optimal", old=old))
                if not rows:
                    continue
                ok = [r for r in rows if r["ok"]]
                exists = [r for r in rows if r["oaat"] is not None]
                firsts = [r["first"] for r in ok]
                ratio = [r["cost"] / r["oaat"] for r in ok if r["oaat"]]
                gaps = [r["gap"] for r in ok]
                totals["runs"] += len(rows)
                totals["certified"] += len(ok)
                totals["exists"] += len(exists)
                totals["exists_certified"] += sum(r["ok"] for r in exists)
                totals["over_limit"] += sum(r["wall"] > 1.05 * args.time_limit for r in rows)
                totals["above_1aat"] += sum(1 for r in ok if r["oaat"] and r["cost"] > r["oaat"] * (1 + 1e-9))
                if n >= 4:
                    ratios_n4.extend(ratio)
                if goals == "wide":
                    gaps_wide.extend(gaps)
                line = (f"{fam:10} {goals:5} {n:3d} {len(rows):4d} {len(ok) / len(rows):9.0%} "
                        f"{sum(r['oaat'] is not None for r in rows) / len(rows):11.0%} "
                        f"{pct(firsts, 50):9.2f} {pct(firsts, 95):9.2f} "
                        f"{(np.median(ratio) if ratio else float('nan')):9.2f} "
                        f"{(np.median(gaps) if gaps else float('nan')):8.1%}")
                if args.baseline:
                    line += f" {sum(bool(r['old']) for r in rows) / len(rows):9.0%}"
                print(line, flush=True)
    t = totals
    print(f"\ncertified: {t['certified']}/{t['runs']}; where a one-at-a-time plan exists: "
          f"{t['exists_certified']}/{t['exists']} certified; runs over 1.05 x the limit: "
          f"{t['over_limit']}; certified plans costlier than their one-at-a-time plan: "
          f"{t['above_1aat']}")
    print("plans by planner: " + ", ".join(f"{k} {v}" for k, v in sorted(by_planner.items())))
    if ratios_n4:
        print(f"median cost / one-at-a-time for n >= 4: {np.median(ratios_n4):.2f} "
              f"(over {len(ratios_n4)} plans); median gap to the lower bound on "
              f"map-wide goals: {np.median(gaps_wide):.1%}")


if __name__ == "__main__":
    main()
