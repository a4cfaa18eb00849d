"""Plan files and control CSVs: the contract, round trips, atomic writes."""

from __future__ import annotations

import csv
import dataclasses
import json

import numpy as np
import pytest

from planner import (Controls, PlanFileError, Scenario, Status, certify, load_scenario, read_plan, solve,
                     write_controls_csv, write_plan)
from planner.errors import InputError
from planner.testing import assert_valid_schedule

from conftest import SCENARIOS_DIR, SHIPPED, in_order_plan, work_limits

CONTRACT = {"status", "message", "name", "cost", "optimal_cost", "lower_bound", "worst_case_bound",
            "optimality_gap", "robots", "obstacles", "workspace", "steps", "schedule", "controls",
            "stats", "legs", "waypoints", "field"}


class _Plans(dict):
    """The shipped scenarios' plans, each solved when a test first asks for it."""

    def __missing__(self, name):
        self[name] = plan = solve(load_scenario(SCENARIOS_DIR / f"{name}.yaml"), time_limit=2)
        return plan


@pytest.fixture(scope="module")
def plans():
    return _Plans()


@pytest.mark.slow
@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_round_trip_of_every_shipped_scenario(tmp_path, plans, path):
    plan = plans[path.stem]
    out = tmp_path / "plan.json"
    write_plan(plan, out)
    data = json.loads(out.read_text())
    assert CONTRACT <= set(data)
    assert data["status"] == plan.status.value
    assert [r["name"] for r in data["robots"]] == [r.name for r in plan.scenario.robots]
    if data["field"] is None:
        assert len(data["controls"]) == len(data["schedule"])
    else:  # a turning field: the schedule's rows with rotation rows in between
        turning = [row["turn_rate"] != 0 for row in data["controls"]]
        assert len(turning) - sum(turning) <= len(data["schedule"])
        assert sum(turning) <= len(data["schedule"])  # one rotation before each row at most
        assert data["stats"]["field"]["lower_bound"] == data["optimal_cost"]
    assert all(len(row["speeds"]) == plan.scenario.n_robots for row in data["controls"] + data["steps"])
    assert set(data["stats"]) >= {"planner", "time_s", "collision_checks", "switches", "seed"}
    if data["status"] == "feasible" and not plan.scenario.field:  # waypoint fallback: legs
        assert len(data["legs"]) >= 1 and len(data["waypoints"]) == len(data["legs"]) + 1
        assert data["legs"][0]["start"] == data["waypoints"][0]
    else:
        assert data["legs"] == [] and data["waypoints"] == []

    back = read_plan(out)
    assert back.status is plan.status and back.message == plan.message
    assert back.scenario.name == plan.scenario.name
    np.testing.assert_array_equal(back.scenario.starts, plan.scenario.starts)
    np.testing.assert_array_equal(back.controls.speeds, plan.controls.speeds)
    np.testing.assert_array_equal(back.controls.headings, plan.controls.headings)
    np.testing.assert_array_equal(back.controls.durations, plan.controls.durations)
    assert back.schedule == plan.schedule
    assert back.cost == plan.cost and back.optimal_cost == plan.optimal_cost
    assert_valid_schedule(back)
    assert len(back.scenario.obstacles) == len(plan.scenario.obstacles)


def _plan_file(tmp_path, plans, name="fig1"):
    out = tmp_path / "plan.json"
    write_plan(plans[name], out)
    return out, json.loads(out.read_text())


def test_tampered_steps_are_detected(tmp_path, plans):
    out, data = _plan_file(tmp_path, plans)
    data["steps"][1]["heading"] += 1e-3
    out.write_text(json.dumps(data))
    with pytest.raises(PlanFileError, match=r"steps\[1\]\.heading: .* does not match"):
        read_plan(out)



