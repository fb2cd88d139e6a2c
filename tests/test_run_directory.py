"""The run directory cannot be clobbered: one run at a time (a lock), a finished or interrupted run
is replaced only on request and then only the files it wrote are deleted, damaged checkpoints and
full disks end in one-line messages, and a resume notices changed inputs and deleted frames."""

import errno
import json
import subprocess
import sys
import warnings

import pytest

from isph.runtime import simulation
from isph.runtime.checkpoint import CheckpointError
from isph.runtime.rundir import MANIFEST_NAME, RunDirectory, RunDirectoryError
from isph.runtime.simulation import RunOutputError, RunWarning, run_case
from isph.setup.cases import load_case

TINY = ["resolution.dx=0.05", "time.t_end=0.02"]
#: a pressure solve that cannot converge: the run fails at its first step
UNSOLVABLE = ["solver.ppe.max_iterations=1", "solver.ppe.rtol=1e-14", "solver.ppe.preconditioner=none"]


def _tiny(*extra):
    return load_case("still_tank", TINY + list(extra))


def _interrupted(tmp_path, extra=(), base=None):
    """A run stopped by an exception after step 10 (checkpoints every 5 steps), as a kill would."""
    out = tmp_path / "run"
    case = base(*extra) if base else _tiny("time.t_end=0.05", "output.checkpoint_steps=5", *extra)

    def stop(state):
        if state.n == 10:
            raise RuntimeError("stopped by the test")

    with pytest.raises(RuntimeError, match="stopped by the test"):
        run_case(case, out, progress=False, observer=stop)
    assert (out / "checkpoint.npz").exists()
    return case, out


def _paddle(*extra):
    return load_case("solitary_wave", [
        "resolution.dx=0.05", "time.t_end=0.05", "walls.tank.points=[[-0.2, 0.0], [2.0, 0.0], [2.0, 0.6]]",
        "fluid.water.max=[2.0, 0.25]", "output.snapshot_times=[]", "output.checkpoint_steps=5",
        "probes.G2.x=1.0", "probes.G5.x=1.5", "probes.G10.x=1.9", "probes.G15.x=1.9", "probes.G20.x=1.9",
        "probes.G25.x=1.9", "output.checkpoint_interval=0", *extra])


def _argv(*args):
    """`isph ARGS` as a process of its own (the second run beside a lock held by this one)."""
    return [sys.executable, "-m", "isph.cli", *args]


def test_a_second_run_into_a_directory_in_use_is_refused(tmp_path):
    with RunDirectory(tmp_path / "run"):
        with pytest.raises(RunDirectoryError, match="in use by another isph run"):
            run_case(_tiny(), tmp_path / "run", progress=False)
        proc = subprocess.run(_argv("run", "still_tank", "--out", str(tmp_path / "run"), *sum((["--set", s]
                                                                                                 for s in TINY), [])),
                              capture_output=True, text=True)
        assert proc.returncode == 2 and "in use by another isph run (pid" in proc.stderr
        assert proc.stderr.count("\n") == 1, proc.stderr
    # the lock goes with its holder
    assert run_case(_tiny(), tmp_path / "run", progress=False)["status"] == "completed"


def test_a_finished_run_is_replaced_only_with_overwrite_and_only_its_own_files_go(tmp_path):
    out = tmp_path / "run"
    run_case(_tiny(), out, progress=False)
    before = (out / "probes.csv").read_text()
    with pytest.raises(RunDirectoryError, match="holds a completed run of 'still_tank'.*--overwrite"):
        run_case(_tiny(), out, progress=False)
    assert (out / "probes.csv").read_text() == before and (out / "summary.json").exists()
    (out / "notes.txt").write_text("mine")
    (out / "snapshots" / "my_picture.png").write_bytes(b"png")
    run_case(_tiny("time.t_end=0.01"), out, progress=False, overwrite=True)
    assert (out / "notes.txt").read_text() == "mine"
    assert (out / "snapshots" / "my_picture.png").exists()
    assert json.loads((out / "summary.json").read_text())["t_end"] == pytest.approx(0.01)
    files = json.loads((out / MANIFEST_NAME).read_text())["files"]
    assert "notes.txt" not in files and "snapshots/frame_00000.vtu" in files


