"""A study's tidy series exported to netCDF that xarray opens (`isph study ... --export nc`)."""

import csv
import json
import math

import numpy as np
import pytest

from isph.runtime.io import probe_columns
from isph.setup.cases import load_case
from isph.setup.config import dump_case
from isph.study.export import ExportError, export_study

xr = pytest.importorskip("xarray")

RUNS = ["run", "case", "scheme", "dx", "n_fluid", "status", "steps", "t_end", "wall_seconds", "ppe_iterations_mean"]


def _study_dir(tmp_path):
    """A study directory as `isph study` leaves it: runs.csv, series.csv (written as isph.study.runner.collect
    writes them) and each run's directory with its case.toml (and probes.json for the first)."""
    a = [(0.0, {"P_bed": 4900.0, "G_mid": 0.5}), (0.01, {"P_bed": 4910.5, "G_mid": math.nan}),
         (0.02, {"P_bed": 4899.25, "G_mid": 0.499})]
    tmp_path.mkdir(exist_ok=True)
    b = [(0.0, {"P_bed": 4800.0, "G_mid": 0.5}), (0.015, {"P_bed": 4801.0, "G_mid": 0.501})]
    with open(tmp_path / "runs.csv", "w", newline="") as fr, open(tmp_path / "series.csv", "w", newline="") as fs:
        rw, sw = csv.writer(fr), csv.writer(fs)
        rw.writerow(RUNS)
        sw.writerow(["run", "case", "scheme", "dx", "t", "probe", "value"])
        for run, scheme, dx, rows in (("still-c1ki-dx0.05", "c1ki", 0.05, a), ("still-mls-dx0.025", "mls", 0.025, b),
                                      ("still-sph-dx0.05", "sph", 0.05, None)):
            status = "completed" if rows else "failed"
            rw.writerow([run, "still_tank", scheme, f"{dx:g}", 200 if rows else "", status, 20, 0.02, "1.0", "2.0"])
            run_dir = tmp_path / "runs" / run
            run_dir.mkdir(parents=True)
            case = load_case("still_tank", [f"resolution.dx={dx}", f"solver.scheme={scheme}"])
            (run_dir / "case.toml").write_text(dump_case(case))
            if scheme == "c1ki":
                (run_dir / "probes.json").write_text(json.dumps(probe_columns(case)))
            for t, values in rows or []:
                for name, v in values.items():
                    sw.writerow([run, "still_tank", scheme, f"{dx:g}", f"{t:.9g}", name, f"{v:.9g}"])
    return tmp_path


def test_a_study_exports_a_netcdf_file_that_xarray_opens(tmp_path):
    path = export_study(_study_dir(tmp_path))
    assert path == tmp_path / "series.nc" and not list(tmp_path.glob("*.tmp"))
    with xr.open_dataset(path) as ds:
        assert dict(ds.sizes) == {"run": 3, "probe": 2, "sample": 3}
        assert list(ds.run.values) == ["still-c1ki-dx0.05", "still-mls-dx0.025", "still-sph-dx0.05"]
        assert list(ds.probe.values) == ["P_bed", "G_mid"]
        assert list(ds.unit.values) == ["Pa", "m"] and list(ds.kind.values) == ["pressure", "wave_gauge"]
        assert list(ds.scheme.values) == ["c1ki", "mls", "sph"]
        assert list(ds.status.values) == ["completed", "completed", "failed"]
        assert ds.dx.values.tolist() == [0.05, 0.025, 0.05] and ds.dx.attrs["units"] == "m"
        assert ds.n_samples.values.tolist() == [3, 2, 0]
        assert ds.t.attrs["units"] == "s"
        c1ki = ds.sel(run="still-c1ki-dx0.05")
        assert c1ki.t.values.tolist() == [0.0, 0.01, 0.02]
        assert c1ki.value.sel(probe="P_bed").values.tolist() == [4900.0, 4910.5, 4899.25]
        assert np.isnan(c1ki.value.sel(probe="G_mid").values[1])  # a dry gauge stays NaN
        mls = ds.sel(run="still-mls-dx0.025")
        assert mls.value.sel(probe="G_mid").values[:2].tolist() == [0.5, 0.501]
        assert np.isnan(mls.t.values[2]) and np.isnan(mls.value.values[:, 2]).all()  # padding past its end
        assert np.isnan(ds.value.sel(run="still-sph-dx0.05")).all() and np.isnan(ds.n_fluid.values[2])
        # a tidy table again, as series.csv had it
        df = ds.value.to_dataframe().dropna()
        assert len(df) == 3 * 2 + 2 * 2 - 1


def test_export_refuses_what_it_cannot_export(tmp_path):
    with pytest.raises(ExportError, match="no series.csv"):
        export_study(tmp_path)
    (tmp_path / "series.csv").write_text("run,case,scheme,dx,t,probe,value\n")
    with pytest.raises(ExportError, match="no probe samples"):
        export_study(tmp_path)
    with pytest.raises(ExportError, match="not one of nc"):
        export_study(_study_dir(tmp_path / "x"), "xlsx")


def test_isph_study_report_only_exports_the_series(tmp_path, isph_cli):
    """Through the command line: a study file whose two runs are the synthetic ones."""
    study = tmp_path / "tiny.toml"
    study.write_text('name = "tiny"\nreport = "probes"\n[[grid]]\ncase = "still_tank"\nscheme = ["c1ki", "mls"]\n'
                     'dx = [0.05]\n')
    out = tmp_path / "out"
    runs = out / "runs"
    for scheme in ("c1ki", "mls"):
        run_dir = runs / f"still_tank-{scheme}-dx0.05"
        run_dir.mkdir(parents=True)
        case = load_case("still_tank", [f"solver.scheme={scheme}", "resolution.dx=0.05"])
        (run_dir / "case.toml").write_text(dump_case(case))
        (run_dir / "probes.csv").write_text("t,P_bed,G_mid\n0,4900,0.5\n0.01,4901,0.5\n")
        (run_dir / "summary.json").write_text(json.dumps({"status": "completed", "n_fluid": 200, "steps": 10}))
    proc = isph_cli("study", str(study), "--out", str(out), "--report-only", "--export", "nc")
    assert proc.returncode == 0, proc.stderr
    assert f"series exported to {out / 'series.nc'}" in proc.stdout
    with xr.open_dataset(out / "series.nc") as ds:
        assert dict(ds.sizes) == {"run": 2, "probe": 2, "sample": 2}
        assert ds.value.sel(run="still_tank-mls-dx0.05", probe="P_bed").values.tolist() == [4900.0, 4901.0]
        assert list(ds.unit.values) == ["Pa", "m"]  # from the runs' case.toml (no probes.json there)
