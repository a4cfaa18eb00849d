"""The waypoint fallback (issue 8): certified feasible plans when no optimal
collision-free schedule exists, made of legs that are each optimal."""

import json

import numpy as np
import pytest

from planner import DiskObstacle, Scenario, Status, certify, optimal_steps, read_plan, solve, write_plan
from planner.control.plan import Controls
from planner.testing import assert_certified

from conftest import SCENARIOS_DIR, work_flags, work_limits
from forked_cli import run_planner


#: Work limits for the tests that run the waypoint fallback to the end: the
#: anytime loop improves the chain until the work is spent, so at the default
#: (3000) a test takes about 2 s; at 1000 it finds and improves a chain several
#: times (the edit loop), and `make test` runs both.
WORKS = [pytest.param(1000, id="work1000"), pytest.param(None, id="default", marks=pytest.mark.slow)]


def blocked_line(radius=0.1, obstacle=0.5):
    """One robot whose straight line to its goal crosses a disk obstacle."""
    return Scenario.from_arrays([[-2.0, 0.05]], [[2.0, -0.05]], radius,
                                [DiskObstacle([0.0, 0.0], obstacle)])


def crossing_pair():
    """Two robots swapping through an obstacle in the middle."""
    return Scenario.from_arrays([[-2.0, 0.0], [2.0, 0.3]], [[2.0, 0.0], [-2.0, 0.3]], 0.2,
                                [DiskObstacle([0.0, 0.15], 0.4)])


def assert_chain(plan):
    sc = plan.scenario
    assert plan.status is Status.FEASIBLE
    assert_certified(plan)
    legs = plan.legs
    assert len(legs) >= 2 and len(plan.waypoints) == len(legs) + 1
    np.testing.assert_array_equal(legs[0].start, sc.starts)
    np.testing.assert_allclose(legs[-1].goal, sc.goals)
    for a, b in zip(legs, legs[1:]):
        np.testing.assert_array_equal(a.goal, b.start)
    for leg in legs:
        # each leg is optimal for its own displacement: its steps are the hull's
        ref = optimal_steps(leg.start - leg.goal)
        np.testing.assert_allclose(leg.steps.durations, ref.durations)
        per_step = np.zeros(leg.steps.eta)
        for p in leg.schedule:
            per_step[p.step] += p.duration
        np.testing.assert_allclose(per_step, leg.steps.durations, rtol=1e-12)
    tables = [Controls.from_schedule(leg.steps, leg.schedule) for leg in legs]
    np.testing.assert_array_equal(plan.controls.headings, np.concatenate([t.headings for t in tables]))
    assert [p.leg for p in plan.schedule] == sorted(p.leg for p in plan.schedule)
    assert plan.cost == pytest.approx(sum(leg.cost for leg in legs))
    assert plan.cost > plan.optimal_cost
    assert plan.optimality_gap == pytest.approx(plan.cost / plan.optimal_cost - 1)
    hist = plan.stats.extra["gap_history"]
    gaps = [g for _, g in hist]
    assert gaps == sorted(gaps, reverse=True) and gaps[-1] == pytest.approx(plan.optimality_gap)
    times = [t for t, _ in hist]
    assert times == sorted(times)


@pytest.mark.parametrize("work", WORKS)
@pytest.mark.parametrize("make", [blocked_line, crossing_pair])
def test_blocked_instances_get_a_certified_feasible_plan(make, work):
    sc = make()
    assert solve(sc, optimal_only=True, **work_limits()).status is Status.NOT_FOUND
    plan = solve(sc, seed=1, **work_limits(work))
    assert_chain(plan)


def test_optimal_only_turns_the_fallback_off():
    plan = solve(blocked_line(), optimal_only=True, **work_limits())
    assert plan.status is Status.NOT_FOUND and not plan.legs
    assert "proved impossible" in plan.message


def test_optimal_plans_do_not_use_the_fallback():
    sc = Scenario.from_arrays([[0.0, 0.0], [3.0, 0.0]], [[1.0, 1.0], [3.0, 2.0]], 0.1)
    plan = solve(sc, **work_limits())
    assert plan.status is Status.OPTIMAL and not plan.legs
    assert plan.optimality_gap == 0.0


def test_feasible_plan_file_round_trips(tmp_path):
    plan = solve(blocked_line(), seed=3, **work_limits())
    out = tmp_path / "p.json"
    write_plan(plan, out)
    data = json.loads(out.read_text())
    assert data["status"] == "feasible"
    assert data["optimality_gap"] == pytest.approx(plan.optimality_gap)
    assert len(data["legs"]) == len(plan.legs) and len(data["waypoints"]) == len(plan.legs) + 1
    assert {r["leg"] for r in data["schedule"]} == set(range(len(plan.legs)))
    back = read_plan(out)
    assert back.status is Status.FEASIBLE and len(back.legs) == len(plan.legs)
    np.testing.assert_array_equal(back.controls.speeds, plan.controls.speeds)
    assert_chain(back)
    # tampering with a leg's geometry is caught against its recomputed steps
    data["legs"][0]["steps"][0]["duration"] *= 1.01
    out.write_text(json.dumps(data))
    with pytest.raises(Exception, match=r"legs\[0\]\.steps\[0\]\.duration"):
        read_plan(out)


