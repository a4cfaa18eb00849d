"""Scenario families for studies and benchmarks.

Each family draws robots of one radius in a square workspace, then random
disk obstacles clear of every start and goal:

``disk``
    Uniform starts; displacements z_i uniform in a disk.
``circle``
    The worst case eta = n: starts on a half circle, each goal diametrically
    opposite, so every z_i has the same length and a different direction and
    all 2n points +-z_i are hull vertices.
``clusters``
    A few groups of robots that start near one point and end near another.

Every scenario is validated by :func:`planner.problem.scenario.parse_scenario`
before it is written; placements are resampled a bounded number of times,
then :class:`~planner.errors.InputError` says what to change.

Randomness comes from one :class:`numpy.random.Generator` per scenario,
spawned from the family's seed, so scenario ``i`` depends only on the seed
and ``i`` (not on ``count``).
"""

from __future__ import annotations

import math
import os
import re
from pathlib import Path

import numpy as np
import yaml

from .._enum import Choice
from ..errors import InputError, ScenarioError
from .._atomic import write_text_atomically
from .._files import gc_paused
from .._checks import check_integer, check_real, check_seed
from .maps import load_map
from .parse import parse_scenario
from .scen import MAP_RADIUS, scen_text

__all__ = ["Family", "generate_scenario", "generate_family", "scenario_file_name",
           "generate_map_scenario", "generate_map_family", "scenario_yaml"]


class Family(Choice):
    """The scenario families of :func:`generate_scenario`."""

    DISK = "disk"
    CIRCLE = "circle"
    CLUSTERS = "clusters"


#: Attempts to place one robot (or obstacle) before the scenario is redrawn.
PLACE_TRIES = 500
#: Failed tries after which an obstacle's drawn size halves (dense teams).
OBSTACLE_SHRINK_TRIES = 50
#: Redraws of a whole scenario before giving up.
SCENARIO_TRIES = 20
#: Decimals kept in the files (validated after rounding).
DECIMALS = 6
#: Most scenarios one call writes: file names number them with four digits
#: (NNNN), and all are drawn and validated before the first is written.
MAX_COUNT = 10_000


def _clearance(radius: float) -> float:
    """Gap kept between placed disks: 1% of the smallest arena's side."""
    return 0.01 * max(10.0, 12.0 * radius)


def _side(n: int, radius: float) -> float:
    """Workspace side: 10, growing with n so that the robots' disks cover at
    most pi/64 (~5%) of the arena; robots smaller than half the clearance
    (point robots) count as that big, so that they too find room."""
    return max(10.0, 8.0 * max(radius, 0.5 * _clearance(radius)) * math.sqrt(n) + 4.0 * radius)


class _PlacementFailed(Exception):
    pass


#: Kept robots that are checked one round at a time beyond the k-d tree's
#: (rebuilt when they outnumber this share of it).
_REBUILD_SHARE = 0.25


def _place_robots(sample, n, radius, side, gap, rng):
    """Random sequential placement in rounds, vectorized: every robot not yet
    placed draws a (start, goal) candidate from ``sample(indices, rng)``; a
    candidate is kept when both points lie inside the arena (clearance
    ``gap`` from the walls) and at least 2 radius + gap from every kept
    robot's and from every lower-indexed candidate's of the same round.
    The lowest unplaced robot is always kept when clear of the placed ones,
    so each round makes progress; O(n log n) per round."""
    from scipy.spatial import cKDTree

    reach = 2.0 * radius + gap
    lo, hi = radius + gap, side - radius - gap
    points = np.zeros((2, n, 2))  # starts, goals
    placed = np.zeros(n, bool)
    trees: list = [None, None]   # one per configuration: placed robots at the last rebuild
    in_tree = np.zeros(0, int)
    for _ in range(PLACE_TRIES):
        todo = np.flatnonzero(~placed)
        if not len(todo):
            return points[0], points[1]
        cand = np.stack(sample(todo, rng))  # (2, k, 2)
        ok = np.all((cand >= lo) & (cand <= hi), axis=(0, 2))
        recent = np.setdiff1d(np.flatnonzero(placed), in_tree, assume_unique=True)
        for c in range(2):
            for tree in (trees[c], cKDTree(points[c, recent]) if len(recent) else None):
                if tree is not None and ok.any():
                    d, _ = tree.query(cand[c, ok], distance_upper_bound=reach)
                    ok[np.flatnonzero(ok)[d < reach]] = False
            idx = np.flatnonzero(ok)
            if len(idx) > 1:  # the later of two candidates that meet waits for a later round
                pairs = cKDTree(cand[c, idx]).query_pairs(reach, output_type="ndarray")
                ok[idx[pairs.max(axis=1)]] = False
        kept = todo[ok]
        points[:, kept] = cand[:, ok]
        placed[kept] = True
        if len(np.flatnonzero(placed)) - len(in_tree) > _REBUILD_SHARE * max(len(in_tree), 256):
            in_tree = np.flatnonzero(placed)
            trees = [cKDTree(points[c, in_tree]) for c in range(2)]
    if placed.all():
        return points[0], points[1]
    raise _PlacementFailed(f"robot {int(np.flatnonzero(~placed)[0]) + 1}")


