"""A study's probe series as one netCDF file for xarray (``isph study ... --export nc``).

The study collects its series into ``series.csv`` (one row per run, time and probe; module
:mod:`isph.study.runner`) and its runs into ``runs.csv``. :func:`export_study` turns them into an
:class:`xarray.Dataset` with dimensions ``run``, ``probe`` and ``sample``:

* ``value(run, probe, sample)`` - the probe readings (NaN: dry, or past the run's last sample);
* ``t(run, sample)`` - the simulated time of each sample (s), ``n_samples(run)`` how many there are;
* coordinates ``case``, ``scheme``, ``dx``, ``status``, ``n_fluid`` along ``run`` (from runs.csv) and
  ``kind``, ``unit`` along ``probe`` (from each run's probes.json, else its case.toml).

It is written as netCDF 3 through scipy (``engine="scipy"``), which needs no system library;
``xarray.open_dataset("series.nc")`` reads it back.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from .._version import __version__

FORMATS = ("nc",)


class ExportError(ValueError):
    """A study directory that cannot be exported (no series, unknown format)."""


def _float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return math.nan


def _rows(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def study_dataset(study_dir: Path):
    """The study's series and runs as an :class:`xarray.Dataset` (see the module docstring)."""
    import xarray as xr

    from ..runtime.io import describe_probes

    study_dir = Path(study_dir)
    series_csv = study_dir / "series.csv"
    if not series_csv.is_file():
        raise ExportError(f"{study_dir} holds no series.csv (run the study, or `isph study ... --report-only`)")
    series = _rows(series_csv)
    if not series:
        raise ExportError(f"{series_csv} holds no probe samples: nothing to export")
    runs_meta = {r["run"]: r for r in _rows(study_dir / "runs.csv")} if (study_dir / "runs.csv").is_file() else {}
    runs = list(dict.fromkeys([*runs_meta, *(r["run"] for r in series)]))
    probes = list(dict.fromkeys(r["probe"] for r in series))
    samples: dict[tuple[str, str], list[tuple[float, float]]] = {}
    first: dict[str, dict] = {}
    for r in series:
        samples.setdefault((r["run"], r["probe"]), []).append((_float(r["t"]), _float(r["value"])))
        first.setdefault(r["run"], r)
    n_samples = {run: max((len(samples.get((run, p), ())) for p in probes), default=0) for run in runs}
    width = max(n_samples.values())
    t = np.full((len(runs), width), np.nan)
    value = np.full((len(runs), len(probes), width), np.nan)
    for i, run in enumerate(runs):
        for j, probe in enumerate(probes):
            rows = samples.get((run, probe), [])
            if rows:
                t[i, :len(rows)] = [tv for tv, _ in rows]
                value[i, j, :len(rows)] = [v for _, v in rows]
    kinds: dict[str, set] = {p: set() for p in probes}
    units: dict[str, set] = {p: set() for p in probes}
    for run in runs:
        for name, col in describe_probes(study_dir / "runs" / run).items():
            if name in kinds:
                kinds[name].add(col.get("kind", ""))
                units[name].add(col.get("unit", ""))

    def one(values: set) -> str:
        return " | ".join(sorted(values - {""}))  # a probe name of two kinds in two cases shows both

    def meta(run: str, key: str) -> str:
        return runs_meta.get(run, first.get(run, {})).get(key, "") or ""

    ds = xr.Dataset(
        {
            "value": (("run", "probe", "sample"), value,
                      {"long_name": "probe reading", "units_by_probe": "see the unit coordinate",
                       "comment": "NaN: the probe saw no water, or the run has fewer samples"}),
            "t": (("run", "sample"), t, {"long_name": "simulated time", "units": "s"}),
            "n_samples": ("run", np.array([n_samples[r] for r in runs], dtype=np.int32),
                          {"long_name": "samples of the run"}),
        },
        coords={
            "run": ("run", runs),
            "probe": ("probe", probes),
            "case": ("run", [meta(r, "case") for r in runs]),
            "scheme": ("run", [meta(r, "scheme") for r in runs]),
            "dx": ("run", np.array([_float(meta(r, "dx")) for r in runs]), {"units": "m",
                                                                           "long_name": "particle spacing"}),
            "status": ("run", [meta(r, "status") or "missing" for r in runs]),
            "n_fluid": ("run", np.array([_float(meta(r, "n_fluid")) for r in runs]),
                        {"long_name": "fluid particles at the end (NaN: not recorded)"}),
            "kind": ("probe", [one(kinds[p]) for p in probes]),
            "unit": ("probe", [one(units[p]) for p in probes]),
        },
        attrs={"title": f"isph study {study_dir.name}: probe series", "source": f"isph {__version__}",
               "history": f"exported from {series_csv.name} and runs.csv",
               "Conventions": "value(run, probe, sample) at t(run, sample); one unit per probe"},
    )
    return ds


def export_study(study_dir: Path, fmt: str = "nc", path: Path | None = None) -> Path:
    """Write the study's series (:func:`study_dataset`) as ``fmt``, by default to
    ``study_dir/series.nc``; returns the file written."""
    if fmt not in FORMATS:
        raise ExportError(f"export format {fmt!r} is not one of {', '.join(FORMATS)}")
    ds = study_dataset(study_dir)
    path = Path(path) if path is not None else Path(study_dir) / "series.nc"
    tmp = path.with_name(path.name + ".tmp")
    try:
        ds.to_netcdf(tmp, engine="scipy", format="NETCDF3_64BIT")
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)
    return path
