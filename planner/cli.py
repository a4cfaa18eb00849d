"""The ``planner`` command: plan, simulate, render, animate, export, generate
and batch-run scenario files of robots that all move in the same direction.

Exit status: 0 success, 1 no collision-free plan (the plan file says why),
2 invalid input (one line on stderr naming the field; nothing written).

Each subcommand is a pair ``_add_NAME(subparsers)`` / ``_cmd_NAME(args)``.
"""

from __future__ import annotations

import argparse
import os
import sys
from contextlib import contextmanager

from . import __version__
from ._checks import (check_gap, check_portfolio, check_seed, check_switch_cost, check_time_limit,
                      check_work_limit, integer_reason, real_reason)
from .errors import InputError, PlannerError

__all__ = ["main", "entry", "build_parser"]

EXIT_OK, EXIT_NOT_FOUND, EXIT_INPUT = 0, 1, 2
#: Ctrl-C (128 + SIGINT, as a shell reports it).
EXIT_INTERRUPTED = 130


_DESCRIPTION = ("Minimum-time, collision-free motion plans for robots that all move in the\n"
                "same direction at different speeds.")
_EPILOG = ("exit status: 0 success, 1 no collision-free plan found (the plan file says why),\n"
           "2 invalid input (one line naming the field; nothing written).\n"
           "'planner COMMAND --help' for a command's flags; docs/cli.md for all of them.")


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, as for every other bad input
        self.exit(EXIT_INPUT, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="planner", formatter_class=argparse.RawDescriptionHelpFormatter,
                     description=_DESCRIPTION, epilog=_EPILOG)
    parser.add_argument("--version", action="version", version=f"planner {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for add in _SUBCOMMANDS:
        add(sub)
    return parser


def _number(kind, **bounds):
    """argparse type: the text as a ``kind`` (int or float), within ``bounds``
    (as planner._checks takes them, and words a bad value: exit 2, one line).
    Without bounds, text that is not a number is kept for the library's check."""
    reason = integer_reason if kind is int else real_reason

    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            value = text
        why = reason(value, **bounds) if bounds else None
        if why is not None:
            raise argparse.ArgumentTypeError(why)
        return value
    return parse


def _real(bound: str, maximum=None):
    """A finite float with ``bound`` (``"> 0"``, ``">= 0.01"``), at most ``maximum``."""
    op, _, low = bound.partition(" ")
    return _number(float, minimum=float(low), strict=op == ">", maximum=maximum)


def _integer(minimum: int, maximum=None):
    """An integer >= ``minimum`` (at most ``maximum``)."""
    return _number(int, minimum=minimum, maximum=maximum)


# Subcommands register here, in the order data flows.
_SUBCOMMANDS: list = []


def _add_plan(sub) -> None:
    p = sub.add_parser("plan", help="plan a scenario and write a plan file",
                       description="Plan a minimum-time, collision-free motion for a scenario.")
    p.add_argument("scenario", help="scenario YAML file")
    p.add_argument("-o", "--output", required=True, metavar="PLAN.json", help="plan file to write")
    p.add_argument("--csv", metavar="CONTROLS.csv", help="also write the control table as CSV")
    p.add_argument("--time-limit", type=_number(float), metavar="S",
                   help="seconds (> 0); overrides the scenario")
    p.add_argument("--work-limit", type=_number(int), metavar="W",
                   help="units of work (>= 1; machine-independent, docs/budget.md): the same "
                        "scenario, seed and work limit give the same plan anywhere; the time "
                        "limit still applies, whichever comes first ends the run")
    p.add_argument("--seed", type=_number(int), metavar="N",
                   help="random seed (>= 0); overrides the scenario")
    p.add_argument("--plot", metavar="FIG.png|svg|pdf", help="also draw the plan (see 'planner render')")
    p.add_argument("--optimal-only", action="store_true",
                   help="no fallbacks: exit 1 unless an optimal plan is found")
    p.add_argument("--gap", type=_number(float), metavar="G",
                   help="stop improving a fallback plan once within G (relative, >= 0) of the "
                        "lower bound (default 0.05)")
    p.add_argument("--switch-cost", type=_number(float), metavar="S",
                   help="seconds (>= 0) charged per heading switch when plans are ranked; "
                        "overrides the scenario's field.switch_cost (default 0)")
    p.add_argument("--portfolio", type=_number(int), metavar="K",
                   help="plan with K seeds at once on a pool of 2 processes and keep the best "
                        "by the cost model (1 to 64; default the scenario's planner.portfolio, 1: "
                        "off); the pool's start-up is not counted")
    p.set_defaults(func=_cmd_plan)


def _solve_command(scenario, portfolio: int, **settings):
    """solve(), or with ``portfolio`` > 1 solve_portfolio() on a pool started
    here: its start-up joins the plan's ``startup_s`` (not charged)."""
    from dataclasses import replace

    from .pipeline import solve

    if portfolio == 1:
        return solve(scenario, **settings)
    from .portfolio import Pool, solve_portfolio

    with Pool() as pool:
        plan = solve_portfolio(scenario, candidates=portfolio, pool=pool, **settings)
    extra = dict(plan.stats.extra, startup_s=plan.stats.extra.get("startup_s", 0.0) + pool.startup_s)
    return replace(plan, stats=replace(plan.stats, extra=extra))


def _check_output(path: str, flag: str) -> None:
    from pathlib import Path

    out = Path(path)
    if out.is_dir():
        raise InputError(f"{flag}: {path} is a directory")
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"{flag}: directory {str(parent)!r} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{flag}: directory {str(parent)!r} is not writable")