def _place_obstacles(m, starts, goals, radius, side, gap, rng):
    if not m:
        return []
    from scipy.spatial import cKDTree

    robots = cKDTree(np.concatenate([starts, goals]))
    out = []
    for k in range(m):
        for t in range(PLACE_TRIES):
            # 3-8 % of the side; among many robots no such disk is clear, so
            # the size halves every OBSTACLE_SHRINK_TRIES failed tries.
            r = rng.uniform(0.03, 0.08) * side * 0.5 ** (t // OBSTACLE_SHRINK_TRIES)
            c = rng.uniform(r, side - r, size=2)
            if robots.query(c)[0] >= radius + r + gap:
                out.append((c, r))
                break
        else:
            raise _PlacementFailed(f"obstacle {k + 1}")
    return out


def _disk_sampler(n, radius, side, gap, rng):
    reach = 0.3 * side

    def sample(idx, rng):
        k = len(idx)
        s = rng.uniform(radius, side - radius, size=(k, 2))
        rho, phi = reach * np.sqrt(rng.uniform(size=k)), rng.uniform(0, 2 * math.pi, k)
        return s, s - rho[:, None] * np.stack([np.cos(phi), np.sin(phi)], axis=1)

    return sample


def _circle_radius(n, radius, gap) -> float:
    # Jittered angles are at least pi / (2n) apart.
    return max(1.0, (radius + gap) / math.sin(math.pi / (4 * n)) if n > 1 else 1.0)


def _circle_sampler(n, radius, side, gap, rng):
    R = max(0.3 * side, _circle_radius(n, radius, gap))
    centre = rng.uniform(R + radius + gap, side - R - radius - gap, size=2)
    alpha = rng.uniform(0, 2 * math.pi)

    def sample(idx, rng):
        theta = alpha + math.pi * (idx + 0.5 + rng.uniform(-0.25, 0.25, len(idx))) / n
        u = R * np.stack([np.cos(theta), np.sin(theta)], axis=1)
        return centre + u, centre - u

    return sample


def _clusters_sampler(n, radius, side, gap, rng):
    k = int(min(n, rng.integers(2, 5)))
    margin = 0.15 * side
    heads = rng.uniform(margin, side - margin, size=(k, 2))
    tails = rng.uniform(margin, side - margin, size=(k, 2))
    # n / k robots in a blob: at its centre their disks (with half the
    # clearance) cover about 1/8 of the area.
    spread = max(0.04 * side, 2.0 * (radius + 0.5 * gap) * math.sqrt(n / k))

    def sample(idx, rng):
        j = idx % k
        return (heads[j] + rng.normal(0, spread, (len(idx), 2)),
                tails[j] + rng.normal(0, spread, (len(idx), 2)))

    return sample


_SAMPLERS = {Family.DISK: _disk_sampler, Family.CIRCLE: _circle_sampler,
             Family.CLUSTERS: _clusters_sampler}


def _check_count(value, where, minimum, maximum=None):
    return check_integer(value, where, minimum=minimum, maximum=maximum,
                         unit="four-digit file names" if maximum is not None else "")


def _check_radius(value):
    return check_real(value, "radius", minimum=0.0)


def _side_for(family: Family, n: int, radius: float, gap: float) -> float:
    side = _side(n, radius)
    if family is Family.CIRCLE:  # room for the circle, whose radius grows with n
        side = max(side, 2.2 * (_circle_radius(n, radius, gap) + radius + gap))
    return side


def generate_scenario(family, rng: np.random.Generator, *, robots: int = 5, obstacles: int = 0,
                      radius: float = 0.2, name: str = "scenario",
                      description: str = "") -> dict:
    """One valid scenario of ``family`` as a mapping (the YAML content).

    Parameters
    ----------
    family : Family or str
        ``disk``, ``circle`` or ``clusters``.
    rng : numpy.random.Generator
    robots, obstacles : int
        Robot count (>= 1) and random disk obstacles (>= 0).
    radius : float
        Robot radius (>= 0).

    Raises
    ------
    InputError
        If no valid placement was found within the bounded number of tries.

    Examples
    --------
    >>> import numpy as np
    >>> from planner.problem.scenario import parse_scenario
    >>> from planner.control.steps import optimal_steps
    >>> m = generate_scenario("circle", np.random.default_rng(1), robots=6, obstacles=2)
    >>> sc = parse_scenario(m)
    >>> sc.n_robots, len(sc.obstacles), optimal_steps(sc.displacements).eta
    (6, 2, 6)
    """
    family = Family.parse(family, "family")
    n = _check_count(robots, "robots", 1)
    m = _check_count(obstacles, "obstacles", 0)
    radius = _check_radius(radius)
    if not isinstance(rng, np.random.Generator):
        raise InputError(f"rng: expected a numpy.random.Generator, got {type(rng).__name__}")
    gap = _clearance(radius)
    side = _side_for(family, n, radius, gap)
    failure = ""
    for _ in range(SCENARIO_TRIES):
        try:
            sample = _SAMPLERS[family](n, radius, side, gap, rng)
            starts, goals = _place_robots(sample, n, radius, side, gap, rng)
            obs = _place_obstacles(m, starts, goals, radius, side, gap, rng)
        except _PlacementFailed as exc:
            failure = str(exc)
            continue
        mapping = {
            "name": name,
            "description": description or f"generated {family.value} scenario",
            "workspace": [0.0, 0.0, side, side],
            "robots": _robot_rows(starts, goals, radius),
            "obstacles": [{"center": _pt(c), "radius": round(float(r), DECIMALS)} for c, r in obs],
        }
        try:
            parse_scenario(mapping)
        except ScenarioError as exc:  # rounding pushed something into contact
            failure = str(exc)
            continue
        return mapping
    raise InputError(f"{family.value}: could not place {n} robots of radius {radius} and {m} "
                     f"obstacles in {SCENARIO_TRIES} tries (last failure: {failure}); "
                     "use fewer robots or obstacles, or a smaller radius")


def _pt(p) -> list[float]:
    return [round(float(p[0]), DECIMALS), round(float(p[1]), DECIMALS)]


def _robot_rows(starts, goals, radius) -> list[dict]:
    """The ``robots`` list, coordinates rounded to DECIMALS (vectorized)."""
    a = np.round(np.asarray(starts, dtype=float), DECIMALS).tolist()
    b = np.round(np.asarray(goals, dtype=float), DECIMALS).tolist()
    return [{"name": f"r{i + 1}", "start": s, "goal": g, "radius": radius}
            for i, (s, g) in enumerate(zip(a, b))]


def scenario_file_name(family, index: int) -> str:
    """``<family>-<index, 4 digits>.yaml``."""
    family = family.value if isinstance(family, Family) else str(family)
    return f"{family}-{index:04d}.yaml"


def generate_family(family, count: int, seed: int, outdir, *, robots: int = 5,
                    obstacles: int = 0, radius: float = 0.2) -> list[Path]:
    """Write ``count`` scenarios of ``family`` into ``outdir`` (created if
    missing), each file atomically; return their paths.

    Examples
    --------
    >>> import tempfile
    >>> from planner.problem.scenario import load_scenario
    >>> paths = generate_family("disk", 3, seed=7, outdir=tempfile.mkdtemp(), obstacles=4)
    >>> [p.name for p in paths]
    ['disk-0000.yaml', 'disk-0001.yaml', 'disk-0002.yaml']
    >>> load_scenario(paths[0]).n_robots
    5
    """
    family = Family.parse(family, "family")
    count = _check_count(count, "count", 1, MAX_COUNT)
    seed = check_seed(seed, "seed")
    outdir = Path(os.fspath(outdir))
    if outdir.exists() and not outdir.is_dir():
        raise InputError(f"{outdir}: exists and is not a folder")
    rngs = np.random.default_rng(seed).spawn(count)
    mappings = []
    for i, rng in enumerate(rngs):
        fname = scenario_file_name(family, i)
        desc = (f"planner generate {family.value} --seed {seed} --robots {robots} "
                f"--obstacles {obstacles} --radius {radius}: scenario {i}")
        with gc_paused():  # n robots' dicts and lists: the collector's passes find nothing
            mappings.append((fname, generate_scenario(family, rng, robots=robots,
                                                      obstacles=obstacles, radius=radius,
                                                      name=Path(fname).stem, description=desc)))
    return _write_scenarios(outdir, mappings)



# ---------------------------------------------------------------------------
# Instances on a grid map (the multi-agent path-finding benchmark's setting).


def generate_map_scenario(grid, rng: np.random.Generator, *, robots: int = 5,
                          radius: float = MAP_RADIUS, local: int | None = None) -> list[dict]:
    """Robots at distinct free cell centres of ``grid`` (a
    :class:`planner.problem.maps.GridMap`), each goal in its start's 4-connected
    free region (so a path exists), within ``local`` cells (Chebyshev) when
    given. Returns the ``robots`` list of a scenario mapping.

    Examples
    --------
    >>> import numpy as np
    >>> from planner.problem.maps import GridMap
    >>> g = GridMap(np.zeros((4, 4), bool))
    >>> rs = generate_map_scenario(g, np.random.default_rng(0), robots=3, local=1)
    >>> len(rs), all(max(abs(a - b) for a, b in zip(r["start"], r["goal"])) <= 1 for r in rs)
    (3, True)
    """
    from scipy import ndimage

    n = _check_count(robots, "robots", 1)
    radius = _check_radius(radius)
    if local is not None:
        local = _check_count(local, "local", 1)
    free = grid.free_cells()
    if len(free) < n:
        raise InputError(f"robots: the map has {len(free)} free cells, fewer than {n} robots")
    if 2 * radius > grid.cell:
        raise InputError(f"radius: robots of radius {radius} do not fit on neighbouring cells "
                         f"of side {grid.cell}")
    labels, _ = ndimage.label(~grid.blocked)
    comp = labels[free[:, 0], free[:, 1]]
    for _ in range(SCENARIO_TRIES):
        starts = rng.choice(len(free), size=n, replace=False)
        taken = np.zeros(len(free), bool)
        goals = []
        for s in starts:
            ok = (comp == comp[s]) & ~taken
            ok[s] = False
            if local is not None:
                ok &= np.abs(free - free[s]).max(axis=1) <= local
            choices = np.flatnonzero(ok)
            if not len(choices):
                break
            g = int(rng.choice(choices))
            taken[g] = True
            goals.append(g)
        else:
            S, G = grid.centre(*free[starts].T), grid.centre(*free[np.array(goals)].T)
            return _robot_rows(S, G, radius)
    raise InputError(f"robots: could not give {n} robots distinct goals in their regions of the "
                     f"map in {SCENARIO_TRIES} tries; use fewer robots or a larger --local")


def generate_map_family(map_file, count: int, seed: int, outdir, *, robots: int = 5,
                        radius: float = MAP_RADIUS, local: int | None = None) -> list[Path]:
    """Write ``count`` instances on the map ``map_file`` into ``outdir`` as
    ``<map stem>-NNNN.yaml``, each naming the map by a path relative to
    ``outdir`` (see :func:`generate_map_scenario`)."""
    count = _check_count(count, "count", 1, MAX_COUNT)
    seed = check_seed(seed, "seed")
    map_file = Path(os.fspath(map_file))
    grid = load_map(map_file)
    outdir = Path(os.fspath(outdir))
    if outdir.exists() and not outdir.is_dir():
        raise InputError(f"{outdir}: exists and is not a folder")
    rel = os.path.relpath(map_file.resolve(), outdir.resolve())
    rngs = np.random.default_rng(seed).spawn(count)
    mappings = []
    for i, rng in enumerate(rngs):
        stem = f"{map_file.stem}-{i:04d}"
        mapping = {"name": stem,
                   "description": (f"planner generate map {map_file.name} --seed {seed} --robots "
                                   f"{robots} --radius {radius}"
                                   + (f" --local {local}" if local else "") + f": scenario {i}"),
                   "map": rel,
                   "robots": generate_map_scenario(grid, rng, robots=robots, radius=radius,
                                                   local=local)}
        parse_scenario({**mapping, "map": str(map_file.resolve())})  # outdir may not exist yet
        mappings.append((stem + ".yaml", mapping))
    return _write_scenarios(outdir, mappings)


def _write_scenarios(outdir: Path, mappings) -> list[Path]:
    """Write (file name, mapping) pairs as YAML into ``outdir``, each atomically."""
    try:
        outdir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # a file where a folder on the way should be, no permission, ...
        raise InputError(f"{outdir}: cannot create the folder ({exc.strerror or exc})") from None
    paths = []
    for fname, mapping in mappings:
        write_text_atomically(outdir / fname, scenario_yaml(mapping))
        paths.append(outdir / fname)
    return paths


def scenario_yaml(mapping: dict) -> str:
    """A scenario mapping as YAML text, keys in their order, one line per
    robot (``- {name: r1, start: [x, y], goal: [x, y], radius: r}``, the
    form :func:`planner.problem.scenario.load_scenario` reads fastest); the
    other keys as :func:`yaml.safe_dump` writes them. Linear time: PyYAML's
    emitter takes about 75 us per robot, this about 2 us.

    Examples
    --------
    >>> m = {"name": "two", "robots": [{"name": "r1", "start": [0.0, 1e-07], "goal": [1.5, 2.0]}]}
    >>> print(scenario_yaml(m), end="")
    name: two
    robots:
    - {name: r1, start: [0.0, 1.0e-07], goal: [1.5, 2.0]}
    >>> yaml.safe_load(scenario_yaml(m)) == m
    True
    """
    robots = mapping.get("robots")
    if not (isinstance(robots, list) and robots and all(map(_flat_robot, robots))):
        return yaml.safe_dump(mapping, sort_keys=False, default_flow_style=None, width=100)
    rest = {**mapping, "robots": _PLACEHOLDER}
    # Block style at the top level: with only scalars left PyYAML would write
    # one flow mapping, and then False gives the same lines as None would.
    flow = None if any(isinstance(v, (list, dict)) for v in rest.values()) else False
    text = "\n" + yaml.safe_dump(rest, sort_keys=False, default_flow_style=flow, width=100)
    lines = "".join("- {" + ", ".join(f"{k}: {_flow(v)}" for k, v in r.items()) + "}\n"
                    for r in robots)
    head, _, tail = text.partition("\nrobots: " + _PLACEHOLDER + "\n")
    return head[1:] + ("\n" if head else "") + "robots:\n" + lines + tail


#: Stands for the robots block while PyYAML writes the rest (a plain scalar
#: that no scenario value contains: a top-level value is written on the key's line).
_PLACEHOLDER = "robots_block_placeholder_8c1f"


_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_-]*\Z")
#: Plain words YAML 1.1 reads as booleans or null, not as strings.
_YAML11_WORDS = frozenset({"yes", "no", "true", "false", "on", "off", "null"})


