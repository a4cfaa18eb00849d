"""Scaling study for large swarms (issue 13).

Instances: ``benchmarks/swarm.py`` (n robots on a jittered grid in a square
of side ~ sqrt(n + 2 m), eta set by design, moves of length ``--reach``, m
disk obstacles). For each cell of the grid n x eta x obstacles x radius,
``solve()`` with the time limit, and per cell:

* share answered: ``optimal``, ``proved`` (not_found with a proof that no
  collision-free optimal schedule exists) or ``feasible`` (waypoint plan,
  certified, with its gap); the rest ``unanswered``;
* median and p95 wall time, peak traced memory (tracemalloc), worst overrun
  past the limit and the target 10% of the limit + 50 ms;
* the top of a cProfile of the slowest run of the whole grid.

Also (same process, so the ratios compare like with like):

* ``--only ratio``: solve() on 1e5 robots of radius 0 without obstacles against
  optimal_steps() on the same displacements, timed around each solve() call
  (median, min and max of the per-run ratios over ``--repeat`` runs; target
  <= 5x), and the same at n = 1e4 and (not with ``--quick``) 1e6;
* ``--only broad-phase``: the vectorized grid against FCL at several n;
* ``--only deadlines``: solve() at n = 1000 and 1e4 under short time limits,
  overrun against the target;
* ``--only fallback``: the plan of waves against one robot at a time on the
  same swarms (n = 200, 1000, 1e4; cost in units of the optimum T*).

Usage::

    python benchmarks/bench_scale.py --quick          # about 2 min here
    python benchmarks/bench_scale.py                  # the full grid (about 25 min on 2 cores)
    python benchmarks/bench_scale.py --only ratio     # one part: grid, ratio, broad-phase, deadlines, fallback

Timings on 2 shared cores are noisy: read the ratios, not the absolute times.
"""

from __future__ import annotations

import argparse
import cProfile
import gc
import io
import pstats
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from swarm import swarm  # noqa: E402

from planner import Status, solve  # noqa: E402
from planner.coordination.collision import candidate_pairs, swept_boxes, _x_overlap_count  # noqa: E402
from planner.control.steps import optimal_steps  # noqa: E402

RADII = {"small": 0.05, "large": 0.3}


def overrun_target(limit: float) -> float:
    return 0.1 * limit + 0.05


def category(plan) -> str:
    if plan.status is Status.OPTIMAL:
        return "optimal"
    if plan.status is Status.FEASIBLE:
        return "feasible"
    if "proved impossible" in plan.message and not plan.success:
        # a proof, and the fallback (if any) found nothing: still an answer
        return "proved"
    return "unanswered"


def run(sc, limit, seed, trace=True):
    if trace:
        tracemalloc.start()
    t0 = time.perf_counter()
    plan = solve(sc, time_limit=limit, seed=seed)
    dt = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1] if trace else 0
    if trace:
        tracemalloc.stop()
    return plan, dt, peak


