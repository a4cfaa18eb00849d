"""``planner simulate``: the feedback law, open-loop replay or replanning
under disturbances, written as a result file (or a trajectory CSV)."""

from __future__ import annotations

import numpy as np

from .._checks import check_seed
from ..closedloop.feedback import Disturbance, simulate, write_simulation
from ..closedloop.replan import ReplanSettings, replanning_summary
from ..errors import InputError
from ..planfile import read_plan
from ..problem.scenario import load_scenario
from . import EXIT_OK
from ._paths import as_flags, check_distinct, check_writable

__all__ = ["cmd_simulate"]

def _replayed_controls(args, scenario):
    """The controls of ``--plan`` (open loop only), checked to be a plan for
    ``scenario``: same robots, starts and goals. None without ``--plan``."""
    if args.plan is None:
        return None

    plan = read_plan(args.plan)
    mine = plan.scenario
    if mine.n_robots != scenario.n_robots:
        raise InputError(f"--plan: {args.plan} plans {mine.n_robots} robots, the scenario has "
                         f"{scenario.n_robots}")
    tol = 1e-9 * max(scenario.scale, mine.scale)
    for what, a, b in (("start", mine.starts, scenario.starts), ("goal", mine.goals, scenario.goals)):
        off = np.flatnonzero(np.abs(np.asarray(a) - np.asarray(b)).max(axis=1) > tol)
        if len(off):
            i = int(off[0])
            raise InputError(f"--plan: {args.plan} is a plan for another scenario: robots[{i}] "
                             f"{what} {tuple(map(float, a[i]))}, the scenario's {tuple(map(float, b[i]))}")
    return plan.controls


_REPLAN_FLAGS = (("period", "--period"), ("margin", "--margin"),
                 ("measurement_noise", "--measurement-noise"), ("replan_time_limit", "--replan-time-limit"),
                 ("work_limit", "--work-limit"), ("no_gain_estimate", "--no-gain-estimate"))


def _replan_settings(args):
    """ReplanSettings from the replan flags; None for other policies, which
    must not be given them."""
    given = {key: getattr(args, key) for key, _ in _REPLAN_FLAGS if getattr(args, key) not in (None, False)}
    if args.policy != "replan":
        if given:
            flag = dict(_REPLAN_FLAGS)[next(iter(given))]
            raise InputError(f"{flag}: only with --policy replan")
        return None
    if given.pop("no_gain_estimate", False):
        given["estimate_gains"] = False
    if "replan_time_limit" in given:
        given["time_limit"] = given.pop("replan_time_limit")
    try:
        return ReplanSettings(**given)
    except InputError as exc:  # name the flag, not the field
        flags = {key.replace("replan_", ""): flag for key, flag in _REPLAN_FLAGS}
        field, _, reason = str(exc).partition(": ")
        raise InputError(f"{flags.get(field, field)}: {reason}") from None


def cmd_simulate(args, startup_s: float = 0.0) -> int:
    seed = None if args.seed is None else check_seed(args.seed, "--seed")
    check_writable(args.output, "-o")
    inputs = {"scenario file": args.scenario, **({"--plan file": args.plan} if args.plan else {})}
    check_distinct(inputs, {"-o": args.output, "--csv": args.csv})
    if args.csv is not None:
        check_writable(args.csv, "--csv")
    replan = _replan_settings(args)
    if args.plan is not None and args.policy != "open-loop":
        raise InputError("--plan: only with --policy open-loop")
    scenario = load_scenario(args.scenario)
    controls = _replayed_controls(args, scenario)
    with as_flags(_SIMULATE_FLAGS):
        disturbance = Disturbance(gain_sigma=args.noise, jitter=args.jitter,
                                  heading_sigma=args.heading_noise)
        result = simulate(scenario, args.policy, dt=args.dt, disturbance=disturbance,
                          tolerance=args.tolerance, seed=seed, min_dwell=args.min_dwell,
                          hysteresis=args.hysteresis, replan=replan, controls=controls)
    write_simulation(result, args.output, csv_path=args.csv)
    reached = "not reached" if result.time_to_goal is None else f"reached at t = {result.time_to_goal:.6g}"
    collision = "" if result.first_collision is None else \
        f"; {result.contacts} contact(s), first: {result.first_collision}"
    replans = ""
    if result.replans:
        rs = replanning_summary(result.replans)
        replans = (f", {rs['replans']} replans (max {rs['planning_time_max_s'] or 0:.3g} s), "
                   f"{rs['fallbacks']} fallbacks")
    print(f"{args.policy}: {reached} (Q(x0) = {result.value_at_start:.6g}), final error "
          f"{result.final_error:.3g}, {result.switches} switches{replans} -> {args.output}{collision}")
    return EXIT_OK


_SIMULATE_FLAGS = {"dt": "--dt", "tolerance": "--tolerance", "min_dwell": "--min-dwell",
                   "hysteresis": "--hysteresis", "disturbance.gain_sigma": "--noise",
                   "disturbance.jitter": "--jitter", "disturbance.heading_sigma": "--heading-noise",
                   "period": "--period", "measurement_noise": "--measurement-noise"}
