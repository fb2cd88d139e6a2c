"""The PPE's linear solvers: the compiled V-cycle is pyamg's, the compiled BiCGStab converges, gives the
same bits on any number of threads, and a kept hierarchy is rebuilt when it slows the solve."""

import numba
import numpy as np
import pyamg
import pytest
import scipy.sparse as sp
from pyamg.relaxation.smoothing import change_smoothers

from isph.solver import amg
from isph.solver.linear_solvers import REBUILD_COST, CompiledAMGSolver, make_linear_solver
from isph.solver.pressure import fix_rows, unconstrained_pressure


def _poisson(n=48, nonsymmetric=True, seed=0):
    """A 2-D five-point Poisson matrix with a few Dirichlet (identity) rows and, optionally, a
    non-symmetric perturbation like the PPE's corrected rows."""
    A = pyamg.gallery.poisson((n, n), format="csr").astype(float)
    rng = np.random.default_rng(seed)
    if nonsymmetric:
        A = A + sp.diags(0.2 * rng.random(n * n - 1), 1)
    A = sp.csr_matrix(A)
    A.sort_indices()
    return A


@pytest.mark.parametrize("method", ["ruge_stuben", "smoothed_aggregation"])
def test_compiled_vcycle_is_pyamgs_vcycle(method, monkeypatch):
    monkeypatch.setattr(amg, "MIN_BLOCK_ROWS", 10 ** 9)  # one block: plain Gauss-Seidel, as pyamg
    A = _poisson()
    h = amg.Hierarchy.from_matrix(A, method)
    ml = amg.build_pyamg(A, method, 300)
    v = np.random.default_rng(1).random(A.shape[0])
    mine = amg.vcycle(A, h, v, sweeps=2)  # symmetric Gauss-Seidel before and after: pyamg's default
    theirs = ml.aspreconditioner(cycle="V") @ v
    assert h.n_levels >= 2
    np.testing.assert_allclose(mine, theirs, rtol=1e-10, atol=1e-12 * np.abs(theirs).max())


def test_a_vcycle_whose_fine_level_computes_its_residual_inside_the_sweep_is_pyamgs(monkeypatch):
    """A fine level of at least FUSED_RESIDUAL_MIN_NNZ entries takes the fused pre-smoothing; one sweep
    (forward before, backward after) is then pyamg's V-cycle with those smoothers."""
    monkeypatch.setattr(amg, "MIN_BLOCK_ROWS", 10 ** 9)  # one block: plain Gauss-Seidel, as pyamg
    A = _poisson(460, nonsymmetric=False)
    assert A.nnz >= amg.FUSED_RESIDUAL_MIN_NNZ
    h = amg.Hierarchy.from_matrix(A, "ruge_stuben")
    ml = amg.build_pyamg(A, "ruge_stuben", 300)
    change_smoothers(ml, ("gauss_seidel", {"sweep": "forward"}), ("gauss_seidel", {"sweep": "backward"}))
    v = np.random.default_rng(9).random(A.shape[0])
    theirs = ml.aspreconditioner(cycle="V") @ v
    np.testing.assert_allclose(amg.vcycle(A, h, v, sweeps=1), theirs, rtol=1e-10, atol=1e-12 * np.abs(theirs).max())


def _fluid_and_walls(n: int, seed: int):
    """A 2-D Laplacian for the fluid (n x n) and, after it, a row of wall unknowns, each the weighted average
    of the fluid beside it (the PPE's extrapolated wall rows), the bottom fluid row coupled to them. ``seed``
    draws the weights: two seeds are the same walls after the fluid has moved."""
    rng = np.random.default_rng(seed)
    nf = n * n
    A = sp.lil_matrix((nf + n, nf + n))
    A[:nf, :nf] = pyamg.gallery.poisson((n, n), format="lil").astype(float)
    for k in range(n):
        cols = [c for c in (k - 1, k, k + 1) if 0 <= c < n]
        w = rng.random(len(cols)) + 0.2
        A[nf + k, nf + k] = 1.0
        for c, wc in zip(cols, w / w.sum()):
            A[nf + k, c] = -wc
        A[k, nf + k] = -1.0
        A[k, k] += 1.0
    A = sp.csr_matrix(A)
    A.sort_indices()
    return A, nf


