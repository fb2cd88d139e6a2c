"""Studies: the study file, parallel execution through dask, skipping finished runs after an
interruption, and the report arithmetic (rise, plateau, error, linearity)."""

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from isph.setup.cases import load_case
from isph.study.dam_break_reports import first_crossing, impact_metrics, relative_l2, smooth, zhou_reference
from isph.study.runner import StudyError, is_finished, load_study, resolve_cases, study_from_dict
from isph.study.tools import normalised_series

TINY = Path(__file__).parent / "data" / "tiny_study.toml"


# ------------------------------------------------------------------------------------------ the file


def test_grid_expands_to_every_scheme_and_resolution_with_readable_run_ids():
    study = load_study("impact_pressure")
    ids = [r.run_id for r in study.runs]
    assert len(ids) == len(set(ids)) == 21  # 16, and 5 with the paper's boundary rules
    assert "zhou_dam_break-c1ki-dx0.01" in ids and "zhou_dam_break-sph-dx0.03" in ids
    assert "zhou_dam_break-sph-dx0.02-paper_rules" in ids and "zhou_dam_break-c1ki-dx0.01-paper_rules" in ids
    cases = resolve_cases(study)
    assert cases["zhou_dam_break-mls-dx0.02"].solver.scheme == "mls"
    assert cases["zhou_dam_break-mls-dx0.02"].resolution.dx == 0.02
    assert cases["zhou_dam_break-c1ki-dx0.01"].time.t_end > cases["zhou_dam_break-c1ki-dx0.015"].time.t_end


def test_study_file_problems_are_reported_together_one_line_each():
    bad = {"name": "x", "report": "nope", "colour": 1,
           "grid": [{"case": "still_tank", "dx": [0.05, -1.0], "scheme": "c1ki", "speed": 3}, {"dx": 0.1}]}
    with pytest.raises(StudyError) as err:
        study_from_dict(bad)
    text = "\n".join(err.value.problems)
    for fragment in ("report: 'nope'", "colour: unknown key", "grid[0].dx: -1.0", "grid[0].speed: unknown key",
                     "grid[1].case: required"):
        assert fragment in text, text
    assert len(err.value.problems) == 5


def test_case_problems_of_every_run_are_reported_with_the_run_id():
    study = study_from_dict({"name": "x", "grid": [{"case": "still_tank", "scheme": ["c1ki", "mls"],
                                                     "set": ["time.t_end=-1"]}]})
    with pytest.raises(StudyError) as err:
        resolve_cases(study)
    assert len(err.value.problems) == 2
    assert all("time.t_end" in p for p in err.value.problems)
    assert err.value.problems[0].startswith("still_tank-c1ki:")


def test_a_run_is_finished_only_with_its_summary_and_exactly_its_case(tmp_path):
    from isph.setup.config import dump_case

    case = load_case("still_tank", ["resolution.dx=0.05"])
    assert not is_finished(tmp_path, case)
    (tmp_path / "case.toml").write_text(dump_case(case))
    assert not is_finished(tmp_path, case)  # interrupted: no summary yet
    (tmp_path / "summary.json").write_text("{}")
    assert is_finished(tmp_path, case)
    assert not is_finished(tmp_path, load_case("still_tank", ["resolution.dx=0.04"]))
    # a run made before a key existed (here: written without it) counts with that key's default
    text = (tmp_path / "case.toml").read_text()
    assert "checkpoint_interval = 300.0\n" in text
    (tmp_path / "case.toml").write_text(text.replace("checkpoint_interval = 300.0\n", ""))
    assert is_finished(tmp_path, case)


def test_unknown_study_is_one_line_and_exit_code_2(tmp_path, isph_cli):
    proc = isph_cli("study", "no_such_study", "--out", str(tmp_path))
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "neither a built-in study" in proc.stderr


# ------------------------------------------------------------------------------------------ running


