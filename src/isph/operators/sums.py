"""Compiled SPH pair sums of the projection step (docs/method.md §3.2-3.5, §5.2).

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

#: the neighbour loops index with unsigned integers: Numba then skips its negative-index wrap-around
#: test on every access
U = numba.uint64

#: eta^2 / h^2 in eqs. (14)-(15).
ETA2_OVER_H2 = 0.01


@numba.njit(cache=True, parallel=True)
def _kernel_sum(offsets, indices, w, weight, n_rows, out):
    for i in numba.prange(n_rows):
        s = 0.0
        for k in range(U(offsets[i]), U(offsets[i + 1])):
            s += weight[U(indices[k])] * w[k]
        out[i] = s


def kernel_sum(stencil: Stencil, weight: np.ndarray, n_rows: int | None = None) -> np.ndarray:
    """sum_j weight_j W_ij (j = i included): with weight = m, the SPH density rho_i (docs/method.md §3.2)."""
    nl = stencil.neighbours
    n_rows = nl.n if n_rows is None else n_rows
    out = np.empty(n_rows)
    _kernel_sum(nl.offsets, nl.indices, stencil.w, np.ascontiguousarray(weight, dtype=np.float64), n_rows, out)
    return out


@numba.njit(cache=True, parallel=True)
def _divergence(offsets, indices, xij, yij, rij, dwdr, volume, u, n_rows, out):
    for i in numba.prange(n_rows):
        s = 0.0
        for k in range(U(offsets[i]), U(offsets[i + 1])):
            r = rij[k]
            if r == 0.0:
                continue
            j = U(indices[k])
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


#: Fallback threshold of :func:`consistent_divergence` on the normalised determinant of B_i.
MIN_CORRECTION_DETERMINANT = 0.05


@numba.njit(cache=True, parallel=True)
def _consistent_divergence(offsets, indices, xij, yij, rij, dwdr, volume, u, dmin, n_rows, out, fallback):
    for i in numba.prange(n_rows):
        bxx = 0.0
        bxy = 0.0
        byx = 0.0
        byy = 0.0
        for k in range(U(offsets[i]), U(offsets[i + 1])):
            r = rij[k]
            if r == 0.0:
                continue
            g = volume[U(indices[k])] * dwdr[k] / r  # V_j grad_i W_ij = g r_ij, and x_j - x_i = -r_ij
            bxx -= g * xij[k] * xij[k]
            bxy -= g * xij[k] * yij[k]
            byx -= g * yij[k] * xij[k]
            byy -= g * yij[k] * yij[k]
        det = bxx * byy - bxy * byx
        half_trace = 0.5 * (bxx + byy)
        ok = half_trace > 0.0 and det > dmin * half_trace * half_trace
        fallback[i] = not ok
        if ok:
            lxx = byy / det
            lxy = -bxy / det
            lyx = -byx / det
            lyy = bxx / det
        else:  # eq. (13) as it stands
            lxx = 1.0
            lxy = 0.0
            lyx = 0.0
            lyy = 1.0
        s = 0.0
        for k in range(U(offsets[i]), U(offsets[i + 1])):
            r = rij[k]
            if r == 0.0:
                continue
            j = U(indices[k])
            g = volume[j] * dwdr[k] / r
            gx = g * xij[k]
            gy = g * yij[k]
            s += (u[j, 0] - u[i, 0]) * (lxx * gx + lxy * gy) + (u[j, 1] - u[i, 1]) * (lyx * gx + lyy * gy)
        out[i] = s


def consistent_divergence(stencil: Stencil, u: np.ndarray, n_rows: int) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (13) with the kernel-gradient correction (Bonet & Lok 1999): exact for linear fields.

        (div u)_i = sum_j V_j (u_j - u_i) . (L_i grad_i W_ij),  L_i = B_i^-1,
        B_i = sum_j V_j grad_i W_ij (x) (r_j - r_i)

    On a square lattice B = 1.01 I and this is eq. (13) / 1.01. On a strained lattice B is not
    isotropic: for u = (A x, -A y) eq. (13) gives A (B_xx - B_yy), which changes with the strain
    by about 0.1 A per unit of stretch at h = 1.3 dx and far more beyond a stretch of 1.5, while
    the divergence that the projection has to remove in a step is only 2 A^2 dt. In a strained
    drop that error was +-10-15 % of the centre pressure (docs/solver-notes.md, issue 12). Rows
    whose normalised det B_i = det B / (tr B / 2)^2 is below MIN_CORRECTION_DETERMINANT (a
    splash, a thin sheet) keep eq. (13); they are flagged in the second array returned.
    """
    nl = stencil.neighbours
    out = np.empty(n_rows)
    fallback = np.empty(n_rows, dtype=np.bool_)
    _consistent_divergence(nl.offsets, nl.indices, nl.xij, nl.yij, nl.rij, stencil.dwdr, stencil.volume,
                           np.ascontiguousarray(u, dtype=np.float64), MIN_CORRECTION_DETERMINANT, n_rows, out,
                           fallback)
    return out, fallback


@numba.njit(cache=True, parallel=True)
def _viscous(offsets, indices, rij, dwdr, volume, u, nu, eta2, n_rows, out):
    for i in numba.prange(n_rows):
        sx = 0.0
        sy = 0.0
        for k in range(U(offsets[i]), U(offsets[i + 1])):
            r = rij[k]
            if r == 0.0:
                continue
            j = U(indices[k])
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
        for k in range(U(offsets[i]), U(offsets[i + 1])):
            s += w[k]
            sx -= w[k] * xij[k]  # x_ji = -x_ij
            sy -= w[k] * yij[k]
            r = rij[k]
            if r > 0.0:
                c += 1
                d -= volume[U(indices[k])] * r * dwdr[k]
        n_sum[i] = s
        fx[i] = sx / (dx * s) if s > 0.0 else 0.0
        fy[i] = sy / (dx * s) if s > 0.0 else 0.0
        div_r[i] = d
        count[i] = c


def surface_indicators(stencil: Stencil, dx: float, n_rows: int):
    """The sums of docs/method.md §5.2 for the first n_rows particles.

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
