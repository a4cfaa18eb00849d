"""Benchmark the coordination-space search (issue 4).

Families: eta in {2, 3, 4, 6, 8, 12}, n in {5, 20, 50}, obstacles in
{0, 5, 20} (eta <= n). Each family draws seeded instances and keeps those
whose in-order schedule collides (the ones the search is for), reporting
how often the in-order schedule was free among all draws. On the kept ones:

* ``solve_optimal()`` (in-order fast path, then the monotone search, then
  the certificate; no waypoint fallback):
  success rate, proved-impossible count, median / p95 time, exact leg
  checks, heading switches;
* the baseline: OMPL's stock RRTConnect with sampled state checks only,
  its staircase then checked exactly (how often wrong, how slow);
* for eta <= 4 (``--oracle``): the lattice oracle of tests/oracle.py, to
  count the oracle-feasible instances and how many of them were solved.

Also the Fig. 6 scenario (median of repeated solves) and the broad phase:
FCL vs numpy pruning at n = 5, 20, 50 (``--prune``).

Usage::

    python benchmarks/bench_search.py --quick            # about 30 s here
    python benchmarks/bench_search.py                    # the full grid, about 6 min
    python benchmarks/bench_search.py --target-only 60   # the n=20, eta=4, 5-obstacle target
"""

from __future__ import annotations

import argparse
import functools
import importlib.util
import time
from pathlib import Path

import numpy as np

from planner import Status
from planner.certificate import certify
from planner.coordination.collision import candidate_pairs
from planner.coordination.space import CoordinationSpace
from planner.control.plan import Controls
from planner.problem.scenario import load_scenario
from planner.coordination.search import search
from planner.control.plan import in_order_schedule
from planner.optimal import solve_optimal

ROOT = Path(__file__).resolve().parent.parent
PAIRED: list = []  # (eta, baseline time / our search time, baseline found)


def _load_oracle():
    return _load_tests_module("oracle").LatticeOracle


