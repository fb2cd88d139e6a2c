"""The cell-linked list agrees with a brute-force scan, including edge cases."""

import numpy as np
import pytest

from isph.sph.neighbours import brute_force_neighbours, find_neighbours


def _rows(nl):
    return [set(nl.indices[nl.offsets[i]:nl.offsets[i + 1]].tolist()) for i in range(nl.n)]


def _assert_matches_brute_force(x, radius):
    nl = find_neighbours(x, radius)
    assert _rows(nl) == brute_force_neighbours(x, radius)
    rows = nl.row_of_pairs()
    j = nl.indices
    np.testing.assert_array_equal(nl.xij, x[rows, 0] - x[j, 0])
    np.testing.assert_array_equal(nl.yij, x[rows, 1] - x[j, 1])
    np.testing.assert_allclose(nl.rij, np.hypot(nl.xij, nl.yij), rtol=1e-15)
    assert np.all(nl.rij < radius)
    for i in range(nl.n):  # every row sorted by index (the AMG smoother's lower-first rows need it)
        assert np.all(np.diff(nl.indices[nl.offsets[i]:nl.offsets[i + 1]]) > 0)
    return nl


@pytest.mark.parametrize("seed", range(5))
def test_neighbour_lists_match_brute_force_on_random_sets(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(50, 600))
    x = rng.random((n, 2)) * rng.uniform(0.5, 3.0, size=2) - rng.uniform(-1, 1, size=2)
    _assert_matches_brute_force(x, radius=float(rng.uniform(0.02, 0.3)))


def test_pairs_exactly_at_the_support_radius_are_excluded():
    # Lattice with spacing 0.25 and radius 0.5: second neighbours sit exactly on the radius.
    g = np.arange(8) * 0.25
    x = np.array([(a, b) for a in g for b in g])
    nl = _assert_matches_brute_force(x, radius=0.5)
    assert not np.any(np.isclose(nl.rij, 0.5, rtol=0, atol=0))


def test_coincident_particles_are_mutual_neighbours():
    x = np.array([[0.1, 0.1], [0.1, 0.1], [0.1, 0.1], [0.5, 0.5]])
    nl = _assert_matches_brute_force(x, radius=0.2)
    assert nl.counts().tolist() == [3, 3, 3, 1]


def test_particles_in_a_single_row():
    x = np.column_stack([np.linspace(0.0, 1.0, 101), np.full(101, 0.3)])
    nl = _assert_matches_brute_force(x, radius=0.025)
    assert nl.counts()[50] == 5  # itself and two on each side at 0.01, 0.02


def test_every_row_contains_its_own_particle():
    rng = np.random.default_rng(7)
    x = rng.random((300, 2))
    nl = find_neighbours(x, 0.05)
    for i in range(nl.n):
        assert i in nl.indices[nl.offsets[i]:nl.offsets[i + 1]]


def test_sparse_far_apart_particles_use_a_bounded_grid():
    x = np.array([[0.0, 0.0], [1e6, 1e6], [1e6 + 0.5, 1e6]])
    nl = _assert_matches_brute_force(x, radius=1.0)
    assert nl.counts().tolist() == [1, 2, 2]


def test_empty_and_bad_input():
    assert find_neighbours(np.empty((0, 2)), 1.0).n == 0
    with pytest.raises(ValueError, match="shape"):
        find_neighbours(np.zeros((3, 3)), 1.0)
    with pytest.raises(ValueError, match="radius"):
        find_neighbours(np.zeros((3, 2)), 0.0)
    with pytest.raises(ValueError, match="non-finite"):
        find_neighbours(np.array([[0.0, np.nan]]), 1.0)


@pytest.mark.parametrize("seed", range(3))
def test_rows_of_the_first_particles_only_are_the_full_search_rows_and_the_others_are_empty(seed):
    rng = np.random.default_rng(seed)
    x = rng.random((400, 2))
    full = find_neighbours(x, 0.08)
    n_rows = int(rng.integers(0, 400))
    part = find_neighbours(x, 0.08, n_rows=n_rows)
    assert part.n == full.n
    np.testing.assert_array_equal(part.counts()[n_rows:], 0)
    k = full.offsets[n_rows]
    np.testing.assert_array_equal(part.offsets[:n_rows + 1], full.offsets[:n_rows + 1])
    for name in ("indices", "xij", "yij", "rij"):
        np.testing.assert_array_equal(getattr(part, name), getattr(full, name)[:k])
    with pytest.raises(ValueError, match="n_rows"):
        find_neighbours(x, 0.08, n_rows=401)


def test_rows_are_sorted_when_the_particle_order_has_no_spatial_order():
    rng = np.random.default_rng(3)
    g = np.arange(30) * 0.01
    x = np.array([(a, b) for a in g for b in g])[rng.permutation(900)]
    _assert_matches_brute_force(x, radius=0.026)
