"""Solitary-wave cases: the measures of isph.analysis.solitary, the end-wall and sensor
geometry of solitary_impact, the new probes, and a short wave made by the Goring piston."""

import math

import numpy as np
import pytest

from isph.analysis.solitary import celerity, crest, profile_error, surface_profile
from isph.runtime.probes import ProbeSet
from isph.runtime.simulation import run_case
from isph.setup.cases import load_case
from isph.setup.config import CaseError
from isph.setup.initial_state import build_particles
from isph.setup.motion import GoringSolitary

LAW = GoringSolitary(0.05, 0.25, 9.81)
#: solitary_impact's 0.02 m sensors are smaller than the coarse spacings of these tests (refused, issue 15)
COARSE_SENSORS = ("probes.P1.size=0.05", "probes.P2.size=0.05")


def test_profile_error_is_zero_for_the_analytical_wave_and_sees_a_phase_lag():
    x = np.arange(0.005, 30.0, 0.01)
    t = 15.32
    eta = LAW.surface(x, t)
    out = profile_error(x, eta, LAW, t)
    assert out["E"] < 1e-12 and abs(out["phase_lag"]) < 0.01
    late = LAW.surface(x + 0.3, t)  # the same wave 0.3 m behind
    out = profile_error(x, late, LAW, t)
    assert out["phase_lag"] == pytest.approx(0.3, abs=0.01)
    assert out["E_shape"] < 0.01 < out["E"]


def test_crest_and_celerity_of_the_analytical_wave_passing_gauges():
    t = np.arange(0.0, 17.0, 0.01)
    xs = [5.0, 10.0, 15.0, 20.0]
    crests = [crest(t, LAW.surface(x, t)) for x in xs]
    assert all(h == pytest.approx(0.05, rel=0.01) for h, _ in crests)
    assert celerity(xs, [tc for _, tc in crests]) == pytest.approx(LAW.celerity, rel=2e-3)


def test_surface_profile_reads_the_top_particle_of_each_column():
    dx = 0.1
    x = np.array([[0.05, 0.05], [0.05, 0.15], [0.15, 0.05], [0.45, 0.05], [0.65, 0.05]])
    xc, eta = surface_profile(x, dx, 0.1, 0.0, 0.7)
    np.testing.assert_allclose(xc, [0.05, 0.15, 0.25, 0.35, 0.45, 0.55, 0.65])
    # the window is a column and its neighbours: column 0.15 sees the higher particle at 0.05,
    # the empty column 0.25 its neighbour at 0.15; 0.55 between two particles reads them
    np.testing.assert_allclose(eta[[0, 1, 2, 3, 4, 5, 6]], [0.1, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0], atol=1e-12)
    xc, eta = surface_profile(x[:1], dx, 0.1, 0.0, 0.5)
    assert math.isnan(eta[2]) and math.isnan(eta[4])


@pytest.mark.parametrize("angle", [90.0, 120.0])
def test_end_wall_angle_turns_the_last_segment_and_the_sensors_follow(angle):
    case = load_case("solitary_impact", [f"walls.tank.end_angle={angle}", "resolution.dx=0.05", *COARSE_SENSORS])
    (xb, yb), (xc, yc) = case.walls[0].points[-2:]
    # the angle between the bed (pointing back to the fluid) and the face, on the fluid side
    measured = math.degrees(math.atan2(yc - yb, xc - xb))
    assert 180.0 - measured == pytest.approx(angle)
    assert math.hypot(xc - xb, yc - yb) == pytest.approx(0.8)
    probes = {p.name: p for p in case.probes}
    for name, z in (("P1", 0.05), ("P2", 0.15)):
        x, y = probes[name].position
        assert y == pytest.approx(z)
        assert x == pytest.approx(10.0 + z / math.tan(math.radians(180.0 - angle)), abs=1e-12)
    ps = build_particles(case)  # the sensors sit on the wall, the water fills up to the face
    fluid = ps.x[:ps.n_fluid]
    slope = 1.0 / math.tan(math.radians(180.0 - angle))
    assert (fluid[:, 0] < 10.0 + slope * fluid[:, 1]).all()
    assert fluid[:, 0].max() > 10.0 + slope * 0.2 - 2 * 0.05


