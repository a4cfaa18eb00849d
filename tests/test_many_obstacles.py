"""A 400 x 400 map of isolated blocked cells (40 000 one-cell obstacles):
the certificate indexes them once and checks only those near each row, the
path bound merges only those near each robot, and ``solve`` ends with a plan
whose status agrees with the certificate (issues 23 item 4 and 25)."""

import numpy as np
import pytest
import shapely

from planner import Controls, Status, certify, solve
from planner.fallback.bounds import RelaxedSpace, path_lower_bounds
from planner.problem.maps import movingai_text
from planner.problem.scenario import load_scenario

N = 400


@pytest.fixture(scope="module")
def iso(tmp_path_factory):
    """Every other cell of every other row blocked; two robots of radius 0.3."""
    blocked = np.zeros((N, N), bool)
    blocked[1::2, 1::2] = True
    folder = tmp_path_factory.mktemp("iso")
    (folder / "iso.map").write_text(movingai_text(blocked))
    (folder / "iso.yaml").write_text(
        "map: iso.map\nplanner: {time_limit: 10}\nrobots:\n"
        "  - {start: [0.5, 0.5], goal: [30.5, 20.5], radius: 0.3}\n"
        "  - {start: [2.5, 0.5], goal: [32.5, 20.5], radius: 0.3}\n")
    sc = load_scenario(folder / "iso.yaml")
    assert len(sc.obstacles) == blocked.sum()
    return sc


def _brute_force_hits(sc, a, b, radius):
    """Obstacles a disk of ``radius`` swept from a to b overlaps: every polygon tried."""
    seg = shapely.LineString([a, b])
    polys = [shapely.Polygon(o.vertices) for o in sc.obstacles]
    return {k for k, p in enumerate(polys) if p.distance(seg) < radius - 1e-9}


@pytest.mark.slow
def test_the_certificate_names_exactly_the_cells_a_robot_drives_through(iso):
    # robot 1 first moves up its free column x = 2.5 (clear of every cell
    # by 0.2), then robot 0 drives right along y = 0.5 for 7 cells, through
    # the cells x in [1, 2], [3, 4], [5, 6] and [7, 8] (it ends over it).
    sc = iso
    ctl = Controls([np.pi / 2, 0.0], [3.0, 7.0], [[0.0, 1.0], [1.0, 0.0]])
    cert = certify(sc, ctl)
    assert not cert.ok
    named = {int(v.split("obstacles[")[1].split("]")[0]) for v in cert.violations if "obstacles[" in v}
    want = _brute_force_hits(sc, [0.5, 0.5], [7.5, 0.5], 0.3)
    assert len(want) == 4 and named == want
    assert all(v.startswith("row 1: robots[0]") for v in cert.violations if "obstacles[" in v)
    assert cert.min_clearance < 0


@pytest.mark.slow
def test_a_clear_path_between_the_cells_is_certified(iso):
    # along the free row y = 1.5 (the cells are at y in [0, 1] and [2, 3]):
    # clear by 0.2 on both sides
    sc = iso.with_positions([[0.5, 1.5], [2.5, 0.5]], [[10.5, 1.5], [2.5, 0.5]])
    cert = certify(sc, Controls([0.0], [10.0], [[1.0, 0.0]]))
    assert cert.ok and cert.violations == ()
    assert cert.min_clearance == pytest.approx(0.2, abs=1e-9)


@pytest.mark.slow
def test_the_local_path_bound_is_the_bound_of_all_the_obstacles(iso):
    # Leaving out obstacles farther than half the known path length from the
    # midpoint cannot change a shortest path that short: the local bound
    # equals the bound over every obstacle (computed on a cut-out of the map).
    # robot 0 from (0.5, 0.5) to (4.5, 2.5): the straight line crosses cells;
    # up, right along the free row y = 1.5 and up again is 6 long.
    sc = iso.with_positions([[0.5, 0.5], [12.5, 0.5]], [[4.5, 2.5], [12.5, 0.5]])
    upper = np.array([6.0, 0.0])
    local = path_lower_bounds(sc, upper, deadline=float("inf"), robots=[0])
    start, goal = sc.starts[0], sc.goals[0]
    wide = RelaxedSpace(sc, 0.3, ((start + goal) / 2, 20.0))  # every cell within 20, not 3
    L = wide.shortest(start, goal, float(upper[0]), float("inf"))
    assert L is not None and local[0] == pytest.approx(L, rel=1e-12)
    assert np.hypot(*(goal - start)) < local[0] <= 6.0


@pytest.mark.slow
def test_solve_on_the_map_ends_with_a_status_the_certificate_agrees_with(iso):
    plan = solve(iso)
    assert plan.status in (Status.OPTIMAL, Status.FEASIBLE, Status.NOT_FOUND)
    cert = certify(iso, plan.controls)
    assert cert.ok == plan.status.collision_free
    if plan.status.collision_free:
        assert cert.goal_error <= 1e-6
    else:
        assert plan.message
