"""The ``planner`` command: plan, simulate, render, animate, export, generate
and batch-run scenario files of robots that all move in the same direction.

Exit status: 0 success, 1 no collision-free plan (the plan file says why),
2 invalid input (one line on stderr naming the field; nothing written).

Each subcommand's flags are ``_add_NAME(subparsers)`` here; what it does is
``cmd_NAME(args)`` in its module of :mod:`planner.commands`, imported once
the arguments parse (:data:`RUNS_IN`): the parser alone imports no numpy, so
``planner --help`` and a bad flag answer at once.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from importlib import import_module

from . import __version__
from ._checks import integer_reason, real_reason
from .commands import EXIT_INPUT, EXIT_INTERRUPTED, EXIT_NOT_FOUND, EXIT_OK
from .errors import InputError, PlannerError

__all__ = ["main", "entry", "build_parser", "EXIT_OK", "EXIT_NOT_FOUND", "EXIT_INPUT",
           "EXIT_INTERRUPTED"]

#: The module of planner.commands that runs each command.
RUNS_IN = {"plan": "plan", "simulate": "simulate", "render": "figures", "animate": "figures",
           "export": "figures", "generate": "generate", "batch": "batch", "summarize": "batch"}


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


_SUBCOMMANDS.append(_add_plan)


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


_SUBCOMMANDS.append(_add_animate)


def _add_export(sub) -> None:
    p = sub.add_parser("export", help="write the command stream of a plan file for a controller",
                       description="Sample a plan's controls at a fixed rate: t, field_angle "
                                   "(continuous, rotations included), speed_1..speed_n.")
    p.add_argument("plan", help="plan file (JSON, from 'planner plan')")
    p.add_argument("--rate", type=_real("> 0"), required=True, metavar="HZ",
                   help="samples per second")
    p.add_argument("-o", "--output", required=True, metavar="COMMANDS.csv", help="CSV to write")


_SUBCOMMANDS.append(_add_export)


def _add_generate(sub) -> None:
    p = sub.add_parser("generate", help="write a family of random, valid scenarios",
                       description="Write COUNT scenarios of a family into DIR as "
                                   "FAMILY-NNNN.yaml: disk (displacements uniform in a disk), "
                                   "circle (worst case, eta = n) or clusters; or instances on a "
                                   "grid map: 'map FILE.map' (robots at free cell centres); or "
                                   "'scen FILE.map -o FILE.scen --agents N': a benchmark-style "
                                   "random MovingAI scen file.")
    p.add_argument("family", choices=["disk", "circle", "clusters", "map", "scen"])
    p.add_argument("map_file", nargs="?", metavar="FILE.map",
                   help="map and scen: the MovingAI map (map: or occupancy image)")
    p.add_argument("--count", type=_integer(1), metavar="K",
                   help="how many scenarios (at most 10000; required but for scen)")
    p.add_argument("--seed", type=_number(int), required=True, metavar="S", help="random seed (>= 0)")
    p.add_argument("-o", "--output", required=True, metavar="DIR",
                   help="folder (created if missing); scen: the FILE.scen to write")
    p.add_argument("--robots", type=_integer(1), metavar="N", help="default 5")
    p.add_argument("--agents", type=_integer(1), metavar="N", help="scen: agents in the file (required)")
    p.add_argument("--obstacles", type=_integer(0), default=0, metavar="M",
                   help="random disk obstacles (default 0)")
    p.add_argument("--radius", type=_real(">= 0"), metavar="R",
                   help="robot radius (default 0.2; map: 0.3)")
    p.add_argument("--local", type=_integer(1), metavar="R",
                   help="map family: each goal within R cells of its start")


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


_SUBCOMMANDS.append(_add_batch)


def _add_summarize(sub) -> None:
    p = sub.add_parser("summarize", help="per-family table of a batch folder",
                       description="Print, per family (the scenario's folder), the success rate, "
                                   "median and p95 planning time and median cost / lower bound.")
    p.add_argument("outdir", metavar="OUTDIR", help="folder written by 'planner batch'")


_SUBCOMMANDS.append(_add_summarize)


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        t0 = time.perf_counter()
        # The one import deferred by design (tests/test_structure.py): the command's
        # module and its stack, after parsing; its seconds are start-up (not charged).
        module = import_module(f".commands.{RUNS_IN[args.command]}", __package__)
        startup_s = time.perf_counter() - t0
        return int(getattr(module, f"cmd_{args.command}")(args, startup_s=startup_s) or 0)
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
