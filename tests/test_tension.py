"""The tension release (isph.solver.tension): carried sets, the complementarity test, the tolerance."""

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from isph.solver.tension import TENSION_RELEASES

DIAG = 4.0


def _chain(n=12):
    """A 1-D Laplacian (rows i: 2 p_i - p_{i-1} - p_{i+1} = b_i) with p = 0 beyond both ends."""
    A = sp.diags([-np.ones(n - 1), 2.0 * np.ones(n), -np.ones(n - 1)], [-1, 0, 1], format="csr")
    A.sort_indices()
    return A


def _solve(A, b, x0):
    class Report:
        iterations = 1

    return spla.spsolve(A.tocsc(), b), Report()


def test_resolve_releases_every_negative_near_the_surface_and_solves_again():
    A = _chain()
    b = np.full(12, 0.1)
    b[3:5] = -3.0  # a pull: p < 0 around rows 3-4
    candidates = np.zeros(12, dtype=bool)
    candidates[:7] = True
    rule = TENSION_RELEASES.get("resolve")(passes=3, tolerance=0.0)
    released = rule.start(A, b, candidates, np.zeros(12, dtype=bool), DIAG)
    assert not released.any()
    p, _ = _solve(A, b, None)
    assert (p[:7] < 0).any()
    p, released, solves, _, _ = rule.apply(A, b, p, candidates, released, DIAG, _solve)
    assert solves >= 1
    assert (p[:7] >= -1e-12).all()  # no tension left among the candidates
    assert np.all(p[released] == 0.0)
    assert not rule.finish(released, p).any()  # resolve carries nothing


def test_small_tensions_are_set_to_zero_without_a_solve():
    A = _chain()
    b = np.zeros(12)
    b[4] = -0.1  # a weak pull: small tensions around row 4
    candidates = np.ones(12, dtype=bool)
    p, _ = _solve(A, b, None)
    assert 0 > p.min() > -1.0
    rule = TENSION_RELEASES.get("carry")(passes=2, tolerance=1.0)
    released = rule.start(A, b, candidates, np.zeros(12, dtype=bool), DIAG)
    p2, released, solves, _, _ = rule.apply(A, b, p, candidates, released, DIAG, _solve)
    assert solves == 0
    assert (p2 >= 0).all() and released[np.argmin(p)]


def test_carry_imposes_last_steps_set_and_drops_particles_whose_row_asks_for_pressure():
    A = _chain()
    b = np.full(12, 0.1)  # everywhere a push: the unconstrained solution is positive
    candidates = np.ones(12, dtype=bool)
    carried = np.zeros(12, dtype=bool)
    carried[[2, 9]] = True
    rule = TENSION_RELEASES.get("carry")(passes=2, tolerance=0.0)
    A1, b1 = A.copy(), b.copy()
    released = rule.start(A1, b1, candidates, carried, DIAG)
    assert np.array_equal(released, carried)
    p, _ = _solve(A1, b1, None)
    assert p[2] == 0.0 and p[9] == 0.0  # imposed in the first solve
    p, released, solves, _, _ = rule.apply(A1, b1, p, candidates, released, DIAG, _solve)
    nxt = rule.finish(released, p)
    assert not nxt[2] and not nxt[9]  # their own rows now ask for p > 0: not carried further


def test_lagged_sets_new_tensions_to_zero_and_carries_them_without_a_solve():
    """``lagged`` (the default) updates the active set once a step: a strong pull that ``carry`` would
    re-solve for is set to 0 in the step's field and imposed in the next step's solve."""
    A = _chain()
    b = np.full(12, 0.1)
    b[3:5] = -3.0  # a pull: p < 0 around rows 3-4, far below the tolerance
    candidates = np.zeros(12, dtype=bool)
    candidates[:7] = True
    rule = TENSION_RELEASES.get("lagged")(passes=2, tolerance=1.0)
    A1, b1 = A.copy(), b.copy()
    released = rule.start(A1, b1, candidates, np.zeros(12, dtype=bool), DIAG)
    p, _ = _solve(A1, b1, None)
    negative = candidates & (p < 0)
    assert negative.any() and p[negative].min() < -1.0
    p2, released, solves, iterations, _ = rule.apply(A1, b1, p, candidates, released, DIAG, _solve)
    assert solves == 0 and iterations == 0
    assert np.all(p2[negative] == 0.0) and np.array_equal(p2[~negative], p[~negative])
    carried = rule.finish(released, p2)
    assert np.array_equal(carried & negative, negative)  # released from the next step on
    # the next step imposes them in its one solve
    A2, b2 = A.copy(), b.copy()
    released = rule.start(A2, b2, candidates, carried, DIAG)
    p3, _ = _solve(A2, b2, None)
    assert np.all(p3[negative] == 0.0)
    assert p3[:7].min() > p[:7].min()  # the pull is released, not held by tension
