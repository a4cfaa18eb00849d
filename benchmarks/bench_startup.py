"""Start-up time of ``import planner`` and of the command line, end to end.

Each command runs in a fresh interpreter ``--repeat`` times; the table
shows the median and the fastest wall time, and the median as a multiple
of the baseline ``python -c pass`` measured in the same run:

* ``import planner`` (lazy: nothing heavy is imported);
* eager import: every public name resolved plus ``scipy.spatial``, which
  is what ``import planner`` cost before the names became lazy (0.1.0);
* ``planner --help``, ``planner --version``;
* ``planner plan scenarios/fig1.yaml -o PLAN.json`` (load, plan, certify,
  write: the whole command);
* ``planner render PLAN.json -o FIG.png`` (matplotlib's import included).

Run::

    python benchmarks/bench_startup.py [--repeat 7]

Targets: ``import planner`` <= 0.3 s, ``planner plan fig1`` <= 1 s. Wall
times depend on the machine and on what else runs on it.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FIG1 = ROOT / "scenarios" / "fig1.yaml"
EAGER = ("import planner, scipy.spatial\n"
         "for name in planner.__all__:\n    getattr(planner, name)")


def _time(argv, repeat: int) -> list[float]:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)
        times.append(time.perf_counter() - t0)
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7, help="runs per command (default 7)")
    args = parser.parse_args()
    py = sys.executable
    cli = [py, "-m", "planner"]
    with tempfile.TemporaryDirectory() as tmp:
        plan, fig = str(Path(tmp) / "fig1.plan.json"), str(Path(tmp) / "fig1.png")
        cases = [
            ("python -c pass (baseline)", [py, "-c", "pass"], None),
            ("import planner", [py, "-c", "import planner"], 0.3),
            ("eager import (0.1.0 equivalent)", [py, "-c", EAGER], None),
            ("planner --help", cli + ["--help"], None),
            ("planner --version", cli + ["--version"], None),
            ("planner plan fig1.yaml", cli + ["plan", str(FIG1), "-o", plan], 1.0),
            ("planner render fig1 plan -> png", cli + ["render", plan, "-o", fig], None),
        ]
        rows = [(name, _time(argv, args.repeat), target) for name, argv, target in cases]
    base = statistics.median(rows[0][1])
    print(f"{'command':34s} {'median s':>9s} {'min s':>7s} {'x pass':>7s}  target")
    for name, times, target in rows:
        med = statistics.median(times)
        verdict = "" if target is None else f"<= {target:g} s: {'met' if med <= target else 'NOT met'}"
        print(f"{name:34s} {med:9.3f} {min(times):7.3f} {med / base:7.1f}  {verdict}")
    print(f"({args.repeat} runs each, {py})")


if __name__ == "__main__":
    main()
