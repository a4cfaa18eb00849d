"""Same input, same plan: the work limit against the time limit, idle and loaded.

The shipped scenarios and ``--generated`` generated ones (disk, circle and
clusters families, with obstacles) are planned four times, each phase in a
fresh process: with the work limit (``--work-limit``, the documented
default, and a time limit that does not bind) and with the time limit
(``--time-limit``), each once on an idle machine and once with ``--busy``
busy-loop processes beside it (spawned here). Each plan file is reduced to
what it says about the plan (timing fields dropped: ``time_s``, ``*_s``,
the times of ``gap_history``, ``stats.command``) and to its controls
alone; the table counts the scenarios whose plans differ between the idle
and the loaded run. With the work limit, 0 is expected; with the time
limit, the count is what machine load does to answers. It also prints the
work spent per second (for :data:`planner.budget.WORK_PER_SECOND`) and the
tunnel + ``field: {max_turn_rate: 2.0}`` command at ``--time-limit 5``,
idle and loaded (plan time and whole command).

Run::

    python benchmarks/bench_determinism.py [--generated 50] [--busy 2]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import multiprocessing
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"
GENEROUS_S = 600.0
#: stats keys that are timings (dropped before comparing)
_TIMING = {"time_s", "gap_history", "command", "startup_s", "stopped_by"}


def _spin(stop) -> None:
    while not stop.is_set():
        pass


class Busy:
    """``count`` busy-loop processes while the block runs."""

    def __init__(self, count: int):
        self.count = count

    def __enter__(self):
        self.stop = multiprocessing.Event()
        self.procs = [multiprocessing.Process(target=_spin, args=(self.stop,), daemon=True)
                      for _ in range(self.count)]
        for p in self.procs:
            p.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        for p in self.procs:
            p.join(5)
        return False


def _untimed(value):
    """The plan file without its timing fields (recursively)."""
    if isinstance(value, dict):
        return {k: _untimed(v) for k, v in value.items()
                if k not in _TIMING and not k.endswith("_s")}
    if isinstance(value, list):
        return [_untimed(v) for v in value]
    return value


def _digest(value) -> str:
    return hashlib.sha256(json.dumps(value, sort_keys=True).encode()).hexdigest()[:16]


def _worker(paths: list[str], work_limit: int | None, time_limit: float) -> None:
    """One phase, in its own process: print one JSON line per scenario."""
    import planner
    from planner.planfile import plan_to_dict
    from planner.warmup import warm_up

    warm_up()
    for path in paths:
        sc = planner.load_scenario(path)
        t0 = time.perf_counter()
        plan = planner.solve(sc, time_limit=time_limit, work_limit=work_limit)
        seconds = time.perf_counter() - t0
        data = plan_to_dict(plan)
        print(json.dumps({"path": path, "file": _digest(_untimed(data)),
                          "controls": _digest(data["controls"]), "status": plan.status.value,
                          "work": plan.stats.extra.get("work"), "seconds": seconds}), flush=True)


def _phase(paths, work_limit, time_limit, busy: int) -> dict:
    code = (f"import sys; sys.path.insert(0, {str(ROOT / 'benchmarks')!r}); "
            f"from bench_determinism import _worker; "
            f"_worker({[str(p) for p in paths]!r}, {work_limit!r}, {time_limit!r})")
    with Busy(busy):
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             check=True, cwd=ROOT).stdout
    return {r["path"]: r for r in map(json.loads, out.splitlines())}


def _generated(count: int, folder: Path) -> list[Path]:
    from planner.problem.generate import generate_family

    paths = []
    families = ("disk", "circle", "clusters")
    for q, family in enumerate(families):
        k = count // len(families) + (1 if q < count % len(families) else 0)
        if k:
            paths += generate_family(family, k, seed=20 + q, outdir=folder / family,
                                     robots=4 + 2 * q, obstacles=3)
    return paths


def _field_command(folder: Path, busy: int) -> tuple[float, float, float, str]:
    """(seconds on the command's own clock: reading, planning and writing;
    start-up seconds; whole command wall seconds; status) of tunnel + field
    at --time-limit 5."""
    text = (SCENARIOS / "tunnel.yaml").read_text()
    text = text.replace("map: maps/", f"map: {SCENARIOS / 'maps'}/")
    text = text.replace("\nplanner:", "\nfield: {max_turn_rate: 2.0}\nplanner:")
    path = folder / "tunnel_field.yaml"
    path.write_text(text)
    out = folder / "tunnel_field.json"
    with Busy(busy):
        t0 = time.perf_counter()
        res = subprocess.run([sys.executable, "-m", "planner", "plan", str(path), "-o", str(out),
                              "--time-limit", "5"], capture_output=True, text=True, cwd=ROOT)
        wall = time.perf_counter() - t0
    data = json.loads(out.read_text())
    own = float(res.stdout.split(" s of the ")[0].rsplit(" ", 1)[-1])  # "..., 4.2 s of the 5 s limit"
    return own, data["stats"]["command"]["startup_s"], wall, data["status"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generated", type=int, default=50, help="generated scenarios (default 50)")
    parser.add_argument("--busy", type=int, default=2, help="busy-loop processes when loaded (default 2)")
    parser.add_argument("--work-limit", type=int, default=None,
                        help="units of work (default planner.budget.DEFAULT_WORK_LIMIT)")
    parser.add_argument("--time-limit", type=float, default=2.0,
                        help="seconds for the time-limited phases (default 2)")
    parser.add_argument("--field-only", action="store_true",
                        help="only the tunnel + field command, idle and loaded")
    args = parser.parse_args()
    from planner.budget import DEFAULT_WORK_LIMIT

    work = DEFAULT_WORK_LIMIT if args.work_limit is None else args.work_limit
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        if args.field_only:
            return _field_lines(folder, args.busy)
        paths = sorted(SCENARIOS.glob("*.yaml")) + _generated(args.generated, folder)
        print(f"{len(paths)} scenarios ({args.generated} generated); busy processes when loaded: "
              f"{args.busy}")
        results = {}
        for name, w, t in (("work", work, GENEROUS_S), ("time", None, args.time_limit)):
            for load in (0, args.busy):
                t0 = time.perf_counter()
                results[name, load] = _phase(paths, w, t, load)
                print(f"  phase {name} limit, {'loaded' if load else 'idle'}: "
                      f"{time.perf_counter() - t0:.1f} s", flush=True)
        _summary(results, work, args)
        _field_lines(folder, args.busy)


def _summary(results: dict, work: int, args) -> None:
    """The table of differences, and the work spent per second."""
    print(f"\n{'limit':<28} {'files differ':>12} {'controls differ':>16} {'status differs':>15}")
    for name, label in (("work", f"--work-limit {work}"), ("time", f"--time-limit {args.time_limit:g}")):
        idle, loaded = results[name, 0], results[name, args.busy]
        keys = sorted(idle)
        files = sum(idle[k]["file"] != loaded[k]["file"] for k in keys)
        controls = sum(idle[k]["controls"] != loaded[k]["controls"] for k in keys)
        status = sum(idle[k]["status"] != loaded[k]["status"] for k in keys)
        print(f"{label:<28} {files:>6} / {len(keys):<5} {controls:>10} / {len(keys):<5} "
              f"{status:>9} / {len(keys):<5}")
        if name == "work":
            for k in keys:
                if idle[k]["file"] != loaded[k]["file"]:
                    print(f"    differs: {Path(k).name}")
    for load in (0, args.busy):
        rows = results["work", load].values()
        spent = sum(r["work"] or 0 for r in rows)
        seconds = sum(r["seconds"] for r in rows)
        slowest = max(rows, key=lambda r: r["seconds"])
        print(f"work phase {'loaded' if load else 'idle'}: {spent / max(seconds, 1e-9):.0f} units/s "
              f"({spent} units in {seconds:.1f} s); slowest {Path(slowest['path']).name} "
              f"{slowest['seconds']:.2f} s for {slowest['work']} units")


def _field_lines(folder: Path, busy: int) -> None:
    for load in (0, busy):
        for _ in range(2):
            own, startup, wall, status = _field_command(folder, load)
            print(f"tunnel + field, --time-limit 5, {'loaded' if load else 'idle'}: {status}, "
                  f"{own:.2f} s on the command's clock (read, plan, write), start-up {startup:.2f} s, "
                  f"whole command {wall:.2f} s", flush=True)


if __name__ == "__main__":
    main()
