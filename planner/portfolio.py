"""A portfolio on both cores: a few candidates plan the same scenario at once.

:func:`solve_portfolio` runs :func:`planner.solve` for ``candidates``
seeds on a local process pool (``workers`` processes, default 2) and keeps
the best plan: a certified plan before one that is not, ``optimal`` before
``feasible``, then the cheapest by the scenario's cost model
(:class:`planner.control.cost.CostModel`, what the hardware pays), then the
lowest candidate index. Never by which finished first: under a work limit
every candidate's plan is the same on any machine, so the plan kept (and
its plan file) is too, however the pool schedules them. Candidate 0 runs
the caller's own seed, so the portfolio is never worse than a plain
:func:`planner.solve` under the same work limit. A seed changes the
monotone search's samples and the one-at-a-time stage's reshuffled orders.

Each candidate gets the whole work limit (work is counted per process) and
the time left of the time limit when it starts (candidates beyond
``workers`` wait for a free worker). The pool's start-up (spawning the
workers, which import the planning stack once, through a fork server) is
outside the clock, as every import is (:mod:`planner.warmup`): it is
recorded in ``stats.extra["startup_s"]`` and ``stats.extra["portfolio"]``.
A worker that fails or misses the time limit is a candidate without a plan.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor, wait
from dataclasses import replace

from .control.cost import CostModel
from .control.plan import Controls, count_switches, in_order_schedule
from .result import Plan, Stats, Status
from .control.steps import optimal_steps
from .errors import InputError
from ._checks import MAX_CANDIDATES, check_portfolio, check_seed
from .problem.scenario import Scenario
from .pipeline import solve
from .warmup import warm_up

__all__ = ["Pool", "solve_portfolio", "candidate_seeds", "rank", "DEFAULT_WORKERS",
           "MAX_CANDIDATES"]

#: Worker processes of the pool (the machine's two cores).
DEFAULT_WORKERS = 2

#: Of the time limit, kept back for shipping the plans home and choosing
#: (each candidate's own limit is the rest): this share, at most COLLECT_MAX s.
COLLECT_SHARE = 0.05
COLLECT_MAX = 0.25

#: Modules the fork server imports once, so that each worker starts warm.
_PRELOAD = ["planner.warmup", "planner.pipeline", "planner.portfolio"]

_SEED_SPAN = 2 ** 64


def candidate_seeds(seed: int, count: int) -> tuple[int, ...]:
    """The seeds of ``count`` candidates: ``seed`` itself, then the next ones.

    >>> candidate_seeds(7, 3)
    (7, 8, 9)
    """
    return tuple((seed + k) % _SEED_SPAN for k in range(count))


def rank(plan: Plan | None, model: CostModel, index: int) -> tuple:
    """The key a portfolio keeps the least of: certified first, optimal before
    feasible, then the model's cost, then the candidate's index."""
    if plan is None or not plan.success:
        return (1, 1, math.inf, index)
    return (0, 0 if plan.status is Status.OPTIMAL else 1, model.cost(plan.controls), index)


def _warm() -> None:
    warm_up()


def _ready(_: int):
    time.sleep(0.05)  # long enough for the other workers to take theirs
    return os.getpid()


def _plan_one(scenario: Scenario, seed: int, until: float, work_limit, optimal_only, gap):
    """One candidate in a worker: the plan, or None when its time was up
    before it started (``until``: the portfolio's clock, shared by the
    processes of one machine)."""
    left = until - time.perf_counter()
    if left <= 0:
        return None
    return solve(scenario, time_limit=left, seed=seed, work_limit=work_limit,
                 optimal_only=optimal_only, gap=gap)


class Pool:
    """A local process pool whose workers have imported the planning stack
    before any clock runs: ``startup_s`` is what that took. Use it as a
    context manager, or :meth:`close` it."""

    def __init__(self, workers: int = DEFAULT_WORKERS):
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise InputError(f"workers: expected an integer >= 1, got {workers!r}")
        t0 = time.perf_counter()
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(_PRELOAD)
        self.workers = workers
        self.executor = ProcessPoolExecutor(workers, mp_context=ctx, initializer=_warm)
        seen: set = set()
        for _ in range(8):  # until every worker has started (and warmed up)
            seen |= set(self.executor.map(_ready, range(workers)))
            if len(seen) >= workers:
                break
        self.startup_s = time.perf_counter() - t0

    def close(self) -> None:
        """Stop the workers now: a candidate still running past its time is
        not waited for (the pool holds no other work)."""
        processes = list(getattr(self.executor, "_processes", {}).values())
        self.executor.shutdown(wait=False, cancel_futures=True)
        for p in processes:
            p.terminate()
        for p in processes:
            p.join(1.0)

    def __enter__(self) -> "Pool":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def solve_portfolio(scenario: Scenario, *, candidates: int = DEFAULT_WORKERS,
                    time_limit: float | None = None, seed: int | None = None,
                    optimal_only: bool | None = None, gap: float | None = None,
                    work_limit: int | None = None, pool: Pool | None = None) -> Plan:
    """:func:`planner.solve` by ``candidates`` seeds on a process pool; the best plan.

    Parameters
    ----------
    scenario : Scenario
    candidates : int
        How many (1 to ``MAX_CANDIDATES``); candidate k runs seed ``seed + k``.
    time_limit, seed, optimal_only, gap, work_limit
        As for :func:`planner.solve`; each candidate gets the whole work
        limit and what is left of the time limit when it starts.
    pool : Pool, optional
        Reused when given (its start-up was paid already); else one of
        ``DEFAULT_WORKERS`` is started outside the clock and closed after.

    Returns
    -------
    Plan
        The candidate kept by :func:`rank`; ``stats.extra["portfolio"]``
        lists every candidate's seed, status and model cost, and the one kept.

    Examples
    --------
    >>> import planner
    >>> sc = planner.Scenario.from_arrays([[0.0, 0.0]], [[1.0, 1.0]])
    >>> with Pool(1) as pool:
    ...     plan = solve_portfolio(sc, candidates=2, work_limit=100, pool=pool)
    >>> plan.status.value, plan.stats.extra["portfolio"]["kept"]
    ('optimal', 0)
    """
    if not isinstance(scenario, Scenario):
        raise InputError(f"scenario: expected a planner.Scenario, got {type(scenario).__name__}")
    count = check_portfolio(candidates, "candidates")
    settings = scenario.planner
    base = settings.seed if seed is None else check_seed(seed, "seed")
    limit = settings.time_limit if time_limit is None else time_limit
    own = pool is None
    if pool is None:
        pool = Pool()
    startup_s = pool.startup_s if own else 0.0
    try:
        started = time.perf_counter()  # the clock starts once the workers are warm
        until = started + limit - min(COLLECT_SHARE * limit, COLLECT_MAX)
        seeds = candidate_seeds(base, count)
        futures = [pool.executor.submit(_plan_one, scenario, s, until, work_limit, optimal_only, gap)
                   for s in seeds]
        wait(futures, timeout=max(started + limit - time.perf_counter(), 0.0))
        plans = [f.result() if f.done() and f.exception() is None else None for f in futures]
        for f in futures:
            f.cancel()
    finally:
        if own:
            pool.close()
    model = CostModel.of(scenario)
    keys = [rank(p, model, k) for k, p in enumerate(plans)]
    kept = min(range(count), key=keys.__getitem__)
    plan = plans[kept]
    summary = {"candidates": count, "kept": kept, "seeds": list(seeds),  # not the pool: same file
               "statuses": [None if p is None else p.status.value for p in plans],
               "model_costs": [None if k[2] == math.inf else k[2] for k in keys],
               "pool_startup_s": startup_s}
    if plan is None:  # no candidate came back: candidate 0's failure, as data
        return _none_back(scenario, summary, base, limit)
    extra = dict(plan.stats.extra, portfolio=summary,
                 startup_s=plan.stats.extra.get("startup_s", 0.0) + startup_s)
    used = replace(plan.scenario.planner, seed=base, portfolio=count, time_limit=limit)
    return replace(plan, scenario=plan.scenario.with_settings(planner=used),
                   stats=replace(plan.stats, extra=extra))


def _none_back(scenario: Scenario, summary: dict, seed: int, limit: float) -> Plan:
    """The not_found plan when no candidate returned in time: the in-order
    table of the optimal steps, as :func:`planner.solve` gives."""
    steps = optimal_steps(scenario.displacements, scenario.max_speeds)
    schedule = in_order_schedule(steps)
    stats = Stats(planner="portfolio", time_s=limit, collision_checks=0,
                  switches=count_switches(schedule), seed=seed,
                  extra={"portfolio": summary, "startup_s": summary["pool_startup_s"]})
    return Plan(Status.NOT_FOUND, f"timed out after {limit:g} s: no candidate of the portfolio "
                f"returned a plan", scenario, steps, schedule, Controls.from_schedule(steps, schedule),
                stats)