def test_study_runs_in_parallel_collects_series_and_skips_finished_runs(tmp_path, isph_cli):
    proc = isph_cli("study", str(TINY), "--out", str(tmp_path), "--workers", "2", "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert "3 runs done now, 0 finished before" in proc.stdout
    rows = (tmp_path / "runs.csv").read_text().splitlines()
    assert len(rows) == 4 and all(",completed," in r for r in rows[1:])
    series = (tmp_path / "series.csv").read_text().splitlines()
    assert series[0] == "run,case,scheme,dx,t,probe,value"
    runs_seen = {ln.split(",")[0] for ln in series[1:]}
    assert runs_seen == {"still_tank-c1ki-dx0.05", "still_tank-sph-dx0.05", "still_tank-mls-dx0.05"}
    assert (tmp_path / "report.md").is_file() and (tmp_path / "probe_P_bed.png").is_file()
    proc = isph_cli("study", str(TINY), "--out", str(tmp_path), "--quiet")
    assert proc.returncode == 0 and "0 runs done now, 3 finished before" in proc.stdout


def test_study_killed_mid_way_finishes_on_restart_without_redoing_finished_runs(tmp_path, isph_cli):
    # one worker, so the runs go one after another; kill the whole process tree with SIGKILL once
    # the first run has finished and the next one has written a checkpoint
    common = ["--workers", "1", "--set", "time.t_end=0.3", "--set", "output.checkpoint_steps=10", "--quiet"]
    argv = [sys.executable, "-m", "isph.cli", "study", str(TINY), "--out", str(tmp_path), *common]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    deadline = time.monotonic() + 240
    finished, in_flight = [], []
    while time.monotonic() < deadline and proc.poll() is None:
        finished = sorted(p.parent for p in (tmp_path / "runs").glob("*/summary.json"))
        in_flight = [p.parent for p in (tmp_path / "runs").glob("*/checkpoint.npz")
                     if not (p.parent / "summary.json").exists()]
        if finished and in_flight:
            break
        time.sleep(0.02)
    assert finished and in_flight and proc.poll() is None, "the study ended before it could be interrupted"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    first, resumed = finished[0], in_flight[0]
    stamp = (first / "summary.json").stat().st_mtime_ns
    case_stamp = (resumed / "case.toml").stat().st_mtime_ns
    total = len(list((tmp_path / "runs").glob("*/summary.json")))
    assert total < 3, "all runs had finished before the kill"
    done = isph_cli("study", str(TINY), "--out", str(tmp_path), *common)
    assert done.returncode == 0, done.stderr
    assert f"{3 - total} runs done now, {total} finished before" in done.stdout
    assert (first / "summary.json").stat().st_mtime_ns == stamp  # not redone
    assert (resumed / "case.toml").stat().st_mtime_ns == case_stamp  # continued from its checkpoint
    for summary in (tmp_path / "runs").glob("*/summary.json"):
        assert json.loads(summary.read_text())["status"] == "completed"


# ------------------------------------------------------------------------------------------ report arithmetic


def test_smoothing_keeps_a_constant_and_removes_a_single_sample_spike():
    t = np.linspace(0.0, 2.0, 401)
    v = np.full_like(t, 0.5)
    tg, vg = smooth(t, v, 0.1)
    assert np.allclose(vg, 0.5)
    v[200] = 10.0
    _, vg = smooth(t, v, 0.1)
    assert vg.max() < 1.0


def test_first_crossing_interpolates_between_samples():
    assert first_crossing(np.array([0.0, 1.0, 2.0]), np.array([0.0, 0.2, 0.6]), 0.4) == pytest.approx(1.5)
    assert math.isnan(first_crossing(np.array([0.0, 1.0]), np.array([0.0, 0.1]), 0.4))


def test_relative_l2_is_zero_for_the_data_itself_and_one_for_zero():
    ref = zhou_reference()
    assert relative_l2(ref["t"], ref["p"], ref["t"], ref["p"], (2.0, 7.0)) == pytest.approx(0.0, abs=1e-12)
    assert relative_l2(ref["t"], 0 * ref["p"], ref["t"], ref["p"], (2.0, 7.0)) == pytest.approx(1.0)


def _fake_zhou_run(tmp_path, p_star):
    """A run directory whose sensor P reads p_star(t*) (H = 0.6 m)."""
    case = load_case("zhou_dam_break")
    g, H = 9.81, 0.6
    ts = np.arange(0.0, 7.5, 0.004)
    (tmp_path / "probes.csv").write_text("t,P\n" + "\n".join(
        f"{t / math.sqrt(g / H):.9g},{p * 1000.0 * g * H:.9g}" for t, p in zip(ts, p_star(ts))) + "\n")
    return case


def test_impact_metrics_of_the_data_itself_meet_every_tolerance(tmp_path):
    ref = zhou_reference()
    case = _fake_zhou_run(tmp_path, lambda ts: np.interp(ts, ref["t"], ref["p"], left=0.0))
    m = impact_metrics("fake", case, *normalised_series(case, tmp_path, "P", "height"), {"n_fluid": 1}, ref)
    assert abs(m.rise - ref["rise"]) < 0.05
    assert m.plateau == pytest.approx(ref["plateau"], rel=0.02)
    assert m.error < 0.05


def test_impact_metrics_see_a_late_rise_and_a_low_plateau(tmp_path):
    ref = zhou_reference()
    case = _fake_zhou_run(tmp_path, lambda ts: 0.6 * np.interp(ts - 0.5, ref["t"], ref["p"], left=0.0))
    m = impact_metrics("fake", case, *normalised_series(case, tmp_path, "P", "height"), {"n_fluid": 1}, ref)
    assert m.rise - ref["rise"] > 0.4
    assert m.plateau / ref["plateau"] - 1 < -0.3
    assert m.error > 0.3


def _fake_series(tmp_path, peak_of_ratio, sensor="P", at=1.0):
    """A finished height_series study whose ``sensor`` peaks at peak_of_ratio(H/L) (in rho g L) at
    time ``at`` (s), every other sensor at a tenth of it."""
    from isph.study.dam_break_reports import HEIGHT_SENSORS, report_height_series

    study = study_from_dict({"name": "fake", "report": "height_series", "grid": [
        {"case": f"dam_break_series_hl{k}", "dx": [0.025]} for k in (1, 2, 4)]})
    cases = resolve_cases(study)
    names = list(HEIGHT_SENSORS)
    for run in study.runs:
        ratio = float(run.case[-1])
        d = tmp_path / "runs" / run.run_id
        d.mkdir(parents=True)
        ts = np.linspace(0.0, 2.0, 2001)  # s; a smooth bump at t = at
        bump = peak_of_ratio(ratio) * 1000.0 * 9.81 * 0.5 * np.exp(-((ts - at) / 0.1) ** 2)
        cols = [bump if n == sensor else 0.1 * bump for n in names]
        (d / "probes.csv").write_text("t," + ",".join(names) + "\n" + "\n".join(
            ",".join(f"{v:.9g}" for v in (a, *row)) for a, *row in zip(ts, *cols)) + "\n")
        (d / "summary.json").write_text(json.dumps({"status": "completed", "n_fluid": 400}))
    return report_height_series(study, cases, tmp_path)


def test_height_series_names_the_sensor_that_gives_the_paper_peaks(tmp_path):
    line = _fake_series(tmp_path / "line", lambda r: 0.4 * r, sensor="R25")
    assert "Reproduces the paper's 0.4 / 0.8 / 1.6" in line.markdown and "R25 (right wall, 0.25 H)" in line.markdown
    assert not line.checks  # a statement, not a pass/fail: the paper's sensor position is an assumption
    parabola = _fake_series(tmp_path / "parabola", lambda r: 0.1 * r * r, sensor="R25")
    assert "No sensor reproduces" in parabola.markdown
    start = _fake_series(tmp_path / "start", lambda r: 0.4 * r, sensor="L60", at=0.0)
    assert "hydrostatic pressure of the column at t = 0" in start.markdown
    assert (tmp_path / "line" / "height_series_peaks.png").is_file()


def test_study_runs_on_an_existing_dask_cluster_given_its_address(tmp_path, isph_cli):
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster:
        proc = isph_cli("study", str(TINY), "--out", str(tmp_path), "--scheduler", cluster.scheduler_address,
                        "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert "3 runs done now" in proc.stdout
    assert all(",completed," in r for r in (tmp_path / "runs.csv").read_text().splitlines()[1:])


def test_a_scheduler_that_is_not_there_is_a_one_line_error(tmp_path, isph_cli, monkeypatch):
    import dask.distributed

    class QuickClient(dask.distributed.Client):
        """The study's client, giving up after 1 s rather than its 10 s: the error is the same."""

        def __init__(self, *args, timeout=None, **kwargs):
            super().__init__(*args, timeout=1, **kwargs)

    monkeypatch.setattr(dask.distributed, "Client", QuickClient)
    proc = isph_cli("study", str(TINY), "--out", str(tmp_path), "--scheduler", "tcp://127.0.0.1:1", "--quiet")
    assert proc.returncode == 2, proc.stderr
    assert "could not run the study" in proc.stderr and "Traceback" not in proc.stderr


def test_probe_files_of_runs_in_progress_read_without_error(tmp_path):
    """A report made while a run is starting (empty probes.csv) or writing a row (no final newline)."""
    from isph.runtime.io import read_probes

    (tmp_path / "probes.csv").write_text("")
    assert read_probes(tmp_path)[0] == []
    (tmp_path / "probes.csv").write_text("t,G1\n0,0.0\n0.01,0.5\n0.02,0.")
    header, data = read_probes(tmp_path)
    assert header == ["t", "G1"] and data.shape == (2, 2) and data[-1, 1] == 0.5


def test_the_time_step_study_crosses_two_time_steps_with_two_surface_rules_and_nothing_else():
    from isph.setup.config import case_to_dict

    cases = resolve_cases(load_study("solitary_time_step"))
    assert sorted((c.time.dt, c.solver.free_surface.pressure) for c in cases.values()) == [
        (5e-4, "extrapolated"), (5e-4, "zero"), (1e-3, "extrapolated"), (1e-3, "zero")]

    def rest(case):  # everything but the two settings the study varies
        d = case_to_dict(case)
        d["time"].pop("dt")
        d["solver"]["free_surface"].pop("pressure")
        return d

    # with the paper's alpha = 0.01 (the runs of docs/validation.md's first table; the case now defaults to 0)
    base = rest(load_case("solitary_wave", ["resolution.dx=0.025", "time.t_end=11.0", "solver.ppe.alpha=0.01"]))
    assert all(rest(c) == base for c in cases.values())
