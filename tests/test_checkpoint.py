"""Checkpoint and restart: a run killed at any instant (SIGKILL) or stopped (SIGTERM) resumes from
its last checkpoint to bitwise the same results as an uninterrupted run; and a blow-up stops
within a few steps with a message that names the step, the time, the check and the particles."""

import json
import os
import random
import signal
import subprocess
import sys
import time

import meshio
import numpy as np
import pytest

from isph.runtime import checkpoint
from isph.runtime.checkpoint import CheckpointError, RunState
from isph.setup.cases import load_case
from isph.setup.config import dump_case
from isph.setup.initial_state import build_particles

# a coarse dam break: about 300 steps, a few seconds; a checkpoint every 7 steps
CASE = ["dam_break", "--set", "resolution.dx=0.05", "--set", "time.t_end=0.3", "--set",
        "output.checkpoint_steps=7", "--set", "output.snapshot_interval=0.05", "--quiet"]
TIMING_KEYS = ("wall_seconds", "particle_steps_per_second", "stage_seconds", "wall_seconds_per_simulated_second")


def _argv(*args):
    """`isph ARGS` as a process of its own (for the tests that kill or stop it)."""
    return [sys.executable, "-m", "isph.cli", *args]


def _results(run_dir):
    """Everything a run computed (not its timings)."""
    summary = json.loads((run_dir / "summary.json").read_text())
    for key in TIMING_KEYS:
        summary.pop(key)
    frames = sorted((run_dir / "snapshots").glob("*.vtu"))
    arrays = [{k: v.copy() for k, v in meshio.read(f).point_data.items()} for f in frames]
    return (run_dir / "probes.csv").read_text(), (run_dir / "snapshots.pvd").read_text(), summary, arrays


def _assert_identical(a, b):
    assert a[0] == b[0], "probe series differ"
    assert a[1] == b[1], "snapshot series differ"
    assert a[2] == b[2], "summaries differ"
    assert len(a[3]) == len(b[3])
    for fa, fb in zip(a[3], b[3]):
        for key in fa:
            assert np.array_equal(fa[key], fb[key]), key


@pytest.fixture(scope="module")
def reference(tmp_path_factory, isph_main):
    out = tmp_path_factory.mktemp("uninterrupted")
    assert isph_main("run", *CASE[:1], "--out", out, *CASE[1:]) == 0
    assert not (out / "checkpoint.npz").exists()  # a finished run removes its checkpoint
    return _results(out)


def test_checkpoint_round_trip_keeps_every_array_and_the_solver_state(tmp_path):
    import scipy.sparse as sp

    case = load_case("still_tank", ["resolution.dx=0.05"])
    ps = build_particles(case)
    ps.u[:] = np.random.default_rng(1).normal(size=ps.u.shape)
    A = sp.random(50, 50, density=0.1, format="csr", random_state=2)
    state = RunState(t=0.125, n=17, speed=1.5, probe_rows=18, snapshots=[(0.0, "snapshots/frame_00000.vtu")],
                     iterations_sum=7, iterations_max=4, solves_sum=3, dt_min=1e-3, dt_max=2e-3)
    path = tmp_path / "checkpoint.npz"
    checkpoint.save(path, dump_case(case), ps, state, {"matrix": A, "age": 3, "iterations": 7})
    ps2, state2, solver = checkpoint.load(path, dump_case(case))
    for name in ("x", "u", "p", "kind", "owner", "normal", "grad_p", "free_surface"):
        assert np.array_equal(getattr(ps, name), getattr(ps2, name)), name
    assert (ps2.n_fluid, ps2.n_wall) == (ps.n_fluid, ps.n_wall)
    assert state2 == state
    assert solver["age"] == 3 and solver["iterations"] == 7 and (solver["matrix"] != A).nnz == 0
    with pytest.raises(CheckpointError, match="different case"):
        checkpoint.load(path, dump_case(load_case("still_tank", ["resolution.dx=0.04"])))


