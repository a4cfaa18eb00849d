"""``planner render``, ``animate`` and ``export``: a plan file drawn, played
as a movie, or sampled into a controller's command stream."""

from __future__ import annotations

from ..control.export import command_stream, write_commands_csv
from ..errors import InputError
from ..planfile import read_plan
from ..render import FIGURE_FORMATS, MOVIE_FORMATS, animate, check_output, save_figure
from . import EXIT_OK
from ._paths import as_flags, check_distinct, check_writable

__all__ = ["cmd_render", "cmd_animate", "cmd_export"]


#: Most replay samples ``render --dt`` may ask for (the figure needs far fewer).
MAX_RENDER_SAMPLES = 100_000


def cmd_render(args, startup_s: float = 0.0) -> int:
    check_output(args.output, FIGURE_FORMATS, option="-o")
    check_distinct({"plan file": args.plan}, {"-o": args.output})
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


def cmd_animate(args, startup_s: float = 0.0) -> int:
    check_output(args.output, MOVIE_FORMATS, option="-o")
    check_distinct({"plan file": args.plan}, {"-o": args.output})
    plan = read_plan(args.plan)
    info = animate(plan, args.output, fps=args.fps, frames=args.frames)
    print(f"{plan.scenario.name}: {info.frames} frames at {info.fps:g} fps -> {info.path}")
    return EXIT_OK


def cmd_export(args, startup_s: float = 0.0) -> int:
    check_writable(args.output, "-o")
    check_distinct({"plan file": args.plan}, {"-o": args.output})
    plan = read_plan(args.plan)
    with as_flags({"rate": "--rate"}):
        stream = command_stream(plan, args.rate)
    write_commands_csv(stream, args.output)
    print(f"{plan.scenario.name}: {len(stream)} samples at {args.rate:g} Hz over "
          f"{plan.cost:.6g} s -> {args.output}")
    return EXIT_OK