def test_the_wall_sweep_covers_the_wall_rows_and_the_fluid_rows_coupled_to_them():
    A, nf = _fluid_and_walls(40, 2)
    h = amg.Hierarchy.from_matrix(A, "ruge_stuben")
    ptr, idx, n = A.indptr.astype(np.int64), A.indices.astype(np.int32), A.shape[0]

    def swept(wall_lo, beside):
        out = amg._cycle_workspace(ptr, idx, A.data, n, h.vec_start[h.n_levels], h.dinv, h.lower_first, wall_lo,
                                   beside, h.reach, h.blocks, h.block_start)
        return out[7], out[8]

    # the bottom fluid row (k = 0..39, coupled to wall k) and the 40 walls, ascending; 40 of them fluid
    rows, n_beside = swept(nf, True)
    np.testing.assert_array_equal(rows, np.concatenate([np.arange(40), np.arange(nf, nf + 40)]))
    assert n_beside == 40
    rows, n_beside = swept(nf, False)  # `walls`
    np.testing.assert_array_equal(rows, np.arange(nf, nf + 40))
    assert n_beside == 0
    assert swept(n, True)[0].size == 0


def test_the_walls_form_of_the_sweep_is_the_forward_sweep_over_the_wall_rows():
    """``solver.ppe.wall_sweep = "walls"``: the cycle of before, a forward Gauss-Seidel sweep over the wall rows."""
    old, nf = _fluid_and_walls(40, 1)
    A, _ = _fluid_and_walls(40, 2)
    h = amg.Hierarchy.from_matrix(old, "ruge_stuben")
    v = np.random.default_rng(4).random(A.shape[0])
    plain = amg.vcycle(A, h, v, sweeps=1)
    walls = amg.vcycle(A, h, v, sweeps=1, wall_rows_from=nf, beside_walls=False)
    expected = plain.copy()
    d = A.diagonal()
    for i in range(nf, A.shape[0]):
        lo, hi = A.indptr[i], A.indptr[i + 1]
        expected[i] += (v[i] - A.data[lo:hi] @ expected[A.indices[lo:hi]]) / d[i]
    np.testing.assert_allclose(walls, expected, rtol=1e-13, atol=1e-13 * np.abs(expected).max())
    assert not np.allclose(walls, amg.vcycle(A, h, v, sweeps=1, wall_rows_from=nf))  # beside_walls differs


def test_the_wall_sweep_cuts_the_residual_a_kept_hierarchys_cycle_leaves_beside_the_walls():
    """A hierarchy built before the fluid moved interpolates the walls' old weights, and the backward
    post-smoothing updates the wall rows (the last ones) before the fluid values they average: after a
    cycle the residual on the walls and the fluid beside them is of the order of the input. The final
    sweep over those rows cuts it four-fold here (0.25 of it measured)."""
    old, nf = _fluid_and_walls(40, 1)
    A, _ = _fluid_and_walls(40, 2)
    h = amg.Hierarchy.from_matrix(old, "ruge_stuben")
    near = np.concatenate([np.arange(40), np.arange(nf, A.shape[0])])
    v = np.random.default_rng(4).random(A.shape[0])
    without = v - A @ amg.vcycle(A, h, v, sweeps=1)
    with_sweep = v - A @ amg.vcycle(A, h, v, sweeps=1, wall_rows_from=nf)
    assert np.abs(without[nf:]).max() > 0.1 * np.abs(v).max()
    assert np.linalg.norm(with_sweep[near]) < 0.35 * np.linalg.norm(without[near])
    np.testing.assert_array_equal(amg.vcycle(A, h, v, sweeps=1, wall_rows_from=A.shape[0]),
                                  amg.vcycle(A, h, v, sweeps=1))  # no wall rows: the plain cycle
    b = A @ np.random.default_rng(5).random(A.shape[0])
    x, its, res = amg.bicgstab_amg(A, b, np.zeros_like(b), h, 1e-10, 200, 1, wall_rows_from=nf)
    assert res <= 1e-10 and np.linalg.norm(b - A @ x) / np.linalg.norm(b) == pytest.approx(res, rel=1e-6)


@pytest.mark.parametrize("sweeps", [1, 2])
def test_compiled_bicgstab_reaches_the_tolerance(sweeps):
    A = _poisson(64)
    x_true = np.random.default_rng(2).random(A.shape[0])
    b = A @ x_true
    h = amg.Hierarchy.from_matrix(A, "ruge_stuben")
    x, its, res = amg.bicgstab_amg(A, b, np.zeros_like(b), h, 1e-10, 200, sweeps)
    assert res <= 1e-10
    assert np.linalg.norm(b - A @ x) / np.linalg.norm(b) == pytest.approx(res, rel=1e-6)
    assert its <= 15  # multigrid: a handful of iterations, not hundreds
    np.testing.assert_allclose(x, x_true, rtol=0, atol=1e-7 * np.abs(x_true).max())


