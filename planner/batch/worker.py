"""The worker function of a batch, :func:`run_one`: plain data in (a task),
plain data out (a results row); every failure is a row. The soft guard
interrupts a run that overstays inside the worker; test-only faults are
injected through ``$PLANNER_BATCH_FAULT``."""

from __future__ import annotations

import fnmatch
import os
import signal
import threading
import time
from pathlib import Path
from typing import Any, Mapping

from ..errors import ScenarioError
from ..planfile import write_plan
from ..problem.scenario import PlannerSettings, load_scenario
from ..pipeline import solve
from .runs import RESULT_FIELDS, RunSpec, RunStatus, soft_guard

__all__ = ["FAULT_ENV", "run_one"]

#: Environment variable read by workers for test-only fault injection.
FAULT_ENV = "PLANNER_BATCH_FAULT"


class _RunTimeout(BaseException):
    """Raised by the soft guard; a BaseException so ``except Exception`` in
    the planner cannot swallow it."""


def _base_row(task: Mapping) -> dict:
    row = dict.fromkeys(RESULT_FIELDS)
    row.update(scenario=task["key"], family=task["family"], repeat=task["repeat"],
               scenario_path=task["scenario"], time_limit=task.get("time_limit"),
               optimal_only=task.get("optimal_only"), work_limit=task.get("work_limit"),
               message="", error="", plan_file="", attempts=1)
    if task.get("seed") is not None:
        row["seed"] = task["seed"] + task["repeat"]
    return row


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _inject_fault(key: str) -> None:
    """Test-only fault injection, driven by ``$PLANNER_BATCH_FAULT``:
    ``KIND:PATTERN[;KIND:PATTERN...]`` with PATTERN an fnmatch pattern on the
    run key and KIND ``crash`` (segfault), ``hang`` (sleep with SIGALRM
    blocked, so only the hard guard stops it), ``sleep`` (sleep; the soft
    guard stops it), ``raise`` (RuntimeError) or ``slow`` (0.3 s pause)."""
    spec = os.environ.get(FAULT_ENV)
    if not spec:
        return
    for entry in spec.split(";"):
        kind, _, pattern = entry.partition(":")
        if not fnmatch.fnmatchcase(key, pattern or "*"):
            continue
        if kind == "crash":
            import ctypes

            ctypes.string_at(0)  # SIGSEGV
        elif kind == "hang":
            signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGALRM})
            time.sleep(3600)
        elif kind == "sleep":
            time.sleep(3600)
        elif kind == "raise":
            raise RuntimeError("injected fault")
        elif kind == "slow":
            time.sleep(0.3)


class _SoftGuard:
    """SIGALRM after ``seconds`` raises :class:`_RunTimeout` (main thread only;
    a Dask worker thread gets no soft guard)."""

    def __init__(self, seconds: float | None):
        self.seconds = seconds
        self.armed = (seconds is not None and hasattr(signal, "setitimer")
                      and threading.current_thread() is threading.main_thread())

    def __enter__(self):
        if self.armed:
            self.previous = signal.signal(signal.SIGALRM, self._fire)
            signal.setitimer(signal.ITIMER_REAL, self.seconds)
        return self

    def _fire(self, signum, frame):
        raise _RunTimeout()

    def __exit__(self, *exc):
        if self.armed:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, self.previous)
        return False


def run_one(task: Mapping[str, Any]) -> dict:
    """Plan one run and write its plan file; return its results row.

    Parameters
    ----------
    task : mapping
        Plain data from :meth:`RunSpec.task`: ``key``, ``scenario`` (path),
        ``family``, ``repeat``, ``seed`` (base or None), ``time_limit`` (or
        None), ``plan_path``.

    Returns
    -------
    dict
        The row, keys :data:`RESULT_FIELDS`. Never raises for a bad run: an
        invalid scenario gives status ``invalid``, any exception ``error``, a
        run past its soft guard ``timeout``, each with a one-line ``error``.
    """
    t0 = time.perf_counter()
    row = _base_row(task)
    limit = task.get("time_limit")
    try:
        guard = soft_guard(limit if limit is not None else PlannerSettings().time_limit)
        with _SoftGuard(guard) as soft:
            _inject_fault(task["key"])
            scenario = load_scenario(task["scenario"])
            if limit is None:  # the scenario's own limit: re-arm the guard for it
                limit = scenario.planner.time_limit
                if soft.armed:
                    signal.setitimer(signal.ITIMER_REAL, soft_guard(limit))
            row.update(n_robots=scenario.n_robots, n_obstacles=len(scenario.obstacles),
                       time_limit=limit)
            base = scenario.planner.seed if task.get("seed") is None else task["seed"]
            row["seed"] = base + task["repeat"]
            t_solve = time.perf_counter()
            plan = solve(scenario, time_limit=limit, seed=row["seed"],
                         optimal_only=task.get("optimal_only"), work_limit=task.get("work_limit"))
            # Measured here, not plan.stats.time_s: the same clock for every
            # status, including the fallback phases of solve().
            row["planning_time_s"] = time.perf_counter() - t_solve
            outcome = dict(
                status=plan.status.value, message=plan.message,
                cost=plan.cost if plan.success else None, optimal_cost=plan.optimal_cost,
                optimality_gap=plan.optimality_gap if plan.success else None,
                lower_bound=plan.lower_bound, eta=plan.steps.eta,
                collision_checks=plan.stats.collision_checks,
                switches=plan.stats.switches, planner=plan.stats.planner,
                work_limit=plan.scenario.planner.work_limit, work=plan.stats.extra.get("work"),
                stopped_by=plan.stats.extra.get("stopped_by"))
            # The row takes the plan's fields only once its file is written:
            # a run interrupted (or failing) while writing is a timeout (or
            # error) row without a cost, never one that claims a plan.
            write_plan(plan, task["plan_path"])
            row.update(outcome, plan_file=Path(task["plan_path"]).name)
    except ScenarioError as exc:
        row.update(status=RunStatus.INVALID.value, error=" ".join(str(exc).split()))
    except _RunTimeout:
        row.update(status=RunStatus.TIMEOUT.value, plan_file="",
                   error=f"interrupted after {time.perf_counter() - t0:.1f} s "
                         f"(time limit {limit} s)")
    except Exception as exc:  # noqa: BLE001 - isolation: every failure is a row
        row.update(status=RunStatus.ERROR.value, plan_file="", error=_one_line(exc))
    row["wall_time_s"] = time.perf_counter() - t0
    return row


def _failed_row(spec: RunSpec, status: RunStatus, error: str, attempts: int) -> dict:
    row = _base_row({"key": spec.key, "scenario": spec.scenario, "family": spec.family,
                     "repeat": spec.repeat, "seed": spec.seed, "time_limit": spec.time_limit,
                     "optimal_only": spec.optimal_only, "work_limit": spec.work_limit})
    row.update(status=status.value, error=error, attempts=attempts)
    return row
