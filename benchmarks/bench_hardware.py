"""The hardware model (issue 14): a field that turns at most W rad/s.

For every shipped scenario and seeded instances of the generated families
(disk, circle, clusters; half of them with per-robot max_speed drawn from
[0.3, 1.5]), the instant-jump plan is solved once (``planner.solve`` with
the field removed), then made executable for each W in {0.5, 2, 10, 100}
by ``planner.control.turning.plan_for_field``. Printed per W, against the
baseline stop-and-turn table made in the same process:

* ``opt``: the instant-jump optimum (the lower bound), ``st``: stop-and-turn
  total time, ``mwt``: move-while-turning total time (certified; equal to st
  when no blend passed the certificate), as ratios to the lower bound;
* ``gain`` = 1 - mwt / st, the share of time move-while-turning saves;
* ``rot`` = rotation time / st, how much of the stop-and-turn time is spent
  turning;
* switches (rotation rows), and planning time of the instant plan and of the
  turning stage.

The aim is gain >= 10% where rotations are a large share (rot >= 30%);
the summary says how often that holds. Timings on a shared machine are
noisy.

    python benchmarks/bench_hardware.py [--count K] [--time-limit S] [--seed N]
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from planner import load_scenario, parse_scenario, solve
from planner.problem.generate import generate_scenario
from planner.problem.scenario import FieldSettings
from planner.certificate import certify
from planner.control.turning import plan_for_field

ROOT = Path(__file__).resolve().parent.parent
RATES = (0.5, 2.0, 10.0, 100.0)


def instances(count: int, seed: int):
    rng = np.random.default_rng(seed)
    for path in sorted((ROOT / "scenarios").glob("*.yaml")):
        yield f"shipped/{path.stem}", load_scenario(path)
    for family in ("disk", "circle", "clusters"):
        for k in range(count):
            mapping = generate_scenario(family, rng, robots=int(rng.integers(3, 9)),
                                        obstacles=int(rng.integers(0, 4)), radius=0.15)
            if k % 2:
                for robot in mapping["robots"]:
                    robot["max_speed"] = float(np.round(rng.uniform(0.3, 1.5), 3))
            yield f"{family}/{k}{'-speeds' if k % 2 else ''}", parse_scenario(mapping)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=6, help="instances per generated family")
    ap.add_argument("--time-limit", type=float, default=2.0, help="seconds per instant solve")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    rows = []
    print(f"{'instance':24s} {'W':>6s} {'opt':>8s} {'st/opt':>7s} {'mwt/opt':>7s} {'gain':>6s} "
          f"{'rot':>5s} {'sw':>3s} {'mode':>18s} {'plan_s':>7s} {'turn_s':>7s}")
    for name, sc in instances(args.count, args.seed):
        base = replace(sc, field=None)
        t0 = time.perf_counter()
        instant = solve(base, time_limit=args.time_limit)
        plan_s = time.perf_counter() - t0
        if not instant.success or instant.steps.cost == 0:
            print(f"{name:24s} {'':>6s} no instant-jump plan ({instant.status.value})")
            continue
        heading = sc.field.initial_heading if sc.field is not None else None
        for W in RATES:
            field_sc = replace(sc, field=FieldSettings(W, heading))
            t1 = time.perf_counter()
            plan = plan_for_field(replace(instant, scenario=field_sc), certify=certify,
                                  time_limit=args.time_limit)
            turn_s = time.perf_counter() - t1
            info = plan.stats.extra["field"]
            opt, st, mwt = info["lower_bound"], info["stop_and_turn_cost"], plan.cost
            rot = info["rotation_time"] / st if st else 0.0
            gain = 1.0 - mwt / st if st else 0.0
            rows.append((name, W, opt, st, mwt, gain, rot, plan.stats.switches, info["mode"],
                         plan_s, turn_s))
            print(f"{name:24s} {W:6g} {opt:8.3f} {st / opt:7.3f} {mwt / opt:7.3f} {gain:6.1%} "
                  f"{rot:5.0%} {plan.stats.switches:3d} {info['mode']:>18s} {plan_s:7.3f} {turn_s:7.3f}")

    print("\nSummary per W (medians over instances; gain = 1 - mwt/st):")
    print(f"{'W':>6s} {'n':>4s} {'st/opt':>7s} {'mwt/opt':>7s} {'gain':>6s} {'rot':>5s} "
          f"{'big-rot n':>9s} {'big-rot gain':>12s} {'>=10%':>6s} {'turn_s':>7s}")
    for W in RATES:
        sel = [r for r in rows if r[1] == W]
        if not sel:
            continue
        st_r = np.median([r[3] / r[2] for r in sel])
        mwt_r = np.median([r[4] / r[2] for r in sel])
        gain = np.median([r[5] for r in sel])
        rot = np.median([r[6] for r in sel])
        big = [r for r in sel if r[6] >= 0.3]
        big_gain = np.median([r[5] for r in big]) if big else float("nan")
        hit = np.mean([r[5] >= 0.10 for r in big]) if big else float("nan")
        turn = np.median([r[10] for r in sel])
        print(f"{W:6g} {len(sel):4d} {st_r:7.3f} {mwt_r:7.3f} {gain:6.1%} {rot:5.0%} {len(big):9d} "
              f"{big_gain:12.1%} {hit:6.0%} {turn:7.3f}")


if __name__ == "__main__":
    main()
