"""The free-surface-flow stabilisers of docs/solver-notes.md: collisions, tension release,
extrapolated wall rows, dry walls out of the divergence, shifting with the largest speed."""

import numpy as np
from test_still_water import run

from isph.operators import Stencil
from isph.setup.config import case_from_dict
from isph.solver.collisions import collide

DX = 0.02


def test_collision_removes_approach_conserves_momentum_and_spares_separating_pairs():
    x = np.array([[0.0, 0.0], [0.5 * DX, 0.0], [5 * DX, 0.0], [5.5 * DX, 0.0]])
    u = np.array([[1.0, 0.3], [-1.0, 0.0], [-1.0, 0.0], [1.0, 0.0]])  # pair 1 approaches, pair 2 separates
    st = Stencil.build(x, DX * DX, 1.3 * DX)
    before = u.copy()
    collide(st, u, 4, DX, distance=0.8, restitution=0.0)
    np.testing.assert_allclose(u[0], [0.0, 0.3])  # normal approach gone, tangential kept
    np.testing.assert_allclose(u[1], [0.0, 0.0])
    np.testing.assert_allclose(u.sum(axis=0), before.sum(axis=0))
    np.testing.assert_allclose(u[2:], before[2:])


def test_collision_with_restitution_reverses_part_of_the_approach():
    x = np.array([[0.0, 0.0], [0.5 * DX, 0.0]])
    u = np.array([[1.0, 0.0], [-1.0, 0.0]])
    collide(Stencil.build(x, DX * DX, 1.3 * DX), u, 2, DX, distance=0.8, restitution=0.5)
    np.testing.assert_allclose(u[:, 0], [-0.5, 0.5])


def _tank(**solver):
    return case_from_dict({
        "name": "still", "resolution": {"dx": DX}, "time": {"t_end": 1.0, "dt": 1e-3},
        "walls": [{"name": "tank", "points": [[0, 0.6], [0, 0], [0.6, 0], [0.6, 0.6]]}],
        "fluid": [{"name": "water", "min": [0, 0], "max": [0.6, 0.4]}], "solver": solver})


def _run(case, steps, dt):
    return run(case, steps, dt=dt)


def test_extrapolated_wall_rows_keep_still_water_hydrostatic_and_at_rest():
    ps, report = _run(_tank(walls={"pressure": "extrapolated"}), 150, 1e-3)
    y = ps.x[:ps.n_fluid, 1]
    p = ps.p[:ps.n_fluid]
    exact = 1000.0 * 9.81 * (0.4 - y)
    below = y < 0.4 - 2 * DX
    assert np.max(np.abs(p[below] - exact[below]) / exact[below]) < 0.01
    assert report.max_speed < 1e-3 * np.sqrt(9.81 * 0.4)
    # the wall particles under the water carry the extrapolated hydrostatic pressure
    wall = ps.wall
    wet = ps.x[wall, 1] < 0.3
    bed_rows = wet & (np.abs(ps.x[wall, 1] + DX / 2) < 1e-9) & (ps.x[wall, 0] > 0.1) & (ps.x[wall, 0] < 0.5)
    np.testing.assert_allclose(ps.p[wall][bed_rows], 1000 * 9.81 * (0.4 + DX / 2), rtol=0.01)


def _falling_block(**solver):
    """A block of water in free fall, spread apart: no wall, p should be ~0 and never negative
    next to the surface once tension is released."""
    return case_from_dict({
        "name": "fall", "resolution": {"dx": DX}, "time": {"t_end": 1.0, "dt": 1e-3},
        "walls": [{"name": "far", "points": [[-5.0, -5.0], [5.0, -5.0]]}],
        "fluid": [{"name": "blob", "min": [0, 0], "max": [0.3, 0.3], "hydrostatic": False,
                   "velocity_gradient": [[1.0, 0.0], [0.0, 0.0]]}],  # stretched in x: div u = 1/s
        "solver": solver})