# ------------------------------------------------------------------ instances
@functools.lru_cache(maxsize=None)
def _load_tests_module(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "tests" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def instance(rng, n, eta, obstacles, radius=0.25, reach=3.0):
    """The tests' seeded generator (tests/instances.py), in a larger arena:
    sparse enough that most instances have a collision-free optimal schedule,
    dense enough that the in-order one often collides."""
    return _load_tests_module("instances").instance(
        rng, n, eta, obstacles, radius=radius, reach=reach, side=max(7.0, 3.5 * np.sqrt(n)),
        tries=100)


def in_order_free(sc) -> bool:
    space = CoordinationSpace.from_plan(sc)
    return certify(sc, Controls.from_schedule(space.steps, in_order_schedule(space.steps))).ok


def colliding(rng, n, eta, obstacles, count, max_draws):
    kept, draws, free = [], 0, 0
    while len(kept) < count and draws < max_draws:
        sc = instance(rng, n, eta, obstacles)
        if sc is None:
            continue
        draws += 1
        if in_order_free(sc):
            free += 1
        else:
            kept.append(sc)
    return kept, draws, free


# -------------------------------------------------------------------- report
def pct(values, q):
    return float(np.percentile(values, q)) if len(values) else float("nan")


def run_family(rng, n, eta, obstacles, args, oracle_cls):
    kept, draws, free = colliding(rng, n, eta, obstacles, args.instances, 20 * args.instances)
    row = {"family": f"eta={eta:<2} n={n:<2} obs={obstacles:<2}", "draws": draws,
           "in_order_free": free / draws if draws else float("nan"), "kept": len(kept)}
    times, checks, switches, solved, proved = [], [], [], 0, 0
    base_times, base_ok, base_wrong, search_times, backward = [], 0, 0, [], []
    o_feasible, o_solved = 0, 0
    overrun = -np.inf
    for k, sc in enumerate(kept):
        t0 = time.perf_counter()
        plan = solve_optimal(sc, time_limit=args.time_limit, seed=k)
        dt = time.perf_counter() - t0
        overrun = max(overrun, dt - args.time_limit)
        ok = plan.status is Status.OPTIMAL
        if ok:
            solved += 1
            times.append(dt)
            checks.append(plan.stats.collision_checks)
            switches.append(plan.stats.switches)
        elif plan.stats.extra.get("search") == "infeasible":
            proved += 1
        if oracle_cls is not None and eta <= args.oracle_max_eta:
            res = {2: 24, 3: 12, 4: 6}.get(eta, 4)
            if oracle_cls(sc, res, max_eta=4).solve() is not None:
                o_feasible += 1
                o_solved += ok
        if args.baseline and eta <= args.baseline_max_eta and n <= args.baseline_max_n:
            space = CoordinationSpace.from_plan(sc)
            t0 = time.perf_counter()
            mine = search(space, time_limit=args.time_limit, seed=k)
            st = time.perf_counter() - t0
            if mine.found:
                search_times.append(st)
            t0 = time.perf_counter()
            b = search(space, time_limit=args.baseline_time_limit, seed=k, planner="rrtconnect")
            bt = time.perf_counter() - t0
            if b.found:
                base_ok += 1
                base_times.append(bt)
            elif b.extra.get("exact_ok") is False:
                base_wrong += 1
            if b.extra.get("motion_checks"):
                backward.append(b.extra["backward_rejections"] / b.extra["motion_checks"])
            if mine.found:
                # Paired: the baseline's time, a failure counted as its full time limit.
                PAIRED.append((eta, bt / st, b.found))
    row.update(solved=solved, proved=proved, med=pct(times, 50), p95=pct(times, 95),
               checks=pct(checks, 50), switches=pct(switches, 50),
               o_feasible=o_feasible, o_solved=o_solved,
               base_ok=base_ok, base_wrong=base_wrong, base_med=pct(base_times, 50),
               search_med=pct(search_times, 50), overrun=overrun,
               backward=pct(backward, 50),
               base_ran=bool(args.baseline and eta <= args.baseline_max_eta
                             and n <= args.baseline_max_n))
    return row


def print_row(r):
    kept = max(r["kept"], 1)
    oracle = f"{r['o_solved']}/{r['o_feasible']}" if r["o_feasible"] else "-"
    base = (f"{r['base_ok']:>2}/{r['kept']:<2} wrong {r['base_wrong']:>2} "
            f"med {r['base_med'] * 1e3:7.1f} ms, {r['backward']:4.0%} motions backward "
            f"(ours, search only: {r['search_med'] * 1e3:6.1f} ms)"
            if r["base_ran"] else "-")
    print(f"{r['family']}  in-order free {r['in_order_free']:5.0%} | "
          f"solved {r['solved']:>2}/{r['kept']:<2} ({r['solved'] / kept:4.0%}) proved {r['proved']:>2} "
          f"med {r['med'] * 1e3:8.1f} ms p95 {r['p95'] * 1e3:8.1f} ms checks {r['checks']:7.0f} "
          f"sw {r['switches']:4.0f} over {max(r['overrun'], 0) * 1e3:5.1f} ms | oracle {oracle:>5} | rrtconnect {base}", flush=True)


def bench_fig6(repeats):
    sc = load_scenario(ROOT / "scenarios" / "fig6.yaml")
    solve_optimal(sc, time_limit=5.0)  # warm up imports
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        plan = solve_optimal(sc, time_limit=5.0)
        ts.append(time.perf_counter() - t0)
    print(f"fig6.yaml: {plan.status.value} via {plan.stats.planner}, {plan.stats.switches} switches, "
          f"median {np.median(ts) * 1e3:.2f} ms, p95 {pct(ts, 95) * 1e3:.2f} ms over {repeats} runs")


def bench_prune(rng, repeats):
    print("broad phase (candidate pairs) and one exact leg check, eta = 4:")
    for n in (5, 20, 50):
        for m in (5, 20):
            sc = instance(rng, n, min(4, n), m)
            if sc is None:
                continue
            space0 = CoordinationSpace.from_plan(sc, prune="none")
            A, T = np.asarray(space0.maps), np.asarray(space0.bounds)
            cols = []
            for method in ("numpy", "fcl"):
                t0 = time.perf_counter()
                for _ in range(repeats):
                    candidate_pairs(sc, sc.starts, A, T, method=method)
                cols.append((time.perf_counter() - t0) / repeats)
            spaces = [CoordinationSpace.from_plan(sc, prune=p) for p in ("none", "numpy")]
            taus = rng.uniform(0, 1, (200, len(T))) * T
            best = [np.inf, np.inf]
            for _ in range(3):  # alternate and keep the best round of each
                for q, sp in enumerate(spaces):
                    t0 = time.perf_counter()
                    for tau in taus:
                        sp._first_contact(tau, 0, 1.0)
                    best[q] = min(best[q], (time.perf_counter() - t0) / len(taus))
            legs = [(best[q], spaces[q].n_regions) for q in range(2)]
            print(f"  n={n:<2} obs={m:<2}: prune numpy {cols[0] * 1e3:7.3f} ms, fcl {cols[1] * 1e3:7.3f} ms"
                  f" | leg check unpruned {legs[0][0] * 1e6:6.1f} us ({legs[0][1]} regions),"
                  f" pruned {legs[1][0] * 1e6:6.1f} us ({legs[1][1]} regions)")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a small subset, < 2 minutes")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--instances", type=int, default=None, help="kept instances per family")
    ap.add_argument("--time-limit", type=float, default=None)
    ap.add_argument("--no-baseline", dest="baseline", action="store_false")
    ap.add_argument("--no-oracle", dest="oracle", action="store_false")
    ap.add_argument("--no-prune", dest="prune", action="store_false")
    ap.add_argument("--target-only", type=int, metavar="K", default=0,
                    help="only the target family (n=20, eta=4, 5 obstacles), K instances, "
                         "with the oracle and the baseline")
    args = ap.parse_args(argv)
    if args.quick:
        etas, ns, obstacles = (2, 4, 8, 12), (5, 20, 50), (0, 5, 20)
        args.instances = args.instances or 3
        args.time_limit = args.time_limit or 0.5
        args.baseline_time_limit = 0.5
        args.baseline_max_eta, args.baseline_max_n = 4, 20
        args.oracle_max_eta = 4
        fig6_repeats, prune_repeats = 20, 3
    else:
        etas, ns, obstacles = (2, 3, 4, 6, 8, 12), (5, 20, 50), (0, 5, 20)
        args.instances = args.instances or 10
        args.time_limit = args.time_limit or 2.0
        args.baseline_time_limit = 2.0
        args.baseline_max_eta, args.baseline_max_n = 6, 20
        args.oracle_max_eta = 4
        fig6_repeats, prune_repeats = 50, 10
    rng = np.random.default_rng(args.seed)
    t_start = time.perf_counter()
    if args.target_only:
        args.instances, args.baseline = args.target_only, True
        r = run_family(rng, 20, 4, 5, args, _load_oracle())
        print_row(r)
        print(f"target n=20 eta=4 obs=5: median {r['med'] * 1e3:.1f} ms (target <= 500), "
              f"oracle-feasible solved {r['o_solved']}/{r['o_feasible']} (target >= 99%)")
        _print_speedup()
        return
    bench_fig6(fig6_repeats)
    if args.prune:
        bench_prune(rng, prune_repeats)
    oracle_cls = _load_oracle() if args.oracle else None
    print(f"families ({args.instances} in-order-colliding instances each, time limit "
          f"{args.time_limit:g} s, baseline {args.baseline_time_limit:g} s):")
    rows = []
    for eta in etas:
        for n in ns:
            if eta > n:
                continue
            for m in obstacles:
                r = run_family(rng, n, eta, m, args, oracle_cls)
                rows.append(r)
                print_row(r)
    # The stated targets.
    fam = [r for r in rows if r["family"].startswith("eta=4  n=20 obs=5")]
    if fam:
        r = fam[0]
        print(f"target n=20 eta=4 obs=5: median {r['med'] * 1e3:.1f} ms (target <= 500), oracle-feasible "
              f"solved {r['o_solved']}/{r['o_feasible']} (target >= 99%)")
    _print_speedup()
    print(f"total benchmark time {time.perf_counter() - t_start:.1f} s")


def _print_speedup():
    if PAIRED:
        eta_p = np.array([p[0] for p in PAIRED])
        ratio = np.array([p[1] for p in PAIRED])
        both = np.array([p[2] for p in PAIRED])
        print("speed-up of our search over RRTConnect+exact check, per instance our search solved:")
        for lo, hi in ((2, 3), (4, 6)):
            sel = (eta_p >= lo) & (eta_p <= hi)
            if sel.any():
                both_sel = sel & both
                print(f"  eta {lo}-{hi}: median {np.median(ratio[sel]):.1f}x over {sel.sum()} instances "
                      f"(RRTConnect failures counted at its time limit; RRTConnect solved "
                      f"{both_sel.sum()} of them, median ratio on those "
                      f"{np.median(ratio[both_sel]) if both_sel.any() else float('nan'):.1f}x)")


if __name__ == "__main__":
    main()
