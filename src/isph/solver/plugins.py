"""Every method family of the solver in one place: the case key that selects a plug-in and the registry
that holds them (docs/plugins.md). The case schema (isph.setup.config) takes its allowed values from
:data:`FAMILIES`, so a plug-in registered in any of these registries is a valid case value.

A plug-in in a file of its own registers itself (``@BOUNDARY_MODELS.register("name")`` above its class);
its module is then imported below - the one line that puts it into the solver.
"""

from __future__ import annotations

from ..operators import SCHEMES
from ..sph.kernels import KERNELS
from .amg import AMG_METHODS, WALL_SWEEPS
from .collisions import COLLISIONS, COLLISIONS_SWITCH
from .free_surface import DETECTORS, SURFACE_PRESSURES
from .linear_solvers import BACKENDS, LINEAR_SOLVERS, PRECONDITIONERS
from .prediction import PREDICTORS
from .pressure import LAPLACIANS
from .shifting import SHIFTING, SHIFTING_SPEEDS, SHIFTING_SWITCH
from .source import BLENDS, DENSITY_INVARIANCE, DIVERGENCES
from .tension import TENSION_RELEASES
from .walls import BOUNDARY_MODELS, WALL_VELOCITIES

# plug-ins in files of their own: one import line each registers them
# from . import walls_mine  # noqa: F401

#: case key -> the registry of its values (a string key of the case schema)
FAMILIES = {
    "resolution.kernel": KERNELS,
    "solver.scheme": SCHEMES,
    "solver.viscous_positions": PREDICTORS,
    "solver.ppe.blend": BLENDS,
    "solver.ppe.solver": LINEAR_SOLVERS,
    "solver.ppe.preconditioner": PRECONDITIONERS,
    "solver.ppe.backend": BACKENDS,
    "solver.ppe.amg": AMG_METHODS,
    "solver.ppe.wall_sweep": WALL_SWEEPS,
    "solver.ppe.density_invariance": DENSITY_INVARIANCE,
    "solver.ppe.divergence": DIVERGENCES,
    "solver.ppe.laplacian": LAPLACIANS,
    "solver.free_surface.detector": DETECTORS,
    "solver.free_surface.tension_release": TENSION_RELEASES,
    "solver.free_surface.pressure": SURFACE_PRESSURES,
    "solver.walls.pressure": BOUNDARY_MODELS,
    "solver.walls.divergence_velocity": WALL_VELOCITIES,
    "solver.shifting.speed": SHIFTING_SPEEDS,
}

#: true/false keys of the case schema -> (registry, {value: the plug-in's name}); "off" is a no-op object
SWITCHES = {
    "solver.shifting.enabled": (SHIFTING, SHIFTING_SWITCH),
    "solver.collisions.enabled": (COLLISIONS, COLLISIONS_SWITCH),
}
