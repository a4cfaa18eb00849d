"""The cost model (issue 21): plans ranked by what the field needs, against a git ref.

This tree and a git ref (default ``main``: exported with ``git archive``
into a temporary directory, its planner imported there) solve the same
scenarios in worker subprocesses, batch by batch in turn, on this machine:

1. **tunnel** (scenarios/tunnel.yaml + ``field: {max_turn_rate: 2.0}``,
   ``--time-limit 5``, through the real CLI), idle and beside two busy
   processes: cost, control rows, rotation seconds, command time, and this
   tree's own certified one-at-a-time stop-and-turn cost
   (``stats.one_at_a_time_model_cost``). Target: cost <= 1.1 x that, <= 40 rows.
2. **field**: the instances of bench_hardware.py (shipped scenarios, disk /
   circle / clusters families) and random-32-32-10 map scenes, with a field
   of W = 0.5 and 2 rad/s: cost against the ref's (median, worst), and how
   often a plan costs more than this tree's one-at-a-time stop-and-turn plan.
3. **S = 0**: no field, no switch cost: cost against the ref (equal, better,
   worse; the anytime stages are timed, so some spread is noise).
4. **S = 0.1**: ``field: {switch_cost: 0.1}`` here, the plain scene in the
   ref: control rows and the model's cost (time + 0.1 s per switch) against it.

    .venv/bin/python benchmarks/bench_cost_model.py [--ref main] [--count 4] [--time-limit 2]
    .venv/bin/python benchmarks/bench_cost_model.py --only tunnel --repeat 3
    .venv/bin/python benchmarks/bench_cost_model.py --only compare --ref 8aeb9ee --work-limit 3000 --time-limit 120

Timings are wall clock on a shared machine: noisy.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


# --- the worker: runs in either tree -----------------------------------------

def _worker(spec_path: str) -> None:
    """Solve every case of the spec with the planner importable from the cwd."""
    from planner import parse_scenario, solve

    spec = json.loads(Path(spec_path).read_text())
    for case in spec["cases"]:
        sc = parse_scenario(case["scenario"])
        t0 = time.perf_counter()
        plan = solve(sc, time_limit=spec["time_limit"], seed=0, work_limit=spec.get("work_limit"))
        ctl = plan.controls
        print(json.dumps({
            "name": case["name"], "status": plan.status.value, "planner": plan.stats.planner,
            "cost": plan.cost, "rows": len(ctl), "time_s": time.perf_counter() - t0,
            "headings": ctl.headings.tolist(), "durations": ctl.durations.tolist(),
            "turn_rates": ctl.turn_rates.tolist(),
            "one_model": plan.stats.extra.get("one_at_a_time_model_cost")}), flush=True)


def _run_worker(tree: Path, cases, time_limit: float, work_limit: int | None = None):
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
        json.dump({"cases": cases, "time_limit": time_limit, "work_limit": work_limit}, f)
    try:
        out = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--worker", f.name],
                             cwd=tree, env=dict(os.environ, PYTHONPATH=str(tree)),
                             capture_output=True, text=True, check=True).stdout
    finally:
        os.unlink(f.name)
    return {r["name"]: r for r in map(json.loads, out.splitlines())}


def export_ref(ref: str, into: Path) -> Path:
    """``git archive ref`` unpacked into ``into``."""
    data = subprocess.run(["git", "archive", "--format=tar", ref], cwd=ROOT, capture_output=True,
                          check=True).stdout
    import io

    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        tar.extractall(into, filter="data")
    return into


# --- the cases ---------------------------------------------------------------

def _mapping(sc, field=None) -> dict:
    """A scenario mapping both trees parse (``field`` as given, or none)."""
    from planner.planfile import scenario_to_dict

    m = {k: v for k, v in scenario_to_dict(sc).items() if v is not None and k != "field"}
    if field:
        m["field"] = field
    return m


def instances(count: int, seed: int):
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from bench_hardware import instances as hardware_instances
    from planner import Scenario
    from planner.problem.generate import generate_map_scenario
    from planner.problem.maps import load_map

    yield from ((n, sc) for n, sc in hardware_instances(count, seed) if n != "shipped/swarm")
    grid = load_map(Path("/work/shared/maps/random-32-32-10.map"))
    rng = np.random.default_rng(seed)
    for k in range(count):
        rs = generate_map_scenario(grid, rng, robots=int(rng.integers(2, 7)), local=4)
        yield f"map/{k}", Scenario.from_arrays([r["start"] for r in rs], [r["goal"] for r in rs], 0.3,
                                               obstacles=grid.obstacles, workspace=grid.workspace)
    # the other families of bench_maps.py, small n
    from bench_maps import families, instance as map_instance

    for family, grids in families(("random20", "small8x8", "corridors")).items():
        for g, grid in enumerate(grids):
            for k, n in enumerate((2, 4)[:max(1, count // 2)]):
                sc = map_instance(grid, n, 3, seed + 10 * g + k)
                if sc is not None:
                    yield f"maps/{family}{g}/{n}", sc


def model_cost(r, W=None, S=0.0) -> tuple[float, float, int]:
    """(model cost, rotation seconds, switches) of a worker's plan, by this tree's model."""
    from planner import Controls
    from planner.control.cost import CostModel

    ctl = Controls(r["headings"], r["durations"], np.zeros((len(r["headings"]), 0)), r["turn_rates"])
    c = CostModel(W, None, S).breakdown(ctl)
    return c.total, c.rotating, c.switches


# --- 1. the tunnel -------------------------------------------------------------

def _busy(k: int):
    return [subprocess.Popen([sys.executable, "-c", "while True: sum(i * i for i in range(10**6))"])
            for _ in range(k)]


def tunnel(ref_tree: Path, repeat: int) -> None:
    print("1. tunnel.yaml + field {max_turn_rate: 2.0}, planner plan --time-limit 5")
    import yaml

    sc = yaml.safe_load((ROOT / "scenarios" / "tunnel.yaml").read_text())
    sc["field"] = {"max_turn_rate": 2.0}
    sc["map"] = str(ROOT / "scenarios" / sc["map"])
    print(f"{'load':>6s} {'tree':>5s} {'status':>9s} {'cost':>8s} {'rows':>5s} {'rot_s':>6s} {'planner':>18s} "
          f"{'1aat_st':>8s} {'ratio':>6s} {'cmd_s':>6s} {'read_s':>6s}")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "tunnel_field.yaml"
        path.write_text(yaml.safe_dump(sc))
        for load in ("idle", "busy2"):
            procs = _busy(2) if load == "busy2" else []
            try:
                for _ in range(repeat):
                    for label, tree in (("this", ROOT), ("ref", ref_tree)):
                        out = Path(tmp) / f"{label}.json"
                        t0 = time.perf_counter()
                        subprocess.run([sys.executable, "-m", "planner", "plan", str(path), "-o", str(out),
                                        "--time-limit", "5"], cwd=tree, env=dict(os.environ, PYTHONPATH=str(tree)),
                                       capture_output=True)  # exit 1: no plan, still written
                        cmd_s = time.perf_counter() - t0
                        d = json.loads(out.read_text())
                        read_s = d["stats"].get("command", {}).get("read_s", float("nan"))
                        rot = d["stats"].get("field", {}).get("rotation_time", float("nan"))
                        one = d["stats"].get("one_at_a_time_model_cost")
                        ratio = d["cost"] / one if one else float("nan")
                        print(f"{load:>6s} {label:>5s} {d['status']:>9s} {d['cost']:8.3f} {len(d['controls']):5d} "
                              f"{rot:6.2f} {d['stats']['planner']:>18s} {one or float('nan'):8.3f} {ratio:6.3f} "
                              f"{cmd_s:6.2f} {read_s:6.2f}")
                        # the same through the API in a warm process: no import or read time
                        from planner import load_scenario

                        case = [{"name": "tunnel", "scenario": _mapping(load_scenario(path), sc["field"])}]
                        r = _run_worker(tree, case, 5.0)["tunnel"]
                        one = r["one_model"]
                        print(f"{load:>6s} {label + '/api':>5s} {r['status']:>9s} {r['cost']:8.3f} {r['rows']:5d} "
                              f"{model_cost(r, 2.0)[1]:6.2f} {r['planner']:>18s} {one or float('nan'):8.3f} "
                              f"{r['cost'] / one if one else float('nan'):6.3f} {r['time_s']:6.2f} {0.0:6.2f}")
            finally:
                for p in procs:
                    p.kill()
                    p.wait()


# --- 2.-4. the instance sets ---------------------------------------------------

def compare(ref_tree: Path, count: int, seed: int, time_limit: float, batch: int = 6,
            work_limit: int | None = None) -> None:
    cases = list(instances(count, seed))
    configs = [("W=0.5", {"max_turn_rate": 0.5}, {"max_turn_rate": 0.5}),
               ("W=2", {"max_turn_rate": 2.0}, {"max_turn_rate": 2.0}),
               ("S=0", None, None),
               ("S=0.1", {"switch_cost": 0.1}, None)]
    this_cases, ref_cases = [], []
    for name, sc in cases:
        heading = sc.field.initial_heading if sc.field is not None else None
        for label, here, there in configs:
            f_here = dict(here, initial_heading=heading) if here and "max_turn_rate" in here and heading is not None else here
            f_there = dict(there, initial_heading=heading) if there and heading is not None else there
            this_cases.append({"name": f"{name}|{label}", "scenario": _mapping(sc, f_here)})
            ref_cases.append({"name": f"{name}|{label}", "scenario": _mapping(sc, f_there)})
    this, ref = {}, {}
    for k in range(0, len(this_cases), batch):
        this.update(_run_worker(ROOT, this_cases[k:k + batch], time_limit, work_limit))
        ref.update(_run_worker(ref_tree, ref_cases[k:k + batch], time_limit, work_limit))
    print(f"\n{'instance':22s} {'conf':>6s} {'ref':>8s} {'this':>8s} {'ratio':>6s} {'rows r/t':>10s} "
          f"{'model r/t':>16s} {'1aat_st':>8s}")
    summary = {label: [] for label, _, _ in configs}
    for name, _ in cases:
        for label, here, _ in configs:
            a, b = ref.get(f"{name}|{label}"), this.get(f"{name}|{label}")
            if a is None or b is None or a["status"] == "not_found" or b["status"] == "not_found":
                print(f"{name:22s} {label:>6s} no plan (ref {a and a['status']}, this {b and b['status']})")
                continue
            W = here.get("max_turn_rate") if here else None
            S = here.get("switch_cost", 0.0) if here else 0.0
            ma, mb = model_cost(a, W, S)[0], model_cost(b, W, S)[0]
            one = b["one_model"]
            summary[label].append((mb / ma, b["rows"] / max(a["rows"], 1), one is not None and mb > one * (1 + 1e-9)))
            print(f"{name:22s} {label:>6s} {a['cost']:8.3f} {b['cost']:8.3f} {b['cost'] / a['cost']:6.3f} "
                  f"{a['rows']:4d}/{b['rows']:<5d} {ma:7.3f}/{mb:<8.3f} {one or float('nan'):8.3f}")
    print("\nSummary (this / ref under the model of each configuration; rows this / ref):")
    print(f"{'conf':>6s} {'n':>4s} {'median':>7s} {'worst':>7s} {'best':>7s} {'<=1':>5s} {'rows med':>9s} "
          f"{'above 1aat':>10s}")
    for label, rows in summary.items():
        if not rows:
            continue
        r = np.array([x[0] for x in rows])
        q = np.array([x[1] for x in rows])
        print(f"{label:>6s} {len(r):4d} {np.median(r):7.3f} {r.max():7.3f} {r.min():7.3f} "
              f"{np.mean(r <= 1 + 1e-9):5.0%} {np.median(q):9.3f} {sum(x[2] for x in rows):10d}")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ref", default="main", help="git ref to compare against (default main)")
    ap.add_argument("--count", type=int, default=4, help="instances per generated family")
    ap.add_argument("--time-limit", type=float, default=2.0, help="seconds per solve")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--work-limit", type=int, default=None,
                    help="units of work per solve (both trees): the comparison no longer "
                         "depends on the machine's load (give a --time-limit that leaves room)")
    ap.add_argument("--repeat", type=int, default=2, help="tunnel runs per load and tree")
    ap.add_argument("--only", choices=["tunnel", "compare"])
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        return _worker(args.worker)
    with tempfile.TemporaryDirectory() as tmp:
        ref_tree = export_ref(args.ref, Path(tmp))
        print(f"this tree: {ROOT}; ref: {args.ref} "
              f"({subprocess.run(['git', 'rev-parse', '--short', args.ref], cwd=ROOT, capture_output=True, text=True).stdout.strip()})\n")
        if args.only in (None, "tunnel"):
            tunnel(ref_tree, args.repeat)
        if args.only in (None, "compare"):
            compare(ref_tree, args.count, args.seed, args.time_limit, work_limit=args.work_limit)


if __name__ == "__main__":
    main()
