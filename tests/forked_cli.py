"""``python -m planner ARGS`` processes for the price of one start-up.

Each case still runs in its own process, in its own working directory, with
its own stdout and stderr, and ends with its own exit status: a server
process imports the stack once (what every ``python -m planner`` pays first,
about 0.4 s of CPU), then forks one child per case, which becomes
``python -m planner ARGS``: the same ``__main__``, the same exit path (an
uncaught exception prints its traceback and exits 1; atexit handlers run),
stdin from /dev/null. Only the start-up is shared.

One server per test process, started on first use and kept for the session
(:func:`run_planner` for one case, like ``subprocess.run``; :func:`run_many`
for many at once, tests/test_hostile.py). A test that must see a fresh
interpreter (what is imported, the start-up time, another process's hash
seed) runs ``subprocess.run`` itself. A case run while the test has changed
the environment runs as a plain subprocess (a forked child would see the
server's), as every case does under ``TESTS_FORKED_CLI=0``. The server's own stderr must stay empty, so a warning printed at
import time fails the run instead of hiding in it.
"""

from __future__ import annotations

import atexit
import gc
import json
import os
import select
import shutil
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


#: Environment variables that may differ between the server and a test
#: without changing what a command does (pytest sets the first per test).
_IGNORED_ENV = {"PYTEST_CURRENT_TEST"}


def _env_key(env) -> dict:
    return {k: v for k, v in env.items() if k not in _IGNORED_ENV}


#: The environment the server starts with: the test process's before any test ran.
_BASE_ENV = dict(os.environ)

#: ``TESTS_FORKED_CLI=0``: every case a plain subprocess (the timing pass runs
#: a case or two, fewer than the server's start-up is worth).
_FORK = os.environ.get("TESTS_FORKED_CLI", "1") != "0"


class _Server:
    """The forking server of this process and the files its cases write."""

    def __init__(self):
        self.folder = tempfile.mkdtemp(prefix="forked-cli-")
        self.errors = Path(self.folder, "server.err")
        with open(self.errors, "w") as err:
            self.proc = subprocess.Popen([sys.executable, __file__], stdin=subprocess.PIPE,
                                         stdout=subprocess.PIPE, stderr=err, text=True, bufsize=1,
                                         env=_BASE_ENV)
        self.next_id = 0

    def send(self, argv, cwd, timeout: float) -> int:
        k, self.next_id = self.next_id, self.next_id + 1
        request = {"id": k, "argv": [str(a) for a in argv], "cwd": str(cwd), "timeout": timeout,
                   "out": self.folder}
        self.proc.stdin.write(json.dumps(request) + "\n")
        self.proc.stdin.flush()
        return k

    def receive(self) -> tuple[int, Outcome]:
        line = self.proc.stdout.readline()
        problem = self.errors.read_text()
        assert line and problem == "", (self.proc.poll(), problem)
        r = json.loads(line)
        out, err = (Path(self.folder, f"{r['id']}.{s}") for s in ("out", "err"))
        stdout, stderr = out.read_text(errors="replace"), err.read_text(errors="replace")
        out.unlink()
        err.unlink()
        if r["returncode"] is None:
            stderr = f"no answer in {r['timeout']:g} s"
        return r["id"], Outcome(r["returncode"], stdout, stderr, r["seconds"], r["cpu"])

    def close(self):
        self.proc.stdin.close()  # the server ends when its input does
        self.proc.wait()
        shutil.rmtree(self.folder, ignore_errors=True)


_server: _Server | None = None


def _the_server() -> _Server:
    global _server
    if _server is None or _server.proc.poll() is not None:
        _server = _Server()
        atexit.register(_server.close)
    return _server


def run_many(cases, jobs: int = 4, timeout: float = 120.0) -> list[Outcome]:
    """Run ``python -m planner ARGV`` for each ``(argv, cwd)`` in ``cases``,
    at most ``jobs`` at a time; outcomes in the order of ``cases``."""
    server, cases = _the_server(), list(cases)
    index, results, sent = {}, [None] * len(cases), 0
    while sent < len(cases) or index:
        while sent < len(cases) and len(index) < jobs:
            argv, cwd = cases[sent]
            index[server.send(argv, cwd, timeout)] = sent
            sent += 1
        k, outcome = server.receive()
        results[index.pop(k)] = outcome
    return results