def test_compiled_solve_gives_the_same_bits_on_one_and_two_threads():
    A = _poisson(96)  # 9216 rows: several smoothing blocks
    b = A @ np.random.default_rng(3).random(A.shape[0])
    h = amg.Hierarchy.from_matrix(A, "ruge_stuben")
    assert len(h.blocks[:h.block_start[1]]) > 2
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        x1, its1, _ = amg.bicgstab_amg(A, b, np.zeros_like(b), h, 1e-9, 200)
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        x2, its2, _ = amg.bicgstab_amg(A, b, np.zeros_like(b), h, 1e-9, 200)
    finally:
        numba.set_num_threads(before)
    assert its1 == its2
    assert np.array_equal(x1, x2)


def _full_and_from_zero_sweeps(A, b):
    n = A.shape[0]
    ptr, idx = A.indptr.astype(np.int64), A.indices.astype(np.int32)
    dinv = np.zeros(n)
    lower_first = amg._inverse_diagonal(ptr, idx, A.data, 0, 0, n, dinv, 0, -1, np.zeros(0, dtype=bool))
    blocks = amg._blocks(n)
    reach = np.empty(n, dtype=np.int32)
    amg._row_reach(ptr, idx, 0, 0, n, blocks, 0, len(blocks) - 1, reach, 0)
    out = []
    for from_zero in (False, True):
        x = np.zeros(n)
        amg._hybrid_gs(ptr, idx, A.data, 0, 0, dinv, n, x, b, 0, blocks, 0, len(blocks) - 1, np.zeros(n), False,
                       reach, from_zero)
        out.append(x)
    return lower_first, len(blocks) - 1, out


def test_the_pre_smoothing_from_zero_reads_only_the_lower_entries_and_gives_the_full_sweeps_bits():
    """A V-cycle's first sweep starts from x = 0: reading each row up to its diagonal gives the values
    of the sweep over the whole row (hybrid blocks: entries of other blocks are 0 too)."""
    A = _poisson(96)  # sorted rows, several blocks
    b = np.random.default_rng(4).random(A.shape[0])
    lower_first, n_blocks, (full, from_zero) = _full_and_from_zero_sweeps(A, b)
    assert lower_first and n_blocks > 2
    assert np.array_equal(full, from_zero)


def test_row_reach_is_a_rows_last_column_when_all_its_columns_lie_in_its_block():
    """-1 marks the rows that read another smoothing block (their residual waits for every block)."""
    A = sp.csr_matrix(pyamg.gallery.poisson((8,), format="csr"))  # tridiagonal
    ptr, idx = A.indptr.astype(np.int64), A.indices.astype(np.int32)
    blocks = np.array([0, 4, 8])
    reach = np.zeros(8, dtype=np.int32)
    amg._row_reach(ptr, idx, 0, 0, 8, blocks, 0, 2, reach, 0)
    np.testing.assert_array_equal(reach, [1, 2, 3, -1, -1, 6, 7, 7])


def _pre_smoothing_inputs(A, seed):
    n = A.shape[0]
    ptr, idx = A.indptr.astype(np.int64), A.indices.astype(np.int32)
    dinv = np.zeros(n)
    assert amg._inverse_diagonal(ptr, idx, A.data, 0, 0, n, dinv, 0, -1, np.zeros(0, dtype=bool))
    blocks = amg._blocks(n)
    reach = np.empty(n, dtype=np.int32)
    amg._row_reach(ptr, idx, 0, 0, n, blocks, 0, len(blocks) - 1, reach, 0)
    return ptr, idx, dinv, blocks, reach, np.random.default_rng(seed).random(n)


@pytest.mark.parametrize("walls", [False, True])
def test_the_residual_computed_inside_the_first_sweep_has_the_bits_of_the_sweep_then_the_residual(walls):
    """The V-cycle's pre-smoothing from 0 computes r = b - A x a few rows behind the sweep (one pass over the
    matrix fewer): x and r are those of the sweep followed by the residual pass, including the rows that read
    other blocks or the walls at the end (their residual is computed after every block)."""
    A = _fluid_and_walls(64, 3)[0] if walls else _poisson(96)
    n = A.shape[0]
    ptr, idx, dinv, blocks, reach, b = _pre_smoothing_inputs(A, 6)
    nb = len(blocks) - 1
    assert nb > 2 and 0 < np.count_nonzero(reach < 0) < n // 2
    x1, r1 = np.zeros(n), np.zeros(n)
    amg._hybrid_gs(ptr, idx, A.data, 0, 0, dinv, n, x1, b, 0, blocks, 0, nb, np.zeros(n), False, reach, True)
    amg._residual_sub(ptr, idx, A.data, 0, 0, n, x1, b, r1, 0)
    x2, r2 = np.zeros(n), np.full(n, np.nan)
    amg._smooth_from_zero_residual(ptr, idx, A.data, 0, 0, dinv, n, x2, b, r2, 0, blocks, 0, nb, reach)
    assert np.array_equal(x1, x2)
    assert np.array_equal(r1, r2)
    np.testing.assert_allclose(r2, b - A @ x2, rtol=1e-12, atol=1e-12)


