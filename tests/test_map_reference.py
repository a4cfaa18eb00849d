"""Plan files of scenes read from a map name the map (path and sha256)
instead of listing its polygons; readers rebuild the polygons and refuse a
missing or changed map; version-1 files (every polygon listed) stay
readable; reading a map is charged to the budget (issue 20 item 2)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from planner import InputError, Status, certify, read_plan, solve, write_plan
from planner.budget import Budget
from planner.planfile import MAP_VERSION, VERSION, plan_to_dict
from planner.problem.maps import CELLS_PER_UNIT, POLYGONS_PER_UNIT, movingai_text
from planner.problem.scenario import load_scenario

from forked_cli import run_planner

SHIPPED = Path(__file__).resolve().parent.parent / "scenarios"


def cli(*args, cwd=None):
    return run_planner(args, cwd=cwd, timeout=300)


def iso_scene(folder: Path, n: int) -> Path:
    """An n x n map of isolated blocked cells (every other cell of every other row)."""
    blocked = np.zeros((n, n), bool)
    blocked[1::2, 1::2] = True
    (folder / "iso.map").write_text(movingai_text(blocked))
    path = folder / "iso.yaml"
    path.write_text("map: iso.map\nobstacles:\n  - {center: [10.0, 30.0], radius: 0.2}\nrobots:\n"
                    "  - {start: [0.5, 0.5], goal: [6.5, 4.5], radius: 0.3}\n"
                    "  - {start: [2.5, 0.5], goal: [8.5, 4.5], radius: 0.3}\n")
    return path


@pytest.fixture(scope="module")
def tunnel_plan(tmp_path_factory):
    folder = tmp_path_factory.mktemp("tunnel")
    (folder / "maps").mkdir()
    (folder / "maps" / "tunnel.map").write_bytes((SHIPPED / "maps" / "tunnel.map").read_bytes())
    (folder / "tunnel.yaml").write_bytes((SHIPPED / "tunnel.yaml").read_bytes())
    out = folder / "plan.json"
    res = cli("plan", folder / "tunnel.yaml", "-o", out, "--work-limit", 3000, "--time-limit", 300)
    assert res.returncode == 0, res.stderr
    return folder, out


def test_the_plan_file_names_the_map_and_lists_none_of_its_polygons(tunnel_plan):
    folder, out = tunnel_plan
    data = json.loads(out.read_text())
    sc = load_scenario(folder / "tunnel.yaml")
    assert data["version"] == MAP_VERSION
    assert data["map"] == str((folder / "maps" / "tunnel.map").resolve())
    assert data["map_sha256"] == sc.map_source.sha256 and len(data["map_sha256"]) == 64
    assert data["obstacles"] == [] and len(sc.obstacles) > 0
    plan = read_plan(out)  # the polygons rebuilt from the map, the plan re-certified
    assert plan.status is Status.FEASIBLE
    assert len(plan.scenario.obstacles) == len(sc.obstacles)
    for a, b in zip(plan.scenario.obstacles, sc.obstacles):
        assert np.array_equal(a.vertices, b.vertices)
    assert certify(plan.scenario, plan.controls).ok


@pytest.mark.parametrize("damage", ["missing", "changed"])
def test_every_reader_refuses_a_missing_or_changed_map(tunnel_plan, tmp_path, damage):
    folder, out = tunnel_plan
    moved = tmp_path / "plan.json"
    data = json.loads(out.read_text())
    map_copy = tmp_path / "tunnel.map"
    map_copy.write_bytes(Path(data["map"]).read_bytes())
    data["map"] = str(map_copy)
    if damage == "missing":
        map_copy.unlink()
    else:
        _change_one_cell(map_copy)
    moved.write_text(json.dumps(data))
    for args in (["render", moved, "-o", tmp_path / "f.png"],
                 ["export", moved, "--rate", 10, "-o", tmp_path / "cmd.csv"]):
        res = cli(*args)
        assert res.returncode == 2, (args, res.stdout, res.stderr)
        assert len(res.stderr.strip().splitlines()) == 1 and "Traceback" not in res.stderr
        assert "map: " in res.stderr and str(map_copy) in res.stderr
        assert ("not the map this plan was made on" in res.stderr) == (damage == "changed")
    assert not (tmp_path / "f.png").exists() and not (tmp_path / "cmd.csv").exists()


def _change_one_cell(path: Path) -> None:
    """One more blocked cell: other polygons, another hash."""
    text = path.read_text().splitlines()
    row = next(k for k, line in enumerate(text) if "." in line and k > 3)
    text[row] = text[row].replace(".", "@", 1)
    path.write_text("\n".join(text) + "\n")


def test_a_folder_holding_a_plan_and_its_map_can_be_moved(tunnel_plan, tmp_path):
    folder, out = tunnel_plan
    data = json.loads(out.read_text())
    assert data["map_relative"] == "maps/tunnel.map"
    moved = tmp_path / "elsewhere"
    (moved / "maps").mkdir(parents=True)
    (moved / "maps" / "tunnel.map").write_bytes(Path(data["map"]).read_bytes())
    # the absolute path now names a map that is not there: only the relative one can serve
    data["map"] = str(tmp_path / "gone" / "tunnel.map")
    (moved / "plan.json").write_text(json.dumps(data))
    plan = read_plan(moved / "plan.json")
    assert plan.scenario.map_source.path == str(moved / "maps" / "tunnel.map")
    assert plan.scenario.map_source.sha256 == data["map_sha256"]
    assert np.array_equal(plan.controls.durations, read_plan(out).controls.durations)
    res = cli("export", moved / "plan.json", "--rate", 10, "-o", tmp_path / "cmd.csv")
    assert res.returncode == 0, res.stderr
    again = tmp_path / "again.json"  # written elsewhere: relative to its own folder
    write_plan(plan, again)
    assert json.loads(again.read_text())["map_relative"] == "elsewhere/maps/tunnel.map"


def test_a_relative_map_with_other_bytes_falls_back_to_the_absolute_one(tunnel_plan, tmp_path):
    _, out = tunnel_plan
    data = json.loads(out.read_text())
    (tmp_path / "maps").mkdir()
    wrong = tmp_path / "maps" / "tunnel.map"
    wrong.write_bytes(Path(data["map"]).read_bytes())
    _change_one_cell(wrong)
    (tmp_path / "plan.json").write_text(json.dumps(data))
    plan = read_plan(tmp_path / "plan.json")  # the absolute path still holds the right bytes
    assert plan.scenario.map_source.path == data["map"]
    data["map"] = str(tmp_path / "gone.map")  # now neither: refused, naming the one found
    (tmp_path / "plan.json").write_text(json.dumps(data))
    with pytest.raises(InputError, match=f"map: {wrong} is not the map this plan was made on"):
        read_plan(tmp_path / "plan.json")
    data["map_relative"] = 3
    (tmp_path / "plan.json").write_text(json.dumps(data))
    with pytest.raises(InputError, match="map_relative: expected a path"):
        read_plan(tmp_path / "plan.json")


def test_version_1_files_that_list_every_polygon_stay_readable(tunnel_plan, tmp_path):
    _, out = tunnel_plan
    plan = read_plan(out)
    old = replace(plan, scenario=replace(plan.scenario, map_source=None))  # as written before
    data = plan_to_dict(old)
    assert data["version"] == VERSION and "map" not in data
    assert len(data["obstacles"]) == len(plan.scenario.obstacles)
    path = tmp_path / "old.json"
    write_plan(old, path)
    again = read_plan(path)
    assert again.status is plan.status and again.scenario.map_source is None
    assert np.array_equal(again.controls.durations, plan.controls.durations)


def test_a_file_that_names_a_map_must_say_version_2(tunnel_plan, tmp_path):
    _, out = tunnel_plan
    data = json.loads(out.read_text())
    data["version"] = VERSION
    (tmp_path / "p.json").write_text(json.dumps(data))
    with pytest.raises(InputError, match="version: 1, but the file names a map"):
        read_plan(tmp_path / "p.json")


def test_reading_a_map_is_charged_and_stops_at_the_work_limit(tmp_path):
    path = iso_scene(tmp_path, 100)  # 2500 one-cell polygons
    full = load_scenario(path)
    assert len(full.obstacles) == 2501 and full.map_source.complete and full.map_source.listed == 1
    b = Budget.of(work_limit=10 ** 6)
    again = load_scenario(path, budget_for=lambda settings: b)
    assert again.map_source == full.map_source and len(again.obstacles) == 2501
    assert b.spent == 1 + 10_000 // CELLS_PER_UNIT + 2500 // POLYGONS_PER_UNIT
    cut = load_scenario(path, budget_for=lambda settings: Budget.of(work_limit=10))
    assert not cut.map_source.complete and len(cut.obstacles) == 1  # the listed disk alone
    with pytest.raises(InputError, match="was not read in full"):
        solve(cut)


def test_plan_ends_not_found_when_reading_the_map_takes_the_work_limit(tmp_path):
    path = iso_scene(tmp_path, 100)
    out = tmp_path / "plan.json"
    res = cli("plan", path, "-o", out, "--work-limit", 10, "--time-limit", 300)
    assert res.returncode == 1, res.stderr
    assert "reading the map" in res.stdout and "the plan was not searched" in res.stdout
    plan = read_plan(out)  # rebuilt from the map in full
    assert plan.status is Status.NOT_FOUND and len(plan.scenario.obstacles) == 2501
    command = plan.stats.extra["command"]
    assert command["read_work"] >= 10 and plan.stats.extra["stopped_by"] == "work"
    # with room to read, the same scene plans, and the reading's work is counted in
    res = cli("plan", path, "-o", out, "--work-limit", 3000, "--time-limit", 300)
    assert res.returncode in (0, 1) and "reading the map" not in res.stdout, res.stderr
    plan = read_plan(out)
    assert plan.stats.extra["command"]["read_work"] == 1 + 1 + 25
    assert plan.scenario.planner.work_limit == 3000
    assert f"work {27 + plan.stats.extra['work']} of 3000" in res.stdout
