"""Swarms with long moves at n = 1000 (issue 22): certified plans in the time limit.

n robots (default 1000), no obstacles, moves about 30% of the arena, radius
0.05 of the spacing (``benchmarks/swarm.py``, eta = 6 optimal steps), one
instance per seed, ``planner.solve(time_limit=T)`` in this process (its
start-up is outside the clock: ``warm_up()`` first). Printed per seed: the
status and planner, the seconds solve() took past T (the overrun), the
plan's cost over its lower bound max(perim/4, max_i L_i / b_i), the one at
a time cost when it was certified, and the seconds of an independent
re-certification of the plan's controls (``planner.certify``, in this
process, after the run). Then: certified plans / seeds, the worst overrun
and the median certificate time.

``--work-limit W`` runs under the work limit instead (time limit 300 s), for
a count that does not depend on the machine's load.

    .venv/bin/python benchmarks/bench_swarms.py                  # 4 seeds, n = 1000, T = 5 s
    .venv/bin/python benchmarks/bench_swarms.py --seeds 2 --n 300
    .venv/bin/python benchmarks/bench_swarms.py --work-limit 3000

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
from swarm import swarm  # noqa: E402

from planner import certify, solve  # noqa: E402
from planner.warmup import warm_up  # noqa: E402

#: The issue's swarm: 6 optimal steps, radius 0.05 of the spacing.
ETA, RADIUS = 6, 0.05


def run(n: int, seed: int, time_limit: float, work_limit: int | None):
    sc = swarm(np.random.default_rng(seed), n, ETA, radius=RADIUS)
    t = time.perf_counter()
    plan = solve(sc, time_limit=time_limit, seed=seed, work_limit=work_limit)
    took = time.perf_counter() - t - plan.stats.extra.get("startup_s", 0.0)
    cert_s = float("nan")
    if plan.success:
        t = time.perf_counter()
        ok = certify(sc, plan.controls).ok
        cert_s = time.perf_counter() - t
        assert ok, f"seed {seed}: a plan said {plan.status.value} and the certificate rejects it"
    return plan, took, cert_s


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--time-limit", type=float, default=5.0)
    ap.add_argument("--work-limit", type=int, default=None)
    args = ap.parse_args(argv)
    limit = 300.0 if args.work_limit else args.time_limit
    warm_up()
    print(f"n={args.n}, eta={ETA}, radius {RADIUS}, "
          + (f"work limit {args.work_limit}" if args.work_limit else f"time limit {limit:g} s")
          + f"; load {os.getloadavg()[0]:.1f}")
    print(f"{'seed':>4} {'status':>9} {'planner':>18} {'over s':>7} {'cost/LB':>8} {'1aat/LB':>8} "
          f"{'cert s':>7} {'work':>6}  message")
    certified, overruns, certs = 0, [], []
    for seed in range(args.seeds):
        plan, took, cert_s = run(args.n, seed, limit, args.work_limit)
        ex = plan.stats.extra
        lb = plan.lower_bound if plan.success else float("nan")
        one = ex.get("one_at_a_time_cost")
        certified += plan.success
        overruns.append(took - limit)
        if plan.success:
            certs.append(cert_s)
        print(f"{seed:>4} {plan.status.value:>9} {plan.stats.planner:>18} {took - limit:>7.2f} "
              f"{plan.cost / lb if plan.success else float('nan'):>8.1f} "
              f"{one / lb if one and plan.success else float('nan'):>8.1f} {cert_s:>7.3f} "
              f"{ex.get('work', 0):>6}  {plan.message[:110]}")
    print(f"certified {certified}/{args.seeds}; worst overrun {max(overruns):+.2f} s "
          f"(target <= {0.1 * limit + 0.05:.2f} s); median certificate "
          f"{np.median(certs) if certs else float('nan'):.3f} s; load {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
