"""Layer 3, the ISPH solver: one projection step and the models it is made of.

The step (:mod:`.stepping`), the pressure Poisson equation and its linear solvers (:mod:`.pressure`,
:mod:`.linear_solvers`, :mod:`.amg`), the wall boundary (:mod:`.walls`), the free surface
(:mod:`.free_surface`, :mod:`.tension`) and the stabilisers (:mod:`.shifting`, :mod:`.collisions`). Every
method family is a plug-in: an interface and a registry keyed by the case-file name, all listed in
:mod:`.plugins` (docs/plugins.md); :class:`.stepping.Model` holds one object of each.
May import: :mod:`isph.sph`, :mod:`isph.operators`, :mod:`isph.registry` and :mod:`isph.errors` - never the
case format (:mod:`isph.setup`), the run loop or the studies above it.
"""
