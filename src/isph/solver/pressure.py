"""The pressure Poisson equation: assembly straight into CSR, and its preconditioned solve.

Unknowns are the pressures of the fluid and wall particles (stored first); dummy
pressures are eliminated through p_d = p_w(d) + c_d (docs/method.md §6.5). Rows:

* interior fluid (eqs. 11, 15):  L_i(p) = RHS_i with
  RHS_i = (1 - alpha) rho0 div u*_i / dt + alpha rho0 (1 - rho*_i / rho_ref) / dt^2 and
  L_i(p) = sum_j a_ij (p_i - p_j) [+ b_i . G_i(p)],  a_ij = 2 V_j F_ij,  b_i = sum_j a_ij r_ji.
  The bracketed term (``laplacian="corrected"``, default) removes the first-order error of
  eq. (15) where the support is truncated (next to the free surface): G_i is the SFDI
  gradient of row i, so L_i is exact for linear fields and a hydrostatic column has no
  spurious surface-layer pressure. It keeps the sparsity of eq. (15).
  ``"corrected_near_surface"`` corrects only rows whose support reaches a surface particle;
  ``"shao_lo"`` is eq. (15) as published (docs/solver-notes.md compares them);
* free-surface fluid and dry wall particles (docs/method.md §4.4, §6.6): p_i = the
  imposed value (0, or the surface extrapolation of free_surface.py);
* wet wall particles, boundary model ``extrapolated`` (default; Adami et al. 2012):
  p_i - sum_f W_if (p_f + rho0 (g - a_w) . r_if) / sum_f W_if = 0 over the fluid neighbours f,
  scaled by 1/h^2 - a positive average that stays smooth where few fluid particles are near;
* or boundary model ``neumann`` (eq. 16 by SFDI, docs/method.md §6.2):
  sum_{j in fluid, wall} c_ij (p_j - p_i) = rho0 n_i . (g - a_w), scaled by -1/h so that
  its diagonal is positive and of the size of the Laplacian rows (docs/solver-notes.md
  compares the two).

The matrix is non-symmetric (the wall rows), so the solve is BiCGStab preconditioned by
algebraic multigrid, warm-started from the previous pressure (:mod:`isph.solver.linear_solvers`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
import scipy.sparse as sp

from ..operators.stencil import NO_SKIP, SFDI_MIN_DETERMINANT, Stencil, sfdi_row
from ..operators.sums import ETA2_OVER_H2
from ..registry import Registry
from ..sph.particles import Kind
from .linear_solvers import LinearSolver, linear_solver
from .walls import WallTerms

_DUMMY = np.int8(Kind.DUMMY)
#: unsigned indices in the assembly's loops: Numba then skips its negative-index wrap-around test
U = numba.uint64


class PressureSolveError(RuntimeError):
    """The pressure solve did not reach its tolerance; ``residual`` is b - A p of the last iterate."""

    def __init__(self, message: str, residual: np.ndarray | None = None):
        super().__init__(message)
        self.residual = residual


@dataclass(frozen=True)
class SolveReport:
    """What one pressure solve did."""

    iterations: int
    residual: float  # final relative residual ||b - A p|| / ||b||
    n_unknowns: int
    n_dirichlet: int
    n_wall_degenerate: int
    setup_seconds: float
    solve_seconds: float


@numba.njit(cache=True)
def _fixed_row(i, lo, hi, diag, value, cols, data, rhs):
    """Row i as diag * p_i = diag * value (a Dirichlet row kept in the system, same sparsity)."""
    for k in range(lo, hi):
        cols[k] = i
        data[k] = 0.0
    data[lo] = diag
    rhs[i] = diag * value


@numba.njit(cache=True)
def _interior_row(i, lo, hi, indices, xij, yij, rij, w, dwdr, kind, owner, volume, eta2, source, dummy_offset, dmin,
                  corrected, gx_tmp, gy_tmp, data, cols, rhs):
    """Interior fluid row i, eq. (15), first-order corrected where ``corrected`` and SFDI is regular."""
    use_corr = corrected and sfdi_row(i, lo, hi, indices, xij, yij, rij, w, dmin, gx_tmp, gy_tmp, NO_SKIP)
    bx = 0.0
    by = 0.0
    if use_corr:
        for k in range(U(lo), U(hi)):
            r = rij[k]
            if r > 0.0:
                a = 2.0 * volume[U(indices[k])] * r * dwdr[k] / (r * r + eta2)
                bx -= a * xij[k]  # b_i = sum_j a_ij r_ji
                by -= a * yij[k]
    diag_slot = -1
    diag = 0.0
    bi = -source[i]
    for k in range(U(lo), U(hi)):
        j = indices[k]
        r = rij[k]
        e = 0.0  # coefficient of p_j in the row (times -1)
        if r > 0.0:
            coef = -2.0 * volume[U(j)] * r * dwdr[k] / (r * r + eta2)
            diag += coef
            e = -coef
        if use_corr:
            e -= bx * gx_tmp[k] + by * gy_tmp[k]
        if j == i and r == 0.0:
            diag_slot = numba.int64(k)
            diag += e
            cols[k] = i
            data[k] = 0.0
            continue
        target = j
        if kind[U(j)] == 2:
            target = owner[U(j)]
            bi -= e * dummy_offset[U(j)]
        cols[k] = target
        data[k] = e
    data[diag_slot] += diag
    rhs[i] = bi


@numba.njit(cache=True)
def _extrapolated_wall_row(i, lo, hi, indices, xij, yij, w, kind, diag_dirichlet, wall_force, data, cols, rhs,
                           degenerate):
    """Wall row i: p_i = sum_f W (p_f + f . r_if) / sum_f W over the fluid neighbours (Adami et al. 2012)."""
    sw = 0.0
    for k in range(U(lo), U(hi)):
        if kind[U(indices[k])] == 0:
            sw += w[k]
    if sw <= 0.0:
        degenerate[i] = True
        _fixed_row(i, lo, hi, diag_dirichlet, 0.0, cols, data, rhs)
        return
    inv = diag_dirichlet / sw
    fx = wall_force[i, 0]
    fy = wall_force[i, 1]
    b = 0.0
    for k in range(U(lo), U(hi)):
        j = indices[k]
        cols[k] = j if kind[U(j)] != 2 else i
        data[k] = 0.0
        if kind[U(j)] == 0:
            data[k] = -inv * w[k]
            b += inv * w[k] * (fx * xij[k] + fy * yij[k])
        if j == i:
            data[k] = diag_dirichlet
    rhs[i] = b


@numba.njit(cache=True)
def _neumann_wall_row(i, lo, hi, indices, xij, yij, rij, w, kind, normal, wall_rhs, inv_h, dmin, diag_dirichlet,
                      is_dummy, gx_tmp, gy_tmp, data, cols, rhs, degenerate):
    """Wall row i, eq. (16): the SFDI normal derivative over fluid and wall neighbours."""
    if not sfdi_row(i, lo, hi, indices, xij, yij, rij, w, dmin, gx_tmp, gy_tmp, is_dummy):
        degenerate[i] = True
        _fixed_row(i, lo, hi, diag_dirichlet, 0.0, cols, data, rhs)
        return
    nx = normal[i, 0]
    ny = normal[i, 1]
    for k in range(U(lo), U(hi)):
        j = indices[k]
        cols[k] = j if kind[U(j)] != 2 else i
        data[k] = -inv_h * (nx * gx_tmp[k] + ny * gy_tmp[k])
    rhs[i] = -inv_h * wall_rhs[i]


@numba.njit(cache=True, parallel=True)
def _assemble(offsets, indices, xij, yij, rij, w, dwdr, kind, owner, dirichlet, p_dirichlet, volume, eta2,
              source, normal, wall_rhs, dummy_offset, inv_h, dmin, n_unk, diag_dirichlet, corrected_rows,
              is_dummy, wall_extrapolated, wall_force, gx_tmp, gy_tmp, data, cols, rhs, degenerate):
    for i in numba.prange(n_unk):
        lo = offsets[i]
        hi = offsets[i + 1]
        if dirichlet[i]:
            _fixed_row(i, lo, hi, diag_dirichlet, p_dirichlet[i], cols, data, rhs)
        elif kind[i] == 0:
            _interior_row(i, lo, hi, indices, xij, yij, rij, w, dwdr, kind, owner, volume, eta2, source,
                          dummy_offset, dmin, corrected_rows[i], gx_tmp, gy_tmp, data, cols, rhs)
        elif wall_extrapolated:
            _extrapolated_wall_row(i, lo, hi, indices, xij, yij, w, kind, diag_dirichlet, wall_force, data, cols,
                                   rhs, degenerate)
        else:
            _neumann_wall_row(i, lo, hi, indices, xij, yij, rij, w, kind, normal, wall_rhs, inv_h, dmin,
                              diag_dirichlet, is_dummy, gx_tmp, gy_tmp, data, cols, rhs, degenerate)


def _corrected(n_unknowns: int, near_surface: np.ndarray | None) -> np.ndarray:
    """``corrected``: every interior row gets the first-order correction."""
    return np.ones(n_unknowns, dtype=np.bool_)


def _corrected_near_surface(n_unknowns: int, near_surface: np.ndarray | None) -> np.ndarray:
    """``corrected_near_surface``: only rows whose support reaches a surface particle."""
    rows = np.zeros(n_unknowns, dtype=np.bool_)
    if near_surface is not None:
        rows[:near_surface.shape[0]] = near_surface
    return rows


def _shao_lo(n_unknowns: int, near_surface: np.ndarray | None) -> np.ndarray:
    """``shao_lo``: eq. (15) as published, no row corrected."""
    return np.zeros(n_unknowns, dtype=np.bool_)


#: ``solver.ppe.laplacian``: which interior rows of eq. (15) get the first-order correction,
#: ``rows(n_unknowns, near_surface) -> (n_unknowns,) bool``
LAPLACIANS = Registry("Laplacian", "solver.ppe.laplacian")
LAPLACIANS.add("corrected", _corrected)
LAPLACIANS.add("corrected_near_surface", _corrected_near_surface)
LAPLACIANS.add("shao_lo", _shao_lo)


class PressureSolver:
    """Assembles and solves the PPE of one step; the linear solver (:mod:`isph.solver.linear_solvers`)
    keeps its AMG hierarchy and the previous pressure serves as warm start."""

    def __init__(self, linear: LinearSolver, laplacian: str = "corrected", rtol: float = 1e-8,
                 max_iterations: int = 200):
        self.laplacian = laplacian
        self.corrected_rows = LAPLACIANS.get(laplacian)
        self.rtol = rtol
        self.max_iterations = max_iterations
        self.linear = linear

    @classmethod
    def build(cls, section) -> "PressureSolver":
        """The PPE of a ``solver.ppe`` section."""
        return cls(linear_solver(section), section.laplacian, section.rtol, section.max_iterations)

    def new_step(self) -> None:
        """Age the kept AMG hierarchy by one time step."""
        self.linear.new_step()

    def state(self) -> dict | None:
        """What a checkpoint needs to rebuild the linear solver's state exactly (the kept
        hierarchy's source matrix, age and iteration count; the hierarchy itself is rebuilt)."""
        return self.linear.state()

    def restore(self, state: dict | None) -> None:
        """Rebuild the kept hierarchy from :meth:`state` (the set-up is deterministic)."""
        self.linear.restore(state)

    def assemble(self, stencil: Stencil, kind, owner, dirichlet, p_dirichlet, source, normal, wall: WallTerms,
                 n_unknowns: int, near_surface=None):
        """Return (A, b, degenerate_walls).

        ``dirichlet`` and ``p_dirichlet`` (the imposed values) and ``source`` have n_unknowns entries;
        ``wall`` holds what the boundary model gives the wall rows (isph.solver.walls.WallTerms).
        """
        nl = stencil.neighbours
        nnz = int(nl.offsets[n_unknowns])
        data = np.empty(nnz)
        cols = np.empty(nnz, dtype=np.int32)
        rhs = np.empty(n_unknowns)
        degenerate = np.zeros(n_unknowns, dtype=np.bool_)
        corrected_rows = self.corrected_rows(n_unknowns, near_surface)
        gx_tmp = np.empty(nnz)
        gy_tmp = np.empty(nnz)
        h = stencil.h
        _assemble(nl.offsets, nl.indices, nl.xij, nl.yij, nl.rij, stencil.w, stencil.dwdr, kind, owner,
                  dirichlet, p_dirichlet, stencil.volume, ETA2_OVER_H2 * h * h, source, normal, wall.wall_rhs,
                  wall.offset, 1.0 / h, SFDI_MIN_DETERMINANT, n_unknowns, 1.0 / (h * h), corrected_rows,
                  kind == _DUMMY, wall.extrapolated, wall.wall_force, gx_tmp, gy_tmp, data, cols, rhs, degenerate)
        # rows keep the duplicate entries of dummies mapped to their owners: the compiled solver
        # and scipy's products sum them as they go; an AMG set-up gets a summed copy
        A = sp.csr_matrix((data, cols, nl.offsets[:n_unknowns + 1]), shape=(n_unknowns, n_unknowns))
        return A, rhs, degenerate

    def solve(self, A: sp.csr_matrix, b: np.ndarray, x0: np.ndarray, n_dirichlet: int,
              n_degenerate: int, wall_rows_from: int | None = None) -> tuple[np.ndarray, SolveReport]:
        """Solve A p = b to the relative tolerance; raise PressureSolveError if it is not reached.
        ``wall_rows_from``: the first unknown of the wall particles (for the linear solver)."""
        bnorm = float(np.linalg.norm(b))
        n = A.shape[0]
        if bnorm == 0.0:
            return np.zeros(n), SolveReport(0, 0.0, n, n_dirichlet, n_degenerate, 0.0, 0.0)
        x, st = self.linear.solve(A, b, x0, wall_rows_from)
        report = SolveReport(st.iterations, st.residual, n, n_dirichlet, n_degenerate, st.setup_seconds,
                             st.solve_seconds)
        if not np.isfinite(st.residual) or st.residual > 10.0 * self.rtol:
            raise PressureSolveError(
                f"pressure solve did not converge: relative residual {st.residual:.2e} after {st.iterations} "
                f"iterations (tolerance {self.rtol:.1e}, limit {self.max_iterations})",
                residual=np.nan_to_num(b - A @ x, nan=np.inf),
            )
        return x, report


