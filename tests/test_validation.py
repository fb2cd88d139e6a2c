"""`isph validate`: the comparison with Martin & Moyce and the still-tank checks."""

import math
import subprocess
import sys

import numpy as np

from isph.cases import load_case
from isph.config import dump_case
from isph.reference import martin_moyce_column, martin_moyce_front
from isph.validation import check_dam_break, dam_break_comparison


def _fake_run(tmp_path, front_scale=1.0, column_scale=1.0):
    """A run directory whose probes follow Martin & Moyce exactly (times scaled to the built-in case)."""
    case = load_case("dam_break")
    L, H0, g = 0.5, 1.0, 9.81
    T, Z = martin_moyce_front()
    tau, H = martin_moyce_column()
    # sample at the tabulated instants too, so that the piecewise-linear curves are reproduced exactly
    t = np.unique(np.r_[np.linspace(0.0, 1.7, 400), T / math.sqrt(2 * g / L), tau / math.sqrt(g / L)])
    front = np.interp(t * math.sqrt(2 * g / L), np.r_[0.0, T, 20.0], np.r_[1.0, Z, Z[-1]]) * L * front_scale
    column = np.interp(t * math.sqrt(g / L), np.r_[0.0, tau, 20.0], np.r_[1.0, H, H[-1]]) * H0 * column_scale
    rows = ["t,front,column,P1,P2"] + [f"{a},{b},{c},0,0" for a, b, c in zip(t, front, column)]
    (tmp_path / "probes.csv").write_text("\n".join(rows) + "\n")
    (tmp_path / "case.toml").write_text(dump_case(case))
    return case


def test_a_run_on_the_measured_curves_passes_and_reports_every_tabulated_point(tmp_path):
    case = _fake_run(tmp_path)
    cmp = dam_break_comparison(case, tmp_path)
    assert len(cmp["front"]["T"]) == 15 and len(cmp["column"]["tau"]) == 17
    assert max(abs(e) for e in cmp["front"]["relative_error"]) < 1e-9
    assert all(c.passed for c in check_dam_break(case, tmp_path))


def test_a_front_ten_percent_ahead_fails_the_front_check_only(tmp_path):
    case = _fake_run(tmp_path, front_scale=1.10)
    front, column = check_dam_break(case, tmp_path)
    assert not front.passed and abs(front.value - 0.10) < 1e-9
    assert column.passed


def test_validate_still_tank_runs_compares_and_writes_its_report(tmp_path):
    out = tmp_path / "v"
    r = subprocess.run([sys.executable, "-m", "isph.cli", "validate", "still_tank", "--out", str(out), "--quiet",
                        "--set", "resolution.dx=0.05", "--set", "time.t_end=0.05"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "PASS  pressure" in r.stdout
    assert (out / "validation.json").exists() and (out / "plots" / "probes.png").exists()
    # the same directory can be checked again without rerunning
    r2 = subprocess.run([sys.executable, "-m", "isph.cli", "validate", "still_tank", "--out", str(out),
                         "--check-only"], capture_output=True, text=True)
    assert r2.returncode == 0 and "passed" in r2.stdout


def test_validate_check_only_on_an_empty_directory_is_a_user_error(tmp_path):
    r = subprocess.run([sys.executable, "-m", "isph.cli", "validate", "dam_break", "--out", str(tmp_path),
                        "--check-only"], capture_output=True, text=True)
    assert r.returncode == 2 and "no case.toml" in r.stderr and "Traceback" not in r.stderr


def test_column_points_after_the_reflected_bore_returns_are_excluded(tmp_path):
    case = _fake_run(tmp_path)
    lines = (tmp_path / "probes.csv").read_text().splitlines()
    rows = [lines[0]]
    for ln in lines[1:]:
        t, front, column, *rest = ln.split(",")
        tau = float(t) * math.sqrt(9.81 / 0.5)
        if tau > 7.0:  # the bore is back: the column jumps to 0.6 H0
            column = "0.6"
        rows.append(",".join([t, front, column, *rest]))
    (tmp_path / "probes.csv").write_text("\n".join(rows) + "\n")
    cmp = dam_break_comparison(case, tmp_path)
    assert cmp["column"]["excluded_tau"] == [7.4]
    assert abs(cmp["column"]["tau_reflected_bore"] - 7.0) < 0.05
    assert all(c.passed for c in check_dam_break(case, tmp_path))
