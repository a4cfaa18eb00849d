"""Vectorized swarm instances for the scaling benchmarks (n up to 1e5).

n robots uniform in a square of side ~ sqrt(n + 2 m) * spacing (a jittered
grid, so starts never overlap), eta set by design (eta hull vertices of
length ``reach`` at spread-out angles, the rest strictly inside the hull, as
in tests/instances.py), goals = starts - z redrawn until they do not overlap
either, m disk obstacles clear of every start and goal.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from planner.problem.scenario import DiskObstacle, Scenario


def _displacements(rng, n, eta, reach):
    eta = min(eta, n)
    ang = (np.arange(eta) + rng.uniform(0.15, 0.85, eta)) * np.pi / eta
    sign = rng.choice([-1.0, 1.0], eta)
    hull = reach * sign[:, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    full = np.sort(np.mod(np.concatenate([ang, ang + np.pi]), 2 * np.pi))
    widest = np.max(np.diff(np.append(full, full[0] + 2 * np.pi)))
    inner = reach * np.cos(widest / 2) * 0.9 if eta > 1 else 0.0
    return hull, inner


def _inner(rng, k, inner, hull):
    if len(hull) == 1:
        return hull[0] * rng.uniform(-0.9, 0.9, (k, 1))
    r, a = inner * np.sqrt(rng.uniform(size=k)), rng.uniform(0, 2 * np.pi, k)
    return np.stack([r * np.cos(a), r * np.sin(a)], axis=1)


def swarm(rng, n, eta, *, obstacles=0, radius=0.2, reach=None, tries=1000):
    """A Scenario with n robots and exactly min(eta, n) optimal steps."""
    pitch = max(1.0, 4.0 * radius + 0.1)
    cells = int(np.ceil(np.sqrt(n + 2 * obstacles)))
    side = cells * pitch
    reach = 0.3 * side if reach is None else reach
    hull, inner = _displacements(rng, n, eta, reach)
    idx = rng.permutation(cells * cells)[:n]
    jitter = (pitch - 2 * radius - 0.05) / 2
    starts = (np.stack([idx % cells, idx // cells], axis=1) + 0.5) * pitch
    starts = starts + rng.uniform(-jitter, jitter, (n, 2))
    z = np.concatenate([hull, _inner(rng, n - len(hull), inner, hull)])[rng.permutation(n)]
    fixed = np.zeros(n, bool)
    fixed[np.isin(np.arange(n), np.flatnonzero(np.abs(np.hypot(*z.T) - reach) < 1e-9))] = True
    gap = 2 * radius + 0.05
    for _ in range(tries):
        goals = starts - z
        pairs = cKDTree(goals).query_pairs(gap, output_type="ndarray")
        # redraw one robot of each overlapping pair (never a hull vertex)
        bad = np.unique(np.where(fixed[pairs[:, 0]], pairs[:, 1], pairs[:, 0]))
        if len(bad) == 0:
            break
        z[bad] = _inner(rng, len(bad), inner, hull)
    else:
        return None
    goals = starts - z
    every = np.concatenate([starts, goals])
    tree = cKDTree(every)
    lo, hi = every.min(axis=0), every.max(axis=0)
    obs = []
    for _ in range(200 * max(obstacles, 1)):
        if len(obs) == obstacles:
            break
        c = rng.uniform(lo, hi)
        r = rng.uniform(0.3, 0.7) * pitch
        if tree.query(c)[0] > r + radius + 0.05 and all(
                np.hypot(*(c - o.center)) > r + o.radius for o in obs):
            obs.append(DiskObstacle(c, r))
    if len(obs) < obstacles:
        return None
    return Scenario.from_arrays(starts, goals, radius, obs)