def _same_file(a: str, b: str) -> bool:
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return os.path.samefile(a, b)  # hard links, bind mounts
    except OSError:
        return False


def _check_distinct(inputs: dict, outputs: dict) -> None:
    """Every output path differs from every input and from every other output
    (``plan s.yaml -o s.yaml`` would destroy the scenario)."""
    outs = [(flag, path) for flag, path in outputs.items() if path is not None]
    for q, (flag, path) in enumerate(outs):
        for what, src in inputs.items():
            if _same_file(path, src):
                raise InputError(f"{flag}: {path} is the {what} (an input); choose another path")
        for other, prev in outs[:q]:
            if _same_file(path, prev):
                raise InputError(f"{flag}: {path} is also the output {other}; give each output its own path")


@contextmanager
def _as_flags(flags: dict):
    """Library errors naming an argument (``dt: ...``) name the flag instead (``--dt: ...``)."""
    try:
        yield
    except InputError as exc:
        field, sep, rest = str(exc).partition(": ")
        if sep and field in flags:
            raise InputError(f"{flags[field]}: {rest}") from None
        raise


#: The search gets at least this (when reading took the whole limit, it
#: still makes the plan file, whose message then says so).
MIN_SOLVE_S = 1e-3


#: Seconds kept for writing: a fixed part and one per number written (the
#: split lives in planner.budget).
WRITE_RESERVE_S = 0.02  # planner.budget.WRITE_RESERVE
WRITE_S_PER_NUMBER = 1.5e-6  # planner.budget.WRITE_PER_NUMBER
#: Writing time per obstacle beyond its numbers (its own line and object:
#: 15-25 us on a loaded machine for a map's 40 000 cells,
#: benchmarks/bench_many_obstacles.py).
WRITE_S_PER_OBSTACLE = 2e-5

#: Rows per robot a plan around obstacles is expected to have (a robot at a
#: time along a path of a few corners), for the reserve kept before solving.
ROWS_PER_ROBOT = 4


#: The reserve for writing is at most this share of the time limit (the
#: search needs time to find a plan at all).
WRITE_SHARE_MAX = 0.3