def test_tension_passes_release_negative_pressure_next_to_the_surface():
    ps_t, _ = _run(_falling_block(free_surface={"tension_passes": 0}, shifting={"enabled": False}), 3, 1e-3)
    ps_r, _ = _run(_falling_block(free_surface={"tension_passes": 3}, shifting={"enabled": False}), 3, 1e-3)
    nf = ps_t.n_fluid
    tension = ps_t.p[:nf].min()
    assert tension < -10.0  # a stretching blob is held together by tension
    # with release, particles within a support of the surface carry no tension
    from isph.solver.free_surface import near_surface

    st = Stencil.build(ps_r.x, ps_r.m / 1000.0, 1.3 * DX)
    near = near_surface(st, ps_r.free_surface[:nf])
    assert ps_r.p[:nf][near].min() >= 1e-6 * tension  # zero to the solver tolerance


def test_a_layer_sliding_over_a_dry_bed_sees_no_divergence_from_the_bed():
    """Dry wall particles are air in the divergence: the rear of a layer moving at 2 m/s away
    from a dry, resting bed gets no one-step tension of order rho0 U / (dx dt) from it (with the
    bed in the divergence: -3.3 kPa against a hydrostatic scale of 981 Pa)."""
    case = case_from_dict({
        "name": "slide", "resolution": {"dx": DX}, "time": {"t_end": 1.0, "dt": 2e-4},
        "walls": [{"name": "bed", "points": [[-0.5, 0.0], [3.0, 0.0]]}],
        "fluid": [{"name": "layer", "min": [0, 0], "max": [1.0, 0.1], "velocity": [2.0, 0.0]}],
        # shifting and tension release off: they would hide the effect this isolates
        "solver": {"shifting": {"enabled": False}, "free_surface": {"tension_passes": 0}}})
    ps, _ = _run(case, 2, 2e-4)
    assert ps.p[:ps.n_fluid].min() > -100.0


def test_shifting_with_the_largest_speed_also_moves_slow_particles():
    from isph.operators import get_scheme
    from isph.solver.shifting import shift_particles

    rng = np.random.default_rng(3)
    g = np.stack(np.meshgrid(np.arange(20) * DX, np.arange(20) * DX), -1).reshape(-1, 2)
    x = g + rng.uniform(-0.15, 0.15, g.shape) * DX
    u = np.zeros_like(x)
    u[0] = [2.0, 0.0]  # one fast particle, the rest at rest
    moved = {}
    for mode in ("local", "max"):
        xx, uu = x.copy(), u.copy()
        st = Stencil.build(xx, DX * DX, 1.3 * DX)
        surface = np.zeros(len(x), dtype=bool)
        op = get_scheme("sfdi").prepare(st, len(x))
        shift_particles(st, xx, uu, surface, op, 1e-3, DX, 2.0, 0.2, mode)
        moved[mode] = np.count_nonzero(np.hypot(*(xx - x).T) > 1e-9)
    assert moved["local"] == 1
    assert moved["max"] > 300


def test_viscous_term_on_the_intermediate_neighbour_list_matches_the_papers_order():
    kw = dict(shifting={"enabled": False})
    a, _ = _run(case_from_dict({**_sliding(), "solver": {**kw, "viscous_positions": "current"}}), 20, 2e-4)
    b, _ = _run(case_from_dict({**_sliding(), "solver": {**kw, "viscous_positions": "intermediate"}}), 20, 2e-4)
    # nu = 1e-3 (a thousand times water): positions agree to 1e-5 dx after 20 steps of 2 m/s sliding
    assert np.abs(b.x - a.x).max() < 1e-5 * DX
    np.testing.assert_allclose(b.p, a.p, rtol=1e-4, atol=0.5)


def _sliding():
    return {"name": "slide", "physics": {"nu": 1e-3}, "resolution": {"dx": DX}, "time": {"t_end": 1.0, "dt": 2e-4},
            "walls": [{"name": "bed", "points": [[-0.5, 0.0], [3.0, 0.0]]}],
            "fluid": [{"name": "layer", "min": [0, 0], "max": [1.0, 0.1], "velocity": [2.0, 0.0]}]}
