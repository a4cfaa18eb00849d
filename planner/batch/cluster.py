"""Runs on a Dask distributed cluster: the same worker function, a hard
guard that cancels a run past its time, crashes as Dask reports them."""

from __future__ import annotations

import math
import os
import queue
import time
from collections import deque
from pathlib import Path
from typing import Sequence

from ..errors import InputError
from ..warmup import warm_up
from .runs import RunSpec, RunStatus, _run_limit, hard_guard
from .worker import _failed_row, _one_line, run_one

def _connect(address: str):
    """A Dask client of the scheduler at ``address`` (not the default client)."""
    try:
        from distributed import Client
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise InputError(f"--scheduler needs dask.distributed ({exc})") from None
    _check_address(address)
    try:
        return Client(address, timeout="10s", set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError(f"scheduler {address}: cannot connect ({_one_line(exc)})") from None


def _check_address(address: str) -> None:
    """Refuse a malformed scheduler address before a Client exists (a Client
    that failed to start hangs 20 s in its destructor)."""
    from distributed.comm import parse_address
    from distributed.comm.addressing import parse_host_port

    try:
        scheme, location = parse_address(address, strict=True)
        if scheme in ("tcp", "tls", "ws", "wss", "ucx"):
            host, port = parse_host_port(location)
            if not host or not 0 < int(port) < 65536:
                raise ValueError("expected host:port")
    except (ValueError, TypeError) as exc:
        raise InputError(f"--scheduler: {address!r} is not a scheduler address like "
                         f"tcp://host:8786 ({_one_line(exc)})") from None


def _run_dask(specs: Sequence[RunSpec], outdir: Path, client, record) -> None:
    from distributed.scheduler import KilledWorker

    client.run(warm_up)  # every worker imports the planning stack before its runs are timed
    pending: deque[RunSpec] = deque(specs)
    inflight: dict = {}
    finished: queue.Queue = queue.Queue()  # filled by the futures' done callbacks
    try:
        slots, counted = 1, -math.inf
        while pending or inflight:
            if time.monotonic() - counted > 5.0:  # workers may join or leave overnight
                slots, counted = max(1, sum(client.nthreads().values())), time.monotonic()
            while pending and len(inflight) < slots:
                spec = pending.popleft()
                fut = client.submit(run_one, spec.task(outdir), pure=False,
                                    key=f"planner-batch-{spec.key}-{os.getpid()}-{time.time_ns()}")
                inflight[fut] = (spec, time.monotonic(), _run_limit(spec))
                fut.add_done_callback(finished.put)
            now = time.monotonic()
            next_deadline = min(t + hard_guard(lim) for _, t, lim in inflight.values())
            done = []
            try:
                done.append(finished.get(timeout=min(1.0, max(0.01, next_deadline - now))))
                while True:
                    done.append(finished.get_nowait())
            except queue.Empty:
                pass
            for fut in done:
                if fut not in inflight:  # cancelled after its guard
                    continue
                spec, _, _ = inflight.pop(fut)
                try:
                    row = fut.result()
                except KilledWorker as exc:
                    row = _failed_row(spec, RunStatus.CRASHED, _one_line(exc), 2)
                except Exception as exc:  # noqa: BLE001
                    row = _failed_row(spec, RunStatus.ERROR, _one_line(exc), 1)
                record(row)
            now = time.monotonic()
            for fut, (spec, t, lim) in list(inflight.items()):
                if now > t + hard_guard(lim):
                    del inflight[fut]
                    fut.cancel()
                    record(_failed_row(spec, RunStatus.TIMEOUT,
                                       f"cancelled after {now - t:.1f} s (time limit {lim} s)", 1))
    finally:
        for fut in inflight:
            fut.cancel()
