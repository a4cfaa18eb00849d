"""A resolution-complete oracle for the coordination search (tests only).

Dynamic programming over the monotone lattice {0, T/N, 2T/N, ..., T} in tau
for eta <= 3: a lattice point is reachable when it is free and one of its
lower neighbours is reachable through a free lattice edge. Every edge is
checked exactly by this module's own small leg check (closed-form closest
approach for disks, shapely distances for polygons, endpoints for the walls);
nothing here comes from planner.coordination.space, planner.coordination.collision or
planner.coordination.search, so the two can disagree.
"""

from __future__ import annotations

import itertools

import numpy as np
from shapely.geometry import LineString, Point, Polygon

from planner.problem.scenario import DiskObstacle
from planner.control.steps import optimal_steps


def _segment_min_dist(p0, d):
    """min over t in [0,1] of |p0 + t d| for arrays (k, 2)."""
    dd = np.einsum("ij,ij->i", d, d)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(dd > 0, -np.einsum("ij,ij->i", p0, d) / dd, 0.0)
    t = np.clip(t, 0.0, 1.0)
    q = p0 + t[:, None] * d
    return np.sqrt(np.einsum("ij,ij->i", q, q))


class LatticeOracle:
    """Reachability of tau = T from tau = 0 on an N-per-axis monotone lattice."""

    def __init__(self, scenario, resolution: int = 12, max_eta: int = 3):
        self.scenario = scenario
        self.N = int(resolution)
        self.steps = optimal_steps(scenario.displacements)
        self.eta = self.steps.eta
        if self.eta > max_eta:
            raise ValueError(f"the oracle is for eta <= {max_eta}")
        V = np.asarray(self.steps.speeds)  # (n, eta)
        D = np.asarray(self.steps.directions)  # (eta, 2)
        self.vel = V[:, :, None] * D[None, :, :]  # (n, eta, 2): velocity on step j
        self.starts = np.asarray(scenario.starts, float)
        self.radii = np.asarray(scenario.radii, float)
        n = len(self.starts)
        self.iu, self.ku = np.triu_indices(n, 1)
        self.disks = [o for o in scenario.obstacles if isinstance(o, DiskObstacle)]
        self.polys = [Polygon(o.vertices) for o in scenario.obstacles
                      if not isinstance(o, DiskObstacle)]
        self.edge_checks = 0

    def position(self, tau):
        return self.starts + np.einsum("j,ijk->ik", np.asarray(tau, float), self.vel)

    def edge_free(self, tau, axis, length) -> bool:
        """The robots' motion from tau along step ``axis`` for ``length``."""
        self.edge_checks += 1
        x0 = self.position(tau)
        d = self.vel[:, axis, :] * length  # (n, 2) motion over the edge
        x1 = x0 + d
        if len(self.iu):
            gap = _segment_min_dist(x0[self.iu] - x0[self.ku], d[self.iu] - d[self.ku])
            if np.any(gap < self.radii[self.iu] + self.radii[self.ku]):
                return False
        for ob in self.disks:
            gap = _segment_min_dist(x0 - ob.center, d)
            if np.any(gap < self.radii + ob.radius):
                return False
        for poly in self.polys:
            for i in range(len(x0)):
                geom = Point(x0[i]) if np.allclose(d[i], 0) else LineString([x0[i], x1[i]])
                if geom.distance(poly) < self.radii[i] or poly.contains(geom):
                    return False
        ws = self.scenario.workspace
        if ws is not None:
            for x in (x0, x1):
                r = self.radii
                if (np.any(x[:, 0] < ws.xmin + r) or np.any(x[:, 0] > ws.xmax - r)
                        or np.any(x[:, 1] < ws.ymin + r) or np.any(x[:, 1] > ws.ymax - r)):
                    return False
        return True

    def point_free(self, tau) -> bool:
        return self.edge_free(tau, 0, 0.0)

    def solve(self):
        """A lattice staircase (corners, (m + 1, eta)) from 0 to T, or None."""
        eta, N = self.eta, self.N
        T = np.asarray(self.steps.durations)
        if eta == 0:
            return np.zeros((1, 0)) if self.point_free(np.zeros(0)) else None
        h = T / N
        shape = (N + 1,) * eta
        came = np.full(shape, -2, dtype=int)  # -2 unreachable, -1 root, else axis
        if not self.point_free(np.zeros(eta)):
            return None
        for idx in itertools.product(range(N + 1), repeat=eta):
            if not any(idx):
                came[idx] = -1
                continue
            for j in range(eta):
                if idx[j] == 0:
                    continue
                prev = list(idx)
                prev[j] -= 1
                prev = tuple(prev)
                if came[prev] == -2:
                    continue
                if self.edge_free(np.array(prev) * h, j, h[j]):
                    came[idx] = j
                    break
        goal = (N,) * eta
        if came[goal] == -2:
            return None
        pts = [goal]
        while came[pts[-1]] >= 0:
            p = list(pts[-1])
            p[came[pts[-1]]] -= 1
            pts.append(tuple(p))
        corners = np.array(pts[::-1], float) * h
        corners[-1] = T
        return corners
