"""MovingAI scenario files (.scen): the first N agents of a scen file on its
map as a scenario, every bad line through the real CLI (exit 2, one line,
nothing written), ``planner generate scen``, plan files of scen scenes, and
reading a scen file charged to the budget."""

from __future__ import annotations

import json
from collections import deque
from pathlib import Path

import numpy as np
import pytest

from planner import ScenarioError, certify, load_scenario, read_plan, solve, write_plan
from planner.budget import Budget
from planner.problem.generate import generate_scen
from planner.problem.maps import load_map, movingai_text, read_grid
from planner.problem.scen import LINES_PER_UNIT, MAP_RADIUS, parse_scen_text, read_scen, scen_text

from conftest import work_flags, work_limits
from forked_cli import run_many, run_planner

MAPS = Path("/work/shared/maps")

#: 4 wide, 3 high; row 0 at the top: (x 1, y 0) and (x 2, y 1) are blocked.
ROOM = np.array([[False, True, False, False],
                 [False, False, True, False],
                 [False, False, False, False]])


def agent(start, goal, w=4, h=3, length=3.0, bucket=0, name="room.map") -> str:
    return f"{bucket}\t{name}\t{w}\t{h}\t{start[0]}\t{start[1]}\t{goal[0]}\t{goal[1]}\t{length}\n"


GOOD = "version 1\n" + agent((0, 0), (3, 2)) + agent((3, 0), (0, 2)) + agent((0, 1), (1, 2))


def folder_with(tmp_path: Path, scen: str, yaml: str = "map: room.map\nscen: room.scen\n") -> Path:
    (tmp_path / "room.map").write_text(movingai_text(ROOM))
    (tmp_path / "room.scen").write_text(scen)
    (tmp_path / "s.yaml").write_text(yaml)
    return tmp_path / "s.yaml"


def cell_centre(x: int, y: int, h: int = 3) -> list[float]:
    """Worked out by hand, independently of GridMap: column x, row y from the top."""
    return [x + 0.5, h - 1 - y + 0.5]


def test_the_agents_stand_at_their_cell_centres_named_by_their_line(tmp_path):
    sc = load_scenario(folder_with(tmp_path, GOOD))
    assert [r.name for r in sc.robots] == ["line2", "line3", "line4"]
    assert sc.starts.tolist() == [cell_centre(0, 0), cell_centre(3, 0), cell_centre(0, 1)]
    assert sc.goals.tolist() == [cell_centre(3, 2), cell_centre(0, 2), cell_centre(1, 2)]
    assert set(sc.radii.tolist()) == {MAP_RADIUS} and set(sc.max_speeds.tolist()) == {1.0}
    assert sc.map_source is not None and sc.workspace.bounds == (0.0, 0.0, 4.0, 3.0)
    assert "room.scen" in sc.description
    blocked = read_grid(tmp_path / "room.map")
    for p in np.concatenate([sc.starts, sc.goals]):  # every agent on a free cell
        assert not blocked[int(3 - p[1]), int(p[0])]


def test_agents_radius_and_max_speed_keys(tmp_path):
    path = folder_with(tmp_path, GOOD, "map: room.map\nscen: room.scen\nagents: 2\nradius: 0.5\n"
                                       "max_speed: 2\ncell: 2\norigin: [10, 0]\n")
    sc = load_scenario(path)
    assert sc.n_robots == 2 and set(sc.radii.tolist()) == {0.5} and set(sc.max_speeds.tolist()) == {2.0}
    assert sc.starts.tolist() == [[11.0, 5.0], [17.0, 5.0]]  # cell 2, the map's lower left at (10, 0)
    (tmp_path / "sub").mkdir()  # the scen path is relative to the scenario file, not the working folder
    (tmp_path / "sub" / "room.scen").write_text(GOOD)
    (tmp_path / "sub" / "s.yaml").write_text("map: ../room.map\nscen: room.scen\nagents: 1\n")
    assert load_scenario(tmp_path / "sub" / "s.yaml").n_robots == 1


def test_blank_lines_are_no_agents_and_line_numbers_stay_the_files():
    s = parse_scen_text("\nversion 1\n\n" + agent((0, 0), (3, 2)) + "\r\n" + agent((3, 0), (0, 2))[:-1] + " \r\n",
                        "x.scen")
    assert s.lines.tolist() == [4, 6] and len(s) == 2 and s.lengths.tolist() == [3.0, 3.0]
    with pytest.raises(ValueError):
        s.starts[0, 0] = 1  # read-only


