"""Runs on a local process pool: forkserver workers that watch the driver, a
hard guard that kills a worker past its time, and a pool restarted after a
crash, with the runs in flight re-queued and suspects re-run alone."""

from __future__ import annotations

import multiprocessing
import os
import signal
import threading
import time
from collections import deque
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor
from concurrent.futures import wait as futures_wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Sequence

from ..errors import BackendError
from .runs import RunSpec, RunStatus, _run_limit, hard_guard
from .worker import _failed_row, _one_line, run_one

#: Pool breaks before any run has returned after which the pool is deemed
#: unable to start (rather than recording every run as crashed).
START_FAILURES = 5
#: Runs in flight per local worker (the running one and one queued behind it).
PREFETCH = 2


def _new_pool(workers: int) -> ProcessPoolExecutor:
    # forkserver: workers fork from a clean server that has imported the
    # planner once, so a pool restarted after a crash starts in milliseconds
    # and no driver thread is ever forked.
    ctx: multiprocessing.context.BaseContext
    try:
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(["planner.batch", "planner.coordination.search",
                                    "planner.coordination.space"])
    except ValueError:  # platforms without forkserver
        ctx = multiprocessing.get_context("spawn")
    return ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init,
                               initargs=(os.getpid(),))


#: How often a worker checks that the batch driver is still alive (seconds).
_WATCH_PERIOD = 0.5


def _worker_init(driver: int) -> None:
    # Ctrl-C goes to the whole process group; the driver alone handles it.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # A driver killed with kill -9 cannot stop its workers: each watches the
    # driver and exits when it is gone (a worker's parent is the forkserver,
    # so the driver's pid is passed in).
    threading.Thread(target=_exit_when_gone, args=(driver,), daemon=True,
                     name="planner-batch-watchdog").start()


def _exit_when_gone(pid: int) -> None:
    while True:
        time.sleep(_WATCH_PERIOD)
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            os._exit(1)  # nothing to report to: the driver is dead
        except PermissionError:  # the pid was reused by another user's process
            os._exit(1)
        if os.getppid() == 1:  # the forkserver died too: reparented to init
            os._exit(1)


def _kill_pool(pool: ProcessPoolExecutor) -> None:
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        try:
            proc.kill()
        except (OSError, ValueError, AttributeError):
            pass
    pool.shutdown(wait=False, cancel_futures=True)


def _run_local(specs: Sequence[RunSpec], outdir: Path, workers: int, record) -> None:
    runs = _LocalRuns(specs, outdir, workers, record)
    try:
        while runs.pending or runs.suspects or runs.inflight or runs.ready:
            pool_broken = runs.submit()
            while runs.ready:
                record(runs.ready.pop(0))
            now = time.monotonic()
            next_deadline = min((t + hard_guard(lim) for _, t, lim in runs.inflight.values()),
                                default=now)
            done, _ = futures_wait(list(runs.inflight),
                                   timeout=min(1.0, max(0.01, next_deadline - now)),
                                   return_when=FIRST_COMPLETED)
            broken = runs.collect(done)
            now = time.monotonic()
            overdue = [f for f, (_, t, lim) in runs.inflight.items() if now > t + hard_guard(lim)]
            if broken or overdue or pool_broken:
                runs.restart(broken, overdue, now)
    finally:
        _kill_pool(runs.pool)
        for row in runs.ready:  # finished before an interrupt: keep them
            record(row)


