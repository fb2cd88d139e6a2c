"""Particle generation: lattice fill, wall particles with normals, dummy layers, lattice-perfect corners."""

import numpy as np
import pytest

from isph.operators import Stencil
from isph.operators.sums import kernel_sum
from isph.setup.config import CaseError, case_from_dict
from isph.setup.initial_state import build_particles
from isph.solver.free_surface import reference_number_density
from isph.sph.geometry import fill_polygon, fill_rectangle, wall_particles
from isph.sph.kernels import get_kernel


def tank_case(**over):
    d = {"name": "t", "resolution": {"dx": 0.02}, "time": {"t_end": 1.0, "dt": 1e-3},
         "walls": [{"name": "tank", "points": [[0, 0.8], [0, 0], [1.0, 0], [1.0, 0.8]]}],
         "fluid": [{"name": "water", "min": [0, 0], "max": [1.0, 0.5]}]}
    d.update(over)
    return case_from_dict(d)


def test_rectangle_fill_is_cell_centred_with_the_region_area():
    x = fill_rectangle((0.0, 0.0), (0.5, 1.0), 0.5 / 60)
    assert len(x) == 60 * 120
    assert x[:, 0].min() == pytest.approx(0.5 / 120) and x[:, 1].max() == pytest.approx(1.0 - 0.5 / 120)


def test_polygon_fill_keeps_only_inside_points():
    tri = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    x = fill_polygon(tri, 0.05)
    assert np.all(x[:, 0] + x[:, 1] < 1.0) and len(x) == pytest.approx(0.5 / 0.05 ** 2, rel=0.06)


def test_wall_particles_sit_half_a_spacing_behind_the_line_with_normals_into_the_fluid():
    wx, wn, dummies, _ = wall_particles(np.array([[0.0, 0.0], [1.0, 0.0]]), "left", 0.1, 3)
    np.testing.assert_allclose(wx[:, 1], -0.05)
    np.testing.assert_allclose(wn, np.tile([0.0, 1.0], (len(wn), 1)))
    assert sorted(set(np.round(dummies[:, 1], 9))) == [-0.35, -0.25, -0.15]


def test_tank_corners_continue_the_fluid_lattice():
    case = tank_case()
    ps = build_particles(case)
    h = case.h
    st = Stencil.build(ps.x, ps.m / 1000.0, h)
    n0 = reference_number_density(get_kernel("cubic_spline"), case.resolution.dx, h)
    ratio = kernel_sum(st, np.ones(ps.n), ps.n_fluid) / n0
    deep = ps.x[:ps.n_fluid, 1] < 0.5 - 3 * case.resolution.dx
    np.testing.assert_allclose(ratio[deep], 1.0, atol=1e-12)  # bottom corners included


def test_every_dummy_is_owned_by_its_nearest_wall_particle():
    ps = build_particles(tank_case())
    d = ps.dummy
    own = ps.owner[d]
    dist_owner = np.hypot(*(ps.x[d] - ps.x[own]).T)
    walls = ps.x[ps.wall]
    nearest = np.min(np.hypot(ps.x[d][:, None, 0] - walls[None, :, 0], ps.x[d][:, None, 1] - walls[None, :, 1]), axis=1)
    np.testing.assert_allclose(dist_owner, nearest)


def test_fluid_outside_the_walls_is_rejected_naming_the_problem():
    with pytest.raises(CaseError, match="outside the walls"):
        build_particles(tank_case(fluid=[{"name": "w", "min": [1.2, 0.0], "max": [1.5, 0.5]}]))


def test_fluid_overlapping_a_wall_is_rejected():
    with pytest.raises(CaseError, match="overlap the walls"):
        build_particles(tank_case(fluid=[{"name": "w", "min": [-0.025, 0.0], "max": [0.5, 0.5]}]))


def test_probe_outside_the_domain_is_rejected():
    with pytest.raises(CaseError, match="outside the domain"):
        build_particles(tank_case(probes=[{"name": "G", "kind": "wave_gauge", "x": 3.0}]))
