"""The Zhou dam break against its converged 2-D references at P1-P4 (issue 14, point 1): the
metrics, the references' own numbers and the report's checks, on series made by hand."""

import json
import math

import numpy as np
import pytest

from isph.analysis.reference import ZHOU_2D_SENSORS, zhou_2d_reference
from isph.analysis.signals import relative_l2_uniform, window_mean
from isph.analysis.zhou import SENSORS, reference_metrics, sensor_metrics
from isph.setup.cases import load_case
from isph.setup.config import dump_case
from isph.study.dam_break_reports import report_zhou_2d
from isph.study.tools import Report


def test_the_references_hold_the_published_p4_numbers():
    """The data README: at P4 (centred on the experiment's 0.160 m) the 3-5 mean is 0.337 for De
    Courcy, 0.335 and 0.339 for TrixiParticles WCSPH and EDAC - means of the samples. The
    TrixiParticles samples are uniform (time mean = sample mean); De Courcy's digitised points
    are not, and their time mean, which the report uses, is 0.330."""
    for src, mean in (("decourcy", 0.337), ("trixi_wcsph", 0.335), ("trixi_edac", 0.339)):
        t, p = zhou_2d_reference(src, "P4")
        assert np.all(np.diff(t) >= 0)
        inside = (t >= 3.0) & (t <= 5.0)
        assert p[inside].mean() == pytest.approx(mean, abs=0.002), src
    t, p = zhou_2d_reference("decourcy", "P4")
    assert window_mean(t, p, (3.0, 5.0)) == pytest.approx(0.3305, abs=0.001)
    t, p = zhou_2d_reference("trixi_wcsph", "P4")
    assert window_mean(t, p, (3.0, 5.0)) == pytest.approx(0.335, abs=0.002)
    assert set(ZHOU_2D_SENSORS) == set(SENSORS)
    with pytest.raises(ValueError, match="unknown sensor"):
        zhou_2d_reference("decourcy", "P5")


def test_a_window_mean_is_a_time_average_not_a_mean_of_samples():
    t = np.array([0.0, 1.0, 1.1, 1.2, 3.0])  # crowded samples of a ramp: the sample mean is biased
    assert window_mean(t, t, (0.0, 3.0)) == pytest.approx(1.5, rel=1e-6)
    assert math.isnan(window_mean(t, t, (0.0, 4.0)))


def test_the_reference_against_itself_has_no_error_and_a_scaled_copy_is_off_by_the_scale():
    for s in SENSORS:
        t, p = zhou_2d_reference("trixi_wcsph", s)
        ref = reference_metrics(t, p, s)
        same = sensor_metrics(t, p, t, p, s)
        assert same.error < 1e-12
        assert same.mean_35 == pytest.approx(ref.mean_35) and abs(same.rise - ref.rise) < 0.02
        low = sensor_metrics(t, 0.8 * p, t, p, s)
        assert low.mean_35 == pytest.approx(0.8 * ref.mean_35) and low.error == pytest.approx(0.2, abs=0.02)
        late = sensor_metrics(t + 0.5, p, t, p, s)
        assert late.rise - ref.rise == pytest.approx(0.5, abs=0.05)
    # a series that ends before the window has no error (NaN), one that covers it has 0 against itself
    assert math.isnan(relative_l2_uniform([0, 1], [1, 1], [0, 10], [1, 1], (2.0, 3.0)))
    assert relative_l2_uniform([0, 10], [1, 1], [0, 10], [1, 1], (2.0, 3.0)) == 0.0


def _fake_runs(tmp_path, scale_of_dx):
    """Run directories of the Zhou case whose P1-P4 are the TrixiParticles WCSPH curves scaled per dx."""
    runs = []
    for dx, scale in scale_of_dx.items():
        case = load_case("zhou_dam_break", [f"resolution.dx={dx}"])
        d = tmp_path / f"c1ki-dx{dx}"
        d.mkdir()
        (d / "case.toml").write_text(dump_case(case))
        t_star = np.arange(0.0, 7.0, 0.005)
        cols = [zhou_2d_reference("trixi_wcsph", s) for s in SENSORS]
        rho_g_h = 1000.0 * 9.81 * 0.6
        p = [scale * np.interp(t_star, *c) * rho_g_h for c in cols]
        t = t_star * math.sqrt(0.6 / 9.81)
        lines = ["t,P1,P2,P3,P4"] + [",".join(f"{v:.9g}" for v in row) for row in zip(t, *p)]
        (d / "probes.csv").write_text("\n".join(lines) + "\n")
        n_fluid = int(round(1.2 * 0.6 / dx ** 2))
        (d / "summary.json").write_text(json.dumps({"n_fluid": n_fluid}))

        class Run:
            run_id = d.name

        runs.append((Run, case, d, {"n_fluid": n_fluid}))
    return runs


def test_a_run_on_the_converged_curves_passes_and_one_ten_percent_low_fails(tmp_path):
    rep = Report()
    (tmp_path / "a").mkdir()
    text = report_zhou_2d(_fake_runs(tmp_path / "a", {0.02: 1.3, 0.015: 1.15, 0.01: 1.0}), {}, tmp_path, rep)
    names = [c.name for c in rep.checks]
    assert any("P1-P4 means" in n for n in names) and any("falls with N" in n for n in names)
    assert all(c.passed for c in rep.checks), [(c.name, c.value, c.detail) for c in rep.checks]
    assert "C1_KI is the lowest" in text and (tmp_path / "zhou_2d_sensors.csv").exists()
    rep = Report()
    (tmp_path / "b").mkdir()
    report_zhou_2d(_fake_runs(tmp_path / "b", {0.02: 0.95, 0.01: 0.85}), {}, tmp_path, rep)
    means = next(c for c in rep.checks if "P1-P4 means" in c.name)
    assert not means.passed and 0.14 < means.value < 0.2  # 15% low, and WCSPH sits 0-3% off De Courcy
    slope = next(c for c in rep.checks if "falls with N" in c.name)
    assert not slope.passed  # the error grows as N grows
