"""The roadmap on grid maps: exact where it matters (every one-cell corridor
kept, lazily built so map size is no limit), and no "cannot reach" claim
without a complete search. Invariants checked against an independent
flood fill of the free cells (scipy.ndimage.label)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy import ndimage

from planner import Scenario, Workspace, certify
from planner.fallback.lattice import rasterize
from planner.fallback.prioritized import plan_one_at_a_time
from planner.fallback.roadmap import Roadmap
from planner.problem.maps import GridMap, load_map

MAPS = Path("/work/shared/maps")
LARGE_MAPS = ["Paris_1_256.map", "ost003d.map"]
RADIUS = 0.3


def one_robot(grid: GridMap, a, b, radius=RADIUS) -> Scenario:
    return Scenario.from_arrays([grid.centre(*a)], [grid.centre(*b)], radius,
                                obstacles=grid.obstacles, workspace=grid.workspace)


def component_pairs(grid: GridMap, rng, k: int):
    """k (start cell, goal cell) pairs: distinct free cells of one 4-connected region."""
    labels, _ = ndimage.label(~grid.blocked)
    free = grid.free_cells()
    out = []
    while len(out) < k:
        s = free[rng.integers(len(free))]
        same = free[labels[free[:, 0], free[:, 1]] == labels[s[0], s[1]]]
        if len(same) < 2:
            continue
        g = same[rng.integers(len(same))]
        if not np.array_equal(g, s):
            out.append((tuple(s), tuple(g)))
    return out


@given(st.integers(1, 12), st.integers(1, 12), st.floats(0.0, 0.7), st.integers(0, 2**31))
@settings(max_examples=40, deadline=None)
def test_the_raster_of_the_map_polygons_is_the_map(h, w, density, seed):
    blocked = np.random.default_rng(seed).random((h, w)) < density
    grid = GridMap(blocked)
    polys = [o.vertices for o in grid.obstacles]
    raster = rasterize(polys, np.zeros(2), 1.0, (w, h))  # raster[i, j]: x = i, y = j (up)
    np.testing.assert_array_equal(raster, blocked[::-1].T)


@pytest.mark.parametrize("name", LARGE_MAPS)
def test_one_robot_between_far_free_cells_of_a_large_map_is_certified(name):
    # Pairs anywhere in one region (not only near): the exact lattice keeps
    # every one-cell corridor and is built only where the search looks.
    grid = load_map(MAPS / name)
    for a, b in component_pairs(grid, np.random.default_rng(25), 3):
        sc = one_robot(grid, a, b)
        rm = Roadmap(sc)
        res = plan_one_at_a_time(sc, deadline=time.perf_counter() + 120, roadmap=rm)
        assert res.found, (a, b, res.message)
        assert certify(sc, res.controls(1)).ok


def test_the_lattice_is_built_only_where_the_search_looks():
    # A 2000 x 2000 map (4e6 cells) with a short wall between start and goal.
    blocked = np.zeros((2000, 2000), bool)
    blocked[990:1010, 1000] = True
    grid = GridMap(blocked)
    sc = one_robot(grid, (1000, 995), (1000, 1005))
    rm = Roadmap(sc)
    path = rm.shortest_path(0)
    assert path is not None and certify(sc, plan_one_at_a_time(sc, deadline=time.perf_counter() + 60,
                                                                roadmap=rm).controls(1)).ok
    lat = rm.lattice(RADIUS)
    assert lat.tiles <= 9 and lat.tx == 2000 // 32 + 1


def random_blocked(seed, h=9, w=11, density=0.35):
    return np.random.default_rng(seed).random((h, w)) < density


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31))
def test_a_path_is_found_exactly_when_the_free_cells_join_start_and_goal(seed):
    # For a radius below half a cell the 4-connected free cells are the free
    # space: a path exists iff start and goal share a region, and every
    # failure is a proved "cannot reach".
    blocked = random_blocked(seed)
    grid = GridMap(blocked)
    free = grid.free_cells()
    if len(free) < 2:
        return
    labels, _ = ndimage.label(~blocked)
    rng = np.random.default_rng(seed)
    for _ in range(4):
        a, b = free[rng.choice(len(free), 2, replace=False)]
        sc = one_robot(grid, a, b)
        rm = Roadmap(sc)
        path = rm.shortest_path(0)
        joined = labels[a[0], a[1]] == labels[b[0], b[1]]
        assert (path is not None) == joined
        if path is None:
            assert rm.unreachable(0)[0]


def assert_no_false_cannot_reach(sc: Scenario, blocked, message: str):
    """A "cannot reach its goal even alone" claim against an independent
    complete test: the free cells' regions on a grid map, radius < half a cell."""
    if "cannot reach its goal even alone" not in message:
        return
    k = int(message.split("robots[")[1].split("]")[0])
    labels, _ = ndimage.label(~blocked)
    h = blocked.shape[0]
    cells = [(h - 1 - int(np.floor(p[1])), int(np.floor(p[0]))) for p in (sc.starts[k], sc.goals[k])]
    assert labels[cells[0]] != labels[cells[1]], message


