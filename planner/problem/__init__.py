"""The problem: the scenario file's typed schema (:mod:`.scenario`), grid maps
turned into polygon obstacles (:mod:`.maps`) and generated scenario families
(:mod:`.generate`).

Nothing is imported here, so ``import planner.problem`` stays light; import
the modules themselves.
"""
