"""The right side of the PPE, eq. (11), from its strategies (docs/method.md §4.3; docs/plugins.md).

    RHS_i = w_df rho0 div u*_i / dt + alpha rho0 (1 - rho*_i / rho_ref) / dt^2

* ``solver.ppe.divergence`` (:data:`DIVERGENCES`): div u*, eq. (13) (``sph``) or with the kernel-gradient
  correction, exact for linear fields (``consistent``);
* ``solver.ppe.blend`` (:data:`BLENDS`): w_df = 1 - alpha (``convex``) or 1 (``additive``);
* ``solver.ppe.density_invariance`` (:data:`DENSITY_INVARIANCE`): where the density-invariance term acts -
  ``interior`` leaves it out where the kernel support is truncated by the free surface
  (free_surface.near_surface), ``everywhere``.
"""

from __future__ import annotations

import numpy as np

from ..operators.stencil import Stencil
from ..operators.sums import consistent_divergence, divergence
from ..registry import Registry

#: ``solver.ppe.divergence``: ``div(stencil, u, n_fluid) -> (n_fluid,)``
DIVERGENCES = Registry("divergence of u*", "solver.ppe.divergence")
DIVERGENCES.add("sph", divergence)
DIVERGENCES.add("consistent", lambda stencil, u, n_fluid: consistent_divergence(stencil, u, n_fluid)[0])

#: ``solver.ppe.blend``: the weight w_df of the divergence-free source, ``weight(alpha) -> float``
BLENDS = Registry("source blend", "solver.ppe.blend")
BLENDS.add("convex", lambda alpha: 1.0 - alpha)
BLENDS.add("additive", lambda alpha: 1.0)


def _interior(di: np.ndarray, truncated: np.ndarray) -> np.ndarray:
    return np.where(truncated, 0.0, di)


#: ``solver.ppe.density_invariance``: ``region(di, truncated) -> di`` where the term acts
DENSITY_INVARIANCE = Registry("density-invariance region", "solver.ppe.density_invariance")
DENSITY_INVARIANCE.add("interior", _interior)
DENSITY_INVARIANCE.add("everywhere", lambda di, truncated: di)


class PPESource:
    """Eq. (11)'s right side as the ``solver.ppe`` section chooses it."""

    def __init__(self, section, constants):
        self.alpha = section.alpha
        self.weight = BLENDS.get(section.blend)(section.alpha)
        self.region = DENSITY_INVARIANCE.get(section.density_invariance)
        self.divergence_of = DIVERGENCES.get(section.divergence)
        self.rho0, self.rho_ref = constants.rho0, constants.rho_ref

    def divergence(self, stencil: Stencil, u: np.ndarray, n_fluid: int) -> np.ndarray:
        """div u* (eq. 13) of the first n_fluid particles."""
        return self.divergence_of(stencil, u, n_fluid)

    def __call__(self, div_u: np.ndarray, rho_star: np.ndarray, dt: float, truncated: np.ndarray) -> np.ndarray:
        """(n_fluid,) the blended divergence-free and density-invariance sources."""
        df = self.rho0 * div_u / dt
        di = self.rho0 * (1.0 - rho_star / self.rho_ref) / (dt * dt)
        di = self.region(di, truncated)
        return self.weight * df + self.alpha * di
