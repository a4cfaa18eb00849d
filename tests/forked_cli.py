"""Many ``python -m planner ARGS`` processes for the price of one start-up.

Each case of :func:`run_many` still runs in its own process, in its own
working directory, with its own stdout and stderr, and ends with its own exit
status: a server process imports ``planner.cli`` once (what every
``python -m planner`` pays first, about 0.5 s of CPU), then forks one child
per case, which becomes ``python -m planner ARGS``: the same ``__main__``,
the same exit path (an uncaught exception prints its traceback and exits 1;
atexit handlers run), stdin from /dev/null. Only the start-up is shared.

Used where one module asks the real command line about many bad inputs
(tests/test_hostile.py). The server's own stderr must stay empty, so a
warning printed at import time fails the run instead of hiding in it.
"""

from __future__ import annotations

import gc
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Outcome:
    """What ``subprocess.run(..., capture_output=True, text=True)`` tells, and how long it took."""

    returncode: int | None  # None: killed after the timeout
    stdout: str
    stderr: str
    seconds: float
    cpu_s: float | None  # user + system time of the case's process


def run_many(cases, jobs: int = 4, timeout: float = 120.0) -> list[Outcome]:
    """Run ``python -m planner ARGV`` for each ``(argv, cwd)`` in ``cases``,
    at most ``jobs`` at a time; outcomes in the order of ``cases``."""
    with tempfile.TemporaryDirectory(prefix="forked-cli-") as out:
        request = {"jobs": jobs, "timeout": timeout, "out": out,
                   "cases": [{"argv": [str(a) for a in argv], "cwd": str(cwd)} for argv, cwd in cases]}
        server = subprocess.run([sys.executable, __file__], input=json.dumps(request), capture_output=True,
                                text=True, timeout=timeout * max(1, len(cases)))
        assert server.returncode == 0 and server.stderr == "", (server.returncode, server.stderr)
        reports = json.loads(server.stdout)
        return [Outcome(r["returncode"], Path(out, f"{k}.out").read_text(errors="replace"),
                        Path(out, f"{k}.err").read_text(errors="replace") if r["returncode"] is not None
                        else f"no answer in {timeout:g} s", r["seconds"], r["cpu"])
                for k, r in enumerate(reports)]


#: What the commands import beyond planner.warmup's stacks.
_STACK = ("planner.cli", "planner.render", "planner.batch", "planner.problem.generate",
          "planner.closedloop.feedback", "planner.closedloop.replan", "planner.control.export",
          "matplotlib.pyplot")


def _serve(request: dict):
    """Fork the cases, at most ``jobs`` at a time, and print their reports as
    JSON. Returns the case (with its index) in a child, None in the server."""
    import importlib

    from planner.warmup import warm_up

    warm_up()  # the start-up all the children share: every stack a command imports
    for name in _STACK:
        importlib.import_module(name)
    gc.freeze()  # the children's collections leave the server's objects (and pages) alone

    cases, jobs, timeout = request["cases"], request["jobs"], request["timeout"]
    reports: list = [None] * len(cases)
    running: dict[int, tuple[int, float]] = {}  # pid -> (case, start)
    todo = list(range(len(cases)))
    while todo or running:
        while todo and len(running) < jobs:
            k = todo.pop(0)
            sys.stdout.flush()
            sys.stderr.flush()
            pid = os.fork()
            if pid == 0:
                return k, cases[k]
            running[pid] = (k, time.monotonic())
        pid, status, usage = os.wait4(-1, os.WNOHANG)
        if pid:
            k, t0 = running.pop(pid)
            reports[k] = {"returncode": os.waitstatus_to_exitcode(status), "seconds": time.monotonic() - t0,
                          "cpu": usage.ru_utime + usage.ru_stime}
            continue
        for pid, (k, t0) in list(running.items()):
            if time.monotonic() - t0 > timeout:  # that case fails, the others still report
                os.kill(pid, 9)
                os.waitpid(pid, 0)
                running.pop(pid)
                reports[k] = {"returncode": None, "seconds": time.monotonic() - t0, "cpu": None}
        time.sleep(0.002)
    gc.unfreeze()  # so that the server's own exit frees everything (or OMPL's bindings report leaks)
    json.dump(reports, sys.stdout)
    return None


def _become(k: int, case: dict, out: str) -> None:
    """Turn this forked child into ``python -m planner ARGV`` started in ``case["cwd"]``."""
    os.chdir(case["cwd"])
    for fd, path, flags in ((0, os.devnull, os.O_RDONLY),
                            (1, f"{out}/{k}.out", os.O_WRONLY | os.O_CREAT | os.O_TRUNC),
                            (2, f"{out}/{k}.err", os.O_WRONLY | os.O_CREAT | os.O_TRUNC)):
        new = os.open(path, flags, 0o600)
        os.dup2(new, fd)
        os.close(new)
    sys.argv = ["-m", *case["argv"]]  # run_module puts planner/__main__.py first, as -m does
    sys.path[0] = os.getcwd()  # -m puts the working directory first on the path


def _exit_code(exc: BaseException) -> int:
    """The exit status the interpreter gives an exception that ends ``__main__``
    (printing it as the interpreter does)."""
    if isinstance(exc, SystemExit):
        if exc.code is None or isinstance(exc.code, int):
            return exc.code or 0
        print(exc.code, file=sys.stderr)
        return 1
    sys.excepthook(type(exc), exc, exc.__traceback__)
    return 1


def _run_child() -> None:
    """``python -m planner``, then the interpreter's exit (non-daemon threads
    joined, atexit handlers run, streams flushed) without its tear-down of
    every object, which in a fork would copy the whole server's memory."""
    import atexit
    import runpy
    import threading

    try:
        runpy.run_module("planner", run_name="__main__", alter_sys=True)
        code = 0
    except BaseException as exc:  # noqa: BLE001  (what the interpreter itself catches)
        code = _exit_code(exc)
    for thread in threading.enumerate():
        if thread is not threading.main_thread() and not thread.daemon:
            thread.join()
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        stream.flush()
    os._exit(code)


if __name__ == "__main__":
    _request = json.load(sys.stdin)
    _child = _serve(_request)
    if _child is not None:
        _become(*_child, _request["out"])
        del _request, _child
        _run_child()
