"""``planner plan``: read, plan within the limits, write the plan file (and
the CSV and figure), all or none."""

from __future__ import annotations

import time
from dataclasses import replace

from .._atomic import write_all_or_none
from .._checks import (check_gap, check_portfolio, check_seed, check_switch_cost, check_time_limit,
                       check_work_limit)
from ..budget import WRITE_FIELD_SHARE, Budget
from ..control.cost import CostModel
from ..control.steps import optimal_steps
from ..pipeline import solve, unplanned
from ..planfile import (file_numbers, plan_numbers, table_only, write_controls_csv, write_plan,
                        written_obstacles)
from ..portfolio import Pool, solve_portfolio
from ..problem.scenario import FieldSettings, load_scenario
from ..render import FIGURE_FORMATS, check_output, save_figure
from ..warmup import Stack, warm_up, warm_up_stack
from . import EXIT_NOT_FOUND, EXIT_OK
from ._paths import check_distinct, check_writable

__all__ = ["cmd_plan"]

def _solve_command(scenario, portfolio: int, **settings):
    """solve(), or with ``portfolio`` > 1 solve_portfolio() on a pool started
    here: its start-up joins the plan's ``startup_s`` (not charged)."""
    if portfolio == 1:
        return solve(scenario, **settings)
    with Pool() as pool:
        plan = solve_portfolio(scenario, candidates=portfolio, pool=pool, **settings)
    extra = dict(plan.stats.extra, startup_s=plan.stats.extra.get("startup_s", 0.0) + pool.startup_s)
    return replace(plan, stats=replace(plan.stats, extra=extra))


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
    check_writable(args.output, "-o")
    check_distinct({"scenario file": args.scenario},
                    {"-o": args.output, "--csv": args.csv, "--plot": args.plot})
    if args.csv is not None:
        check_writable(args.csv, "--csv")
    if args.plot is not None:
        check_output(args.plot, FIGURE_FORMATS, option="--plot")
        check_writable(args.plot, "--plot")
    return options


def _read_for_plan(args, options: dict, started: float):
    """(scenario, the budget its map was read under or None): a map is read
    under the command's limits, counted from ``started``."""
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


def cmd_plan(args, startup_s: float = 0.0) -> int:
    """``startup_s``: the seconds importing this module took (the CLI's)."""
    # --time-limit covers reading, planning and writing; importing the
    # stack (start-up) is not charged to it: what reading and the first
    # stage need comes first, the rest where a stage needs it (its time is
    # added back).
    startup_s += warm_up_stack(Stack.READING, Stack.CORE)
    started = time.perf_counter()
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
    model = CostModel.of(plan.scenario)
    return "" if model.is_time else (f", model cost {model.cost(plan.controls):.6g} "
                                     f"({len(plan.controls)} rows)")


def _write_plan_outputs(args, plan) -> tuple[str, list]:
    """Write the plan file, the CSV (a collision-free table only) and the
    figure, all or none; (a note on what was not written, the figure's seconds)."""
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
        def draw(tmp):
            t0 = time.perf_counter()
            save_figure(plan, tmp)
            plot_s.append(time.perf_counter() - t0)

        outputs.append((args.plot, draw))
    write_all_or_none(outputs)
    return note, plot_s
