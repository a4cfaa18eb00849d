"""`planner plan` through the real command line, for every shipped scenario and
for every class of bad input."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from planner import Controls, load_scenario
from planner.certificate import certify

from conftest import SCENARIOS_DIR, SHIPPED, work_flags
from forked_cli import run_planner


def run(*args, cwd=None):
    return run_planner(["plan", *args], cwd=cwd)


def controls_from_json(data) -> Controls:
    """The table as a controller would read it, straight from the JSON."""
    rows = data["controls"]
    n = len(data["robots"])
    return Controls([r["heading"] for r in rows], [r["duration"] for r in rows],
                    np.array([r["speeds"] for r in rows], dtype=float).reshape(len(rows), n),
                    [r["turn_rate"] for r in rows])


@pytest.mark.slow
@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_every_shipped_scenario_through_the_cli(tmp_path, path):
    out, out_csv = tmp_path / "plan.json", tmp_path / "controls.csv"
    res = run(path, "-o", out, "--csv", out_csv, *work_flags())  # the verdict depends on the scene alone
    assert res.returncode in (0, 1), res.stderr
    assert res.stderr == ""
    assert len(res.stdout.strip().splitlines()) == 1
    data = json.loads(out.read_text())
    assert res.stdout.startswith(data["status"] + ":")
    assert (res.returncode == 0) == (data["status"] in ("optimal", "feasible"))
    cert = certify(load_scenario(path), controls_from_json(data))
    if data["status"] in ("optimal", "feasible"):
        assert cert.ok, cert.violations
        assert data["cost"] == pytest.approx(sum(r["duration"] for r in data["controls"]))
    if data["status"] == "optimal":
        assert data["cost"] == pytest.approx(data["optimal_cost"], rel=1e-12)
    if data["status"] == "not_found":
        assert data["message"]
        # Its only table is the colliding in-order schedule: no CSV a controller could run.
        assert not out_csv.exists() and "not written" in res.stdout
    else:
        assert out_csv.read_text().splitlines()[0].startswith("t_start,t_end,heading,turn_rate,v_1")


@pytest.mark.timing
@pytest.mark.slow
def test_blocked_is_never_optimal(tmp_path):
    out = tmp_path / "plan.json"
    res = run(SCENARIOS_DIR / "blocked.yaml", "-o", out)
    data = json.loads(out.read_text())
    assert data["status"] != "optimal"
    if data["status"] == "not_found":
        assert res.returncode == 1
        assert "obstacles[0]" in data["message"]
        assert len(data["controls"]) == len(data["schedule"]) >= 1
    else:  # a later waypoint fallback may find a slower plan
        assert res.returncode == 0 and data["cost"] > data["optimal_cost"]


@pytest.mark.timing
def test_seed_and_time_limit_reach_the_plan(tmp_path):
    out = tmp_path / "plan.json"
    res = run(SCENARIOS_DIR / "fig1.yaml", "-o", out, "--seed", 17, "--time-limit", 0.5)
    assert res.returncode == 0, res.stderr
    assert json.loads(out.read_text())["stats"]["seed"] == 17


GOOD = "robots:\n  - {start: [0, 0], goal: [1, 1]}\n"


@pytest.mark.parametrize("content,extra,needle", [
    (None, [], "no such file"),
    (b"", [], "file is empty"),
    (b"\x00\x01\x02\xff\xfe binary", [], "not a text file"),
    (b"\xff\xfe\xfd", [], "not a text file"),
    (b"robots: [oops\n", [], "not valid YAML"),
    (b"- 1\n- 2\n", [], "expected a mapping"),
    (b"hello\n", [], "expected a mapping"),
    (b"robots:\n  - {start: [0, 0], goal: [1, 1], radius: -2}\n", [], "robots[0].radius: must be a finite number >= 0, got int -2"),
    (b"robots:\n  - {start: [0, 0], goal: [1, 1], colour: red}\n", [], "robots[0].colour: unknown key"),
    (b"robots:\n  - {start: [0, 0], goal: [1, 1], radius: 1}\n  - {start: [1, 0], goal: [4, 4], radius: 1}\n",
     [], "robots[0] (r1) and robots[1] (r2) overlap at start"),
    (b"robots:\n  - {start: [0, 0], goal: [1, 1]}\nobstacles:\n  - {center: [3, 3]}\n", [],
     "obstacles[0]: missing 'radius'"),
    (GOOD.encode(), ["--time-limit", "0"], "--time-limit: must be a finite number > 0 (seconds), got float 0.0"),
    (GOOD.encode(), ["--time-limit", "nan"], "--time-limit: must be a finite number > 0 (seconds), got float nan"),
    (GOOD.encode(), ["--time-limit", "abc"],
     "--time-limit: must be a finite number > 0 (seconds), got the string 'abc'"),
    (GOOD.encode(), ["--seed", "-1"], "--seed: must be an integer >= 0 and < 2**64, got int -1"),
    (GOOD.encode(), ["--seed", "1.5"], "--seed: must be an integer >= 0 and < 2**64, got the string '1.5'"),
    (GOOD.encode(), ["--bogus"], "unrecognized arguments"),
])
def test_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path, content, extra, needle):
    scenario = tmp_path / "in.yaml"
    if content is not None:
        scenario.write_bytes(content)
    out, out_csv = tmp_path / "plan.json", tmp_path / "c.csv"
    res = run(scenario, "-o", out, "--csv", out_csv, *extra)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert needle in lines[0]
    assert "Traceback" not in res.stderr and res.stdout == ""
    assert not out.exists() and not out_csv.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == (["in.yaml"] if content is not None else [])


def test_bad_input_leaves_an_existing_plan_untouched(tmp_path):
    scenario = tmp_path / "in.yaml"
    scenario.write_text("robots:\n  - {start: [0, 0], goal: [1, 1], radius: -1}\n")
    out = tmp_path / "plan.json"
    out.write_text("previous plan")
    res = run(scenario, "-o", out)
    assert res.returncode == 2
    assert out.read_text() == "previous plan"


@pytest.mark.parametrize("target,needle", [
    ("missing_dir/plan.json", "does not exist"),
    (".", "is a directory"),
])
def test_bad_output_path(tmp_path, target, needle):
    scenario = tmp_path / "in.yaml"
    scenario.write_text(GOOD)
    res = run(scenario, "-o", target, cwd=tmp_path)
    assert res.returncode == 2
    assert needle in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "missing_dir").exists()


def test_csv_must_differ_from_the_plan_file(tmp_path):
    scenario = tmp_path / "in.yaml"
    scenario.write_text(GOOD)
    res = run(scenario, "-o", tmp_path / "p.json", "--csv", tmp_path / "p.json")
    assert res.returncode == 2 and "--csv" in res.stderr
    assert not (tmp_path / "p.json").exists()


def test_missing_output_option(tmp_path):
    res = run(SCENARIOS_DIR / "fig1.yaml")
    assert res.returncode == 2
    assert len(res.stderr.strip().splitlines()) == 1 and "-o" in res.stderr


@pytest.mark.slow
def test_plot_time_is_reported_apart_from_the_limit(tmp_path):
    res = run(SCENARIOS_DIR / "fig1.yaml", "-o", tmp_path / "p.json", "--plot", tmp_path / "f.png")
    assert res.returncode in (0, 1), res.stderr
    assert (tmp_path / "f.png").stat().st_size > 0
    m = re.search(r"([\d.e+-]+) s of the 5 s limit \(read ([\d.e+-]+), solve ([\d.e+-]+), "
                  r"write ([\d.e+-]+)\), plot ([\d.e+-]+) s ->", res.stdout)
    assert m, res.stdout
    total, read, solve, write, plot = map(float, m.groups())
    # drawing a figure (matplotlib) takes far longer than writing fig1's small
    # plan file: the plot is not counted as writing, nor in the limit's total
    assert write < plot
    assert total < read + solve + write + plot
