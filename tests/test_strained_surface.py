"""A strained lattice is not a free surface, and a strained drop keeps its pressure (issue 12, fault 3).

The drop is the fluid ellipse of Monaghan (1994, J. Comput. Phys. 110:399) without rotation: a
circle of radius R with u = A0 x, v = -A0 y and no gravity stays an ellipse with semi-axes a(t),
b(t) = R^2 / a, velocity (a'/a) x, (b'/b) y and pressure p0(t) (1 - x^2/a^2 - y^2/b^2), where
Euler's equations give a'' = 2 p0 / (rho a) and p0 = rho a'^2 R^4 / (a^4 + R^4)
(p0(0) = rho A0^2 R^2 / 2).

Measured (docs/solver-notes.md, issue 12): the detector never flags the interior of a strained
lattice; the centre pressure collapsed because the collision rule acted on interior pairs once
the compressed spacing fell below 0.8 dx (a/R = 1.25), and the rest of the error is eq. (13), the
SPH divergence, which is not exact for linear velocity fields on a strained lattice.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from isph.operators import Stencil
from isph.operators.sums import consistent_divergence, divergence
from isph.setup.config import case_from_dict
from isph.setup.initial_state import build_particles
from isph.solver.free_surface import MPAMDetector, reference_number_density
from isph.solver.stepping import Model, StageTimer, step
from isph.sph.kernels import get_kernel

DX = 0.01
H = 1.3 * DX
SIDE = 0.3  # m, the square patch of strained lattice
STRETCH = np.sqrt(2.0)
STRAINS = {  # area-preserving maps of the square lattice
    "stretched 2:1": [[STRETCH, 0.0], [0.0, 1.0 / STRETCH]],
    "stretched 1:2": [[1.0 / STRETCH, 0.0], [0.0, STRETCH]],
    "sheared 30 deg": [[1.0, np.tan(np.radians(30.0))], [0.0, 1.0]],
}


def strained_patch(strain):
    """Square-lattice nodes mapped by ``strain``, those inside the square |x|, |y| < SIDE / 2;
    returns them and their distance to the patch's edge."""
    m = int(SIDE / DX * 2)
    g = np.arange(-m, m + 1) * DX
    X, Y = np.meshgrid(g, g)
    x = np.column_stack([X.ravel(), Y.ravel()]) @ np.array(strain).T
    x = x[(np.abs(x[:, 0]) < SIDE / 2) & (np.abs(x[:, 1]) < SIDE / 2)]
    edge = np.minimum(SIDE / 2 - np.abs(x[:, 0]), SIDE / 2 - np.abs(x[:, 1]))
    return x, edge


@pytest.mark.parametrize("name", list(STRAINS))
def test_the_interior_of_a_strained_lattice_is_never_surface_and_its_edge_rows_are(name):
    x, edge = strained_patch(STRAINS[name])
    st = Stencil.build(x, DX * DX, H)
    n0 = reference_number_density(get_kernel("cubic_spline"), DX, H)
    report = MPAMDetector(beta1=0.85, beta2=0.97, a_f=0.15, d_c=1.5).detect(st, len(x), n0, DX)
    interior = edge > 2.0 * H
    assert np.count_nonzero(interior) > 500
    assert not report.flags[interior].any()
    # measured: the interior ratio is 1.000-1.003, D = 1.97-2.04, F = 0
    assert report.ratio[interior].min() > 0.99
    # a genuine surface: every particle within half a spacing of the patch's edge is flagged
    # (the top row of the 2:1 lattice has lambda = 0.68), none deeper than one spacing
    assert report.flags[edge < 0.5 * DX].all()
    assert not report.flags[edge > DX + 1e-9].any()


