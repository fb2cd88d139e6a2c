"""Classical (Ruge-Stuben) AMG set-up: pyamg's strength of connection and C/F splitting, a compiled
classical interpolation, scipy's Galerkin products.

The hierarchy is pyamg's ``ruge_stuben_solver`` with its defaults (strength ``classical``, theta 0.25,
``abs`` norm; RS splitting without second pass; modified classical interpolation, Eq. (9) of
pyamg's reference [Trottenberg et al. 2001]; R = P^T; A_{l+1} = R A_l P), bit for bit. Only the
interpolation is computed differently: pyamg's ``rs_classical_interpolation_pass2`` looks up every
a_kj and a_kl of a strong F-neighbour k by a linear search of row k, for each strong C-point j of
row i again, and ``C.multiply(A)`` and the drop of F-F connections are separate passes. Here the
a_kj of one (i, k) are found once, by bisection of row k (a sorted copy when the Galerkin product
left it unsorted), and the strong connections with A's values come from one pass; every sum keeps
pyamg's order, so the weights are the same bits (tests/test_ruge_stuben.py compares them with
pyamg's). Measured (one thread, dam-break PPE matrices): the fine level's interpolation 180-190 ->
120-130 ms at 288k unknowns and 7-8 -> 5 ms at 7.8k; the whole set-up 475-490 -> 393-430 ms and
20-22 -> 18-19 ms (docs/performance.md).
"""

from __future__ import annotations

import numba
import numpy as np
import scipy.sparse as sp

C_NODE = 1
F_NODE = 0


def ruge_stuben(A: sp.csr_matrix, max_coarse: int, max_levels: int = 30):
    """pyamg's ``ruge_stuben_solver(A, max_coarse=max_coarse)`` (a pyamg ``MultilevelSolver``, its
    default smoothers) with the compiled :func:`classical_interpolation`."""
    from pyamg.classical import split
    from pyamg.multilevel import MultilevelSolver
    from pyamg.relaxation.smoothing import change_smoothers
    from pyamg.strength import classical_strength_of_connection
    from pyamg.util.utils import asfptype

    levels = [MultilevelSolver.Level()]
    levels[0].A = asfptype(sp.csr_array(A))
    while len(levels) < max_levels and levels[-1].A.shape[0] > max_coarse:
        Al = levels[-1].A
        C = classical_strength_of_connection(Al, theta=0.25)
        splitting = split.RS(C, second_pass=False)
        n_coarse = int(np.sum(splitting))
        if n_coarse in (0, len(splitting)):
            break
        P = classical_interpolation(Al, C, splitting)
        levels[-1].splitting = splitting.astype(bool)
        levels[-1].P = P
        levels[-1].R = P.T.tocsr()
        levels.append(MultilevelSolver.Level())
        levels[-1].A = levels[-2].R @ Al @ P
    ml = MultilevelSolver(levels)
    change_smoothers(ml, ("gauss_seidel", {"sweep": "symmetric"}), ("gauss_seidel", {"sweep": "symmetric"}))
    return ml


def _canonical(M: sp.csr_matrix) -> bool:
    """Rows sorted, no column twice (scipy's test on the arrays, not a cached flag)."""
    return sp.csr_matrix((M.data, M.indices, M.indptr), shape=M.shape).has_canonical_format


def classical_interpolation(A: sp.csr_matrix, C: sp.csr_matrix, splitting: np.ndarray) -> sp.csr_matrix:
    """pyamg's ``classical_interpolation(A, C, splitting)`` (modified, theta None): the prolongation
    from the C-points of ``splitting`` (1 = C) by the strong connections ``C`` of ``A``, rows sorted
    or not (the Galerkin products leave them unsorted); with a duplicate entry pyamg's own routine runs."""
    A = sp.csr_matrix(A)
    C = sp.csr_matrix(C)
    a_canonical, c_canonical = _canonical(A), _canonical(C)
    A_sorted = A if a_canonical else A.sorted_indices()  # for the look-ups of a_kj
    if not ((a_canonical or _canonical(A_sorted)) and (c_canonical or _canonical(C.sorted_indices()))):
        from pyamg.classical.interpolate import classical_interpolation as pyamg_interpolation

        return pyamg_interpolation(sp.csr_array(A), sp.csr_array(C), splitting)
    n = A.shape[0]
    splitting = np.ascontiguousarray(splitting, dtype=np.int32)
    Sp, Sj, Sx = _strong_values(n, A.indptr, A.indices, A.data, C.indptr, C.indices, C.data, splitting,
                                a_canonical and c_canonical)
    Pp = _interpolation_pattern(n, Sp, Sj, splitting)
    Pj, Px = _interpolation_weights(n, A.indptr, A.data, A_sorted.indices, A_sorted.data, Sp, Sj, Sx, splitting,
                                    Pp)
    return sp.csr_array((Px, Pj, Pp), shape=(n, int(np.sum(splitting))))


