"""``planner generate``: a family of random, valid scenario files, or a
benchmark-style random scen file on a map."""

from __future__ import annotations

from ..errors import InputError
from ..problem.generate import MAP_RADIUS, generate_family, generate_map_family, write_scen_file
from . import EXIT_OK
from ._paths import as_flags, check_distinct, check_writable

__all__ = ["cmd_generate"]

def cmd_generate(args, startup_s: float = 0.0) -> int:
    with as_flags({"count": "--count", "seed": "--seed", "agents": "--agents"}):
        if args.family == "scen":
            return _generate_scen(args)
        if args.agents is not None:
            raise InputError("--agents: for the scen family only (the others take --robots)")
        if args.count is None:
            raise InputError(f"--count: required for the {args.family} family")
        args.robots = 5 if args.robots is None else args.robots
        return _generate(args)


def _generate_scen(args) -> int:
    if args.map_file is None:
        raise InputError("map: give the map file, e.g. 'planner generate scen FILE.map -o FILE.scen'")
    if args.agents is None:
        raise InputError("--agents: required for the scen family (how many agent lines)")
    for flag, value in (("--count", args.count), ("--robots", args.robots), ("--radius", args.radius),
                        ("--local", args.local), ("--obstacles", args.obstacles or None)):
        if value is not None:
            raise InputError(f"{flag}: not used by the scen family (one file of --agents agents; the "
                             f"radius is the scenario's)")
    check_writable(args.output, "-o")
    check_distinct({"map file": args.map_file}, {"-o": args.output})
    path = write_scen_file(args.map_file, args.output, args.agents, args.seed)
    print(f"scen {args.map_file}: {args.agents} agents -> {path}")
    return EXIT_OK


def _generate(args) -> int:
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