def test_the_hybrid_sweep_tests_columns_only_in_rows_that_leave_their_block():
    """Rows whose columns all lie in their block read this sweep's values without the per-entry test: the same
    bits as testing every entry (``reach`` all -1)."""
    A = _poisson(96)
    n = A.shape[0]
    ptr, idx, dinv, blocks, reach, b = _pre_smoothing_inputs(A, 7)
    x0 = np.random.default_rng(8).random(n)
    out = []
    for r in (reach, np.full(n, -1, dtype=np.int32)):
        for backward in (False, True):
            x = x0.copy()
            amg._hybrid_gs(ptr, idx, A.data, 0, 0, dinv, n, x, b, 0, blocks, 0, len(blocks) - 1, np.zeros(n),
                           backward, r)
            out.append(x)
    assert np.array_equal(out[0], out[2]) and np.array_equal(out[1], out[3])
    for x, backward in ((out[0], False), (out[1], True)):  # hybrid Gauss-Seidel, written out
        ref = x0.copy()
        for lo, hi in zip(blocks[:-1], blocks[1:]):
            for i in (range(hi - 1, lo - 1, -1) if backward else range(lo, hi)):
                cols, vals = A.indices[A.indptr[i]:A.indptr[i + 1]], A.data[A.indptr[i]:A.indptr[i + 1]]
                seen = np.where((cols >= lo) & (cols < hi), ref[cols], x0[cols])
                ref[i] += (b[i] - vals @ seen) * dinv[i]
        np.testing.assert_allclose(x, ref, rtol=1e-12, atol=1e-12)


def test_rows_that_store_an_upper_entry_first_are_smoothed_over_the_whole_row():
    """The shortcut needs each row's entries j < i first; a matrix without that order is detected and
    gets the full sweep, so that its V-cycle is that of the same matrix with sorted rows."""
    A = _poisson(48)
    rev = A.copy()
    for i in range(rev.shape[0]):  # every row's entries in reverse order: the upper ones first
        lo, hi = rev.indptr[i], rev.indptr[i + 1]
        rev.indices[lo:hi] = rev.indices[lo:hi][::-1].copy()
        rev.data[lo:hi] = rev.data[lo:hi][::-1].copy()
    rev.has_sorted_indices = False
    b = np.random.default_rng(5).random(A.shape[0])
    lower_first, _, (full, _) = _full_and_from_zero_sweeps(rev, b)
    assert not lower_first
    h = amg.Hierarchy.from_matrix(A, "ruge_stuben")
    np.testing.assert_allclose(amg.vcycle(rev, h, b, sweeps=1), amg.vcycle(A, h, b, sweeps=1), rtol=1e-12,
                               atol=1e-14)


def _with_dirichlet_rows(A, rows):
    A = A.copy()
    b = np.zeros(A.shape[0])
    fix_rows(A, b, rows, 0.0, 4.0)  # as the PPE: zeros left in the row, the diagonal slot kept
    return A


def test_the_amg_set_up_drops_the_couplings_to_fixed_unknowns():
    A = _with_dirichlet_rows(_poisson(32), np.arange(0, 1024, 7))
    F = amg.without_fixed_couplings(A)
    S = A.copy()
    S.sum_duplicates()
    S.eliminate_zeros()
    fixed = np.zeros(A.shape[0], dtype=bool)
    fixed[np.arange(0, 1024, 7)] = True
    D, E = S.toarray(), F.toarray()
    assert np.array_equal(E[fixed], D[fixed])  # fixed rows: their diagonal alone
    free = ~fixed
    assert np.array_equal(E[np.ix_(free, free)], D[np.ix_(free, free)])  # free couplings untouched
    assert not E[np.ix_(free, fixed)].any() and D[np.ix_(free, fixed)].any()  # couplings to fixed ones gone
    assert np.array_equal(np.diag(E), np.diag(D))
    # the solve of the full matrix with that hierarchy still reaches the tolerance
    b = A @ np.random.default_rng(6).random(A.shape[0])
    h = amg.Hierarchy.from_matrix(A, "ruge_stuben")
    assert h.n_levels >= 2
    x, its, res = amg.bicgstab_amg(A, b, np.zeros_like(b), h, 1e-10, 200, 1)
    assert res <= 1e-10 and its <= 15


