"""Benchmark the certificate on one-at-a-time and waves plans (issue 22 item 2).

Swarms of n robots with long moves (no obstacles, moves about 30% of the
arena, radius 0.05 of the spacing; benchmarks/swarm.py), planned one at a
time (planner.fallback.prioritized) and in waves (planner.fallback.waves).
Each plan is certified with the index over rows and space (the default) and
with the old path that checks every row's pairs among all robots
(``_certify(..., indexed=False)``), both in this process, alternating, and
the best of ``--repeat`` runs of each is kept. Printed per plan: rows, moving
share of the speed table, seconds with and without the index, their ratio,
and the exact pair tests each ran (``Certificate.work``).

Usage::

    python benchmarks/bench_certificate.py              # n = 1000 (planning takes a while)
    python benchmarks/bench_certificate.py --n 300 1000 --repeat 3
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from swarm import swarm  # noqa: E402

from planner.certificate import _certify  # noqa: E402
from planner.control.plan import chain_controls  # noqa: E402
from planner.fallback.prioritized import plan_one_at_a_time  # noqa: E402
from planner.fallback.waves import plan_waves  # noqa: E402


def plans(n: int, seed: int, limit: float):
    """(name, scenario, controls) of the one-at-a-time and the waves plan."""
    sc = swarm(np.random.default_rng(seed), n, 6, radius=0.05)
    found = plan_one_at_a_time(sc, deadline=time.perf_counter() + limit, seed=seed)
    if found.found:
        yield "one at a time", sc, found.controls(n)
    else:
        print(f"n={n}: no one-at-a-time plan ({found.message})")
    waves = plan_waves(sc, deadline=time.perf_counter() + limit, seed=seed)
    if waves.found:
        yield "waves", sc, chain_controls(waves.legs)
    else:
        print(f"n={n}: no waves ({waves.message})")


def best_of(repeat: int, sc, ctl, indexed: bool):
    times, cert = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        cert = _certify(sc, ctl, indexed=indexed)
        times.append(time.perf_counter() - t)
    return min(times), cert


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[1000])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--plan-limit", type=float, default=120.0, help="seconds to plan each")
    args = ap.parse_args(argv)
    print(f"{'plan':>14} {'n':>5} {'rows':>5} {'moving':>7} {'index s':>8} {'old s':>8} "
          f"{'old/index':>9} {'index tests':>11} {'old tests':>9}  verdict")
    for n in args.n:
        for name, sc, ctl in plans(n, args.seed, args.plan_limit):
            moving = np.count_nonzero(ctl.speeds) / ctl.speeds.size
            t_new, new = best_of(args.repeat, sc, ctl, True)
            t_old, old = best_of(args.repeat, sc, ctl, False)
            assert new.ok == old.ok and sorted(new.violations) == sorted(old.violations)
            print(f"{name:>14} {n:>5} {len(ctl.durations):>5} {moving:>7.2%} {t_new:>8.3f} "
                  f"{t_old:>8.3f} {t_old / t_new:>9.1f} {new.work:>11} {old.work:>9}  "
                  f"{'ok' if new.ok else new.violations[0]}")


if __name__ == "__main__":
    main()