@numba.njit(cache=True)
def _strong_values(n, Ap, Aj, Ax, Cp, Cj, Cx, splitting, canonical):
    """The strong connections that classical interpolation uses, with A's values: pyamg's
    ``remove_strong_FF_connections`` (drop a strong F-F connection i-j when S_i and S_j share no
    C-point), ``eliminate_zeros`` and ``C.multiply(A)`` (C's pattern, A's values, zeros dropped; in
    C's order when both matrices are canonical, else in its reverse, as scipy's general product)."""
    keep = np.zeros(Cj.shape[0], dtype=np.bool_)
    strong_c_of = np.full(n, -1, dtype=np.int64)  # strong_c_of[c] == i: c is a strong C-point of row i
    for i in range(n):
        if splitting[i] == F_NODE:
            for ii in range(Cp[i], Cp[i + 1]):
                if splitting[Cj[ii]] == C_NODE:
                    strong_c_of[Cj[ii]] = i
        for jj in range(Cp[i], Cp[i + 1]):
            j = Cj[jj]
            kept = Cx[jj] != 0.0
            if kept and splitting[i] == F_NODE and splitting[j] == F_NODE:
                dependence = False
                for kk in range(Cp[j], Cp[j + 1]):
                    if strong_c_of[Cj[kk]] == i:
                        dependence = True
                        break
                kept = dependence
            keep[jj] = kept
    Sp = np.zeros(n + 1, dtype=Ap.dtype)
    Sj = np.empty(Cj.shape[0], dtype=Aj.dtype)
    Sx = np.empty(Cj.shape[0], dtype=Ax.dtype)
    row_value = np.zeros(n, dtype=Ax.dtype)
    row_of = np.full(n, -1, dtype=np.int64)
    q = 0
    for i in range(n):
        for a in range(Ap[i], Ap[i + 1]):
            row_value[Aj[a]] = Ax[a]
            row_of[Aj[a]] = i
        lo, hi = Cp[i], Cp[i + 1]
        for t in range(hi - lo):
            jj = lo + t if canonical else hi - 1 - t
            j = Cj[jj]
            if keep[jj] and row_of[j] == i and row_value[j] != 0.0:
                Sj[q] = j
                Sx[q] = row_value[j]
                q += 1
        Sp[i + 1] = q
    return Sp, Sj[:q], Sx[:q]


@numba.njit(cache=True)
def _interpolation_pattern(n, Sp, Sj, splitting):
    """Row pointers of P: one entry for a C-point, one per strong C-point for an F-point
    (pyamg's ``rs_classical_interpolation_pass1``)."""
    Pp = np.zeros(n + 1, dtype=Sp.dtype)
    for i in range(n):
        if splitting[i] == C_NODE:
            Pp[i + 1] = Pp[i] + 1
        else:
            c = 0
            for jj in range(Sp[i], Sp[i + 1]):
                c += splitting[Sj[jj]] == C_NODE
            Pp[i + 1] = Pp[i] + c
    return Pp


@numba.njit(cache=True)
def _sign(x):
    """pyamg's ``signof``: 1 for x >= 0, -1 below."""
    return 1 if x >= 0.0 else -1


