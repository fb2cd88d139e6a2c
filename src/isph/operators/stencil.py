"""The per-step geometric data shared by every meshless operator.

A :class:`Stencil` bundles the CSR neighbour lists with the kernel value and
radial derivative of every pair and the particle volumes ``V_j = m_j / rho_j``.
It also hosts the small compiled helpers the gradient schemes share: the
closed-form inverse and smallest eigenvalue of a symmetric 3x3 matrix, and the
SFDI and standard-SPH rows used as safe fallbacks (docs/method.md §7.6).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from ..sph.kernels import Kernel, get_kernel
from ..sph.neighbours import NeighbourList, find_neighbours

#: Fallback threshold on the normalised SFDI determinant (docs/method.md §7.6).
SFDI_MIN_DETERMINANT = 0.05
#: "skip no neighbour" for :func:`sfdi_row`.
NO_SKIP = np.zeros(0, dtype=np.bool_)

#: unsigned indices in the pair loops: Numba then skips its negative-index wrap-around test
U = numba.uint64


@dataclass(frozen=True)
class Stencil:
    """Neighbour lists plus kernel data for one particle configuration.

    Attributes:
        neighbours: CSR lists at the configuration's positions.
        w, dwdr: (nnz,) kernel value W_ij and dW/dr at r_ij for each pair.
        volume: (N,) particle volumes V_j (m^2 per unit width).
        h: smoothing length (m).
        kernel: the kernel that produced ``w`` and ``dwdr``.
    """

    neighbours: NeighbourList
    w: np.ndarray
    dwdr: np.ndarray
    volume: np.ndarray
    h: float
    kernel: Kernel

    @property
    def n(self) -> int:
        return self.neighbours.n

    @classmethod
    def build(cls, positions: np.ndarray, volume, h: float, kernel: Kernel | str = "cubic_spline",
              n_rows: int | None = None) -> "Stencil":
        """Search neighbours within the kernel support and evaluate the kernel on every pair.

        Args:
            positions: (N, 2) positions (m).
            volume: scalar or (N,) particle volumes (m^2).
            h: smoothing length (m).
            kernel: a :class:`Kernel` or its registry name.
            n_rows: only the first n_rows particles get a row (default: all); the others are
                neighbours only (the solver's dummy particles, :func:`isph.sph.neighbours.find_neighbours`).
        """
        if isinstance(kernel, str):
            kernel = get_kernel(kernel)
        if not (np.isfinite(h) and h > 0.0):
            raise ValueError(f"smoothing length h must be positive, got {h}")
        positions = np.asarray(positions, dtype=np.float64)
        nl = find_neighbours(positions, kernel.radius(h), n_rows)
        w, dwdr = kernel.evaluate(nl.rij, h)
        vol = np.broadcast_to(np.asarray(volume, dtype=np.float64), (nl.n,)).copy()
        return cls(nl, w, dwdr, vol, float(h), kernel)


@numba.njit(cache=True, inline="always")
def sym3_inverse(a, b, c, d, e, f):
    """Inverse of the symmetric matrix [[a,b,c],[b,d,e],[c,e,f]] by cofactors.

    Returns (det, i00, i01, i02, i11, i12, i22); the inverse entries are
    already divided by det (undefined if det == 0).
    """
    c00 = d * f - e * e
    c01 = c * e - b * f
    c02 = b * e - c * d
    c11 = a * f - c * c
    c12 = b * c - a * e
    c22 = a * d - b * b
    det = a * c00 + b * c01 + c * c02
    inv = 1.0 / det if det != 0.0 else 0.0
    return det, c00 * inv, c01 * inv, c02 * inv, c11 * inv, c12 * inv, c22 * inv


@numba.njit(cache=True, inline="always")
def sym3_min_eigenvalue(a, b, c, d, e, f):
    """Smallest eigenvalue of the symmetric 3x3 [[a,b,c],[b,d,e],[c,e,f]] (trigonometric method)."""
    p1 = b * b + c * c + e * e
    q = (a + d + f) / 3.0
    if p1 == 0.0:
        return min(a, min(d, f))
    p2 = (a - q) ** 2 + (d - q) ** 2 + (f - q) ** 2 + 2.0 * p1
    p = math.sqrt(p2 / 6.0)
    if p == 0.0:
        return q
    ip = 1.0 / p
    b00 = (a - q) * ip
    b11 = (d - q) * ip
    b22 = (f - q) * ip
    b01 = b * ip
    b02 = c * ip
    b12 = e * ip
    detb = b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02) + b02 * (b01 * b12 - b11 * b02)
    r = 0.5 * detb
    if r <= -1.0:
        phi = math.pi / 3.0
    elif r >= 1.0:
        phi = 0.0
    else:
        phi = math.acos(r) / 3.0
    return q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)


#: how far above the threshold Sylvester's test must prove the smallest eigenvalue before
#: :func:`sym3_min_eigenvalue_at_least` trusts it (far above the error of either computation)
SYLVESTER_MARGIN = 1.0e-6


@numba.njit(cache=True, inline="always")
def sym3_min_eigenvalue_at_least(a, b, c, d, e, f, lmin):
    """``sym3_min_eigenvalue(a, ..., f) >= lmin``, mostly without its trigonometry: where the three
    leading minors of M - (lmin + SYLVESTER_MARGIN) I are positive, that matrix is positive definite
    (Sylvester's criterion) and the smallest eigenvalue of M exceeds lmin by the margin, which is far
    above the round-off of either test, so both give the same answer; elsewhere (rows near or below the
    threshold) the eigenvalue itself decides. The acos and cos of the eigenvalue were half the cost of
    the C1_KI coefficients."""
    s = lmin + SYLVESTER_MARGIN
    a1 = a - s
    d1 = d - s
    f1 = f - s
    if a1 > 0.0 and a1 * d1 - b * b > 0.0:
        if a1 * (d1 * f1 - e * e) - b * (b * f1 - e * c) + c * (b * e - d1 * c) > 0.0:
            return True
    return sym3_min_eigenvalue(a, b, c, d, e, f) >= lmin


@numba.njit(cache=True, inline="always")
def sph_difference_row(i, lo, hi, indices, xij, yij, rij, dwdr, volume, cx, cy):
    """Write row i of eq. (31): <grad f>_i = sum_j (f_j - f_i) V_j grad_i W_ij.

    grad_i W_ij = (dW/dr) r_ij / |r_ij|. The self coefficient is minus the row sum,
    so constants are reproduced exactly (linear fields are not).
    """
    sx = 0.0
    sy = 0.0
    self_slot = -1
    for k in range(lo, hi):
        j = indices[k]
        r = rij[k]
        if j == i and r == 0.0:
            self_slot = k
            cx[k] = 0.0
            cy[k] = 0.0
            continue
        if r == 0.0:
            cx[k] = 0.0
            cy[k] = 0.0
            continue
        s = volume[j] * dwdr[k] / r
        cx[k] = s * xij[k]
        cy[k] = s * yij[k]
        sx += cx[k]
        sy += cy[k]
    if self_slot >= 0:
        cx[self_slot] = -sx
        cy[self_slot] = -sy



@numba.njit(cache=True, inline="always")
def sfdi_row(i, lo, hi, indices, xij, yij, rij, w, dmin, cx, cy, skip):
    """Write row i of SFDI, eqs. (17)-(20); return False (writing nothing) if rank-deficient.

    Neighbours j with ``skip[j]`` get coefficient 0 and take no part (``skip`` may be
    empty: no neighbour skipped). Rank-deficient means fewer than 3 neighbours at a
    positive distance, or a normalised determinant 1 - n_xy^2/(n_x n_y) below ``dmin``
    (docs/method.md §7.6).
    """
    use_skip = skip.shape[0] > 0
    nx = 0.0
    ny = 0.0
    nxy = 0.0
    m = 0
    for k in range(U(lo), U(hi)):
        r = rij[k]
        if r == 0.0 or (use_skip and skip[U(indices[k])]):
            continue
        m += 1
        ex = xij[k] / r
        ey = yij[k] / r
        nx += w[k] * ex * ex
        ny += w[k] * ey * ey
        nxy += w[k] * ex * ey
    den = nx * ny - nxy * nxy
    if m < 3 or nx * ny <= 0.0 or den < dmin * nx * ny:
        return False
    inv = 1.0 / den
    sx = 0.0
    sy = 0.0
    self_slot = -1
    for k in range(U(lo), U(hi)):
        r = rij[k]
        if r == 0.0 or (use_skip and skip[U(indices[k])]):
            cx[k] = 0.0
            cy[k] = 0.0
            if indices[k] == i and r == 0.0:
                self_slot = numba.int64(k)
            continue
        s = w[k] / (r * r) * inv
        xj = -xij[k]  # x_ji = x_j - x_i
        yj = -yij[k]
        cx[k] = s * (ny * xj - nxy * yj)
        cy[k] = s * (nx * yj - nxy * xj)
        sx += cx[k]
        sy += cy[k]
    if self_slot >= 0:
        cx[self_slot] = -sx
        cy[self_slot] = -sy
    return True


@numba.njit(cache=True, inline="always")
def fallback_row(i, lo, hi, indices, xij, yij, rij, w, dwdr, volume, dmin, cx, cy):
    """The safe replacement for a rank-deficient C1_KI or MLS row: SFDI, else standard SPH (eq. 31)."""
    if not sfdi_row(i, lo, hi, indices, xij, yij, rij, w, dmin, cx, cy, NO_SKIP):
        sph_difference_row(i, lo, hi, indices, xij, yij, rij, dwdr, volume, cx, cy)