def test_end_angle_needs_two_segments_and_a_wall_name_must_exist():
    with pytest.raises(CaseError, match="end_angle: needs a polyline of at least two segments"):
        load_case("solitary_impact", ["walls.piston.end_angle=100"])
    with pytest.raises(CaseError, match="probes\\[2\\].wall: no wall is named 'bed'"):
        load_case("solitary_impact", ["probes.P1.wall=bed"])


def test_fluid_outside_the_walls_is_an_error_unless_clipped():
    with pytest.raises(CaseError, match="lie outside the walls"):
        build_particles(load_case("solitary_impact", ["resolution.dx=0.05", "fluid.water.clip_to_walls=false",
                                                      *COARSE_SENSORS]))


def test_dynamic_pressure_and_runup_probes_on_still_water():
    case = load_case("solitary_impact", ["resolution.dx=0.025", *COARSE_SENSORS])
    ps = build_particles(case)
    probes = ProbeSet(case, ps)
    values = dict(zip(probes.names, probes.sample(ps)))
    assert abs(values["P1"]) < 1e-6 and abs(values["P2"]) < 1e-6  # hydrostatic subtracted
    assert values["runup"] == pytest.approx(0.25)  # the still-water level at the wall
    assert values["Set1"] == pytest.approx(0.0, abs=1e-12)
    top = int(np.argmax(np.where(ps.x[:ps.n_fluid, 0] > 9.95, ps.x[:ps.n_fluid, 1], -1)))
    ps.x[top, 1] += 0.1  # a particle climbing the wall
    assert dict(zip(probes.names, probes.sample(ps)))["runup"] == pytest.approx(0.35)


def test_a_short_tank_makes_the_solitary_wave_and_snapshots_at_listed_times(tmp_path):
    """A 4 m tank at d/dx = 10: the piston makes its stroke, the wave reaches the 2 m gauge
    close to the theory's time and height, and a snapshot is written at the listed time. (At 3.2 s
    the wave's front is just reaching the end wall: a 6 m tank gave the same crest time at the gauge
    and a crest 0.06% lower, for 1.5 times the particles.)"""
    case = load_case("solitary_wave", [
        "resolution.dx=0.025", "time.t_end=3.2", "walls.tank.points=[[-0.1, 0.0], [4.0, 0.0], [4.0, 0.6]]",
        "fluid.water.max=[4.0, 0.25]", "output.snapshot_interval=0", "output.snapshot_times=[2.5]",
        "probes.G5.x=3.0", "probes.G10.x=3.9", "probes.G15.x=3.9", "probes.G20.x=3.9", "probes.G25.x=3.9",
        "output.checkpoint_interval=0"])
    run_case(case, tmp_path, progress=False)
    from isph.runtime.io import read_probes, read_pvd

    names, data = read_probes(tmp_path)
    t, g2 = data[:, 0], data[:, names.index("G2")]
    h, tc = crest(t, g2)
    t_theory = LAW.t0 + (2.0 - LAW.displacement(LAW.t0)) / LAW.celerity
    assert h == pytest.approx(0.05, rel=0.15)
    assert tc == pytest.approx(t_theory, abs=0.15)
    times = [f[0] for f in read_pvd(tmp_path)]
    assert any(abs(s - 2.5) < 1.5e-3 for s in times) and len(times) == 3  # start, 2.5 s, end
    import meshio

    mesh = meshio.read(read_pvd(tmp_path)[-1][1])
    piston = (mesh.point_data["kind"] == 1) & (mesh.points[:, 0] < 0.6) & (mesh.points[:, 1] > 0.05)
    assert mesh.points[piston, 0].max() == pytest.approx(LAW.displacement(3.2) - 0.0125, abs=1e-9)
