"""Wall particles in the corners of a tank are wet and hydrostatic (issue 12, fault 2).

A tank's bottom-corner wall particle has wall and dummy particles in three quarters of its
support, so its fluid kernel sum is 23 % of a straight submerged wall's; compared with the
straight wall it was always "dry" and held p = 0 under 5 kPa of water (walls.wet_references).
"""

import numpy as np
import pytest

from isph.operators import Stencil
from isph.setup.cases import load_case
from isph.setup.config import case_from_dict, case_to_dict
from isph.setup.initial_state import build_particles
from isph.solver.stepping import Model, StageTimer, step
from isph.solver.walls import dry_walls

RHO_G = 1000.0 * 9.81


def _wet(ps, model):
    st = Stencil.build(ps.x, ps.m / model.rho0, model.h, model.kernel)
    return ~dry_walls(st, ps, model.boundary.wall_fluid_reference, model.boundary.wet_fraction)  # as a step does


@pytest.mark.parametrize("rows", ["extrapolated", "neumann"])
def test_corner_wall_particles_of_the_still_tank_are_wet_and_read_the_bed_pressure(rows):
    case = load_case("still_tank", [f"solver.walls.pressure={rows!r}"])  # 0.5 m deep, dx = 0.01 m
    depth = case.fluid[0].max[1]
    ps = build_particles(case)
    model = Model.from_case(case)
    timer = StageTimer()
    for _ in range(50):
        step(ps, model, case.time.dt, timer)
    wx, p = ps.x[ps.wall], ps.p[ps.wall]
    wet = _wet(ps, model)
    # reference: rho0 g (d - y) with y at the wall particle (the bed row is dx/2 below the bed
    # line: 4954 Pa); the bed particles read it to 0.01 %
    exact = RHO_G * (depth - wx[:, 1])
    bed_row = wx[:, 1] < 0.0
    corner = bed_row & ((wx[:, 0] < 0.0) | (wx[:, 0] > 1.0))
    assert np.count_nonzero(corner) == 2
    assert wet[corner].all()
    np.testing.assert_allclose(p[corner], exact[corner], rtol=0.02)
    bed = bed_row & ~corner
    np.testing.assert_allclose(p[corner], p[bed].mean(), rtol=0.002)
    # every wet wall particle is hydrostatic, and none above the water is wet
    assert np.all(np.abs(p[wet] - exact[wet]) <= 0.02 * exact[wet])
    assert not wet[wx[:, 1] > depth].any()


@pytest.mark.parametrize("face", [0.2, 0.1238, 0.2172])
def test_the_bed_under_a_piston_stays_dry_its_foot_is_wet_and_no_wall_top_turns_wet(face):
    # solitary_impact, shortened, with the piston standing where its stroke takes it (on or off
    # the bed's lattice): the bed behind the piston face lies under the piston's dummy layers
    d = case_to_dict(load_case("solitary_impact"))
    d["walls"][0]["points"] = [[-0.1, 0.0], [1.0, 0.0], [1.0, 0.8]]
    d["walls"][1]["points"] = [[face, 0.0], [face, 0.8]]
    d["fluid"][0]["min"] = [face, 0.0]
    d["fluid"][0]["max"] = [1.5, 0.25]
    d["probes"] = []
    case = case_from_dict(d)
    ps = build_particles(case)
    model = Model.from_case(case)
    dx = model.dx
    wet = _wet(ps, model)
    wx = ps.x[ps.wall]
    bed = (ps.wall_id[ps.wall] == 0) & (wx[:, 1] < 0.0)
    buried = bed & (wx[:, 0] < face - 1.6 * dx)
    foot = bed & (np.abs(wx[:, 0] - (face - 0.5 * dx)) < 0.5 * dx)  # below the piston's wall particles
    assert np.count_nonzero(buried) > 20 and np.count_nonzero(foot) == 1
    assert not wet[buried].any()
    assert wet[foot].all()  # the corner at the piston's foot (dry with the straight-wall reference)
    assert wet[bed & (wx[:, 0] > face)].all()
    piston = ps.wall_id[ps.wall] == 1
    assert wet[piston & (wx[:, 1] < 0.25 - dx)].all()
    assert not wet[wx[:, 1] > 0.25].any()  # the tops of the piston and the end wall stay dry


@pytest.mark.parametrize("rows", ["extrapolated", "neumann"])
def test_every_dummy_of_the_still_tank_is_hydrostatic_corners_included(rows):
    # p_d = p_w + c_d with the wall particles at rho0 g (d - y_w) must give rho0 g (d - y_d) at every
    # dummy: the normal-projected offset gave the dummies beside a corner rho0 g dx/2 too much or too
    # little (5003 Pa beside 4954 and 5052 Pa), the corner's fluid drifted (docs/solver-notes.md)
    from isph.solver.walls import dummy_pressure_offset, fill_dummy_pressure

    case = load_case("still_tank", [f"solver.walls.pressure={rows!r}"])
    depth = case.fluid[0].max[1]
    ps = build_particles(case)
    model = Model.from_case(case)
    p = np.zeros(ps.n)
    p[ps.wall] = RHO_G * (depth - ps.x[ps.wall, 1])
    fill_dummy_pressure(p, ps, dummy_pressure_offset(ps, model.gravity, model.rho0))
    np.testing.assert_allclose(p[ps.dummy], RHO_G * (depth - ps.x[ps.dummy, 1]), rtol=1e-12, atol=1e-9)


def test_the_fluid_in_the_still_tank_corners_stays_at_rest():
    # before the dummy fix the corner particle was pushed into the corner: 1.5e-3 m/s after 0.15 s
    case = load_case("still_tank")
    ps = build_particles(case)
    model = Model.from_case(case)
    timer = StageTimer()
    for _ in range(100):
        step(ps, model, case.time.dt, timer)
    speed = np.linalg.norm(ps.u[:ps.n_fluid], axis=1)
    assert speed.max() < 1e-4, (speed.max(), ps.x[np.argmax(speed)])
