"""Algebraic multigrid for the PPE: pyamg builds the hierarchy, Numba runs the solve.

pyamg's set-up (strength of connection, splitting or aggregation, interpolation, Galerkin
products) is compiled C++ and worth keeping (classical AMG's interpolation is computed here, the same
bits in less time: :mod:`.ruge_stuben`); its solve phase is a Python recursion calling
one C++ routine per smoothing sweep, wrapped by scipy's Python Krylov loop. At the sizes of a
laptop run (1e4-1e5 unknowns) that Python overhead is as large as the arithmetic, and all of
it runs on one core. Here the hierarchy is copied once into flat arrays and the whole
preconditioned BiCGStab - V-cycles included - runs in one compiled call:

* V-cycle as pyamg's (presmooth, restrict the residual, recurse, prolong, postsmooth; an
  exact coarsest solve by LU), with symmetric Gauss-Seidel sweeps;
* the sweeps are *hybrid* Gauss-Seidel (Gauss-Seidel inside each of a fixed number of
  row blocks, Jacobi across block boundaries, as hypre's hybrid smoother), so the blocks
  run on separate threads; the block count does not depend on the number of threads, so a
  run gives the same bits on 1 or 2 threads;
* on a level too large for the cache, the pre-smoothing from zero computes the residual a few rows behind
  its sweep, while the rows are still in cache (:func:`_smooth_from_zero_residual`), and the sweeps test
  for other blocks' columns only in the rows that have such columns (``reach``, :func:`_row_reach`): the
  same bits, one pass over such a level's matrix fewer a cycle and no per-entry test in most rows;
* matrix-vector products row-parallel, dot products in fixed blocks (deterministic sums);
* the V-cycle smooths a *lumped* fine matrix (``lump`` > 0, :func:`_lumped`): the weak couplings of each row
  moved onto its diagonal, as in the sparsified AMG of Bienz et al. (2016); the Krylov loop keeps the
  exact matrix, so the solution is that of A, and the sweeps read less than half the entries;
* the cycle ends with one more serial sweep over the wall particles' rows and the fluid rows coupled
  to them (:func:`_wall_sweep`): where a surge runs along a wall, a kept hierarchy then needs no more
  iterations than a fresh one, and both fewer.

The fine level always uses the current matrix (smoothing and residuals), even when the
coarse levels come from a hierarchy built a few steps earlier: kept hierarchies then lose
little (docs/performance.md).

AMG methods (``solver.ppe.amg``) are a registry of pyamg set-ups: ``ruge_stuben``
(classical AMG) and ``smoothed_aggregation``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numba
import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from ..registry import Registry
from .ruge_stuben import ruge_stuben

#: indices are cast to unsigned in the hot loops: Numba then skips its negative-index
#: wrap-around test, which made a CSR product 2x slower than scipy's
U = numba.uint64

#: rows per smoothing block at the least; a level smaller than 2 blocks is smoothed serially
MIN_BLOCK_ROWS = 1024
#: number of row blocks of the hybrid Gauss-Seidel smoother and of the blocked dot products
N_BLOCKS = 8
#: a level whose matrix has at least this many entries (12 MiB and more: it streams from memory) computes its
#: residual inside the pre-smoothing (:func:`_smooth_from_zero_residual`); a smaller one stays in cache between
#: the two passes, and there the fused loop cost 5% more of the paper dam break's solve (docs/performance.md)
FUSED_RESIDUAL_MIN_NNZ = 1 << 20
#: the local relaxation of the warm start (:func:`_relax_large_residuals`): the rows holding this share of its
#: squared residual, and the rows of their columns to ``LOCAL_RINGS`` rings, are swept before the first cycle
LOCAL_SHARE = 0.999
LOCAL_RINGS = 2
#: ... unless they are more than this share of the rows: the residual is then not concentrated, and sweeping most
#: rows twice costs more than the iterations it saves (the Zhou case after its impact: 40-80% of the rows)
LOCAL_MAX_SHARE = 0.3
#: a row whose lumped diagonal (:func:`_lumped`) would keep less than this share of its own (or change its sign) is
#: kept whole: a smoother dividing by a small diagonal would amplify its row's error
LUMP_MIN_DIAGONAL = 0.5


def _ruge_stuben(A: sp.csr_matrix, max_coarse: int):
    """pyamg's ``ruge_stuben_solver``, bit for bit, with a compiled interpolation (:mod:`.ruge_stuben`)."""
    return ruge_stuben(A, max_coarse)


def _smoothed_aggregation(A: sp.csr_matrix, max_coarse: int):
    """Local (Gershgorin) weighting of the prolongation smoother: no spectral-radius estimate,
    a third of the set-up time for the same iterations (docs/performance.md)."""
    import pyamg

    return pyamg.smoothed_aggregation_solver(A, symmetry="nonsymmetric", max_coarse=max_coarse,
                                             smooth=("jacobi", {"weighting": "local"}))


#: ``solver.ppe.amg``: name -> pyamg set-up ``setup(A, max_coarse)``; a new AMG method is one function and
#: one line here
AMG_METHODS = Registry("AMG method", "solver.ppe.amg")
AMG_METHODS.add("ruge_stuben", _ruge_stuben)
AMG_METHODS.add("smoothed_aggregation", _smoothed_aggregation)

#: ``solver.ppe.wall_sweep``: name -> whether the sweep that ends each V-cycle (:func:`_wall_sweep`) covers the
#: fluid rows coupled to the walls as well as the walls' (``walls``: the walls alone, the former cycle)
WALL_SWEEPS = Registry("final wall sweep", "solver.ppe.wall_sweep")
WALL_SWEEPS.add("beside_walls", True)
WALL_SWEEPS.add("walls", False)


def build_pyamg(A: sp.csr_matrix, method: str, max_coarse: int = 300):
    """The pyamg hierarchy of ``A`` by the registered ``method``."""
    return AMG_METHODS.get(method)(A, max_coarse)


def without_fixed_couplings(A: sp.csr_matrix) -> sp.csr_matrix:
    """``A`` less the entries a_ij (i != j) in the columns of rows that fix their unknown (a row whose
    only non-zero is its diagonal: the PPE's Dirichlet rows, surface and released fluid, dry walls).
    Those unknowns are known, so the AMG set-up need not interpolate them or from them: on the dam
    break at t = 0.6 s the first coarse level has 1,802 instead of 2,104 rows and a whole run
    needs 6.43 instead of 7.35 PPE iterations a step (docs/performance.md). The fine level of every
    V-cycle still smooths with the full current matrix; only the coarse levels are built from this.
    A new canonical matrix (duplicates summed, zeros dropped), ``A`` untouched; a compiled pass
    (:func:`_drop_fixed_couplings`), a fifth of the NumPy version's time at 3e5 unknowns."""
    S = A
    if not A.has_canonical_format:
        S = sp.csr_matrix(A, copy=True)
        S.sum_duplicates()  # canonical: sorted rows, no duplicates
    ptr, idx, val = _drop_fixed_couplings(S.indptr, S.indices, S.data)
    return sp.csr_matrix((val, idx, ptr), shape=S.shape)


