"""Moving walls: rigid translation by a motion law, the wall acceleration in the Neumann
condition (16), and the impulsive piston pressure against the potential-flow solution."""

import math

import numpy as np
import pytest

from isph.runtime.moving_walls import WallMotion, _MovingWall
from isph.setup.cases import load_case
from isph.setup.config import case_from_dict
from isph.setup.initial_state import build_particles
from isph.solver.stepping import Model, StageTimer, step

DEPTH = 0.25
DX = 0.0125


class ConstantAcceleration:
    """xi = a t^2 / 2 from rest at t = 0 (a test law: an impulsive start)."""

    def __init__(self, a):
        self.a = a

    def displacement(self, t):
        return 0.5 * self.a * max(t, 0.0) ** 2

    def velocity(self, t):
        return self.a * max(t, 0.0)

    def acceleration(self, t):
        return self.a if t >= 0 else 0.0


def _piston_tank(a):
    case = case_from_dict({
        "name": "piston", "resolution": {"dx": DX}, "time": {"t_end": 1.0, "dt": 1e-3},
        "solver": {"shifting": {"enabled": False}},
        "walls": [{"name": "tank", "points": [[-0.1, 0.0], [1.0, 0.0], [1.0, 0.4]]},
                  {"name": "piston", "points": [[0.0, 0.0], [0.0, 0.4]], "fluid_side": "right",
                   "motion": {"law": "sinusoid", "amplitude": 0.0, "period": 1.0}}],
        "fluid": [{"name": "water", "min": [0.0, 0.0], "max": [1.0, DEPTH]}]})
    ps = build_particles(case)
    motion = WallMotion(case, ps)
    w = motion.walls[0]
    motion.walls[0] = _MovingWall(w.name, ConstantAcceleration(a), w.direction, w.start, w.members, w.x0)
    return case, ps, motion


def impulsive_piston_pressure(y, a, d, rho=1000.0, terms=400):
    """Dynamic pressure on a piston that starts with acceleration a in still water of depth d
    (potential flow, linear, p = 0 on the surface): p = sum_n 2 rho a (-1)^n / (d k_n^2) cos(k_n y),
    k_n = (2n + 1) pi / (2 d); at the bed 8 G rho a d / pi^2 = 0.7425 rho a d (G: Catalan)."""
    n = np.arange(terms)
    k = (2 * n + 1) * math.pi / (2 * d)
    return (2 * rho * a * (-1.0) ** n / (d * k * k) * np.cos(np.outer(y, k))).sum(axis=1)


def test_the_piston_moves_rigidly_with_its_wall_and_dummy_particles():
    case, ps, motion = _piston_tank(2.0)
    nf = ps.n_fluid
    idx = motion.walls[0].members + nf
    x0 = ps.x[idx].copy()
    fixed = np.setdiff1d(np.arange(nf, ps.n), idx)
    fixed_x = ps.x[fixed].copy()
    motion.before_step(ps, 0.1, 0.01)
    np.testing.assert_allclose(ps.x[idx] - x0, [[0.5 * 2.0 * 0.11 ** 2, 0.0]] * len(idx), atol=1e-15)
    np.testing.assert_allclose(ps.u[idx, 0], 0.2)
    np.testing.assert_allclose(ps.a_wall[idx, 0], 2.0)
    motion.after_step(ps, 0.11)
    np.testing.assert_allclose(ps.u[idx, 0], 0.22)
    np.testing.assert_array_equal(ps.x[fixed], fixed_x)
    assert len(idx) > 4 * 0.4 / DX * 0.9  # wall and dummies: about 4 layers of 0.4 m