def _without_fixed_couplings_by_numpy(A):
    """The reference construction: canonical copy, zeros dropped, then the off-diagonal entries in the
    columns of rows whose only non-zero is the diagonal zeroed and dropped."""
    S = sp.csr_matrix(A, copy=True)
    S.sum_duplicates()
    S.eliminate_zeros()
    n = S.shape[0]
    rows = np.repeat(np.arange(n), np.diff(S.indptr))
    off = S.indices != rows
    fixed = (np.bincount(rows[off], minlength=n) == 0) & (np.diff(S.indptr) > 0)
    S.data[off & fixed[S.indices]] = 0.0
    S.eliminate_zeros()
    return S


def test_the_compiled_drop_of_fixed_couplings_gives_the_reference_matrix_and_leaves_its_input_alone():
    A = _with_dirichlet_rows(_poisson(24), np.arange(3, 576, 11))  # fixed rows with stored zeros
    # every row stored twice over, each entry halved and the halves in reverse order: duplicates, unsorted
    n = A.shape[0]
    ptr = np.concatenate([[0], np.cumsum(2 * np.diff(A.indptr))])
    idx = np.concatenate([np.concatenate([A.indices[a:b], A.indices[a:b][::-1]])
                          for a, b in zip(A.indptr[:-1], A.indptr[1:])])
    val = np.concatenate([np.concatenate([A.data[a:b], A.data[a:b][::-1]]) / 2
                          for a, b in zip(A.indptr[:-1], A.indptr[1:])])
    dup = sp.csr_matrix((val, idx, ptr), shape=(n, n))
    assert not dup.has_canonical_format
    for M in (A, dup):
        before = (M.indptr.copy(), M.indices.copy(), M.data.copy())
        F, ref = amg.without_fixed_couplings(M), _without_fixed_couplings_by_numpy(M)
        assert np.array_equal(F.indptr, ref.indptr) and np.array_equal(F.indices, ref.indices)
        assert np.array_equal(F.data, ref.data)
        assert all(np.array_equal(a, b) for a, b in zip(before, (M.indptr, M.indices, M.data)))
    assert amg.without_fixed_couplings(A).nnz < A.nnz


def test_a_single_level_hierarchy_factorises_the_full_matrix():
    """Below pyamg's coarsest size the hierarchy is one LU: of the matrix itself, couplings to the
    fixed unknowns included, so that the preconditioner is exact and one iteration solves."""
    A = _with_dirichlet_rows(_poisson(10), np.array([0, 11, 45, 99]))
    h = amg.Hierarchy.from_matrix(A, "ruge_stuben")
    assert h.n_levels == 1
    b = A @ np.random.default_rng(7).random(A.shape[0])
    x, its, res = amg.bicgstab_amg(A, b, np.zeros_like(b), h, 1e-10, 200, 1)
    assert its == 1 and res <= 1e-10


def test_duplicate_entries_are_summed_like_a_canonical_matrix():
    """The PPE keeps the duplicates of dummies mapped onto their owners; the solve must not care."""
    A = _poisson(32)
    coo = A.tocoo()
    half = 0.5 * coo.data
    dup = sp.csr_matrix((np.concatenate([half, half]), (np.concatenate([coo.row, coo.row]),
                                                        np.concatenate([coo.col, coo.col]))), shape=A.shape)
    dup = sp.csr_matrix((dup.data, dup.indices, dup.indptr), shape=A.shape)  # keep the duplicates
    b = A @ np.ones(A.shape[0])
    solver = make_linear_solver("compiled", "bicgstab", "amg", "ruge_stuben", 1e-10, 100, 10)
    x, stats = solver.solve(dup, b, np.zeros_like(b))
    np.testing.assert_allclose(x, 1.0, rtol=1e-8)


def test_a_kept_hierarchy_that_slows_the_solve_is_rebuilt():
    A = _poisson(48, nonsymmetric=False)
    solver = CompiledAMGSolver(1e-8, 200, "ruge_stuben", reuse_steps=100)
    b = A @ np.ones(A.shape[0])
    _, first = solver.solve(A, b, np.zeros_like(b))
    assert first.rebuilt
    solver.new_step()
    _, kept = solver.solve(A, b, np.zeros_like(b))
    assert not kept.rebuilt and kept.iterations == first.iterations
    # a very different matrix of the same size: the old hierarchy is a poor preconditioner for it
    B = sp.csr_matrix(A + sp.diags(np.linspace(0.0, 40.0, A.shape[0])))
    B.sort_indices()
    solver.new_step()
    _, slow = solver.solve(B, b, np.zeros_like(b))
    solver.new_step()
    _, after = solver.solve(B, b, np.zeros_like(b))
    if slow.iterations > 1.5 * first.iterations + 2 or slow.iterations - first.iterations >= REBUILD_COST:
        assert after.rebuilt
    else:  # the old hierarchy still did: kept
        assert not after.rebuilt


