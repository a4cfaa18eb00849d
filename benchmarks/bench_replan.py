"""Replanning around obstacles against the feedback law and open-loop replay.

Run::

    .venv/bin/python benchmarks/bench_replan.py             # 20 seeds
    .venv/bin/python benchmarks/bench_replan.py --seeds 5   # quicker

Scenes: the shipped fig6, walled, polygons and gap_swap, and a generated
``disk`` family with obstacles (one scenario per seed, from
:func:`planner.generate_scenario`). For every speed-gain error SIGMA (std of
gain_i around 1, drawn once per run) plus per-sample heading noise, the
three policies run side by side on the same seeds (so the same gains and the
same noise draws):

* contact rate: share of runs with at least one contact (true geometry);
* arrival rate: share of runs in which every robot ends within the
  tolerance of its goal;
* time to goal / plan cost, mean, median and worst over the runs that arrived, with
  the cost of the certified plan of the true scene (what open loop replays)
  as the one baseline of all three policies;
* replan only: fallbacks per run and the worst single replan's wall-clock (``max ms``, per row)
  time against the period (the first plan, made before the robots move, is
  not a replan, nor are the tries of it while no plan is found: robots
  stand still until one is). ``replan-fixed`` is replan without the gain estimate
  (robots drift at their own gains between replans), for comparison; the
  targets are checked on ``replan``.

With ``--field W`` (issue 21) every scene gets a field turning at most W
rad/s (hardware.yaml keeps its initial heading, the others start free) and
only replan runs, at ``--sigmas`` (default 0.05), on hardware, fig6,
polygons, the tunnel map and four robots on the random-32-32-10 map
(``--scenes`` picks some); the plan cost is that of the field's plan
(rotations included; with move-while-turning where the turning stage
certified it, while the replan policy executes stop-and-turn tables:
``ttg/own`` is the time to goal over the cost of the policy's own first
plan). Targets: no contact, >= 95% arrival, time to goal <= 1.2 x plan cost::

    .venv/bin/python benchmarks/bench_replan.py --field 2 --seeds 20
    .venv/bin/python benchmarks/bench_replan.py --field 2 --seeds 20 --work-limit 2000 100

On a loaded machine the first plans (2 s) differ from run to run, and so
does every ratio; ``--work-limit FIRST REPLAN`` plans in units of work
instead, so that the runs are the same at any load (the replan times are
still wall clock).

Targets (issue 15): replan has no contact at SIGMA <= 0.05, arrives in >=
95% of runs, its time to goal stays within 15% of the plan's cost at SIGMA =
0.05, and every replan fits in the period. Timings are wall clock on a
shared machine: the worst replan time is noisy.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import pathlib
import time

import numpy as np

from planner import load_scenario, parse_scenario, solve
from planner.closedloop.feedback import Disturbance, simulate
from planner.problem.generate import generate_scenario
from planner.closedloop.replan import Outcome, ReplanSettings
from planner.problem.scenario import FieldSettings

ROOT = pathlib.Path(__file__).resolve().parents[1]
SIGMAS = (0.0, 0.02, 0.05, 0.1)
#: (label, policy, replan settings change): "replan-fixed" is replan without
#: the gain estimate, robots drifting at their own gains between replans.
POLICIES = (("open-loop", "open-loop", None), ("feedback", "feedback", None),
            ("replan", "replan", {}), ("replan-fixed", "replan", {"estimate_gains": False}))
SHIPPED = ("fig6", "walled", "polygons", "gap_swap")
FIELD_SCENES = ("hardware", "fig6", "polygons", "tunnel", "random10-map")
#: The map scene of the field runs: robots on the benchmark's random-32-32-10
#: grid map (one polygon per blocked cell), goals within 3 cells.
MAP = pathlib.Path("/work/shared/maps/random-32-32-10.map")


def map_scene(robots: int = 4, seed: int = 3):
    """A scene of ``robots`` robots (radius 0.3) on the random-32-32-10 map."""
    from planner import Scenario
    from planner.problem.generate import generate_map_scenario
    from planner.problem.maps import load_map

    grid = load_map(MAP)
    rs = generate_map_scenario(grid, np.random.default_rng(seed), robots=robots, local=3)
    return Scenario.from_arrays([r["start"] for r in rs], [r["goal"] for r in rs], 0.3,
                                obstacles=grid.obstacles, workspace=grid.workspace,
                                name="random10-map")


def field_scenes(seeds, W, names=FIELD_SCENES):
    """FIELD_SCENES (shipped ones and the map scene) with a field of W rad/s, every seed."""
    out = []
    for name in names:
        sc = map_scene() if name == "random10-map" else load_scenario(ROOT / "scenarios" / f"{name}.yaml")
        heading = sc.field.initial_heading if sc.field is not None else None
        sc = sc.with_settings(field=FieldSettings(W, heading))
        out.append((name, [(sc, s) for s in seeds]))
    return out


def scenes(seeds):
    """(family, [(scenario, seed), ...]): shipped scenes run on every seed; the
    generated family has one scenario per seed."""
    out = [(name, [(load_scenario(ROOT / "scenarios" / f"{name}.yaml"), s) for s in seeds])
           for name in SHIPPED]
    generated = []
    for s in seeds:
        mapping = generate_scenario("disk", np.random.default_rng(1000 + s), robots=5, obstacles=4,
                                    name=f"disk-{s:04d}")
        generated.append((parse_scenario(mapping), s))
    out.append(("disk+obstacles", generated))
    return out


def run(families, settings, heading, tol, initial_limit, sigmas=SIGMAS, policies=POLICIES,
        initial_work=None):
    rows, worst = [], {"time": 0.0, "where": ""}
    for family, runs in families:
        if initial_work is not None:  # the first plans (and the true scene's) in work, not seconds
            runs = [(sc.with_settings(planner=dataclasses.replace(sc.planner, work_limit=initial_work)), s)
                    for sc, s in runs]
        plans = {}
        for sc, _ in runs:
            if sc.name not in plans:
                plans[sc.name] = solve(sc, time_limit=initial_limit, work_limit=initial_work)
        usable = [(sc, s) for sc, s in runs if plans[sc.name].success]
        for sigma in sigmas:
            dist = Disturbance(gain_sigma=sigma, heading_sigma=heading)
            for label, policy, change in policies:
                contact, arrived, ratio, own, fallbacks, slowest = [], [], [], [], [], 0.0
                replan = None if change is None else dataclasses.replace(settings, **change)
                t0 = time.perf_counter()
                for sc, seed in usable:
                    plan = plans[sc.name]
                    r = simulate(sc, policy, disturbance=dist, tolerance=tol, seed=seed,
                                 controls=plan.controls if policy == "open-loop" else None,
                                 replan=replan)
                    contact.append(r.contacts > 0)
                    arrived.append(r.final_error <= tol)
                    if r.reached:
                        ratio.append(r.time_to_goal / plan.cost)
                        own.append(r.time_to_goal / r.plan_cost if r.plan_cost else math.nan)
                    if policy == "replan":
                        fallbacks.append(sum(e.outcome.fallback for e in r.replans))
                        planned = next((k for k, e in enumerate(r.replans)
                                        if e.outcome is Outcome.PLANNED), len(r.replans))
                        for e in r.replans[planned + 1:] if label == "replan" else ():
                            slowest = max(slowest, e.planning_time_s)
                            if e.planning_time_s > worst["time"]:
                                worst.update(time=e.planning_time_s,
                                             where=f"{sc.name} sigma {sigma} seed {seed} t={e.time:.2f} "
                                                   f"({e.outcome.value})")
                rows.append(dict(family=family, sigma=sigma, policy=label, runs=len(usable),
                                 skipped=len(runs) - len(usable),
                                 contact=np.mean(contact) if contact else math.nan,
                                 arrived=np.mean(arrived) if arrived else math.nan,
                                 ratio_mean=np.mean(ratio) if ratio else math.nan,
                                 ratio_max=np.max(ratio) if ratio else math.nan,
                                 own_mean=np.mean(own) if own else math.nan,
                                 fallbacks=np.mean(fallbacks) if fallbacks else math.nan,
                                 ratio_median=np.median(ratio) if ratio else math.nan,
                                 slowest_ms=1e3 * slowest if policy == "replan" else math.nan,
                                 seconds=time.perf_counter() - t0))
    return rows, worst


def targets(rows, settings, worst, ratio_target=1.15):
    rep = [r for r in rows if r["policy"] == "replan"]
    low = [r for r in rep if r["sigma"] <= 0.05]
    mid = [r for r in rep if r["sigma"] == 0.05]
    checks = [
        ("no contact at SIGMA <= 0.05", all(r["contact"] == 0 for r in low),
         f"worst contact rate {max(r['contact'] for r in low):.2f}"),
        ("arrives >= 95% at SIGMA <= 0.05", all(r["arrived"] >= 0.95 for r in low),
         f"lowest arrival {min(r['arrived'] for r in low):.2f}"),
        (f"mean time to goal within {ratio_target:g} x plan cost at SIGMA = 0.05",
         all(r["ratio_mean"] <= ratio_target for r in mid),
         ", ".join(f"{r['family']} {r['ratio_mean']:.3f}" for r in mid)),
        (f"every run's time to goal within {ratio_target:g} x plan cost at SIGMA = 0.05",
         all(r["ratio_max"] <= ratio_target for r in mid),
         "worst " + ", ".join(f"{r['family']} {r['ratio_max']:.3f}" for r in mid)),
        ("every replan within the period", worst["time"] <= settings.period,
         f"worst {worst['time'] * 1e3:.1f} ms of {settings.period * 1e3:.0f} ms "
         f"({worst['time'] / settings.period:.2f} x period) at {worst['where']}"),
    ]
    return checks


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--period", type=float, default=0.2)
    ap.add_argument("--margin", type=float, default=None)
    ap.add_argument("--heading-noise", type=float, default=0.05, help="radians per sample")
    ap.add_argument("--tolerance", type=float, default=0.01)
    ap.add_argument("--initial-time-limit", type=float, default=2.0,
                    help="seconds for the plan of the true scene and replan's first plan")
    ap.add_argument("--field", type=float, metavar="W", default=None,
                    help="a field turning at most W rad/s on the field scenes (replan only)")
    ap.add_argument("--work-limit", type=int, nargs=2, metavar=("FIRST", "REPLAN"), default=None,
                    help="plan in work, not seconds: FIRST units for the plan of the true scene "
                         "and the first plan, REPLAN for each replan (runs then do not depend on "
                         "the load; only the replan times do)")
    ap.add_argument("--sigmas", type=float, nargs="+", default=None)
    ap.add_argument("--scenes", nargs="+", default=list(FIELD_SCENES), choices=FIELD_SCENES,
                    help="the field scenes to run (with --field)")
    args = ap.parse_args()
    seeds = list(range(args.seeds))
    first_work, replan_work = args.work_limit or (None, None)
    settings = ReplanSettings(period=args.period, margin=args.margin,
                              initial_time_limit=args.initial_time_limit, work_limit=replan_work)
    print(f"{args.seeds} seeds, period {settings.period:g} s, margin {settings.margin:g}, replan "
          f"time limit {settings.time_limit:g} s, heading noise {args.heading_noise:g} rad/sample, "
          f"tolerance {args.tolerance:g}")
    t0 = time.perf_counter()
    if args.field is None:
        rows, worst = run(scenes(seeds), settings, args.heading_noise, args.tolerance,
                          args.initial_time_limit, sigmas=args.sigmas or SIGMAS, initial_work=first_work)
    else:
        print(f"field: max_turn_rate {args.field:g} rad/s")
        rows, worst = run(field_scenes(seeds, args.field, args.scenes), settings, args.heading_noise,
                          args.tolerance, args.initial_time_limit, sigmas=args.sigmas or (0.05,),
                          policies=[p for p in POLICIES if p[0] == "replan"], initial_work=first_work)
    print(f"\n{'family':<15} {'SIGMA':>5} {'policy':<12} {'runs':>4} {'contact':>7} {'arrive':>6} "
          f"{'ttg/plan':>8} {'median':>6} {'worst':>6} {'ttg/own':>7} {'fallb':>5} {'max ms':>6} {'s':>6}")
    for r in rows:
        print(f"{r['family']:<15} {r['sigma']:>5.2f} {r['policy']:<12} {r['runs']:>4} "
              f"{r['contact']:>7.2f} {r['arrived']:>6.2f} {r['ratio_mean']:>8.3f} {r['ratio_median']:>6.3f} "
              f"{r['ratio_max']:>6.3f} {r['own_mean']:>7.3f} {r['fallbacks']:>5.2f} {r['slowest_ms']:>6.0f} "
              f"{r['seconds']:>6.1f}")
    skipped = {r["family"]: r["skipped"] for r in rows if r["skipped"]}
    if skipped:
        print(f"\nscenarios without a certified plan of the true scene (left out): {skipped}")
    print("\ntargets (replan):")
    for name, ok, detail in targets(rows, settings, worst, 1.15 if args.field is None else 1.2):
        print(f"  [{'met' if ok else 'NOT met'}] {name}: {detail}")
    print(f"\ntotal {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