def test_impulsive_piston_pressure_matches_the_potential_flow_solution():
    """One step from rest with the piston accelerating at a: the wall term -rho0 n . a_w of
    eq. (16) makes the dynamic pressure on the piston that of the potential-flow solution."""
    a = 2.0
    case, ps, motion = _piston_tank(a)
    model = Model.from_case(case)
    dt = 1e-3
    motion.before_step(ps, 0.0, dt)
    step(ps, model, dt, StageTimer())
    nf = ps.n_fluid
    wall = np.flatnonzero(ps.wall_id[ps.wall] == 1) + nf
    y = ps.x[wall, 1]
    wet = y < 0.8 * DEPTH
    g = 9.81
    # wall particles sit dx/2 behind the face: carry p to the face line (no change along x
    # for the hydrostatic part; the dynamic part changes by rho a dx/2)
    dynamic = ps.p[wall] - 1000.0 * g * (DEPTH - y) - 1000.0 * a * 0.5 * DX
    exact = impulsive_piston_pressure(y, a, DEPTH)
    assert exact[y < DX][0] == pytest.approx(0.7425 * 1000 * a * DEPTH, rel=0.01)
    err = np.abs(dynamic[wet] - exact[wet]).max() / (1000 * a * DEPTH)
    assert err < 0.05, err  # 3.5 % measured; 34 % with the piston lattice overlapping the bed
    # without the wall acceleration in (16) the dynamic pressure is missing
    case2, ps2, motion2 = _piston_tank(a)
    motion2.before_step(ps2, 0.0, dt)
    ps2.a_wall[:] = 0.0
    step(ps2, Model.from_case(case2), dt, StageTimer())
    dynamic2 = ps2.p[wall] - 1000.0 * g * (DEPTH - y)
    assert np.abs(dynamic2[wet]).max() < 0.5 * np.abs(exact[wet]).max()


def test_the_solitary_wave_case_builds_with_a_goring_piston():
    case = load_case("solitary_wave", ["resolution.dx=0.05"])
    ps = build_particles(case)
    motion = WallMotion(case, ps)
    assert [w.name for w in motion.walls] == ["piston"]
    law = motion.walls[0].law
    assert law.stroke == pytest.approx(0.258, abs=5e-4)
    # piston dummies belong to piston wall particles, not to the bed it slides over
    d = ps.dummy
    assert (ps.wall_id[ps.owner[d]] == ps.wall_id[d]).all()


def _paddle_case(**output):
    return load_case("solitary_wave", [
        "resolution.dx=0.05", "time.t_end=0.4", "walls.tank.points=[[-0.2, 0.0], [2.0, 0.0], [2.0, 0.6]]",
        "fluid.water.max=[2.0, 0.25]", "walls.piston.motion.law=sinusoid", "walls.piston.motion.amplitude=0.03",
        "walls.piston.motion.period=0.4", "output.snapshot_interval=0.1", "output.snapshot_times=[]",
        "probes.G2.x=1.0", "probes.G5.x=1.5", "probes.G10.x=1.9", "probes.G15.x=1.9", "probes.G20.x=1.9",
        "probes.G25.x=1.9", "output.checkpoint_interval=0",
        *[f"output.{k}={v}" for k, v in output.items()]])


def test_a_run_with_a_moving_wall_resumes_bitwise_from_its_checkpoint(tmp_path):
    from isph.runtime.simulation import run_case

    ref = tmp_path / "ref"
    run_case(_paddle_case(), ref, progress=False)
    out = tmp_path / "stopped"

    def stop_at_step_250(state):
        if state.n == 250:
            raise RuntimeError("stopped by the test")

    with pytest.raises(RuntimeError, match="stopped by the test"):
        run_case(_paddle_case(checkpoint_steps=100), out, progress=False, observer=stop_at_step_250)
    assert (out / "checkpoint.npz").exists()  # written at step 200
    run_case(_paddle_case(checkpoint_steps=100), out, progress=False, resume=True)
    assert (out / "probes.csv").read_text() == (ref / "probes.csv").read_text()
    import meshio

    a = meshio.read(sorted((ref / "snapshots").glob("*.vtu"))[-1])
    b = meshio.read(sorted((out / "snapshots").glob("*.vtu"))[-1])
    assert np.array_equal(a.points, b.points) and np.array_equal(a.point_data["p"], b.point_data["p"])
    # the paddle is where the law puts it
    piston = (a.point_data["kind"] == 1) & (a.points[:, 0] < 0.2) & (a.points[:, 1] > 0.05)
    xi = 0.03 * math.sin(2 * math.pi * 0.4 / 0.4)
    assert a.points[piston, 0].max() == pytest.approx(xi - 0.025, abs=1e-12)