def test_an_interrupted_run_is_not_deleted_by_a_new_run_into_its_directory(tmp_path):
    case, out = _interrupted(tmp_path)
    assert (out / "checkpoint.npz").exists()
    with pytest.raises(RunDirectoryError, match="interrupted run .*isph run --resume"):
        run_case(case, out, progress=False)
    assert (out / "checkpoint.npz").exists()
    summary = run_case(case, out, progress=False, resume=True)
    assert summary["status"] == "completed" and summary["steps"] == 50 and not (out / "checkpoint.npz").exists()


def test_files_no_run_recorded_are_never_overwritten_even_with_overwrite(tmp_path, isph_cli, monkeypatch):
    (tmp_path / "case.toml").write_text("# the user's own case\n")
    (tmp_path / "snapshots").mkdir()
    (tmp_path / "snapshots" / "frame_00003.vtu").write_text("not ours")
    for overwrite in (False, True):
        with pytest.raises(RunDirectoryError, match="no isph run recorded"):
            run_case(_tiny(), tmp_path, progress=False, overwrite=overwrite)
    assert (tmp_path / "case.toml").read_text() == "# the user's own case\n"
    assert (tmp_path / "snapshots" / "frame_00003.vtu").read_text() == "not ours"
    monkeypatch.chdir(tmp_path)
    proc = isph_cli("run", "still_tank", "--out", ".", "--overwrite")
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "no isph run recorded" in proc.stderr


