"""Standard SPH pressure gradient (paper eqs. 12 and 31; docs/method.md §7.2).

Two forms are offered:

* ``difference`` (eq. 31): <grad f>_i = sum_j (f_j - f_i) V_j grad_i W_ij. Exact for
  constants, not for linear fields; this is the study's "standard SPH".
* ``symmetric`` (eq. 12 with rho_i = rho_j): <grad f>_i = sum_j (f_i + f_j) V_j grad_i W_ij,
  the momentum-conserving form of Shao & Lo (2003). Not exact even for constants
  where the support is truncated.

Both rest on sum_j V_j grad_i W_ij = 0, which fails for disordered particles and
near boundaries; that failure is what the other schemes correct.
"""

from __future__ import annotations

import numba

from .base import GradientScheme
from .stencil import Stencil, sph_difference_row


@numba.njit(cache=True, parallel=True)
def _sph_coefficients(offsets, indices, xij, yij, rij, dwdr, volume, symmetric, cx, cy):
    n = offsets.shape[0] - 1
    for i in numba.prange(n):
        lo = offsets[i]
        hi = offsets[i + 1]
        sph_difference_row(i, lo, hi, indices, xij, yij, rij, dwdr, volume, cx, cy)
        if symmetric:
            # (f_i + f_j) form: the self coefficient flips sign.
            for k in range(lo, hi):
                if indices[k] == i and rij[k] == 0.0:
                    cx[k] = -cx[k]
                    cy[k] = -cy[k]
                    break


class SPHGradient(GradientScheme):
    """Kernel-gradient SPH, eq. (31) (``form="difference"``) or eq. (12) (``form="symmetric"``)."""

    name = "sph"
    summary = "standard SPH, eq. 31 (difference form); no first-order consistency"

    def __init__(self, form: str = "difference"):
        if form not in ("difference", "symmetric"):
            raise ValueError(f"unknown SPH gradient form {form!r}; choose 'difference' or 'symmetric'")
        self.form = form

    def _fill(self, stencil: Stencil, offsets, cx, cy, fallback) -> None:
        nl = stencil.neighbours
        _sph_coefficients(
            offsets, nl.indices, nl.xij, nl.yij, nl.rij, stencil.dwdr, stencil.volume,
            self.form == "symmetric", cx, cy,
        )
