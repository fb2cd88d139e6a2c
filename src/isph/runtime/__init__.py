"""Layer 5, running a case: the simulation loop (:mod:`.simulation`), moving walls, probes,
checkpoints, snapshot and probe files (:mod:`.io`), the run directory (:mod:`.rundir`) and progress.

May import: every layer below (:mod:`isph.sph`, :mod:`isph.operators`, :mod:`isph.solver`,
:mod:`isph.setup`) and :mod:`isph.errors` - never :mod:`isph.analysis` or :mod:`isph.study`.
"""
