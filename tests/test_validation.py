"""`isph validate`: the comparison with Martin & Moyce and the still-tank checks."""

import math

import numpy as np
import pytest

from isph.analysis.reference import martin_moyce_column, martin_moyce_front
from isph.analysis.validation import check_dam_break, dam_break_comparison
from isph.setup.cases import load_case
from isph.setup.config import dump_case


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


def _checks(case, run_dir):
    return {c.name.split(",")[0] + (" shifted" if "time origin" in c.name else "")
            + (" pysph" if "PySPH" in c.name else ""): c for c in check_dam_break(case, run_dir)}


def test_a_run_on_the_measured_curves_passes_and_reports_every_tabulated_point_before_the_wall(tmp_path):
    case = _fake_run(tmp_path)
    cmp = dam_break_comparison(case, tmp_path)
    # Table 2's last point (Z = 4.11) lies past this tank's far wall (Z = 4): not comparable
    assert len(cmp["front"]["T"]) == 14 and cmp["front"]["excluded_T_at_wall"] == [3.33]
    assert len(cmp["column"]["tau"]) == 17
    assert max(abs(e) for e in cmp["front"]["relative_error"]) < 1e-9
    assert abs(cmp["front_shifted"]["time_offset_T"]) < 1e-9
    checks = _checks(case, tmp_path)
    pysph = checks.pop("surge front vs PySPH sisph pysph")
    assert all(c.passed for c in checks.values())
    # the measured front lags a 2-D model's (the gate): 16% behind PySPH's at t = 0.2 s
    assert not pysph.passed and pysph.value > 0.1


def test_a_front_ten_percent_ahead_fails_the_front_checks_only(tmp_path):
    case = _fake_run(tmp_path, front_scale=1.10)
    checks = _checks(case, tmp_path)
    assert checks["surge front vs Martin & Moyce Table 2"].informative
    assert abs(checks["surge front vs Martin & Moyce Table 2"].value - 0.10) < 1e-9
    assert not checks["surge front vs Martin & Moyce Table 2 shifted"].passed  # no shift makes a scaled front right
    assert checks["column height vs Martin & Moyce Table 6"].passed


def test_a_front_released_late_passes_once_the_time_origin_is_fitted_and_states_it(tmp_path):
    """A front that is Martin & Moyce's curve 0.26 earlier in T (the real gate's slower release):
    as measured it is far off; the fitted offset finds 0.26 and the shifted comparison passes."""
    case = _fake_run(tmp_path)
    lines = (tmp_path / "probes.csv").read_text().splitlines()
    T, Z = martin_moyce_front()
    rows = [lines[0]]
    for ln in lines[1:]:
        t, front, *rest = ln.split(",")
        T_here = float(t) * math.sqrt(2 * 9.81 / 0.5) + 0.26
        z = np.interp(T_here, np.r_[0.0, T, 20.0], np.r_[1.0, Z, Z[-1]])
        rows.append(",".join([t, f"{min(z, 4.0) * 0.5:.9g}", *rest]))
    (tmp_path / "probes.csv").write_text("\n".join(rows) + "\n")
    cmp = dam_break_comparison(case, tmp_path)
    assert cmp["front_shifted"]["time_offset_T"] == pytest.approx(0.26, abs=0.005)  # the run is ahead by 0.26
    checks = _checks(case, tmp_path)
    assert checks["surge front vs Martin & Moyce Table 2 shifted"].passed
    assert "+0.26" in checks["surge front vs Martin & Moyce Table 2 shifted"].name
    assert checks["surge front vs Martin & Moyce Table 2"].value > 0.1  # as measured: well ahead (shown)


def test_the_front_is_compared_with_pysph_sisph_before_the_impact(tmp_path):
    from isph.analysis.reference import pysph_sisph_front

    case = _fake_run(tmp_path)
    tr, zr = pysph_sisph_front()
    lines = (tmp_path / "probes.csv").read_text().splitlines()
    rows = [lines[0]] + [",".join([t, f"{np.interp(float(t), tr, zr) * 1.03:.9g}", *rest])
                         for t, front, *rest in (ln.split(",") for ln in lines[1:])]
    (tmp_path / "probes.csv").write_text("\n".join(rows) + "\n")
    check = _checks(case, tmp_path)["surge front vs PySPH sisph pysph"]
    assert check.passed and check.value == pytest.approx(0.03, abs=2e-3)  # 3%, up to resampling


def test_validate_still_tank_runs_compares_and_writes_its_report(tmp_path, isph_cli):
    out = tmp_path / "v"
    r = isph_cli("validate", "still_tank", "--out", str(out), "--quiet", "--set", "resolution.dx=0.05", "--set",
                 "time.t_end=0.05")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "PASS  pressure" in r.stdout
    assert (out / "validation.json").exists() and (out / "plots" / "probes.png").exists()
    # the same directory can be checked again without rerunning
    r2 = isph_cli("validate", "still_tank", "--out", str(out), "--check-only")
    assert r2.returncode == 0 and "passed" in r2.stdout


def test_validate_check_only_on_an_empty_directory_is_a_user_error(tmp_path, isph_cli):
    r = isph_cli("validate", "dam_break", "--out", str(tmp_path), "--check-only")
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
    assert _checks(case, tmp_path)["column height vs Martin & Moyce Table 6"].passed
