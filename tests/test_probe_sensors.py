"""Pressure sensors as faces along a wall segment (issue 15): the wall-line pressure interpolated
between the segment's own wall particles and averaged over the face; sensors off a wall line,
smaller than dx or running past their segment's end are refused with the case."""

import math

import numpy as np
import pytest

from isph.runtime.probes import ProbeSet
from isph.setup.config import CaseError, case_from_dict
from isph.setup.initial_state import build_particles

DX = 0.01
RHO_G = 1000.0 * 9.81
SLOPE = np.array([1.0, 0.5]) / math.hypot(1.0, 0.5)  # the beach of docs/cases.md, from its toe (1.5, 0)


def _tank(probes, **over):
    d = {"name": "t", "resolution": {"dx": DX}, "time": {"t_end": 1.0, "dt": 1e-3},
         "walls": [{"name": "tank", "points": [[0, 0.8], [0, 0], [1.0, 0], [1.0, 0.8]]}],
         "fluid": [{"name": "water", "min": [0, 0], "max": [1.0, 0.5]}], "probes": probes}
    d.update(over)
    return case_from_dict(d)


def _beach(probes):
    return case_from_dict({
        "name": "beach", "resolution": {"dx": DX}, "time": {"t_end": 1.0, "dt": 1e-3},
        "walls": [{"name": "tank", "points": [[0.0, 0.8], [0.0, 0.0], [1.5, 0.0], [2.5, 0.5], [2.5, 0.8]]}],
        "fluid": [{"name": "water", "shape": "polygon", "points": [[0.0, 0.0], [1.5, 0.0], [2.1, 0.3], [0.0, 0.3]],
                   "clip_to_walls": True}],
        "probes": probes})


def _on_slope(s):
    return [1.5 + s * SLOPE[0], s * SLOPE[1]]


def _read(case):
    ps = build_particles(case)
    probes = ProbeSet(case, ps)
    return ps, probes, dict(zip(probes.names, probes.sample(ps)))


def test_hydrostatic_sensor_faces_read_rho_g_depth_at_their_centre():
    """Still water 0.5 m deep: every face reads rho0 g (0.5 - y_c), also off the lattice (the old disc
    average of the nearest particles read 4757.85 Pa for L12 and R137: 29.4 and 12.8 Pa off) and
    at the tank's corners."""
    sensors = {"L12": ([0.0, 0.012], 0.02), "R137": ([1.0, 0.0137], 0.0274), "L30": ([0.0, 0.3], 0.03),
               "L_corner": ([0.0, 0.015], 0.03), "B_corner": ([0.985, 0.0], 0.03), "B_mid": ([0.5, 0.0], None)}
    probes = [{"name": n, "kind": "pressure", "position": pos} | ({"size": s} if s else {})
              for n, (pos, s) in sensors.items()]
    _, _, values = _read(_tank(probes))
    for name, (pos, _) in sensors.items():
        assert values[name] == pytest.approx(RHO_G * (0.5 - pos[1]), abs=1e-6), name
    assert values["L12"] == pytest.approx(4787.28, abs=1e-6)


def test_a_face_on_a_slope_reads_only_its_segment_not_the_bed_at_the_corner():
    """A face starting at the toe of a 1:2 beach reads rho0 g (0.3 - y_c) (the old disc took in the
    bed's and the corner's particles: 2881.40 Pa for 2877.19); corrupting every wall particle that is
    not the slope's own leaves the reading unchanged."""
    case = _beach([{"name": "toe", "kind": "pressure", "position": _on_slope(0.015), "size": 0.03},
                   {"name": "mid", "kind": "pressure", "position": _on_slope(0.2), "size": 0.04}])
    ps, probes, values = _read(case)
    for name, s in (("toe", 0.015), ("mid", 0.2)):
        assert values[name] == pytest.approx(RHO_G * (0.3 - _on_slope(s)[1]), abs=1e-6), name
    wall = np.arange(ps.n)[ps.wall]
    on_slope = np.abs(ps.normal[wall] @ np.array([-SLOPE[1], SLOPE[0]]) - 1.0) < 1e-9
    ps.p[wall[~on_slope]] = 1.0e6  # the bed, the corner at the toe, the back and end walls
    assert dict(zip(probes.names, probes.sample(ps))) == pytest.approx(values, abs=1e-6)


