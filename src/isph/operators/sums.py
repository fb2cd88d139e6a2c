"""Compiled SPH pair sums of the projection step (METHOD.md 3.2-3.4, 4.3).

All sums run over CSR neighbour lists (``Stencil``), one row per particle, for the
first ``n_rows`` particles (the fluid, which is stored first). The Laplacian kernel
factor of eqs. (14)-(15) is

    F_ij = (r_ij . grad_i W_ij) / (r_ij^2 + eta^2) = r_ij (dW/dr) / (r_ij^2 + eta^2)   (< 0),

with eta^2 = 0.01 h^2.
"""

from __future__ import annotations

import numba
import numpy as np

from .stencil import Stencil

#: eta^2 / h^2 in eqs. (14)-(15).
ETA2_OVER_H2 = 0.01


@numba.njit(cache=True, parallel=True)
def _kernel_sum(offsets, indices, w, weight, n_rows, out):
    for i in numba.prange(n_rows):
        s = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            s += weight[indices[k]] * w[k]
        out[i] = s


def kernel_sum(stencil: Stencil, weight: np.ndarray, n_rows: int | None = None) -> np.ndarray:
    """sum_j weight_j W_ij (j = i included): with weight = m, the SPH density rho_i (METHOD.md 2.4)."""
    nl = stencil.neighbours
    n_rows = nl.n if n_rows is None else n_rows
    out = np.empty(n_rows)
    _kernel_sum(nl.offsets, nl.indices, stencil.w, np.ascontiguousarray(weight, dtype=np.float64), n_rows, out)
    return out


@numba.njit(cache=True, parallel=True)
def _divergence(offsets, indices, xij, yij, rij, dwdr, volume, u, n_rows, out):
    for i in numba.prange(n_rows):
        s = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            r = rij[k]
            if r == 0.0:
                continue
            j = indices[k]
            g = dwdr[k] / r
            s += volume[j] * ((u[i, 0] - u[j, 0]) * xij[k] + (u[i, 1] - u[j, 1]) * yij[k]) * g
        out[i] = -s


def divergence(stencil: Stencil, u: np.ndarray, n_rows: int) -> np.ndarray:
    """Eq. (13): (div u)_i = -sum_j V_j u_ij . grad_i W_ij for the first n_rows particles."""
    nl = stencil.neighbours
    out = np.empty(n_rows)
    _divergence(nl.offsets, nl.indices, nl.xij, nl.yij, nl.rij, stencil.dwdr, stencil.volume,
                np.ascontiguousarray(u, dtype=np.float64), n_rows, out)
    return out


@numba.njit(cache=True, parallel=True)
def _viscous(offsets, indices, rij, dwdr, volume, u, nu, eta2, n_rows, out):
    for i in numba.prange(n_rows):
        sx = 0.0
        sy = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            r = rij[k]
            if r == 0.0:
                continue
            j = indices[k]
            f = 2.0 * volume[j] * r * dwdr[k] / (r * r + eta2)
            sx += f * (u[i, 0] - u[j, 0])
            sy += f * (u[i, 1] - u[j, 1])
        out[i, 0] = nu * sx
        out[i, 1] = nu * sy


def viscous_acceleration(stencil: Stencil, u: np.ndarray, nu: float, n_rows: int) -> np.ndarray:
    """Eq. (14) with rho_i = rho_j: (nu lap u)_i = sum_j 2 V_j nu F_ij u_ij (Morris et al. 1997)."""
    nl = stencil.neighbours
    out = np.empty((n_rows, 2))
    _viscous(nl.offsets, nl.indices, nl.rij, stencil.dwdr, stencil.volume,
             np.ascontiguousarray(u, dtype=np.float64), float(nu), ETA2_OVER_H2 * stencil.h ** 2, n_rows, out)
    return out


@numba.njit(cache=True, parallel=True)
def _surface_indicators(offsets, indices, xij, yij, rij, w, dwdr, volume, dx, n_rows, n_sum, fx, fy, div_r, count):
    for i in numba.prange(n_rows):
        s = 0.0
        sx = 0.0
        sy = 0.0
        d = 0.0
        c = 0
        for k in range(offsets[i], offsets[i + 1]):
            s += w[k]
            sx -= w[k] * xij[k]  # x_ji = -x_ij
            sy -= w[k] * yij[k]
            r = rij[k]
            if r > 0.0:
                c += 1
                d -= volume[indices[k]] * r * dwdr[k]
        n_sum[i] = s
        fx[i] = sx / (dx * s) if s > 0.0 else 0.0
        fy[i] = sy / (dx * s) if s > 0.0 else 0.0
        div_r[i] = d
        count[i] = c


def surface_indicators(stencil: Stencil, dx: float, n_rows: int):
    """The sums of METHOD.md 4.3 for the first n_rows particles.

    Returns (n, F_x, F_y, D, count): number density sum_j W_ij, the kernel-weighted
    centroid offsets in units of dx, the position divergence -sum_j V_j r_ij . grad W_ij
    (about 2 inside the fluid) and the neighbour count (self excluded).
    """
    nl = stencil.neighbours
    n_sum, fx, fy, div_r = (np.empty(n_rows) for _ in range(4))
    count = np.empty(n_rows, dtype=np.int64)
    _surface_indicators(nl.offsets, nl.indices, nl.xij, nl.yij, nl.rij, stencil.w, stencil.dwdr, stencil.volume,
                        float(dx), n_rows, n_sum, fx, fy, div_r, count)
    return n_sum, fx, fy, div_r, count
