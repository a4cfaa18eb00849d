"""Closed loop against open-loop replay, and the cost of anti-chattering.

Run::

    .venv/bin/python benchmarks/bench_feedback.py            # 50 seeds
    .venv/bin/python benchmarks/bench_feedback.py --seeds 10 # quicker

Table 1: for each speed-gain error SIGMA (std of gain_i around 1, drawn once
per run) and each policy, over the seeds: the fraction of runs that reach the
goals within the tolerance, the mean time to goal over those runs divided by
Q(x(0)), and the median / 90th-percentile / worst final error.

Table 2: heading switches and time to goal of the feedback policy with no
anti-chattering, with hysteresis, and with a minimum dwell time, without
disturbances and with SIGMA = 0.05; "cost" is the extra mean time to goal
against no anti-chattering on the same seeds.

Two scenes: ``random6`` (6 robots, starts and goals uniform in [-2, 2]^2,
numpy seed 7) and ``fig5`` (the paper's 10 robots on a half circle, a
regular hull: every edge ties, the worst case for chattering).
"""

from __future__ import annotations

import argparse
import pathlib
import time

import numpy as np

from planner import Scenario, load_scenario, solve
from planner.closedloop.feedback import Disturbance, simulate

ROOT = pathlib.Path(__file__).resolve().parents[1]
SIGMAS = (0.0, 0.02, 0.05, 0.1, 0.2)
CHATTER = (("none", {}), ("hysteresis 0.1", {"hysteresis": 0.1}),
           ("hysteresis 0.3", {"hysteresis": 0.3}), ("dwell 0.05 s", {"min_dwell": 0.05}),
           ("dwell 0.2 s", {"min_dwell": 0.2}))


def scenes() -> dict[str, Scenario]:
    rng = np.random.default_rng(7)
    random6 = Scenario.from_arrays(rng.uniform(-2, 2, (6, 2)), rng.uniform(-2, 2, (6, 2)),
                                   name="random6")
    return {"random6": random6, "fig5": load_scenario(ROOT / "scenarios" / "fig5.yaml")}


def sigma_sweep(scenario, seeds, dt, tol):
    controls = solve(scenario).controls
    rows = []
    for sigma in SIGMAS:
        dist = Disturbance(gain_sigma=sigma)
        for policy in ("feedback", "open-loop"):
            runs = [simulate(scenario, policy, dt=dt, disturbance=dist, tolerance=tol, seed=s,
                             controls=controls if policy == "open-loop" else None) for s in seeds]
            err = np.array([r.final_error for r in runs])
            ttg = [r.time_to_goal for r in runs if r.reached]
            rows.append((sigma, policy, len(ttg) / len(runs),
                         np.mean(ttg) / runs[0].value_at_start if ttg else float("nan"),
                         np.median(err), np.quantile(err, 0.9), err.max(),
                         np.mean([r.switches for r in runs])))
    return rows


def chatter_sweep(scenario, seeds, dt, tol):
    rows = []
    for sigma in (0.0, 0.05):
        dist = Disturbance(gain_sigma=sigma)
        use = seeds if sigma > 0 else seeds[:1]  # noise-free runs are identical
        base = None
        for label, kw in CHATTER:
            runs = [simulate(scenario, "feedback", dt=dt, disturbance=dist, tolerance=tol, seed=s, **kw)
                    for s in use]
            t = np.array([r.time_to_goal if r.reached else np.nan for r in runs])
            base = t if base is None else base
            rows.append((sigma, label, np.mean([r.switches for r in runs]),
                         np.mean([len(r.headings) for r in runs]),
                         np.nanmean(t) / runs[0].value_at_start, np.nanmean(t - base),
                         np.mean(np.isfinite(t))))
    return rows


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=50)
    ap.add_argument("--dt", type=float, default=0.02)
    ap.add_argument("--tolerance", type=float, default=0.02)
    args = ap.parse_args(argv)
    seeds = list(range(args.seeds))
    t0 = time.perf_counter()
    for name, sc in scenes().items():
        q0 = simulate(sc, "feedback", dt=args.dt, tolerance=args.tolerance).value_at_start
        print(f"\n== {name}: {sc.n_robots} robots, Q(x0) = {q0:.4f}, dt = {args.dt}, "
              f"tolerance = {args.tolerance}, {len(seeds)} seeds ==")
        print(f"{'SIGMA':>6} {'policy':>10} {'reached':>8} {'t/Q0':>7} {'err med':>9} "
              f"{'err p90':>9} {'err max':>9} {'switches':>9}")
        for sigma, pol, reached, tq, med, p90, mx, sw in sigma_sweep(sc, seeds, args.dt, args.tolerance):
            print(f"{sigma:>6.2f} {pol:>10} {reached:>8.0%} {tq:>7.3f} {med:>9.4f} "
                  f"{p90:>9.4f} {mx:>9.4f} {sw:>9.1f}")
        print(f"\n{'SIGMA':>6} {'anti-chattering':>16} {'switches':>9} {'samples':>8} "
              f"{'t/Q0':>7} {'cost [s]':>9} {'reached':>8}")
        for sigma, label, sw, samples, tq, cost, reached in chatter_sweep(sc, seeds, args.dt,
                                                                          args.tolerance):
            print(f"{sigma:>6.2f} {label:>16} {sw:>9.1f} {samples:>8.1f} {tq:>7.3f} "
                  f"{cost:>+9.4f} {reached:>8.0%}")
    print(f"\n({time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    main()
