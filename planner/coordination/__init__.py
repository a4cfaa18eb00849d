"""The coordination space and its search: the tau box and its exact leg
checks (:mod:`.space`), the FCL broad phase (:mod:`.collision`, the only
module that imports ``fcl``) and the monotone OMPL search (:mod:`.search`,
the only module that imports ``ompl``).

Nothing is imported here, so ``import planner.coordination`` stays light;
import the modules themselves.
"""
