"""Batch runner throughput and overhead.

Generates two families into a temporary folder and runs each through
:func:`planner.batch.run_batch` with 1 and 2 local workers, in this process:

* quick: ``disk`` scenarios, 6 robots, 3 obstacles, time limit 0.1 s
  (1 to 100 ms of planning each): throughput in runs per second, and the 2-worker speed-up over 1 worker;
* typical: ``clusters`` scenarios, 10 robots, 4 obstacles, time limit 1 s
  (most searched to the time limit, some solved in tens of ms):
  batch overhead = (wall time x workers - sum of planning times) / sum of
  planning times. It counts everything that is not planning: process start,
  loading and validating the scenario, writing and re-certifying the plan
  file, records and the results table.

Run::

    python benchmarks/bench_batch.py [--quick 60] [--typical 16] [--time-limit 1] [--quick-time-limit 0.1]

Numbers depend on the machine and on what else runs on it.
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

from planner.batch import load_records, run_batch
from planner.problem.generate import generate_family


def _measure(inputs, outdir: Path, workers: int, time_limit: float) -> dict:
    result = run_batch([inputs], outdir, workers=workers, time_limit=time_limit)
    records = load_records(outdir).values()
    planning = sum(r["planning_time_s"] or 0.0 for r in records)
    return {"runs": result.ran, "wall": result.wall_time_s, "planning": planning,
            "rate": result.ran / result.wall_time_s,
            "overhead": (result.wall_time_s * workers - planning) / planning,
            "statuses": dict(sorted(result.counts.items()))}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", type=int, default=60, help="quick scenarios (default 60)")
    parser.add_argument("--typical", type=int, default=16, help="typical scenarios (default 16)")
    parser.add_argument("--time-limit", type=float, default=1.0,
                        help="seconds per typical run (default 1)")
    parser.add_argument("--quick-time-limit", type=float, default=0.1,
                        help="seconds per quick run (default 0.1)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if hasattr(os, "getloadavg"):  # the 2x target assumes nothing else runs
        print(f"cores {os.cpu_count()}, load average before: "
              f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        quick = tmp / "quick" / "disk"
        typical = tmp / "typical" / "clusters"
        generate_family("disk", args.quick, args.seed, quick, robots=6, obstacles=3)
        generate_family("clusters", args.typical, args.seed, typical, robots=10, obstacles=4)
        # Start the worker server (imports the planner once) outside the timings:
        # a one-off cost per batch command, the same at any worker count.
        warm = tmp / "warm" / "disk"
        generate_family("disk", 2, args.seed, warm, robots=2)
        run_batch([warm], tmp / "out-warm", workers=2, time_limit=args.time_limit)
        for name, folder, limit in (("quick", quick, args.quick_time_limit),
                                    ("typical", typical, args.time_limit)):
            base = None
            for workers in (1, 2):
                m = _measure(folder, tmp / f"out-{name}-{workers}", workers, limit)
                base = base or m
                print(f"{name:8s} workers={workers}: {m['runs']} runs in {m['wall']:.2f} s = "
                      f"{m['rate']:.2f} runs/s (x{m['rate'] / base['rate']:.2f} vs 1 worker); "
                      f"planning {m['planning']:.2f} s, overhead {100 * m['overhead']:.1f}% "
                      f"{m['statuses']}", flush=True)


if __name__ == "__main__":
    main()
