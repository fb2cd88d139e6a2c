"""The surge front's default origin, where a region's initial velocity holds, and circle / ellipse
fluid regions on the lattice (issue 15)."""

import math
from pathlib import Path

import numpy as np
import pytest

from isph.runtime.probes import ProbeSet
from isph.setup.config import CaseError, case_from_dict
from isph.setup.initial_state import build_particles, estimated_particles
from isph.sph.geometry import fill_ellipse

DX = 0.01


def _tank(fluid, probes=()):
    return case_from_dict({
        "name": "t", "resolution": {"dx": DX}, "time": {"t_end": 1.0, "dt": 1e-3},
        "walls": [{"name": "tank", "points": [[0, 1.0], [0, 0], [2.0, 0], [2.0, 1.0]]}],
        "fluid": fluid, "probes": list(probes)})


def test_the_surge_front_origin_is_the_initial_fluids_trailing_edge():
    """A 0.5 m column standing 0.2-0.7 m from the back wall: the front toward +x starts at 0.5 m
    (origin x = 0.2, the column's back), toward -x also at 0.5 m (origin 0.7); an explicit x is the
    origin. Moving the leading particle 0.3 m on moves the reading by 0.3 m."""
    case = _tank([{"name": "col", "min": [0.2, 0.0], "max": [0.7, 0.5]}],
                 [{"name": "right", "kind": "surge_front"}, {"name": "left", "kind": "surge_front", "direction": -1},
                  {"name": "wall", "kind": "surge_front", "x": 0.0}])
    ps = build_particles(case)
    probes = ProbeSet(case, ps)
    assert probes.sample(ps) == pytest.approx([0.5, 0.5, 0.7])
    lead = int(np.argmax(ps.x[:ps.n_fluid, 0]))
    ps.x[lead, 0] += 0.3
    assert probes.sample(ps) == pytest.approx([0.8, 0.5, 1.0])
    ps.x[:ps.n_fluid, 0] += 0.1  # the origin is the initial edge: it does not follow the fluid
    assert probes.sample(ps)[1] == pytest.approx(0.4)


def test_the_docs_state_the_origin_the_code_takes():
    text = (Path(__file__).parents[1] / "docs" / "cases.md").read_text()
    assert "trailing edge" in text and "initial edge" not in text


def test_a_polygon_velocity_holds_at_its_bounding_box_corner_or_at_velocity_origin():
    """A triangle (0.2, 0)-(0.6, 0)-(0.6, 0.4) with u = (1, 0) + [[0, 0], [2, 0]] (x - x0): by default x0
    is the bounding box's corner (0.2, 0); with velocity_origin it is the given point."""
    tri = {"name": "tri", "shape": "polygon", "points": [[0.2, 0.0], [0.6, 0.0], [0.6, 0.4]],
           "velocity": [1.0, 0.0], "velocity_gradient": [[0.0, 0.0], [2.0, 0.0]]}
    for extra, x0 in (({}, (0.2, 0.0)), ({"velocity_origin": [0.5, 0.1]}, (0.5, 0.1))):
        ps = build_particles(_tank([tri | extra]))
        x, u = ps.x[:ps.n_fluid], ps.u[:ps.n_fluid]
        np.testing.assert_allclose(u[:, 0], 1.0)
        np.testing.assert_allclose(u[:, 1], 2.0 * (x[:, 0] - x0[0]), atol=1e-12)


@pytest.mark.parametrize("centre, axes, dx", [((0.0, 0.0), (0.3, 0.1), 0.01), ((0.123, -0.4), (0.05, 0.05), 0.004),
                                             ((1.0, 1.0), (0.2, 0.35), 0.0123)])
def test_an_ellipse_fills_about_pi_a_b_over_dx2_cells_all_inside(centre, axes, dx):
    x = fill_ellipse(centre, axes, dx)
    (xc, yc), (a, b) = centre, axes
    assert (((x[:, 0] - xc) / a) ** 2 + ((x[:, 1] - yc) / b) ** 2 < 1.0).all()
    assert len(x) == pytest.approx(math.pi * a * b / dx ** 2, rel=0.03)
    np.testing.assert_allclose(x.mean(axis=0), centre, atol=1e-9)  # symmetric about the centre
    cells = np.round((x - np.array(centre)) / dx - 0.5)
    np.testing.assert_allclose(x, np.array(centre) + (cells + 0.5) * dx, atol=1e-9)  # on its lattice
    grown = fill_ellipse(centre, (a + dx, b + dx), dx)  # every lattice point inside is taken
    inside = ((grown[:, 0] - xc) / a) ** 2 + ((grown[:, 1] - yc) / b) ** 2 < 1.0
    assert inside.sum() == len(x)


def test_circle_and_ellipse_regions_in_a_case():
    """A circular drop of radius 0.1 m at rest over the bed and a falling elliptical one with its
    velocity given at the centre: counts near pi r^2 / dx^2, the hydrostatic level at the top."""
    case = _tank([{"name": "drop", "shape": "circle", "centre": [0.5, 0.3], "radius": 0.1, "hydrostatic": False},
                  {"name": "oval", "shape": "ellipse", "centre": [1.5, 0.5], "semi_axes": [0.2, 0.1],
                   "velocity": [0.0, -1.0], "velocity_origin": [1.5, 0.5],
                   "velocity_gradient": [[0.5, 0.0], [0.0, -0.5]]}])
    ps = build_particles(case)
    x, u, p = ps.x[:ps.n_fluid], ps.u[:ps.n_fluid], ps.p[:ps.n_fluid]
    drop = np.hypot(x[:, 0] - 0.5, x[:, 1] - 0.3) < 0.1
    assert drop.sum() == pytest.approx(math.pi * 0.01 / DX ** 2, rel=0.02)
    assert (p[drop] == 0.0).all() and (u[drop] == 0.0).all()
    oval = ~drop
    assert oval.sum() == pytest.approx(math.pi * 0.02 / DX ** 2, rel=0.02)
    np.testing.assert_allclose(u[oval], np.column_stack([0.5 * (x[oval, 0] - 1.5), -1.0 - 0.5 * (x[oval, 1] - 0.5)]))
    np.testing.assert_allclose(p[oval], 1000.0 * 9.81 * (0.6 - x[oval, 1]))
    assert estimated_particles(case) > math.pi * 0.03 / DX ** 2


@pytest.mark.parametrize("region, message", [
    ({"shape": "circle", "centre": [0.5, 0.3]}, r"fluid\[0\]\.radius: a circle needs its radius"),
    ({"shape": "ellipse", "semi_axes": [0.1, 0.1]}, r"fluid\[0\]\.centre: the ellipse needs its centre"),
    ({"shape": "ellipse", "centre": [0.5, 0.3], "semi_axes": [0.1, 0.0]},
     r"semi_axes: \[0\.1, 0\.0\] must both be > 0"),
    ({"shape": "circle", "centre": [0.5, 0.3], "radius": 0.004}, r"thinner than one particle spacing"),
])
def test_round_regions_need_their_keys(region, message):
    with pytest.raises(CaseError, match=message):
        _tank([{"name": "r"} | region])
