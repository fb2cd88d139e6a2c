"""Wave gauges read the water column standing on the bed (issue 15): spray and airborne drops
above a gap of more than 2 dx do not count; ``reading = "highest"`` keeps the old reading."""

import math

import numpy as np
import pytest

from isph.runtime.probes import ProbeSet, bed_level, connected_top
from isph.setup.config import CaseError, case_from_dict
from isph.setup.initial_state import build_particles

DX = 0.01


def _tank(probes, fluid=None):
    return case_from_dict({
        "name": "t", "resolution": {"dx": DX}, "time": {"t_end": 1.0, "dt": 1e-3},
        "walls": [{"name": "tank", "points": [[0, 0.8], [0, 0], [1.0, 0], [1.0, 0.8]]}],
        "fluid": fluid or [{"name": "water", "min": [0, 0], "max": [1.0, 0.5]}], "probes": probes})


def _gauges(**extra):
    return [{"name": "G", "kind": "wave_gauge", "x": 0.5} | extra,
            {"name": "G_old", "kind": "wave_gauge", "x": 0.5, "reading": "highest"} | extra]


def _values(probes, ps):
    return dict(zip(probes.names, probes.sample(ps)))


def test_a_drop_hovering_over_the_column_is_not_the_surface():
    """0.5 m of still water; a drop 0.2 m above it at the gauge: the gauge reads the column top
    0.5 m (the old reading, kept as "highest", 0.705 m); spray of several drops 0.3 dx apart, 3 dx
    above the surface, neither."""
    case = _tank(_gauges())
    ps = build_particles(case)
    probes = ProbeSet(case, ps)
    assert _values(probes, ps) == pytest.approx({"G": 0.5, "G_old": 0.5})
    ps.x[0] = [0.5, 0.7]  # a corner particle of the bottom row, now airborne above the gauge
    assert _values(probes, ps) == pytest.approx({"G": 0.5, "G_old": 0.705})
    ps.x[1:4] = [[0.501, 0.53], [0.502, 0.533], [0.499, 0.536]]  # spray just over a gap of 2.5 dx
    assert _values(probes, ps) == pytest.approx({"G": 0.5, "G_old": 0.705})


def test_a_crest_rising_in_steps_below_the_gap_still_counts():
    case = _tank(_gauges())
    ps = build_particles(case)
    probes = ProbeSet(case, ps)
    ps.x[0:3] = [[0.5, 0.51], [0.5, 0.525], [0.5, 0.54]]  # each within 2 dx of the one below
    assert _values(probes, ps) == pytest.approx({"G": 0.545, "G_old": 0.545})


def test_a_dry_bed_under_spray_reads_nan_and_the_bed_of_a_slope_is_found():
    """A gauge over the dry part of a dam break sees a drop 0.3 m up: no column (NaN), "highest"
    reads the drop. Over a 1:2 beach the column stands on the slope (the bed at the gauge, 0.25 m)."""
    case = _tank(_gauges(x=0.8), fluid=[{"name": "col", "min": [0.0, 0.0], "max": [0.3, 0.6]}])
    ps = build_particles(case)
    probes = ProbeSet(case, ps)
    assert math.isnan(_values(probes, ps)["G"]) and math.isnan(_values(probes, ps)["G_old"])
    ps.x[0] = [0.8, 0.3]
    values = _values(probes, ps)
    assert math.isnan(values["G"]) and values["G_old"] == pytest.approx(0.305)
    beach = [[0.0, 0.8], [0.0, 0.0], [1.5, 0.0], [2.5, 0.5], [2.5, 0.8]]
    assert bed_level([np.array(beach)], ["left"], 2.0) == pytest.approx(0.25)
    assert bed_level([np.array(beach)], ["left"], 0.0) == pytest.approx(0.0)  # the back wall's foot
    assert bed_level([np.array(beach)], ["left"], 3.0) is None


def test_connected_top_walks_up_from_the_bed():
    y = np.array([0.005, 0.015, 0.025, 0.2, 0.21])
    assert connected_top(y, 0.0, 2 * DX) == pytest.approx(0.025)
    assert connected_top(y, None, 2 * DX) == pytest.approx(0.025)
    assert math.isnan(connected_top(y + 0.1, 0.0, 2 * DX))
    assert connected_top(y + 0.1, None, 2 * DX) == pytest.approx(0.125)  # no bed: from the lowest


def test_column_height_reads_the_connected_column_too_and_readings_are_checked():
    case = _tank([{"name": "C", "kind": "column_height", "x": 0.0}],
                 fluid=[{"name": "col", "min": [0.0, 0.0], "max": [0.3, 0.6]}])
    ps = build_particles(case)
    probes = ProbeSet(case, ps)
    ps.x[ps.n_fluid - 1] = [0.004, 0.75]  # a drop over the back-wall column
    assert probes.sample(ps) == pytest.approx([0.6])
    with pytest.raises(CaseError, match=r"probes\[0\]\.reading: 'top' is not one of connected, highest"):
        _tank([{"name": "G", "kind": "wave_gauge", "x": 0.5, "reading": "top"}])