def run_planner(args, cwd=None, timeout: float = 120.0) -> subprocess.CompletedProcess:
    """``subprocess.run([sys.executable, "-m", "planner", *args], capture_output=True,
    text=True, timeout=timeout, cwd=cwd)``, forked from the warm server."""
    argv = [sys.executable, "-m", "planner", *map(str, args)]
    if not _FORK or _env_key(os.environ) != _env_key(_BASE_ENV):  # a change would not reach the child
        return subprocess.run(argv, capture_output=True, text=True, timeout=timeout, cwd=cwd)
    (outcome,) = run_many([(argv[3:], os.getcwd() if cwd is None else cwd)], jobs=1, timeout=timeout)
    if outcome.returncode is None:
        raise subprocess.TimeoutExpired(argv, timeout)
    return subprocess.CompletedProcess(argv, outcome.returncode, outcome.stdout, outcome.stderr)


#: What the commands import beyond planner.warmup's stacks.
_STACK = ("planner.cli", "planner.render", "planner.batch", "planner.problem.generate",
          "planner.closedloop.feedback", "planner.closedloop.replan", "planner.control.export")

#: What drawing imports (planner.render, inside its functions): imported by
#: the server once a case asks to draw (most cases never do).
_DRAWING = ("matplotlib.figure", "matplotlib.backends.backend_agg", "matplotlib.patches",
            "matplotlib.collections", "matplotlib.animation")


def _draws(argv) -> bool:
    return bool(argv) and (argv[0] in ("render", "animate") or "--plot" in argv)


def _requests(running: dict):
    """The requests on stdin, one JSON object a line, as they arrive; None
    when none has arrived within a few milliseconds while cases are running
    (with none running, it waits)."""
    buffered = b""
    while True:
        ready, _, _ = select.select([0], [], [], 0.002 if running else None)
        if not ready:
            yield None
            continue
        chunk = os.read(0, 1 << 16)
        if not chunk:
            return
        buffered += chunk
        *lines, buffered = buffered.split(b"\n")
        for line in lines:
            yield json.loads(line)


def _serve():
    """Fork a child for each request as it arrives and print each case's
    report as a JSON line when it ends. Returns the case in a child; the
    server exits when its input has ended and every case has reported."""
    import importlib

    from planner.warmup import warm_up

    warm_up()  # the start-up all the children share: every stack a command imports
    for name in _STACK:
        importlib.import_module(name)
    gc.freeze()  # the children's collections leave the server's objects (and pages) alone

    running: dict[int, tuple[dict, float]] = {}  # pid -> (case, start)
    requests = _requests(running)
    ended = False
    while not ended or running:
        case = None if ended else next(requests, StopIteration)
        if case is StopIteration:
            ended = True
        elif case is not None:
            if _draws(case["argv"]):
                for name in _DRAWING:
                    importlib.import_module(name)
            sys.stdout.flush()
            sys.stderr.flush()
            pid = os.fork()
            if pid == 0:
                return case
            running[pid] = (case, time.monotonic())
            continue
        _reap(running)
        if ended and running:
            time.sleep(0.002)
    sys.stdout.flush()
    os._exit(0)  # every case has reported: no tear-down of the whole stack (a second or two)


def _reap(running: dict) -> None:
    """Report the cases that have ended, and kill (and report) those past their timeout."""
    while running:
        pid, status, usage = os.wait4(-1, os.WNOHANG)
        if not pid:
            break
        case, t0 = running.pop(pid)
        _report(case, os.waitstatus_to_exitcode(status), time.monotonic() - t0, usage.ru_utime + usage.ru_stime)
    for pid, (case, t0) in list(running.items()):
        if time.monotonic() - t0 > case["timeout"]:  # that case fails, the others still report
            os.kill(pid, 9)
            os.waitpid(pid, 0)
            running.pop(pid)
            _report(case, None, time.monotonic() - t0, None)


def _report(case: dict, returncode, seconds: float, cpu) -> None:
    print(json.dumps({"id": case["id"], "returncode": returncode, "seconds": seconds, "cpu": cpu,
                      "timeout": case["timeout"]}), flush=True)


def _become(case: dict) -> None:
    """Turn this forked child into ``python -m planner ARGV`` started in ``case["cwd"]``."""
    os.chdir(case["cwd"])
    k, out = case["id"], case["out"]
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
    _child = _serve()
    _become(_child)
    del _child
    _run_child()
