"""Hostile inputs end in one-line messages naming the problem, never in a traceback (issue 15)."""

import signal
import subprocess
import sys
import time

import pytest

from isph.setup.cases import load_case
from isph.setup.config import CaseError, case_from_dict


def _isph(*args, **kw):
    """`isph ARGS` in a process of its own (for a device file, which a regression could read forever)."""
    return subprocess.run([sys.executable, "-m", "isph.cli", *args], capture_output=True, text=True, **kw)


def _one_line_error(proc, text):
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr and text in proc.stderr, proc.stderr
    return proc.stderr


def test_a_case_path_that_is_a_directory_or_a_device_is_refused(tmp_path, isph_cli):
    _one_line_error(isph_cli("check", str(tmp_path)), "is a directory, not a case file")
    _one_line_error(_isph("check", "/dev/zero", timeout=60), "not a regular file")
    big = tmp_path / "big.toml"
    big.write_text("# " + "x" * (2 << 20))
    _one_line_error(isph_cli("check", str(big)), "too large for a case file")


def test_a_400_digit_integer_in_a_float_key_is_a_problem_not_an_overflow(tmp_path, isph_cli):
    with pytest.raises(CaseError, match="time.t_end: expected a finite number, got 1000"):
        load_case("still_tank", [f"time.t_end={10 ** 400}"])
    with pytest.raises(CaseError, match="too large an integer"):
        load_case("still_tank", [f"output.checkpoint_steps={10 ** 400}"])
    data = {"name": "x", "resolution": {"dx": 10 ** 400}, "time": {"t_end": 1.0, "dt": 1e-3}}
    with pytest.raises(CaseError, match="resolution.dx: expected a finite number"):
        case_from_dict(data)
    _one_line_error(isph_cli("check", "still_tank", "--set", f"time.dt={10 ** 400}"), "expected a finite number")


def test_a_scheduler_that_is_not_an_address_is_refused(isph_cli):
    _one_line_error(isph_cli("study", "impact_pressure", "--out", "/tmp/x", "--scheduler", "notaurl"),
                    "is not a scheduler address")


def test_dt_min_above_dt_is_refused():
    with pytest.raises(CaseError, match="time.dt_min: 0.01 s exceeds time.dt"):
        load_case("still_tank", ["time.dt_min=0.01"])


def test_a_self_intersecting_fluid_polygon_is_refused(tmp_path, isph_cli):
    case = tmp_path / "bowtie.toml"
    case.write_text("""
name = "bowtie"
[resolution]
dx = 0.05
[time]
t_end = 0.1
dt = 1e-3
[[walls]]
name = "tank"
points = [[0.0, 1.0], [0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]
[[fluid]]
name = "water"
shape = "polygon"
points = [[0.1, 0.1], [0.9, 0.5], [0.9, 0.1], [0.1, 0.5]]
""")
    _one_line_error(isph_cli("check", str(case)), "the polygon crosses itself")


def test_check_reports_a_key_typo_and_the_geometry_problems_at_once(tmp_path, isph_cli):
    case = tmp_path / "two_problems.toml"
    case.write_text("""
name = "two"
[resolution]
dx = 0.05
[time]
t_end = 0.1
dt = 1e-3
cfll = 0.2
[[walls]]
name = "tank"
points = [[0.0, 1.0], [0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]
[[fluid]]
name = "water"
min = [1.5, 0.0]
max = [2.0, 0.5]
""")
    err = _one_line_error(isph_cli("check", str(case)), "time.cfll: unknown key")
    assert "outside the walls" in err, err


def test_validate_check_only_refuses_a_directory_of_another_case(tmp_path, isph_cli):
    run = isph_cli("run", "still_tank", "--out", str(tmp_path), "--set", "resolution.dx=0.05", "--set",
                   "time.t_end=0.01", "--quiet")
    assert run.returncode == 0, run.stderr
    err = _one_line_error(isph_cli("validate", "dam_break", "--check-only", "--out", str(tmp_path)),
                          "holds a run of 'still_tank', not 'dam_break'")
    assert not (tmp_path / "validation.json").exists(), err


def test_ctrl_c_while_the_modules_load_is_not_a_traceback():
    proc = subprocess.Popen([sys.executable, "-m", "isph.cli", "check", "dam_break"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    time.sleep(0.8)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert "Traceback" not in err, err
    # 0: it finished before the signal came; 130 with the line "interrupted"; or ended by the signal
    # itself (-2) when it landed while a native library (Numba's LLVM, OpenMP) was starting - a shell
    # shows 130 for both
    assert proc.returncode in (0, 130, -signal.SIGINT), (proc.returncode, err)
    assert proc.returncode != 130 or "interrupted" in err