def _write_reserve(scenario, csv: bool, limit: float) -> float:
    """Seconds kept for writing the outputs of ``planner plan``, before the
    plan is known: the numbers of a plan of 1.5 times as many rows as the
    optimal steps (``ROWS_PER_ROBOT`` a robot when there are obstacles),
    with the scenario's robots and obstacle vertices (and the CSV's rows),
    and a line per obstacle; at most ``WRITE_SHARE_MAX`` of ``limit``; with
    a turning field also :data:`planner.budget.WRITE_FIELD_SHARE` of it (the
    plan file re-certifies the rotations)."""
    from .budget import WRITE_FIELD_SHARE
    from .control.steps import optimal_steps
    from .planfile import file_numbers, written_obstacles

    eta = optimal_steps(scenario.displacements, scenario.max_speeds).eta
    rows = max(eta + eta // 2, ROWS_PER_ROBOT * scenario.n_robots if scenario.obstacles else 0)
    numbers = file_numbers(scenario, eta=eta, rows=rows, pieces=rows, csv=csv)
    need = (WRITE_RESERVE_S + WRITE_S_PER_NUMBER * numbers
            + WRITE_S_PER_OBSTACLE * len(written_obstacles(scenario)))
    turning = scenario.field is not None and scenario.field.turning
    field = WRITE_FIELD_SHARE * limit if turning else 0.0
    return min(need, WRITE_SHARE_MAX * limit) + field


def _fit_for_writing(plan, csv: bool, left: float):
    """``plan``, or its control table alone when writing its legs would not
    fit in the ``left`` seconds (then the message says so)."""
    from dataclasses import replace

    from .planfile import plan_numbers, table_only

    need = WRITE_RESERVE_S + WRITE_S_PER_NUMBER * plan_numbers(plan, csv)
    if need <= left or not plan.legs:
        return plan
    small = table_only(plan)
    if small is plan:
        return plan
    return replace(small, message=f"{plan.message}; the legs are not listed, to write within the limit "
                                  f"(about {need:.2g} s of writing with them, {left:.2g} s left)")


def _plan_options(args) -> dict:
    """The plan command's limits and options, checked (None: the scenario's
    own), and its output paths (bad ones exit 2 before anything is read)."""
    checks = {"time_limit": check_time_limit, "work_limit": check_work_limit, "gap": check_gap,
              "seed": check_seed, "portfolio": check_portfolio, "switch_cost": check_switch_cost}
    values = {name: getattr(args, name) for name in checks}
    options = {name: None if value is None else checks[name](value, "--" + name.replace("_", "-"))
               for name, value in values.items()}
    _check_output(args.output, "-o")
    _check_distinct({"scenario file": args.scenario},
                    {"-o": args.output, "--csv": args.csv, "--plot": args.plot})
    if args.csv is not None:
        _check_output(args.csv, "--csv")
    if args.plot is not None:
        from .render import FIGURE_FORMATS, check_output

        check_output(args.plot, FIGURE_FORMATS, option="--plot")
        _check_output(args.plot, "--plot")
    return options


def _read_for_plan(args, options: dict, started: float):
    """(scenario, the budget its map was read under or None): a map is read
    under the command's limits, counted from ``started``."""
    from dataclasses import replace

    from .budget import Budget
    from .problem.scenario import FieldSettings, load_scenario

    reading: list = []  # the budget a map is read under: the command's limits, from now

    def budget_for(settings):
        reading.append(Budget.of(settings.time_limit if options["time_limit"] is None
                                 else options["time_limit"],
                                 settings.work_limit if options["work_limit"] is None
                                 else options["work_limit"], start=started))
        return reading[0]

    scenario = load_scenario(args.scenario, budget_for=budget_for)
    if options["switch_cost"] is not None:
        scenario = scenario.with_settings(field=replace(scenario.field or FieldSettings(),
                                                        switch_cost=options["switch_cost"]))
    return scenario, (reading[0] if reading else None)


def _cmd_plan(args) -> int:
    import time
    from dataclasses import replace

    from .warmup import Stack, warm_up, warm_up_stack

    # --time-limit covers reading, planning and writing; importing the
    # stack (start-up) is not charged to it: what reading and the first
    # stage need comes first, the rest where a stage needs it (its time is
    # added back).
    startup_s = warm_up_stack(Stack.READING, Stack.CORE)
    started = time.perf_counter()
    from .pipeline import unplanned

    options = _plan_options(args)
    time_limit, work_limit, seed = options["time_limit"], options["work_limit"], options["seed"]
    scenario, reading = _read_for_plan(args, options, started)
    read_work = int(reading.spent) if reading is not None else 0
    read_s = time.perf_counter() - started
    # what planning the scene needs first (the core, a field's LP solver): start-up too
    late_s = warm_up(scenario)
    startup_s += late_s
    started += late_s
    limit = scenario.planner.time_limit if time_limit is None else time_limit
    works = scenario.planner.work_limit if work_limit is None else work_limit
    reserve = _write_reserve(scenario, args.csv is not None, limit)
    left = limit - (time.perf_counter() - started) - reserve
    solve_started = time.perf_counter()
    source = scenario.map_source
    if source is not None and not source.complete:  # the map took the whole limit: no planning
        plan = unplanned(scenario, f"timed out: reading the map {source.path} took {read_s:.3g} s "
                                   f"of the {limit:g} s time limit" + (f" ({read_work} of {works} units "
                                                                        f"of work)" if works else "")
                         + "; the plan was not searched", scenario.planner.seed if seed is None else seed,
                         {"out_of_time": "map reading", "work": 0,
                          "stopped_by": getattr(reading.exhausted() if reading else None, "value",
                                                "time")})
    else:
        plan = _solve_command(scenario, scenario.planner.portfolio if options["portfolio"] is None
                              else options["portfolio"], time_limit=max(left, MIN_SOLVE_S), seed=seed,
                              optimal_only=True if args.optimal_only else None, gap=options["gap"],
                              work_limit=None if works is None else max(works - read_work, 1))
    # what solve() imported between its stages is start-up too (not charged)
    postponed = plan.stats.extra.get("startup_s", 0.0)
    startup_s += postponed
    started += postponed
    solve_started += postponed
    solve_s = time.perf_counter() - solve_started
    message = plan.message
    if left < MIN_SOLVE_S and not plan.success and (source is None or source.complete):
        message = (f"timed out: reading the scenario took {read_s:.3g} s of the {limit:g} s time "
                   f"limit, {reserve:.3g} s are kept for writing ({plan.message})")
    extra = dict(plan.stats.extra, command={"time_limit_s": limit, "startup_s": startup_s,
                                             "read_s": read_s, "read_work": read_work,
                                             "solve_time_limit_s": max(left, MIN_SOLVE_S),
                                             "solve_s": solve_s, "write_reserve_s": reserve})
    used = plan.scenario.planner  # the plan file records the command's limit
    plan = replace(plan, message=message, stats=replace(plan.stats, extra=extra),
                   scenario=plan.scenario.with_settings(
                       planner=replace(used, time_limit=limit, work_limit=works)))
    plan = _fit_for_writing(plan, args.csv is not None, limit - (time.perf_counter() - started))
    note, plot_s = _write_plan_outputs(args, plan)
    total = time.perf_counter() - started - sum(plot_s)
    work = "" if works is None else f"work {read_work + plan.stats.extra.get('work', 0)} of {works}, "
    print(f"{plan.status.value}: cost {plan.cost:.6g} (optimal {plan.optimal_cost:.6g}, "
          f"eta {plan.steps.eta}{_model_cost_text(plan)}), {scenario.n_robots} robots, start-up "
          f"{startup_s:.3g} s not counted, "
          f"{work}{total:.3g} s of the {limit:g} s limit (read {read_s:.3g}, solve {solve_s:.3g}, "
          f"write {total - solve_s - (solve_started - started):.3g})"
          + "".join(f", plot {s:.3g} s" for s in plot_s)
          + f" -> {args.output}" + ("" if plan.success else f"; {plan.message}") + note)
    return EXIT_OK if plan.success else EXIT_NOT_FOUND


def _model_cost_text(plan) -> str:
    """``", model cost C (R rows)"`` when the field's cost model is not the duration."""
    from .control.cost import CostModel

    model = CostModel.of(plan.scenario)
    return "" if model.is_time else (f", model cost {model.cost(plan.controls):.6g} "
                                     f"({len(plan.controls)} rows)")


def _write_plan_outputs(args, plan) -> tuple[str, list]:
    """Write the plan file, the CSV (a collision-free table only) and the
    figure, all or none; (a note on what was not written, the figure's seconds)."""
    import time

    from ._atomic import write_all_or_none
    from .planfile import write_controls_csv, write_plan

    # Every output is rendered to a temporary first: all appear, or none does.
    # solve() certified the plan (its controls are untouched here): no second certificate.
    outputs = [(args.output, lambda tmp: write_plan(plan, tmp, certified=True))]
    note = ""
    if args.csv is not None and plan.success:
        outputs.append((args.csv, lambda tmp: write_controls_csv(plan, tmp)))
    elif args.csv is not None:  # the only table collides: no controller may execute it
        note = f"; {args.csv} not written (no collision-free control table)"
    plot_s: list = []  # the figure is drawn outside the time limit: timed on its own
    if args.plot is not None:
        from .render import save_figure

        def draw(tmp):
            t0 = time.perf_counter()
            save_figure(plan, tmp)
            plot_s.append(time.perf_counter() - t0)

        outputs.append((args.plot, draw))
    write_all_or_none(outputs)
    return note, plot_s


_SUBCOMMANDS.append(_add_plan)


#: Most replay samples ``render --dt`` may ask for (the figure needs far fewer).
MAX_RENDER_SAMPLES = 100_000
#: Most frames ``animate --frames`` writes.
MAX_FRAMES = 10_000
#: ``animate --fps`` range (a GIF frame lasts at most 655 s and at least 10 ms).
FPS_RANGE = (0.01, 100.0)


def _add_simulate(sub) -> None:
    p = sub.add_parser("simulate", help="simulate a policy under disturbances",
                       description="Simulate the feedback law or open-loop replay of a scenario "
                                   "under a speed-gain error, velocity jitter and heading error.")
    p.add_argument("scenario", help="scenario YAML file")
    p.add_argument("--policy", choices=["feedback", "open-loop", "replan"], default="feedback",
                   help="state feedback on the hull, replay of the plan, or periodic replanning "
                        "around obstacles (default feedback)")
    p.add_argument("--noise", type=_real(">= 0"), default=0.0, metavar="SIGMA",
                   help="std of each robot's speed gain around 1, drawn once per run")
    p.add_argument("--jitter", type=_real(">= 0"), default=0.0, metavar="S",
                   help="std of the additive velocity error per robot, axis and sample")
    p.add_argument("--heading-noise", type=_real(">= 0"), default=0.0, metavar="S",
                   help="std (radians) of the heading error per sample")
    p.add_argument("--dt", type=_real("> 0"), default=0.01, metavar="DT",
                   help="sample time (default 0.01)")
    p.add_argument("--tolerance", type=_real("> 0"), default=0.01, metavar="TOL",
                   help="distance to goal counted as arrived (default 0.01)")
    p.add_argument("--seed", type=_number(int), metavar="N",
                   help="random seed (>= 0); default the scenario's")
    p.add_argument("--min-dwell", type=_real(">= 0"), default=0.0, metavar="S",
                   help="feedback: keep a hull edge at least S seconds (anti-chattering)")
    p.add_argument("--hysteresis", type=_real(">= 0"), default=0.0, metavar="H",
                   help="feedback: switch edge only when another is longer by the factor 1 + H")
    p.add_argument("--period", type=_real("> 0"), metavar="S",
                   help="replan: seconds between measurements (default 0.2)")
    p.add_argument("--margin", type=_real(">= 0"), metavar="M",
                   help="replan: clearance plans keep between robots, obstacles and walls "
                        "(default period / 2)")
    p.add_argument("--measurement-noise", type=_real(">= 0"), metavar="S",
                   help="replan: std of the error of each measured coordinate (default 0)")
    p.add_argument("--replan-time-limit", type=_real("> 0"), metavar="S",
                   help="replan: seconds one replan may take, at most the period (default period / 2)")
    p.add_argument("--work-limit", type=_integer(1), metavar="W",
                   help="replan: units of work (>= 1) one replan's searches share instead of the "
                        "clock: the same records on any machine at any load (default the "
                        "scenario's planner.work_limit)")
    p.add_argument("--no-gain-estimate", action="store_true",
                   help="replan: do not estimate the robots' speed gains (plans then run at the "
                        "model's pace and robots drift at their own gains between replans)")
    p.add_argument("--plan", metavar="PLAN.json",
                   help="open-loop: replay this plan file's controls (made for SCENARIO); "
                        "without it open-loop solves the scenario first")
    p.add_argument("-o", "--output", required=True, metavar="OUT.json", help="result file to write")
    p.add_argument("--csv", metavar="TRAJ.csv", help="write the sampled trajectory here instead")
    p.set_defaults(func=_cmd_simulate)


def _replayed_controls(args, scenario):
    """The controls of ``--plan`` (open loop only), checked to be a plan for
    ``scenario``: same robots, starts and goals. None without ``--plan``."""
    if args.plan is None:
        return None
    import numpy as np

    from .planfile import read_plan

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
    from .closedloop.replan import ReplanSettings

    if "replan_time_limit" in given:
        given["time_limit"] = given.pop("replan_time_limit")
    try:
        return ReplanSettings(**given)
    except InputError as exc:  # name the flag, not the field
        flags = {key.replace("replan_", ""): flag for key, flag in _REPLAN_FLAGS}
        field, _, reason = str(exc).partition(": ")
        raise InputError(f"{flags.get(field, field)}: {reason}") from None


def _cmd_simulate(args) -> int:
    from .closedloop.feedback import Disturbance, simulate, write_simulation
    from .problem.scenario import load_scenario

    seed = None if args.seed is None else check_seed(args.seed, "--seed")
    _check_output(args.output, "-o")
    inputs = {"scenario file": args.scenario, **({"--plan file": args.plan} if args.plan else {})}
    _check_distinct(inputs, {"-o": args.output, "--csv": args.csv})
    if args.csv is not None:
        _check_output(args.csv, "--csv")
    replan = _replan_settings(args)
    if args.plan is not None and args.policy != "open-loop":
        raise InputError("--plan: only with --policy open-loop")
    scenario = load_scenario(args.scenario)
    controls = _replayed_controls(args, scenario)
    with _as_flags(_SIMULATE_FLAGS):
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
        from .closedloop.replan import replanning_summary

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

_SUBCOMMANDS.append(_add_simulate)


def _add_render(sub) -> None:
    p = sub.add_parser("render", help="draw a plan file: workspace, hull, coordination space",
                       description="Draw a plan: the workspace with every robot's path, the hull "
                                   "conv{+-z_i} with headings and costates, and the coordination "
                                   "space with its collision regions and the monotone path.")
    p.add_argument("plan", help="plan file (JSON, from 'planner plan')")
    p.add_argument("-o", "--output", required=True, metavar="FIG.png|svg|pdf",
                   help="figure to write; the suffix picks the format")
    p.add_argument("--dt", type=_real("> 0"), metavar="DT",
                   help="replay sample time for the paths (default cost / 400)")
    p.add_argument("--no-coordination", action="store_true", help="leave out the coordination view")
    p.add_argument("--leg", type=_integer(1), metavar="K",
                   help="waypoint plans: show leg K's coordination space (default 1)")
    p.set_defaults(func=_cmd_render)


def _cmd_render(args) -> int:
    from .planfile import read_plan
    from .render import FIGURE_FORMATS, check_output, save_figure

    check_output(args.output, FIGURE_FORMATS, option="-o")
    _check_distinct({"plan file": args.plan}, {"-o": args.output})
    plan = read_plan(args.plan)
    if args.leg is not None and args.leg > max(len(plan.legs), 1):
        raise InputError(f"--leg: the plan has {len(plan.legs) or 'no'} legs, got {args.leg}")
    if args.dt is not None and plan.cost / args.dt > MAX_RENDER_SAMPLES:
        raise InputError(f"--dt: {args.dt:g} gives {plan.cost / args.dt:.3g} samples over the plan's "
                         f"{plan.cost:.6g} s (at most {MAX_RENDER_SAMPLES}); use --dt >= "
                         f"{plan.cost / MAX_RENDER_SAMPLES:.3g}")
    path = save_figure(plan, args.output, dt=args.dt, coordination=not args.no_coordination,
                       leg=None if args.leg is None else args.leg - 1)
    print(f"{plan.scenario.name}: {plan.status.value}, eta {plan.steps.eta} -> {path}")
    return EXIT_OK


_SUBCOMMANDS.append(_add_render)


def _add_animate(sub) -> None:
    p = sub.add_parser("animate", help="write a movie of a plan file",
                       description="Animate a plan: robots moving in time, with the current heading.")
    p.add_argument("plan", help="plan file (JSON, from 'planner plan')")
    p.add_argument("-o", "--output", required=True, metavar="MOVIE.gif|mp4",
                   help="movie to write; .gif needs nothing extra, .mp4 needs ffmpeg")
    p.add_argument("--fps", type=_real(f">= {FPS_RANGE[0]}", FPS_RANGE[1]), default=20.0,
                   metavar="N", help="frames per second (default 20)")
    p.add_argument("--frames", type=_integer(2, MAX_FRAMES), default=80, metavar="N",
                   help="number of frames, at least 2 (default 80)")
    p.set_defaults(func=_cmd_animate)


def _cmd_animate(args) -> int:
    from .planfile import read_plan
    from .render import MOVIE_FORMATS, animate, check_output

    check_output(args.output, MOVIE_FORMATS, option="-o")
    _check_distinct({"plan file": args.plan}, {"-o": args.output})
    plan = read_plan(args.plan)
    info = animate(plan, args.output, fps=args.fps, frames=args.frames)
    print(f"{plan.scenario.name}: {info.frames} frames at {info.fps:g} fps -> {info.path}")
    return EXIT_OK


_SUBCOMMANDS.append(_add_animate)


def _add_export(sub) -> None:
    p = sub.add_parser("export", help="write the command stream of a plan file for a controller",
                       description="Sample a plan's controls at a fixed rate: t, field_angle "
                                   "(continuous, rotations included), speed_1..speed_n.")
    p.add_argument("plan", help="plan file (JSON, from 'planner plan')")
    p.add_argument("--rate", type=_real("> 0"), required=True, metavar="HZ",
                   help="samples per second")
    p.add_argument("-o", "--output", required=True, metavar="COMMANDS.csv", help="CSV to write")
    p.set_defaults(func=_cmd_export)


def _cmd_export(args) -> int:
    from .control.export import command_stream, write_commands_csv
    from .planfile import read_plan

    _check_output(args.output, "-o")
    _check_distinct({"plan file": args.plan}, {"-o": args.output})
    plan = read_plan(args.plan)
    with _as_flags({"rate": "--rate"}):
        stream = command_stream(plan, args.rate)
    write_commands_csv(stream, args.output)
    print(f"{plan.scenario.name}: {len(stream)} samples at {args.rate:g} Hz over "
          f"{plan.cost:.6g} s -> {args.output}")
    return EXIT_OK


_SUBCOMMANDS.append(_add_export)


def _add_generate(sub) -> None:
    p = sub.add_parser("generate", help="write a family of random, valid scenarios",
                       description="Write COUNT scenarios of a family into DIR as "
                                   "FAMILY-NNNN.yaml: disk (displacements uniform in a disk), "
                                   "circle (worst case, eta = n) or clusters; or instances on a "
                                   "grid map: 'map FILE.map' (robots at free cell centres).")
    p.add_argument("family", choices=["disk", "circle", "clusters", "map"])
    p.add_argument("map_file", nargs="?", metavar="FILE.map",
                   help="map family: the MovingAI map or occupancy image")
    p.add_argument("--count", type=_integer(1), required=True, metavar="K",
                   help="how many scenarios (at most 10000)")
    p.add_argument("--seed", type=_number(int), required=True, metavar="S", help="random seed (>= 0)")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="folder (created if missing)")
    p.add_argument("--robots", type=_integer(1), default=5, metavar="N", help="default 5")
    p.add_argument("--obstacles", type=_integer(0), default=0, metavar="M",
                   help="random disk obstacles (default 0)")
    p.add_argument("--radius", type=_real(">= 0"), metavar="R",
                   help="robot radius (default 0.2; map: 0.3)")
    p.add_argument("--local", type=_integer(1), metavar="R",
                   help="map family: each goal within R cells of its start")
    p.set_defaults(func=_cmd_generate)


