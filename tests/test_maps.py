"""Grid maps and occupancy images -> polygon obstacles, scenario keys, map
instances; bad map files through the real CLI."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import shapely
from hypothesis import given, settings, strategies as st
from shapely.geometry import Polygon, box

from planner import ScenarioError, load_scenario
from planner.problem.maps import GridMap, grid_polygons, load_map, movingai_text, read_grid

from forked_cli import run_planner

MAPS = Path("/work/shared/maps")
SHIPPED_MAPS = Path(__file__).resolve().parent.parent / "scenarios" / "maps"


def cli(*args, cwd=None):
    return run_planner(args, cwd=cwd)


def assert_cover_exactly(blocked, cell=1.0, origin=(0.0, 0.0)):
    polys = [Polygon(o.vertices) for o in grid_polygons(blocked, cell, origin)]
    h, w = blocked.shape
    for p in polys:  # simple: valid, no holes, no repeated vertex
        assert p.is_valid and not p.interiors
        assert len(np.unique(np.asarray(p.exterior.coords)[:-1], axis=0)) == len(p.exterior.coords) - 1
    union = shapely.union_all(polys) if polys else Polygon()
    assert union.area == pytest.approx(blocked.sum() * cell * cell)
    assert sum(p.area for p in polys) == pytest.approx(union.area)  # overlap only along edges
    g = GridMap(blocked, cell, origin)
    rows, cols = np.indices(blocked.shape)
    centres = g.centre(rows.ravel(), cols.ravel())
    inside = shapely.contains_xy(union, centres[:, 0], centres[:, 1]) if polys else np.zeros(h * w, bool)
    assert np.array_equal(inside, blocked.ravel())
    if polys:
        ws = g.workspace
        assert union.within(box(ws.xmin, ws.ymin, ws.xmax, ws.ymax))


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 9), st.integers(1, 9), st.floats(0.0, 0.8), st.integers(0, 2**31))
def test_polygons_cover_exactly_the_blocked_cells(h, w, density, seed):
    blocked = np.random.default_rng(seed).random((h, w)) < density
    assert_cover_exactly(blocked, cell=0.25, origin=(-3.0, 7.5))


def test_enclosed_free_cells_are_cut_out_and_row_zero_is_on_top():
    ring = np.ones((5, 7), bool)
    ring[1:4, 1:3] = False  # a room inside a wall: a polygon with a hole, cut into simple pieces
    ring[2, 5] = False      # and a one-cell hole
    assert_cover_exactly(ring)
    top = np.zeros((3, 2), bool)
    top[0, 1] = True
    (only,) = grid_polygons(top)
    assert only.vertices.min(axis=0).tolist() == [1.0, 2.0]


def test_benchmark_maps_merge_into_few_polygons():
    for name in ("random-32-32-10", "tunnel", "corners", "empty-32-32"):
        g = load_map(MAPS / f"{name}.map")
        assert_cover_exactly(g.blocked)
        assert len(g.obstacles) <= g.blocked.sum()
    tunnel = read_grid(MAPS / "tunnel.map")  # no 'type' line: still a MovingAI map
    assert tunnel.shape == (6, 4) and not tunnel[1].any() and tunnel[0].tolist() == [False, True, True, True]


def test_occupancy_image_dark_is_blocked(tmp_path):
    from PIL import Image

    pix = np.full((3, 4), 255, np.uint8)
    pix[0, 3] = 0
    pix[2, 0] = 100
    Image.fromarray(pix, "L").save(tmp_path / "lab.png")
    g = load_map(tmp_path / "lab.png", cell=0.05)
    assert np.array_equal(g.blocked, pix < 128)
    assert g.workspace.bounds == pytest.approx((0.0, 0.0, 0.2, 0.15))
    rgba = np.zeros((2, 2, 4), np.uint8)
    rgba[..., 3] = 255
    rgba[1, 0, 3] = 10
    Image.fromarray(rgba, "RGBA").save(tmp_path / "alpha.png")
    with pytest.raises(ScenarioError, match=r"pixel \(x=0, y=1\): transparent"):
        read_grid(tmp_path / "alpha.png")


@pytest.mark.parametrize("text, where", [
    ("type octile\nheight 2\nwidth 3\nmap\n...\n.?.\n", "line 6, column 2: unknown cell '?'"),
    ("type octile\nheight 2\nwidth 3\nmap\n...\n..\n", "line 6: expected 3 cells, got 2"),
    ("type octile\nheight 3\nwidth 3\nmap\n...\n...\n", "line 7: expected row 2 of 3"),
    ("type octile\nheight two\nwidth 3\nmap\n", "line 2: expected 'height N'"),
    ("type octile\nheight 1\nwidth 1\nmap\n.\n@\n", "line 6: text after the 1 map rows"),
    ("type octile\nwidth 1\nmap\n.\n", "header has no 'height' line"),
    ("\x89PNG not really", "not a MovingAI .map file nor an image"),
])
def test_bad_map_files_exit_2_naming_the_line(tmp_path, text, where):
    (tmp_path / "maps").mkdir()
    (tmp_path / "maps" / "bad.map").write_bytes(text.encode())
    (tmp_path / "s.yaml").write_text("map: maps/bad.map\nrobots:\n  - {start: [0.5, 0.5], goal: [0.5, 0.5]}\n")
    if "?" not in text:  # the rest through the library, to keep the suite fast
        with pytest.raises(ScenarioError, match="^map: .*bad.map: ") as err:
            load_scenario(tmp_path / "s.yaml")
        assert where in str(err.value)
        return
    res = cli("plan", tmp_path / "s.yaml", "-o", tmp_path / "p.json")
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("planner: error: map: ") and where in lines[0], res.stderr
    assert not (tmp_path / "p.json").exists()


def test_scenario_map_keys(tmp_path, write_yaml):
    (tmp_path / "m").mkdir()
    shutil.copy(MAPS / "corners.map", tmp_path / "m" / "corners.map")
    path = write_yaml("""
        map: m/corners.map
        cell: 2
        origin: [10, -4]
        robots:
          - {start: [11, 4], goal: [19, -3], radius: 0.6}
        obstacles:
          - {center: [14, 1], radius: 0.2}
        """)
    sc = load_scenario(path)
    assert sc.workspace.bounds == (10.0, -4.0, 20.0, 6.0)
    assert len(sc.disk_obstacles) == 1
    area = sum(Polygon(o.vertices).area for o in sc.polygon_obstacles)
    assert area == pytest.approx(4 * read_grid(MAPS / "corners.map").sum())
    for text, field in [("map: m/corners.map\nworkspace: [0, 0, 1, 1]\n", "workspace"),
                        ("cell: 2\n", "cell"),
                        ("map: m/corners.map\ncell: 0\n", "cell"),
                        ("map: m/missing.map\n", "map")]:
        bad = write_yaml(text + "robots:\n  - {start: [0.5, 4.5], goal: [0.5, 4.5]}\n", "bad.yaml")
        with pytest.raises(ScenarioError) as err:
            load_scenario(bad)
        assert err.value.field == field
    inside = write_yaml("map: m/corners.map\nrobots:\n  - {start: [2.5, 4.5], goal: [0.5, 4.5]}\n", "in.yaml")
    with pytest.raises(ScenarioError, match="obstacles"):  # (2.5, 4.5) is a blocked cell
        load_scenario(inside)


@pytest.mark.slow
def test_generate_map_instances_through_the_cli(tmp_path):
    out = tmp_path / "inst"
    res = cli("generate", "map", MAPS / "random-32-32-10.map", "--robots", 6, "--count", 3,
              "--seed", 4, "--local", 2, "-o", out)
    assert res.returncode == 0, res.stderr
    paths = sorted(out.glob("*.yaml"))
    assert [p.name for p in paths] == [f"random-32-32-10-{i:04d}.yaml" for i in range(3)]
    grid = read_grid(MAPS / "random-32-32-10.map")
    for p in paths:
        sc = load_scenario(p)  # the map path is relative to the scenario file
        assert sc.n_robots == 6 and set(sc.radii) == {0.3}
        for pts in (sc.starts, sc.goals):
            col, row = np.floor(pts[:, 0]).astype(int), 31 - np.floor(pts[:, 1]).astype(int)
            assert not grid[row, col].any()
            assert np.allclose(pts % 1.0, 0.5) and len(np.unique(pts, axis=0)) == 6
        assert np.abs(sc.starts - sc.goals).max() <= 2
    again = cli("generate", "map", MAPS / "random-32-32-10.map", "--robots", 6, "--count", 3,
                "--seed", 4, "--local", 2, "-o", tmp_path / "again")
    assert again.returncode == 0
    assert (tmp_path / "again" / paths[0].name).read_text() == paths[0].read_text()
    res = cli("generate", "map", "--robots", 2, "--count", 1, "--seed", 0, "-o", tmp_path / "x")
    assert res.returncode == 2 and "map" in res.stderr


@pytest.mark.slow
def test_a_map_of_isolated_cells_reads_as_one_rectangle_each_and_checks_robots_by_index(tmp_path):
    # 200 x 200 isolated blocked cells (40 000 obstacles): the sweep makes one
    # rectangle each, and the start / goal check still names the first
    # obstacle a robot overlaps, in obstacle order.
    n = 400
    blocked = np.zeros((n, n), bool)
    blocked[1::2, 1::2] = True
    text = movingai_text(blocked)
    (tmp_path / "iso.map").write_text(text)
    (tmp_path / "ok.yaml").write_text("map: iso.map\nrobots:\n  - {start: [0.5, 0.5], goal: [30.5, 20.5], "
                                      "radius: 0.3}\n")
    sc = load_scenario(tmp_path / "ok.yaml")
    assert len(sc.obstacles) == blocked.sum()
    assert all(len(o.vertices) == 4 for o in sc.obstacles)
    # (1.7, 398.5) overlaps the cell x in [1, 2], y in [398, 399] (row 1, column 1)
    (tmp_path / "bad.yaml").write_text("map: iso.map\nrobots:\n  - {start: [0.5, 0.5], goal: [30.5, 20.5]}\n"
                                       "  - {start: [2.5, 398.5], goal: [1.7, 398.5], radius: 0.3}\n")
    with pytest.raises(ScenarioError) as err:
        load_scenario(tmp_path / "bad.yaml")
    want = [k for k, o in enumerate(sc.obstacles) if o.vertices.min(axis=0).tolist() == [1.0, 398.0]]
    assert str(err.value).endswith(f"robots[1] (r2) and obstacles[{want[0]}] overlap at goal")


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31))
def test_the_indexed_overlap_check_names_what_a_loop_over_obstacles_names(seed):
    from planner import Scenario
    from planner.problem.scenario import check_configuration

    rng = np.random.default_rng(seed)
    grid = GridMap(rng.random((6, 6)) < 0.4)
    cells = rng.choice(9, 5, replace=False)  # every other cell: robots never overlap each other
    pts = 2.0 * np.stack([cells // 3, cells % 3], axis=1) + 0.5 + rng.uniform(-0.5, 0.5, (5, 2))
    sc = Scenario.from_arrays(pts, pts, rng.uniform(0, 0.4, 5), obstacles=grid.obstacles)
    first = None
    for o, obs in enumerate(sc.obstacles):  # the definition: first obstacle, then first robot
        poly = Polygon(obs.vertices)
        bad = [i for i in range(5) if poly.distance(shapely.Point(pts[i])) < sc.radii[i] - 1e-9
               or poly.buffer(-1e-9).contains(shapely.Point(pts[i]))]
        if bad:
            first = (o, bad[0])
            break
    if first is None:
        check_configuration(sc, pts, "start")
        return
    with pytest.raises(ScenarioError) as err:
        check_configuration(sc, pts, "start")
    assert f"robots[{first[1]}]" in str(err.value) and f"obstacles[{first[0]}] overlap" in str(err.value)
