"""A map of isolated blocked cells (issue 23 item 4, issue 25): the stages
of ``planner plan`` that touched every obstacle, new against old in the
same process.

The map is N x N (default 400: 40 000 one-cell obstacles), every other cell
of every other row blocked; two robots of radius 0.3. Printed, each the
median of ``--repeat`` runs, with the ratio old / new:

* certificate set-up: one shapely Polygon per obstacle (the old path,
  rebuilt here) against the certificate's vectorised polygons and index;
* one certificate call on a two-row table (new only: its old cost was the
  set-up above plus a loop over every polygon per row);
* path bound set-up: every obstacle buffered one by one and merged (the old
  ``RelaxedSpace``) against the vectorised, local one for robot 0;
* writing the plan file: a ``json.dumps`` per line (the old encoder)
  against one encoder for every line.

    .venv/bin/python benchmarks/bench_many_obstacles.py            # about a minute
    .venv/bin/python benchmarks/bench_many_obstacles.py --size 200 --repeat 5

Then the whole command, ``planner plan --time-limit T`` for T in 1 and 5,
is timed as a subprocess (its own line of stage times: reading, which the
budget covers, and writing, which names the map instead of listing its
40 000 polygons; ``--only-command`` runs just these; ``--check-gaps`` adds
their four largest gaps between two deadline checks in CPU seconds, which
the load hardly changes: a stage overruns by at most its largest gap).
Timings are wall
clock on a shared machine: noisy; the ratios are the point.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from unittest import mock

import numpy as np
import shapely

from planner import Controls, certify
from planner import _atomic
from planner.certificate import _Local
from planner.fallback.bounds import QUAD_SEGS, RelaxedSpace
from planner.planfile import plan_to_dict, read_plan, write_plan
from planner.problem.maps import movingai_text
from planner.problem.scenario import DiskObstacle, load_scenario


def write_map(folder: Path, n: int) -> Path:
    blocked = np.zeros((n, n), bool)
    blocked[1::2, 1::2] = True
    (folder / "iso.map").write_text(movingai_text(blocked))
    path = folder / "iso.yaml"
    path.write_text("map: iso.map\nrobots:\n  - {start: [0.5, 0.5], goal: [30.5, 20.5], radius: 0.3}\n"
                    "  - {start: [2.5, 0.5], goal: [32.5, 20.5], radius: 0.3}\n")
    return path


def median_time(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def old_certificate_setup(scenario):
    """The pre-fix set-up: one Polygon per obstacle, then the index."""
    polys = [(o, shapely.Polygon(obs.vertices)) for o, obs in enumerate(scenario.obstacles)
             if hasattr(obs, "vertices")]
    return shapely.STRtree([p for _, p in polys])


def old_relaxed_space(scenario, radius):
    """The pre-fix path bound set-up: every obstacle buffered and merged."""
    geoms = [shapely.Point(o.center).buffer(o.radius + radius, quad_segs=QUAD_SEGS)
             if isinstance(o, DiskObstacle) else
             shapely.Polygon(o.vertices).buffer(radius, quad_segs=QUAD_SEGS)
             for o in scenario.obstacles]
    return shapely.union_all(geoms)


def old_json_lines(data):
    """json_lines with a new encoder per line (as ``json.dumps(v, allow_nan=False)`` made)."""
    real = json.JSONEncoder

    def fresh(**kw):
        return type("Fresh", (), {"encode": staticmethod(lambda v: real(**kw).encode(v))})()

    with mock.patch.object(json, "JSONEncoder", fresh):
        return _atomic.json_lines(data)


#: ``planner plan`` with the gaps between its deadline checks traced
#: (``--check-gaps``): the four largest, in CPU seconds, on stderr.
TRACED = """import sys
from planner.budget import tracing_checks
from planner.cli import main
with tracing_checks() as gaps:
    code = main(sys.argv[1:])
    gaps.tick("command returned")
for where, gap in gaps.worst(4):
    print(f"gap {gap.cpu:.3f} cpu s / {gap.wall:.3f} wall s  {gap.since} -> {where} ({gap.count} checks; "
          f"gc {gap.gc:.3f} s)", file=sys.stderr)
sys.exit(code)
"""


def command(scenario_path: Path, limit: float, out: Path, check_gaps: bool = False) -> str:
    t = time.perf_counter()
    res = subprocess.run([sys.executable, *(["-c", TRACED] if check_gaps else ["-m", "planner"]), "plan",
                          str(scenario_path), "--time-limit", str(limit), "-o", str(out)],
                         capture_output=True, text=True)
    wall = time.perf_counter() - t
    line = (res.stdout or res.stderr).strip().splitlines()[0] if (res.stdout or res.stderr) else ""
    gaps = "".join(f"\n    {g}" for g in res.stderr.splitlines() if g.startswith("gap "))
    return f"  plan --time-limit {limit:g}: exit {res.returncode}, {wall:.2f} s wall; {line[:160]}{gaps}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size", type=int, default=400)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-command", action="store_true", help="skip the whole-command runs")
    ap.add_argument("--only-command", action="store_true",
                    help="only the whole-command runs (the old paths above take minutes under load)")
    ap.add_argument("--check-gaps", action="store_true",
                    help="the whole-command runs print their largest CPU gaps between deadline checks")
    ap.add_argument("--limits", type=float, nargs="+", default=[1.0, 5.0],
                    help="the whole-command runs' time limits")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        path = write_map(folder, args.size)
        if args.only_command:
            for limit in args.limits:
                print(command(path, limit, folder / f"out{limit:g}.json", args.check_gaps))
            return 0
        t = time.perf_counter()
        sc = load_scenario(path)
        print(f"{args.size} x {args.size} map, {len(sc.obstacles)} obstacles; "
              f"read in {time.perf_counter() - t:.2f} s")
        rows = []
        old = median_time(lambda: old_certificate_setup(sc), args.repeat)
        new = median_time(lambda: _Local(sc), args.repeat)
        rows.append(("certificate set-up", old, new))
        ctl = Controls([np.pi / 2, 0.0], [3.0, 7.0], [[0.0, 1.0], [1.0, 0.0]])
        print(f"  one certificate call (two rows): {median_time(lambda: certify(sc, ctl), args.repeat):.3f} s")
        start, goal = sc.starts[0], sc.goals[0]
        region = ((start + goal) / 2, 0.5 * 45.0)  # a known path of 45
        old = median_time(lambda: old_relaxed_space(sc, 0.3), 1)
        new = median_time(lambda: RelaxedSpace(sc, 0.3, region), args.repeat)
        rows.append(("path bound set-up (robot 0)", old, new))
        plan_path = folder / "p.json"
        subprocess.run([sys.executable, "-m", "planner", "plan", str(path), "--time-limit", "3",
                        "-o", str(plan_path)], capture_output=True)
        plan = read_plan(plan_path)
        data = plan_to_dict(plan)
        old = median_time(lambda: old_json_lines(data), args.repeat)
        new = median_time(lambda: _atomic.json_lines(data), args.repeat)
        assert old_json_lines(data) == _atomic.json_lines(data)
        rows.append(("plan file text", old, new))
        print(f"  writing the plan file (new, whole): "
              f"{median_time(lambda: write_plan(plan, folder / 'w.json', certified=True), args.repeat):.3f} s")
        for name, old, new in rows:
            print(f"  {name:30s} old {old:8.3f} s  new {new:8.3f} s  ratio old/new {old / new:7.1f}")
        if not args.no_command:
            for limit in args.limits:
                print(command(path, limit, folder / f"out{limit:g}.json", args.check_gaps))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
