"""Step-aside parking (issue 22 item 1): a robot parked in another's only way
moves off it and back, where parking at its start or goal blocks everyone."""

from __future__ import annotations

import numpy as np
import pytest

import planner
from planner import Scenario, certify
from planner.fallback import prioritized
from planner.fallback.prioritized import plan_one_at_a_time
from planner.problem.maps import GridMap

WORK = 3000
GENEROUS_S = 300.0

# '#' blocked; digits: robot k's start, letters: robot k's goal (a = 0, b = 1, ...);
# a robot whose start and goal are the same cell is written with its digit alone.
MAPS = {
    # a one-wide corridor with a bay above two of its cells; robots 1 and 2
    # sit in the corridor, robot 0 must pass both to reach the far end
    "bays": ["#############",
             "###.###.#####",
             "#0..1..2...a#",
             "#############"],
    # two rooms joined by a one-cell door in which robot 1 stands
    "door": ["#########",
             "#...#...#",
             "#0..1..a#",
             "#...#...#",
             "#########"],
    # warehouse aisles one cell wide between shelves, open at the cross aisle
    # on the left only; robot 1 works in the aisle whose far end robot 0 must reach
    "aisles": ["##########",
               "#.########",
               "#.1....a.#",
               "#0########",
               "#.......##",
               "##########"],
}


def scenario_of(rows) -> Scenario:
    blocked = np.array([[c == "#" for c in r] for r in rows])
    grid = GridMap(blocked)
    h = blocked.shape[0]
    starts, goals = {}, {}
    for r, line in enumerate(rows):
        for c, ch in enumerate(line):
            at = [c + 0.5, h - 1 - r + 0.5]
            if ch.isdigit():
                starts[int(ch)] = at
            elif ch.isalpha():
                goals[ord(ch) - ord("a")] = at
    n = len(starts)
    return Scenario.from_arrays([starts[k] for k in range(n)], [goals.get(k, starts[k]) for k in range(n)],
                                0.3, obstacles=grid.obstacles, workspace=grid.workspace)


@pytest.mark.parametrize("name", sorted(MAPS))
def test_parking_at_the_start_blocks_everyone_and_stepping_aside_finds_a_plan(name, monkeypatch):
    sc = scenario_of(MAPS[name])
    found = plan_one_at_a_time(sc, deadline=planner.budget.Budget.of(GENEROUS_S, WORK))
    assert found.found and found.stepped_aside
    ctl = found.controls(sc.n_robots)
    assert certify(sc, ctl).ok  # collision-free, and every robot ends at its goal
    assert ctl.total_time == pytest.approx(found.cost)
    monkeypatch.setattr(prioritized, "ASIDE_BLOCKERS", 0)  # parking at the start or goal only
    assert not plan_one_at_a_time(sc, deadline=planner.budget.Budget.of(GENEROUS_S, WORK)).found


@pytest.mark.parametrize("name", sorted(MAPS))
def test_solve_certifies_a_step_aside_plan_under_the_work_limit(name):
    sc = scenario_of(MAPS[name])
    plan = planner.solve(sc, work_limit=WORK, time_limit=GENEROUS_S)
    assert plan.success, plan.message
    assert certify(sc, plan.controls).ok
    again = planner.solve(sc, work_limit=WORK, time_limit=GENEROUS_S)
    assert again.controls.speeds.tolist() == plan.controls.speeds.tolist()
