"""The closed loop: the hull feedback law and its simulation under
disturbances (:mod:`.feedback`) and periodic re-planning around obstacles
(:mod:`.replan`).

Nothing is imported here, so ``import planner.closedloop`` stays light;
import the modules themselves.
"""