def test_resume_after_sigkill_at_random_moments_gives_identical_results(reference, tmp_path):
    """At least 20 SIGKILLs at random instants (before the first checkpoint, during a step, while a
    checkpoint is written); after each the run is resumed; every completed chain equals the
    uninterrupted run bit for bit."""
    rng = random.Random(20261213)
    kills, chains = 0, 0
    while kills < 20:
        out = tmp_path / f"chain{chains}"
        argv = _argv("run", *CASE[:1], "--out", str(out), *CASE[1:])
        for attempt in range(6):  # up to five kills per run, then it may finish (bounded on a slow machine)
            proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
            try:
                proc.wait(timeout=rng.uniform(0.3, 3.0) if attempt < 5 else 600)
            except subprocess.TimeoutExpired:
                proc.send_signal(signal.SIGKILL)
                proc.wait()
                kills += 1
                if (out / "case.toml").exists():  # else killed before the run began: start it again
                    argv = _argv("run", "--resume", str(out), "--quiet")
                continue
            assert proc.returncode == 0, proc.stderr.read().decode()
            break
        _assert_identical(_results(out), reference)
        chains += 1
    assert kills >= 20


def test_sigterm_writes_a_checkpoint_and_resume_finishes_the_same_run(tmp_path, isph_cli):
    # a longer run (1000 steps) so that SIGTERM lands in the loop; no scheduled checkpoint: the only
    # one is written on SIGTERM
    longer = [a if a != "time.t_end=0.3" else "time.t_end=1.0" for a in CASE[1:]]
    ref_dir = tmp_path / "uninterrupted"
    proc = isph_cli("run", CASE[0], "--out", str(ref_dir), *longer)
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "stopped"
    no_schedule = [a if a != "output.checkpoint_steps=7" else "output.checkpoint_steps=0" for a in longer]
    argv = _argv("run", CASE[0], "--out", str(out), *no_schedule)
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:  # the loop is running once 100 probe rows are written
        if (out / "probes.csv").exists() and (out / "probes.csv").read_text().count("\n") > 100:
            break
        time.sleep(0.02)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted by signal SIGTERM" in err and "--resume" in err
    assert (out / "checkpoint.npz").exists() and not (out / "summary.json").exists()
    done = isph_cli("run", "--resume", str(out), "--quiet")
    assert done.returncode == 0, done.stderr
    resumed, reference = _results(out), _results(ref_dir)
    assert resumed[2].pop("case") == reference[2].pop("case")
    _assert_identical(resumed, reference)


def test_resume_of_a_completed_run_says_so(tmp_path, isph_cli):
    proc = isph_cli("run", "still_tank", "--out", str(tmp_path), "--set", "resolution.dx=0.05", "--set",
                    "time.t_end=0.01", "--quiet")
    assert proc.returncode == 0
    again = isph_cli("run", "--resume", str(tmp_path))
    assert again.returncode == 0 and "already completed" in again.stdout


def test_resume_needs_a_run_directory_and_nothing_else(tmp_path, isph_cli):
    proc = isph_cli("run", "--resume", str(tmp_path))
    assert proc.returncode == 2 and "no run to resume" in proc.stderr and proc.stderr.count("\n") == 1
    proc = isph_cli("run", "still_tank", "--resume", str(tmp_path))
    assert proc.returncode == 2 and "takes the case from" in proc.stderr


def test_a_far_too_long_time_step_stops_within_a_few_steps_naming_the_particles(tmp_path, isph_cli):
    proc = isph_cli("run", "dam_break", "--out", str(tmp_path), "--set", "resolution.dx=0.05", "--set",
                    "time.dt=0.05", "--set", "time.cfl=0", "--quiet")
    assert proc.returncode == 1
    message = proc.stderr
    step = int(message.split("step ")[1].split(",")[0])
    assert step <= 5, message
    assert "t = " in message and "Courant number" in message and "particles " in message and " at (" in message
    assert (tmp_path / "failed_state.vtu").exists()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["steps"] == step - 1
    last_good = meshio.read(sorted((tmp_path / "snapshots").glob("*.vtu"))[-1])
    assert np.isfinite(last_good.point_data["p"]).all()