def _cmd_generate(args) -> int:
    with _as_flags({"count": "--count", "seed": "--seed"}):
        return _generate(args)


def _generate(args) -> int:
    from .problem.generate import MAP_RADIUS, generate_family, generate_map_family

    if args.family == "map":
        if args.map_file is None:
            raise InputError("map: give the map file, e.g. 'planner generate map FILE.map'")
        if args.obstacles:
            raise InputError("--obstacles: not used by the map family")
        paths = generate_map_family(args.map_file, args.count, args.seed, args.output,
                                    robots=args.robots, local=args.local,
                                    radius=MAP_RADIUS if args.radius is None else args.radius)
        print(f"map {args.map_file}: {len(paths)} scenarios -> {args.output}")
        return EXIT_OK
    if args.map_file is not None or args.local is not None:
        raise InputError(f"{args.family}: FILE.map and --local are for the map family only")
    args.radius = 0.2 if args.radius is None else args.radius
    paths = generate_family(args.family, args.count, args.seed, args.output, robots=args.robots,
                            obstacles=args.obstacles, radius=args.radius)
    print(f"{args.family}: {len(paths)} scenarios -> {args.output}")
    return EXIT_OK


_SUBCOMMANDS.append(_add_generate)


def _add_batch(sub) -> None:
    p = sub.add_parser("batch", help="plan many scenarios into a results table",
                       description="Plan every scenario (files, folders, globs) into OUTDIR: one "
                                   "plan file per run, OUTDIR/results.csv, OMPL benchmark logs in "
                                   "OUTDIR/ompl. Rerunning skips finished runs. Run r of a "
                                   "scenario uses seed SEED + r (SEED defaults to the scenario's).")
    p.add_argument("inputs", nargs="+", metavar="INPUT", help="scenario file, folder or glob")
    p.add_argument("-o", "--output", required=True, metavar="OUTDIR")
    engine = p.add_mutually_exclusive_group()
    engine.add_argument("--workers", type=_integer(1), metavar="N",
                        help="local processes (default: number of cores)")
    engine.add_argument("--scheduler", metavar="ADDRESS",
                        help="run on a Dask distributed cluster, e.g. tcp://host:8786")
    p.add_argument("--time-limit", type=_number(float), metavar="S",
                   help="seconds per run; overrides scenarios")
    p.add_argument("--work-limit", type=_number(int), metavar="W",
                   help="units of work per run (>= 1; machine-independent); overrides scenarios")
    p.add_argument("--repeat", type=_integer(1), default=1, metavar="K", help="runs per scenario")
    p.add_argument("--seed", type=_number(int), metavar="N", help="base seed (>= 0); overrides scenarios")
    p.add_argument("--optimal-only", action="store_true",
                   help="no fallbacks: a run is solved only by an optimal plan")
    p.set_defaults(func=_cmd_batch)


