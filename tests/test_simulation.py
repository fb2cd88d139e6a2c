"""The Simulation object (isph.runtime.simulation): a loop of sim.step() written by a user is the run
`isph run` makes (moving walls, probes, snapshots, summary, bit for bit); callbacks are called in order
with the particle set and the step's report; a callback that raises stops the run with a clear error
and leaves a directory that resumes to the uninterrupted results."""

import json

import meshio
import numpy as np
import pytest

import isph
from isph.cli import main as isph_main
from isph.runtime import checkpoint, simulation
from isph.runtime.callbacks import Callback, CallbackError
from isph.runtime.io import read_probes
from isph.runtime.rundir import RunDirectory
from isph.runtime.simulation import Simulation, SimulationError, run_case
from isph.setup.cases import load_case
from isph.solver.stepping import StepReport
from isph.sph.particles import ParticleSet

#: the solitary-wave flume cut to 2 m, its piston oscillating (60 steps): a case with a moving wall
PADDLE = ["resolution.dx=0.05", "time.t_end=0.06", "walls.piston.motion.law=sinusoid",
          "walls.piston.motion.amplitude=0.03", "walls.piston.motion.period=0.2",
          "walls.tank.points=[[-0.2, 0.0], [2.0, 0.0], [2.0, 0.6]]",
          "fluid.water.max=[2.0, 0.25]", "output.snapshot_times=[0.03]", "output.snapshot_interval=0.02",
          "probes.G2.x=1.0", "probes.G5.x=1.5", "probes.G10.x=1.9", "probes.G15.x=1.9", "probes.G20.x=1.9",
          "probes.G25.x=1.9", "output.checkpoint_interval=0"]
TINY = ["resolution.dx=0.05", "time.t_end=0.03", "output.checkpoint_steps=5", "output.checkpoint_interval=0"]
TIMINGS = ("wall_seconds", "particle_steps_per_second", "stage_seconds", "wall_seconds_per_simulated_second")


def _paddle():
    return load_case("solitary_wave", PADDLE)


def _results(run_dir):
    """What a run computed: probes.csv, snapshots.pvd, the summary without timings, every frame's arrays."""
    summary = json.loads((run_dir / "summary.json").read_text())
    for key in TIMINGS:
        summary.pop(key)
    frames = [meshio.read(f) for f in sorted((run_dir / "snapshots").glob("*.vtu"))]
    arrays = [{"points": m.points, **m.point_data} for m in frames]
    return (run_dir / "probes.csv").read_text(), (run_dir / "snapshots.pvd").read_text(), summary, arrays


def _assert_same(a, b):
    assert a[0] == b[0] and a[1] == b[1] and a[2] == b[2]
    assert len(a[3]) == len(b[3]) > 1
    for fa, fb in zip(a[3], b[3]):
        assert fa.keys() == fb.keys() and all(np.array_equal(fa[k], fb[k]) for k in fa)


@pytest.fixture(scope="module")
def paddle_cli(tmp_path_factory):
    """The paddle case run by `isph run` (in-process)."""
    out = tmp_path_factory.mktemp("cli") / "run"
    argv = ["run", "solitary_wave", "--out", str(out), "--quiet"] + sum((["--set", s] for s in PADDLE), [])
    assert isph_main(argv) == 0
    return out


def test_a_loop_of_steps_is_the_run_isph_run_makes_with_a_moving_wall(tmp_path, paddle_cli):
    with Simulation(_paddle(), tmp_path / "loop") as sim:
        assert sim.motion  # the piston moves
        reports, planned = [], []
        while not sim.done:
            planned.append(sim.time_step()[0])
            reports.append(sim.step())
            assert sim.dt == planned[-1]  # the time-step control's step is the one taken
    assert sim.status == "completed" and sim.t == pytest.approx(0.06, abs=1e-15) and len(reports) == sim.n > 20
    assert all(isinstance(r, StepReport) for r in reports)
    assert sim.summary == json.loads((tmp_path / "loop" / "summary.json").read_text())
    reference = _results(paddle_cli)
    _assert_same(_results(tmp_path / "loop"), reference)
    assert len(reference[3]) == 5  # t = 0, 0.02, 0.03 (snapshot_times), 0.04, 0.06
    assert Simulation(_paddle(), tmp_path / "run").run()["steps"] == sim.n
    _assert_same(_results(tmp_path / "run"), reference)
    # the piston is where its law puts it at t_end (x0 + xi(t) e): the loop moved the wall
    wall = sim.motion.walls[0]
    moved = sim.particles.x[sim.particles.n_fluid + wall.members]
    xi = wall.displacement(sim.t)
    assert xi > 0.02 and np.array_equal(moved, wall.x0 + xi * wall.direction)


