"""Seeded random instances with a chosen number of steps eta (tests only).

eta robots get displacements of length ``reach`` at spread-out angles (they
are the hull vertices, so the optimal plan has exactly eta steps); the rest
get displacements strictly inside the hull. Starts are uniform in a square,
goals = starts - z; starts, goals and disk obstacles never overlap.
"""

from __future__ import annotations

import numpy as np

from planner.problem.scenario import DiskObstacle, Scenario


def displacements(rng, n, eta, reach=3.0):
    eta = min(eta, n)
    ang = (np.arange(eta) + rng.uniform(0.15, 0.85, eta)) * np.pi / eta
    sign = rng.choice([-1.0, 1.0], eta)
    z = [reach * s * np.array([np.cos(a), np.sin(a)]) for a, s in zip(ang, sign)]
    # Strictly inside the hull: within its inscribed circle (shrunk a little).
    full = np.sort(np.mod(np.concatenate([ang, ang + np.pi]), 2 * np.pi))
    widest = np.max(np.diff(np.append(full, full[0] + 2 * np.pi)))
    inner = reach * np.cos(widest / 2) * 0.9 if eta > 1 else 0.0
    for _ in range(n - eta):
        if eta == 1:
            z.append(z[0] * rng.uniform(-0.9, 0.9))
        else:
            r, a = inner * np.sqrt(rng.uniform()), rng.uniform(0, 2 * np.pi)
            z.append(np.array([r * np.cos(a), r * np.sin(a)]))
    return np.array(z)


def instance(rng, n=5, eta=2, obstacles=1, radius=0.25, reach=3.0, side=None, tries=200):
    """A Scenario, or None if no placement was found."""
    side = side if side is not None else max(6.0, 2.2 * np.sqrt(n))
    gap = 2 * radius + 0.05
    for _ in range(tries):
        z = displacements(rng, n, eta, reach)[rng.permutation(n)]
        starts, goals = [], []
        for i in range(n):
            for _ in range(500):
                s0 = rng.uniform(-side / 2, side / 2, 2)
                g0 = s0 - z[i]
                if all(np.linalg.norm(s0 - p) > gap for p in starts) and \
                        all(np.linalg.norm(g0 - p) > gap for p in goals):
                    starts.append(s0)
                    goals.append(g0)
                    break
            else:
                break
        if len(starts) < n:
            continue
        starts, goals = np.array(starts), np.array(goals)
        every = np.concatenate([starts, goals])
        obs = []
        for _ in range(50 * obstacles):
            if len(obs) == obstacles:
                break
            c = rng.uniform(-side / 2, side / 2, 2)
            r = rng.uniform(0.3, 0.7)
            if np.linalg.norm(every - c, axis=1).min() > r + radius + 0.05:
                obs.append(DiskObstacle(c, r))
        if len(obs) < obstacles:
            continue
        return Scenario.from_arrays(starts, goals, radius, obs)
    return None