@numba.njit(cache=True)
def _drop_fixed_couplings(ptr, idx, val):
    """CSR arrays of a canonical matrix without its zeros and without the off-diagonal entries in the
    columns of fixed rows (rows whose only non-zero is the diagonal), the order of the rest kept."""
    n = ptr.shape[0] - 1
    fixed = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        nonzero = False
        coupled = False
        for k in range(ptr[i], ptr[i + 1]):
            if val[k] != 0.0:
                nonzero = True
                coupled = coupled or idx[k] != i
        fixed[i] = nonzero and not coupled
    kept = np.zeros(n + 1, dtype=ptr.dtype)
    for i in range(n):
        c = 0
        for k in range(ptr[i], ptr[i + 1]):
            j = idx[k]
            c += val[k] != 0.0 and (j == i or not fixed[j])
        kept[i + 1] = kept[i] + c
    out_idx = np.empty(kept[n], dtype=idx.dtype)
    out_val = np.empty(kept[n], dtype=val.dtype)
    for i in range(n):
        q = kept[i]
        for k in range(ptr[i], ptr[i + 1]):
            j = idx[k]
            if val[k] != 0.0 and (j == i or not fixed[j]):
                out_idx[q] = j
                out_val[q] = val[k]
                q += 1
    return kept, out_idx, out_val


