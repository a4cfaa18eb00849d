"""Grouped legs on grid maps (planner.fallback.grouped): complete wherever a
one-at-a-time order exists, every leg one parallel step, certified, and the
driver never keeps a plan dearer than one at a time."""

from __future__ import annotations

import time

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from planner import FieldSettings, Scenario, Workspace, certify, solve
from planner.budget import Budget, Stage
from planner.control.cost import CostModel
from planner.control.plan import chain_controls, chain_legs
from planner.fallback.grouped import CLASS_DIRECTIONS, applicable, plan_grouped
from planner.fallback.prioritized import plan_one_at_a_time
from planner.fallback.roadmap import Roadmap
from planner.errors import DeadlineExceeded

from conftest import work_limits
from test_decoupled import map_scenario, random_map


#: 16 x 16 cells: rooms of 3 x 3 behind one-cell walls, a one-cell door in each wall.
ROOMS = """
@@@@@@@@@@@@@@@@
@...@...@...@...
@...........@...
@...@...@.......
@@@.@.@@@@@.@.@@
@.......@.......
@...@...@...@...
@...@.......@...
@@@.@@.@@@@.@@.@
@...........@...
@...@...@.......
@...@...@...@...
@@.@@.@@@@@.@@@.
@.......@...@...
@...@...@.......
@...@.......@...
"""


def rooms():
    return np.array([[c == "@" for c in row] for row in ROOMS.split()], bool)


def grouped_chain(sc, along=True):
    """The one-at-a-time order, the grouped plan along its paths (or along
    shortest grid paths) and its legs."""
    rm = Roadmap(sc)
    first = plan_one_at_a_time(sc, deadline=time.perf_counter() + 60, roadmap=rm)
    if not first.found:
        return first, None, None
    res = plan_grouped(sc, rm, first.order, budget=Budget(), along=first.paths if along else None)
    return first, res, chain_legs(list(res.configs), sc.max_speeds) if res.found else None


def assert_parallel_legs(sc, res, legs):
    """Every leg is one optimal step: a group of robots moving the same
    number of cells along one class direction, or one robot alone along a
    straight segment (a pulled run), the others parked; starts to goals."""
    assert np.array_equal(res.configs[0], sc.starts) and np.allclose(res.configs[-1], sc.goals)
    directions = [np.array(d, float) / np.hypot(*d) for d in CLASS_DIRECTIONS]
    for leg in legs:
        z = leg.goal - leg.start
        moving = np.flatnonzero(np.hypot(*z.T) > 1e-12)
        assert len(moving)
        assert leg.steps.eta == 1
        if len(moving) == 1:
            continue
        length = np.hypot(*z[moving].T)
        assert np.allclose(length, length[0])  # lockstep: the same distance each
        units = z[moving] / length[:, None]
        assert any(np.allclose(np.abs(units @ d), 1.0) for d in directions)
        diagonal = not np.allclose(units[:, 0] * units[:, 1], 0)
        cells = length[0] / (np.sqrt(2) if diagonal else 1.0)
        assert cells == pytest.approx(np.round(cells))  # whole cells


def test_two_robots_in_parallel_rows_move_in_one_leg():
    blocked = np.zeros((3, 4), bool)
    blocked[1, :] = True
    sc = Scenario.from_arrays([[0.5, 0.5], [0.5, 2.5]], [[3.5, 0.5], [3.5, 2.5]], 0.3,
                              workspace=Workspace(0, 0, 4, 3),
                              obstacles=map_scenario(blocked, 1, 0).obstacles)
    first, res, legs = grouped_chain(sc)
    assert res.found and len(legs) == 1
    assert legs[0].cost == pytest.approx(3.0)  # both at once: half the one-at-a-time 6
    assert certify(sc, chain_controls(legs)).ok


@pytest.mark.parametrize("seed,along", [(0, True), (1, True), (2, False), (3, False)])
def test_crowded_rooms_certify_and_beat_one_at_a_time(seed, along):
    sc = map_scenario(rooms(), robots=16, seed=seed)
    first, res, legs = grouped_chain(sc, along)
    assert first.found and res.found, res.message if res else first.message
    assert_parallel_legs(sc, res, legs)
    controls = chain_controls(legs)
    assert certify(sc, controls).ok
    # many robots move at once: far below moving them in turn along the same paths
    assert controls.total_time < 0.8 * res.serial_cost


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31), st.integers(2, 6), st.booleans())
def test_a_grouped_plan_exists_whenever_one_at_a_time_does(seed, n, along):
    sc = map_scenario(random_map(seed, 8, 8, 0.2), robots=n, seed=seed)
    first, res, legs = grouped_chain(sc, along)
    if not first.found:
        return
    assert res.found, res.message  # waiting, then going along the order's path, always works
    assert_parallel_legs(sc, res, legs)
    controls = chain_controls(legs)
    assert certify(sc, controls).ok
    assert controls.total_time <= res.serial_cost + 1e-9  # never slower than one at a time on its cells


