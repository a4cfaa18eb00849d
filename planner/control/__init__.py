"""The controls: the optimal steps from the convex hull (:mod:`.steps`), the
plan and its pieces (:mod:`.plan`), the cost model every stage ranks plans
by (:mod:`.cost`), rotations under a bounded field turn rate
(:mod:`.turning`), replaying a plan into trajectories (:mod:`.replay`) and
exporting hardware commands (:mod:`.export`).

Nothing is imported here, so ``import planner.control`` stays light; import
the modules themselves.
"""
