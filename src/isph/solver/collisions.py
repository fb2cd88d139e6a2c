"""Collision model for close particle pairs (Lee et al. 2011, J. Comput. Phys. 230:4873; the MPS
collision rule of Koshizuka's group, used with ISPH by Khayyer and Gotoh).

A fluid pair closer than ``distance`` dx that is still approaching loses part of its normal
relative velocity: with n = r_ij / |r_ij| and w = (u_i - u_j) . n < 0,

    u_i <- u_i - (1 + e) / 2 * w n       (equal masses; e the restitution coefficient),

summed over the pairs of i. It conserves momentum pair by pair and leaves separating pairs
and the tangential motion alone. Where the pressure cannot act (two surface particles,
both at p = 0, at the toe of a surge) it keeps them from running into each other, which
would otherwise give a one-step pressure of rho0 |w| dx / dt when one of them turns interior.

Pairs with at least one ``active`` particle - those whose pressure is imposed (surface particles,
and fluid held at p = 0 by the tension release) - are damped within ``distance`` (0.8 dx); pairs
of two interior particles only within ``interior_distance`` (0.5 dx). Between interior particles
the pressure keeps them apart, and at 0.8 dx the rule was a spurious damping: in a drop stretched
by its own strain (Monaghan's fluid ellipse) the compressed spacing fell below 0.8 dx at
a/R = 1.25, after which 730 of 1264 particles lost 60% of their approach velocity every step and
the centre pressure fell by 76% (issue 12, fault 3; tests/test_strained_surface.py). Without any
damping of interior pairs, an unshifted solitary wave (d/dx = 25) gathered 115 interior pairs
closer than 0.3 dx by t = 12 s and stopped there (docs/solver-notes.md).
"""

from __future__ import annotations

import numba
import numpy as np

from ..operators.stencil import Stencil
from ..registry import Registry

#: unsigned indices in the pair loops: Numba then skips its negative-index wrap-around test
U = numba.uint64


@numba.njit(cache=True, parallel=True)
def _collide(offsets, indices, xij, yij, rij, u, n_fluid, dmin, dmin_interior, factor, active, du):
    for i in numba.prange(n_fluid):
        ax = 0.0
        ay = 0.0
        for k in range(U(offsets[i]), U(offsets[i + 1])):
            j = indices[k]
            r = rij[k]
            if j >= n_fluid or r <= 0.0 or r >= dmin:
                continue
            if r >= dmin_interior and not (active[i] or active[U(j)]):
                continue
            nx = xij[k] / r
            ny = yij[k] / r
            w = (u[i, 0] - u[U(j), 0]) * nx + (u[i, 1] - u[U(j), 1]) * ny
            if w < 0.0:
                ax -= factor * w * nx
                ay -= factor * w * ny
        du[i, 0] = ax
        du[i, 1] = ay


def collide(stencil: Stencil, u: np.ndarray, n_fluid: int, dx: float, distance: float = 0.8,
            restitution: float = 0.2, active: np.ndarray | None = None, interior_distance: float | None = None) -> int:
    """Apply the collision rule to the first n_fluid velocities in place; returns how many changed.

    ``stencil`` gives the pair geometry (r_ij = r_i - r_j) at the positions the velocities belong to;
    ``active`` (n_fluid,) the particles whose pairs it acts on within ``distance`` dx (default: all);
    pairs of two other particles are damped only within ``interior_distance`` dx (default ``distance``).
    """
    interior_distance = distance if interior_distance is None else interior_distance
    nl = stencil.neighbours
    du = np.empty((n_fluid, 2))
    active = np.ones(n_fluid, dtype=np.bool_) if active is None else np.ascontiguousarray(active, dtype=np.bool_)
    _collide(nl.offsets, nl.indices, nl.xij, nl.yij, nl.rij, u, n_fluid, distance * dx,
             min(interior_distance, distance) * dx, 0.5 * (1.0 + restitution), active, du)
    u[:n_fluid] += du
    return int(np.count_nonzero(np.any(du != 0.0, axis=1)))


class Collisions:
    """Interface of the collision family (``solver.collisions``): ``apply(stencil, u, n_fluid, active)``
    changes the first n_fluid velocities in place and returns how many changed. ``enabled = false``
    selects the no-op ``off``; ``true`` selects ``lee``."""

    name = ""

    def __init__(self, section, constants):
        pass

    @staticmethod
    def build(section, constants) -> "Collisions":
        return COLLISIONS.get(COLLISIONS_SWITCH[section.enabled])(section, constants)

    def apply(self, stencil: Stencil, u: np.ndarray, n_fluid: int, active: np.ndarray) -> int:
        return 0


class LeeCollisions(Collisions):
    """The rule of Lee et al. (2011) above (docs/method.md §9.2)."""

    def __init__(self, section, constants):
        self.distance, self.interior_distance = section.distance, section.interior_distance
        self.restitution = section.restitution
        self.dx = constants.dx

    def apply(self, stencil, u, n_fluid, active):
        return collide(stencil, u, n_fluid, self.dx, self.distance, self.restitution, active, self.interior_distance)


#: the collision family: ``off`` is the no-op (``solver.collisions.enabled = false``)
COLLISIONS = Registry("collision model", "solver.collisions.enabled")
COLLISIONS.add("lee", LeeCollisions)
COLLISIONS.add("off", Collisions)
#: ``solver.collisions.enabled`` -> the COLLISIONS name it selects
COLLISIONS_SWITCH = {True: "lee", False: "off"}