def _cmd_batch(args) -> int:
    from .batch import run_batch

    time_limit = None if args.time_limit is None else check_time_limit(args.time_limit, "--time-limit")
    work_limit = None if args.work_limit is None else check_work_limit(args.work_limit, "--work-limit")
    seed = None if args.seed is None else check_seed(args.seed, "--seed")
    result = run_batch(args.inputs, args.output, workers=args.workers, scheduler=args.scheduler,
                       time_limit=time_limit, repeat=args.repeat, seed=seed, work_limit=work_limit,
                       optimal_only=True if args.optimal_only else None, progress=sys.stderr)
    counts = ", ".join(f"{n} {s}" for s, n in sorted(result.counts.items()))
    print(f"{result.total} runs ({result.ran} run now, {result.skipped} skipped): {counts} "
          f"-> {result.results_csv}")
    return EXIT_OK


_SUBCOMMANDS.append(_add_batch)


def _add_summarize(sub) -> None:
    p = sub.add_parser("summarize", help="per-family table of a batch folder",
                       description="Print, per family (the scenario's folder), the success rate, "
                                   "median and p95 planning time and median cost / lower bound.")
    p.add_argument("outdir", metavar="OUTDIR", help="folder written by 'planner batch'")
    p.set_defaults(func=_cmd_summarize)


def _cmd_summarize(args) -> int:
    from .batch import format_summary, summarize

    print(format_summary(summarize(args.outdir)))
    return EXIT_OK


_SUBCOMMANDS.append(_add_summarize)


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except InputError as exc:
        print(f"planner: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("planner: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except PlannerError as exc:
        print(f"planner: error: {exc}", file=sys.stderr)
        return EXIT_NOT_FOUND


def entry() -> None:
    """Run :func:`main` as a process: the ``planner`` command and ``python -m planner``.

    After Ctrl-C everything worth keeping is already written (atomically), so
    the process ends at once: the interpreter's exit would join a stopped
    worker pool's management thread, which can hang for a long time once its
    workers are killed (seen on a loaded machine: ``planner batch`` printed
    "interrupted" and was still alive 30 s later).
    """
    code = main()
    if code == EXIT_INTERRUPTED:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":  # pragma: no cover
    entry()
