"""Free-surface detection on a flat lattice (docs/method.md §5.4 calibration)."""

import numpy as np
import pytest

from isph.operators import Stencil
from isph.setup.config import case_from_dict
from isph.setup.initial_state import build_particles
from isph.solver.stepping import Model


@pytest.mark.parametrize("detector", ["mpam", "density"])
def test_only_the_top_row_of_still_water_is_flagged(detector):
    case = case_from_dict({
        "name": "s", "resolution": {"dx": 0.02}, "time": {"t_end": 1.0, "dt": 1e-3},
        "walls": [{"name": "tank", "points": [[0, 0.6], [0, 0], [0.6, 0], [0.6, 0.6]]}],
        "fluid": [{"name": "water", "min": [0, 0], "max": [0.6, 0.4]}],
        "solver": {"free_surface": {"detector": detector}}})
    ps = build_particles(case)
    model = Model.from_case(case)
    st = Stencil.build(ps.x, ps.m / 1000.0, model.h)
    report = model.surface.detector.detect(st, ps.n_fluid, model.n0, model.dx)
    y = ps.x[:ps.n_fluid, 1]
    top = np.isclose(y, 0.39)
    assert np.array_equal(report.flags, top)
    np.testing.assert_allclose(report.ratio[top & (ps.x[:ps.n_fluid, 0] > 0.1) & (ps.x[:ps.n_fluid, 0] < 0.5)],
                               0.763, atol=0.01)