def test_a_kept_hierarchy_is_rebuilt_once_its_extra_iterations_add_up_to_a_set_up():
    A = _poisson(48, nonsymmetric=False)
    solver = CompiledAMGSolver(1e-8, 200, "ruge_stuben", reuse_steps=1000)
    b = A @ np.ones(A.shape[0])
    _, first = solver.solve(A, b, np.zeros_like(b))
    solver.kept.fresh_iterations = first.iterations - 2  # pretend each later solve needs 2 more
    rebuilt_at = None
    for k in range(1, 10):
        solver.new_step()
        _, st = solver.solve(A, b, np.zeros_like(b))
        if st.rebuilt:
            rebuilt_at = k
            break
    assert rebuilt_at == REBUILD_COST // 2 + 1  # 2 extra iterations a solve: the set-up's worth after 4


def test_fixed_rows_become_dirichlet_rows_and_the_jacobi_estimate_reads_the_original_row():
    A = _poisson(16)
    b = A @ np.arange(A.shape[0], dtype=float)
    rows = np.array([5, 77, 200])
    kept_A, kept_b = A[rows], b[rows].copy()
    A2, b2 = A.copy(), b.copy()
    fix_rows(A2, b2, rows, 0.0, 4.0)
    for i in rows:
        row = A2.getrow(i)
        assert row[0, i] == 4.0 and abs(row).sum() == 4.0 and b2[i] == 0.0
    p = np.arange(A.shape[0], dtype=float)  # the exact solution of the original system
    np.testing.assert_allclose(unconstrained_pressure(kept_A, kept_b, rows, p), p[rows], rtol=1e-12)


def test_the_step_tells_the_solver_where_the_wall_rows_start():
    """The PPE's unknowns are the fluid particles, then the wall particles: the step passes the first wall
    row to the linear solver, whose V-cycle sweeps the rows from there once more."""
    from isph.setup.cases import load_case
    from isph.setup.initial_state import build_particles
    from isph.solver.stepping import Model, StageTimer, step
    from isph.sph.particles import Kind

    case = load_case("dam_break", ["resolution.dx=0.025"])
    ps = build_particles(case)
    model = Model.from_case(case)
    seen = []
    solve = model.pressure.linear.solve

    def spy(A, b, x0, wall_rows_from=None):
        seen.append((A.shape[0], wall_rows_from))
        return solve(A, b, x0, wall_rows_from)

    model.pressure.linear.solve = spy
    step(ps, model, case.time.dt, StageTimer())
    assert seen and all(w == ps.n_fluid for _, w in seen)
    n_unknowns = seen[0][0]
    assert np.all(ps.kind[:ps.n_fluid] == Kind.FLUID) and np.all(ps.kind[ps.n_fluid:n_unknowns] == Kind.WALL)


def test_the_rows_of_the_largest_residuals_are_those_holding_the_share_and_two_rings_of_their_columns():
    """A residual on row 10 holds all but 1e-6 of ||r||^2: with share 0.999 it alone is picked, then the columns
    of its row (9, 11) and of theirs (8, 12); a share beyond its part takes row 3's too. Rows of zero residual
    are never picked by their residual."""
    A = sp.csr_matrix(pyamg.gallery.poisson((20,), format="csr"))  # tridiagonal
    ptr, idx = A.indptr.astype(np.int64), A.indices.astype(np.int32)
    r = np.zeros(20)
    r[10], r[3] = 1.0, 1e-3
    np.testing.assert_array_equal(amg._large_residual_rows(ptr, idx, r, 0.999, 2), [8, 9, 10, 11, 12])
    np.testing.assert_array_equal(amg._large_residual_rows(ptr, idx, r, 0.999, 0), [10])
    np.testing.assert_array_equal(amg._large_residual_rows(ptr, idx, r, 1.0 - 1e-9, 1), [2, 3, 4, 9, 10, 11])
    assert amg._large_residual_rows(ptr, idx, np.zeros(20), 0.999, 2).size == 0


def _warm_start_off_in_a_few_places(n=64):
    """A Poisson system and a warm start exact but at five unknowns (between two steps of the dam break the
    pressure changes most in a few places: 10 rows held 92% of the warm start's squared residual at 3e5
    particles)."""
    A = _poisson(n)
    x_true = np.random.default_rng(11).random(A.shape[0])
    b = A @ x_true
    x0 = x_true.copy()
    x0[[100, 1500, 2222, 3000, 4000]] += 1.0
    return A, b, x0, x_true