class _LocalRuns:
    """The local pool's bookkeeping: runs waiting, in flight, re-run alone
    after the pool broke, and finished but not yet recorded."""

    def __init__(self, specs: Sequence[RunSpec], outdir: Path, workers: int, record):
        self.outdir, self.workers, self.record = outdir, workers, record
        self.pending: deque[RunSpec] = deque(specs)
        self.suspects: deque[RunSpec] = deque()  # in flight when the pool broke: re-run alone
        self.breaks: dict[str, int] = {}
        self.inflight: dict = {}  # future -> (spec, started, limit)
        self.ready: list[dict] = []  # results recorded once the freed workers have new runs
        self.returned, self.pool_breaks = False, 0
        self.pool = _new_pool(workers)

    def submit(self) -> bool:
        """Hand runs to the pool; whether the pool was found broken."""
        source = self.suspects if self.suspects else self.pending
        # One run queued behind each busy worker, so a worker never idles
        # while the driver hands it the next run (short runs lost ~30%).
        room = ((0 if self.inflight else 1) if self.suspects
                else PREFETCH * self.workers - len(self.inflight))
        while source and room > 0:
            spec = source.popleft()
            limit = _run_limit(spec)
            try:
                fut = self.pool.submit(run_one, spec.task(self.outdir))
            except (BrokenProcessPool, OSError, RuntimeError):  # a run killed its worker
                source.appendleft(spec)
                return True
            start = time.monotonic()
            if len(self.inflight) >= self.workers:  # queued: it starts once a run ahead ends
                start += max(hard_guard(lim) for _, _, lim in self.inflight.values())
            self.inflight[fut] = (spec, start, limit)
            room -= 1
        return False

    def _row(self, spec: RunSpec, row: dict) -> dict:
        row["attempts"] = self.breaks.get(spec.key, 0) + 1
        return row

    def collect(self, done) -> list[RunSpec]:
        """Take the finished futures' rows; the runs whose worker died."""
        broken = []
        for fut in done:
            spec, _, _ = self.inflight.pop(fut)
            try:
                row = fut.result()
            except BrokenProcessPool:
                broken.append(spec)
            except Exception as exc:  # noqa: BLE001 - e.g. a result that cannot be pickled
                self.ready.append(_failed_row(spec, RunStatus.ERROR, _one_line(exc), 1))
            else:
                self.ready.append(self._row(spec, row))
                self.returned = True
        return broken

    def restart(self, broken: list[RunSpec], overdue: list, now: float) -> None:
        """A new pool after a worker died (``broken``) or overran (``overdue``):
        the overdue runs fail, the others are run again."""
        if not overdue:
            self.pool_breaks += 1
            if not self.returned and self.pool_breaks >= START_FAILURES:
                raise BackendError(
                    f"the worker processes died {self.pool_breaks} times before any run "
                    "returned; they cannot start (a script read from stdin cannot start "
                    "worker processes; run from a file or use 'planner batch')")
        solo = len(self.inflight) + len(broken) == 1
        for fut in overdue:
            spec, t, lim = self.inflight.pop(fut)
            self.record(_failed_row(spec, RunStatus.TIMEOUT,
                                    f"killed after {now - t:.1f} s (time limit {lim} s)",
                                    self.breaks.get(spec.key, 0) + 1))
        _kill_pool(self.pool)
        # The rest of the pool's futures fail too; collect what finished.
        futures_wait(list(self.inflight), timeout=10.0)
        innocent: list[RunSpec] = []
        for fut, (spec, _, _) in list(self.inflight.items()):
            try:
                row = fut.result(timeout=0)
            except Exception:  # noqa: BLE001 - BrokenProcessPool, cancelled, not done
                (broken if not overdue else innocent).append(spec)
            else:
                self.record(self._row(spec, row))
        self.inflight.clear()
        for spec in broken:
            self.breaks[spec.key] = self.breaks.get(spec.key, 0) + 1
            if solo and self.breaks[spec.key] >= 2 and self.returned:
                self.record(_failed_row(spec, RunStatus.CRASHED,
                                        "the worker process died (twice)", self.breaks[spec.key]))
            elif solo and not self.returned:  # let other runs show whether workers start at all
                self.pending.append(spec)
            else:
                self.suspects.append(spec)
        self.pending.extendleft(reversed(innocent))
        self.pool = _new_pool(self.workers)
