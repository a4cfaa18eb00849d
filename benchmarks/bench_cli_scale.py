"""The user-facing pipeline at swarm scale: generate -> load -> solve -> write
-> read, and `planner plan` end to end against its --time-limit.

For each n, one scenario of `planner generate FAMILY` (default disk, point
robots: they never collide, so every stage has full-size inputs; its eta
grows with n, 46 at 1e4 and 90 at 1e5) or, with ``--eta K``, of
benchmarks/swarm.py (exactly K steps) written as `planner generate` writes
files; then each stage timed in this process next to a baseline for the
same data:

- generate: `generate_family` (placement, validation, YAML text) vs
  benchmarks/swarm.py's vectorized generator (placement only);
- load: `load_scenario` vs `yaml.load(text, CSafeLoader)` alone and
  vs `json.loads` of the same content (the parsing floor);
- solve: `solve` vs `optimal_steps` (the hull controller) on the same robots;
- write: `write_plan` + `write_controls_csv` vs `json.dumps` of the plan's
  content alone;
- read: `read_plan` vs `json.loads` of the file alone;
- CLI: `planner plan FILE -o .. --csv .. --time-limit L` in a subprocess:
  its wall time (Python start included) vs L, the time outside solve() and
  the overrun (wall - L).

Timings on a shared 2-core machine are noisy: compare the ratios.

    .venv/bin/python benchmarks/bench_cli_scale.py            # n = 1e3, 1e4
    .venv/bin/python benchmarks/bench_cli_scale.py --full     # and n = 1e5
    .venv/bin/python benchmarks/bench_cli_scale.py --sizes 100000 --eta 4 --time-limit 10
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from swarm import swarm  # noqa: E402

from planner.control.steps import optimal_steps  # noqa: E402
from planner.errors import PlanFileError  # noqa: E402
from planner.planfile import plan_to_dict, read_plan, write_controls_csv, write_plan  # noqa: E402
from planner.planfile import scenario_to_dict  # noqa: E402
from planner.problem.generate import generate_family, scenario_yaml  # noqa: E402
from planner.problem.scenario import load_scenario  # noqa: E402
from planner import solve  # noqa: E402

PLANNER = [sys.executable, "-m", "planner"]


def timed(fn, *args, **kw):
    t = time.perf_counter()
    out = fn(*args, **kw)
    return time.perf_counter() - t, out


def row(n: int, args, root: Path) -> dict:
    out = {"n": n}
    folder = root / f"n{n}"
    out["swarm_s"], made = timed(swarm, np.random.default_rng(args.seed), n, args.eta or 4,
                                 radius=args.radius)
    if args.eta:  # the swarm's scenario, written as `planner generate` writes files
        folder.mkdir(parents=True)
        path = folder / "swarm.yaml"
        mapping = {k: v for k, v in scenario_to_dict(made).items() if k in ("name", "robots")}
        out["generate_s"], _ = timed(lambda: path.write_text(scenario_yaml(mapping)))
    else:
        out["generate_s"], paths = timed(generate_family, args.family, 1, args.seed, folder,
                                         robots=n, radius=args.radius)
        path = paths[0]
    text = path.read_text()
    out["yaml_s"], data = timed(yaml.load, text, Loader=yaml.CSafeLoader)
    dumped = json.dumps(data)
    out["json_s"], _ = timed(json.loads, dumped)
    out["load_s"], scenario = timed(load_scenario, path)
    out["steps_s"], steps = timed(optimal_steps, scenario.displacements, scenario.max_speeds)
    out["eta"] = steps.eta
    out["solve_s"], plan = timed(solve, scenario, time_limit=args.time_limit)
    out["status"] = plan.status.value
    plan_file, csv_file = folder / "plan.json", folder / "controls.csv"
    out["dumps_s"], _ = timed(lambda: json.dumps(plan_to_dict(plan)))
    out["write_s"], _ = timed(write_plan, plan, plan_file)
    if plan.success:
        t, _ = timed(write_controls_csv, plan, csv_file)
        out["write_s"] += t
    out["mb"] = plan_file.stat().st_size / 2 ** 20
    raw = plan_file.read_text()
    out["loads_s"], _ = timed(json.loads, raw)
    del raw
    try:
        out["read_s"], _ = timed(read_plan, plan_file)
    except PlanFileError as exc:  # a plan file beyond read_plan's size limit
        out["read_s"], out["read_error"] = float("nan"), str(exc).split(": ", 1)[-1]
    cli_plan, cli_csv = folder / "cli.plan.json", folder / "cli.csv"
    t0 = time.perf_counter()
    res = subprocess.run(PLANNER + ["plan", str(path), "-o", str(cli_plan), "--csv", str(cli_csv),
                                    "--time-limit", str(args.time_limit)],
                         capture_output=True, text=True)
    out["cli_s"] = time.perf_counter() - t0
    if res.returncode not in (0, 1):
        raise SystemExit(f"planner plan failed ({res.returncode}): {res.stderr.strip()}")
    stats = json.loads(cli_plan.read_text())["stats"]
    out["cli_solve_s"] = stats["command"]["solve_s"]
    out["cli_solve_limit_s"] = stats["command"]["solve_time_limit_s"]
    out["cli_read_s"] = stats["command"]["read_s"]
    out["cli_status"] = json.loads(cli_plan.read_text())["status"]
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", action="store_true", help="also n = 1e5 (a few minutes)")
    ap.add_argument("--sizes", type=int, nargs="*", help="robot counts (default 1000 10000)")
    ap.add_argument("--family", default="disk", choices=["disk", "circle", "clusters"])
    ap.add_argument("--radius", type=float, default=0.0)
    ap.add_argument("--eta", type=int, help="use benchmarks/swarm.py with exactly ETA steps instead")
    ap.add_argument("--time-limit", type=float, default=5.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    sizes = args.sizes or ([1000, 10000] + ([100000] if args.full else []))
    L = args.time_limit
    source = (f"swarm.py eta {args.eta}" if args.eta else f"planner generate {args.family}")
    print(f"{source} --radius {args.radius:g}, planner plan --time-limit {L:g}"
          " (seconds; ratios in brackets; shared machine: noisy)", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            r = row(n, args, Path(tmp))
            outside = r["cli_s"] - r["cli_solve_s"]
            print(f"\nn = {n}  (eta {r['eta']}, {r['status']}, plan file {r['mb']:.1f} MiB)")
            what = "write yaml" if args.eta else "generate  "  # --eta: the swarm's file only
            print(f"  {what}{r['generate_s']:6.3f}   [{r['generate_s'] / r['swarm_s']:6.1f}x swarm.py "
                  f"{r['swarm_s']:.3f}]")
            print(f"  load     {r['load_s']:8.3f}   [{r['load_s'] / r['yaml_s']:6.2f}x yaml.load CSafeLoader "
                  f"{r['yaml_s']:.3f}; {r['load_s'] / r['json_s']:.1f}x json.loads {r['json_s']:.3f}]")
            print(f"  solve    {r['solve_s']:8.3f}   [{r['solve_s'] / r['steps_s']:6.1f}x optimal_steps "
                  f"{r['steps_s']:.3f}; {r['solve_s'] / L:.2f}x the limit]")
            print(f"  write    {r['write_s']:8.3f}   [{r['write_s'] / r['dumps_s']:6.2f}x json.dumps "
                  f"{r['dumps_s']:.3f}]  (plan JSON + CSV)")
            print(f"  read     {r['read_s']:8.3f}   [{r['read_s'] / r['loads_s']:6.2f}x json.loads "
                  f"{r['loads_s']:.3f}]  (read_plan: parse, validate, certify)"
                  + (f" refused: {r['read_error']}" if "read_error" in r else ""))
            print(f"  CLI      {r['cli_s']:8.3f}   [{r['cli_s'] / L:6.2f}x the limit; outside solve "
                  f"{outside:.3f} s = {outside / L:.0%} of it, of which reading {r['cli_read_s']:.3f}; "
                  f"solve {r['cli_solve_s']:.3f} of its {r['cli_solve_limit_s']:.3f} s; "
                  f"overrun {max(r['cli_s'] - L, 0.0):.3f} s; {r['cli_status']}]", flush=True)


if __name__ == "__main__":
    main()
