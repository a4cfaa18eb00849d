"""Per-robot speed limits |v_i| <= b_i: the scaled problem is the unit problem
on z_i / b_i, through steps, search, fallback, certificate, plan files and
feedback."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from planner import Controls, InputError, ScenarioError, optimal_steps, parse_scenario, solve
from planner.certificate import certify
from planner.closedloop.feedback import simulate
from planner.planfile import read_plan, write_plan

from test_steps import independent_perimeter

from conftest import work_flags, work_limits
from forked_cli import run_planner

coords = st.floats(-50, 50, allow_nan=False, width=64).map(lambda v: round(v, 6))  # as test_steps
bounds = st.floats(1e-3, 20, allow_nan=False, width=64).map(lambda v: max(round(v, 3), 1e-3))


def assert_limited_plan(z, b, plan):
    z, b = np.asarray(z, float), np.asarray(b, float)
    scale = max(1.0, float(np.abs(z).max()))
    final = z + (plan.speeds * plan.durations) @ plan.directions if plan.eta else z
    np.testing.assert_allclose(final, 0.0, atol=1e-8 * scale / b.min())
    np.testing.assert_allclose(plan.final_offsets(), 0.0, atol=1e-8 * scale / b.min())
    assert np.all(np.abs(plan.speeds) <= b[:, None] * (1 + 1e-12))
    assert plan.cost == pytest.approx(independent_perimeter(z / b[:, None]) / 4, rel=1e-9,
                                      abs=1e-12 * scale / b.min())
    assert plan.cost >= plan.lower_bound * (1 - 1e-12)
    assert plan.lower_bound == pytest.approx(float(np.max(np.hypot(*z.T) / b)))


@pytest.mark.slow
@settings(max_examples=150, deadline=None)
@given(st.integers(1, 12).flatmap(lambda n: st.tuples(
    hnp.arrays(float, (n, 2), elements=coords), hnp.arrays(float, (n,), elements=bounds))))
def test_scaled_plan_reaches_goals_within_bounds_at_the_scaled_perimeter(zb):
    z, b = zb
    assert_limited_plan(z, b, optimal_steps(z, max_speeds=b))


def test_unit_bounds_give_the_unit_plan_bit_for_bit():
    z = np.random.default_rng(1).normal(size=(30, 2))
    a, b = optimal_steps(z), optimal_steps(z, max_speeds=np.ones(30))
    np.testing.assert_array_equal(a.speeds, b.speeds)
    np.testing.assert_array_equal(a.durations, b.durations)


def test_a_tiny_bound_with_a_large_displacement_is_legal_and_slow():
    z = np.array([[1e6, 0.0], [0.0, 1.0]])
    b = np.array([1e-6, 1.0])
    plan = optimal_steps(z, max_speeds=b)
    assert_limited_plan(z, b, plan)
    assert plan.cost >= 1e12


@pytest.mark.parametrize("bad", [[1.0, 0.0], [1.0, -1.0], [1.0, np.nan], [1.0]])
def test_bad_bounds_are_named(bad):
    with pytest.raises(InputError, match="max_speeds"):
        optimal_steps([[1.0, 0.0], [0.0, 1.0]], max_speeds=bad)


def _two_robot_scenario(b2=0.25, **extra):
    return parse_scenario({"robots": [
        {"start": [0, 0], "goal": [3, 0], "radius": 0.2},
        {"start": [0, 2], "goal": [0, 4], "radius": 0.2, "max_speed": b2}], **extra})


def test_solve_respects_bounds_and_the_certificate_checks_them():
    sc = _two_robot_scenario()
    plan = solve(sc, **work_limits())
    assert plan.status.value == "optimal"
    assert plan.cost == pytest.approx(optimal_steps(sc.displacements, sc.max_speeds).cost)
    assert plan.cost == pytest.approx(independent_perimeter(sc.displacements / sc.max_speeds[:, None]) / 4)
    assert np.all(np.abs(plan.controls.speeds) <= sc.max_speeds * (1 + 1e-12))
    assert certify(sc, plan.controls).ok
    # the unit plan of the same robots drives robot 2 at speed 1 > 0.25: rejected
    fast = optimal_steps(sc.displacements)
    table = Controls(fast.headings, fast.durations, fast.speeds.T)
    cert = certify(sc, table)
    assert not cert.ok and any("robots[1]" in v and "<= 0.25" in v for v in cert.violations)


def test_plan_files_record_and_rederive_max_speed(tmp_path):
    sc = _two_robot_scenario()
    plan = solve(sc, **work_limits())
    path = tmp_path / "plan.json"
    write_plan(plan, path)
    data = json.loads(path.read_text())
    assert [r["max_speed"] for r in data["robots"]] == [1.0, 0.25]
    back = read_plan(path)
    assert back.steps.cost == pytest.approx(plan.steps.cost)
    # a file whose speeds were computed for another bound does not match
    data["robots"][1]["max_speed"] = 0.5
    (tmp_path / "bad.json").write_text(json.dumps(data))
    from planner.errors import PlanFileError
    with pytest.raises(PlanFileError, match="steps"):
        read_plan(tmp_path / "bad.json")


@pytest.mark.parametrize("value,reason", [(0, "must be a finite number > 0, got int 0$"),
                                          (-1, "must be a finite number > 0, got int -1$"),
                                          ("fast", "must be a finite number > 0, got the string 'fast'$"),
                                          (1e-320, "overflows")])
def test_bad_max_speed_names_the_field(value, reason):
    with pytest.raises(ScenarioError, match=rf"robots\[0\]\.max_speed: .*{reason}"):
        parse_scenario({"robots": [{"start": [0, 0], "goal": [1e10, 0], "max_speed": value}]})


def test_waypoint_fallback_respects_bounds():
    # a disk blocks the straight line of the slow robot (as test_waypoints' blocked_line)
    from planner import DiskObstacle, Scenario

    sc = Scenario.from_arrays([[-2.0, 0.05]], [[2.0, -0.05]], 0.1, [DiskObstacle([0.0, 0.0], 0.5)],
                              max_speeds=0.5)
    plan = solve(sc, **work_limits(), seed=3)
    assert plan.status.value == "feasible"
    assert np.all(np.abs(plan.controls.speeds) <= 0.5 * (1 + 1e-12))
    assert certify(sc, plan.controls).ok
    assert plan.cost >= np.hypot(4.0, 0.1) / 0.5 - 1e-9  # at least |z| / b
    for leg in plan.legs:  # each leg optimal for its own displacement at the robot's bound
        ref = optimal_steps(leg.start - leg.goal, sc.max_speeds)
        np.testing.assert_allclose(leg.steps.durations, ref.durations)


@pytest.mark.slow
def test_feedback_reaches_goals_within_bounds():
    sc = _two_robot_scenario(b2=0.5)
    res = simulate(sc, dt=0.01)
    assert res.reached
    assert np.all(np.abs(res.speeds) <= sc.max_speeds * (1 + 1e-12))
    q0 = optimal_steps(sc.displacements, sc.max_speeds).cost
    assert res.time_to_goal == pytest.approx(q0, abs=0.05)


@pytest.mark.slow
def test_cli_plans_a_speed_limited_scenario(tmp_path, write_yaml):
    path = write_yaml("""
        robots:
          - {start: [0, 0], goal: [2, 0], max_speed: 2.0}
          - {start: [0, 1], goal: [0, 2], max_speed: 0.1}
        """)
    out = tmp_path / "plan.json"
    res = run_planner(["plan", path, "-o", out, *work_flags()], timeout=600)
    assert res.returncode == 0, res.stderr
    data = json.loads(out.read_text())
    assert data["optimal_cost"] == pytest.approx(np.hypot(1.0, 10.0))
    bad = write_yaml("robots:\n  - {start: [0, 0], goal: [1, 0], max_speed: 0}\n", "bad.yaml")
    res = run_planner(["plan", bad, "-o", tmp_path / "x.json"])
    assert res.returncode == 2 and "robots[0].max_speed" in res.stderr
    assert not (tmp_path / "x.json").exists()
