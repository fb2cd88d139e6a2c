"""Collision model for close particle pairs (Lee et al. 2011, J. Comput. Phys. 230:4873; the MPS
collision rule of Koshizuka's group, used with ISPH by Khayyer and Gotoh).

A fluid pair closer than ``distance`` dx that is still approaching loses part of its normal
relative velocity: with n = r_ij / |r_ij| and w = (u_i - u_j) . n < 0,

    u_i <- u_i - (1 + e) / 2 * w n       (equal masses; e the restitution coefficient),

summed over the pairs of i. It conserves momentum pair by pair and leaves separating pairs
and the tangential motion alone. Where the pressure cannot act (two surface particles,
both at p = 0, at the toe of a surge) it keeps them from running into each other, which
would otherwise give a one-step pressure of rho0 |w| dx / dt when one of them turns interior.
"""

from __future__ import annotations

import numba
import numpy as np

from .operators.stencil import Stencil


@numba.njit(cache=True, parallel=True)
def _collide(offsets, indices, xij, yij, rij, u, n_fluid, dmin, factor, du):
    for i in numba.prange(n_fluid):
        ax = 0.0
        ay = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            j = indices[k]
            r = rij[k]
            if j >= n_fluid or r <= 0.0 or r >= dmin:
                continue
            nx = xij[k] / r
            ny = yij[k] / r
            w = (u[i, 0] - u[j, 0]) * nx + (u[i, 1] - u[j, 1]) * ny
            if w < 0.0:
                ax -= factor * w * nx
                ay -= factor * w * ny
        du[i, 0] = ax
        du[i, 1] = ay


def collide(stencil: Stencil, u: np.ndarray, n_fluid: int, dx: float, distance: float = 0.8,
            restitution: float = 0.2) -> int:
    """Apply the collision rule to the first n_fluid velocities in place; returns how many changed.

    ``stencil`` gives the pair geometry (r_ij = r_i - r_j) at the positions the velocities belong to.
    """
    nl = stencil.neighbours
    du = np.empty((n_fluid, 2))
    _collide(nl.offsets, nl.indices, nl.xij, nl.yij, nl.rij, u, n_fluid, distance * dx,
             0.5 * (1.0 + restitution), du)
    u[:n_fluid] += du
    return int(np.count_nonzero(np.any(du != 0.0, axis=1)))