@numba.njit(cache=True)
def _fix_rows(indptr, indices, data, rhs, rows, values, diag):
    for r in range(rows.shape[0]):
        i = rows[r]
        first = True
        for k in range(indptr[i], indptr[i + 1]):
            if indices[k] == i and first:
                data[k] = diag
                first = False
            else:
                data[k] = 0.0
        rhs[i] = diag * values[r]


def fix_rows(A: sp.csr_matrix, b: np.ndarray, rows: np.ndarray, values: np.ndarray, diag: float) -> None:
    """Turn rows of an assembled system into Dirichlet rows diag * p_i = diag * value, in place
    (same sparsity; every assembled row holds its diagonal slot, duplicates allowed)."""
    rows = np.asarray(rows, dtype=np.int64)
    _fix_rows(A.indptr, A.indices, A.data, b, rows, np.broadcast_to(np.asarray(values, float), rows.shape).copy(),
              float(diag))


@numba.njit(cache=True)
def _jacobi_rows(indptr, indices, data, b_rows, rows, p, out):
    for r in range(rows.shape[0]):
        i = rows[r]
        diag = 0.0
        acc = b_rows[r]
        for k in range(indptr[r], indptr[r + 1]):
            if indices[k] == i:
                diag += data[k]
            else:
                acc -= data[k] * p[indices[k]]
        out[r] = acc / diag if diag != 0.0 else 0.0


def unconstrained_pressure(A_rows: sp.csr_matrix, b_rows: np.ndarray, rows: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The pressure row i of the unconstrained system would give particle i with its neighbours'
    pressures p fixed (one Jacobi update): (b_i - sum_{j != i} a_ij p_j) / a_ii, for ``A_rows``, the
    original rows ``rows`` of the matrix (as a CSR block of len(rows) rows)."""
    out = np.zeros(len(rows))
    _jacobi_rows(A_rows.indptr, A_rows.indices, A_rows.data, np.asarray(b_rows, float),
                 np.asarray(rows, np.int64), p, out)
    return out