def _blocks(n: int) -> np.ndarray:
    """Row-block boundaries of a level of n rows (fixed by n alone)."""
    nb = max(1, min(N_BLOCKS, n // MIN_BLOCK_ROWS))
    return np.linspace(0, n, nb + 1).astype(np.int64)


def _flatten(mats: list[sp.csr_matrix]):
    """Concatenate CSR matrices: (ptr, idx, val, ptr_start, nnz_start)."""
    ptr_start = np.zeros(len(mats) + 1, dtype=np.int64)
    nnz_start = np.zeros(len(mats) + 1, dtype=np.int64)
    for k, m in enumerate(mats):
        ptr_start[k + 1] = ptr_start[k] + m.shape[0] + 1
        nnz_start[k + 1] = nnz_start[k] + m.nnz
    ptr = np.zeros(max(ptr_start[-1], 1), dtype=np.int64)
    idx = np.zeros(max(nnz_start[-1], 1), dtype=np.int32)
    val = np.zeros(max(nnz_start[-1], 1))
    for k, m in enumerate(mats):
        ptr[ptr_start[k]:ptr_start[k + 1]] = m.indptr
        idx[nnz_start[k]:nnz_start[k + 1]] = m.indices
        val[nnz_start[k]:nnz_start[k + 1]] = m.data
    return ptr, idx, val, ptr_start, nnz_start


@dataclass
class Hierarchy:
    """A multigrid hierarchy in flat arrays for the compiled cycle.

    Level 0 holds no matrix of its own: the current matrix is passed to every solve. Levels
    1..L-1 hold A_l; transfer k maps level k+1 to k (P_k) and back (R_k); the coarsest level
    is solved by LU factors (``lu``, ``piv``).
    """

    n_levels: int
    sizes: np.ndarray  # (L,) rows per level
    vec_start: np.ndarray  # (L+1,) offsets of each level's vectors in the work arrays
    a: tuple  # coarse matrices A_1..A_{L-1}, flattened (ptr, idx, val, ptr_start, nnz_start)
    p: tuple  # prolongations P_0..P_{L-2}
    r: tuple  # restrictions R_0..R_{L-2}
    blocks: np.ndarray  # concatenated block boundaries of every level
    block_start: np.ndarray  # (L+1,) offsets into blocks
    lu: np.ndarray
    piv: np.ndarray
    method: str
    dinv: np.ndarray  # (vec_start[L],) inverse diagonals of levels 1..L-1 at their offsets (level 0: per solve)
    lower_first: np.ndarray  # (L,) bool: level l's rows store their entries j < i first (level 0: per solve)
    reach: np.ndarray  # (vec_start[L],) int: levels 1..L-1's :func:`_row_reach` at their offsets (level 0: per solve)

    @classmethod
    def from_matrix(cls, A: sp.csr_matrix, method: str, max_coarse: int = 300) -> "Hierarchy":
        """The hierarchy pyamg builds for ``A`` without its couplings to fixed unknowns
        (:func:`without_fixed_couplings`); a single level keeps ``A`` itself for its LU."""
        ml = build_pyamg(without_fixed_couplings(A), method, max_coarse)
        levels = ml.levels
        sizes = np.array([lvl.A.shape[0] for lvl in levels], dtype=np.int64)
        vec_start = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        coarse_mats = [sp.csr_matrix(lvl.A) for lvl in levels[1:]]
        for m in coarse_mats:
            m.sort_indices()
        P = [sp.csr_matrix(lvl.P) for lvl in levels[:-1]]
        R = [sp.csr_matrix(lvl.R) for lvl in levels[:-1]]
        blocks = [_blocks(int(n)) for n in sizes]
        block_start = np.concatenate([[0], np.cumsum([len(b) for b in blocks])]).astype(np.int64)
        dense = levels[-1].A.toarray() if len(levels) > 1 else A.toarray()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", sla.LinAlgWarning)
            lu, piv = sla.lu_factor(dense, check_finite=False)
        piv = piv.astype(np.int64)
        if not np.all(np.isfinite(lu)) or np.min(np.abs(np.diag(lu))) <= 1e-12 * np.max(np.abs(np.diag(lu))):
            # a singular coarsest level (an aggregate of decoupled rows): its pseudo-inverse, as pyamg
            lu, piv = np.linalg.pinv(dense), np.full(1, -1, dtype=np.int64)
        a = _flatten(coarse_mats)
        dinv = np.zeros(int(vec_start[-1]))
        lower_first = np.zeros(len(levels), dtype=np.bool_)
        no_rows = np.zeros(0, dtype=np.bool_)
        reach = np.full(int(vec_start[-1]), -1, dtype=np.int32)
        flat_blocks = np.concatenate(blocks)
        for lvl in range(1, len(levels)):
            lower_first[lvl] = _inverse_diagonal(a[0], a[1], a[2], a[3][lvl - 1], a[4][lvl - 1], sizes[lvl], dinv,
                                                 vec_start[lvl], -1, no_rows)
            _row_reach(a[0], a[1], a[3][lvl - 1], a[4][lvl - 1], sizes[lvl], flat_blocks, block_start[lvl],
                       block_start[lvl + 1] - block_start[lvl] - 1, reach, vec_start[lvl])
        return cls(len(levels), sizes, vec_start, a, _flatten(P), _flatten(R),
                   flat_blocks, block_start, lu, piv, method, dinv, lower_first, reach)


# ---------------------------------------------------------------------------------------------
# compiled kernels


@numba.njit(cache=True)
def _spmv_rows(ptr, idx, val, p0, z0, lo, hi, x, x0, y, y0, beta):
    """y[y0+i] = beta * y[y0+i] + (M x[x0:])_i for rows lo <= i < hi of the CSR matrix M at (p0, z0)."""
    for i in range(lo, hi):
        s = 0.0
        for k in range(ptr[U(p0 + i)], ptr[U(p0 + i + 1)]):
            q = U(z0 + k)
            s += val[q] * x[U(x0 + idx[q])]
        if beta == 0.0:
            y[U(y0 + i)] = s
        else:
            y[U(y0 + i)] = beta * y[U(y0 + i)] + s


@numba.njit(cache=True, parallel=True)
def _spmv_blocks(ptr, idx, val, p0, z0, n, x, x0, y, y0, beta):
    for c in numba.prange(N_BLOCKS):
        _spmv_rows(ptr, idx, val, p0, z0, n * c // N_BLOCKS, n * (c + 1) // N_BLOCKS, x, x0, y, y0, beta)


@numba.njit(cache=True)
def _spmv_sub(ptr, idx, val, p0, z0, n, x, x0, y, y0, beta):
    """y[y0:y0+n] = beta * y[...] + M x[x0:]; row blocks on threads when the level is large."""
    if n >= N_BLOCKS * MIN_BLOCK_ROWS // 2:
        _spmv_blocks(ptr, idx, val, p0, z0, n, x, x0, y, y0, beta)
    else:
        _spmv_rows(ptr, idx, val, p0, z0, 0, n, x, x0, y, y0, beta)


@numba.njit(cache=True, inline="always")
def _residual_row(ptr, idx, val, p0, z0, i, x, b, r, o):
    """r_i = b_i - (A x)_i for row i of the CSR matrix at (p0, z0), vectors at offset o."""
    s = 0.0
    for k in range(ptr[U(p0 + i)], ptr[U(p0 + i + 1)]):
        q = U(z0 + k)
        s += val[q] * x[U(o + idx[q])]
    r[U(o + i)] = b[U(o + i)] - s


@numba.njit(cache=True)
def _residual_rows(ptr, idx, val, p0, z0, lo, hi, x, b, r, o):
    for i in range(lo, hi):
        _residual_row(ptr, idx, val, p0, z0, i, x, b, r, o)


@numba.njit(cache=True, parallel=True)
def _residual_blocks(ptr, idx, val, p0, z0, n, x, b, r, o):
    for c in numba.prange(N_BLOCKS):
        _residual_rows(ptr, idx, val, p0, z0, n * c // N_BLOCKS, n * (c + 1) // N_BLOCKS, x, b, r, o)


@numba.njit(cache=True)
def _residual_sub(ptr, idx, val, p0, z0, n, x, b, r, o):
    """r = b - A x on a level's slice at offset o."""
    if n >= N_BLOCKS * MIN_BLOCK_ROWS // 2:
        _residual_blocks(ptr, idx, val, p0, z0, n, x, b, r, o)
    else:
        _residual_rows(ptr, idx, val, p0, z0, 0, n, x, b, r, o)


@numba.njit(cache=True)
def _inverse_diagonal(ptr, idx, val, p0, z0, n, dinv, o, wall_lo, beside):
    """dinv[o+i] = 1 / a_ii of the CSR matrix at (p0, z0) (duplicate diagonal entries summed; 0 where
    the diagonal is 0: such a row is left alone by the smoother). Returns whether every row stores its
    entries left of the diagonal (j < i) before all others (what :func:`_gs_block_from_zero` needs).
    With ``wall_lo`` >= 0 (the fine level; -1 and an empty ``beside`` for a coarse one), the same pass
    marks ``beside[i]`` for the rows that hold a column >= wall_lo (the fluid rows coupled to a wall
    particle: :func:`_near_wall_rows`)."""
    lower_first = True
    for i in range(n):
        d = 0.0
        past = False
        touches = False
        for k in range(ptr[U(p0 + i)], ptr[U(p0 + i + 1)]):
            q = U(z0 + k)
            j = idx[q]
            d += val[q] if j == i else 0.0
            touches = touches or j >= wall_lo
            if j >= i:
                past = True
            elif past:
                lower_first = False
        dinv[U(o + i)] = 1.0 / d if d != 0.0 else 0.0
        if wall_lo >= 0:
            beside[i] = touches
    return lower_first


@numba.njit(cache=True)
def _gs_block(ptr, idx, val, p0, z0, dinv, x, b, o, lo, hi, xold, hybrid, backward, reach):
    """A Gauss-Seidel sweep over rows lo..hi-1, x_i += (b_i - sum_j a_ij x_j) / a_ii (the sum over
    the whole row, the diagonal with the old x_i: no test for the diagonal in the inner loop);
    with ``hybrid``, values of rows outside the block are taken from ``xold`` (before the sweep), tested
    entry by entry only in the rows that have such columns (``reach`` < 0: :func:`_row_reach`)."""
    src = xold if hybrid else x
    width = U(hi - lo) if hybrid else U(1 << 62)
    for s in range(hi - lo):
        i = hi - 1 - s if backward else lo + s
        acc = b[U(o + i)]
        if hybrid and reach[U(o + i)] < 0:
            for k in range(ptr[U(p0 + i)], ptr[U(p0 + i + 1)]):
                q = U(z0 + k)
                j = idx[q]
                # inside the block (one unsigned comparison): the values of this sweep
                acc -= val[q] * (x[U(o + j)] if U(j - lo) < width else src[U(o + j)])
        else:
            for k in range(ptr[U(p0 + i)], ptr[U(p0 + i + 1)]):
                q = U(z0 + k)
                acc -= val[q] * x[U(o + idx[q])]
        d = dinv[U(o + i)]
        if d != 0.0:
            x[U(o + i)] += acc * d


@numba.njit(cache=True)
def _gs_block_from_zero(ptr, idx, val, p0, z0, dinv, x, b, o, lo, hi):
    """The forward sweep of :func:`_gs_block` from x = 0 (the pre-smoothing of a V-cycle): only the
    entries lo <= j < i are non-zero, and they are the start of each row (``_inverse_diagonal``
    checked that), so the row is read up to its first entry j >= i. The same values as the full
    sweep: the entries it skips multiply zeros. :func:`_gs_from_zero_residual` repeats this loop on purpose (as
    one inlined row function Numba made both sweeps 1.6-2x slower)."""
    for i in range(lo, hi):
        acc = b[U(o + i)]
        for k in range(ptr[U(p0 + i)], ptr[U(p0 + i + 1)]):
            q = U(z0 + k)
            j = idx[q]
            if j >= i:
                break
            if j >= lo:
                acc -= val[q] * x[U(o + j)]
        d = dinv[U(o + i)]
        if d != 0.0:
            x[U(o + i)] += acc * d


@numba.njit(cache=True)
def _row_reach(ptr, idx, p0, z0, n, blocks, b0, nb, reach, o):
    """reach[o+i] = the largest column of row i when all its columns lie in row i's smoothing block, else -1
    (its residual then waits for every block: :func:`_smooth_from_zero_residual`)."""
    for blk in range(nb):
        lo, hi = blocks[b0 + blk], blocks[b0 + blk + 1]
        for i in range(lo, hi):
            m = i
            inside = True
            for k in range(ptr[U(p0 + i)], ptr[U(p0 + i + 1)]):
                j = idx[U(z0 + k)]
                inside = inside and lo <= j < hi
                m = max(m, j)
            reach[U(o + i)] = m if inside else -1


@numba.njit(cache=True)
def _gs_from_zero_residual(ptr, idx, val, p0, z0, dinv, x, b, r, o, lo, hi, reach):
    """:func:`_gs_block_from_zero` over rows lo..hi-1 and, a few rows behind it, the residual r = b - A x of
    each row whose columns are all final (``reach``: :func:`_row_reach`), while the row is still in cache;
    rows that read other blocks are left to the caller. The same values as the sweep then the residual."""
    k = lo
    for i in range(lo, hi):
        # the row of _gs_block_from_zero, written out: as an inlined function Numba made both sweeps 1.6-2x slower
        acc = b[U(o + i)]
        for kk in range(ptr[U(p0 + i)], ptr[U(p0 + i + 1)]):
            q = U(z0 + kk)
            j = idx[q]
            if j >= i:
                break
            if j >= lo:
                acc -= val[q] * x[U(o + j)]
        d = dinv[U(o + i)]
        if d != 0.0:
            x[U(o + i)] += acc * d
        while k <= i:
            m = reach[U(o + k)]
            if m > i:
                break
            if m >= 0:
                _residual_row(ptr, idx, val, p0, z0, k, x, b, r, o)
            k += 1
    for k2 in range(k, hi):
        if reach[U(o + k2)] >= 0:
            _residual_row(ptr, idx, val, p0, z0, k2, x, b, r, o)


@numba.njit(cache=True, parallel=True)
def _gs_residual_blocks(ptr, idx, val, p0, z0, dinv, x, b, r, o, blocks, b0, nb, reach):
    for blk in numba.prange(nb):
        _gs_from_zero_residual(ptr, idx, val, p0, z0, dinv, x, b, r, o, blocks[b0 + blk], blocks[b0 + blk + 1],
                               reach)


@numba.njit(cache=True, parallel=True)
def _residual_left_blocks(ptr, idx, val, p0, z0, x, b, r, o, blocks, b0, nb, reach):
    """The residual of the rows :func:`_gs_from_zero_residual` left (``reach`` < 0), block by block."""
    for blk in numba.prange(nb):
        for i in range(blocks[b0 + blk], blocks[b0 + blk + 1]):
            if reach[U(o + i)] < 0:
                _residual_row(ptr, idx, val, p0, z0, i, x, b, r, o)


@numba.njit(cache=True)
def _smooth_from_zero_residual(ptr, idx, val, p0, z0, dinv, n, x, b, r, o, blocks, b0, nb, reach):
    """One forward hybrid sweep of an x that is 0 (rows storing their lower entries first), then r = b - A x:
    the residual of most rows computed inside the sweep (:func:`_gs_from_zero_residual`), of the rest after it
    (none with one block). The same bits as :func:`_hybrid_gs` then :func:`_residual_sub`, one pass over the
    matrix fewer."""
    if nb == 1:
        _gs_from_zero_residual(ptr, idx, val, p0, z0, dinv, x, b, r, o, 0, n, reach)
    else:
        _gs_residual_blocks(ptr, idx, val, p0, z0, dinv, x, b, r, o, blocks, b0, nb, reach)
        _residual_left_blocks(ptr, idx, val, p0, z0, x, b, r, o, blocks, b0, nb, reach)


@numba.njit(cache=True, parallel=True)
def _gs_blocks(ptr, idx, val, p0, z0, dinv, x, b, o, blocks, b0, nb, xold, backward, from_zero, reach):
    for blk in numba.prange(nb):
        lo, hi = blocks[b0 + blk], blocks[b0 + blk + 1]
        if from_zero:
            _gs_block_from_zero(ptr, idx, val, p0, z0, dinv, x, b, o, lo, hi)
        else:
            _gs_block(ptr, idx, val, p0, z0, dinv, x, b, o, lo, hi, xold, True, backward, reach)


@numba.njit(cache=True)
def _hybrid_gs(ptr, idx, val, p0, z0, dinv, n, x, b, o, blocks, b0, nb, xold, backward, reach, from_zero=False):
    """One hybrid Gauss-Seidel sweep: Gauss-Seidel within each row block, the values of other
    blocks from before the sweep, so that blocks are independent and run in parallel; one
    block is plain Gauss-Seidel. ``from_zero``: a forward sweep of an x that is 0 (the values of
    other blocks are then 0 and need no copy)."""
    if nb == 1:
        if from_zero:
            _gs_block_from_zero(ptr, idx, val, p0, z0, dinv, x, b, o, 0, n)
        else:
            _gs_block(ptr, idx, val, p0, z0, dinv, x, b, o, 0, n, xold, False, backward, reach)
        return
    if not from_zero:
        for i in range(n):
            xold[o + i] = x[o + i]
    _gs_blocks(ptr, idx, val, p0, z0, dinv, x, b, o, blocks, b0, nb, xold, backward, from_zero, reach)


@numba.njit(cache=True)
def _lu_solve(lu, piv, rhs, out, o):
    """out[o:o+n] = A^-1 rhs[o:o+n] from LAPACK getrf factors (or, when piv[0] < 0, ``lu`` is the
    pseudo-inverse itself)."""
    n = lu.shape[0]
    if piv[0] < 0:
        for i in range(n):
            s = 0.0
            for k in range(n):
                s += lu[i, k] * rhs[o + k]
            out[o + i] = s
        return
    y = rhs[o:o + n].copy()
    for i in range(n):
        j = piv[i]
        if j != i:
            t = y[i]
            y[i] = y[j]
            y[j] = t
    for i in range(n):
        s = y[i]
        for k in range(i):
            s -= lu[i, k] * y[k]
        y[i] = s
    for i in range(n - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, n):
            s -= lu[i, k] * y[k]
        y[i] = s / lu[i, i]
    out[o:o + n] = y


@numba.njit(cache=True)
def _level_matrix(lvl, f_ptr, f_idx, f_val, a_ptr, a_idx, a_val, a_ps, a_zs):
    """(ptr, idx, val, p0, z0) of level lvl: the current fine matrix at level 0."""
    if lvl == 0:
        return f_ptr, f_idx, f_val, 0, 0
    return a_ptr, a_idx, a_val, a_ps[lvl - 1], a_zs[lvl - 1]


@numba.njit(cache=True)
def _smooth(ptr, idx, val, p0, z0, dinv, n, x, b, o, blocks, b0, nb, xold, sweeps, post, from_zero, reach):
    """``sweeps`` alternating sweeps, forward first (2 = pyamg's symmetric Gauss-Seidel, pre and
    post); an odd count post-smooths backward first (1 = forward before, backward after).
    ``from_zero``: x is 0 and its rows store their lower entries first (the first sweep skips the rest)."""
    flip = post and sweeps % 2 == 1
    for s in range(sweeps):
        backward = (s % 2 == 1) != flip
        _hybrid_gs(ptr, idx, val, p0, z0, dinv, n, x, b, o, blocks, b0, nb, xold, backward, reach,
                   from_zero and s == 0 and not backward)


@numba.njit(cache=True)
def _vcycle(f_ptr, f_idx, f_val, rhs, out, n_levels, sizes, vs, a_ptr, a_idx, a_val, a_ps, a_zs,
            p_ptr, p_idx, p_val, p_ps, p_zs, r_ptr, r_idx, r_val, r_ps, r_zs, blocks, bs, lu, piv,
            dinv, lower_first, reach, sweeps, xw, bw, rw, xold, wall_rows, n_beside):
    """out = M^-1 rhs by one V-cycle from a zero initial guess (pyamg's cycle, symmetric
    Gauss-Seidel pre- and post-smoothing with ``sweeps`` sweeps each); ``dinv`` holds every level's
    inverse diagonal at the levels' vector offsets, ``lower_first`` whether each level's rows store
    their lower entries first (its pre-smoothing from 0 then reads only those, and with one sweep on a level of
    FUSED_RESIDUAL_MIN_NNZ entries or more computes the residual inside it), ``reach`` each level's
    :func:`_row_reach`. The fine level's
    ``wall_rows`` (the first ``n_beside`` of them the fluid's beside the walls, then the wall particles') get
    one more Gauss-Seidel sweep at the very end (:func:`_wall_sweep`)."""
    n0 = sizes[0]
    for i in range(n0):
        bw[i] = rhs[i]
    L = n_levels
    for lvl in range(L - 1):
        o = vs[lvl]
        n = sizes[lvl]
        for i in range(n):
            xw[o + i] = 0.0
        ptr, idx, val, p0, z0 = _level_matrix(lvl, f_ptr, f_idx, f_val, a_ptr, a_idx, a_val, a_ps, a_zs)
        nb = bs[lvl + 1] - bs[lvl] - 1
        if sweeps == 1 and lower_first[lvl] and ptr[p0 + n] - ptr[p0] >= FUSED_RESIDUAL_MIN_NNZ:
            _smooth_from_zero_residual(ptr, idx, val, p0, z0, dinv, n, xw, bw, rw, o, blocks, bs[lvl], nb, reach)
        else:
            _smooth(ptr, idx, val, p0, z0, dinv, n, xw, bw, o, blocks, bs[lvl], nb, xold, sweeps, False,
                    lower_first[lvl], reach)
            _residual_sub(ptr, idx, val, p0, z0, n, xw, bw, rw, o)
        # b_{l+1} = R_l r_l
        _spmv_sub(r_ptr, r_idx, r_val, r_ps[lvl], r_zs[lvl], sizes[lvl + 1], rw, o, bw, vs[lvl + 1], 0.0)
    if L == 1:
        _lu_solve(lu, piv, bw, xw, 0)
    else:
        _lu_solve(lu, piv, bw, xw, vs[L - 1])
    for lvl in range(L - 2, -1, -1):
        o = vs[lvl]
        # x_l += P_l x_{l+1}
        _spmv_sub(p_ptr, p_idx, p_val, p_ps[lvl], p_zs[lvl], sizes[lvl], xw, vs[lvl + 1], xw, o, 1.0)
        ptr, idx, val, p0, z0 = _level_matrix(lvl, f_ptr, f_idx, f_val, a_ptr, a_idx, a_val, a_ps, a_zs)
        nb = bs[lvl + 1] - bs[lvl] - 1
        _smooth(ptr, idx, val, p0, z0, dinv, sizes[lvl], xw, bw, o, blocks, bs[lvl], nb, xold, sweeps, True,
                False, reach)
    _wall_sweep(f_ptr, f_idx, f_val, dinv, xw, bw, wall_rows, n_beside)
    for i in range(n0):
        out[i] = xw[i]


@numba.njit(cache=True)
def _mark_lumped_row(ptr, idx, val, i, theta, keep):
    """Marks in ``keep`` the entries of row i that :func:`_lumped` keeps; returns (their count, 1 / a_ii)."""
    big = 0.0
    d = 0.0
    has_diagonal = False
    for k in range(ptr[U(i)], ptr[U(i + 1)]):
        if idx[U(k)] == i:
            d += val[U(k)]
            has_diagonal = True
        else:
            big = max(big, abs(val[U(k)]))
    moved = 0.0
    first = True
    c = 0
    for k in range(ptr[U(i)], ptr[U(i + 1)]):
        a = abs(val[U(k)])
        if idx[U(k)] == i:
            kept = first
            first = False
        else:
            kept = a > 0.0 and a >= theta * big
            moved += 0.0 if kept else val[U(k)]
        keep[U(k)] = kept
        c += kept
    if not has_diagonal or (d + moved) * d <= 0.0 or abs(d + moved) < LUMP_MIN_DIAGONAL * abs(d):
        for k in range(ptr[U(i)], ptr[U(i + 1)]):
            keep[U(k)] = True
        c = ptr[U(i + 1)] - ptr[U(i)]
    return c, (1.0 / d if d != 0.0 else 0.0)


@numba.njit(cache=True)
def _lumped(ptr, idx, val, n, theta):
    """The fine matrix the V-cycle smooths, and the inverse diagonal of ``A`` itself: each row's off-diagonal
    entries smaller than ``theta`` times its largest one in magnitude (and its zeros) moved onto its diagonal, so
    that the row sums stay (the lumped sparsification of Bienz, Falgout, Gropp, Olson & Schroder 2016); every
    diagonal entry summed into the first. A row with no diagonal entry, or whose diagonal would fall below
    ``LUMP_MIN_DIAGONAL`` of its own, is kept whole. The order of the kept entries is A's, so a row that stores its
    lower entries first still does. Returns (ptr, idx, val, dinv of A)."""
    keep = np.zeros(idx.shape[0], dtype=np.bool_)
    s_ptr = np.zeros(n + 1, dtype=ptr.dtype)
    dinv = np.empty(n)
    for i in range(n):
        c, dinv[U(i)] = _mark_lumped_row(ptr, idx, val, i, theta, keep)
        s_ptr[i + 1] = s_ptr[i] + c
    s_idx = np.empty(s_ptr[n], dtype=idx.dtype)
    s_val = np.empty(s_ptr[n])
    for i in range(n):
        q = s_ptr[i]
        diagonal = -1
        moved = 0.0
        for k in range(ptr[U(i)], ptr[U(i + 1)]):
            if keep[U(k)]:
                s_idx[q] = idx[U(k)]
                s_val[q] = val[U(k)]
                if idx[U(k)] == i and diagonal < 0:
                    diagonal = q
                q += 1
            else:
                moved += val[U(k)]
        if diagonal >= 0:
            s_val[diagonal] += moved
    return s_ptr, s_idx, s_val, dinv


def lumped(A: sp.csr_matrix, theta: float) -> sp.csr_matrix:
    """:func:`_lumped`'s matrix of A (A itself for theta = 0)."""
    if theta <= 0.0:
        return A
    ptr, idx, val, _ = _lumped(A.indptr.astype(np.int64, copy=False), A.indices.astype(np.int32, copy=False),
                               np.asarray(A.data, dtype=np.float64), A.shape[0], float(theta))
    return sp.csr_matrix((val, idx, ptr), shape=A.shape)


@numba.njit(cache=True)
def _near_wall_rows(beside, lo, n):
    """The rows the cycle sweeps once more at its end (:func:`_wall_sweep`), ascending: those flagged in
    ``beside`` (the fluid rows coupled to a wall, flagged by :func:`_inverse_diagonal`'s pass) and the fine
    level's rows lo..n-1 (the wall particles')."""
    count = 0
    for i in range(n):
        count += beside[i] or i >= lo
    rows = np.empty(count, dtype=np.int64)
    c = 0
    for i in range(n):
        if beside[i] or i >= lo:
            rows[c] = i
            c += 1
    return rows


@numba.njit(cache=True)
def _gs_rows(ptr, idx, val, dinv, x, b, rows, m, backward):
    """A Gauss-Seidel sweep of the fine level over the first ``m`` listed rows, in their order or reversed."""
    for s in range(m):
        i = rows[m - 1 - s] if backward else rows[s]
        acc = b[U(i)]
        for k in range(ptr[U(i)], ptr[U(i + 1)]):
            acc -= val[U(k)] * x[U(idx[U(k)])]
        d = dinv[U(i)]
        if d != 0.0:
            x[U(i)] += acc * d


@numba.njit(cache=True)
def _wall_sweep(ptr, idx, val, dinv, x, b, rows, n_beside):
    """Gauss-Seidel over ``rows`` (:func:`_near_wall_rows`: the ``n_beside`` fluid rows coupled to a wall, then
    the wall particles' rows), forward, then backward over the fluid ones again; serial, so the same bits on any
    thread count. A wall particle's pressure is an average of the adjacent fluid's (or its Neumann condition),
    with weights that change as the fluid moves past the wall, and a kept hierarchy's interpolation holds the
    weights of its build; the fluid beside the wall, along a bed where a thin surge runs, carries an error smooth
    along the wall that the coarse levels correct badly even when fresh. After four cycles 84% of the squared
    residual of a 10-step-old hierarchy (70% of a fresh one's) sat on 80 bottom-row fluid particles at the toe of
    the surge, 3e5 particles. The sweep over ~2% of the unknowns there: 6.5 -> 4.5 BiCGStab iterations (kept),
    5 -> 4.5 (fresh), as a symmetric sweep over all of them does; a sweep over the wall rows alone (this
    function's first form), even an exact solve of them, gains half an iteration at most (docs/performance.md)."""
    if rows.shape[0] > 0:
        _gs_rows(ptr, idx, val, dinv, x, b, rows, rows.shape[0], False)
        _gs_rows(ptr, idx, val, dinv, x, b, rows, n_beside, True)


@numba.njit(cache=True)
def _large_residual_rows(ptr, idx, r, share, rings):
    """The rows, ascending, whose |r_i| has a binary exponent at least e, the largest e such that these rows hold
    ``share`` of ||r||^2 (a histogram by exponent: one pass, no sort), and the columns of their rows to ``rings``
    rings."""
    n = r.shape[0]
    bits = r.view(np.int64)
    hist = np.zeros(2048)
    total = 0.0
    for i in range(n):
        v = r[i] * r[i]
        hist[(bits[i] >> 52) & 0x7FF] += v
        total += v
    cut = 0
    acc = 0.0
    for e in range(2047, -1, -1):
        acc += hist[e]
        if acc >= share * total:
            cut = e
            break
    marked = np.zeros(n, dtype=np.bool_)
    rows = np.empty(n, dtype=np.int64)
    m = 0
    for i in range(n):
        if ((bits[i] >> 52) & 0x7FF) >= cut and r[i] != 0.0:
            marked[i] = True
            rows[m] = i
            m += 1
    lo = 0
    for _ in range(rings):
        hi = m
        for t in range(lo, hi):
            for k in range(ptr[U(rows[t])], ptr[U(rows[t] + 1)]):
                j = idx[U(k)]
                if not marked[j]:
                    marked[j] = True
                    rows[m] = j
                    m += 1
        lo = hi
    return np.nonzero(marked)[0]


@numba.njit(cache=True)
def _relax_large_residuals(ptr, idx, val, dinv, x, b, r, sweeps):
    """Adaptive relaxation of the warm start (Ruede 1993): ``sweeps`` symmetric Gauss-Seidel sweeps of the fine
    level over the rows of its largest residuals (:func:`_large_residual_rows` with LOCAL_SHARE and LOCAL_RINGS),
    then r = b - A x again. From one step to the next the pressure changes most in a few places (at the dam
    break's toe, 10 rows held 92% of ||b - A p_n||^2 at 3e5 particles); a V-cycle reduces a residual there no
    faster than anywhere, at the cost of a pass over every row. Nothing is swept when those rows are more than
    LOCAL_MAX_SHARE of all. Returns the number of rows swept."""
    rows = _large_residual_rows(ptr, idx, r, LOCAL_SHARE, LOCAL_RINGS)
    m = rows.shape[0]
    if m > LOCAL_MAX_SHARE * x.shape[0]:
        return 0
    for _ in range(sweeps):
        _gs_rows(ptr, idx, val, dinv, x, b, rows, m, False)
        _gs_rows(ptr, idx, val, dinv, x, b, rows, m, True)
    _residual_sub(ptr, idx, val, 0, 0, x.shape[0], x, b, r, 0)
    return m


@numba.njit(cache=True)
def _dot(a, b):
    """Dot product summed in fixed blocks, in order (the same bits on any number of threads)."""
    n = a.shape[0]
    t = 0.0
    for blk in range(N_BLOCKS):
        s = 0.0
        for i in range(n * blk // N_BLOCKS, n * (blk + 1) // N_BLOCKS):
            s += a[U(i)] * b[U(i)]
        t += s
    return t


@numba.njit(cache=True)
def _axpby(y, a, x, b, z):
    """y = a x + b z."""
    for i in range(y.shape[0]):
        y[i] = a * x[i] + b * z[i]


@numba.njit(cache=True)
def _cycle_workspace(f_ptr, f_idx, f_val, n, total, coarse_dinv, coarse_lower_first, wall_lo, beside, coarse_reach,
                     blocks, bs):
    """The V-cycle's work vectors over all levels (x, b, r, the previous x of the hybrid sweeps), the
    inverse diagonals of every level and whether each level stores its lower entries first (the fine
    level's from the current matrix), and the rows of the final sweep with the number of fluid rows among
    them (:func:`_near_wall_rows`; the wall particles' rows start at ``wall_lo``; ``beside``: with the fluid's)."""
    dinv = coarse_dinv.copy()
    lower_first = coarse_lower_first.copy()
    near = np.zeros(n, dtype=np.bool_)  # the fluid rows coupled to a wall, with ``beside``
    lower_first[0] = _inverse_diagonal(f_ptr, f_idx, f_val, 0, 0, n, dinv, 0, wall_lo if beside else n, near)
    wall_rows = _near_wall_rows(near, wall_lo, n)
    n_beside = np.searchsorted(wall_rows, wall_lo)
    reach = coarse_reach.copy()
    _row_reach(f_ptr, f_idx, 0, 0, n, blocks, bs[0], bs[1] - bs[0] - 1, reach, 0)
    return (np.zeros(total), np.zeros(total), np.zeros(total), np.zeros(total), dinv, lower_first, reach,
            wall_rows, n_beside)


@numba.njit(cache=True)
def _direction(p, r, v, it, rho, rho_old, alpha, omega):
    """BiCGStab's search direction: p = r (first iteration), else p = r + beta (p - omega v)."""
    n = p.shape[0]
    if it == 1:
        for i in range(n):
            p[i] = r[i]
    else:
        beta = (rho / rho_old) * (alpha / omega)
        for i in range(n):
            p[i] = r[i] + beta * (p[i] - omega * v[i])


@numba.njit(cache=True)
def _update_x(x, alpha, phat, omega, shat):
    """x += alpha phat + omega shat."""
    for i in range(x.shape[0]):
        x[i] += alpha * phat[i] + omega * shat[i]


@numba.njit(cache=True)
def _start(f_ptr, f_idx, f_val, dinv, x, b, rtol, local_sweeps):
    """BiCGStab's start: (r = b - A x, ||b||, ||r||), x relaxed first where its residual is largest
    (:func:`_relax_large_residuals`, ``local_sweeps`` > 0), x = 0 for b = 0."""
    n = b.shape[0]
    r = np.empty(n)
    _residual_sub(f_ptr, f_idx, f_val, 0, 0, n, x, b, r, 0)
    bnorm = np.sqrt(_dot(b, b))
    if bnorm == 0.0:
        x[:] = 0.0
        return r, 0.0, 0.0
    rnorm = np.sqrt(_dot(r, r))
    if local_sweeps > 0 and rnorm > rtol * bnorm and _relax_large_residuals(f_ptr, f_idx, f_val, dinv, x, b, r,
                                                                              local_sweeps) > 0:
        rnorm = np.sqrt(_dot(r, r))
    return r, bnorm, rnorm


@numba.njit(cache=True)
def _bicgstab(f_ptr, f_idx, f_val, b, x, rtol, maxiter, n_levels, sizes, vs, a_ptr, a_idx, a_val, a_ps,
              a_zs, p_ptr, p_idx, p_val, p_ps, p_zs, r_ptr, r_idx, r_val, r_ps, r_zs, blocks, bs, lu, piv,
              coarse_dinv, coarse_lower_first, coarse_reach, sweeps, wall_lo, beside, local_sweeps, lump):
    """Right-preconditioned BiCGStab (van der Vorst 1992), a V-cycle a preconditioner application, from x (overwritten;
    first ``local_sweeps`` sweeps of :func:`_relax_large_residuals`). The V-cycle's fine level is A lumped by
    :func:`_lumped` (``lump`` > 0) or A. Returns (iterations, relative residual recomputed from x). Rows >=
    ``wall_lo``: walls (see _cycle_workspace)."""
    n = b.shape[0]
    if lump > 0.0:
        s_ptr, s_idx, s_val, a_dinv = _lumped(f_ptr, f_idx, f_val, n, lump)
    else:
        s_ptr, s_idx, s_val, a_dinv = f_ptr, f_idx, f_val, np.empty(0)
    xw, bw, rw, xold, dinv, lower_first, reach, wall_rows, n_beside = _cycle_workspace(
        s_ptr, s_idx, s_val, n, vs[n_levels], coarse_dinv, coarse_lower_first, wall_lo, beside, coarse_reach, blocks,
        bs)
    r, bnorm, rnorm = _start(f_ptr, f_idx, f_val, a_dinv if lump > 0.0 else dinv, x, b, rtol, local_sweeps)
    if rnorm <= rtol * bnorm:
        return 0, rnorm / bnorm if bnorm > 0.0 else 0.0
    rhat = r.copy()
    p, v, phat, shat, s, t = np.zeros(n), np.zeros(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    rho_old = 1.0
    alpha = 1.0
    omega = 1.0
    it = 0
    while it < maxiter:
        it += 1
        rho = _dot(rhat, r)
        if rho == 0.0 or not np.isfinite(rho):
            break
        _direction(p, r, v, it, rho, rho_old, alpha, omega)
        _vcycle(s_ptr, s_idx, s_val, p, phat, n_levels, sizes, vs, a_ptr, a_idx, a_val, a_ps, a_zs, p_ptr,
                p_idx, p_val, p_ps, p_zs, r_ptr, r_idx, r_val, r_ps, r_zs, blocks, bs, lu, piv, dinv, lower_first,
                reach, sweeps, xw, bw, rw, xold, wall_rows, n_beside)
        _spmv_sub(f_ptr, f_idx, f_val, 0, 0, n, phat, 0, v, 0, 0.0)
        rv = _dot(rhat, v)
        if rv == 0.0 or not np.isfinite(rv):
            break
        alpha = rho / rv
        _axpby(s, 1.0, r, -alpha, v)
        snorm = np.sqrt(_dot(s, s))
        if snorm <= rtol * bnorm:
            for i in range(n):
                x[i] += alpha * phat[i]
            rnorm = snorm
            break
        _vcycle(s_ptr, s_idx, s_val, s, shat, n_levels, sizes, vs, a_ptr, a_idx, a_val, a_ps, a_zs, p_ptr,
                p_idx, p_val, p_ps, p_zs, r_ptr, r_idx, r_val, r_ps, r_zs, blocks, bs, lu, piv, dinv, lower_first,
                reach, sweeps, xw, bw, rw, xold, wall_rows, n_beside)
        _spmv_sub(f_ptr, f_idx, f_val, 0, 0, n, shat, 0, t, 0, 0.0)
        tt = _dot(t, t)
        omega = _dot(t, s) / tt if tt > 0.0 else 0.0
        _update_x(x, alpha, phat, omega, shat)
        _axpby(r, 1.0, s, -omega, t)
        rnorm = np.sqrt(_dot(r, r))
        rho_old = rho
        if rnorm <= rtol * bnorm or omega == 0.0:
            break
    _residual_sub(f_ptr, f_idx, f_val, 0, 0, n, x, b, r, 0)
    return it, np.sqrt(_dot(r, r)) / bnorm


def bicgstab_amg(A: sp.csr_matrix, b: np.ndarray, x0: np.ndarray, hierarchy: Hierarchy, rtol: float,
                 maxiter: int, sweeps: int = 2, wall_rows_from: int | None = None,
                 beside_walls: bool = True, local_sweeps: int = 0,
                 lump: float = 0.0) -> tuple[np.ndarray, int, float]:
    """Solve A x = b by BiCGStab preconditioned with one V-cycle of ``hierarchy`` (its coarse levels;
    the fine level is A itself, lumped by :func:`_lumped` where ``lump`` > 0: the hierarchy should then be
    built from :func:`lumped`'s matrix), its rows from ``wall_rows_from`` on (the wall particles') and the
    rows coupled to them (``beside_walls``; else those rows alone) swept once more at the end of each cycle
    (:func:`_wall_sweep`; None: no rows); the warm start first relaxed where its residual is largest
    (``local_sweeps``: :func:`_relax_large_residuals`; 0: not). Returns (x, iterations, relative residual
    ||b - A x|| / ||b||)."""
    if hierarchy.sizes[0] != A.shape[0]:
        raise ValueError(f"hierarchy of {hierarchy.sizes[0]} unknowns for a matrix of {A.shape[0]}")
    x = np.array(x0, dtype=np.float64, copy=True)
    h = hierarchy
    its, res = _bicgstab(A.indptr.astype(np.int64, copy=False), A.indices.astype(np.int32, copy=False), A.data,
                         np.ascontiguousarray(b, float),
                         x, float(rtol), int(maxiter), h.n_levels, h.sizes, h.vec_start, *h.a, *h.p, *h.r,
                         h.blocks, h.block_start, h.lu, h.piv, h.dinv, h.lower_first, h.reach, int(sweeps),
                         _tail(wall_rows_from, A.shape[0]), bool(beside_walls), int(local_sweeps), float(lump))
    return x, int(its), float(res)


def _tail(wall_rows_from: int | None, n: int) -> int:
    return n if wall_rows_from is None else min(max(int(wall_rows_from), 0), n)


def vcycle(A: sp.csr_matrix, hierarchy: Hierarchy, rhs: np.ndarray, sweeps: int = 2,
           wall_rows_from: int | None = None, beside_walls: bool = True, lump: float = 0.0) -> np.ndarray:
    """One V-cycle from a zero guess (for tests and benchmarks); its fine level A lumped by ``lump``."""
    h = hierarchy
    out = np.empty(A.shape[0])
    A = lumped(A, lump)
    f_ptr, f_idx = A.indptr.astype(np.int64, copy=False), A.indices.astype(np.int32, copy=False)
    xw, bw, rw, xold, dinv, lower_first, reach, wall_rows, n_beside = _cycle_workspace(
        f_ptr, f_idx, A.data, A.shape[0], h.vec_start[h.n_levels], h.dinv, h.lower_first,
        _tail(wall_rows_from, A.shape[0]), bool(beside_walls), h.reach, h.blocks, h.block_start)
    _vcycle(f_ptr, f_idx, A.data, np.ascontiguousarray(rhs, float), out, h.n_levels, h.sizes, h.vec_start, *h.a,
            *h.p, *h.r, h.blocks, h.block_start, h.lu, h.piv, dinv, lower_first, reach, int(sweeps), xw, bw, rw, xold,
            wall_rows, n_beside)
    return out
