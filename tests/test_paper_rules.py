"""The paper's boundary rules beside the default (issue 14, point 5): the overrides, the pairing of a
study's paper-rules runs with their default runs, the second column of every report and of
`isph validate` ('failed at t = ...' for a run that became unstable). docs/validation.md."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from isph.analysis.validation import (
    PAPER_RULES,
    Check,
    format_paper_rules,
    paper_rules_comparison,
    run_status,
)
from isph.setup.cases import builtin_cases, load_case
from isph.setup.config import case_to_dict
from isph.study.runner import load_study, resolve_cases, study_from_dict
from isph.study.tools import is_paper_rules, paper_cells, paper_columns, paper_partners, partner_of

RULES = list(PAPER_RULES)
#: a snapshot collection without frames (the reports' figures draw no snapshot from it)
NO_SNAPSHOTS = '<?xml version="1.0"?><VTKFile type="Collection" version="0.1"><Collection></Collection></VTKFile>\n'


def _leaves(d, prefix=""):
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_leaves(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


@pytest.mark.parametrize("name", sorted(builtin_cases()))
def test_the_paper_rules_change_exactly_the_paper_settings(name):
    default = _leaves(case_to_dict(load_case(name)))
    paper = _leaves(case_to_dict(load_case(name, RULES)))
    assert paper["solver.walls.pressure"] == "neumann"
    assert paper["solver.free_surface.pressure"] == "zero"
    assert paper["solver.shifting.enabled"] is False
    assert paper["solver.ppe.alpha"] == 0.01
    rules = {"solver.walls.pressure", "solver.free_surface.pressure", "solver.shifting.enabled", "solver.ppe.alpha"}
    changed = {k for k in default.keys() | paper.keys() if default.get(k) != paper.get(k)}
    assert changed <= rules
    # the defaults depart from the paper's wall rows everywhere; the dam breaks and the still tank also in the
    # surface value, the solitary-wave propagation cases in alpha instead (they use the paper's p = 0)
    assert "solver.walls.pressure" in changed
    if name.startswith("solitary_wave"):
        assert "solver.ppe.alpha" in changed and "solver.free_surface.pressure" not in changed
    else:
        assert "solver.free_surface.pressure" in changed and "solver.ppe.alpha" not in changed


@pytest.mark.parametrize("name", ["impact_pressure", "height_series", "solitary_wave", "solitary_impact"])
def test_every_built_in_study_pairs_each_paper_rules_run_with_one_default_run(name):
    study = load_study(name)
    partners = paper_partners(study, {r.run_id: None for r in study.runs}, "/nonexistent")
    assert partners, "the study has no paper-rules runs"
    paired = [r.run_id for r in study.runs if not is_paper_rules(r) and partner_of(r, partners) is not None]
    assert len(paired) == len(partners)  # each paper-rules run beside exactly one default run
    assert all(entry[3] is None for entry in partners.values())  # none made: 'not run'
    cases = resolve_cases(study)
    for run in study.runs:
        if is_paper_rules(run):
            s = cases[run.run_id].solver
            assert (s.walls.pressure, s.free_surface.pressure, s.shifting.enabled, s.ppe.alpha) == (
                "neumann", "zero", False, 0.01)


def test_a_variant_that_sets_one_rule_is_not_paired_as_the_default():
    study = load_study("solitary_wave")  # 'alpha' sets alpha = 0.01 only, 'shifting' turns shifting on
    partners = paper_partners(study, {r.run_id: None for r in study.runs}, "/nonexistent")
    by_id = {r.run_id: partner_of(r, partners) for r in study.runs if not is_paper_rules(r)}
    assert by_id["solitary_wave-c1ki-dx0.025"] is not None
    assert by_id["solitary_wave-c1ki-dx0.025-alpha"] is None and by_id["solitary_wave-c1ki-dx0.025-shifting"] is None
    assert by_id["solitary_wave-c1ki-dx0.01"] is None  # no paper-rules run at d/dx = 25


def test_cells_put_each_paper_value_beside_its_default_or_the_failure_instead_of_numbers():
    assert paper_columns(["peak", "t"]) == ["peak", "peak, paper rules", "t", "t, paper rules"]
    assert paper_cells(["1.0", "2.0"], ["3.0", "4.0"], None) == ["1.0", "3.0", "2.0", "4.0"]
    failed = run_status({"status": "failed", "t_end": 0.28312})
    assert failed == "failed at t = 0.283 s"
    assert paper_cells(["1.0", "2.0"], ["3.0", "4.0"], failed) == ["1.0", failed, "2.0", failed]
    assert run_status(None) == "not run" and run_status({"status": "completed"}) is None


# ------------------------------------------------------------------------------------------ a report


def _height_study(tmp_path, paper_summary, paper_scale=2.0):
    """A finished height_series study: the default runs at dx = 0.025 peak at 0.4 H/L at R25, and a
    paper-rules run of H/L = 1 at the same dx peaks ``paper_scale`` times higher."""
    from isph.study.dam_break_reports import HEIGHT_SENSORS, report_height_series

    grid = [{"case": f"dam_break_series_hl{k}", "dx": [0.025]} for k in (1, 2, 4)]
    grid.append({"case": "dam_break_series_hl1", "dx": [0.025], "set": RULES, "label": "paper_rules"})
    study = study_from_dict({"name": "fake", "report": "height_series", "grid": grid})
    cases = resolve_cases(study)
    names = list(HEIGHT_SENSORS)
    for run in study.runs:
        ratio = float(run.case[-1])
        paper = is_paper_rules(run)
        d = tmp_path / "runs" / run.run_id
        d.mkdir(parents=True)
        ts = np.linspace(0.0, 2.0, 2001)
        bump = (paper_scale if paper else 1.0) * 0.4 * ratio * 1000.0 * 9.81 * 0.5 * np.exp(-((ts - 1.0) / 0.1) ** 2)
        cols = [bump if n == "R25" else 0.1 * bump for n in names]
        (d / "probes.csv").write_text("t," + ",".join(names) + "\n" + "\n".join(
            ",".join(f"{v:.9g}" for v in (a, *row)) for a, *row in zip(ts, *cols)) + "\n")
        summary = paper_summary if paper else {"status": "completed", "n_fluid": 400}
        (d / "summary.json").write_text(json.dumps(summary))
    return report_height_series(study, cases, tmp_path)


def _paper_row(markdown, run_id, sensor):
    section = markdown.split("The paper's boundary rules beside the default")[1]
    return next(line for line in section.splitlines() if line.startswith(f"| {run_id} | {sensor} |"))


def test_the_report_puts_the_paper_rules_peak_beside_the_default_and_keeps_it_out_of_the_fits(tmp_path):
    rep = _height_study(tmp_path, {"status": "completed", "n_fluid": 400})
    cells = [c.strip() for c in _paper_row(rep.markdown, "dam_break_series_hl1-dx0.025", "R25").split("|")]
    peak, peak_paper = float(cells[6]), float(cells[7])
    assert peak == pytest.approx(0.4, rel=0.02) and peak_paper == pytest.approx(0.8, rel=0.02)
    # the paper-rules run (twice as high) takes no part in the default's verdict: R25 still matches the paper
    assert "Reproduces the paper's 0.4 / 0.8 / 1.6" in rep.markdown
    assert "paper_rules" not in rep.markdown.split("### Every run and sensor")[1].split("### The paper")[0]
    assert (tmp_path / "height_series_paper_rules.csv").is_file()


def test_a_failed_paper_rules_run_shows_when_it_failed_not_a_number(tmp_path):
    rep = _height_study(tmp_path, {"status": "failed", "t_end": 0.2834, "n_fluid": 400}, paper_scale=50.0)
    row = _paper_row(rep.markdown, "dam_break_series_hl1-dx0.025", "R25")
    cells = [c.strip() for c in row.split("|")]
    assert cells[7] == "failed at t = 0.283 s" and cells[9] == "failed at t = 0.283 s"
    assert "20.0" not in row  # the unstable run's 50-fold peak is not shown


def _fake_zhou(tmp_path, run_id, p_of_sensor):
    """A Zhou run directory whose sensors read p_of_sensor(name, t*) (in rho g H)."""
    g, H = 9.81, 0.6
    ts = np.arange(0.0, 7.5, 0.004)
    names = ["P", "P1", "P2", "P3", "P4"]
    d = tmp_path / "runs" / run_id
    d.mkdir(parents=True)
    cols = [p_of_sensor(n, ts) * 1000.0 * g * H for n in names]
    (d / "probes.csv").write_text("t," + ",".join(names) + "\n" + "\n".join(
        ",".join(f"{v:.9g}" for v in (t / math.sqrt(g / H), *row)) for t, *row in zip(ts, *cols)) + "\n")
    (d / "summary.json").write_text(json.dumps({"status": "completed", "n_fluid": 1800}))
    _one_snapshot(d)


def _one_snapshot(d):
    """snapshots.pvd with one frame of three particles at t = 0 (for the report's snapshot figure)."""
    import meshio

    pts = np.array([[0.1, 0.1, 0.0], [0.2, 0.1, 0.0], [0.0, 0.0, 0.0]])
    meshio.write(d / "frame.vtu", meshio.Mesh(pts, [("vertex", np.arange(3).reshape(-1, 1))],
                                              point_data={"kind": np.array([0, 0, 1]), "p": np.zeros(3)}))
    (d / "snapshots.pvd").write_text('<?xml version="1.0"?><VTKFile type="Collection" version="0.1"><Collection>'
                                     '<DataSet timestep="0" file="frame.vtu"/></Collection></VTKFile>\n')


def test_the_impact_pressure_report_shows_the_paper_rules_beside_the_default_at_every_sensor(tmp_path):
    from isph.analysis.reference import zhou_2d_reference
    from isph.study.dam_break_reports import report_impact_pressure, zhou_reference

    ref = zhou_reference()

    def exact(name, ts):
        if name == "P":
            return np.interp(ts, ref["t"], ref["p"], left=0.0)
        t, p = zhou_2d_reference("decourcy", name)
        return np.interp(ts, t, p, left=0.0)

    study = study_from_dict({"name": "fake", "report": "impact_pressure", "grid": [
        {"case": "zhou_dam_break", "scheme": ["c1ki"], "dx": [0.02]},
        {"case": "zhou_dam_break", "scheme": ["c1ki"], "dx": [0.02], "set": RULES, "label": "paper_rules"}]})
    cases = resolve_cases(study)
    _fake_zhou(tmp_path, "zhou_dam_break-c1ki-dx0.02", exact)
    _fake_zhou(tmp_path, "zhou_dam_break-c1ki-dx0.02-paper_rules", lambda n, ts: 0.5 * exact(n, ts))
    rep = report_impact_pressure(study, cases, tmp_path)
    section = rep.markdown.split("## The paper's boundary rules beside the default")[1]
    p4 = next(line for line in section.splitlines() if "| P4 |" in line)
    cells = [c.strip() for c in p4.split("|")][1:-1]
    # mean 3-5 of the default at De Courcy's own value, the paper-rules run at half of it
    assert float(cells[4]) == pytest.approx(2 * float(cells[5]), rel=1e-3)
    assert cells[6] == "+0.0%" and cells[7] == "-50.0%"
    # the tank table: the default's plateau on the data's, the paper-rules run 50% low
    tank = section.split("### At P against Buchner's measurement")[1]
    row = next(line for line in tank.splitlines() if line.startswith("| zhou_dam_break-c1ki-dx0.02 |"))
    cells = [c.strip() for c in row.split("|")][1:-1]
    assert float(cells[5]) == pytest.approx(2 * float(cells[6]), rel=2e-3)
    # the paper-rules run is no second c1ki resolution in the error-against-N table of the default
    every = rep.markdown.split("### Every run")[1].split("### Error against")[0]
    assert "paper_rules" not in every


def test_the_solitary_wave_report_shows_a_failed_paper_rules_run_beside_its_default(tmp_path):
    from isph.setup.motion import GoringSolitary
    from isph.study.wave_reports import report_solitary_wave

    study = study_from_dict({"name": "fake", "report": "solitary_wave", "grid": [
        {"case": "solitary_wave", "scheme": ["c1ki"], "dx": [0.025]},
        {"case": "solitary_wave", "scheme": ["c1ki"], "dx": [0.025], "set": RULES, "label": "paper_rules"}]})
    cases = resolve_cases(study)
    case = cases["solitary_wave-c1ki-dx0.025"]
    law = GoringSolitary(0.05, 0.25, 9.81)
    gauges = [(p.name, p.x) for p in case.probes if p.kind == "wave_gauge"]
    ts = np.arange(0.0, 17.0, 0.01)
    for run in study.runs:
        d = tmp_path / "runs" / run.run_id
        d.mkdir(parents=True)
        (d / "probes.csv").write_text("t," + ",".join(n for n, _ in gauges) + "\n" + "\n".join(
            ",".join(f"{v:.9g}" for v in (t, *(law.surface(x, t) for _, x in gauges))) for t in ts) + "\n")
        summary = {"status": "failed", "t_end": 3.2} if is_paper_rules(run) else {"status": "completed"}
        (d / "snapshots.pvd").write_text(NO_SNAPSHOTS)
        (d / "summary.json").write_text(json.dumps(summary))
    rep = report_solitary_wave(study, cases, tmp_path)
    section = rep.markdown.split("The paper's boundary rules beside the default")[1]
    row = next(line for line in section.splitlines() if line.startswith("| solitary_wave-c1ki-dx0.025 |"))
    cells = [c.strip() for c in row.split("|")][1:-1]
    assert float(cells[2]) > 95.0 and cells[3] == "failed at t = 3.200 s"  # G2: the analytical wave's crest
    assert all(c == "failed at t = 3.200 s" for c in cells[3::2])


# ------------------------------------------------------------------------------------------ isph validate


def test_validation_checks_get_the_paper_rules_as_a_second_column():
    checks = [Check("front (a fitted offset +0.260 in T)", 0.02, 0.05, True), Check("column", 0.085, 0.05, False)]
    paper = [Check("front (a fitted offset +0.100 in T)", 0.07, 0.05, False), Check("column", 0.03, 0.05, True)]
    done = paper_rules_comparison(checks, paper, {"status": "completed"})
    assert [r["paper_rules"] for r in done["checks"]] == [0.07, 0.03]  # matched by name before its parenthesis
    assert [r["paper_rules_passed"] for r in done["checks"]] == [False, True]
    text = format_paper_rules(done)
    assert "0.02 pass" in text and "0.07 FAIL" in text and "0.085 FAIL" in text
    failed = paper_rules_comparison(checks, None, {"status": "failed", "t_end": 0.2721})
    assert failed["status"] == "failed at t = 0.272 s"
    assert all(r["paper_rules"] == "failed at t = 0.272 s" for r in failed["checks"])
    assert "failed at t = 0.272 s" in format_paper_rules(failed) and "0.07" not in format_paper_rules(failed)


def test_validate_paper_rules_runs_both_and_reports_them_side_by_side(tmp_path):
    out = tmp_path / "v"
    args = ["--set", "resolution.dx=0.05", "--set", "time.t_end=0.02"]
    r = subprocess.run([sys.executable, "-m", "isph.cli", "validate", "still_tank", "--out", str(out), "--quiet",
                        "--paper-rules", *args], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "paper rules" in r.stdout and "completed" in r.stdout
    payload = json.loads((out / "validation.json").read_text())
    assert payload["paper_rules"]["rules"] == RULES and payload["paper_rules"]["status"] == "completed"
    paper_case = (out / "paper_rules" / "case.toml").read_text()
    assert 'pressure = "neumann"' in paper_case and 'pressure = "zero"' in paper_case
    # the paper's p = 0 at the particle centres puts the hydrostatic pressure half a spacing low
    pressure = payload["paper_rules"]["checks"][0]
    assert pressure["default_passed"] and pressure["paper_rules_passed"] is False
    r2 = subprocess.run([sys.executable, "-m", "isph.cli", "validate", "still_tank", "--out", str(out),
                         "--check-only", "--paper-rules"], capture_output=True, text=True)
    assert r2.returncode == 0, r2.stdout + r2.stderr
    assert "paper rules" in r2.stdout
