"""First-order consistent kernel interpolation, C1_KI (paper eq. 32; docs/method.md §7.5).

Taylor-expand f_j about x_i to first order, multiply by W_ij V_j, x_ji W_ij V_j and
y_ji W_ij V_j and sum over the support (j = i included):

    | S(1)    S(x)    S(y)   | | f_i   |   | S(f)   |
    | S(x)    S(xx)   S(xy)  | | df/dx | = | S(f x) |        S(.) = sum_j (.) W_ij V_j      (32)
    | S(y)    S(xy)   S(yy)  | | df/dy |   | S(f y) |

The matrix is symmetric (6 sums, upper triangle) and needs no kernel gradient.
Solved in closed form with scaled offsets x_ji/h, y_ji/h. Where the normalised
matrix M/M_11 has smallest eigenvalue below 0.03, or fewer than 3 neighbours
exist, the row falls back to SFDI (eqs. 17-20), or to standard SPH (eq. 31) where SFDI
is rank-deficient too, and is flagged.
"""

from __future__ import annotations

import numba

from .base import GradientScheme
from .stencil import SFDI_MIN_DETERMINANT, Stencil, fallback_row, sym3_inverse, sym3_min_eigenvalue_at_least

U = numba.uint64

#: Fallback threshold on lambda_min(M / M_11) for C1_KI and MLS (docs/method.md §7.6).
MIN_MOMENT_EIGENVALUE = 0.03


@numba.njit(cache=True, parallel=True)
def _c1ki_coefficients(offsets, indices, xij, yij, rij, w, dwdr, volume, h, lmin, dmin, cx, cy, fallback):
    n = offsets.shape[0] - 1
    ih = 1.0 / h
    for i in numba.prange(n):
        lo = offsets[i]
        hi = offsets[i + 1]
        a = 0.0
        b = 0.0
        c = 0.0
        d = 0.0
        e = 0.0
        f = 0.0
        m = 0
        for k in range(U(lo), U(hi)):  # unsigned: no wrap-around test on every access
            if rij[k] > 0.0:
                m += 1
            om = w[k] * volume[U(indices[k])]
            xs = -xij[k] * ih
            ys = -yij[k] * ih
            a += om
            b += om * xs
            c += om * ys
            d += om * xs * xs
            e += om * xs * ys
            f += om * ys * ys
        ok = m >= 3 and a > 0.0
        if ok:
            ia = 1.0 / a
            ok = sym3_min_eigenvalue_at_least(1.0, b * ia, c * ia, d * ia, e * ia, f * ia, lmin)
        if not ok:
            fallback_row(i, lo, hi, indices, xij, yij, rij, w, dwdr, volume, dmin, cx, cy)
            fallback[i] = True
            continue
        det, i00, i01, i02, i11, i12, i22 = sym3_inverse(a, b, c, d, e, f)
        for k in range(U(lo), U(hi)):
            om = w[k] * volume[U(indices[k])] * ih
            xs = -xij[k] * ih
            ys = -yij[k] * ih
            cx[k] = om * (i01 + i11 * xs + i12 * ys)
            cy[k] = om * (i02 + i12 * xs + i22 * ys)


class C1KIGradient(GradientScheme):
    """C1_KI, eq. (32): the paper's scheme and the default."""

    name = "c1ki"
    summary = "first-order consistent kernel interpolation, eq. 32 (the paper's scheme, default)"

    def _fill(self, stencil: Stencil, offsets, cx, cy, fallback) -> None:
        nl = stencil.neighbours
        _c1ki_coefficients(
            offsets, nl.indices, nl.xij, nl.yij, nl.rij, stencil.w, stencil.dwdr, stencil.volume,
            stencil.h, MIN_MOMENT_EIGENVALUE, SFDI_MIN_DETERMINANT, cx, cy, fallback,
        )