#: (scen text or a scenario's extra YAML, the text the one error line must contain)
BAD = [
    ("version 2\n" + agent((0, 0), (3, 2)), "scen: ", "line 1: expected the header 'version 1', got 'version 2'"),
    ("version 1\n0\troom.map\t4\t3\t0\t0\t3\t2\n", "scen: ", "line 2: expected 9 tab-separated columns"),
    ("version 1\n" + agent(("0.5", 0), (3, 2)), "scen: ", "line 2, column 5 (start_x): expected an integer"),
    ("version 1\n" + agent((0, -1), (3, 2)), "scen: ", "line 2, column 6 (start_y): expected an integer"),
    ("version 1\n" + agent((0, 0), (3, 2), length="abc"), "scen: ",
     "line 2, column 9 (optimal_length): expected a number >= 0, got 'abc'"),
    ("version 1\n" + agent((0, 0), (3, 2), length="1e999"), "scen: ",
     "line 2, column 9 (optimal_length): expected a finite number"),
    (GOOD + agent((1, 0), (3, 1)), "scen: ",
     "line 5, columns 5-6 (start_x, start_y): the start (1, 0) is a blocked cell of the map"),
    (GOOD + agent((3, 1), (2, 1)), "scen: ",
     "line 5, columns 7-8 (goal_x, goal_y): the goal (2, 1) is a blocked cell of the map"),
    (GOOD + agent((4, 1), (3, 1)), "scen: ", "line 5, column 5 (start_x): 4 is outside the map (x from 0 to 3)"),
    (GOOD + agent((3, 1), (3, 3)), "scen: ", "line 5, column 8 (goal_y): 3 is outside the map (y from 0 to 2)"),
    (GOOD + agent((3, 1), (3, 1), w=5), "scen: ", "line 5, column 3 (width): 5, but the map"),
    (GOOD + agent((3, 1), (3, 1), h=4), "scen: ", "line 5, column 4 (height): 4, but the map"),
    (GOOD + agent((0, 0), (3, 1)), "scen: ",
     "line 5, columns 5-6 (start_x, start_y): the start (0, 0) is also the start of line 2"),
    (GOOD + agent((3, 1), (3, 2)), "scen: ",
     "line 5, columns 7-8 (goal_x, goal_y): the goal (3, 2) is also the goal of line 2"),
    ("", "scen: ", "file is empty"),
    ("version 1\n\n", "scen: ", "no agent lines after the header"),
    ("version 1\n\x00\x01", "scen: ", "not a text file"),
    ({"agents: 4\n"}, "agents: ", "4, but"),
    ({"agents: 0\n"}, "agents: ", "must be an integer >= 1"),
    ({"radius: 0.6\n"}, "radius: ", "0.6 does not fit"),
    ({"max_speed: 0\n"}, "max_speed: ", "must be a finite number > 0"),
    ({"robots:\n  - {start: [0.5, 0.5], goal: [0.5, 0.5]}\n"}, "robots: ", "not allowed with 'scen'"),
]


def _case(tmp_path: Path, k: int, scen) -> tuple[Path, Path]:
    folder = tmp_path / f"case{k}"
    folder.mkdir()
    yaml = "map: room.map\nscen: room.scen\n" + ("".join(scen) if isinstance(scen, set) else "")
    path = folder_with(folder, GOOD if isinstance(scen, set) else scen, yaml)
    if isinstance(scen, str) and "\x00" in scen:
        (folder / "room.scen").write_bytes(scen.encode())
    return path, folder / "p.json"


def test_each_bad_scen_exits_2_with_one_line_naming_the_line_and_column(tmp_path):
    cases = [_case(tmp_path, k, scen) for k, (scen, _field, _extra) in enumerate(BAD)]
    for _path, out in cases:
        out.write_text("kept\n")  # an output already there is neither lost nor half-written
    outcomes = run_many([(["plan", str(path), "-o", str(out)], str(tmp_path)) for path, out in cases])
    for (_scen, field, extra), (_path, out), res in zip(BAD, cases, outcomes):
        lines = res.stderr.strip().splitlines()
        assert res.returncode == 2, (extra, res.stderr)
        assert len(lines) == 1 and lines[0].startswith(f"planner: error: {field}"), res.stderr
        assert extra in lines[0], (extra, lines[0])
        if field == "scen: " and "empty" not in extra:  # the file is named
            assert "room.scen" in lines[0]
        assert "Traceback" not in res.stderr and out.read_text() == "kept\n"


@pytest.mark.parametrize("yaml, field, words", [
    ("scen: room.scen\nrobots: []\n", "robots", "not allowed with 'scen'"),
    ("scen: room.scen\n", "scen", "needs 'map'"),
    ("map: room.map\nagents: 2\nrobots:\n  - {start: [0.5, 0.5], goal: [0.5, 0.5]}\n", "agents", "only allowed with 'scen'"),
    ("map: room.map\nradius: 0.2\nrobots:\n  - {start: [0.5, 0.5], goal: [0.5, 0.5]}\n", "radius", "only allowed"),
    ("map: room.map\nscen: missing.scen\n", "scen", "no such file"),
    ("map: room.map\nscen: 3\n", "scen", "expected a file name"),
    ("map: room.map\nscen: room.scen\nagents: 1.5\n", "agents", "must be an integer"),
])
def test_the_scen_keys_are_checked_naming_the_field(tmp_path, yaml, field, words):
    with pytest.raises(ScenarioError) as err:
        load_scenario(folder_with(tmp_path, GOOD, yaml))
    assert err.value.field == field and words in err.value.reason


