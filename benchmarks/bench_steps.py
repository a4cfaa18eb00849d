"""Optimal step plan vs Qhull alone, n = 1e3 ... 1e6 robots uniform in a disk.

Prints, per n, the median time of ``planner.optimal_steps`` and of
``scipy.spatial.ConvexHull`` on the same 2n points {+-z_i}, measured in the
same process, their ratio (target <= 1.5 at n = 1e6, better <= 1.0), the
time to materialize the dense (n, eta) speed table on top (O(n eta) output),
and eta against n^(1/3) (the paper: eta grows like n^(1/3) for uniform disks).

    python benchmarks/bench_steps.py [--repeat K] [--max-n N]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from scipy.spatial import ConvexHull

from planner import optimal_steps


def uniform_disk(n: int, rng: np.random.Generator) -> np.ndarray:
    r, t = np.sqrt(rng.random(n)), rng.random(n) * 2 * np.pi
    return np.stack([r * np.cos(t), r * np.sin(t)], axis=1)


def median_time(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--max-n", type=float, default=1e6)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    print(f"{'n':>9} {'eta':>5} {'eta/n^(1/3)':>11} {'steps ms':>9} {'qhull ms':>9} "
          f"{'ratio':>6} {'+dense V ms':>11}")
    n = 1000
    while n <= args.max_n:
        z = uniform_disk(n, rng)
        pm = np.concatenate([z, -z])
        optimal_steps(z), ConvexHull(pm)  # warm up allocations
        t_steps = median_time(lambda z=z: optimal_steps(z), args.repeat)
        t_hull = median_time(lambda pm=pm: ConvexHull(pm), args.repeat)
        plan = optimal_steps(z)
        t_dense = median_time(lambda plan=plan, n=n: plan.speeds_for(np.arange(n)), max(1, args.repeat // 3))
        print(f"{n:>9} {plan.eta:>5} {plan.eta / n ** (1 / 3):>11.2f} {1e3 * t_steps:>9.2f} "
              f"{1e3 * t_hull:>9.2f} {t_steps / t_hull:>6.2f} {1e3 * t_dense:>11.1f}")
        n *= 10
    print("eta against n (mean of 20 draws):")
    for n in (10, 100, 1000, 10_000, 100_000):
        etas = [optimal_steps(uniform_disk(n, rng)).eta for _ in range(20)]
        print(f"  n={n:>7}  mean eta={np.mean(etas):6.2f}  n^(1/3)={n ** (1 / 3):6.2f}  "
              f"ratio={np.mean(etas) / n ** (1 / 3):.2f}")


if __name__ == "__main__":
    main()
