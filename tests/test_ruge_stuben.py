"""The classical AMG set-up with the compiled interpolation is pyamg's, bit for bit: the same
prolongations, restrictions and coarse matrices on matrices that exercise every branch of the
modified classical interpolation (F-F connections with and without a common C-point, couplings of
either sign, duplicates), and on the PPE matrices of a dam break."""

import numpy as np
import pyamg
import pytest
import scipy.sparse as sp
from pyamg.classical import split
from pyamg.classical.interpolate import classical_interpolation as pyamg_interpolation
from pyamg.strength import classical_strength_of_connection

from isph.solver import amg
from isph.solver.ruge_stuben import classical_interpolation, ruge_stuben


def _same_csr(a, b) -> bool:
    a, b = sp.csr_matrix(a), sp.csr_matrix(b)
    return (a.shape == b.shape and np.array_equal(a.indptr, b.indptr) and np.array_equal(a.indices, b.indices)
            and np.array_equal(a.data, b.data))


def _perturbed_poisson(n: int, seed: int) -> sp.csr_matrix:
    """A 2-D nine-point-like Laplacian with random non-symmetric weights, some positive couplings
    (the modified interpolation drops those of a_kk's sign) and a few fixed (identity) rows."""
    rng = np.random.default_rng(seed)
    A = pyamg.gallery.poisson((n, n), format="csr").astype(float)
    diag2 = sp.diags(-0.3 * rng.random(n * n - n - 1), n + 1) + sp.diags(-0.3 * rng.random(n * n - n + 1), n - 1)
    A = sp.csr_matrix(A + diag2 + diag2.T)
    A.data *= 1.0 + 0.4 * rng.random(A.nnz)
    positive = rng.random(A.nnz) < 0.05
    off = A.indices != np.repeat(np.arange(A.shape[0]), np.diff(A.indptr))
    A.data[positive & off] = 0.05 * rng.random(np.count_nonzero(positive & off))
    for i in rng.choice(A.shape[0], size=A.shape[0] // 50, replace=False):
        A.data[A.indptr[i]:A.indptr[i + 1]] = np.where(A.indices[A.indptr[i]:A.indptr[i + 1]] == i, 1.0, 0.0)
    A.eliminate_zeros()
    A.sort_indices()
    return A


def _dam_break_matrices(steps: int = 4) -> list[sp.csr_matrix]:
    """The PPE matrices of the first steps of a coarse dam break, as the AMG set-up sees them."""
    from isph.setup.cases import load_case
    from isph.setup.initial_state import build_particles
    from isph.solver.stepping import Model, StageTimer, step

    case = load_case("dam_break", ["resolution.dx=0.025"])
    ps = build_particles(case)
    model = Model.from_case(case)
    seen = []
    solve = model.pressure.solve

    def capture(A, b, x0, *args, **kwargs):
        seen.append(amg.without_fixed_couplings(A))
        return solve(A, b, x0, *args, **kwargs)

    model.pressure.solve = capture
    timer = StageTimer()
    for _ in range(steps):
        step(ps, model, case.time.dt, timer)
    return seen


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_compiled_interpolation_is_pyamgs_bit_for_bit(seed):
    A = _perturbed_poisson(30, seed)
    C = classical_strength_of_connection(A, theta=0.25)
    splitting = split.RS(C, second_pass=False)
    mine = classical_interpolation(A, C, splitting)
    theirs = pyamg_interpolation(sp.csr_array(A), C, splitting)
    assert mine.nnz > splitting.sum()  # F-points interpolate from several C-points
    assert _same_csr(mine, theirs)


def test_the_interpolation_of_a_matrix_with_duplicate_entries_is_pyamgs():
    A = _perturbed_poisson(20, 3)
    # every row stored twice over at half its values: the same matrix, not canonical
    rows = [np.arange(A.indptr[i], A.indptr[i + 1]) for i in range(A.shape[0])]
    order = np.concatenate([np.concatenate([r, r]) for r in rows])
    half = sp.csr_matrix((A.data[order] / 2, A.indices[order], 2 * A.indptr), shape=A.shape)
    assert not half.has_canonical_format
    C = classical_strength_of_connection(sp.csr_array(half), theta=0.25)
    splitting = split.RS(C, second_pass=False)
    assert _same_csr(classical_interpolation(half, C, splitting),
                     pyamg_interpolation(sp.csr_array(half), C, splitting))


def test_the_interpolation_of_a_matrix_with_unsorted_rows_is_pyamgs():
    """The Galerkin products leave the coarse matrices' rows unsorted: scipy's product of the strength
    pattern and A then lists a row's entries in another order, and the sums follow it."""
    A = _perturbed_poisson(24, 5)
    rng = np.random.default_rng(6)
    order = np.concatenate([A.indptr[i] + rng.permutation(A.indptr[i + 1] - A.indptr[i])
                            for i in range(A.shape[0])])
    shuffled = sp.csr_matrix((A.data[order], A.indices[order], A.indptr), shape=A.shape)
    assert not shuffled.has_sorted_indices
    C = classical_strength_of_connection(sp.csr_array(shuffled), theta=0.25)
    splitting = split.RS(C, second_pass=False)
    assert _same_csr(classical_interpolation(shuffled, C, splitting),
                     pyamg_interpolation(sp.csr_array(shuffled), C, splitting))


def _same_hierarchy(A) -> bool:
    ml = pyamg.ruge_stuben_solver(sp.csr_array(A), max_coarse=50, keep=False)
    mine = ruge_stuben(A, 50)
    if len(mine.levels) != len(ml.levels) or len(ml.levels) < 3:
        return False
    for a, b in zip(ml.levels, mine.levels):
        if not _same_csr(a.A, b.A):
            return False
        if hasattr(a, "P") and not (_same_csr(a.P, b.P) and _same_csr(a.R, b.R)):
            return False
    v = np.random.default_rng(0).standard_normal(A.shape[0])
    return np.array_equal(ml.aspreconditioner() @ v, mine.aspreconditioner() @ v)


def test_the_whole_hierarchy_and_its_cycle_are_pyamgs():
    assert _same_hierarchy(_perturbed_poisson(40, 4))


def test_the_hierarchies_of_the_dam_breaks_ppe_matrices_are_pyamgs():
    matrices = _dam_break_matrices()
    assert len(matrices) >= 4
    assert all(_same_hierarchy(A) for A in matrices)
