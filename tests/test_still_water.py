"""The projection step keeps still water still and hydrostatic (docs/method.md §6.2-6.4; issue: still tank)."""

import numpy as np
import pytest

from isph.setup.config import case_from_dict
from isph.setup.initial_state import build_particles
from isph.solver.pressure import PressureSolveError
from isph.solver.stepping import Model, StageTimer, step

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
    # eq. (15) as published: the truncated support below the surface bends the pressure (docs/method.md §3.5)
    ps, _ = run(still_tank(ppe={"laplacian": "shao_lo"}), 1)
    y = ps.x[:ps.n_fluid, 1]
    row3 = np.abs(y - (DEPTH - 2.5 * DX)) < 1e-3
    exact = 1000.0 * 9.81 * (DEPTH - y[row3])
    assert np.max(np.abs(ps.p[:ps.n_fluid][row3] - exact) / exact) > 0.01


@pytest.mark.parametrize("ppe", [
    {"solver": "gmres", "backend": "scipy"},
    {"backend": "scipy", "amg": "smoothed_aggregation"},
    {"backend": "scipy", "amg": "ruge_stuben"},
    {"backend": "compiled", "amg": "smoothed_aggregation"},
    {"backend": "compiled", "amg": "ruge_stuben"},
    {"backend": "compiled", "amg": "ruge_stuben", "smoothing_sweeps": 2},
], ids=lambda d: "-".join(str(v) for v in d.values()))
def test_every_linear_solver_gives_the_direct_solution(ppe):
    ps_d, _ = run(still_tank(ppe={"solver": "direct"}), 1)
    ps_g, report = run(still_tank(ppe=ppe), 1)
    np.testing.assert_allclose(ps_g.p, ps_d.p, rtol=1e-6, atol=1e-3)
    assert report.solve.iterations > 0


def sliding_layer(mode):
    return case_from_dict({
        "name": "slide", "resolution": {"dx": DX}, "time": {"t_end": 1.0, "dt": 2e-4},
        "walls": [{"name": "floor", "points": [[-0.5, 0.6], [-0.5, 0], [3.0, 0], [3.0, 0.6]]}],
        "fluid": [{"name": "layer", "min": [0, 0], "max": [1.0, 0.2], "velocity": [2.0, 0.0]}],
        # shifting off: this isolates the divergence rule (with shifting the ratio is 0.969)
        "solver": {"walls": {"divergence_velocity": mode}, "shifting": {"enabled": False}}})


def _bed_pressure_ratio(mode):
    """Bed pressure under the middle of a layer sliding at 2 m/s, over the same layer at rest."""
    out = []
    for case in (sliding_layer(mode), case_from_dict({**_as_dict(sliding_layer(mode)), "fluid": [
            {"name": "layer", "min": [0, 0], "max": [1.0, 0.2]}]})):
        ps, _ = run(case, 100, dt=2e-4)
        x = ps.x[:ps.n_fluid]
        centre = x[:, 0].mean()
        bed = (np.abs(x[:, 0] - centre) < 0.011) & (x[:, 1] < DX)
        out.append(ps.p[:ps.n_fluid][bed].mean())
    return out[0] / out[1]


def _as_dict(case):
    from isph.setup.config import case_to_dict

    return case_to_dict(case)


def test_fluid_sliding_over_a_bed_keeps_its_pressure_with_free_slip_divergence():
    assert _bed_pressure_ratio("free_slip") == pytest.approx(1.0, abs=0.03)


def test_wall_velocity_rule_in_the_divergence_inflates_the_bed_pressure_of_a_sliding_layer():
    # docs/method.md §6.4, rule 1 alone: the tangential velocity jump over the wall lattice is a PPE source
    assert _bed_pressure_ratio("wall") > 1.5


def test_reusing_the_amg_hierarchy_gives_the_same_pressure():
    fresh, _ = run(still_tank(ppe={"amg_reuse": 0}), 20)
    kept, _ = run(still_tank(ppe={"amg_reuse": 10}), 20)
    np.testing.assert_allclose(kept.p, fresh.p, rtol=1e-6, atol=1e-2)
