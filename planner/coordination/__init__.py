"""The coordination space and its search: the FCL broad phase
(:mod:`.collision`, the only module that imports ``fcl``; it finds the
candidate pairs), the tau box and its exact leg checks (:mod:`.space`, built
on those pairs) and the monotone OMPL search (:mod:`.search`, the only module
that imports ``ompl``).

Nothing is imported here, so ``import planner.coordination`` stays light;
import the modules themselves.
"""
