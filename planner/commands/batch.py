"""``planner batch`` and ``summarize``: many scenarios into a results table,
and its per-family summary."""

from __future__ import annotations

import sys

from .._checks import check_seed, check_time_limit, check_work_limit
from ..batch import format_summary, run_batch, summarize
from . import EXIT_OK

__all__ = ["cmd_batch", "cmd_summarize"]

def cmd_batch(args, startup_s: float = 0.0) -> int:
    time_limit = None if args.time_limit is None else check_time_limit(args.time_limit, "--time-limit")
    work_limit = None if args.work_limit is None else check_work_limit(args.work_limit, "--work-limit")
    seed = None if args.seed is None else check_seed(args.seed, "--seed")
    result = run_batch(args.inputs, args.output, workers=args.workers, scheduler=args.scheduler,
                       time_limit=time_limit, repeat=args.repeat, seed=seed, work_limit=work_limit,
                       optimal_only=True if args.optimal_only else None, progress=sys.stderr)
    counts = ", ".join(f"{n} {s}" for s, n in sorted(result.counts.items()))
    print(f"{result.total} runs ({result.ran} run now, {result.skipped} skipped): {counts} "
          f"-> {result.results_csv}")
    return EXIT_OK


def cmd_summarize(args, startup_s: float = 0.0) -> int:
    print(format_summary(summarize(args.outdir)))
    return EXIT_OK
