"""The waypoint fallback (issue 8) on instances with no optimal schedule.

Draws seeded instances and keeps those where the lattice oracle of
tests/oracle.py (resolution-complete, exact edges) finds no monotone
collision-free schedule of the optimal steps (eta <= 3), plus single robots
whose straight line is blocked by a disk. Each is solved with
``planner.solve`` (optimal search first, then the fallback in the rest of
the time limit). Printed: the share that gets a certified ``feasible`` plan,
the median and p95 optimality gap (cost / optimal - 1) at the time limit,
and the median / p95 time to the first feasible plan. Targets: >= 95%
solved within 10 s, median gap <= 25%. The default time limit (3 s) is
below the target's 10 s, so the solve rate and gaps printed are
conservative for it.

    python benchmarks/bench_waypoints.py [--count K] [--time-limit S] [--seed N]
"""

from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path

import numpy as np

from planner import DiskObstacle, Scenario, Status, certify, optimal_steps, parse_scenario, solve
from planner.problem.generate import generate_scenario

ROOT = Path(__file__).resolve().parent.parent


def _oracle_class():
    spec = importlib.util.spec_from_file_location("oracle", ROOT / "tests" / "oracle.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.LatticeOracle


def blocked_single(rng) -> Scenario:
    r = rng.uniform(0.3, 0.8)
    off = rng.uniform(-0.5, 0.5) * r
    return Scenario.from_arrays([[-2.5, off]], [[2.5, -off]], rng.uniform(0.05, 0.2),
                                [DiskObstacle([0.0, 0.0], r)])


def no_monotone_instances(count, rng, oracle_cls, robots, obstacles, radius):
    """Generated instances whose optimal steps have no free monotone schedule."""
    out, drawn = [], 0
    while len(out) < count and drawn < 200 * count:
        drawn += 1
        sc = parse_scenario(generate_scenario("disk", rng, robots=robots, obstacles=obstacles,
                                              radius=radius))
        eta = optimal_steps(sc.displacements).eta
        if not 1 <= eta <= 3:
            continue
        if oracle_cls(sc, resolution=12 if eta < 3 else 8).solve() is None:
            out.append(sc)
    return out, drawn


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=20, help="instances per family")
    ap.add_argument("--time-limit", type=float, default=3.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    oracle = _oracle_class()
    families = {"single robot, blocked line": [blocked_single(rng) for _ in range(args.count)]}
    for robots, obstacles, radius in ((5, 5, 0.25), (8, 8, 0.25)):
        sel, drawn = no_monotone_instances(args.count, rng, oracle, robots, obstacles, radius)
        families[f"n={robots}, {obstacles} obstacles, r={radius} (oracle: none; {len(sel)} of "
                 f"{drawn} drawn)"] = sel
    print(f"time limit {args.time_limit:g} s per instance")
    print(f"{'family':<58} {'solved':>8} {'gap med':>8} {'gap p95':>8} {'first med s':>11} "
          f"{'first p95 s':>11} {'optimal*':>8}")
    total, solved_all, gaps_all = 0, 0, []
    for label, scenarios in families.items():
        gaps, firsts, solved, optimal = [], [], 0, 0
        for k, sc in enumerate(scenarios):
            plan = solve(sc, time_limit=args.time_limit, seed=k)
            if plan.status is Status.OPTIMAL:  # finer than the oracle's lattice
                optimal += 1
                continue
            if plan.status is Status.FEASIBLE and certify(sc, plan.controls).ok:
                solved += 1
                gaps.append(plan.optimality_gap)
                firsts.append(plan.stats.extra["time_to_first_s"])
        total += len(scenarios) - optimal
        solved_all += solved
        gaps_all += gaps
        med = lambda a, q: float(np.percentile(a, q)) if a else float("nan")  # noqa: E731
        print(f"{label:<58} {solved:>3}/{len(scenarios) - optimal:<4} {100 * med(gaps, 50):>7.1f}% "
              f"{100 * med(gaps, 95):>7.1f}% {med(firsts, 50):>11.3f} {med(firsts, 95):>11.3f} "
              f"{optimal:>8}")
    print(f"all: {solved_all}/{total} solved ({100 * solved_all / max(total, 1):.1f}%), "
          f"median gap {100 * float(np.median(gaps_all)) if gaps_all else float('nan'):.1f}% "
          f"(targets: >= 95% within 10 s, median gap <= 25%)")
    print("optimal*: instances where the search found an optimal schedule that the oracle's "
          "lattice missed (excluded above)")


if __name__ == "__main__":
    main()
