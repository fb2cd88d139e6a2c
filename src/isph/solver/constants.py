"""The constants of a run that every plug-in of the solver may read (docs/plugins.md)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..sph.kernels import Kernel, get_kernel
from .free_surface import reference_number_density


@dataclass(frozen=True)
class Constants:
    """Fluid, gravity, lattice and kernel; ``n0`` (the lattice's number density, docs/method.md §5) and
    ``rho_ref`` (the SPH density of the undisturbed lattice) follow from them."""

    rho0: float
    nu: float
    gravity: np.ndarray
    dx: float
    h: float
    kernel: Kernel
    n0: float = field(init=False)
    rho_ref: float = field(init=False)

    def __post_init__(self):
        object.__setattr__(self, "gravity", np.asarray(self.gravity, dtype=np.float64))
        n0 = reference_number_density(self.kernel, self.dx, self.h)
        object.__setattr__(self, "n0", n0)
        object.__setattr__(self, "rho_ref", self.rho0 * self.dx * self.dx * n0)

    @property
    def g(self) -> float:
        """|g| (m/s^2)."""
        return float(np.linalg.norm(self.gravity))

    @classmethod
    def from_case(cls, case) -> "Constants":
        res = case.resolution
        return cls(rho0=case.physics.rho0, nu=case.physics.nu, gravity=np.array(case.physics.gravity), dx=res.dx,
                   h=res.dx * res.h_over_dx, kernel=get_kernel(res.kernel))
