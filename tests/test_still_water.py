"""The projection step keeps still water still and hydrostatic (METHOD.md 5.4; issue: still tank)."""

import numpy as np
import pytest

from isph.config import case_from_dict
from isph.initial_state import build_particles
from isph.pressure import PressureSolveError, PressureSolver
from isph.stepping import Model, StageTimer, step

DEPTH = 0.4
DX = 0.02


def still_tank(**solver):
    return case_from_dict({
        "name": "still", "resolution": {"dx": DX}, "time": {"t_end": 1.0, "dt": 1e-3},
        "walls": [{"name": "tank", "points": [[0, 0.6], [0, 0], [0.6, 0], [0.6, 0.6]]}],
        "fluid": [{"name": "water", "min": [0, 0], "max": [0.6, DEPTH]}], "solver": solver})


def run(case, steps, dt=1e-3):
    ps = build_particles(case)
    model = Model.from_case(case)
    timer = StageTimer()
    for _ in range(steps):
        report = step(ps, model, dt, timer)
    return ps, report


def test_still_tank_pressure_is_hydrostatic_and_the_water_stays_at_rest():
    ps, report = run(still_tank(), 200)
    y = ps.x[:ps.n_fluid, 1]
    p = ps.p[:ps.n_fluid]
    exact = 1000.0 * 9.81 * (DEPTH - y)
    below = y < DEPTH - 2 * DX
    assert np.max(np.abs(p[below] - exact[below]) / exact[below]) < 0.01
    assert report.max_speed < 1e-3 * np.sqrt(9.81 * DEPTH)
    assert report.solve.residual < 1e-7 and report.solve.iterations > 0


def test_no_particle_leaves_the_tank():
    ps, _ = run(still_tank(), 100)
    x = ps.x[:ps.n_fluid]
    assert x[:, 0].min() > 0 and x[:, 0].max() < 0.6 and x[:, 1].min() > 0


def test_amg_krylov_solution_matches_the_direct_solve():
    ps_a, _ = run(still_tank(), 1)
    ps_d, _ = run(still_tank(ppe={"solver": "direct"}), 1)
    np.testing.assert_allclose(ps_a.p, ps_d.p, rtol=1e-6, atol=1e-3)


def test_a_solve_that_cannot_converge_raises_instead_of_returning_a_wrong_field():
    case = still_tank(ppe={"max_iterations": 1, "rtol": 1e-12})
    with pytest.raises(PressureSolveError, match="did not converge"):
        run(case, 1)


def test_the_published_laplacian_leaves_a_surface_layer_error():
    # eq. (15) as published: the truncated support below the surface bends the pressure (METHOD.md 6.5)
    ps, _ = run(still_tank(ppe={"laplacian": "shao_lo"}), 1)
    y = ps.x[:ps.n_fluid, 1]
    row3 = np.abs(y - (DEPTH - 2.5 * DX)) < 1e-3
    exact = 1000.0 * 9.81 * (DEPTH - y[row3])
    assert np.max(np.abs(ps.p[:ps.n_fluid][row3] - exact) / exact) > 0.01


def test_solver_options_are_checked():
    assert PressureSolver(method="gmres").method == "gmres"
