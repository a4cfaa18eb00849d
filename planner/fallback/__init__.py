"""The fallback planners, for clutter and swarms when no optimal schedule exists: per-robot
roadmap paths (:mod:`.roadmap`, on lazy lattices :mod:`.lattice`), one-at-a-time plans (:mod:`.prioritized`),
waves of many robots near their straight lines (:mod:`.waves`), lower bounds
(:mod:`.bounds`), many-robot sweeps along the paths (:mod:`.sweep`), the
anytime loop that ties them together (:mod:`.driver`) and the waypoint
fallback (:mod:`.waypoints`).

Nothing is imported here, so ``import planner.fallback`` stays light; import
the modules themselves.
"""
