"""The problem: robots, obstacles and arena, as a typed, immutable schema.

A :class:`Scenario` is what a scenario YAML file describes. It is the
*problem* of the problem / solve / result trio: :func:`planner.solve` takes
one and returns a :class:`planner.Plan`.

Arrays stored here are read-only; every field is validated once at the
boundary (:func:`load_scenario`, :func:`parse_scenario`) so the rest of the
package works on trusted data. (:meth:`Scenario.from_arrays` trusts its
caller; :func:`check_configurations` checks a scenario built that way.)

The YAML schema (field names are a contract; unknown keys are errors)::

    name: fig6                  # optional, defaults to the file stem
    description: free text      # optional
    robots:                     # required (unless scen gives them), at least one, order kept everywhere
      - name: r1                # optional, default r1, r2, ...; unique
        start: [0.0, 0.0]       # required, two finite numbers
        goal: [1.0, 2.0]        # required
        radius: 0.1             # optional, >= 0, default 0
        max_speed: 1.0          # optional, > 0, default 1: |v_i| <= max_speed
    obstacles:                  # optional
      - center: [0.5, 0.5]      # a static disk, radius > 0
        radius: 0.2
      - polygon: [[2, 2], [3, 2], [3, 3]]   # simple, >= 3 vertices, any order
    workspace: [xmin, ymin, xmax, ymax]     # optional arena walls
    map: maps/room.map          # optional grid map or occupancy image (planner.problem.maps),
    cell: 1.0                   #   relative to the scenario file; its blocked cells
    origin: [0, 0]              #   become polygons, its border the workspace
    scen: scen/room.scen        # optional with map, instead of robots: a MovingAI .scen file
    agents: 20                  #   (planner.problem.scen): its first N agents (default all),
    radius: 0.3                 #   every robot's radius (default 0.3) and
    max_speed: 1.0              #   speed bound (default 1)
    planner:                    # optional
      time_limit: 5.0           # seconds, > 0
      seed: 0                   # integer >= 0
      optimal_only: false       # refuse slower fallback plans
      work_limit: 3000          # optional, units of work (planner.budget)
      portfolio: 1              # optional, candidates on a 2-process pool (planner.portfolio)
    field:                      # optional: the hardware's field rotation
      max_turn_rate: 2.0        # rad/s, > 0 (absent: headings jump)
      initial_heading: 0.0      # radians (absent: the first heading is free; needs max_turn_rate)
      switch_cost: 0.0          # seconds, >= 0, charged per heading switch when plans are ranked

Start and goal configurations must be collision-free (regions are open
sets, so touching is allowed).

This module gathers the public names of the problem; they live, one way
down, in :mod:`.parse` (file -> Scenario), :mod:`.configurations` (the
start and goal checks), :mod:`.scene` (:class:`Scenario`), :mod:`.blocks`
(each block of the mapping), :mod:`.loader` (YAML) and :mod:`.schema` (the
typed values); :mod:`.maps` and :mod:`.scen` (grid maps and the agents of
MovingAI scen files) sit between the blocks and the scene.
"""

from __future__ import annotations

# Names importable from here besides the public ones: ``X as X`` re-exports them.
from .._checks import (check_seed as check_seed, check_time_limit as check_time_limit,
                       check_work_limit as check_work_limit)
from ..errors import InputError as InputError, ScenarioError as ScenarioError
from .configurations import check_configuration as check_configuration, check_configurations
from .parse import BudgetFor as BudgetFor, load_scenario, parse_scenario
from .scene import Scenario
from .schema import (MAX_COORDINATE as MAX_COORDINATE, MAX_LENGTH as MAX_LENGTH, MIN_LENGTH as MIN_LENGTH,
                     TOUCH_TOL, DiskObstacle, FieldSettings, Frame, Obstacle, PlannerSettings, PolygonObstacle,
                     Robot, Workspace)

__all__ = [
    "load_scenario",
    "parse_scenario",
    "check_configurations",
    "Robot",
    "DiskObstacle",
    "PolygonObstacle",
    "Obstacle",
    "Workspace",
    "PlannerSettings",
    "FieldSettings",
    "Scenario",
    "Frame",
    "TOUCH_TOL",
]