def grid(args):
    ns = args.n or ([10, 200, 1000] if args.quick else [10, 50, 200, 1000, 10000])
    etas = [2, 8] if args.quick else [2, 4, 8, 16]
    obstacles = [0, 10] if args.quick else [0, 10, 50]
    count = 1 if args.quick else args.instances
    print(f"grid: time limit {args.time_limit} s, {count} instance(s) per cell, moves of "
          f"length {args.reach}; answered = optimal + proved + feasible")
    print(f"{'n':>6} {'eta':>3} {'obs':>3} {'radius':>6} | {'opt':>3} {'prf':>3} {'fea':>3} "
          f"{'una':>3} | {'median s':>8} {'p95 s':>7} {'peak MB':>8} {'overrun s':>9} | gap "
          f"| messages")
    slowest = (0.0, None)
    worst_overrun = -np.inf
    summary = {}
    for n in ns:
        for eta in etas:
            for m in obstacles:
                for rname, radius in RADII.items():
                    rng = np.random.default_rng(1000 * n + 10 * eta + m)
                    cats, times, peaks, gaps, msgs = [], [], [], [], set()
                    answer_at = []
                    for k in range(count):
                        sc = swarm(rng, n, eta, obstacles=m, radius=radius, reach=args.reach)
                        if sc is None:
                            msgs.add("no instance")
                            continue
                        plan, dt, peak = run(sc, args.time_limit, k, trace=not args.no_trace)
                        c = category(plan)
                        cats.append(c)
                        times.append(dt)
                        # when the answer was in hand: a feasible plan's first
                        # certified plan (the anytime stage then improves it
                        # until the limit), else the end of the call
                        first = (plan.stats.extra.get("time_to_first_s") if c == "feasible" else
                                 plan.stats.extra.get("proved_after_s") if c == "proved" else None)
                        answer_at.append(dt if first is None else min(dt, float(first)))
                        peaks.append(peak)
                        if c == "feasible":
                            gaps.append(plan.optimality_gap)
                        if c == "unanswered":
                            msgs.add(plan.message.split(";")[0][:60])
                        # the slowest run at the largest n: where scale shows
                        if (n, dt) > (slowest[1][0] if slowest[1] else -1, slowest[0]):
                            slowest = (dt, (n, eta, m, radius, sc, k))
                    if not times:
                        continue
                    over = max(times) - args.time_limit
                    worst_overrun = max(worst_overrun, over)
                    key = (n, eta)
                    s = summary.setdefault(key, [0, 0, 0])
                    s[0] += sum(c != "unanswered" for c in cats)
                    s[1] += len(cats)
                    s[2] += sum(c != "unanswered" and t <= 5.0 for c, t in zip(cats, answer_at))
                    print(f"{n:>6} {eta:>3} {m:>3} {rname:>6} | {cats.count('optimal'):>3} "
                          f"{cats.count('proved'):>3} {cats.count('feasible'):>3} "
                          f"{cats.count('unanswered'):>3} | {np.median(times):8.3f} "
                          f"{np.percentile(times, 95):7.3f} {max(peaks) / 2**20:8.1f} "
                          f"{over:+9.3f} | "
                          f"{(f'{100 * np.median(gaps):.1f}%' if gaps else '-'):>5} | "
                          f"{'; '.join(sorted(msgs))}", flush=True)
    print(f"\nworst overrun {worst_overrun:+.3f} s (target {overrun_target(args.time_limit):.3f} s)")
    print("answered within 5 s by (n, eta) (a feasible plan counts from its first certified "
          "plan, stats.extra['time_to_first_s'], a proof from when it was found, "
          "stats.extra['proved_after_s']; the fallbacks then run until the limit):")
    for (n, eta), (ans, tot, in5) in sorted(summary.items()):
        print(f"  n={n:<6} eta={eta:<2}: {ans}/{tot} answered, {in5}/{tot} within 5 s")
    if slowest[1] is not None:
        n, eta, m, radius, sc, k = slowest[1]
        print(f"\nprofile of the slowest run: n={n} eta={eta} obstacles={m} radius={radius} "
              f"({slowest[0]:.2f} s)")
        pr = cProfile.Profile()
        pr.enable()
        solve(sc, time_limit=args.time_limit, seed=k)
        pr.disable()
        out = io.StringIO()
        pstats.Stats(pr, stream=out).sort_stats("cumulative").print_stats(14)
        print("\n".join(out.getvalue().splitlines()[4:30]))


def _clocks():
    return np.array([time.perf_counter(), time.process_time()])


def ratio_runs(n, repeat, reach):
    """Per run: optimal_steps and solve times, each as (wall s, CPU s), and
    the plan's status, on fresh instances of n point robots.

    Each run times optimal_steps() just before and just after solve() on the
    same displacements and takes their mean (drift on a shared machine
    cancels). solve() is timed whole, from a scenario as from_arrays leaves
    it (its displacements and frame not yet computed); only the previous
    run's result is freed and the collector run before the clock starts, so
    that freeing 1e5 Robot objects of the last run is not charged to this one.
    CPU time (this process's) does not count the time other sessions hold
    the cores.
    """
    runs, plan = [], None
    for rep in range(repeat):
        sc = swarm(np.random.default_rng(rep), n, 16, radius=0.0, reach=reach)
        z = sc.starts - sc.goals  # not sc.displacements: that cache is solve()'s to fill
        plan = None
        gc.collect()
        t0 = _clocks()
        optimal_steps(z)
        t1 = _clocks()
        plan = solve(sc, time_limit=10.0)
        t2 = _clocks()
        optimal_steps(z)
        t3 = _clocks()
        runs.append((0.5 * (t1 - t0 + t3 - t2), t2 - t1, plan.status.value))
    return runs


def ratio(args):
    print(f"ratio: solve() / optimal_steps() on the same displacements, n point robots, no "
          f"obstacles, eta 16, moves of length {args.reach} (target <= 5x at n = 1e5)")
    rows = [(100_000, args.repeat), (10_000, args.repeat)]
    if not args.quick:  # building 1e6 Robot objects takes about 8 s a run here
        rows.append((1_000_000, 3))
    for n, repeat in rows:
        runs = ratio_runs(n, repeat, args.reach)
        steps, solved = np.array([r[0] for r in runs]), np.array([r[1] for r in runs])
        wall, cpu = solved[:, 0] / steps[:, 0], solved[:, 1] / steps[:, 1]
        status = sorted({r[2] for r in runs})
        # the fastest runs are the least disturbed by the other sessions on the machine
        print(f"  n={n:<8} median {np.median(wall):4.1f}x (min {wall.min():.1f}x, max "
              f"{wall.max():.1f}x over {repeat} runs; fastest solve / fastest optimal_steps "
              f"{solved[:, 0].min() / steps[:, 0].min():.1f}x; CPU time median "
              f"{np.median(cpu):.1f}x): optimal_steps median {np.median(steps[:, 0]):.4f} s, "
              f"solve median {np.median(solved[:, 0]):.4f} s ({'/'.join(status)}); per run: "
              + ", ".join(f"{x:.1f}x" for x in wall), flush=True)