def test_the_work_limit_stops_it_in_its_own_stage():
    sc = map_scenario(rooms(), robots=16, seed=0)
    rm = Roadmap(sc)
    first = plan_one_at_a_time(sc, deadline=time.perf_counter() + 60, roadmap=rm)
    with pytest.raises(DeadlineExceeded) as exc:
        plan_grouped(sc, rm, first.order, budget=Budget.of(work_limit=3))
    assert exc.value.stage is Stage.GROUPED
    budget = Budget.of(work_limit=10**6)
    res = plan_grouped(sc, rm, first.order, budget=budget)
    assert res.found and 0 < budget.spent  # every leg's timing charged work


def test_not_applicable_outside_grid_maps_or_for_large_robots():
    free = Scenario.from_arrays([[0.5, 0.5]], [[2.5, 0.5]], 0.3, workspace=Workspace(0, 0, 3, 3))
    assert applicable(free, Roadmap(free)) == "not a grid map"
    big = map_scenario(rooms(), robots=2, seed=0, radius=0.4)  # 2r > c / sqrt(2)
    assert "too large" in applicable(big, Roadmap(big))
    res = plan_grouped(big, Roadmap(big), [0, 1], budget=Budget())
    assert not res.found and "too large" in res.message


@pytest.mark.slow
def test_solve_keeps_the_cheaper_plan_and_certifies_it():
    sc = map_scenario(rooms(), robots=16, seed=0)
    # more work than the default: the grouped plan's certificate needs its share to fit
    plan = solve(sc, seed=0, **work_limits(12_000))
    again = solve(sc, seed=0, **work_limits(12_000))
    assert plan.success and certify(sc, plan.controls).ok
    # the driver's own one-at-a-time plan (the same roadmap paths and order)
    first = plan_one_at_a_time(sc, deadline=time.perf_counter() + 60, seed=0)
    assert first.found and plan.cost <= first.cost + 1e-9
    assert plan.stats.planner == "grouped" and "grouped legs" in plan.stats.extra["grouped"]
    assert plan.cost < 0.8 * first.cost
    assert np.array_equal(plan.controls.speeds, again.controls.speeds)  # deterministic under work


def test_grouped_legs_the_cost_model_ranks_behind_one_at_a_time_are_not_certified(monkeypatch):
    # Issue 21 (maps/random200/2 at W = 0.5 in bench_cost_model.py): under a
    # slow field the grouped legs' turns between move classes cost more than
    # the one-at-a-time plan, which is kept then; certifying them anyway took
    # work the turning stage needed. The plan kept must not change.
    import planner.fallback.driver as driver

    sc = map_scenario(random_map(7), robots=3, seed=7)
    model = CostModel(max_turn_rate=0.5)
    first, res, legs = grouped_chain(sc)
    grouped = chain_controls(legs)
    assert model.cost(grouped) >= model.cost(first.controls(sc.n_robots))  # else the test shows nothing
    certified = []
    real = driver.certify

    def recording(scenario, controls, **kw):
        certified.append(controls)
        return real(scenario, controls, **kw)

    monkeypatch.setattr(driver, "certify", recording)
    plan = solve(sc.with_settings(field=FieldSettings(max_turn_rate=0.5)), seed=0, **work_limits(1500))
    assert plan.success and plan.stats.planner != "grouped"
    assert certify(plan.scenario, plan.controls).ok
    assert not any(len(c) == len(grouped) and np.array_equal(c.speeds, grouped.speeds)
                   and np.array_equal(c.headings, grouped.headings) for c in certified)
    assert "not certified" in plan.stats.extra["grouped"]


@pytest.mark.slow
def test_under_a_field_the_sweep_still_runs_after_grouped_legs():
    """Grouped legs are never slower than one robot at a time along the same
    cells, so without a field the sweep is skipped after them; under a
    field they may turn more than the sweep's merged legs. bench_cost_model's
    map/3 (three robots on random-32-32-10) at W = 2: the grouped plan
    (9.0 s moving, 6.28 s turning) stopped the driver at 14.35; the sweep
    finds a plan the model ranks cheaper."""
    from planner.problem.generate import generate_map_scenario
    from planner.problem.maps import load_map

    grid = load_map("/work/shared/maps/random-32-32-10.map")
    rng = np.random.default_rng(0)
    for _ in range(4):  # map/3: the fourth draw
        rs = generate_map_scenario(grid, rng, robots=int(rng.integers(2, 7)), local=4)
    sc = Scenario.from_arrays([r["start"] for r in rs], [r["goal"] for r in rs], 0.3,
                              obstacles=grid.obstacles, workspace=grid.workspace,
                              field=FieldSettings(2.0))
    plan = solve(sc, **work_limits())
    assert plan.success and certify(sc, plan.controls).ok
    assert plan.stats.extra["improver"].startswith("sweep")
    assert plan.cost < 14.3