def test_non_finite_values_are_caught_the_step_they_appear(tmp_path, monkeypatch):
    from isph.runtime import simulation

    real_step = simulation.step
    calls = {"n": 0}

    def poisoned(ps, model, dt, timer, tau=None):
        report = real_step(ps, model, dt, timer, tau)
        calls["n"] += 1
        if calls["n"] == 3:
            ps.u[4] = np.nan
        return report

    monkeypatch.setattr(simulation, "step", poisoned)
    case = load_case("still_tank", ["resolution.dx=0.05", "time.t_end=0.01"])
    with pytest.raises(simulation.SimulationError) as err:
        simulation.run_case(case, tmp_path, progress=False)
    text = str(err.value)
    assert text.startswith("step 3, t = 0.003 s: non-finite values") and "particles 4 at (" in text


def test_fluid_that_falls_off_the_bed_is_removed_and_counted(tmp_path, spill_case_file):
    from isph.runtime.simulation import run_case
    from isph.setup.config import load_case_file

    summary = run_case(load_case_file(spill_case_file), tmp_path / "run", progress=False)
    assert summary["status"] == "completed"
    assert summary["n_removed"] > 0
    assert summary["n_fluid"] + summary["n_removed"] == 10 * 10


def test_checkpoint_write_is_atomic(tmp_path, monkeypatch):
    """A write that dies half-way leaves the previous checkpoint intact."""
    case = load_case("still_tank", ["resolution.dx=0.05"])
    ps = build_particles(case)
    path = tmp_path / "checkpoint.npz"
    checkpoint.save(path, dump_case(case), ps, RunState(t=1.0), None)
    real = np.savez

    def dies(fh, **arrays):
        real(fh, **arrays)
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez", dies)
    with pytest.raises(OSError):
        checkpoint.save(path, dump_case(case), ps, RunState(t=2.0), None)
    monkeypatch.undo()
    _, state, _ = checkpoint.load(path, dump_case(case))
    assert state.t == 1.0
    assert os.path.exists(path)


def test_a_pressure_solve_that_does_not_converge_names_the_worst_particles(tmp_path):
    from isph.runtime.simulation import SimulationError, run_case

    case = load_case("dam_break", ["resolution.dx=0.05", "time.t_end=0.01", "solver.ppe.max_iterations=1",
                                   "solver.ppe.rtol=1e-12", "solver.ppe.preconditioner=none"])
    with pytest.raises(SimulationError) as err:
        run_case(case, tmp_path, progress=False)
    text = str(err.value)
    assert text.startswith("step 1, t = 0.001 s: pressure solve: pressure solve did not converge")
    assert "largest residuals named); particles " in text and " at (" in text
    assert json.loads((tmp_path / "summary.json").read_text())["steps"] == 0


def test_a_collapsing_time_step_stops_the_run_naming_the_fastest_particles(tmp_path):
    from isph.runtime.simulation import SimulationError, run_case

    # a tiny Courant number: the CFL step falls below dt_min once the column moves at 0.65 m/s
    case = load_case("dam_break", ["resolution.dx=0.05", "time.t_end=0.5", "time.cfl=0.01", "time.dt_min=1e-3"])
    with pytest.raises(SimulationError) as err:
        run_case(case, tmp_path, progress=False)
    text = str(err.value)
    assert ": time step collapsed: dt = " in text and "< time.dt_min = 0.001 s" in text and "particles " in text


def test_spray_metres_above_the_tank_is_not_a_blow_up_but_fluid_thrown_far_is():
    from isph.runtime.simulation import _Domain

    ps = build_particles(load_case("dam_break", ["resolution.dx=0.05"]))
    domain = _Domain(ps, 0.065)
    spray = np.array([[1.99, 3.51], [2.5, 6.0]])  # a run-up jet's drops (make run met the first)
    assert not domain.far(spray).any()
    assert domain.far(np.array([[1.0, 1e3], [-1e3, 0.5]])).all()
    # per particle, not only 'none' (the fast path)
    assert domain.far(np.array([[1.0, 0.5], [1.0, 1e3], [np.nan, 0.5]])).tolist() == [False, True, False]
    assert domain.removed(np.array([[2.5, -0.2]])).all() and not domain.removed(np.array([[1.0, 0.01]])).any()