def test_only_the_agents_used_must_be_free_and_distinct(tmp_path):
    # line 5 starts on a blocked cell and repeats line 2's start: the first 3 agents are fine
    scen = GOOD + agent((1, 0), (3, 2))
    assert load_scenario(folder_with(tmp_path, scen, "map: room.map\nscen: room.scen\nagents: 3\n")).n_robots == 3
    with pytest.raises(ScenarioError, match="line 5, columns 5-6"):
        load_scenario(folder_with(tmp_path, scen, "map: room.map\nscen: room.scen\nagents: 4\n"))
    # every line must still have the form and lie on the map
    off = GOOD + agent((9, 0), (3, 2))
    with pytest.raises(ScenarioError, match="line 5, column 5 .start_x.: 9 is outside"):
        load_scenario(folder_with(tmp_path, off, "map: room.map\nscen: room.scen\nagents: 1\n"))


def _bfs(blocked: np.ndarray, a, b) -> int | None:
    """The 4-connected distance of cells a -> b, (row, col), by a plain breadth-first search."""
    dist, q = {a: 0}, deque([a])
    while q:
        u = q.popleft()
        if u == b:
            return dist[u]
        for v in ((u[0] + 1, u[1]), (u[0] - 1, u[1]), (u[0], u[1] + 1), (u[0], u[1] - 1)):
            if 0 <= v[0] < blocked.shape[0] and 0 <= v[1] < blocked.shape[1] and not blocked[v] \
                    and v not in dist:
                dist[v] = dist[u] + 1
                q.append(v)
    return None


def test_generate_scen_writes_benchmark_style_random_agents(tmp_path):
    out = tmp_path / "r.scen"
    res = run_planner(["generate", "scen", str(MAPS / "random-32-32-10.map"), "-o", str(out), "--agents", "40",
                       "--seed", "7"])
    assert res.returncode == 0, res.stderr
    s = read_scen(out)
    blocked = read_grid(MAPS / "random-32-32-10.map")
    assert len(s) == 40 and s.lines.tolist() == list(range(2, 42))
    assert out.read_text().splitlines()[1].split("\t")[1:4] == ["random-32-32-10.map", "32", "32"]
    assert len({tuple(p) for p in s.starts}) == 40 and len({tuple(p) for p in s.goals}) == 40
    for a, b, length, bucket in zip(s.starts, s.goals, s.lengths, s.buckets):
        assert not blocked[a[1], a[0]] and not blocked[b[1], b[0]] and tuple(a) != tuple(b)
        assert _bfs(blocked, (a[1], a[0]), (b[1], b[0])) == length  # same region, the 4-connected length
        assert bucket == length // 4
    again = tmp_path / "again.scen"
    assert run_planner(["generate", "scen", str(MAPS / "random-32-32-10.map"), "-o", str(again), "--agents", "40",
                        "--seed", "7"]).returncode == 0
    assert again.read_text() == out.read_text()
    assert scen_text("random-32-32-10.map", blocked.shape, s.starts, s.goals, s.lengths) == out.read_text()


def test_generate_scen_refuses_bad_requests_and_keeps_what_is_there(tmp_path):
    tunnel = Path(__file__).resolve().parent.parent / "scenarios" / "maps" / "tunnel.map"
    out = tmp_path / "t.scen"
    out.write_text("kept\n")
    cases = [(["generate", "scen", str(tunnel), "-o", str(out), "--agents", "10", "--seed", "0"], "--agents: "),
             (["generate", "scen", str(tunnel), "-o", str(out), "--agents", "10001", "--seed", "0"], "--agents: "),
             (["generate", "scen", str(tunnel), "-o", str(out), "--seed", "0"], "--agents: "),
             (["generate", "scen", "-o", str(out), "--agents", "2", "--seed", "0"], "map: "),
             (["generate", "scen", str(tunnel), "-o", str(out), "--agents", "2", "--seed", "0", "--count", "2"],
              "--count: "),
             (["generate", "scen", str(tunnel), "-o", str(tmp_path / "no" / "t.scen"), "--agents", "2", "--seed",
               "0"], "-o: "),
             (["generate", "disk", "-o", str(tmp_path / "d"), "--seed", "0", "--agents", "2"], "--agents: "),
             (["generate", "disk", "-o", str(tmp_path / "d"), "--seed", "0"], "--count: ")]
    for (argv, field), res in zip(cases, run_many([(argv, str(tmp_path)) for argv, _ in cases])):
        lines = res.stderr.strip().splitlines()
        assert res.returncode == 2 and len(lines) == 1 and lines[0].startswith(f"planner: error: {field}"), \
            (argv, res.stderr)
    assert out.read_text() == "kept\n" and not (tmp_path / "d").exists()