def test_relaxing_the_warm_start_where_its_residual_is_largest_cuts_the_residual_and_the_iterations():
    A, b, x0, x_true = _warm_start_off_in_a_few_places()
    h = amg.Hierarchy.from_matrix(A, "ruge_stuben")
    ptr, idx, n = A.indptr.astype(np.int64), A.indices.astype(np.int32), A.shape[0]
    dinv = np.zeros(n)
    amg._inverse_diagonal(ptr, idx, A.data, 0, 0, n, dinv, 0, -1, np.zeros(0, dtype=bool))
    x, r = x0.copy(), b - A @ x0
    swept = amg._relax_large_residuals(ptr, idx, A.data, dinv, x, b, r, 2)
    assert 0 < swept < n // 10  # the bump's edge and two rings, not the whole system
    np.testing.assert_allclose(r, b - A @ x, rtol=0, atol=1e-12)  # the residual of the relaxed start
    assert np.linalg.norm(r) < 0.3 * np.linalg.norm(b - A @ x0)
    its = {}
    for k in (0, 2):
        xk, its[k], res = amg.bicgstab_amg(A, b, x0, h, 1e-10, 200, 1, local_sweeps=k)
        assert res <= 1e-10
        np.testing.assert_allclose(xk, x_true, rtol=0, atol=1e-7)
    assert its[2] < its[0]


def test_a_residual_spread_over_most_rows_is_left_to_the_cycles():
    """Where 99.9% of the squared residual needs more than LOCAL_MAX_SHARE of the rows, nothing is swept (x and r
    stay as they are): sweeping most rows costs more than the iterations it saves."""
    A = _poisson(48)
    n = A.shape[0]
    ptr, idx, dinv, _, _, b = _pre_smoothing_inputs(A, 12)
    x0 = np.random.default_rng(13).random(n)  # wrong everywhere
    x, r = x0.copy(), b - A @ x0
    r0 = r.copy()
    assert amg._relax_large_residuals(ptr, idx, A.data, dinv, x, b, r, 2) == 0
    assert np.array_equal(x, x0) and np.array_equal(r, r0)


def test_the_relaxed_start_gives_the_same_bits_on_one_and_two_threads():
    A, b, x0, _ = _warm_start_off_in_a_few_places(96)  # several smoothing blocks
    h = amg.Hierarchy.from_matrix(A, "ruge_stuben")
    before = numba.get_num_threads()
    out = []
    try:
        for threads in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
            numba.set_num_threads(threads)
            out.append(amg.bicgstab_amg(A, b, x0, h, 1e-9, 200, 1, local_sweeps=2))
    finally:
        numba.set_num_threads(before)
    assert out[0][1] == out[1][1] and np.array_equal(out[0][0], out[1][0])


def test_the_cases_local_sweeps_reach_the_compiled_solver():
    from isph.setup.cases import load_case
    from isph.solver.linear_solvers import linear_solver

    assert linear_solver(load_case("dam_break").solver.ppe).local_sweeps == 2
    assert linear_solver(load_case("dam_break", ["solver.ppe.local_sweeps=0"]).solver.ppe).local_sweeps == 0


def _kernel_laplacian(n=40, radius=2.6):
    """An SPH-like Laplacian on an n x n lattice: every neighbour within ``radius`` spacings coupled with weight
    (radius - r)^3, so that the nearest and diagonal neighbours are strong and the rings at 2 and 2.24 spacings
    weak (as in the PPE), and the edge rows held by an extra diagonal term (a Dirichlet boundary)."""
    xs, ys = np.meshgrid(np.arange(n), np.arange(n))
    pts = np.column_stack([xs.ravel(), ys.ravel()]).astype(float)
    rows, cols, vals = [], [], []
    for i, p in enumerate(pts):
        d = np.hypot(*(pts - p).T)
        near = np.flatnonzero(d < radius)  # ascending: entries left of the diagonal first
        w = np.where(near == i, 0.0, -(radius - d[near]) ** 3)
        edge = p.min() == 0 or p.max() == n - 1
        w[near == i] = -w.sum() + (5.0 if edge else 0.0)
        rows += [i] * near.size
        cols += near.tolist()
        vals += w.tolist()
    A = sp.csr_matrix((vals, (rows, cols)), shape=(n * n, n * n))
    A.sort_indices()
    return A