def test_a_simulation_without_a_directory_keeps_its_probe_rows_and_ends_with_the_same_particles(paddle_cli):
    sim = Simulation(_paddle())
    while not sim.done:
        sim.step()
    header, data = read_probes(paddle_cli)
    rows = np.array(sim.probe_rows)
    assert header == ["t", *sim.probes.names] and rows.shape == data.shape
    assert np.array_equal(np.array([[float(f"{v:.9g}") for v in row] for row in rows]), data, equal_nan=True)
    last = meshio.read(sorted((paddle_cli / "snapshots").glob("*.vtu"))[-1])
    assert np.array_equal(last.points[:, :2], sim.particles.x) and np.array_equal(last.point_data["p"], sim.particles.p)
    assert sim.summary["steps"] == json.loads((paddle_cli / "summary.json").read_text())["steps"]


class Recorder(Callback):
    def __init__(self, log, tag):
        self.log, self.tag = log, tag

    def on_start(self, sim):
        self.log.append((self.tag, "on_start", sim.n, sim.t))

    def after_step(self, sim, report):
        assert isinstance(sim.particles, ParticleSet) and isinstance(report, StepReport)
        assert sim.particles.n_fluid > 0 and report.ppe_iterations > 0
        self.log.append((self.tag, "after_step", sim.n, sim.t))

    def on_end(self, sim):
        self.log.append((self.tag, "on_end", sim.n, sim.status))


def test_callbacks_are_called_in_order_once_per_step_with_the_particles_and_the_report(tmp_path):
    log, seen = [], []

    def plain(sim, report):  # a function is an after_step callback
        seen.append((sim.n, report.max_speed, sim.particles.u[:sim.particles.n_fluid].max()))

    class EndOnly:  # an object with some of the hooks only
        def on_end(self, sim):
            log.append(("e", "on_end", sim.n, sim.status))

    sim = Simulation(load_case("still_tank", TINY), tmp_path / "r", callbacks=[Recorder(log, "a")])
    sim.add_callback(plain)
    sim.add_callback(Recorder(log, "b"))
    sim.add_callback(EndOnly())
    summary = sim.run()
    n = summary["steps"]
    assert n == 30 and len(seen) == n and [s[0] for s in seen] == list(range(1, n + 1))
    assert log[:2] == [("a", "on_start", 0, 0.0), ("b", "on_start", 0, 0.0)]
    assert log[-3:] == [(tag, "on_end", n, "completed") for tag in "abe"]
    steps = log[2:-3]
    assert [e[:3] for e in steps] == [(tag, "after_step", k) for k in range(1, n + 1) for tag in "ab"]
    assert steps[-1][3] == sim.t == summary["t_end"]
    with pytest.raises(RuntimeError, match="has ended"):
        sim.step()
    with pytest.raises(TypeError, match="is not a callback"):
        Simulation(load_case("still_tank", TINY)).add_callback(42)
    with pytest.raises(TypeError, match="is not a callback"):  # refused before the directory is taken
        Simulation(load_case("still_tank", TINY), tmp_path / "bad", callbacks=[42])
    assert not (tmp_path / "bad").exists()
    with pytest.raises(RuntimeError, match="before the first step"):
        sim.add_callback(plain)


