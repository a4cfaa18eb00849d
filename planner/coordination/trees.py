"""The two trees of the monotone RRT (:class:`MonotoneRRT` in
:mod:`planner.coordination.search`), plain numpy: each grows only toward
samples its nodes dominate, by greedy staircases of exact legs."""

from __future__ import annotations

import numpy as np

from ..budget import Budget, past
from .staircase import _LegChecks


class _Trees:
    """The two trees of the monotone RRT, plain numpy data: the start tree
    (root 0) grows up, the goal tree (root T) down, each only toward
    dominated samples. :meth:`run` resumes the same trees on a later call."""

    def __init__(self, legs: _LegChecks, rng: np.random.Generator):
        self.legs, self.rng = legs, rng
        self.T = np.array(legs.space.bounds)
        self.eta = len(self.T)
        self.back_max = 0.01 * float(self.T.max())
        self.min_move = 1e-3 * float(self.T.max())
        self.budget: Budget | None = None  #: the slice of the current run() call
        self.iterations = 0
        self.trees = []
        for root in (np.zeros(self.eta), self.T.copy()):
            nodes = np.empty((256, self.eta))
            nodes[0] = root
            self.trees.append({"nodes": nodes, "n": 1, "parent": [-1]})

    @staticmethod
    def add(tree, p, parent) -> int:
        if tree["n"] == len(tree["nodes"]):
            tree["nodes"] = np.concatenate([tree["nodes"], np.empty_like(tree["nodes"])])
        tree["nodes"][tree["n"]] = p
        tree["parent"].append(parent)
        tree["n"] += 1
        return tree["n"] - 1

    @staticmethod
    def branch(tree, idx) -> list:
        out = []
        while idx >= 0:
            out.append(tree["nodes"][idx])
            idx = tree["parent"][idx]
        return out

    def walk(self, tree, up: bool, parent: int, q, passes: int):
        """Greedy staircase from node ``parent`` toward q: axes in random
        order, each leg as far as the first contact allows (stopping a
        hair short), several passes. Returns the new node indices and
        whether q itself was reached."""
        p = tree["nodes"][parent].copy()
        sign = 1.0 if up else -1.0
        new: list[int] = []
        for _ in range(passes):
            if past(self.budget):
                break
            delta = sign * (q - p)
            axes = [int(j) for j in np.flatnonzero(delta > 0)]
            if not axes:
                return new, True
            self.rng.shuffle(axes)
            moved = False
            for j in axes:
                s = self.legs.contact(p, j, sign)
                if s >= delta[j]:
                    step = delta[j]
                else:
                    step = s - min(0.5 * s, self.back_max)
                    if step < self.min_move:
                        continue
                p = p.copy()
                p[j] = q[j] if step == delta[j] else p[j] + sign * step
                parent = self.add(tree, p, parent)
                new.append(parent)
                moved = True
            if not moved:
                break
        return new, bool(((q - p) * sign <= 0).all())

    @staticmethod
    def nearest(nodes, q, up: bool):
        ok = (nodes <= q).all(axis=1) if up else (nodes >= q).all(axis=1)
        cand = np.flatnonzero(ok)
        if len(cand) == 0:
            return None
        return int(cand[np.argmin(np.abs(nodes[cand] - q).sum(axis=1))])

    def extend(self, tree, up: bool, q):
        near = self.nearest(tree["nodes"][: tree["n"]], q, up)
        if near is None:
            return []
        return self.walk(tree, up, near, q, passes=2)[0]

    def try_connect(self, tree, up: bool, new, other):
        """Walk from the newest node of ``tree`` to the nearest node of
        ``other`` on its far side; a walk that arrives joins the trees."""
        if not new:
            return None
        idx = new[-1]
        p = tree["nodes"][idx]
        onodes = other["nodes"][: other["n"]]
        o = self.nearest(onodes, p, not up)
        if o is None:
            return None
        target = onodes[o].copy()
        steps, arrived = self.walk(tree, up, idx, target, passes=self.eta + 1)
        if not arrived:
            return None
        end = steps[-1] if steps else idx
        mine = self.branch(tree, end)  # from the joint back to this tree's root
        theirs = self.branch(other, o)  # from the joint back to the other root
        if up:
            return np.array(mine[::-1] + theirs[1:])
        return np.array(theirs[::-1] + mine[1:])

    def run(self, stop, budget: Budget):
        """Grow the trees until they join (the corners, 0 to T), ``stop()``
        or ``budget`` runs out (None)."""
        self.budget = budget
        start_tree, goal_tree = self.trees
        T, eta, rng = self.T, self.eta, self.rng
        while not stop() and not past(budget):
            self.iterations += 1
            budget.charge()
            up = self.iterations % 2 == 1
            tree, other = (start_tree, goal_tree) if up else (goal_tree, start_tree)
            if rng.random() < 0.05:
                q = T.copy() if up else np.zeros(eta)
            else:
                q = rng.random(eta) * T
            new = self.extend(tree, up, q)
            if new:
                found = self.try_connect(tree, up, new, other)
                if found is not None:
                    return found
        return None
