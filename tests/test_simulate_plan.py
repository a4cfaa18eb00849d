"""``planner simulate --policy open-loop --plan PLAN.json`` replays that
plan's controls as planned; without ``--plan`` open loop solves the scenario
first. A plan for another scenario, or ``--plan`` with another policy, is bad
input (exit 2, one line, nothing written)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from planner import load_scenario, simulate, write_plan
from planner.cli import main

from conftest import SCENARIOS_DIR, in_order_plan

FIG6 = SCENARIOS_DIR / "fig6.yaml"


@pytest.fixture
def in_order_file(tmp_path):
    """fig6 with the paper's in-order schedule: optimal cost, but it collides,
    unlike the plan ``planner.solve`` finds."""
    path = tmp_path / "in" / "in_order.json"
    path.parent.mkdir()
    write_plan(in_order_plan(FIG6), path)
    return path


def _run(tmp_path, *args) -> dict:
    out = tmp_path / "sim.json"
    assert main(["simulate", str(FIG6), "--policy", "open-loop", "-o", str(out), *args]) == 0
    return json.loads(out.read_text())


@pytest.mark.slow
def test_open_loop_replays_the_given_plan_not_a_new_one(tmp_path, in_order_file):
    given = _run(tmp_path, "--plan", str(in_order_file))
    solved = _run(tmp_path)
    assert given["parameters"]["controls"] == "given" and solved["parameters"]["controls"] == "solved"
    # The in-order table collides on fig6; the solved plan does not.
    assert given["contacts"]["count"] > 0 and given["first_collision"] is not None
    assert solved["contacts"]["count"] == 0
    # Replayed exactly: the same run as the library's simulate with those controls.
    plan = in_order_plan(FIG6)
    lib = simulate(load_scenario(FIG6), "open-loop", controls=plan.controls)
    assert given["plan_cost"] == pytest.approx(plan.controls.total_time, rel=1e-12)
    np.testing.assert_allclose(given["trajectory"]["positions"], lib.positions, rtol=0, atol=1e-12)
    np.testing.assert_allclose(given["trajectory"]["positions"][-1], plan.scenario.goals, atol=1e-9)


@pytest.mark.parametrize("args, match", [
    (["--policy", "feedback", "--plan", "{plan}"], "--plan: only with --policy open-loop"),
    (["--policy", "replan", "--plan", "{plan}"], "--plan: only with --policy open-loop"),
    (["--policy", "open-loop", "--plan", "{tmp}/missing.json"], "missing.json"),
    (["--policy", "open-loop", "--plan", "{other}"], "--plan: "),
])
def test_bad_plan_exits_2_and_writes_nothing(tmp_path, capsys, in_order_file, args, match):
    other = tmp_path / "in" / "fig1.json"
    assert main(["plan", str(SCENARIOS_DIR / "fig1.yaml"), "-o", str(other)]) == 0
    capsys.readouterr()
    fill = {"plan": str(in_order_file), "tmp": str(tmp_path), "other": str(other)}
    rc = main(["simulate", str(FIG6), "-o", str(tmp_path / "sim.json"),
               *[a.format(**fill) for a in args]])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and match in err[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in"]


def test_a_plan_for_other_starts_is_refused(tmp_path, capsys, write_yaml):
    """Same robot count, one start moved: not this scenario's plan."""
    plan_file = tmp_path / "p.json"
    assert main(["plan", str(SCENARIOS_DIR / "gap_swap.yaml"), "-o", str(plan_file)]) == 0
    data = json.loads(plan_file.read_text())
    robots = [{"start": [float(c) for c in r["start"]], "goal": [float(c) for c in r["goal"]],
               "radius": r["radius"]} for r in data["robots"]]
    robots[1]["start"][0] += 1e-3 * max(1.0, abs(robots[1]["start"][0]))
    moved = write_yaml(json.dumps({"robots": robots, "obstacles": data["obstacles"]}), "moved.yaml")
    capsys.readouterr()
    assert main(["simulate", str(moved), "--policy", "open-loop", "--plan", str(plan_file),
                 "-o", str(tmp_path / "sim.json")]) == 2
    err = capsys.readouterr().err
    assert "--plan:" in err and "robots[1] start" in err
    assert not (tmp_path / "sim.json").exists()


def test_the_plan_file_is_not_overwritten_by_the_result(tmp_path, capsys, in_order_file):
    before = in_order_file.read_bytes()
    rc = main(["simulate", str(FIG6), "--policy", "open-loop", "--plan", str(in_order_file),
               "-o", str(in_order_file)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and err[0].startswith("planner: error: -o:") and "--plan file" in err[0]
    assert in_order_file.read_bytes() == before