@pytest.mark.parametrize("damage", ["truncated", "empty", "bit_flip"])
def test_a_damaged_checkpoint_is_reported_in_one_line(tmp_path, damage, isph_cli):
    case, out = _interrupted(tmp_path)
    ckpt = out / "checkpoint.npz"
    data = bytearray(ckpt.read_bytes())
    if damage == "truncated":
        data = data[:len(data) // 2]
    elif damage == "empty":
        data = bytearray()
    else:
        data[len(data) // 3] ^= 0x10
    ckpt.write_bytes(bytes(data))
    with pytest.raises(CheckpointError, match="damaged"):
        run_case(case, out, progress=False, resume=True)
    proc = isph_cli("run", "--resume", str(out))
    assert proc.returncode == 2 and "damaged" in proc.stderr and "Traceback" not in proc.stderr


def test_a_full_disk_during_a_snapshot_keeps_the_probe_rows_and_leaves_no_torn_frame(tmp_path, monkeypatch):
    from isph.runtime import io

    real = io.write_vtu
    calls = {"n": 0}

    def fills_the_disk(path, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 3:
            path.write_bytes(b"<VTKFile half")  # the torn start of a frame
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        return real(path, *args, **kwargs)

    monkeypatch.setattr(io, "write_vtu", fills_the_disk)
    out = tmp_path / "run"
    with pytest.raises(RunOutputError, match="no space left on the device writing"):
        run_case(_tiny("time.t_end=0.03", "output.snapshot_interval=0.01"), out, progress=False)
    rows = (out / "probes.csv").read_text().splitlines()
    assert len(rows) > 20  # the header and every row up to the failed snapshot
    assert not list((out / "snapshots").glob("*.tmp"))
    assert sorted(p.name for p in (out / "snapshots").glob("*.vtu")) == ["frame_00000.vtu", "frame_00001.vtu"]


def test_a_changed_time_series_file_is_noticed_on_resume(tmp_path):
    motion = tmp_path / "paddle.csv"
    motion.write_text("t,displacement\n0,0\n1,0.01\n")
    law = ["walls.piston.motion.law=time_series", f"walls.piston.motion.file=\"{motion}\""]
    case, out = _interrupted(tmp_path, law, base=_paddle)
    motion.write_text("t,displacement\n0,0\n1,0.02\n")  # another experiment's paddle
    with pytest.raises(CheckpointError, match="paddle.csv changed since the run started"):
        run_case(case, out, progress=False, resume=True)
    motion.write_text("t,displacement\n0,0\n1,0.01\n")
    assert run_case(case, out, progress=False, resume=True)["status"] == "completed"


def test_a_deleted_frame_is_left_out_of_the_series_with_a_warning(tmp_path):
    case, out = _interrupted(tmp_path, ["output.snapshot_interval=0.002"])
    frames = sorted((out / "snapshots").glob("frame_*.vtu"))
    assert len(frames) >= 3
    frames[1].unlink()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run_case(case, out, progress=False, resume=True)
    assert any(issubclass(w.category, RunWarning) and "missing" in str(w.message) for w in caught)
    pvd = (out / "snapshots.pvd").read_text()
    assert frames[1].name not in pvd and frames[0].name in pvd
    from isph.runtime.io import read_pvd

    assert all(path.exists() for _, path in read_pvd(out))


def test_summary_json_is_strict_json_when_a_run_fails_at_its_first_step(tmp_path):
    case = _tiny(*UNSOLVABLE)
    with pytest.raises(simulation.SimulationError):
        run_case(case, tmp_path, progress=False)
    text = (tmp_path / "summary.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    summary = json.loads(text, parse_constant=lambda c: pytest.fail(f"non-standard JSON constant {c}"))
    assert summary["status"] == "failed" and summary["dt_min"] is None


def test_resume_of_a_failed_run_is_refused_with_the_reason(tmp_path, isph_cli):
    sets = sum((["--set", s] for s in TINY + UNSOLVABLE), [])
    proc = isph_cli("run", "still_tank", "--out", str(tmp_path), *sets, "--quiet")
    assert proc.returncode == 1
    again = isph_cli("run", "--resume", str(tmp_path))
    assert again.returncode == 2 and "failed" in again.stderr and "would only repeat it" in again.stderr


def test_unwritable_run_directories_are_one_line_errors(tmp_path, isph_cli):
    (tmp_path / "file").write_text("x")
    for out in (tmp_path / "file" / "sub", "/proc/isph-run"):
        with pytest.raises(RunDirectoryError):
            run_case(_tiny(), out, progress=False)
    proc = isph_cli("run", "still_tank", "--out", "/proc")
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr


def test_the_progress_of_a_run_logged_to_a_file_is_a_line_every_few_percent(tmp_path, isph_cli):
    out = tmp_path / "run"
    proc = isph_cli("run", "still_tank", "--out", str(out), "--set", "resolution.dx=0.05", "--set", "time.t_end=0.3")
    assert proc.returncode == 0
    log = proc.stderr + proc.stdout  # both streams are captured, not a terminal: as a log file
    lines = log.splitlines()
    assert 15 <= len(lines) <= 25, lines[:5]  # 300 steps: a line each 5%, not one per step
    assert "\r" not in log
    assert any("(100%)" in ln for ln in lines)


def test_removed_fluid_is_named_on_the_final_line(tmp_path, spill_case_file, isph_cli):
    spill = spill_case_file
    proc = isph_cli("run", str(spill), "--out", str(tmp_path / "run"), "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert "fluid particles removed after leaving the tank" in proc.stdout


def test_two_studies_cannot_share_a_directory(tmp_path):
    from isph.runtime.rundir import DirectoryLock

    with DirectoryLock(tmp_path, "study"):
        with pytest.raises(RunDirectoryError, match="in use by another isph study"):
            DirectoryLock(tmp_path, "study")


def test_isph_plot_skips_a_frame_deleted_after_the_run(tmp_path, isph_cli):
    out = tmp_path / "run"
    run_case(_tiny("output.snapshot_interval=0.005"), out, progress=False)
    frames = sorted((out / "snapshots").glob("frame_*.vtu"))
    frames[1].unlink()
    proc = isph_cli("plot", str(out))
    assert proc.returncode == 0, proc.stderr
    assert "warning: 1 snapshot(s) listed in" in proc.stderr and frames[1].name in proc.stderr


def test_a_run_killed_before_it_wrote_anything_does_not_block_the_directory(tmp_path):
    out = tmp_path / "run"
    with RunDirectory(out) as rd:  # what a kill right after the manifest leaves
        rd.start("still_tank", {})
        rd.record("case.toml", "probes.csv")
    assert run_case(_tiny(), out, progress=False)["status"] == "completed"


def test_a_restart_from_t0_on_resume_keeps_the_case_file_throughout(tmp_path, monkeypatch):
    """--resume of a run killed before its first checkpoint starts again from t = 0 without ever
    deleting case.toml (a kill during the restart must leave a resumable directory)."""
    out = tmp_path / "run"
    case = _tiny()

    def stop(state):
        raise RuntimeError("killed")

    with pytest.raises(RuntimeError):
        run_case(case, out, progress=False, observer=stop)
    assert not (out / "checkpoint.npz").exists() and (out / "case.toml").exists()
    from isph.runtime import rundir

    real = rundir.RunDirectory._delete_files
    seen = []

    def watch(self, names):
        seen.append(sorted(names))
        real(self, names)
        assert (out / "case.toml").exists()

    monkeypatch.setattr(rundir.RunDirectory, "_delete_files", watch)
    assert run_case(case, out, progress=False, resume=True)["status"] == "completed"
    assert seen and "case.toml" not in seen[0] and "probes.csv" in seen[0]