def test_cli_blocked_feasible_then_optimal_only(tmp_path):
    out = tmp_path / "plan.json"
    cmd = ["plan", SCENARIOS_DIR / "blocked.yaml", "-o", out, *work_flags()]
    res = run_planner(cmd)
    assert res.returncode == 0, res.stderr
    data = json.loads(out.read_text())
    assert data["status"] == "feasible" and data["cost"] > data["optimal_cost"]
    res = run_planner(cmd + ["--optimal-only"])
    assert res.returncode == 1
    data = json.loads(out.read_text())
    assert data["status"] == "not_found" and "obstacles[0]" in data["message"]


def test_the_certificate_rejects_a_chain_with_a_broken_leg():
    plan = solve(blocked_line(), **work_limits())
    # dropping the last leg leaves the robot short of its goal
    legs = plan.legs[:-1]
    table = Controls.concatenate(Controls.from_schedule(l.steps, l.schedule) for l in legs)
    assert not certify(plan.scenario, table).ok


def test_assert_valid_schedule_checks_leg_by_leg():
    import dataclasses

    from planner.testing import assert_valid_schedule

    plan = solve(blocked_line(), **work_limits())
    assert_valid_schedule(plan)
    bad = dataclasses.replace(plan, schedule=plan.schedule[:-1])
    with pytest.raises(AssertionError, match="leg"):
        assert_valid_schedule(bad)


@pytest.mark.parametrize("work", WORKS)
def test_an_optimal_search_that_times_out_leaves_time_for_the_fallback(monkeypatch, work):
    """The first search (the direct problem) finds and proves nothing until its
    budget is spent; the fallback must still get the rest of the limit."""
    import dataclasses

    import planner.coordination.search as search_module
    import planner.optimal as optimal_module
    from planner.budget import OPTIMAL_SHARE

    real, calls = search_module.search, []

    def as_timeout(result):
        return dataclasses.replace(result, status=search_module.SearchStatus.TIMEOUT,
                                   corners=np.zeros((0, result.corners.shape[1])), schedule=())

    def first_times_out(space, *, budget, seed, **kw):
        calls.append(budget.initial.work)
        if len(calls) == 1:
            budget.charge(int(budget.work_left))  # spends its whole slice
            return as_timeout(real(space, time_limit=1e-3, seed=seed, **kw))
        return real(space, budget=budget, seed=seed, **kw)

    monkeypatch.setattr(optimal_module, "search", first_times_out)  # where the optimal stage calls it
    limits = work_limits(work)
    plan = solve(crossing_pair(), seed=1, **limits)
    assert calls[0] <= OPTIMAL_SHARE * limits["work_limit"] + 1e-9
    assert plan.status is Status.FEASIBLE, plan.message
    assert "timed out" in plan.stats.extra["optimal_search"]
    assert_chain(plan)


@pytest.mark.parametrize("work", WORKS)
def test_a_fallback_that_returns_late_still_gets_its_chain_certified(monkeypatch, work):
    """On a loaded machine the anytime fallback can hand back its chain a few
    tens of milliseconds after its own limit, eating the certificate's
    reserve: `plan blocked.yaml --time-limit 2` (shifted by 1e3) then said
    "the waypoint plan was found but timed out ... in the certificate" and
    threw the found chain away. The chain must still be certified (here the
    fallback overspends the whole work limit)."""
    import planner.fallback.driver as driver_module
    import planner.fallback.waypoints as waypoints_module
    import planner.pipeline as pipeline_module

    real = waypoints_module.plan_through_waypoints

    def late(*args, budget, **kw):
        found = real(*args, budget=budget, **kw)
        budget.charge(int(budget.work_left) + 10_000)  # past the whole limit
        return found

    monkeypatch.setattr(pipeline_module, "plan_through_waypoints", late)  # where solve() calls them
    monkeypatch.setattr(pipeline_module, "plan_fallback",  # straight to the waypoints
                        lambda *a, **kw: driver_module.FallbackResult(None, "skipped"))
    plan = solve(blocked_line(), seed=1, **work_limits(work))
    assert plan.status is Status.FEASIBLE, plan.message
    assert plan.stats.planner == "waypoints" and plan.stats.extra["stopped_by"] == "work"
    assert_chain(plan)