def _flat_robot(robot) -> bool:
    """A robot whose flow line :func:`_flow` writes exactly: a plain name, numbers and points."""
    return isinstance(robot, dict) and all(
        isinstance(k, str) and _NAME.match(k) and k.lower() not in _YAML11_WORDS and (
            (isinstance(v, str) and _NAME.match(v) and v.lower() not in _YAML11_WORDS)
            or _real(v) or (isinstance(v, list) and len(v) == 2 and all(map(_real, v))))
        for k, v in robot.items())


def _real(v) -> bool:
    return type(v) in (int, float) and math.isfinite(v)


def _flow(v) -> str:
    if isinstance(v, list):
        return "[" + ", ".join(map(_flow, v)) + "]"
    if isinstance(v, float):  # as PyYAML writes floats: 1e-07 -> 1.0e-07 (YAML 1.1 wants the dot)
        text = repr(v).lower()
        return text.replace("e", ".0e", 1) if "." not in text and "e" in text else text
    return str(v)


# ---------------------------------------------------------------------------
# Benchmark-style random scen files (planner.problem.scen).


#: Most agents :func:`generate_scen` writes (the benchmark's files have up to 1000).
MAX_AGENTS = 10_000


def grid_distances(blocked: np.ndarray, sources, targets) -> np.ndarray:
    """(k,) the 4-connected breadth-first distance (cells) from each cell of
    ``sources`` to the same row of ``targets`` (both (k, 2) as (row, col))
    through free cells of ``blocked``; inf where none leads there.

    Examples
    --------
    >>> b = np.array([[False, True, False], [False, False, False]])
    >>> grid_distances(b, [[0, 0], [0, 0]], [[0, 2], [0, 0]]).tolist()
    [4.0, 0.0]
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    h, w = blocked.shape
    index = np.full(blocked.shape, -1)
    free = ~blocked
    index[free] = np.arange(int(free.sum()))
    right = free[:, :-1] & free[:, 1:]
    down = free[:-1, :] & free[1:, :]
    a = np.concatenate([index[:, :-1][right], index[:-1, :][down]])
    b = np.concatenate([index[:, 1:][right], index[1:, :][down]])
    graph = coo_matrix((np.ones(len(a)), (a, b)), shape=(int(free.sum()),) * 2).tocsr()
    s, t = np.asarray(sources, int).reshape(-1, 2), np.asarray(targets, int).reshape(-1, 2)
    src, dst = index[s[:, 0], s[:, 1]], index[t[:, 0], t[:, 1]]
    out = np.empty(len(src))
    for k in range(0, len(src), 32):  # 32 rows of distances at a time: memory stays small
        d = dijkstra(graph, directed=False, unweighted=True, indices=src[k:k + 32])
        out[k:k + 32] = d[np.arange(len(d)), dst[k:k + 32]]
    return out


def generate_scen(grid, rng: np.random.Generator, agents: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Random agents on ``grid`` (a :class:`planner.problem.maps.GridMap`)
    as the benchmark's "random" scens have them: distinct free start cells,
    distinct free goal cells, each goal in its start's 4-connected region
    and not the start, at any distance. Returns starts and goals (k, 2) as
    (x, y) = (column, row), and the 4-connected breadth-first distance of
    each (the optimal length on a 4-connected grid).

    Examples
    --------
    >>> from planner.problem.maps import GridMap
    >>> s, g, d = generate_scen(GridMap(np.zeros((3, 3), bool)), np.random.default_rng(0), 4)
    >>> len({tuple(p) for p in s}), bool((d == np.abs(s - g).sum(axis=1)).all())
    (4, True)
    """
    from scipy import ndimage

    n = check_integer(agents, "agents", minimum=1, maximum=MAX_AGENTS)
    labels, _ = ndimage.label(~grid.blocked)
    free = grid.free_cells()
    comp = labels[free[:, 0], free[:, 1]]
    sizes = np.bincount(comp)
    order = rng.permutation(len(free))
    order = order[sizes[comp[order]] >= 2]  # a lone free cell has no goal but itself
    if n > len(order):
        raise InputError(f"agents: the map has {len(order)} free cells with a neighbour in their region, "
                         f"fewer than {n} agents")
    taken = np.zeros(len(free), bool)
    starts: list[int] = []
    goals: list[int] = []
    for s in order.tolist():
        if len(starts) == n:
            break
        ok = (comp == comp[s]) & ~taken
        ok[s] = False
        choices = np.flatnonzero(ok)
        if not len(choices):
            continue
        g = int(choices[rng.integers(len(choices))])
        taken[g] = True
        starts.append(s)
        goals.append(g)
    if len(starts) < n:
        raise InputError(f"agents: the map has room for {len(starts)} agents with distinct starts and goals "
                         f"in their regions, fewer than {n}")
    s_cells, g_cells = free[starts], free[goals]
    lengths = grid_distances(grid.blocked, s_cells, g_cells)
    return s_cells[:, ::-1].copy(), g_cells[:, ::-1].copy(), lengths


def write_scen_file(map_file, output, agents: int, seed: int) -> Path:
    """Write a random scen file of ``agents`` agents on the map ``map_file``
    (:func:`generate_scen`, seeded by ``seed``) to ``output``, atomically."""
    seed = check_seed(seed, "seed")
    map_file = Path(os.fspath(map_file))
    grid = load_map(map_file)
    starts, goals, lengths = generate_scen(grid, np.random.default_rng(seed), agents)
    output = Path(os.fspath(output))
    write_text_atomically(output, scen_text(map_file.name, grid.shape, starts, goals, lengths))
    return output
