"""The four pressure-gradient schemes (docs/method.md §7): consistency, fidelity to their equations, fallbacks."""

import numpy as np
import pytest
from scipy.stats import qmc

from isph.operators import SCHEMES, Stencil, UnknownSchemeError, get_scheme
from isph.sph.kernels import get_kernel

CONSISTENT = ["sfdi", "mls", "c1ki"]
H_OVER_DX = 1.3


def halton_nodes(n=900, seed=3):
    return qmc.Halton(2, scramble=True, seed=seed).random(n)


def jittered_lattice(m=30, amplitude=0.4, seed=5):
    rng = np.random.default_rng(seed)
    c = (np.arange(m) + 0.5) / m
    gx, gy = np.meshgrid(c, c)
    x = np.column_stack([gx.ravel(), gy.ravel()])
    return x + rng.uniform(-amplitude, amplitude, x.shape) / m


def stencil_for(x, h_over_dx=H_OVER_DX):
    dx = 1.0 / np.sqrt(len(x))
    return Stencil.build(x, dx * dx, h_over_dx * dx)


def test_registry_offers_the_four_schemes_by_name():
    assert list(SCHEMES) == ["sph", "sfdi", "mls", "c1ki"]
    for name in SCHEMES:
        assert get_scheme(name).name == name
    with pytest.raises(UnknownSchemeError, match="choose one of sph, sfdi, mls, c1ki"):
        get_scheme("kgc")


@pytest.mark.parametrize("name", CONSISTENT)
@pytest.mark.parametrize("nodes", [halton_nodes, jittered_lattice], ids=["halton", "jittered"])
def test_consistent_schemes_reproduce_linear_fields_everywhere_including_the_edge(name, nodes):
    x = nodes()
    op = get_scheme(name).prepare(stencil_for(x))
    assert op.n_fallback == 0
    f = 3.0 + 2.0 * x[:, 0] - 5.0 * x[:, 1]
    g = op.gradient(f)
    np.testing.assert_allclose(g[:, 0], 2.0, atol=1e-10)
    np.testing.assert_allclose(g[:, 1], -5.0, atol=1e-10)
    np.testing.assert_allclose(op.gradient(np.full(len(x), 7.0)), 0.0, atol=1e-10)


def test_sph_reproduces_constants_but_not_linear_fields():
    x = halton_nodes()
    op = get_scheme("sph").prepare(stencil_for(x))
    np.testing.assert_allclose(op.gradient(np.full(len(x), 7.0)), 0.0, atol=1e-10)
    g = op.gradient(x[:, 0])
    assert np.mean(np.abs(g[:, 0] - 1.0)) > 0.05  # eq. (31) is not first-order consistent


def _explicit_c1ki(x, i, h, vol, f):
    """Eq. (32) assembled and solved with numpy for particle i."""
    k = get_kernel("cubic_spline")
    d = x - x[i]
    r = np.hypot(d[:, 0], d[:, 1])
    near = r < 2 * h
    w = np.array([k.w_scalar(rr, h) for rr in r[near]]) * vol
    P = np.column_stack([np.ones(near.sum()), d[near, 0], d[near, 1]])
    M = P.T @ (w[:, None] * P)
    rhs = P.T @ (w * f[near])
    return np.linalg.solve(M, rhs)[1:]


def test_c1ki_solves_the_moment_system_of_eq_32():
    x = halton_nodes(400)
    dx = 1.0 / 20
    h = H_OVER_DX * dx
    f = np.sin(3 * x[:, 0]) * np.exp(x[:, 1])
    g = get_scheme("c1ki").prepare(Stencil.build(x, dx * dx, h)).gradient(f)
    for i in [0, 17, 123, 399]:
        np.testing.assert_allclose(g[i], _explicit_c1ki(x, i, h, dx * dx, f), rtol=1e-9, atol=1e-12)


def _mls_interpolant(x, f, at, h):
    """f^h(at) of eqs. (21)-(27) with a linear basis and w_j = W(|at - x_j|)."""
    k = get_kernel("cubic_spline")
    d = x - at
    r = np.hypot(d[:, 0], d[:, 1])
    w = np.array([k.w_scalar(rr, h) for rr in r])
    P = np.column_stack([np.ones(len(x)), d[:, 0], d[:, 1]])
    A = P.T @ (w[:, None] * P)
    gamma = np.linalg.solve(A, np.array([1.0, 0.0, 0.0]))
    return float(gamma @ (P.T @ (w * f)))


def test_mls_full_derivative_is_the_derivative_of_the_mls_interpolant():
    x = halton_nodes(400)
    dx = 1.0 / 20
    h = H_OVER_DX * dx
    f = np.sin(3 * x[:, 0]) * np.exp(x[:, 1])
    g = get_scheme("mls").prepare(Stencil.build(x, dx * dx, h)).gradient(f)
    eps = 1e-6
    for i in [5, 50, 222, 333]:
        fd = [
            (_mls_interpolant(x, f, x[i] + eps * e, h) - _mls_interpolant(x, f, x[i] - eps * e, h)) / (2 * eps)
            for e in (np.array([1.0, 0.0]), np.array([0.0, 1.0]))
        ]
        np.testing.assert_allclose(g[i], fd, rtol=1e-5, atol=1e-7)


def test_mls_differs_from_c1ki_by_its_weight_derivative_terms():
    x = halton_nodes(400)
    st = stencil_for(x)
    f = np.sin(3 * x[:, 0])
    gm = get_scheme("mls").prepare(st).gradient(f)
    gc = get_scheme("c1ki").prepare(st).gradient(f)
    assert np.max(np.abs(gm - gc)) > 1e-3


