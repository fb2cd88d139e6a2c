"""Probe names are probes.csv columns (issue 15, defect 2): a comma, a double quote, a line break,
an empty name, surrounding spaces or the time column's name are refused by `isph check`, one line
naming the probe."""

import pytest

from isph.setup.config import CaseError, case_from_dict


def _case(name):
    return {"name": "t", "resolution": {"dx": 0.02}, "time": {"t_end": 1.0, "dt": 1e-3},
            "walls": [{"name": "tank", "points": [[0, 0.8], [0, 0], [1.0, 0], [1.0, 0.8]]}],
            "fluid": [{"name": "water", "min": [0, 0], "max": [1.0, 0.5]}],
            "probes": [{"name": "G1", "kind": "wave_gauge", "x": 0.5},
                       {"name": name, "kind": "wave_gauge", "x": 0.25}]}


@pytest.mark.parametrize("name, why", [
    ("P,1", "comma or a double quote"), ('P"1', "comma or a double quote"), ("P\n1", "line break"),
    ("P\r1", "line break"), ("P\t1", "control character"), ("", "empty"), ("   ", "empty"),
    (" P1", "starts or ends with a space"), ("P1 ", "starts or ends with a space"), ("t", "the time column"),
])
def test_names_that_break_the_csv_are_refused(name, why):
    with pytest.raises(CaseError) as info:
        case_from_dict(_case(name))
    (line,) = info.value.problems
    assert line.startswith("case: probes[1].name: the probe name ") and why in line and "\n" not in line
    assert repr(name) in line


@pytest.mark.parametrize("name", ["P1", "wave gauge 2 (m)", "Höhe_1", "p-1.5m", "T", "time"])
def test_ordinary_names_pass(name):
    assert case_from_dict(_case(name)).probes[1].name == name


def test_isph_check_refuses_a_line_break_in_a_probe_name(tmp_path, isph_cli):
    path = tmp_path / "case.toml"
    path.write_text('name = "t"\n[resolution]\ndx = 0.05\n[time]\nt_end = 1.0\ndt = 1e-3\n'
                    '[[walls]]\nname = "tank"\npoints = [[0, 0.8], [0, 0], [1.0, 0], [1.0, 0.8]]\n'
                    '[[fluid]]\nname = "water"\nmin = [0, 0]\nmax = [1.0, 0.5]\n'
                    '[[probes]]\nname = "G\\n1"\nkind = "wave_gauge"\nx = 0.5\n'
                    '[[probes]]\nname = "a,b"\nkind = "wave_gauge"\nx = 0.5\n')
    out = isph_cli("check", str(path))
    assert out.returncode != 0 and "Traceback" not in out.stderr
    lines = [line for line in (out.stdout + out.stderr).splitlines() if "probes[" in line]
    assert len(lines) == 2
    assert "probes[0].name: the probe name 'G\\n1'" in lines[0] and "probes[1].name: the probe name 'a,b'" in lines[1]
