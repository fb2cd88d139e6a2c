"""The kinematic no-penetration guard (walls.keep_off_walls): it puts back fluid that slipped into the
wall layer, and leaves alone fluid that came round a wall's end (spray over the top of a tank wall)."""

import numpy as np
import pytest

from isph.operators.stencil import Stencil
from isph.setup.config import case_from_dict
from isph.setup.initial_state import build_particles
from isph.solver.walls import keep_off_walls

DX = 0.02


def _tank_with(extra):
    """A tank 0.4 m wide with walls 0.2 m high, a few rows of water, and extra fluid particles at
    ``extra`` (replacing the last ones)."""
    case = case_from_dict({
        "name": "guard", "resolution": {"dx": DX}, "time": {"t_end": 0.01, "dt": 1e-3},
        "walls": [{"name": "tank", "points": [[0.0, 0.2], [0.0, 0.0], [0.4, 0.0], [0.4, 0.2]]}],
        "fluid": [{"name": "water", "min": [0.0, 0.0], "max": [0.4, 0.06]}]})
    ps = build_particles(case)
    k = len(extra)
    ps.x[ps.n_fluid - k:ps.n_fluid] = extra
    ps.u[ps.n_fluid - k:ps.n_fluid] = [0.0, -1.0]
    return case, ps, np.arange(ps.n_fluid - k, ps.n_fluid)


def test_fluid_that_slipped_into_the_wall_layer_is_put_back_at_the_clearance():
    # the right wall's line is x = 0.4 (wall particles dx/2 behind it); 0.3 dx into the wall, mid-height
    case, ps, idx = _tank_with([[0.4 + 0.3 * DX, 0.1]])
    st = Stencil.build(ps.x, ps.m / 1000.0, 1.3 * DX)
    moved, behind = keep_off_walls(st, ps, DX, 0.25 * DX)
    assert moved >= 1 and not behind.any()
    assert ps.x[idx[0], 0] == pytest.approx(0.4 - 0.25 * DX, abs=1e-12)
    assert ps.u[idx[0], 0] <= 0.0  # no velocity into the wall


def test_spray_beyond_the_top_of_a_wall_is_not_pulled_through_it():
    # two drops side by side just outside the right wall, falling past its top end (1.6 dx behind the
    # wall line): the guard used to put both at the clearance, onto the same point
    top = 0.2 - 0.5 * DX  # the highest wall particle
    drops = [[0.4 + 1.6 * DX, top + 0.2 * DX], [0.4 + 1.65 * DX, top + 0.2 * DX]]
    case, ps, idx = _tank_with(drops)
    before = ps.x[idx].copy()
    st = Stencil.build(ps.x, ps.m / 1000.0, 1.3 * DX)
    _, behind = keep_off_walls(st, ps, DX, 0.25 * DX)
    np.testing.assert_array_equal(ps.x[idx], before)
    assert behind[idx].all() and behind.sum() == 2  # reported: the run removes them


def test_fluid_falling_among_the_dummy_layers_behind_a_wall_is_reported_behind_it():
    # two drops outside the right wall, 3.3 dx behind its line, at mid-height: no wall particle within
    # their support (2h = 2.6 dx; the wall particles are 0.5 dx behind the line), only dummies (1.5,
    # 2.5 and 3.5 dx behind it). They came over the top and fall down the outer side: they left the tank.
    drops = [[0.4 + 3.3 * DX, 0.1], [0.4 + 3.3 * DX, 0.1 + 0.5 * DX]]
    case, ps, idx = _tank_with(drops)
    st = Stencil.build(ps.x, ps.m / 1000.0, 1.3 * DX)
    wall_near = [(np.hypot(*(ps.x[ps.wall] - ps.x[i]).T) < 2.6 * DX).any() for i in idx]
    dummy_near = [(np.hypot(*(ps.x[ps.dummy] - ps.x[i]).T) < 2.6 * DX).any() for i in idx]
    assert not any(wall_near) and all(dummy_near)  # the situation the test is about
    before = ps.x[idx].copy()
    _, behind = keep_off_walls(st, ps, DX, 0.25 * DX)
    np.testing.assert_array_equal(ps.x[idx], before)
    assert behind[idx].all() and behind.sum() == 2
