"""Roadmap paths, one-at-a-time plans, the path lower bound and the anytime
fallback stage of solve(): invariants, not numbers."""

from __future__ import annotations

import time

import numpy as np
import pytest
import shapely
from hypothesis import given, settings, strategies as st

from planner import Scenario, Workspace, certify, parse_scenario, read_plan, solve, write_plan
from planner.fallback.driver import plan_fallback
from planner.fallback.bounds import path_lower_bounds
from planner.problem.generate import generate_map_scenario
from planner.problem.maps import GridMap
from planner.fallback.prioritized import plan_one_at_a_time
from planner.fallback.roadmap import Roadmap
from planner.optimal import solve_optimal

from conftest import work_limits


def map_scenario(blocked, robots, seed, local=None, radius=0.3):
    grid = GridMap(np.asarray(blocked, bool))
    rs = generate_map_scenario(grid, np.random.default_rng(seed), robots=robots, local=local,
                               radius=radius)
    return Scenario.from_arrays([r["start"] for r in rs], [r["goal"] for r in rs], radius,
                                obstacles=grid.obstacles, workspace=grid.workspace)


def random_map(seed, h=10, w=10, density=0.2):
    blocked = np.random.default_rng(seed).random((h, w)) < density
    return blocked


def assert_path_clear(sc, i, points, others=()):
    r = sc.radii[i]
    line = shapely.LineString(points) if len(points) > 1 else shapely.Point(points[0])
    for o in sc.polygon_obstacles:
        assert shapely.distance(line, shapely.Polygon(o.vertices)) >= r * (1 - 1e-9)
    ws = sc.workspace
    assert points[:, 0].min() - r >= ws.xmin - 1e-9 and points[:, 0].max() + r <= ws.xmax + 1e-9
    assert points[:, 1].min() - r >= ws.ymin - 1e-9 and points[:, 1].max() + r <= ws.ymax + 1e-9
    for c, rc in others:
        assert shapely.distance(line, shapely.Point(c)) >= (r + rc) * (1 - 1e-9)


@pytest.mark.slow
@settings(max_examples=15, deadline=None)
@given(st.integers(0, 2**31))
def test_roadmap_paths_avoid_the_inflated_obstacles_and_bound_the_lower_bound(seed):
    sc = map_scenario(random_map(seed), robots=3, seed=seed)
    rm = Roadmap(sc)
    lengths = []
    for i in range(sc.n_robots):
        path = rm.shortest_path(i)
        if path is None:
            lengths.append(np.inf)
            continue
        pts = path.points
        assert np.allclose(pts[0], sc.starts[i]) and np.allclose(pts[-1], sc.goals[i])
        assert path.length == pytest.approx(np.hypot(*np.diff(pts, axis=0).T).sum())
        assert_path_clear(sc, i, pts)
        lengths.append(path.length)
    lb = path_lower_bounds(sc, lengths, deadline=time.perf_counter() + 10, robots=range(3))
    z = np.hypot(*sc.displacements.T)
    assert np.all(lb >= z - 1e-12)
    assert np.all(lb <= np.array(lengths) * (1 + 1e-9))


def test_lower_bound_is_the_exact_shortest_path_around_a_wall():
    # A point robot around a wall: two segments over the corners and one along the top.
    wall = [[1.0, -1.0], [2.0, -1.0], [2.0, 1.0], [1.0, 1.0]]
    from planner import PolygonObstacle

    sc = Scenario.from_arrays([[0.0, 0.0]], [[3.0, 0.0]], 0.0, obstacles=[PolygonObstacle(wall)])
    lb = path_lower_bounds(sc, [np.inf], deadline=time.perf_counter() + 5)
    assert lb[0] == pytest.approx(2 * np.sqrt(2) + 1)
    # With a radius the relaxed (inscribed) inflation still gives a bound below
    # the roadmap path and above the point-robot distance.
    sc2 = Scenario.from_arrays([[-1.0, 0.0]], [[4.0, 0.0]], 0.3, obstacles=[PolygonObstacle(wall)],
                               workspace=Workspace(-2, -3, 5, 3))
    path = Roadmap(sc2).shortest_path(0)
    lb2 = path_lower_bounds(sc2, [path.length], deadline=time.perf_counter() + 5)
    assert 2 * np.hypot(2, 1) + 1 < lb2[0] <= path.length


def swap_in_tunnel():
    """A corridor with a side pocket: no optimal plan, a one-at-a-time one."""
    blocked = np.array([[0, 1, 1, 1], [0, 0, 0, 0], [0, 1, 1, 1], [0, 1, 1, 1]], bool)
    grid = GridMap(blocked)
    return Scenario.from_arrays([[0.5, 0.5], [2.5, 2.5]], [[3.5, 2.5], [0.5, 3.5]], 0.3,
                                obstacles=grid.obstacles, workspace=grid.workspace)


