"""The exact certificate: does a control table really reach the goals without
a collision?

This package exists to disagree with the search, so it shares no code with
it: it imports nothing from :mod:`planner.control.steps`, the coordination
space, the search or the collision backend. It integrates the control table row by row
from the scenario's starts. During one row every robot moves on a straight
segment along the row's heading, so

* the distance of two robots is |d0 + (s_i - s_j) t u|, a quadratic under the
  root whose minimum over [0, duration] has a closed form;
* the distance of a robot to a disk obstacle is an exact point-segment
  distance;
* the distance of a robot to a polygon is the exact segment-polygon distance
  computed by shapely;
* the workspace is convex, so a row keeps a disk inside the walls exactly when
  both segment endpoints do.

A row that turns the field (``turn_rates[k] != 0``) moves every robot on a
circular arc; :mod:`planner._arcs` checks it with closed-form arc distances.
With a ``field`` in the scenario, turn rates are bounded by its
``max_turn_rate`` and headings are continuous between rows modulo pi.

When most robots stand still in most rows (one at a time, waves: at most one
speed-table entry in four moves, 64 robots or more), the rows after the
first check only the pairs a row can bring together, a mover and a robot
parked near it or two movers near each other, found for all rows at once by
an index over rows and space (:mod:`planner._parked`): the cost grows with
what moves. When no check looks inside a row (a team of more than 512 point
robots, no obstacles, no walls, no turning rows) only the end positions count, and they
are summed over all rows at once. A row moves a robot by at most its speed
bound times the duration along each axis, so a bound on every coordinate
proves, before integrating, that no row can overflow float64; only without
that proof are the positions tested for overflow row by row.

Regions are open sets: touching (clearance 0, up to ``tol``) is allowed,
overlap by more than ``tol`` is a violation.

Nothing depends on where the scene sits or how big it is: the certificate
moves the scene so that its own reference point (the mean of the start and
goal centres) is at the origin and divides every length (and speed) by the
power of two nearest the scene's extent (the spread of the starts and goals
and the robot diameters) before integrating, so its checks run on numbers
near 1 at any scale (a scene of extent 1e-200 squares nothing that
underflows), and its tolerances are relative to that extent, never to the
size of the coordinates. What float64 cannot hold in those units is never
certified. (It computes this frame itself rather
than use :attr:`Scenario.frame`, so that it shares nothing with the search.)

The package reads in the order of a check: :mod:`.report` (the verdict and
the report collecting it) -> :mod:`.local` (the scene in the certificate's
own units) -> :mod:`.pairs` (robot pairs in a straight row) -> :mod:`.index`
(the index of parked robots) -> :mod:`.obstacles` (disks, polygons, walls)
-> :mod:`.limits` (speed, turn-rate and heading limits of the whole table)
-> :mod:`.driver` (:func:`certify`: the rows one after another). Turning
rows are checked by :mod:`planner._arcs`.
"""

from __future__ import annotations

from .driver import _INDEXED_FROM as _INDEXED_FROM
from .driver import _SPARSE as _SPARSE
from .driver import _certify as _certify
from .driver import certify
from .local import _Local as _Local
from .report import MAX_VIOLATIONS as MAX_VIOLATIONS
from .report import Certificate

__all__ = ["Certificate", "certify"]