def broad_phase(args):
    print("broad phase: vectorized grid vs FCL (same instances, same run), eta 4, 10 obstacles")
    for n in [50, 200, 1000, 3000, 10000]:
        sc = swarm(np.random.default_rng(n), n, 4, obstacles=10, radius=0.2, reach=args.reach)
        st = optimal_steps(sc.displacements)
        A = st.speeds[:, None, :] * st.directions.T[None, :, :]
        lo, hi = swept_boxes(sc.starts, A, st.durations)
        t = {}
        for method in ("numpy", "fcl"):
            reps = 3 if n <= 1000 else 1
            best = np.inf
            for _ in range(reps):
                t0 = time.perf_counter()
                pairs = candidate_pairs(sc, sc.starts, A, st.durations, method=method)
                best = min(best, time.perf_counter() - t0)
            t[method] = (best, len(pairs.robot_pairs))
        assert t["numpy"][1] == t["fcl"][1]
        print(f"  n={n:<6} x-overlaps {_x_overlap_count(lo, hi):>9} kept {t['numpy'][1]:>8}: "
              f"grid {1e3 * t['numpy'][0]:8.1f} ms, fcl {1e3 * t['fcl'][0]:8.1f} ms, "
              f"fcl/grid {t['fcl'][0] / t['numpy'][0]:5.1f}x", flush=True)


def fallback(args):
    """Many robots at once (waves) against one robot at a time, same instances."""
    from planner.certificate import certify
    from planner.control.plan import chain_controls
    from planner.fallback.prioritized import plan_one_at_a_time
    from planner.fallback.waves import plan_waves

    print("fallback: waves vs one at a time (eta 8, small radius, cost in units of the optimum T*)")
    for n in args.n or ([200, 1000] if args.quick else [200, 1000, 10000]):
        for m in [0, 50]:
            sc = swarm(np.random.default_rng(3 * n + m), n, 8, obstacles=m, radius=RADII["small"],
                       reach=args.reach)
            T = optimal_steps(sc.displacements).cost
            t0 = time.perf_counter()
            w = plan_waves(sc, deadline=time.perf_counter() + 60)
            tw = time.perf_counter() - t0
            rows, ok, tc = 0, False, 0.0
            if w.found:
                ctl = chain_controls(w.legs)
                rows = len(ctl)
                t0 = time.perf_counter()
                ok = certify(sc, ctl).ok
                tc = time.perf_counter() - t0
            t0 = time.perf_counter()
            one = plan_one_at_a_time(sc, deadline=time.perf_counter() + 60)
            to = time.perf_counter() - t0
            wc = w.cost / T if w.found else float("inf")
            oc = one.cost / T if one.found else float("inf")
            print(f"  n={n:<6} obstacles {m:<3}: waves {wc:7.2f} T* ({tw:.2f} s, {rows} rows, "
                  f"certified {ok} in {tc:.2f} s) | one at a time {oc:8.2f} T* ({to:.2f} s) | "
                  f"one-at-a-time / waves {oc / wc:6.1f}x | {w.message[:90]}", flush=True)


def deadlines(args):
    print("deadlines: solve() under short limits (worst of 2 instances per row)")
    for n in [1000, 10000]:
        for limit in [0.5, 1.0, 3.0]:
            worst, msgs = -np.inf, set()
            for k in range(2):
                sc = swarm(np.random.default_rng(7 * n + k), n, 8, obstacles=10, radius=0.3,
                           reach=args.reach)
                plan, dt, _ = run(sc, limit, k, trace=False)
                worst = max(worst, dt - limit)
                msgs.add(f"{plan.status.value}: {plan.message.split(';')[0][:70]}")
            ok = "ok" if worst <= overrun_target(limit) else "OVER"
            print(f"  n={n:<6} limit {limit:<4}: overrun {worst:+.3f} s (target "
                  f"{overrun_target(limit):.3f}) {ok} | {' / '.join(sorted(msgs))}", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--only", choices=["grid", "ratio", "broad-phase", "deadlines", "fallback"])
    ap.add_argument("--time-limit", type=float, default=5.0)
    ap.add_argument("--instances", type=int, default=2)
    ap.add_argument("--reach", type=float, default=3.0)
    ap.add_argument("--repeat", type=int, default=7, help="runs per row of --only ratio")
    ap.add_argument("--n", type=int, nargs="+", help="robot counts of the grid (default: all)")
    ap.add_argument("--no-trace", action="store_true", help="skip tracemalloc (it slows numpy)")
    args = ap.parse_args()
    if args.quick and args.time_limit == 5.0:
        args.time_limit = 2.0
    parts = {"ratio": ratio, "broad-phase": broad_phase, "deadlines": deadlines, "fallback": fallback,
             "grid": grid}
    for name, fn in parts.items():
        if args.only in (None, name):
            fn(args)
            print()


if __name__ == "__main__":
    main()