def _explicit_sfdi(x, i, h, f):
    """Eqs. (17)-(20) summed directly for particle i."""
    k = get_kernel("cubic_spline")
    d = x - x[i]
    r2 = d[:, 0] ** 2 + d[:, 1] ** 2
    near = (r2 < 4 * h * h) & (r2 > 0)
    w = np.array([k.w_scalar(np.sqrt(rr), h) for rr in r2[near]]) / r2[near]
    df = f[near] - f[i]
    X, Y = d[near, 0], d[near, 1]
    Cx, Cy = np.sum(w * df * X), np.sum(w * df * Y)
    nx, ny, nxy = np.sum(w * X * X), np.sum(w * Y * Y), np.sum(w * X * Y)
    den = nx * ny - nxy ** 2
    return np.array([(ny * Cx - nxy * Cy) / den, (nx * Cy - nxy * Cx) / den])


def test_sfdi_evaluates_eqs_17_to_20():
    x = halton_nodes(400)
    dx = 1.0 / 20
    h = H_OVER_DX * dx
    f = np.cos(2 * x[:, 0] + x[:, 1] ** 2)
    g = get_scheme("sfdi").prepare(Stencil.build(x, dx * dx, h)).gradient(f)
    for i in [1, 99, 250, 398]:
        np.testing.assert_allclose(g[i], _explicit_sfdi(x, i, h, f), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("name", CONSISTENT)
def test_collinear_stencils_fall_back_to_sph_and_are_counted(name):
    x = np.column_stack([np.linspace(0.0, 1.0, 50), np.zeros(50)])
    dx = 1.0 / 49
    op = get_scheme(name).prepare(Stencil.build(x, dx * dx, H_OVER_DX * dx))
    assert op.n_fallback == 50
    g = op.gradient(x[:, 0] ** 2)
    assert np.all(np.isfinite(g))


@pytest.mark.parametrize("name", CONSISTENT)
def test_isolated_and_sparse_particles_fall_back(name):
    x = np.array([[0.0, 0.0], [0.01, 0.0], [5.0, 5.0], [0.0, 0.01], [0.01, 0.01], [0.005, 0.005]])
    op = get_scheme(name).prepare(Stencil.build(x, 1e-4, 0.013))
    assert op.fallback[2]  # no neighbour at all
    assert not op.fallback[5]  # four neighbours around it
    assert np.all(np.isfinite(op.gradient(np.arange(6.0))))
    assert op.gradient(np.arange(6.0))[2].tolist() == [0.0, 0.0]


def test_symmetric_sph_form_matches_eq_12_for_uniform_density():
    from isph.operators import SPHGradient

    x = halton_nodes(400)
    st = stencil_for(x)
    f = np.sin(3 * x[:, 0])
    g_sym = SPHGradient(form="symmetric").prepare(st).gradient(f)
    g_diff = SPHGradient().prepare(st).gradient(f)
    # (f_i + f_j) form = (f_j - f_i) form + 2 f_i sum_j V_j grad W_ij
    kernel_sum = SPHGradient().prepare(st).gradient(np.ones_like(f))  # zero by construction
    np.testing.assert_allclose(kernel_sum, 0.0, atol=1e-10)
    ones_sym = SPHGradient(form="symmetric").prepare(st).gradient(np.ones_like(f)) / 2.0
    np.testing.assert_allclose(g_sym, g_diff + 2.0 * f[:, None] * ones_sym, rtol=1e-9, atol=1e-9)
    with pytest.raises(ValueError, match="form"):
        SPHGradient(form="other")


@pytest.mark.parametrize("name", ["mls", "c1ki"])
def test_lopsided_corner_stencil_falls_back_to_a_linearly_exact_row(name):
    # A corner node of a Halton set whose five neighbours all lie to one side (seen at N = 102400).
    dx = 1.0 / 320
    offsets = np.array([[1.191, -1.994], [0.571, -2.151], [1.401, -0.611], [1.985, -1.185], [0.706, -0.779], [0, 0]])
    x = (offsets + [0.29, 2.5]) * dx
    op = get_scheme(name).prepare(Stencil.build(x, dx * dx, H_OVER_DX * dx))
    assert op.fallback[5]
    g = op.gradient(4.0 * x[:, 0] - 3.0 * x[:, 1])
    np.testing.assert_allclose(g[5], [4.0, -3.0], rtol=1e-9)


def test_the_fast_eigenvalue_test_gives_the_exact_tests_answer_on_both_sides_of_the_threshold():
    """sym3_min_eigenvalue_at_least decides C1_KI's and MLS's fallback without trigonometry where
    Sylvester's criterion proves the answer; it must agree with the eigenvalue itself, also for
    matrices whose smallest eigenvalue lies just above or just below the threshold."""
    from isph.operators.stencil import SYLVESTER_MARGIN, sym3_min_eigenvalue, sym3_min_eigenvalue_at_least

    rng = np.random.default_rng(11)
    lmin = 0.03
    n_fast = 0
    for k in range(3000):
        q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
        lam = rng.uniform(0.0, 1.0, 3)
        # a third of the cases put the smallest eigenvalue within a few margins of the threshold
        if k % 3 == 0:
            lam[0] = lmin + rng.uniform(-4.0, 4.0) * SYLVESTER_MARGIN
        m = q @ np.diag(lam) @ q.T
        args = (m[0, 0], m[0, 1], m[0, 2], m[1, 1], m[1, 2], m[2, 2])
        exact = sym3_min_eigenvalue(*args) >= lmin
        assert sym3_min_eigenvalue_at_least(*args, lmin) == exact, (lam, exact)
        n_fast += lam.min() > lmin + SYLVESTER_MARGIN
    assert n_fast > 1000  # the fast path is exercised, not only the exact one
