"""The pressure-gradient interface and the registry of schemes.

Every scheme turns a :class:`~isph.operators.stencil.Stencil` into a
:class:`GradientOperator`: two sparse matrices ``Gx``, ``Gy`` with the sparsity
of the neighbour lists, so that ``(df/dx)_i = sum_j Gx_ij f_j``. The geometric
work is done once per particle configuration in :meth:`GradientScheme.prepare`;
applying the operator to any field is then two sparse products.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .stencil import Stencil


@dataclass(frozen=True)
class GradientOperator:
    """A prepared gradient: ``gradient(f)[i] = (sum_j Gx_ij f_j, sum_j Gy_ij f_j)``.

    Attributes:
        gx, gy: (N, N) CSR matrices.
        fallback: (N,) bool, True where the scheme's stencil was rank-deficient
            and a safe row was used instead: SFDI (eqs. 17-20) for C1_KI and MLS,
            standard SPH (eq. 31) where SFDI is rank-deficient too (docs/method.md §7.6).
        scheme: name of the scheme that built the operator.
    """

    gx: sp.csr_matrix
    gy: sp.csr_matrix
    fallback: np.ndarray
    scheme: str

    @property
    def n_fallback(self) -> int:
        """How many particles did not get the scheme's own row."""
        return int(np.count_nonzero(self.fallback))

    def gradient(self, f: np.ndarray) -> np.ndarray:
        """(n_rows, 2) gradient of the particle field ``f`` (N,)."""
        f = np.asarray(f, dtype=np.float64)
        out = np.empty((self.gx.shape[0], 2))
        out[:, 0] = self.gx @ f
        out[:, 1] = self.gy @ f
        return out


def csr_from_stencil(stencil: Stencil, data: np.ndarray, n_rows: int | None = None) -> sp.csr_matrix:
    """A CSR matrix with the sparsity of the stencil's first ``n_rows`` rows and the given pair data."""
    nl = stencil.neighbours
    n_rows = nl.n if n_rows is None else n_rows
    nnz = int(nl.offsets[n_rows])
    return sp.csr_matrix((data[:nnz], nl.indices[:nnz], nl.offsets[:n_rows + 1]), shape=(n_rows, nl.n))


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
        return GradientOperator(csr_from_stencil(stencil, cx, n_rows), csr_from_stencil(stencil, cy, n_rows),
                                fallback, self.name)

    @abstractmethod
    def _fill(self, stencil: Stencil, offsets: np.ndarray, cx: np.ndarray, cy: np.ndarray,
              fallback: np.ndarray) -> None:
        """Write the pair coefficients of d/dx and d/dy for the rows of ``offsets``; flag fallbacks."""