def test_tampered_steps_message_reads_as_numbers(tmp_path, plans):
    # The message said "(np.float64(2.1505...))": numpy's repr, not a number.
    out, data = _plan_file(tmp_path, plans)
    data["steps"][0]["duration"] += 0.5
    out.write_text(json.dumps(data))
    with pytest.raises(PlanFileError) as exc:
        read_plan(out)
    assert "np." not in str(exc.value) and "does not match" in str(exc.value)


def test_collision_free_status_must_pass_the_certificate(tmp_path):
    out = tmp_path / "plan.json"
    write_plan(in_order_plan(SCENARIOS_DIR / "fig6.yaml"), out)  # in-order: collides
    data = json.loads(out.read_text())
    assert data["status"] == "not_found"
    data["status"] = "optimal"
    out.write_text(json.dumps(data))
    with pytest.raises(PlanFileError, match="certificate rejects"):
        read_plan(out)


@pytest.mark.parametrize("edit,match", [
    (lambda d: d.pop("controls"), "controls: missing"),
    (lambda d: d.update(status="great"), "status: 'great' is not one of optimal, feasible, not_found"),
    (lambda d: d["schedule"][0].update(step=99), r"schedule\[0\]\.step: expected an integer"),
    (lambda d: d["controls"][0].update(speeds=[1.0]), r"controls\[0\]\.speeds: expected a list of 3"),
    (lambda d: d["robots"][0].update(radius=-1), r"embedded scenario: robots\[0\]\.radius: must be a finite number >= 0, got int -1$"),
    (lambda d: d.update(format="other"), "format: expected"),
])
def test_bad_plan_files_name_the_field(tmp_path, plans, edit, match):
    out, data = _plan_file(tmp_path, plans)
    edit(data)
    out.write_text(json.dumps(data))
    with pytest.raises(PlanFileError, match=match):
        read_plan(out)