@pytest.fixture(scope="module")
def scen_scene(tmp_path_factory):
    """The first 4 agents of a random scen on the 8 x 8 benchmark map, and its folder."""
    folder = tmp_path_factory.mktemp("scen")
    (folder / "8x8.map").write_bytes((MAPS / "8x8.map").read_bytes())
    res = run_planner(["generate", "scen", str(folder / "8x8.map"), "-o", str(folder / "8x8.scen"),
                       "--agents", "16", "--seed", "1"])
    assert res.returncode == 0, res.stderr
    (folder / "s.yaml").write_text("map: 8x8.map\nscen: 8x8.scen\nagents: 4\n")
    return folder


def test_a_scen_scene_plans_and_certifies_through_the_cli(scen_scene):
    out = scen_scene / "cli.plan.json"
    res = run_planner(["plan", str(scen_scene / "s.yaml"), "-o", str(out), *work_flags()])
    assert res.returncode == 0, res.stdout + res.stderr
    plan = read_plan(out)  # re-reads the map, re-certifies
    sc = load_scenario(scen_scene / "s.yaml")
    assert plan.status.collision_free and certify(sc, plan.controls).ok
    assert [r.name for r in plan.scenario.robots] == [r.name for r in sc.robots]
    assert np.array_equal(plan.scenario.starts, sc.starts) and np.array_equal(plan.scenario.goals, sc.goals)


def test_a_plan_file_of_a_scen_scene_lists_its_robots_and_names_its_map(scen_scene, tmp_path):
    sc = load_scenario(scen_scene / "s.yaml")
    plan = solve(sc, **work_limits())
    assert plan.success
    path = tmp_path / "plan.json"
    write_plan(plan, path)
    data = json.loads(path.read_text())
    assert data["map"] == str((scen_scene / "8x8.map").resolve()) and "scen" not in data
    assert [r["name"] for r in data["robots"]] == [r.name for r in sc.robots]
    back = read_plan(path)
    assert back.status is plan.status and back.cost == plan.cost
    assert np.array_equal(back.scenario.starts, sc.starts) and np.array_equal(back.scenario.radii, sc.radii)
    assert back.scenario.description == sc.description and len(back.scenario.obstacles) == len(sc.obstacles)
    assert certify(back.scenario, back.controls).ok


def test_reading_a_scen_is_charged_to_the_budget(tmp_path):
    lines = 2 * LINES_PER_UNIT + 10
    free = np.zeros((60, 60), bool)
    (tmp_path / "open.map").write_text(movingai_text(free))
    cells = [(k % 60, k // 60) for k in range(lines)]
    (tmp_path / "open.scen").write_text(scen_text("open.map", free.shape, cells, cells[::-1], [0.0] * lines))
    (tmp_path / "scen.yaml").write_text("map: open.map\nscen: open.scen\nagents: 2\n")
    (tmp_path / "plain.yaml").write_text("map: open.map\nrobots:\n  - {start: [0.5, 59.5], goal: [1.5, 59.5]}\n")
    spent = {}
    for name in ("scen", "plain"):
        budget = Budget.of(work_limit=10 ** 6)
        load_scenario(tmp_path / f"{name}.yaml", budget_for=lambda _settings, b=budget: b)
        spent[name] = budget.spent
    assert spent["scen"] - spent["plain"] == 1 + lines // LINES_PER_UNIT
    # past the limit reading stops once the agents needed are read; without a limit it reads all
    assert len(read_scen(tmp_path / "open.scen", Budget.of(work_limit=2), needed=2)) == LINES_PER_UNIT
    assert len(read_scen(tmp_path / "open.scen", Budget.of(work_limit=2))) == lines
    assert len(read_scen(tmp_path / "open.scen", Budget.of(work_limit=10 ** 6), needed=2)) == lines
    # a work limit the reading spends stops the command before planning: a not_found plan that says so
    out = tmp_path / "p.json"
    res = run_planner(["plan", str(tmp_path / "scen.yaml"), "-o", str(out), "--work-limit", "2",
                       "--time-limit", "300"])
    assert res.returncode == 1 and "reading the map" in json.loads(out.read_text())["message"]


def test_the_first_agents_of_a_seed_do_not_depend_on_how_many_are_written():
    grid = load_map(MAPS / "lak105d.map")
    few = generate_scen(grid, np.random.default_rng(3), 5)
    many = generate_scen(grid, np.random.default_rng(3), 60)
    assert all(np.array_equal(a, b[:5]) for a, b in zip(few, many))
