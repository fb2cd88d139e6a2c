"""Simplified finite difference interpolation, SFDI (paper eqs. 17-20; docs/method.md §7.3).

Sriram & Ma (2012): the weighted least-squares fit of f_j - f_i = grad f . r_ji
with weights w_ij / r_ij^2, forced through f_i, solved in closed form:

    df/dx_k = (n_l C_k - n_kl C_l) / (n_k n_l - n_kl^2)                        (17)
    C_k = sum_{j!=i} w_ij (f_j - f_i) x_k,ji / r_ij^2                           (18)
    n_k = sum_{j!=i} w_ij x_k,ji^2 / r_ij^2,  n_kl = sum w_ij x_k,ji x_l,ji / r_ij^2   (19-20)

with w_ij = W_ij (cubic spline). Exact for linear fields. Where the normalised
determinant 1 - n_xy^2/(n_x n_y) < 0.05, or fewer than 3 neighbours exist, the
row falls back to standard SPH (eq. 31) and is flagged (docs/method.md §7.6).
"""

from __future__ import annotations

import numba

from .base import GradientScheme
from .stencil import NO_SKIP, SFDI_MIN_DETERMINANT, Stencil, sfdi_row, sph_difference_row


@numba.njit(cache=True, parallel=True)
def _sfdi_coefficients(offsets, indices, xij, yij, rij, w, dwdr, volume, dmin, cx, cy, fallback):
    n = offsets.shape[0] - 1
    for i in numba.prange(n):
        lo = offsets[i]
        hi = offsets[i + 1]
        if not sfdi_row(i, lo, hi, indices, xij, yij, rij, w, dmin, cx, cy, NO_SKIP):
            sph_difference_row(i, lo, hi, indices, xij, yij, rij, dwdr, volume, cx, cy)
            fallback[i] = True


class SFDIGradient(GradientScheme):
    """SFDI, eqs. (17)-(20), with the SPH fallback of docs/method.md §7.6."""

    name = "sfdi"
    summary = "simplified finite difference interpolation, eqs. 17-20 (Sriram & Ma 2012)"

    def _fill(self, stencil: Stencil, offsets, cx, cy, fallback) -> None:
        nl = stencil.neighbours
        _sfdi_coefficients(
            offsets, nl.indices, nl.xij, nl.yij, nl.rij, stencil.w, stencil.dwdr, stencil.volume,
            SFDI_MIN_DETERMINANT, cx, cy, fallback,
        )