@pytest.mark.parametrize("name", list(STRAINS))
def test_the_consistent_divergence_of_a_linear_field_is_exact_on_a_strained_lattice(name):
    # eq. (13) reads A (B_xx - B_yy) for the divergence-free u = (A x, -A y): 0.11 1/s on the
    # 2:1 lattice with A = 10 1/s, 0.06 on the sheared one (0 on the square lattice), against the
    # 2 A^2 dt = 0.05 1/s a step of the strained drop has to remove
    x, edge = strained_patch(STRAINS[name])
    st = Stencil.build(x, DX * DX, H)
    a = 10.0
    u = np.column_stack([a * x[:, 0] + 3.0 * x[:, 1] + 0.2, 2.0 * x[:, 0] - a * x[:, 1]])
    interior = edge > 2.0 * H
    sph = divergence(st, u, len(x))
    assert np.abs(sph[interior]).max() > 0.05
    div, fallback = consistent_divergence(st, u, len(x))
    assert not fallback.any()
    np.testing.assert_allclose(div, 0.0, atol=1e-9)  # the edge rows too
    div, _ = consistent_divergence(st, np.column_stack([a * x[:, 0], a * x[:, 1]]), len(x))
    np.testing.assert_allclose(div, 2.0 * a, rtol=1e-9)


def ellipse_centre_pressure(radius, a0, t):
    """p0(t) of the fluid ellipse (rho = 1000), from a'' = 2 p0 / (rho a)."""
    def rhs(_, y):
        a, da = y
        return [da, 2.0 * da ** 2 * radius ** 4 / (a ** 4 + radius ** 4) / a]

    sol = solve_ivp(rhs, (0.0, t[-1]), [radius, a0 * radius], t_eval=t, rtol=1e-10, atol=1e-12)
    a, da = sol.y
    return a, 1000.0 * da ** 2 * radius ** 4 / (a ** 4 + radius ** 4)


def strained_drop_errors(radius, dx, a0, dt, t_end, solver):
    """Relative error of the centre pressure (fluid within 2 dx of the centre of mass) at each
    step, and a(t_end) / R of the exact ellipse."""
    theta = np.linspace(0.0, 2.0 * np.pi, 256, endpoint=False)
    case = case_from_dict({
        "name": "fluid_ellipse", "physics": {"gravity": [0.0, 0.0]}, "resolution": {"dx": dx},
        "time": {"t_end": t_end, "dt": dt}, "walls": [],
        # velocity is given at the region's lower-left corner (-R, -R): u = (a0 x, -a0 y)
        "fluid": [{"name": "drop", "shape": "polygon", "points": np.column_stack(
                      [radius * np.cos(theta), radius * np.sin(theta)]).tolist(),
                   "velocity": [-a0 * radius, a0 * radius], "velocity_gradient": [[a0, 0.0], [0.0, -a0]],
                   "hydrostatic": False}],
        "solver": solver})
    ps = build_particles(case)
    model = Model.from_case(case)
    timer = StageTimer()
    n = int(round(t_end / dt))
    a, p0 = ellipse_centre_pressure(radius, a0, np.arange(1, n + 1) * dt)
    err = np.empty(n)
    for k in range(n):
        step(ps, model, dt, timer)
        x = ps.x[:ps.n_fluid]
        centre = np.hypot(*(x - x.mean(axis=0)).T) < 2.0 * dx
        err[k] = ps.p[:ps.n_fluid][centre].mean() / p0[k] - 1.0
    return err, a[-1] / radius


def test_the_centre_pressure_of_a_strained_drop_never_collapses():
    # R = 20 dx, a/R -> 1.53, the solver's defaults. With the collision rule on every pair the
    # centre pressure fell to 0 (-125 %) from a/R = 1.26 to 1.5, while the compressed spacing was
    # below 0.8 dx; with the rule limited to surface pairs: at most 19 % (eq. 13 and shifting)
    err, stretch = strained_drop_errors(0.1, 0.005, 10.0, 5e-4, 0.045, {})
    assert stretch > 1.5
    assert np.abs(err).max() < 0.25


def test_the_centre_pressure_of_a_strained_drop_is_within_5_percent_of_the_exact_ellipse():
    # R = 30 dx, a/R -> 1.53, no shifting (the paper does not shift; with Lind shifting and no
    # velocity correction the centre pressure is off by up to 11 %). Measured: at most 4.0 %
    # (the first step: p = 0 at the centres of the surface particles, dx/2 inside the surface)
    err, stretch = strained_drop_errors(0.1, 0.1 / 30, 10.0, 5e-4, 0.045,
                                        {"ppe": {"divergence": "consistent"}, "shifting": {"enabled": False}})
    assert stretch > 1.5
    assert np.abs(err).max() < 0.05