def test_one_at_a_time_plans_are_certified_and_move_one_robot_per_row():
    cases = [swap_in_tunnel()] + [map_scenario(random_map(s, 8, 8, 0.15), 5, s) for s in range(4)]
    found = 0
    for sc in cases:
        res = plan_one_at_a_time(sc, deadline=time.perf_counter() + 10, seed=1)
        if not res.found:
            continue
        found += 1
        ctl = res.controls(sc.n_robots)
        cert = certify(sc, ctl)
        assert cert.ok, cert.violations
        assert np.all((ctl.speeds != 0).sum(axis=1) == 1)
        assert sorted(res.order) == list(range(sc.n_robots))
        assert ctl.total_time == pytest.approx(res.cost)
        # each robot moves only during its own turn, start to goal in one go
        who = np.argmax(ctl.speeds != 0, axis=1)
        turns = [int(w) for k, w in enumerate(who) if k == 0 or who[k - 1] != w]
        assert turns == [i for i in res.order if res.paths[i].length > 0]
    assert found >= 3


@pytest.mark.slow
def test_solve_falls_back_to_a_certified_plan_that_reports_its_bounds(tmp_path):
    sc = swap_in_tunnel()
    assert not solve_optimal(sc, **work_limits()).success
    plan = solve(sc, **work_limits(), seed=0)
    assert plan.status.value == "feasible"
    assert plan.stats.extra["one_at_a_time"] is True
    assert certify(sc, plan.controls).ok
    assert plan.lower_bound >= plan.optimal_cost
    assert plan.lower_bound >= plan.path_bound > 0
    assert plan.cost >= plan.lower_bound
    assert plan.cost <= plan.stats.extra["one_at_a_time_cost"] + 1e-9
    out = tmp_path / "plan.json"
    write_plan(plan, out)
    back = read_plan(out)
    assert back.path_bound == plan.path_bound and back.lower_bound == plan.lower_bound
    assert back.lower_bound_gap == pytest.approx(plan.cost / plan.lower_bound - 1)


def test_no_one_at_a_time_plan_is_reported_not_invented():
    # Two robots swapping ends of a one-cell corridor with no pocket.
    blocked = np.array([[1, 1, 1, 1], [0, 0, 0, 0], [1, 1, 1, 1]], bool)
    grid = GridMap(blocked)
    sc = Scenario.from_arrays([[0.5, 1.5], [3.5, 1.5]], [[3.5, 1.5], [0.5, 1.5]], 0.3,
                              obstacles=grid.obstacles, workspace=grid.workspace)
    failed = solve_optimal(sc, **work_limits())
    res = plan_fallback(sc, failed, deadline=time.perf_counter() + 2, seed=0)
    assert res.plan is None and "one-at-a-time" in res.message


class _Deadline:
    """A deadline that passes when told to (compared with perf_counter() values)."""

    passed = False

    def __lt__(self, now):  # now > deadline
        return self.passed

    def __gt__(self, now):  # now < deadline
        return not self.passed


def test_time_out_before_the_first_order_says_so(monkeypatch):
    import planner.fallback.prioritized as prioritized

    sc = Scenario.from_arrays([[0.5, 0.5], [0.5, 1.5]], [[2.5, 1.5], [2.5, 0.5]], 0.4,
                              workspace=Workspace(0, 0, 3, 2))
    deadline = _Deadline()
    first_order = prioritized._first_order

    def then_time_runs_out(*args):
        deadline.passed = True
        return first_order(*args)

    monkeypatch.setattr(prioritized, "_first_order", then_time_runs_out)
    res = plan_one_at_a_time(sc, deadline=deadline, roadmap=Roadmap(sc))
    assert not res.found and res.orders_tried == 0
    assert res.message == "timed out after the free paths, before trying a one-at-a-time order"


def test_sweep_refuses_a_first_plan_with_a_robot_without_a_path():
    from planner.errors import InputError
    from planner.fallback.sweep import sweep_legs

    swap = Scenario.from_arrays([[0.5, 0.5], [2.5, 0.5]], [[2.5, 0.5], [0.5, 0.5]], 0.4,
                                workspace=Workspace(0, 0, 3, 2))  # each goal is the other's start
    rm = Roadmap(swap)
    first = plan_one_at_a_time(swap, deadline=time.perf_counter() + 10, roadmap=rm)
    assert not first.found
    with pytest.raises(InputError, match="not a found one-at-a-time plan"):
        sweep_legs(swap, first, rm, deadline=time.perf_counter() + 10, seed=0, target=0.0,
                   incumbent=float("inf"))


