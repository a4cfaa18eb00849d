"""``planner generate``: a family of random, valid scenario files."""

from __future__ import annotations

from ..errors import InputError
from ..problem.generate import MAP_RADIUS, generate_family, generate_map_family
from . import EXIT_OK
from ._paths import as_flags

__all__ = ["cmd_generate"]

def cmd_generate(args, startup_s: float = 0.0) -> int:
    with as_flags({"count": "--count", "seed": "--seed"}):
        return _generate(args)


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
