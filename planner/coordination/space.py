"""The coordination space: the box of step parameters tau and what blocks it.

An optimal step plan (T, U, V) leaves one freedom: the order in which pieces
of the steps are applied (the paper's Sec. IV-C). Write tau_j for how much of
step j has been applied so far; then every robot centre is linear in tau,

    x_i(tau) = s_i + A_i tau,    A_i[:, j] = V_ij (cos U_j, sin U_j),

and every monotone, axis-aligned path from tau = 0 to tau = T (one tau_j
advancing at unit rate at a time) is an optimal trajectory of the same total
time. A collision is an open set in tau:

* robot i vs robot k and robot i vs disk obstacle k: {tau : |c + M tau| < r},
  an elliptic cylinder (:class:`EllipticRegion`);
* robot i vs polygon k: {tau : dist(x_i(tau), P_k) < r_i or x_i in P_k}
  (:class:`PolygonRegion`);
* robot i vs a workspace wall: {tau : n . x_i(tau) > h - r_i}, a half-space
  (:class:`HalfSpaceRegion`).

Touching is allowed everywhere. Along an axis-aligned leg every robot moves
on a straight line, so the first contact along a leg is closed form: the
smaller root of a quadratic for disks, linear crossings for walls, and the
first entry into each edge's capsule for polygons (plus containment at the
leg start). :meth:`CoordinationSpace.first_contact` and
:meth:`CoordinationSpace.leg_is_free` are exact up to floating-point
rounding; they share no code with :mod:`planner.certificate`. The regions
as data, and the closed forms, are in :mod:`planner.coordination.regions`.

Pairs that cannot collide anywhere in the box are pruned once, at
construction (:mod:`planner.coordination.collision` finds the candidates).

Every test runs on the scene moved to its reference point
(:meth:`Scenario.centered`), and every tolerance is relative to the scene's
extent (``scenario.frame.length``) or to the box, so nothing depends on
where the scene sits; only :meth:`CoordinationSpace.positions` and the
:attr:`CoordinationSpace.regions` (for figures) speak the scene's own
coordinates.
"""

from __future__ import annotations

from functools import cached_property
from typing import cast

import numpy as np

from .._arrays import plain as _plain, read_only as _ro
from .._geometry import point_segment_distance as _point_segment_distance
from ..budget import Budget
from ..deadline import Stage, check_deadline, over, past
from ..errors import InputError
from ..problem.scenario import PolygonObstacle, Scenario
from ..control.steps import StepPlan, optimal_steps
from .collision import PRUNE_CHOICES, candidate_pairs
from .regions import (EllipticRegion, HalfSpaceRegion, LegContact, PolygonRegion, Region, _capsule_entry,
                      _crossing_parity, _is_convex)

#: Polygon-edge capsules a leg check tests per unit of work (0.3-0.4 us each here).
CAPSULES_PER_UNIT = 4096

__all__ = [
    "CoordinationSpace",
    "EllipticRegion",
    "PolygonRegion",
    "HalfSpaceRegion",
    "Region",
    "LegContact",
]

#: Robots of radius 0 are given this radius (relative to the scene's extent)
#: for polygon tests only, so that "enters the interior" is caught by the edge
#: capsules. It only ever adds collisions, never removes one.
POINT_ROBOT_RADIUS = 1e-9

#: A wall region counts as strictly entered beyond this depth (relative to
#: the scene's extent).
WALL_MARGIN = 1e-12

_WALL_NAMES = ("xmin", "ymin", "xmax", "ymax")


class _OutOfTime(Exception):
    """The cell proof's deadline passed inside one cell's tests."""


