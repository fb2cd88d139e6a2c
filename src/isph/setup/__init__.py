"""Layer 4, setting a case up: the case schema (:mod:`.config`, :mod:`.schema`), motion laws of walls
(:mod:`.motion`), the initial particle state (:mod:`.initial_state`) and the built-in cases (:mod:`.cases`).

May import: :mod:`isph.sph`, :mod:`isph.operators`, :mod:`isph.solver` (its plug-in registries, to
check a case's method names) and :mod:`isph.errors` - never the run loop or the studies.
"""