def test_unreadable_plan_files(tmp_path):
    with pytest.raises(PlanFileError, match="no such file"):
        read_plan(tmp_path / "nope.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(PlanFileError, match="not valid JSON"):
        read_plan(bad)


def test_write_refuses_a_collision_free_status_the_certificate_rejects(tmp_path):
    fake = dataclasses.replace(in_order_plan(SCENARIOS_DIR / "fig6.yaml"), status=Status.OPTIMAL)
    out = tmp_path / "plan.json"
    out.write_text("precious")
    with pytest.raises(InputError, match="certificate rejects"):
        write_plan(fake, out)
    assert out.read_text() == "precious"  # untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.json"]  # no temp file left


def test_writes_leave_no_temp_files_and_replace_atomically(tmp_path, plans):
    out = tmp_path / "plan.json"
    out.write_text("old")
    write_plan(plans["fig3"], out)
    write_controls_csv(plans["fig3"], tmp_path / "c.csv")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.csv", "plan.json"]
    assert json.loads(out.read_text())["name"] == "fig3"


def test_write_into_a_missing_directory_writes_nothing(tmp_path, plans):
    with pytest.raises(InputError, match="does not exist"):
        write_plan(plans["fig1"], tmp_path / "no" / "plan.json")
    assert not (tmp_path / "no").exists()
    with pytest.raises(InputError, match="expected a planner.Plan"):
        write_plan("plan", tmp_path / "p.json")
    assert list(tmp_path.iterdir()) == []


def test_non_finite_numbers_are_not_written(tmp_path, plans):
    plan = plans["fig1"]
    bad = dataclasses.replace(plan, status=Status.NOT_FOUND,
                              stats=dataclasses.replace(plan.stats, time_s=float("nan")))
    with pytest.raises(InputError, match="cannot be written as JSON"):
        write_plan(bad, tmp_path / "p.json")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("name", ["fig1", "fig4", "blocked", "hardware"])
def test_controls_csv(tmp_path, plans, name):
    plan = plans[name]
    out = tmp_path / "c.csv"
    write_controls_csv(plan, out)
    rows = list(csv.reader(out.open()))
    n = plan.scenario.n_robots
    assert rows[0] == ["t_start", "t_end", "heading", "turn_rate"] + [f"v_{i}" for i in range(1, n + 1)]
    table = np.array(rows[1:], dtype=float)
    assert table.shape == (len(plan.controls), 4 + n)
    np.testing.assert_array_equal(table[:, 1] - table[:, 0], np.diff(np.concatenate([[0], table[:, 1]])))
    assert table[0, 0] == 0.0 and table[-1, 1] == pytest.approx(plan.cost, rel=1e-15)
    np.testing.assert_array_equal(table[:, 2], plan.controls.headings)  # exact: repr round trip
    np.testing.assert_array_equal(table[:, 3], plan.controls.turn_rates)
    assert (name == "hardware") == bool(np.any(table[:, 3] != 0))
    np.testing.assert_array_equal(table[:, 4:], plan.controls.speeds)
    assert np.all(table[1:, 0] == table[:-1, 1])


def test_csv_of_a_bare_controls_table(tmp_path):
    out = tmp_path / "c.csv"
    write_controls_csv(Controls([0.5], [2.0], [[1.0, -0.5]]), out)
    assert out.read_text().splitlines() == ["t_start,t_end,heading,turn_rate,v_1,v_2",
                                            "0.0,2.0,0.5,0.0,1.0,-0.5"]


def test_extra_stats_round_trip(tmp_path):
    plan = solve(Scenario.from_arrays([[0, 0]], [[1, 1]]))
    plan = dataclasses.replace(plan, stats=dataclasses.replace(plan.stats, extra={"nodes": np.int64(12), "gap": np.inf}))
    out = tmp_path / "p.json"
    write_plan(plan, out)
    assert json.loads(out.read_text())["stats"]["nodes"] == 12
    assert read_plan(out).stats.extra == {"nodes": 12, "gap": None}


def test_a_failed_write_leaves_the_old_file_and_no_temp(tmp_path, plans, monkeypatch):
    import planner._atomic as atomic  # where write_plan renames its temporary

    out = tmp_path / "plan.json"
    out.write_text("old")

    def broken_replace(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(atomic.os, "replace", broken_replace)
    with pytest.raises(InputError, match="cannot write"):
        write_plan(plans["fig1"], out)
    assert out.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["plan.json"]


def test_a_plan_that_would_not_write_in_time_is_cut_to_its_control_table(tmp_path):
    # The CLI sizes the writing from the plan actually made: with no time
    # left a feasible plan keeps only its control table (which the
    # certificate still judges), and the file reads back as that plan.
    from planner.commands.plan import _fit_for_writing
    from planner.planfile import file_numbers, plan_numbers
    from planner.problem.maps import GridMap

    blocked = np.array([[0, 1, 1, 1], [0, 0, 0, 0], [0, 1, 1, 1], [0, 1, 1, 1]], bool)  # a tunnel swap
    grid = GridMap(blocked)
    sc = Scenario.from_arrays([[0.5, 0.5], [2.5, 2.5]], [[3.5, 2.5], [0.5, 3.5]], 0.3,
                              obstacles=grid.obstacles, workspace=grid.workspace)
    plan = solve(sc, **work_limits(), seed=0)
    assert plan.status.value == "feasible" and plan.legs
    assert _fit_for_writing(plan, False, 60.0) is plan
    small = _fit_for_writing(plan, True, 0.0)
    assert not small.legs and not small.schedule and "legs are not listed" in small.message
    assert plan_numbers(small) < plan_numbers(plan)
    assert plan_numbers(plan, csv=True) - plan_numbers(plan) == len(plan.controls) * (sc.n_robots + 4)
    assert file_numbers(sc, eta=0, rows=0) == 5 * sc.n_robots + 2 * sum(len(o.vertices) for o in sc.obstacles)
    write_plan(small, tmp_path / "p.json")
    back = read_plan(tmp_path / "p.json")
    assert back.status.value == "feasible" and certify(sc, back.controls).ok
    np.testing.assert_allclose(back.controls.speeds, plan.controls.speeds)
