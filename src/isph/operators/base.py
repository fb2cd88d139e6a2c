"""The pressure-gradient interface and the registry of schemes.

Every scheme turns a :class:`~isph.operators.stencil.Stencil` into a
:class:`GradientOperator`: two sparse matrices ``Gx``, ``Gy`` with the sparsity
of the neighbour lists, so that ``(df/dx)_i = sum_j Gx_ij f_j``. The geometric
work is done once per particle configuration in :meth:`GradientScheme.prepare`;
applying the operator to any field is then one compiled pass over the pairs that
sums both components (the two matrices share their sparsity).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numba
import numpy as np

from .stencil import Stencil

#: unsigned indices in the hot loop (no negative-index wrap-around test)
U = numba.uint64


@numba.njit(cache=True, parallel=True)
def _apply_gradient(offsets, indices, cx, cy, f, out):
    """out[i] = (sum_k cx[k] f[j_k], sum_k cy[k] f[j_k]) over the pairs k of row i, summed in pair order."""
    for i in numba.prange(out.shape[0]):
        sx = 0.0
        sy = 0.0
        for k in range(U(offsets[i]), U(offsets[i + 1])):
            fj = f[U(indices[k])]
            sx += cx[k] * fj
            sy += cy[k] * fj
        out[i, 0] = sx
        out[i, 1] = sy


@dataclass(frozen=True)
class GradientOperator:
    """A prepared gradient: ``gradient(f)[i] = (sum_j Gx_ij f_j, sum_j Gy_ij f_j)``.

    Attributes:
        offsets, indices: the CSR rows (n_rows + 1,) and neighbour indices of the pairs.
        cx, cy: the pair coefficients of d/dx and d/dy (the data of Gx and Gy).
        n_cols: number of particles (the columns of Gx and Gy).
        fallback: (n_rows,) bool, True where the scheme's stencil was rank-deficient
            and a safe row was used instead: SFDI (eqs. 17-20) for C1_KI and MLS,
            standard SPH (eq. 31) where SFDI is rank-deficient too (docs/method.md §7.6).
        scheme: name of the scheme that built the operator.
    """

    offsets: np.ndarray
    indices: np.ndarray
    cx: np.ndarray
    cy: np.ndarray
    n_cols: int
    fallback: np.ndarray
    scheme: str

    @property
    def n_rows(self) -> int:
        return len(self.offsets) - 1

    @property
    def n_fallback(self) -> int:
        """How many particles did not get the scheme's own row."""
        return int(np.count_nonzero(self.fallback))

    def gradient(self, f: np.ndarray) -> np.ndarray:
        """(n_rows, 2) gradient of the particle field ``f`` (N,)."""
        f = np.ascontiguousarray(f, dtype=np.float64)
        if f.shape != (self.n_cols,):
            raise ValueError(f"a field of {f.shape} values for a gradient over {self.n_cols} particles")
        out = np.empty((self.n_rows, 2))
        _apply_gradient(self.offsets, self.indices, self.cx, self.cy, f, out)
        return out


class GradientScheme(ABC):
    """A way of computing first derivatives from scattered particle values."""

    #: registry key
    name: str = ""
    #: one-line description for listings
    summary: str = ""

    def prepare(self, stencil: Stencil, n_rows: int | None = None) -> GradientOperator:
        """Build the operator for one particle configuration.

        Only the first ``n_rows`` particles (default: all) get a gradient row; all
        particles serve as neighbours. The solver passes the fluid count, since
        fluid particles are stored first.
        """
        nl = stencil.neighbours
        n_rows = nl.n if n_rows is None else int(n_rows)
        offsets = nl.offsets[:n_rows + 1]
        nnz = int(offsets[-1])
        cx = np.empty(nnz)
        cy = np.empty(nnz)
        fallback = np.zeros(n_rows, dtype=np.bool_)
        self._fill(stencil, offsets, cx, cy, fallback)
        return GradientOperator(offsets, nl.indices, cx, cy, nl.n, fallback, self.name)

    @abstractmethod
    def _fill(self, stencil: Stencil, offsets: np.ndarray, cx: np.ndarray, cy: np.ndarray,
              fallback: np.ndarray) -> None:
        """Write the pair coefficients of d/dx and d/dy for the rows of ``offsets``; flag fallbacks."""