@pytest.mark.slow
def test_sweep_moves_many_robots_at_once_and_never_costs_more():
    from planner.control.plan import chain_controls
    from planner.fallback.sweep import sweep_legs

    blocked = np.zeros((8, 8), bool)
    blocked[3:5, 2:6] = True  # a block in the middle
    sc = map_scenario(blocked, robots=4, seed=3)
    rm = Roadmap(sc)
    first = plan_one_at_a_time(sc, deadline=time.perf_counter() + 10, seed=0, roadmap=rm)
    assert first.found
    res = sweep_legs(sc, first, rm, deadline=time.perf_counter() + 20, seed=0, target=0.0,
                     incumbent=first.cost)
    assert res.configs is not None, res.summary
    assert res.cost < first.cost
    np.testing.assert_array_equal(res.configs[0], sc.starts)
    np.testing.assert_allclose(res.configs[-1], sc.goals)
    assert max(int(np.sum(np.any(leg.start != leg.goal, axis=1))) for leg in res.legs) >= 2
    ctl = chain_controls(res.legs)
    assert certify(sc, ctl).ok
    assert ctl.total_time == pytest.approx(res.cost)


@pytest.mark.parametrize("cut", [1, 3, 6])
def test_a_sweep_cut_short_finishes_one_at_a_time_and_stays_certified(monkeypatch, cut):
    """The yielding rule: wherever the sweep stops, moving the rest one robot
    at a time along the same paths (no search) is collision-free."""
    import planner.fallback.sweep as sweep
    from planner.control.plan import chain_controls

    sc = map_scenario(random_map(5, 10, 10, 0.15), robots=6, seed=5)
    rm = Roadmap(sc)
    first = plan_one_at_a_time(sc, deadline=time.perf_counter() + 10, seed=0, roadmap=rm)
    assert first.found
    real, calls = sweep._LegSearches.leg, []

    def leg(self, a, b):
        found = real(self, a, b) if len([c for c in calls if c]) < cut else None
        calls.append(found is not None)
        return found

    monkeypatch.setattr(sweep._LegSearches, "leg", leg)
    monkeypatch.setattr(sweep, "MIN_DELTA", sweep.START_DELTA)  # give up at the first refusal
    res = sweep.sweep_legs(sc, first, rm, deadline=time.perf_counter() + 20, seed=0, target=0.0,
                           incumbent=np.inf)
    assert res.configs is not None and "the rest one at a time" in res.summary
    assert certify(sc, chain_controls(res.legs)).ok
    np.testing.assert_allclose(res.configs[-1], sc.goals)


def test_the_fallback_stage_honours_per_robot_speed_limits():
    # The tunnel swap with one slow robot: the one-at-a-time rows run each
    # robot at its own top speed, and the path bound is L_i / b_i.
    base = swap_in_tunnel()
    sc = Scenario.from_arrays(base.starts, base.goals, 0.3, obstacles=base.obstacles,
                              workspace=base.workspace, max_speeds=[1.0, 0.25])
    res = plan_one_at_a_time(sc, deadline=time.perf_counter() + 10, seed=1)
    assert res.found
    ctl = res.controls(sc.n_robots)
    assert certify(sc, ctl).ok
    assert np.abs(ctl.speeds).max(axis=0).tolist() == [1.0, 0.25]
    assert ctl.total_time == pytest.approx(res.paths[0].length + res.paths[1].length / 0.25)
    plan = solve(sc, **work_limits(), seed=0)
    assert plan.status.value == "feasible" and certify(sc, plan.controls).ok
    bounds = path_lower_bounds(sc, [np.inf, np.inf], deadline=time.perf_counter() + 5)
    assert plan.path_bound == pytest.approx(max(bounds[0], bounds[1] / 0.25))
    assert plan.cost >= plan.lower_bound >= plan.path_bound


def test_a_certified_improvement_no_faster_than_the_first_plan_is_declined(monkeypatch):
    # The sweep's own cost can round below the incumbent while the certified
    # table is not faster: the stage keeps the first plan and says why (it
    # used to read the empty violation list and raise IndexError).
    import planner.fallback.driver as driver
    import planner.fallback.sweep as sweep
    from planner.control.plan import chain_legs, one_at_a_time_configs

    def same_plan(scenario, first, roadmap, **kw):
        configs = one_at_a_time_configs(scenario, first.moves)
        legs = chain_legs(configs, scenario.max_speeds)
        return sweep.SweepResult(tuple(configs), legs, kw["incumbent"] * (1 - 1e-15), 0, "same")

    sc = swap_in_tunnel()
    monkeypatch.setattr(driver, "sweep_legs", same_plan)  # where the driver calls it
    plan = solve(sc, **work_limits(), seed=0)
    assert plan.status.value == "feasible" and certify(sc, plan.controls).ok
    assert plan.stats.extra["improver"].startswith("same")