def test_every_cannot_reach_message_is_true():
    # Scenes with several robots on small random maps, some with goals in
    # other regions: each message that claims "cannot reach" is checked.
    claims = 0
    for seed in range(30):
        blocked = random_blocked(seed, 8, 8, 0.3)
        grid = GridMap(blocked)
        free = grid.free_cells()
        rng = np.random.default_rng(seed)
        pick = free[rng.choice(len(free), 6, replace=False)]
        sc = Scenario.from_arrays(grid.centre(pick[:3, 0], pick[:3, 1]), grid.centre(pick[3:, 0], pick[3:, 1]),
                                  RADIUS, obstacles=grid.obstacles, workspace=grid.workspace)
        res = plan_one_at_a_time(sc, deadline=time.perf_counter() + 60)
        if "cannot reach" in res.message:
            claims += 1
            assert_no_false_cannot_reach(sc, blocked, res.message)
    assert claims >= 3  # the check ran


def test_a_wider_robot_is_never_said_unreachable_without_a_proof():
    # Radius 0.7 in a corridor two cells wide: no cell centre is clear, the
    # middle line is; the finer lattice finds it (the first one could not).
    blocked = np.zeros((4, 12), bool)
    blocked[0, :] = blocked[3, :] = True
    grid = GridMap(blocked)
    sc = Scenario.from_arrays([[1.0, 2.0]], [[11.0, 2.0]], 0.7, workspace=grid.workspace,
                              obstacles=[*grid.obstacles, *_posts()])
    rm = Roadmap(sc)
    path = rm.shortest_path(0)
    assert path is not None
    assert certify(sc, plan_one_at_a_time(sc, deadline=time.perf_counter() + 60, roadmap=rm).controls(1)).ok


def _posts():
    from planner import DiskObstacle

    return [DiskObstacle([6.0, 1.2], 0.2)]  # off the middle line: y in [2.1, 2.3] passes


def test_only_lattices_within_the_size_limit_are_refined(monkeypatch):
    """Level 0 is always allowed; finer levels while they have at most
    MAX_LATTICE nodes, and once one is too large every finer one is too."""
    import planner.fallback.roadmap as roadmap_module

    sc = Scenario.from_arrays([[1.0, 1.0]], [[9.0, 9.0]], 0.3, workspace=Workspace(0, 0, 10, 10))
    rm = Roadmap(sc)
    nodes = [rm.lattice(0.3, level).nx * rm.lattice(0.3, level).ny for level in range(3)]
    assert nodes[0] < nodes[1] < nodes[2]
    monkeypatch.setattr(roadmap_module, "MAX_LATTICE", nodes[1])
    assert [rm.refinable(level) for level in range(5)] == [True, True, False, False, False]
    monkeypatch.setattr(roadmap_module, "MAX_LATTICE", 0)
    assert rm.refinable(0) and not rm.refinable(1)


def test_scenes_without_a_map_refine_the_lattice_for_a_narrow_gap():
    # A wall with a gap a little wider than the robot, off the first lattice.
    from planner import PolygonObstacle

    gap_lo, gap_hi = 5.013, 5.013 + 0.68
    wall = [PolygonObstacle([[4.9, 0], [5.1, 0], [5.1, gap_lo], [4.9, gap_lo]]),
            PolygonObstacle([[4.9, gap_hi], [5.1, gap_hi], [5.1, 10], [4.9, 10]])]
    sc = Scenario.from_arrays([[1.0, 1.0]], [[9.0, 9.0]], 0.3, workspace=Workspace(0, 0, 10, 10),
                              obstacles=wall)
    rm = Roadmap(sc)
    path = rm.shortest_path(0)
    assert path is not None
    assert certify(sc, plan_one_at_a_time(sc, deadline=time.perf_counter() + 60, roadmap=rm).controls(1)).ok
    closed = Scenario.from_arrays([[1.0, 1.0]], [[9.0, 9.0]], 0.35, workspace=Workspace(0, 0, 10, 10),
                                  obstacles=wall)
    rm = Roadmap(closed)
    assert rm.shortest_path(0) is None
    assert rm.unreachable(0)[0]  # the grown obstacles close the gap: proved


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31))
def test_the_raster_segment_test_is_the_exact_distance_to_the_blocked_cells(seed):
    import shapely

    from planner.fallback.lattice import Raster

    rng = np.random.default_rng(seed)
    blocked = rng.random((7, 6)) < 0.3
    lo = np.array([-2.0, 3.0])
    raster = Raster(blocked, lo, 0.5)
    cells = shapely.union_all([shapely.box(*(lo + 0.5 * np.array([i, j])), *(lo + 0.5 * np.array([i + 1, j + 1])))
                               for i, j in np.argwhere(blocked)] or [shapely.Point(100, 100)])
    a = lo + rng.uniform(-0.5, 4.0, (40, 2))
    b = a + rng.normal(0, 1.0, (40, 2))
    reach = rng.uniform(0.01, 0.4)
    want = shapely.distance(shapely.linestrings(np.stack([a, b], axis=1)), cells) >= reach
    np.testing.assert_array_equal(raster.segments_clear(a, b, reach), want)
