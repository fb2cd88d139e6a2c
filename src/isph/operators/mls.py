"""Moving least squares with a linear basis, full derivative (paper eqs. 21-30; docs/method.md §7.4).

    phi_j(x)   = gamma^T(x) B_j(x),   A gamma = p(x)                              (22)
    A(x)       = sum_j w_j(x) p(x_j) p(x_j)^T,   B_j = w_j(x) p(x_j)             (24-25)
    phi_j,k    = gamma_,k^T B_j + gamma^T B_j,k,   A gamma_,k = p_,k - A_,k gamma   (29)
    B_j,k      = (dw_j/dx_k) p(x_j),   A_,k = sum_j (dw_j/dx_k) p(x_j) p(x_j)^T     (30)

evaluated at x = x_i with w_j = W_ij (j = i included) and the shifted, scaled basis
p(x) = [1, (x - x_i)/h, (y - y_i)/h], so p(x_i) = e_1 and p_,x = e_2/h. One inverse
of A serves gamma, gamma_,x and gamma_,y. The weight-derivative terms are what
distinguish MLS from C1_KI (its "diffuse derivative"). Rank-deficient rows
(lambda_min(A/A_11) < 0.03, or fewer than 3 neighbours) fall back to SFDI, else SPH.
"""

from __future__ import annotations

import numba

from .base import GradientScheme
from .c1ki import MIN_MOMENT_EIGENVALUE
from .stencil import SFDI_MIN_DETERMINANT, Stencil, fallback_row, sym3_inverse, sym3_min_eigenvalue_at_least


@numba.njit(cache=True, inline="always")
def _sym3_matvec(i00, i01, i02, i11, i12, i22, v0, v1, v2):
    return (
        i00 * v0 + i01 * v1 + i02 * v2,
        i01 * v0 + i11 * v1 + i12 * v2,
        i02 * v0 + i12 * v1 + i22 * v2,
    )


@numba.njit(cache=True, parallel=True)
def _mls_coefficients(offsets, indices, xij, yij, rij, w, dwdr, volume, h, lmin, dmin, cx, cy, fallback):
    n = offsets.shape[0] - 1
    ih = 1.0 / h
    for i in numba.prange(n):
        lo = offsets[i]
        hi = offsets[i + 1]
        # A and its derivatives A_,x and A_,y (upper triangles).
        a0 = 0.0; a1 = 0.0; a2 = 0.0; a3 = 0.0; a4 = 0.0; a5 = 0.0  # noqa: E702
        x0 = 0.0; x1 = 0.0; x2 = 0.0; x3 = 0.0; x4 = 0.0; x5 = 0.0  # noqa: E702
        y0 = 0.0; y1 = 0.0; y2 = 0.0; y3 = 0.0; y4 = 0.0; y5 = 0.0  # noqa: E702
        m = 0
        for k in range(lo, hi):
            r = rij[k]
            xs = -xij[k] * ih
            ys = -yij[k] * ih
            wk = w[k]
            a0 += wk; a1 += wk * xs; a2 += wk * ys  # noqa: E702
            a3 += wk * xs * xs; a4 += wk * xs * ys; a5 += wk * ys * ys  # noqa: E702
            if r > 0.0:
                m += 1
                wx = dwdr[k] * xij[k] / r
                wy = dwdr[k] * yij[k] / r
                x0 += wx; x1 += wx * xs; x2 += wx * ys  # noqa: E702
                x3 += wx * xs * xs; x4 += wx * xs * ys; x5 += wx * ys * ys  # noqa: E702
                y0 += wy; y1 += wy * xs; y2 += wy * ys  # noqa: E702
                y3 += wy * xs * xs; y4 += wy * xs * ys; y5 += wy * ys * ys  # noqa: E702
        ok = m >= 3 and a0 > 0.0
        if ok:
            ia = 1.0 / a0
            ok = sym3_min_eigenvalue_at_least(1.0, a1 * ia, a2 * ia, a3 * ia, a4 * ia, a5 * ia, lmin)
        if not ok:
            fallback_row(i, lo, hi, indices, xij, yij, rij, w, dwdr, volume, dmin, cx, cy)
            fallback[i] = True
            continue
        det, i00, i01, i02, i11, i12, i22 = sym3_inverse(a0, a1, a2, a3, a4, a5)
        # gamma = A^-1 e1
        g0 = i00
        g1 = i01
        g2 = i02
        # gamma_,x = A^-1 (e2/h - A_,x gamma);  gamma_,y = A^-1 (e3/h - A_,y gamma)
        ax0 = x0 * g0 + x1 * g1 + x2 * g2
        ax1 = x1 * g0 + x3 * g1 + x4 * g2
        ax2 = x2 * g0 + x4 * g1 + x5 * g2
        gx0, gx1, gx2 = _sym3_matvec(i00, i01, i02, i11, i12, i22, -ax0, ih - ax1, -ax2)
        ay0 = y0 * g0 + y1 * g1 + y2 * g2
        ay1 = y1 * g0 + y3 * g1 + y4 * g2
        ay2 = y2 * g0 + y4 * g1 + y5 * g2
        gy0, gy1, gy2 = _sym3_matvec(i00, i01, i02, i11, i12, i22, -ay0, -ay1, ih - ay2)
        for k in range(lo, hi):
            r = rij[k]
            xs = -xij[k] * ih
            ys = -yij[k] * ih
            wk = w[k]
            gp = g0 + g1 * xs + g2 * ys  # gamma . p_j
            cx[k] = (gx0 + gx1 * xs + gx2 * ys) * wk
            cy[k] = (gy0 + gy1 * xs + gy2 * ys) * wk
            if r > 0.0:
                cx[k] += gp * dwdr[k] * xij[k] / r
                cy[k] += gp * dwdr[k] * yij[k] / r


class MLSGradient(GradientScheme):
    """MLS with a linear basis and the full derivative, eqs. (21)-(30)."""

    name = "mls"
    summary = "moving least squares, linear basis, full derivative, eqs. 21-30"

    def _fill(self, stencil: Stencil, offsets, cx, cy, fallback) -> None:
        nl = stencil.neighbours
        _mls_coefficients(
            offsets, nl.indices, nl.xij, nl.yij, nl.rij, stencil.w, stencil.dwdr, stencil.volume,
            stencil.h, MIN_MOMENT_EIGENVALUE, SFDI_MIN_DETERMINANT, cx, cy, fallback,
        )
