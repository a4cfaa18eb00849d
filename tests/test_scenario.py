"""Scenario files: the schema, its defaults, and one clear line for each bad input."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from planner import ScenarioError, load_scenario, parse_scenario
from planner.errors import InputError
from planner.planfile import scenario_to_dict
from planner.problem.scenario import DiskObstacle, PolygonObstacle

from conftest import SHIPPED

TWO = {"robots": [{"start": [0, 0], "goal": [1, 0]}, {"start": [0, 2], "goal": [1, 2]}]}


def _with(**changes):
    data = yaml.safe_load(yaml.safe_dump(TWO))
    data.update(changes)
    return data


def _robot(i=1, **changes):
    data = yaml.safe_load(yaml.safe_dump(TWO))
    data["robots"][i].update(changes)
    return data


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_every_shipped_scenario_is_valid(path):
    sc = load_scenario(path)
    assert sc.n_robots >= 1
    assert sc.name == path.stem


def test_defaults(write_yaml):
    sc = load_scenario(write_yaml("""
        robots:
          - {start: [0, 0], goal: [1, 2]}
          - {name: b, start: [3, 0], goal: [4, 1], radius: 0.25}
          - {start: [6, 0], goal: [7, 1]}
    """, name="my_case.yaml"))
    assert sc.name == "my_case"
    assert [r.name for r in sc.robots] == ["r1", "b", "r3"]
    assert sc.radii.tolist() == [0.0, 0.25, 0.0]
    assert sc.obstacles == () and sc.workspace is None
    assert (sc.planner.time_limit, sc.planner.seed, sc.planner.optimal_only) == (5.0, 0, False)
    np.testing.assert_array_equal(sc.displacements, [[-1, -2], [-1, -1], [-1, -1]])


def test_full_schema(write_yaml):
    sc = load_scenario(write_yaml("""
        name: demo
        description: a bit of everything
        robots:
          - {name: a, start: [0.0, 0.0], goal: [1.0, 2.0], radius: 0.1}
        obstacles:
          - {center: [3, 3], radius: 0.2}
          - polygon: [[5, 5], [6, 5], [6, 6]]
        workspace: [-1, -1, 10, 10]
        planner: {time_limit: 2.5, seed: 7, optimal_only: true}
    """))
    assert sc.name == "demo" and sc.description == "a bit of everything"
    assert isinstance(sc.obstacles[0], DiskObstacle) and isinstance(sc.obstacles[1], PolygonObstacle)
    assert sc.workspace.bounds == (-1, -1, 10, 10)
    assert (sc.planner.time_limit, sc.planner.seed, sc.planner.optimal_only) == (2.5, 7, True)
    assert not sc.robots[0].start.flags.writeable


def test_polygon_vertex_order_does_not_matter():
    ccw = [[0, 0], [1, 0], [1, 1], [0, 1]]
    a = parse_scenario(_with(obstacles=[{"polygon": ccw}], workspace=None,
                             robots=[{"start": [5, 5], "goal": [6, 6]}]))
    b = parse_scenario(_with(obstacles=[{"polygon": ccw[::-1]}],
                             robots=[{"start": [5, 5], "goal": [6, 6]}]))
    va, vb = a.obstacles[0].vertices, b.obstacles[0].vertices
    assert {tuple(v) for v in va} == {tuple(v) for v in vb}
    for v in (va, vb):  # stored counter-clockwise
        x, y = v[:, 0], v[:, 1]
        assert np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0


def test_touching_at_start_is_allowed():
    sc = parse_scenario({"robots": [{"start": [0, 0], "goal": [0, 5], "radius": 0.5},
                                    {"start": [1, 0], "goal": [1, 5], "radius": 0.5}],
                         "obstacles": [{"center": [2, 0], "radius": 0.5}],
                         "workspace": [-0.5, -0.5, 3, 6]})
    assert sc.n_robots == 2


BAD = [
    # (mapping, exact message)
    (_robot(1, radius=-1), "robots[1].radius: must be a finite number >= 0, got int -1"),
    (_robot(0, start=[0]), "robots[0].start: expected two finite numbers, got a list"),
    (_robot(1, start=[0, float("nan")]), "robots[1].start[1]: must be a finite number, got float nan"),
    (_robot(1, goal="here"), "robots[1].goal: expected two finite numbers, got the string 'here'"),
    (_robot(1, radius="big"), "robots[1].radius: must be a finite number >= 0, got the string 'big'"),
    (_robot(1, radius=True), "robots[1].radius: must be a finite number >= 0, got bool True"),
    (_robot(0, speed=1), "robots[0].speed: unknown key (allowed: name, start, goal, radius, max_speed)"),
    (_robot(1, name="r1"), "robots[1].name: 'r1' is already the name of robots[0]"),
    (_robot(0, name="r2"), "robots[1].name: the default name 'r2' is taken by robots[0]; give this robot a name"),
    (_robot(1, start=[10**400, 0]), "robots[1].start[0]: must be a finite number, got an int of about 401 digits"),
    (_robot(1, radius=10**400), "robots[1].radius: must be a finite number >= 0, got an int of about 401 digits"),
    (_robot(1, name=""), "robots[1].name: expected a non-empty string, got the string ''"),
    ({"robots": [{"start": [0, 0]}]}, "robots[0]: missing 'goal'"),
    ({"robots": [[0, 0]]}, "robots[0]: expected a mapping with 'start' and 'goal', got a list"),
    ({"robots": []}, "robots: at least one robot is required"),
    ({"robots": {"start": [0, 0]}}, "robots: expected a list, got a mapping"),
    ({"name": "x"}, "robots: required (a list of at least one robot)"),
    (_with(robot=[]), "robot: unknown key (allowed: name, description, robots, obstacles, workspace, map, cell, origin, scen, agents, radius, max_speed, planner, field)"),
    (_with(name=3), "name: expected a non-empty string, got int 3"),
    (_with(obstacles=[{"center": [5, 5]}]), "obstacles[0]: missing 'radius'"),
    (_with(obstacles=[{"radius": 1}]), "obstacles[0]: missing 'center'"),
    (_with(obstacles=[{"center": [5, 5], "radius": 0}]), "obstacles[0].radius: must be a finite number > 0, got int 0"),
    (_with(obstacles=[{"center": [5, 5], "radius": 1, "height": 2}]),
     "obstacles[0].height: unknown key (allowed: center, radius)"),
    (_with(obstacles=[{"polygon": [[5, 5], [6, 5], [6, 6]], "radius": 1}]),
     "obstacles[0].radius: unknown key (allowed: polygon)"),
    (_with(obstacles=[{}]), "obstacles[0]: expected 'center' and 'radius' (a disk) or 'polygon'"),
    (_with(obstacles=[{"polygon": [[5, 5], [6, 5]]}]), "obstacles[0].polygon: needs at least 3 vertices, got 2"),
    (_with(obstacles=[{"polygon": [[5, 5], [6, 5], [6, "x"]]}]),
     "obstacles[0].polygon[2][1]: must be a finite number, got the string 'x'"),
    (_with(obstacles=[{"polygon": [[5, 5], [6, 6], [6, 5], [5, 6]]}]), None),  # bow tie
    (_with(obstacles=[{"polygon": [[5, 5], [6, 5], [7, 5]]}]), None),  # flat
    (_with(obstacles="rock"), "obstacles: expected a list, got the string 'rock'"),
    (_with(workspace=[0, 0, 1]), "workspace: expected four finite numbers [xmin, ymin, xmax, ymax], got a list"),
    (_with(workspace=[5, -1, 0, 5]), "workspace: xmin must be < xmax"),
    (_with(workspace=[-1, 5, 5, 5]), "workspace: ymin must be < ymax"),
    (_with(planner={"time_limit": 0}), "planner.time_limit: must be a finite number > 0 (seconds), got int 0"),
    (_with(planner={"time_limit": float("inf")}), "planner.time_limit: must be a finite number > 0 (seconds), got float inf"),
    (_with(planner={"seed": -1}), "planner.seed: must be an integer >= 0 and < 2**64, got int -1"),
    (_with(planner={"seed": 1.5}), "planner.seed: must be an integer >= 0 and < 2**64, got float 1.5"),
    (_with(planner={"seed": True}), "planner.seed: must be an integer >= 0 and < 2**64, got bool True"),
    (_with(planner={"optimal_only": "yes"}), "planner.optimal_only: must be true or false, got the string 'yes'"),
    (_with(planner={"iterations": 5}), "planner.iterations: unknown key (allowed: time_limit, seed, optimal_only, work_limit, portfolio)"),
    (_with(planner=[1]), "planner: expected a mapping, got a list"),
]


@pytest.mark.parametrize("data,message", BAD, ids=[str(i) for i in range(len(BAD))])
def test_bad_field_names_where_it_is(data, message):
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data)
    text = str(info.value)
    assert "\n" not in text
    if message is None:
        assert text.startswith("obstacles[0].polygon: not a simple polygon")
    else:
        assert text == message
        assert info.value.field == message.split(":")[0]
    assert isinstance(info.value, ValueError) and isinstance(info.value, InputError)


FOUR = [{"start": [0, 0], "goal": [0, 5]}, {"start": [2, 0], "goal": [2, 5]},
        {"start": [4, 0], "goal": [4, 5]}, {"start": [2.5, 0], "goal": [6, 5]}]


@pytest.mark.parametrize("data,message", [
    ({"robots": [dict(r, radius=0.3) for r in FOUR]}, "robots[1] (r2) and robots[3] (r4) overlap at start"),
    ({"robots": [dict(r, radius=0.3) for r in FOUR[:3]] + [{"start": [8, 0], "goal": [4.2, 5], "radius": 0.3}]},
     "robots[2] (r3) and robots[3] (r4) overlap at goal"),
    ({"robots": FOUR[:3], "obstacles": [{"center": [9, 9], "radius": 1}, {"center": [4, 5.5], "radius": 1}]},
     "robots[2] (r3) and obstacles[1] overlap at goal"),
    ({"robots": FOUR[:3], "obstacles": [{"polygon": [[1, -1], [3, -1], [2, 1]]}]},
     "robots[1] (r2) and obstacles[0] overlap at start"),
    ({"robots": [{"start": [0, 0], "goal": [0, 5], "radius": 0.5}], "workspace": [-1, -0.2, 1, 10]},
     "robots[0] (r1) is not inside the workspace at start"),
    ({"robots": [{"start": [0, 0], "goal": [0, 5]}], "workspace": [-1, -1, 1, 4]},
     "robots[0] (r1) is not inside the workspace at goal"),
])
def test_overlaps_name_both_things(data, message):
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data)
    assert str(info.value) == message
    assert info.value.field.startswith("robots[")


def test_point_robot_on_a_polygon_edge_is_touching_not_inside():
    data = {"robots": [{"start": [1, 0.5], "goal": [5, 5]}],
            "obstacles": [{"polygon": [[0, 0], [1, 0], [1, 1], [0, 1]]}]}
    assert parse_scenario(data).n_robots == 1
    data["robots"][0]["start"] = [0.9, 0.5]
    with pytest.raises(ScenarioError, match="overlap at start"):
        parse_scenario(data)


@pytest.mark.parametrize("content,reason", [
    (None, "no such file"),
    (b"", "file is empty"),
    (b"   \n\n", "file is empty"),
    (b"# only a comment\n", "file is empty (only comments)"),
    (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", "not a text file (binary data)"),
    (b"\xff\xfe\xfa robots", "not a text file (not UTF-8)"),
    (b"robots: [unclosed\n", "not valid YAML"),
    (b"robots:\n  - start: [0, 0]\n   goal: [1, 1]\n", "not valid YAML"),
    (b"42\n", "expected a mapping with a 'robots' list at the top level, got int 42"),
    (b"- a\n- b\n", "expected a mapping with a 'robots' list at the top level, got a list"),
    (b"just some words\n", "expected a mapping with a 'robots' list at the top level, got the string"),
])
def test_bad_files_give_one_clear_line(tmp_path, content, reason):
    path = tmp_path / "s.yaml"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    text = str(info.value)
    assert text.startswith(f"{path}: {reason}")
    assert "\n" not in text


def test_directory_and_duplicate_key(tmp_path, write_yaml):
    with pytest.raises(ScenarioError, match="is a directory"):
        load_scenario(tmp_path)
    path = write_yaml("""
        robots:
          - {start: [0, 0], goal: [1, 1]}
        robots:
          - {start: [0, 0], goal: [1, 1]}
    """)
    with pytest.raises(ScenarioError, match=r"^robots: key given twice \(line 4\)$"):
        load_scenario(path)


def test_unsafe_yaml_tags_are_rejected(write_yaml):
    path = write_yaml("robots: !!python/object/apply:os.system ['true']\n")
    with pytest.raises(ScenarioError, match="not valid YAML"):
        load_scenario(path)


points = st.tuples(st.floats(-50, 50), st.floats(-50, 50))


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(points, points), min_size=1, max_size=6))
def test_parse_of_the_written_schema_round_trips(pairs):
    # Robots spaced far apart so every draw is collision-free.
    robots = [{"start": [s[0] + 200 * k, s[1]], "goal": [g[0] + 200 * k, g[1]], "radius": 0.5}
              for k, (s, g) in enumerate(pairs)]
    sc = parse_scenario({"name": "rt", "robots": robots})
    again = parse_scenario(scenario_to_dict(sc))
    np.testing.assert_array_equal(again.starts, sc.starts)
    np.testing.assert_array_equal(again.goals, sc.goals)
    assert [r.name for r in again.robots] == [r.name for r in sc.robots]
    assert again.planner == sc.planner


# --- the paper's examples, as shipped ---------------------------------------

from planner import optimal_steps  # noqa: E402

from conftest import SCENARIOS_DIR, in_order_plan  # noqa: E402


def _steps(name):
    sc = load_scenario(SCENARIOS_DIR / f"{name}.yaml")
    return sc, optimal_steps(sc.displacements)


def test_fig1_three_robots_three_steps():
    sc, st_ = _steps("fig1")
    assert sc.n_robots == 3 and st_.eta == 3


def test_fig3_only_robots_1_and_4_are_hull_vertices():
    sc, st_ = _steps("fig3")
    assert sc.n_robots == 5 and st_.eta == 2
    assert sorted(st_.hull_robots.tolist()) == [0, 3]


def test_fig4_fifty_robots_twelve_hull_vertices():
    sc, st_ = _steps("fig4")
    assert sc.n_robots == 50 and st_.eta == 6  # 2 eta = 12 vertices of conv{+-z}


def test_fig5_regular_polygon_cost():
    sc, st_ = _steps("fig5")
    n = sc.n_robots
    r = float(np.hypot(*sc.displacements[0]))
    assert n == 10 and st_.eta == n
    assert st_.cost == pytest.approx(r * n * np.sin(np.pi / (2 * n)), rel=1e-12)


def _monotone_path_exists(sc, steps, N=160):
    """Brute force over a grid of [0, T1] x [0, T2]: is there a staircase from
    (0, 0) to (T1, T2) through nodes whose clearance beats the Lipschitz bound
    (positions move at most 1 per unit of tau_j, so 2h covers the edges)?"""
    T1, T2 = steps.durations
    A, B = np.meshgrid(np.linspace(0, T1, N), np.linspace(0, T2, N), indexing="ij")
    V, u, R = steps.speeds, steps.directions, sc.radii
    x = (sc.starts + (V[:, :1] * A[..., None, None]) * u[0]
         + (V[:, 1:2] * B[..., None, None]) * u[1])  # (N, N, n, 2)
    i, j = np.triu_indices(sc.n_robots, 1)
    clear = (np.linalg.norm(x[:, :, i] - x[:, :, j], axis=-1) - R[i] - R[j]).min(-1)
    for o in sc.disk_obstacles:
        clear = np.minimum(clear, (np.linalg.norm(x - o.center, axis=-1) - R - o.radius).min(-1))
    free = clear > 2 * max(T1, T2) / (N - 1)
    reach = np.zeros_like(free)
    for a in range(N):
        for b in range(N):
            reach[a, b] = free[a, b] and ((a == b == 0) or (a and reach[a - 1, b]) or (b and reach[a, b - 1]))
    return bool(reach[-1, -1])


@pytest.mark.parametrize("name", ["fig6", "gap_swap"])
def test_in_order_collides_but_a_monotone_path_exists(name):
    sc, steps = _steps(name)
    assert steps.eta == 2 and len(sc.obstacles) >= 1 and np.all(sc.radii > 0)
    plan = in_order_plan(SCENARIOS_DIR / f"{name}.yaml")
    from planner import certify

    assert not certify(sc, plan.controls).ok
    assert _monotone_path_exists(sc, steps)


def test_fig6_has_the_displacements_of_fig3():
    fig3, _ = _steps("fig3")
    fig6, _ = _steps("fig6")
    np.testing.assert_allclose(fig6.displacements, fig3.displacements, atol=1e-12)
    assert len(fig6.obstacles) == 1 and isinstance(fig6.obstacles[0], DiskObstacle)


def test_scenarios_are_read_with_libyaml_and_read_the_same():
    # The pure-Python loader took 0.9 s for a 1000-robot file (libyaml 0.15 s),
    # several times a 2 s time limit before the search could start.
    import yaml

    from planner.problem.loader import UniqueKeyLoader as loader

    if yaml.__with_libyaml__:
        assert issubclass(loader, yaml.CSafeLoader)

    class Pure(yaml.SafeLoader):
        pass

    Pure.yaml_implicit_resolvers = loader.yaml_implicit_resolvers
    Pure.yaml_constructors = loader.yaml_constructors
    text = "base: &b {start: [1e3, -2.5e-1], goal: [0x10, 1_000]}\nrobots:\n  - <<: *b\n    name: r\n"
    for src in [text] + [p.read_text() for p in sorted(SCENARIOS_DIR.glob("*.yaml"))]:
        assert yaml.load(src, Loader=loader) == yaml.load(src, Loader=Pure)


def test_with_settings_keeps_the_robot_arrays_and_they_are_the_robots_values():
    from planner import PlannerSettings, Scenario, solve

    rng = np.random.default_rng(2)
    starts = rng.uniform(0, 30, (700, 2))
    sc = Scenario.from_arrays(starts, starts + [0.5, 0.25], radii=0.0,
                              max_speeds=rng.uniform(0.5, 2.0, 700),
                              obstacles=[DiskObstacle([-5.0, -5.0], 1.0)])
    sc.displacements, sc.frame  # noqa: B018 (fill the caches)
    other = sc.with_settings(planner=PlannerSettings(time_limit=2.0, seed=4), name="again")
    assert other.planner.seed == 4 and other.name == "again" and other.robots is sc.robots
    rebuilt = Scenario(sc.name, sc.robots, sc.obstacles)  # every array read from the robots again
    for name in ("starts", "goals", "radii", "max_speeds", "displacements"):
        assert getattr(other, name) is getattr(sc, name)
        np.testing.assert_array_equal(getattr(other, name), getattr(rebuilt, name))
    assert other.frame is sc.frame
    np.testing.assert_array_equal(other.frame.origin, rebuilt.frame.origin)
    assert (other.frame.length, other.frame.magnitude) == (rebuilt.frame.length,
                                                           rebuilt.frame.magnitude)
    with pytest.raises(InputError, match="'robots' is not a setting"):
        sc.with_settings(robots=())
    # solve's plan records the settings used, on the same arrays
    plan = solve(sc, time_limit=3.0, seed=7)
    assert plan.scenario.planner.time_limit == 3.0 and plan.scenario.planner.seed == 7
    assert plan.scenario.starts is sc.starts and plan.scenario.radii is sc.radii