def test_a_callback_that_raises_stops_the_run_and_the_directory_resumes_to_the_same_results(tmp_path):
    case = load_case("still_tank", TINY)
    reference = tmp_path / "ref"
    run_case(case, reference, progress=False)
    out, log = tmp_path / "run", []

    def fails_at_step_12(sim, report):
        if sim.n == 12:
            raise ValueError("my probe broke")

    with pytest.raises(CallbackError) as err:
        Simulation(case, out, callbacks=[Recorder(log, "r"), fails_at_step_12]).run()
    text = str(err.value)
    assert text.startswith("callback fails_at_step_12 raised ValueError: my probe broke (after_step, step 12, "
                           "t = 0.012")
    assert "last checkpoint (t = 0.01 s) is kept" in text and f"isph run --resume {out}" in text
    assert isinstance(err.value.__cause__, ValueError)
    assert log[-1] == ("r", "on_end", 12, "error")  # the other callbacks were told the run ended
    with RunDirectory(out) as rd:  # the lock is released; the directory holds an interrupted run
        assert rd.status() == "interrupted"
    _, state, _ = checkpoint.load(out / checkpoint.FILE_NAME, (out / "case.toml").read_text())
    assert state.n == 10  # the step a callback rejected is not checkpointed (the callbacks run first)
    assert len((out / "probes.csv").read_text().splitlines()) == 1 + 13  # t = 0 and steps 1-12, all complete
    Simulation(case, out, resume=True).run()
    _assert_same(_results(out), _results(reference))


def test_leaving_a_loop_early_writes_a_checkpoint_the_run_resumes_from_bitwise(tmp_path):
    case = load_case("still_tank", TINY + ["output.checkpoint_steps=0"])
    reference = tmp_path / "ref"
    Simulation(case, reference).run()
    with Simulation(case, tmp_path / "run") as sim:
        for _ in range(7):
            sim.step()
    assert sim.status == "stopped" and not (tmp_path / "run" / "summary.json").exists()
    with pytest.raises(isph.RunDirectoryError, match="interrupted run"):
        Simulation(case, tmp_path / "run")  # a stopped run is kept: resume it or --overwrite
    resumed = Simulation(case, tmp_path / "run", resume=True)
    assert resumed.resumed and resumed.n == 7
    resumed.run()
    _assert_same(_results(tmp_path / "run"), _results(reference))


def test_a_failed_check_in_a_loop_ends_the_run_with_the_last_good_state(tmp_path, monkeypatch):
    real_step, calls = simulation.step, {"n": 0}

    def poisoned(ps, model, dt, timer, tau=None):
        report = real_step(ps, model, dt, timer, tau)
        calls["n"] += 1
        if calls["n"] == 4:
            ps.u[7] = np.nan
        return report

    monkeypatch.setattr(simulation, "step", poisoned)
    log = []
    sim = Simulation(load_case("still_tank", TINY), callbacks=[Recorder(log, "r")])
    for _ in range(3):
        sim.step()
    with pytest.raises(SimulationError, match="step 4, t = 0.004 s: non-finite values"):
        sim.step()
    assert sim.status == "failed" and sim.done and sim.n == 3 and sim.summary["steps"] == 3
    assert np.isfinite(sim.particles.u).all()  # the last good state
    assert [e[1] for e in log] == ["on_start", "after_step", "after_step", "after_step", "on_end"]


def test_the_public_api_gives_the_simulation_and_its_callbacks():
    assert isph.Simulation is Simulation and isph.Callback is Callback and isph.CallbackError is CallbackError
    assert {"Simulation", "Callback", "CallbackError"} <= set(isph.__all__)


def test_isph_run_takes_callbacks_in_both_forms(tmp_path):
    new, old = [], []
    result = isph.run(load_case("still_tank", TINY), tmp_path / "r", callbacks=[lambda sim, report: new.append(sim.n)],
                      callback=lambda state, particles, report: old.append((state.n, particles.n)))
    n = result.summary["steps"]
    assert new == list(range(1, n + 1)) and [s for s, _ in old] == new and old[0][1] == result.summary["n_particles"]