def test_the_index_order_is_tried_right_after_the_priority_orders(monkeypatch):
    # The first orders (the free paths' precedence, then the priority order)
    # may fail (or use their share of the time): the plain index order comes
    # next, before any reshuffled order.
    import planner.fallback.prioritized as pr

    sc = map_scenario(random_map(5, 10, 10, 0.15), robots=6, seed=5)
    real, seen = pr._greedy, []

    def greedy(roadmap, state, free, blockers, h, deadline, *units):  # units: the work a path costs
        seen.append([int(i) for i in state.order])
        if len(seen) <= 2:
            state.pending = [int(state.order[0])]
            return False
        return real(roadmap, state, free, blockers, h, deadline, *units)

    monkeypatch.setattr(pr, "_greedy", greedy)
    res = pr.plan_one_at_a_time(sc, deadline=time.perf_counter() + 30, seed=0)
    assert res.found and res.orders_tried == 3
    assert seen[2] == list(range(sc.n_robots))
    assert certify(sc, res.controls(sc.n_robots)).ok


#: clusters/1-speeds of benchmarks/bench_cost_model.py (bench_hardware.py's
#: clusters family, seed 0): 8 robots of different speeds, 3 disks; no
#: optimal schedule (the start is trapped), so one at a time, then the sweep.
CLUSTERS_1_SPEEDS = {
    "robots": [{"name": f"r{i + 1}", "start": s, "goal": g, "radius": 0.15, "max_speed": b}
               for i, (s, g, b) in enumerate([
                   ([7.99598, 7.757049], [4.618739, 5.428396], 0.399),
                   ([4.626778, 2.812643], [2.583577, 5.596685], 0.723),
                   ([3.716353, 6.581935], [3.88136, 2.684132], 0.924),
                   ([7.030776, 7.548207], [3.575803, 6.942547], 0.812),
                   ([3.828942, 2.684166], [2.13349, 6.008404], 0.349),
                   ([3.521758, 6.96843], [4.237329, 1.721572], 0.533),
                   ([7.81807, 8.404714], [3.895775, 5.772597], 1.434),
                   ([5.058158, 3.103521], [3.354859, 6.550364], 0.495)])],
    "obstacles": [{"center": [0.503209, 5.745909], "radius": 0.336329},
                  {"center": [9.379131, 1.385301], "radius": 0.395555},
                  {"center": [6.243225, 6.953085], "radius": 0.674378}],
    "workspace": [0.0, 0.0, 10.0, 10.0],
}


@pytest.mark.parametrize("field, before", [
    (None, 17.869),
    pytest.param({"max_turn_rate": 2.0}, 31.114, marks=pytest.mark.slow, id="W=2")])
def test_the_sweep_of_clusters_1_speeds_costs_no_more_than_at_8aeb9ee(field, before):
    # Issue 21: without a field and switch cost 0, no benchmark plan may cost
    # more than at 8aeb9ee (``before``, under the default work limit). The
    # precedence order (14c1d28) and the count order give one-at-a-time plans
    # of one duration, but the sweep along the precedence order merged worse
    # (22.949; W = 2: 38.592): the count order's plan is kept when it takes
    # no longer.
    sc = parse_scenario(dict(CLUSTERS_1_SPEEDS, **({"field": field} if field else {})))
    plan = solve(sc, **work_limits(), seed=0)
    assert plan.status.value == "feasible" and plan.stats.planner == "prioritized+sweep"
    assert certify(sc, plan.controls).ok
    assert plan.cost <= before + 1e-3


def test_of_two_first_orders_of_one_duration_the_count_order_is_kept():
    import planner.fallback.prioritized as pr

    sc = parse_scenario(CLUSTERS_1_SPEEDS)
    roadmap = Roadmap(sc)
    res = plan_one_at_a_time(sc, deadline=time.perf_counter() + 30, roadmap=roadmap)
    free = list(res.free_paths)
    count = pr._first_order(roadmap, free, sc)
    precedence = pr._precedence_order(roadmap.blockers(np.arange(sc.n_robots), free), sc.n_robots)
    assert not np.array_equal(count, precedence)  # else the test shows nothing
    assert res.found and res.orders_tried == 2 and list(res.order) == list(count)
    assert certify(sc, res.controls(sc.n_robots)).ok