class CoordinationSpace:
    """The box [0, T_1] x ... x [0, T_eta] and the collision regions in it.

    Build it with :meth:`from_plan`. Robot-robot and robot-obstacle pairs
    that cannot meet anywhere in the box are left out (see ``prune``).

    Attributes
    ----------
    scenario : Scenario
    steps : StepPlan
    bounds : (eta,) array
        T, the upper corner of the box.
    offsets : (n, 2) array
        s_i, the start centres (the scene's coordinates; the tests use them
        relative to ``scenario.frame.origin``).
    maps : (n, 2, eta) array
        A_i, so that x_i(tau) = offsets[i] + maps[i] @ tau.

    Examples
    --------
    >>> from planner.problem.scenario import Scenario
    >>> sc = Scenario.from_arrays([[0, 0], [3, 0]], [[2, 1], [3, 3]], radii=0.4)
    >>> space = CoordinationSpace.from_plan(sc)
    >>> space.eta, bool(space.is_free(space.bounds)), space.is_free([0.0, 0.0])
    (2, True, True)
    """

    def __init__(self, scenario: Scenario, steps: StepPlan, robot_pairs, disk_pairs,
                 polygon_pairs, prune: str, *, deadline: float | Budget | None = None):
        self.scenario = scenario
        self.steps = steps
        self.prune = prune
        n, eta = steps.n_robots, steps.eta
        self.bounds = _ro(steps.durations)
        self.offsets = _ro(scenario.starts.reshape(n, 2))
        A = steps.speeds[:, None, :] * steps.directions.T[None, :, :] if eta else np.zeros((n, 2, 0))
        self.maps = _ro(A)
        self._local = local = scenario.centered()
        self._length = local.frame.length
        self._s = _ro(local.starts.reshape(n, 2))  # start centres relative to the frame origin
        radii = scenario.radii
        obstacles = local.obstacles
        # Elliptic regions: robot pairs first, then robot-disk pairs.
        rp = np.asarray(robot_pairs, dtype=int).reshape(-1, 2)
        dp = np.asarray(disk_pairs, dtype=int).reshape(-1, 2)
        centres = np.array([obstacles[k].center for k in dp[:, 1]]).reshape(-1, 2)
        orad = np.array([obstacles[k].radius for k in dp[:, 1]])
        C = np.concatenate([self._s[rp[:, 0]] - self._s[rp[:, 1]],
                            self._s[dp[:, 0]] - centres])
        M = np.concatenate([A[rp[:, 0]] - A[rp[:, 1]], A[dp[:, 0]]])
        R = np.concatenate([radii[rp[:, 0]] + radii[rp[:, 1]], radii[dp[:, 0]] + orad])
        keep = R > 0  # two point robots never collide (open sets)
        self._ell_kind = np.concatenate([np.zeros(len(rp), int), np.ones(len(dp), int)])[keep]
        self._ell_pair = np.concatenate([rp, dp])[keep]
        self._C, self._M, self._R2 = C[keep], M[keep], (R * R)[keep]
        self._R = R[keep]
        # Split by coordinate for the hot loop: |m|^2 per (region, axis) is fixed.
        self._Cx, self._Cy = self._C[:, 0].copy(), self._C[:, 1].copy()
        self._Mx, self._My = self._M[:, 0, :].copy(), self._M[:, 1, :].copy()
        self._M2 = self._Mx ** 2 + self._My ** 2
        check_deadline(deadline, Stage.COORDINATION_SPACE)
        # Polygon regions, flattened to (robot, edge) capsules.
        pp = np.asarray(polygon_pairs, dtype=int).reshape(-1, 2)
        rob, ea, ee, er, owner = [], [], [], [], []
        for q, (i, k) in enumerate(pp):
            v = obstacles[k].vertices
            rob.append(np.full(len(v), i))
            ea.append(v)
            ee.append(np.roll(v, -1, axis=0))
            er.append(np.full(len(v), max(radii[i], POINT_ROBOT_RADIUS * self._length)))
            owner.append(np.full(len(v), q))
        cat = (lambda xs, shape: np.concatenate(xs) if xs else np.zeros(shape))
        self._poly_pair = pp
        self._cap_robot = cat(rob, (0,)).astype(int)
        self._cap_a, self._cap_e = cat(ea, (0, 2)), cat(ee, (0, 2))
        self._cap_r, self._cap_owner = cat(er, (0,)), cat(owner, (0,)).astype(int)
        # Walls: g_i + a_i . tau > 0 means robot i is outside.
        check_deadline(deadline, Stage.COORDINATION_SPACE)
        wall_robot, wall_side, wall_g, wall_a = [np.zeros(0, int)], [np.zeros(0, int)], \
            [np.zeros(0)], [np.zeros((0, eta))]
        ws = local.workspace
        if ws is not None:
            for side, (outward, h) in enumerate((((-1, 0), -ws.xmin), ((0, -1), -ws.ymin),
                                                 ((1, 0), ws.xmax), ((0, 1), ws.ymax))):
                nrm = np.array(outward, float)
                g = self._s @ nrm - h + radii
                a = np.einsum("k,ikj->ij", nrm, A)
                # A wall the robot cannot reach anywhere in the box is dropped.
                reach = g + np.clip(a * self.bounds, 0, None).sum(axis=1)
                near = np.flatnonzero(reach > 0)
                wall_robot.append(near)
                wall_side.append(np.full(len(near), side))
                wall_g.append(g[near])
                wall_a.append(a[near])
        self._wall_robot = np.concatenate(wall_robot)
        self._wall_side = np.concatenate(wall_side)
        self._wall_g = np.concatenate(wall_g)
        self._wall_a = np.concatenate(wall_a).reshape(len(self._wall_g), eta)
        for arr in (self._C, self._M, self._R2, self._cap_a, self._cap_e, self._cap_r,
                    self._wall_g, self._wall_a):
            arr.setflags(write=False)

    # ------------------------------------------------------------------ build
    @classmethod
    def from_plan(cls, scenario: Scenario, steps: StepPlan | None = None, *,
                  prune: str = "auto", deadline: float | Budget | None = None) -> "CoordinationSpace":
        """The coordination space of ``steps`` (default: the optimal steps of
        ``scenario``).

        ``prune`` picks how candidate pairs are found: ``"fcl"`` (FCL's
        DynamicAABBTree broad phase on each robot's reachable set, as the
        design asks), ``"numpy"`` (the same boxes paired on a vectorized
        uniform grid), ``"auto"`` (the default: the grid, FCL for polygon
        scenes while it is cheap; :func:`planner.coordination.collision.choose_method`) or ``"none"``
        (keep every pair). All give the same answers to every query.
        ``deadline`` (a :func:`time.perf_counter` value): past it,
        :class:`~planner.errors.DeadlineExceeded` names the stage that ran out.
        """
        if not isinstance(scenario, Scenario):
            raise InputError(f"scenario: expected a Scenario, got {type(scenario).__name__}")
        if prune not in PRUNE_CHOICES:
            raise InputError(f"prune: {prune!r} is not one of {', '.join(PRUNE_CHOICES)}")
        if steps is None:
            steps = optimal_steps(scenario.displacements, scenario.max_speeds)
        if steps.n_robots != scenario.n_robots:
            raise InputError(f"steps: plan for {steps.n_robots} robots, scenario has "
                             f"{scenario.n_robots}")
        if steps.eta:
            A = steps.speeds[:, None, :] * steps.directions.T[None, :, :]
        else:
            A = np.zeros((steps.n_robots, 2, 0))
        local = scenario.centered()  # the broad phase, too, runs relative to the frame origin
        pairs = candidate_pairs(local, local.starts.reshape(-1, 2), A,
                                np.asarray(steps.durations), method=prune, deadline=deadline)
        return cls(scenario, steps, pairs.robot_pairs, pairs.disk_pairs, pairs.polygon_pairs,
                   pairs.method, deadline=deadline)

    # ------------------------------------------------------------ properties
    @property
    def eta(self) -> int:
        return len(self.bounds)

    @property
    def n_robots(self) -> int:
        return len(self.offsets)

    @property
    def n_regions(self) -> int:
        return len(self._R2) + len(self._poly_pair) + len(self._wall_g)

    @cached_property
    def regions(self) -> tuple[Region, ...]:
        """Every collision region kept after pruning, as data (for figures)."""
        return tuple(self._region(q) for q in range(self.n_regions))

    def _region(self, flat: int) -> Region:
        """Region ``flat`` (flat order), built on its own."""
        flat = int(flat)
        if flat < len(self._R2):
            i, k = map(int, self._ell_pair[flat])
            kind = "robot" if self._ell_kind[flat] == 0 else "disk"
            return EllipticRegion(kind, i, k, _ro(self._C[flat]), _ro(self._M[flat]),
                                  float(self._R[flat]))
        flat -= len(self._R2)
        if flat < len(self._poly_pair):
            i, k = map(int, self._poly_pair[flat])
            return PolygonRegion(i, k, cast(PolygonObstacle, self.scenario.obstacles[k]).vertices,
                                 self.offsets[i], self.maps[i], float(self.scenario.radii[i]))
        flat -= len(self._poly_pair)
        return HalfSpaceRegion(int(self._wall_robot[flat]), _WALL_NAMES[self._wall_side[flat]],
                               float(self._wall_g[flat]), _ro(self._wall_a[flat]))

    # --------------------------------------------------------------- queries
    def _check_tau(self, tau) -> np.ndarray:
        tau = np.asarray(tau, dtype=float)
        if tau.shape[-1:] != (self.eta,):
            raise InputError(f"tau: expected shape (..., {self.eta}), got {tau.shape}")
        return tau

    def positions(self, tau) -> np.ndarray:
        """Robot centres at tau (..., eta), shape (..., n, 2)."""
        tau = self._check_tau(tau)
        return self.offsets + np.einsum("ikj,...j->...ik", self.maps, tau)

    def is_free(self, tau) -> bool:
        """Whether tau (eta,) is collision-free (touching allowed)."""
        tau = self._check_tau(tau).reshape(self.eta)
        return self._contact_at(tau) is None

    def _contact_at(self, tau: np.ndarray):
        """Flat index of a region containing tau, or None."""
        if len(self._R2):
            d = self._C + self._M @ tau
            bad = np.flatnonzero(np.einsum("pk,pk->p", d, d) < self._R2)
            if len(bad):
                return int(bad[0])
        base = len(self._R2)
        if len(self._cap_robot):
            s = self._capsule_entries(tau, None, 0.0)
            bad = np.flatnonzero(s == 0.0)
            if len(bad):
                return base + int(self._cap_owner[bad[0]])
        base += len(self._poly_pair)
        if len(self._wall_g):
            bad = np.flatnonzero(self._wall_g + self._wall_a @ tau > 0)
            if len(bad):
                return base + int(bad[0])
        return None

    def first_contact(self, tau, axis: int, direction: int = 1) -> LegContact:
        """The first contact of the leg leaving tau along ``direction * e_axis``.

        The leg is followed without bound (past the box, too); ``distance``
        is 0 when tau itself is in a region or the leg enters one at once.
        """
        tau = self._check_tau(tau).reshape(self.eta)
        axis = self._check_axis(axis)
        if direction not in (1, -1):
            raise InputError(f"direction: expected +1 or -1, got {_plain(direction)!r}")
        s, flat = self._first_contact(tau, axis, float(direction))
        return LegContact(s, None if flat is None else self._region(flat))

    def leg_is_free(self, tau, axis: int, length: float) -> bool:
        """Whether the leg from tau advancing tau[axis] by ``length`` is
        collision-free over its whole closed extent (negative ``length``
        walks back). Exact: closed-form first contact, no sampling."""
        tau = self._check_tau(tau).reshape(self.eta)
        axis = self._check_axis(axis)
        length = float(length)
        s, _ = self._first_contact(tau, axis, 1.0 if length >= 0 else -1.0)
        return s >= abs(length) - self.leg_slack

    @property
    def leg_check_units(self) -> int:
        """Units of work (:mod:`planner.budget`) one exact leg check costs:
        one, and one more per :data:`CAPSULES_PER_UNIT` polygon-edge
        capsules it tests (a map's hundred thousand: 32 ms a check here)."""
        return 1 + len(self._cap_robot) // CAPSULES_PER_UNIT

    @property
    def leg_slack(self) -> float:
        """Rounding allowed at the end of a leg: a contact this close to the
        leg's end (say, a goal that touches a wall) does not block it. Touching
        is allowed anyway; the certificate re-checks with its own tolerance."""
        return 1e-12 * max(1.0, float(np.max(self.bounds, initial=0.0)))

    def path_is_free(self, corners) -> bool:
        """Whether the staircase through ``corners`` (m, eta) is monotone,
        axis-aligned and collision-free on every leg."""
        corners = self._check_tau(corners).reshape(-1, self.eta)
        for a, b in zip(corners[:-1], corners[1:]):
            d = b - a
            moved = np.flatnonzero(d != 0)
            if len(moved) > 1 or (d < 0).any():
                return False
            if len(moved) == 1 and not self.leg_is_free(a, int(moved[0]), d[moved[0]]):
                return False
        return len(corners) == 0 or self.is_free(corners[0])

    def _check_axis(self, axis) -> int:
        if not (isinstance(axis, (int, np.integer)) and 0 <= axis < self.eta):
            raise InputError(f"axis: expected an integer in [0, {self.eta}), got {_plain(axis)!r}")
        return int(axis)

    # ------------------------------------------------------- trusted core
    def _first_contact(self, tau: np.ndarray, axis: int, sign: float):
        """(distance, flat region index) of the first entry along sign*e_axis."""
        best, where = np.inf, None
        if len(self._R2):
            s = self._elliptic_entries(tau, axis, sign)
            q = int(np.argmin(s))
            if s[q] < best:
                best, where = float(s[q]), q
        base = len(self._R2)
        if len(self._cap_robot):
            s = self._capsule_entries(tau, axis, sign)
            q = int(np.argmin(s))
            if s[q] < best:
                best, where = float(s[q]), base + int(self._cap_owner[q])
        base += len(self._poly_pair)
        if len(self._wall_g):
            s = self._wall_entries(tau, axis, sign)
            q = int(np.argmin(s))
            if s[q] < best:
                best, where = float(s[q]), base + q
        return best, where

    def _elliptic_entries(self, tau, axis, sign):
        """_disk_entry for every elliptic region, written out per coordinate
        (this is the inner loop of the search)."""
        px = self._Cx + self._Mx @ tau
        py = self._Cy + self._My @ tau
        b = 2.0 * sign * (px * self._Mx[:, axis] + py * self._My[:, axis])
        c = px * px + py * py - self._R2
        a = self._M2[:, axis]
        out = np.full(len(c), np.inf)
        hit = np.flatnonzero((b < 0) & (b * b > 4.0 * a * c))
        if len(hit):
            bh, ch = b[hit], c[hit]
            q = 0.5 * (np.sqrt(bh * bh - 4.0 * a[hit] * ch) - bh)
            out[hit] = np.maximum(ch / q, 0.0)
        out[c < 0] = 0.0
        return out

    def _wall_entries(self, tau, axis, sign):
        g = self._wall_g + self._wall_a @ tau
        beta = sign * self._wall_a[:, axis]
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(g > 0, 0.0, np.where(beta > 0, -g / beta, np.inf))

    def _entries(self, tau, axis, sign):
        """First entry along the leg into every region, (n_regions,), flat order."""
        out = [np.zeros(0)]
        if len(self._R2):
            out.append(self._elliptic_entries(tau, axis, sign))
        if len(self._poly_pair):
            per = np.full(len(self._poly_pair), np.inf)
            np.minimum.at(per, self._cap_owner, self._capsule_entries(tau, axis, sign))
            out.append(per)
        if len(self._wall_g):
            out.append(self._wall_entries(tau, axis, sign))
        return np.concatenate(out)

    def region_axes(self) -> list[tuple[int, ...]]:
        """For each region (flat order), the axes of tau it depends on."""
        return [tuple(int(j) for j in np.flatnonzero(row)) for row in self._axis_mask()]

    def _axis_mask(self) -> np.ndarray:
        """(n_regions, eta) bool: whether each region depends on each axis."""
        scale = max(1.0, float(np.abs(self.maps).max(initial=0.0)))
        tol = 1e-12 * scale
        robots = self._poly_pair[:, 0] if len(self._poly_pair) else np.zeros(0, int)
        return np.concatenate([np.abs(self._M).max(axis=1) > tol,
                               np.abs(self.maps[robots]).max(axis=1) > tol,
                               np.abs(self._wall_a) > tol]).reshape(-1, self.eta)

    def blocking_region(self, deadline: float | Budget | None = None) -> Region | None:
        """A region that alone meets every monotone path from 0 to T, if one
        is found (a proof that no free optimal schedule exists), else None.

        Sound, not complete: it looks at convex regions that depend on one or
        two axes. Such a region is a cylinder over a convex set in the
        [0, T_j] x [0, T_k] face; every monotone path projects onto a
        monotone path of that face, and a convex set that avoids both
        corners but meets both boundary chains of the face separates them.
        Call it only when tau = 0 and tau = T are free. Past ``deadline``,
        :class:`~planner.errors.DeadlineExceeded` is raised.
        """
        check_deadline(deadline, Stage.BLOCKING_REGION)
        if self.eta == 0:
            return None
        mask = self._axis_mask()
        count = mask.sum(axis=1)
        convex = self._convex_mask()
        convex[len(self._R2) + len(self._poly_pair):] = False  # a wall alone never blocks
        cand = np.flatnonzero(convex & (count >= 1) & (count <= 2))
        if not len(cand):
            return None
        T = np.asarray(self.bounds)
        zero = np.zeros(self.eta)
        cache: dict = {}

        def entries(j, along):
            # legs from 0 along j, and from T_j e_j along ``along``
            key = (j, along)
            if key not in cache:
                check_deadline(deadline, Stage.BLOCKING_REGION)
                start = zero.copy()
                if along != j:
                    start[j] = T[j]
                cache[key] = self._entries(start, along, 1.0)
            return cache[key]

        m = mask[cand]
        first = np.argmax(m, axis=1)
        last = self.eta - 1 - np.argmax(m[:, ::-1], axis=1)
        blocks = np.zeros(len(cand), bool)
        for j, k in {(int(a), int(b)) for a, b in zip(first, last)}:
            rows = np.flatnonzero((first == j) & (last == k))
            q = cand[rows]
            if j == k:
                blocks[rows] = entries(j, j)[q] < T[j]
                continue
            meets_a = (entries(j, j)[q] < T[j]) | (entries(j, k)[q] < T[k])
            meets_b = (entries(k, k)[q] < T[k]) | (entries(k, j)[q] < T[j])
            blocks[rows] = meets_a & meets_b
        hit = np.flatnonzero(blocks)
        return self._region(cand[hit[0]]) if len(hit) else None

    def trapping_regions(self, corner: str = "start", deadline: float | Budget | None = None):
        """Regions that trap the start (or goal) corner, if found: a proof
        that no free monotone path exists. Else None.

        Sound, not complete. Let s_j be the first contact from tau = 0 along
        e_j and b_j a hair beyond it (b_j = T_j when the axis is open). A
        monotone path leaves the box [0, b] only through a face tau_j = b_j
        (b_j < T_j) by then moving along +e_j. If one convex region contains
        every vertex of that face strictly, it contains the whole face and
        a little beyond it, so every such exit collides. The goal corner is
        the mirror image. Call it only when tau = 0 and tau = T are free.
        Past ``deadline``, :class:`~planner.errors.DeadlineExceeded` is raised.
        """
        check_deadline(deadline, Stage.TRAPPING_REGIONS)
        eta = self.eta
        if eta == 0 or corner not in ("start", "goal"):
            return None
        T = np.asarray(self.bounds)
        sign = 1.0 if corner == "start" else -1.0
        origin = np.zeros(eta) if corner == "start" else T.copy()
        hair = 1e-7 * float(T.max())
        depth = np.empty(eta)
        hits = []
        for j in range(eta):
            check_deadline(deadline, Stage.TRAPPING_REGIONS)
            s, flat = self._first_contact(origin, j, sign)
            depth[j] = min(s + hair, T[j])
            hits.append(flat)
        faces = [j for j in range(eta) if depth[j] < T[j]]
        if not faces:
            return None
        convex = self._convex_mask()
        out = []
        for j in faces:
            check_deadline(deadline, Stage.TRAPPING_REGIONS)
            flat = hits[j]
            if flat is None or not convex[flat]:
                return None
            others = [k for k in range(eta) if k != j]
            if len(others) > 16:
                return None
            bits = (np.arange(2 ** len(others))[:, None] >> np.arange(len(others))) & 1
            verts = np.zeros((len(bits), eta))
            verts[:, j] = depth[j]
            verts[:, others] = bits * depth[others]
            pts = origin + sign * verts
            if not self._strictly_inside(flat, pts).all():
                return None
            out.append(self._region(flat))
        return tuple(out)

    def cells_prove_blocked(self, resolution: int, deadline: float | Budget | None = None) -> bool | None:
        """Whether a grid of cells proves that no free monotone path exists.

        Split the box into ``resolution`` cells per axis. A closed cell that
        lies inside one convex region is *blocked*. Along any monotone
        axis-aligned path the cell index floor(tau / h) only ever grows by
        one along one axis, and the path point lies in that closed cell; so
        if no such chain of unblocked cells joins the first cell to the last,
        every path collides. Cells are explored lazily from both ends (only
        cells reachable by such chains are ever looked at), so a trapped
        start or goal is proved quickly even at eta = 12.

        A cell is inside a convex region exactly when the image of the cell
        (a 2-D zonotope with at most 2 eta vertices) is, so the test costs
        O(eta) per region, not 2^eta.

        Returns True (proof), False (a chain of unblocked cells joins the
        corners: nothing proved at this resolution) or None (``deadline``, a
        ``time.perf_counter()`` value, passed first). Sound, not complete.
        """
        eta, N = self.eta, int(resolution)
        if eta == 0 or N < 1:
            return False
        h = np.asarray(self.bounds) / N
        tests = self._cell_tests(deadline)
        last = (N - 1,) * eta
        fronts = [[(0,) * eta], [last]]
        seen = [{(0,) * eta}, {last}]
        k = 0
        while True:
            side = k % 2
            k += 1
            if not fronts[side]:
                return True
            if over(deadline):  # one unit of work per cell (a Budget)
                return None
            cell = fronts[side].pop()
            step = 1 if side == 0 else -1
            for j in range(eta):
                if j and past(deadline):  # the clock alone: a cell's tests cost O(eta x regions)
                    return None
                moved = list(cell)
                moved[j] += step
                if not 0 <= moved[j] < N:
                    continue
                nxt = tuple(moved)
                if nxt in seen[side]:
                    continue
                seen[side].add(nxt)
                lo = np.array(nxt) * h
                try:
                    if tests(lo, lo + h):
                        continue
                except _OutOfTime:
                    return None
                if nxt in seen[1 - side] or nxt == (last if side == 0 else (0,) * eta):
                    return False  # the two explorations meet: a free chain exists
                fronts[side].append(nxt)

    def _cell_tests(self, deadline: float | Budget | None = None):
        """A function (lo, hi) -> whether the closed box [lo, hi] lies inside
        one convex region (strictly, with a small margin); it raises
        :class:`_OutOfTime` once ``deadline`` has passed (read, and a unit
        of work charged, every 16 robot-polygon regions: thousands on a map)."""
        convex = self._convex_mask()
        ne = len(self._R2)
        ell = np.flatnonzero(convex[:ne])
        C, M, R2 = self._C[ell], self._M[ell], self._R2[ell] * (1 - 1e-9)
        polys = [q for q in range(len(self._poly_pair)) if convex[ne + q]]
        margin = WALL_MARGIN * self._length

        def zonotope_vertices(w0, G):
            """Vertices (P, 2m, 2) of w0 + sum_j [-1, 1] G[:, :, j]; w0 (P, 2)."""
            flip = (G[:, 1, :] < 0) | ((G[:, 1, :] == 0) & (G[:, 0, :] < 0))
            G = np.where(flip[:, None, :], -G, G)
            order = np.argsort(np.arctan2(G[:, 1, :], G[:, 0, :]), axis=1)
            Gs = np.take_along_axis(G, order[:, None, :], axis=2)  # (P, 2, m)
            start = w0 - Gs.sum(axis=2)
            chain = start[:, None, :] + 2 * np.cumsum(Gs, axis=2).transpose(0, 2, 1)
            chain = np.concatenate([start[:, None, :], chain], axis=1)  # (P, m+1, 2)
            return np.concatenate([chain, 2 * w0[:, None, :] - chain], axis=1)

        def test(lo, hi):
            centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
            if len(ell):
                w0 = C + M @ centre
                # only a region holding the cell's centre can hold the cell
                near = np.flatnonzero(np.einsum("pk,pk->p", w0, w0) < R2)
                v = zonotope_vertices(w0[near], M[near] * half)
                if (np.einsum("pvk,pvk->pv", v, v).max(axis=1) < R2[near]).any():
                    return True
            if len(self._wall_g):
                low = self._wall_g + self._wall_a @ centre - np.abs(self._wall_a) @ half
                if (low > margin).any():
                    return True
            for count, q in enumerate(polys):
                # a unit of work per 16 robot-polygon regions (a Budget; about
                # 1.5 ms here, as a unit costs elsewhere): a map's thousands cost many
                if count % 16 == 15 and over(deadline):
                    raise _OutOfTime
                i, k = self._poly_pair[q]
                A = self.maps[i]
                v = zonotope_vertices((self._s[i] + A @ centre)[None], (A * half)[None])[0]
                vert = self._local.obstacles[k].vertices
                e = np.roll(vert, -1, axis=0)
                x = v[:, None, :]
                inside = _crossing_parity(x, vert[None], e[None]).sum(axis=1) % 2 == 1
                dist = _point_segment_distance(x, vert[None], e[None]).min(axis=1)
                if (inside | (dist < self.scenario.radii[i] * (1 - 1e-9))).all():
                    return True
            return False

        return test

    def _convex_mask(self) -> np.ndarray:
        convex = np.ones(self.n_regions, bool)
        base = len(self._R2)
        if len(self._poly_pair):
            i, k = self._poly_pair[:, 0], self._poly_pair[:, 1]
            # only the obstacles of some pair (a map has tens of thousands)
            paired, where = np.unique(k, return_inverse=True)
            obstacles = self.scenario.obstacles
            obstacle_convex = np.array([hasattr(obstacles[o], "vertices") and _is_convex(obstacles[o].vertices)
                                        for o in paired.tolist()], bool)
            # A point robot's region is the open interior: leave it out of proofs.
            convex[base:base + len(i)] = (self.scenario.radii[i] > 0) & obstacle_convex[where.reshape(-1)]
        return convex

    def _strictly_inside(self, flat: int, pts: np.ndarray) -> np.ndarray:
        """Whether points (m, eta) lie inside region ``flat`` with a margin."""
        if flat < len(self._R2):
            d = self._C[flat] + pts @ self._M[flat].T
            return np.einsum("mk,mk->m", d, d) < self._R2[flat] * (1 - 1e-9)
        flat -= len(self._R2)
        if flat < len(self._poly_pair):
            i, k = self._poly_pair[flat]
            x = (self._s[i] + pts @ self.maps[i].T).reshape(-1, 1, 2)
            v = self._local.obstacles[k].vertices
            e = np.roll(v, -1, axis=0)
            inside = _crossing_parity(x, v[None], e[None]).sum(axis=1) % 2 == 1
            dist = _point_segment_distance(x, v[None], e[None]).min(axis=1)
            return inside | (dist < float(self.scenario.radii[i]) * (1 - 1e-9))
        flat -= len(self._poly_pair)
        g = self._wall_g[flat] + pts @ self._wall_a[flat]
        return g > WALL_MARGIN * self._length

    def _capsule_entries(self, tau, axis, sign):
        i = self._cap_robot
        p = self._s[i] + self.maps[i] @ tau
        if axis is None:
            m = np.zeros_like(p)
        else:
            m = sign * self.maps[i, :, axis]
        s = _capsule_entry(p, m, self._cap_a, self._cap_e, self._cap_r)
        # A leg that starts inside a polygon (centre strictly inside) is in contact at 0.
        if len(self._poly_pair):
            par = _crossing_parity(p, self._cap_a, self._cap_e)
            inside = np.bincount(self._cap_owner, weights=par, minlength=len(self._poly_pair)) % 2 == 1
            s = np.where(inside[self._cap_owner], 0.0, s)
        return s