def test_lumping_moves_each_rows_weak_couplings_onto_its_diagonal_and_keeps_the_row_sums():
    """Row 0: -0.05 is below 0.2 of its largest coupling (-1), so it moves onto the diagonal; the zero goes too;
    two diagonal entries are summed into the first. Row 1 has no diagonal entry and is kept whole. Row 2 keeps
    its entries (none weak). The kept entries keep their order, and the inverse diagonal is A's."""
    ptr = np.array([0, 5, 7, 9], dtype=np.int64)
    idx = np.array([0, 1, 2, 0, 0, 0, 2, 1, 2], dtype=np.int32)
    val = np.array([3.0, -1.0, -0.05, 0.0, 1.0, -0.01, 0.5, -1.0, 2.0])
    s_ptr, s_idx, s_val, dinv = amg._lumped(ptr, idx, val, 3, 0.2)
    np.testing.assert_array_equal(s_ptr, [0, 2, 4, 6])
    np.testing.assert_array_equal(s_idx, [0, 1, 0, 2, 1, 2])
    np.testing.assert_allclose(s_val, [3.95, -1.0, -0.01, 0.5, -1.0, 2.0])
    A = sp.csr_matrix((val, idx, ptr), shape=(3, 3))
    S = sp.csr_matrix((s_val, s_idx, s_ptr), shape=(3, 3))
    np.testing.assert_allclose(S.sum(axis=1), A.sum(axis=1))
    np.testing.assert_allclose(dinv, [1 / 4.0, 0.0, 0.5])
    assert amg.lumped(A, 0.0) is A


def test_a_row_whose_lumped_diagonal_would_fall_below_half_its_own_is_kept_whole():
    """Row 0: diagonal 1, one strong coupling and ten weak ones summing to -0.6; lumped, its diagonal would be 0.4,
    and a sweep dividing by it would amplify the row's error, so the row stays as it is. Row 1 is lumped."""
    cols = list(range(12))
    A = sp.lil_matrix((12, 12))
    A[0, cols] = [1.0, -0.5] + [-0.06] * 10
    A[1, [0, 1, 2]] = [-0.05, 2.0, -1.0]
    for i in range(2, 12):
        A[i, i] = 1.0
    A = sp.csr_matrix(A)
    S = amg.lumped(A, 0.2)
    np.testing.assert_array_equal(S[0].toarray(), A[0].toarray())
    np.testing.assert_allclose(S[1].toarray().ravel()[:3], [0.0, 1.95, -1.0])


def test_a_solve_with_a_lumped_v_cycle_converges_to_the_exact_matrixs_solution():
    """The V-cycle smooths the lumped matrix (on the lattice Laplacian less than half its entries) and its hierarchy
    is built from it; the Krylov loop uses A, so the solution is A's to the tolerance - not the lumped matrix's,
    which differs by far more."""
    A = _kernel_laplacian()
    S = amg.lumped(A, 0.2)
    assert S.nnz < 0.5 * A.nnz
    x_true = np.random.default_rng(21).random(A.shape[0])
    b = A @ x_true
    h = amg.Hierarchy.from_matrix(S, "ruge_stuben")
    x, its, res = amg.bicgstab_amg(A, b, np.zeros_like(b), h, 1e-10, 200, 1, lump=0.2)
    assert res <= 1e-10 and np.linalg.norm(b - A @ x) <= 1e-10 * np.linalg.norm(b)
    np.testing.assert_allclose(x, x_true, rtol=0, atol=1e-6)
    assert np.abs(sp.linalg.spsolve(S.tocsc(), b) - x_true).max() > 1e-3  # the lumped system's solution is another
    full = amg.bicgstab_amg(A, b, np.zeros_like(b), amg.Hierarchy.from_matrix(A, "ruge_stuben"), 1e-10, 200, 1)
    assert its <= full[1] + 2  # a V-cycle nearly as good


def test_a_lumped_solve_gives_the_same_bits_on_one_and_two_threads():
    A = _kernel_laplacian(48)  # several smoothing blocks
    b = A @ np.random.default_rng(22).random(A.shape[0])
    h = amg.Hierarchy.from_matrix(amg.lumped(A, 0.2), "ruge_stuben")
    before = numba.get_num_threads()
    out = []
    try:
        for threads in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
            numba.set_num_threads(threads)
            out.append(amg.bicgstab_amg(A, b, np.zeros_like(b), h, 1e-9, 200, 1, lump=0.2))
    finally:
        numba.set_num_threads(before)
    assert out[0][1] == out[1][1] and np.array_equal(out[0][0], out[1][0])


def test_the_cases_smoothing_lump_reaches_the_compiled_solver_and_its_hierarchy():
    from isph.setup.cases import load_case
    from isph.solver.linear_solvers import linear_solver

    solver = linear_solver(load_case("dam_break").solver.ppe)
    assert solver.lump == 0.2
    assert linear_solver(load_case("dam_break", ["solver.ppe.smoothing_lump=0"]).solver.ppe).lump == 0.0
    A = _kernel_laplacian(30)
    fine_nnz = [solver._build(A).a[4][1], CompiledAMGSolver(1e-8, 100, lump=0.0)._build(A).a[4][1]]
    assert fine_nnz[0] < fine_nnz[1]  # the first coarse level is built from the lumped matrix: fewer entries