@numba.njit(cache=True, inline="always")
def _weak_denominator(i, Ap, Ax, Sp, Sj, Sx):
    """a_ii + sum of the weak couplings of row i: the whole row less its strong off-diagonal entries."""
    denominator = 0.0
    for mm in range(Ap[i], Ap[i + 1]):
        denominator += Ax[mm]
    for mm in range(Sp[i], Sp[i + 1]):
        if Sj[mm] != i:
            denominator -= Sx[mm]
    return denominator


@numba.njit(cache=True, inline="always")
def _strong_c_points(i, Sp, Sj, Sx, splitting, Pj, Px, lo):
    """Pj[lo:q] = the strong C-points of row i (in order), Px[lo:q] = their a_ij; returns q."""
    q = lo
    for jj in range(Sp[i], Sp[i + 1]):
        if splitting[Sj[jj]] == C_NODE:
            Pj[q] = Sj[jj]
            Px[q] = Sx[jj]
            q += 1
    return q


@numba.njit(cache=True, inline="always")
def _sorted_lookup(ptr, idx, val, row, col):
    """(a_row,col, stored?) by bisection of a sorted row."""
    lo, hi = ptr[row], ptr[row + 1]
    while lo < hi:
        mid = (lo + hi) >> 1
        if idx[mid] < col:
            lo = mid + 1
        else:
            hi = mid
    if lo < ptr[row + 1] and idx[lo] == col:
        return val[lo], True
    return 0.0, False


@numba.njit(cache=True)
def _interpolation_weights(n, Ap, Ax, Asj, Asx, Sp, Sj, Sx, splitting, Pp):
    """Modified classical interpolation weights (pyamg's ``rs_classical_interpolation_pass2``):
    w_ij = -(a_ij + sum_k a_ik a_kj / sum_l a_kl) / (a_ii + sum_weak a_im), over strong F-neighbours
    k and strong C-points l of i, the a_kj, a_kl of sign opposite to a_kk only. The a_kj (= a_kl) are
    found once for each (i, k) by bisection of row k of the sorted copy (Ap, Asj, Asx)."""
    Pj = np.empty(Pp[n], dtype=Sj.dtype)
    Px = np.empty(Pp[n], dtype=Ax.dtype)
    width = max(1, np.max(np.diff(Pp))) if n else 1
    a_k = np.zeros(width, dtype=Ax.dtype)  # a_kj for the C-points j of row i
    found = np.zeros(width, dtype=np.bool_)  # a_kj stored in row k
    for i in range(n):
        lo = Pp[i]
        if splitting[i] == C_NODE:
            Pj[lo] = i
            Px[lo] = 1.0
            continue
        q = _strong_c_points(i, Sp, Sj, Sx, splitting, Pj, Px, lo)  # Px: the numerators, a_ij so far
        m = q - lo
        for kk in range(Sp[i], Sp[i + 1]):
            k = Sj[kk]
            if splitting[k] != F_NODE or k == i:
                continue
            a_ik = Sx[kk]
            a_kk = _sorted_lookup(Ap, Asj, Asx, k, k)[0]
            for c in range(m):
                a_k[c], found[c] = _sorted_lookup(Ap, Asj, Asx, k, Pj[lo + c])
            sign_kk = _sign(a_kk)
            inner = 0.0
            inner_done = False
            for c in range(m):
                a_kj = a_k[c] if found[c] and _sign(a_k[c]) != sign_kk else 0.0
                if abs(a_kj) > 1e-15 * abs(a_ik):
                    if not inner_done:  # pyamg sums it (for each such j) only when an a_kj counts
                        for ll in range(m):
                            if found[ll] and _sign(a_k[ll]) != sign_kk:
                                inner += a_k[ll]
                        inner_done = True
                    Px[lo + c] += a_ik * a_kj / inner
        denominator = _weak_denominator(i, Ap, Ax, Sp, Sj, Sx)
        for c in range(lo, q):
            Px[c] = -Px[c] / denominator
    coarse_index = np.empty(n, dtype=Sj.dtype)
    c = 0
    for i in range(n):
        coarse_index[i] = c
        c += splitting[i]
    for p in range(Pp[n]):
        Pj[p] = coarse_index[Pj[p]]
    return Pj, Px
