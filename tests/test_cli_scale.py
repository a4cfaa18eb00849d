"""The user-facing pipeline at swarm scale: generated teams are valid and
deterministic, big scenario files load through the fast lane exactly as YAML
reads them (and are refused exactly as YAML-read ones are), plans of big
teams round-trip, and `planner plan --time-limit` accounts for reading and
writing."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

from planner.errors import ScenarioError
from planner.planfile import read_plan, write_plan
from planner.problem.generate import generate_family, generate_scenario, scenario_yaml
from planner.problem.loader import UniqueKeyLoader as _UniqueKeyLoader, load_yaml as _load_yaml
from planner.problem.scenario import Scenario, load_scenario, parse_scenario
from planner import solve

from forked_cli import run_planner


def cli(*args):
    return run_planner(args, timeout=300)


def _yaml(text):
    return yaml.load(text, Loader=_UniqueKeyLoader)


@pytest.mark.parametrize("family", ["disk", "circle", "clusters"])
@pytest.mark.parametrize("radius", [0.0, 0.3])
def test_generated_teams_of_10000_are_clear_and_inside(family, radius):
    m = generate_scenario(family, np.random.default_rng(11), robots=10_000, obstacles=5,
                          radius=radius)
    x0, y0, x1, y1 = m["workspace"]
    for key in ("start", "goal"):
        pts = np.array([r[key] for r in m["robots"]])
        assert (pts[:, 0] - radius >= x0).all() and (pts[:, 0] + radius <= x1).all()
        assert (pts[:, 1] - radius >= y0).all() and (pts[:, 1] + radius <= y1).all()
        if radius > 0:  # no two disks overlap, whatever the rounding of the file
            assert not len(cKDTree(pts).query_pairs(2 * radius))
        for obs in m["obstacles"]:
            assert (np.hypot(*(pts - obs["center"]).T) >= radius + obs["radius"]).all()
    assert len({r["name"] for r in m["robots"]}) == 10_000
    assert len(m["obstacles"]) == 5


@pytest.mark.slow
def test_generation_is_deterministic_and_files_round_trip(tmp_path, monkeypatch):
    a = generate_family("disk", 2, seed=5, outdir=tmp_path / "a", robots=10_000, obstacles=3)
    b = generate_family("disk", 1, seed=5, outdir=tmp_path / "b", robots=10_000, obstacles=3)
    assert a[0].read_bytes() == b[0].read_bytes()  # same seed, same file (and count-independent)
    assert a[0].read_bytes() != a[1].read_bytes()
    text = a[0].read_text()
    want = _yaml(text)

    def whole_file_yaml(*_args, **_kw):
        raise AssertionError("the robot lines of a generated file went to YAML")

    monkeypatch.setattr(yaml, "load", whole_file_yaml)
    assert _load_yaml(text) == want  # the fast lane read them, as YAML does
    monkeypatch.undo()
    sc = load_scenario(a[0])
    assert sc.n_robots == 10_000 and len(sc.obstacles) == 3
    again = parse_scenario(_yaml(text), name=a[0].stem)
    assert np.array_equal(sc.starts, again.starts) and np.array_equal(sc.goals, again.goals)
    assert [r.name for r in sc.robots] == [r.name for r in again.robots]
    assert sc.robots[17].start.tolist() == sc.starts[17].tolist()
    assert not sc.starts.flags.writeable and not sc.robots[3].goal.flags.writeable


@pytest.mark.slow
def test_a_plan_of_10000_robots_round_trips(tmp_path):
    rng = np.random.default_rng(3)
    starts = rng.uniform(0, 100, (10_000, 2))
    sc = Scenario.from_arrays(starts, starts + rng.uniform(-5, 5, (10_000, 2)))
    plan = solve(sc, time_limit=30)
    assert plan.success
    write_plan(plan, tmp_path / "p.json")
    back = read_plan(tmp_path / "p.json")
    assert back.status == plan.status and back.cost == plan.cost
    assert np.array_equal(back.controls.speeds, plan.controls.speeds)
    assert np.array_equal(back.scenario.starts, sc.starts)
    # one robot, one control row per line: the file stays readable and diffable
    lines = (tmp_path / "p.json").read_text().splitlines()
    assert sum(line.lstrip().startswith('{"name": "r') for line in lines) == 10_000


# --- the fast lane against YAML itself -------------------------------------

_NUMBERS = st.sampled_from(["0", "-0", "1", "-12", "007", "08", "0.5", "-0.25", "1.5e3", "1e3",
                            "1.0e-07", "2E+2", ".5", "5.", "1_000", "0x1F", "1:30", ".inf", "nan",
                            "3.14159265358979", "123456789012345678901234567890"])
_WORDS = st.sampled_from(["r1", "bot_7", "yes", "No", "on", "null", "y", "x-1", "True", "~",
                          "'q'", '"r9"', "a b"])
_KEYS = st.sampled_from(["name", "start", "goal", "radius", "max_speed", "speed", "on"])


@st.composite
def _robot_line(draw):
    pairs = []
    for key in draw(st.lists(_KEYS, min_size=1, max_size=5)):
        kind = draw(st.integers(0, 2))
        value = (f"[{draw(_NUMBERS)}, {draw(_NUMBERS)}]" if kind == 0 else
                 draw(_NUMBERS) if kind == 1 else draw(_WORDS))
        pairs.append((key, value))
    indent = draw(st.sampled_from(["", "  "]))
    if draw(st.booleans()):
        return [indent + "- {" + ", ".join(f"{k}: {v}" for k, v in pairs) + "}"]
    first, *rest = pairs
    return [f"{indent}- {first[0]}: {first[1]}"] + [f"{indent}  {k}: {v}" for k, v in rest]


_NORMAL = "- {name: r%d, start: [%d, 0.5], goal: [%d, 2.5], radius: 0.1}"
_WITH_SPEED = "- {name: r%d, start: [%d, 0.5], goal: [%d, 2.5], radius: 0.1, max_speed: 2}"


@pytest.mark.slow
@settings(max_examples=150, deadline=None)
@given(odd=st.lists(_robot_line(), min_size=1, max_size=3), at=st.integers(0, 80),
       tail=st.sampled_from(["", "obstacles: []\n", "  extra: 1\n", "robots: []\n", "# c\n",
                             "- {start: [0, 0], goal: [1, 1]}\n", "name: x\nname: y\n"]),
       head=st.sampled_from(["", "name: big\n", "description: \"a\nrobots:\"\n", "--- |\n",
                             "{name: a,\n", "planner: {seed: 1}\n"]))
def test_the_fast_lane_reads_exactly_what_yaml_reads(odd, at, tail, head):
    lines = [(_WITH_SPEED if i % 3 == 0 else _NORMAL) % (i, i, i) for i in range(80)]
    lines[at:at] = [line for block in odd for line in block]
    text = head + "robots:\n" + "\n".join(lines) + "\n" + tail
    try:
        want = _yaml(text)
    except (yaml.YAMLError, ScenarioError, ValueError) as exc:
        with pytest.raises(type(exc)) as got:
            _load_yaml(text)
        assert str(got.value) == str(exc)
        return
    got = _load_yaml(text)
    assert got == want
    assert repr(got) == repr(want)  # same types too (int 1 is not float 1.0)


@pytest.mark.slow
def test_big_files_are_refused_as_small_ones_are(tmp_path):
    """An error in a file the fast lane reads names the same field (and the
    same line for YAML's own errors) as before."""
    good = [_NORMAL % (i, i, i) for i in range(200)]
    cases = {
        "robots[120].radius: must be a finite number >= 0, got int -1": {120: "- {name: r120, start: [120, 0.5], goal: [120, 2.5], radius: -1}"},
        "robots[7].name: 'r3' is already the name of robots[3]": {7: "- {name: r3, start: [7, 0.5], goal: [7, 2.5], radius: 0.1}"},
        "start: key given twice (line 52)": {49: "- {name: r49, start: [49, 0.5], start: [9, 2.5], goal: [1, 1]}"},
        "robots[60].start[0]: must be a finite number, got the string 'x'": {60: "- {name: r60, start: [x, 0.5], goal: [60, 2.5]}"},
        "robots[5] (r5) and robots[6] (r6) overlap at start": {6: "- {name: r6, start: [5.1, 0.5], goal: [6, 2.5], radius: 0.1}"},
    }
    for message, changes in cases.items():
        lines = list(good)
        for k, line in changes.items():
            lines[k] = line
        path = tmp_path / "s.yaml"
        path.write_text("name: big\nrobots:\n" + "\n".join(lines) + "\n")
        with pytest.raises(ScenarioError) as exc:
            load_scenario(path)
        assert message in str(exc.value)
        res = cli("plan", path, "-o", tmp_path / "p.json")
        assert res.returncode == 2 and message in res.stderr and len(res.stderr.splitlines()) == 1
        assert not (tmp_path / "p.json").exists()


def test_scenario_yaml_is_yaml(tmp_path):
    m = generate_scenario("clusters", np.random.default_rng(2), robots=300, obstacles=2)
    text = scenario_yaml(m)
    assert yaml.safe_load(text) == m and _load_yaml(text) == m
    assert text.count("\n- {name: r") == 300


@pytest.mark.timing
@pytest.mark.slow
def test_the_time_limit_covers_reading_and_writing(tmp_path):
    out = tmp_path / "gen"
    res = cli("generate", "disk", "--count", 1, "--seed", 1, "--robots", 1000, "--radius", 0,
              "-o", out)
    assert res.returncode == 0, res.stderr
    plan_file, csv_file = tmp_path / "p.json", tmp_path / "c.csv"
    res = cli("plan", out / "disk-0000.yaml", "-o", plan_file, "--csv", csv_file,
              "--time-limit", 2)
    assert res.returncode in (0, 1), res.stderr
    data = json.loads(plan_file.read_text())
    command = data["stats"]["command"]
    assert data["planner"]["time_limit"] == 2.0 == command["time_limit_s"]
    # the search got what reading left, less the share kept for writing
    assert command["solve_time_limit_s"] <= 2.0 - command["read_s"] - command["write_reserve_s"] + 1e-9
    assert command["write_reserve_s"] > 0 and command["read_s"] > 0
    assert "limit (read" in res.stdout


@pytest.mark.slow
def test_reading_that_takes_the_whole_limit_still_writes_a_plan(tmp_path):
    out = tmp_path / "gen"
    assert cli("generate", "circle", "--count", 1, "--seed", 1, "--robots", 300, "--radius", 0.05,
               "-o", out).returncode == 0
    plan_file = tmp_path / "p.json"
    res = cli("plan", out / "circle-0000.yaml", "-o", plan_file, "--time-limit", 0.001)
    assert res.returncode in (0, 1), res.stderr
    data = json.loads(plan_file.read_text())
    if data["status"] == "not_found":
        assert "reading the scenario took" in data["message"]
    assert data["stats"]["command"]["solve_time_limit_s"] == pytest.approx(1e-3)


@pytest.mark.parametrize("indent", ["", "  ", "    "])
@pytest.mark.parametrize("style", ["flow", "block"])
def test_the_fast_lane_reads_indented_and_block_lists(indent, style, monkeypatch):
    rows = []
    for i in range(100):
        if style == "flow":
            rows.append(f"{indent}- {{goal: [{i}, 1.5e-3], name: bot{i}, start: [-{i}.25, 0]}}")
        else:
            rows += [f"{indent}- name: bot{i}", f"{indent}  start: [-{i}.25, 0]",
                     f"{indent}  goal: [{i}, 1.5e-3]", f"{indent}  max_speed: 2.0"]
    text = "name: x\nrobots:\n" + "\n".join(rows) + "\n# done\nplanner: {seed: 3}\n"
    want = _yaml(text)
    monkeypatch.setattr(yaml, "load", None)  # the fast lane must not need YAML for the list
    got = _load_yaml(text)
    assert got == want and repr(got) == repr(want)
    assert got["robots"][7]["start"] == [-7.25, 0] and got["planner"] == {"seed": 3}