def test_the_reading_interpolates_between_wall_particles():
    """A face of two spacings centred between two wall particles reads the mean of the linear
    interpolant: exact for a linear profile; one particle's excess counts with the area of its hat
    function on the face, (3/4 x dx/2 + dx/2) / (2 dx) = 7/16 (the old disc: 1/2, the mean of two)."""
    case = _tank([{"name": "P", "kind": "pressure", "position": [0.0, 0.3], "size": 2 * DX}])
    ps, probes, _ = _read(case)
    wall = np.arange(ps.n)[ps.wall]
    left = wall[np.abs(ps.x[wall, 0] + 0.5 * DX) < 1e-9]
    y = ps.x[left, 1]
    ps.p[left] = 1000.0 + 5.0e4 * y  # a linear profile along the wall, not hydrostatic
    assert probes.sample(ps)[0] == pytest.approx(1000.0 + 5.0e4 * 0.3, abs=1e-6)
    ps.p[left[np.argmin(np.abs(y - 0.295))]] += 100.0
    assert probes.sample(ps)[0] == pytest.approx(1000.0 + 5.0e4 * 0.3 + 100.0 * 7.0 / 16.0, abs=1e-6)


def test_a_dry_sensor_reads_zero_on_a_bed_too():
    """A dry wall particle (p = 0) is not carried to the line: a dry bed face reads 0, not -rho0 g dx/2."""
    case = _tank([{"name": "dry", "kind": "pressure", "position": [1.0, 0.7]},
                  {"name": "bed", "kind": "pressure", "position": [0.5, 0.0]}],
                 fluid=[{"name": "w", "min": [0.0, 0.0], "max": [0.2, 0.3]}])
    ps, probes, values = _read(case)
    assert values["dry"] == 0.0
    ps.p[ps.wall] = 0.0
    assert probes.sample(ps) == [0.0, 0.0]


@pytest.mark.parametrize("probe, message", [
    ({"position": [0.01, 0.2]}, r"probes\[0\]\.position: probe 'P' at \(0\.01, 0\.2\) is 0\.01 m from the nearest "
                                r"wall line"),
    ({"position": [0.0, 0.01], "size": 0.03}, r"probes\[0\]\.size: the face of probe 'P' .* runs past the end of the "
                                              r"segment"),
    ({"position": [0.5, 0.3], "wall": "tank"}, r"probes\[0\]\.position: probe 'P' .* from the nearest wall line"),
])
def test_sensors_that_cannot_be_a_wall_face_are_refused(probe, message):
    with pytest.raises(CaseError, match=message) as info:
        _tank([{"name": "P", "kind": "pressure"} | probe])
    assert len(info.value.problems) == 1 and "\n" not in info.value.problems[0]


def test_a_face_shorter_than_dx_reads_the_interpolated_line_pressure():
    """The 8.4 mm sensors of the converged Zhou references at dx = 10 mm: a face between two wall
    particles, off the lattice, reads the hydrostatic pressure at its centre."""
    _, _, values = _read(_tank([{"name": "P", "kind": "pressure", "position": [0.0, 0.006], "size": 0.0084},
                                {"name": "Q", "kind": "pressure", "position": [0.0, 0.2137], "size": 0.001}]))
    assert values["P"] == pytest.approx(RHO_G * (0.5 - 0.006), abs=1e-6)
    assert values["Q"] == pytest.approx(RHO_G * (0.5 - 0.2137), abs=1e-6)


def test_a_sensor_half_a_spacing_off_its_line_is_accepted_and_reads_the_line():
    _, _, values = _read(_tank([{"name": "P", "kind": "pressure", "position": [0.005, 0.3], "size": 0.02}]))
    assert values["P"] == pytest.approx(RHO_G * 0.2, abs=1e-6)


def test_a_sensor_on_a_piston_reads_its_face_and_moves_with_it():
    """solitary_wave's paddle sensor, the lower 0.25 m of the piston (under 0.25 m of water): the mean
    hydrostatic pressure rho0 g 0.125 m (to 2 Pa: the face ends at the surface, where the line
    profile is interpolated to the dry particle above), the same after the piston has moved."""
    from isph.setup.cases import load_case

    case = load_case("solitary_wave", ["resolution.dx=0.025"])
    ps, probes, values = _read(case)
    assert values["paddle"] == pytest.approx(RHO_G * 0.125, abs=2.0)
    piston = np.arange(ps.n)[ps.wall][ps.wall_id[ps.wall] == 1]
    ps.x[piston, 0] += 0.1
    assert dict(zip(probes.names, probes.sample(ps)))["paddle"] == values["paddle"]


def test_sensors_on_a_sloping_end_wall_read_no_dynamic_pressure_in_still_water():
    """solitary_impact with the 120-degree end wall, still water: the dynamic pressures P1 and P2 are 0
    (the old disc average of the nearest particles read 5.28 and -33.20 Pa)."""
    from isph.setup.cases import load_case

    _, _, values = _read(load_case("solitary_impact", ["walls.tank.end_angle=120"]))
    assert values["P1"] == pytest.approx(0.0, abs=1e-6) and values["P2"] == pytest.approx(0.0, abs=1e-6)
