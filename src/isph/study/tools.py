"""What every study report shares: the report and check records, reading a run's probes, tables.

Public helpers of :mod:`isph.study.reports`, :mod:`isph.study.dam_break_reports` and
:mod:`isph.study.wave_reports` (and of a user's own report); imports no other report module.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis.validation import column_geometry
from ..runtime.io import read_probes
from ..setup.config import Case

#: width of the moving average applied before rise, peak and error, in non-dimensional time
SMOOTHING = 0.1


@dataclass
class ReportCheck:
    name: str
    value: float
    limit: float
    passed: bool
    detail: str = ""


@dataclass
class Report:
    figures: list[Path] = field(default_factory=list)
    tables: list[Path] = field(default_factory=list)
    checks: list[ReportCheck] = field(default_factory=list)
    markdown: str = ""


# ------------------------------------------------------------------------------------------ helpers


def probe_series(run_dir: Path, name: str):
    header, data = read_probes(run_dir)
    if name not in header or not len(data):
        return None
    return data[:, 0], data[:, header.index(name)]


def pressure_units(case: Case, length: str) -> tuple[float, float]:
    """(time unit sqrt(l/g), pressure unit rho0 g l) of a dam break, l = the column's ``height`` or ``width``."""
    _, L, H = column_geometry(case)
    g = float(np.linalg.norm(case.physics.gravity))
    scale = H if length == "height" else L
    return math.sqrt(scale / g), case.physics.rho0 * g * scale


def normalised_series(case: Case, run_dir: Path, probe: str, length: str):
    """(t / time unit, p / pressure unit) of a pressure probe, or None if the run has no such probe."""
    s = probe_series(run_dir, probe)
    if s is None:
        return None
    time_unit, pressure_unit = pressure_units(case, length)
    return s[0] / time_unit, s[1] / pressure_unit


def md_table(header: list[str], rows: list[list]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def write_csv(path: Path, header: list[str], rows: list[list]) -> Path:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)
    return path


def fmt(v, spec=".3f") -> str:
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, spec)


def finished_runs(study, cases, out_dir):
    """(run spec, case, run dir, summary) of every run that left a probe series."""
    for run in study.runs:
        run_dir = Path(out_dir) / "runs" / run.run_id
        if not (run_dir / "probes.csv").is_file():
            continue
        summary = json.loads((run_dir / "summary.json").read_text()) if (run_dir / "summary.json").is_file() else {}
        yield run, cases[run.run_id], run_dir, summary


def checks_markdown(checks: list[ReportCheck]) -> str:
    if not checks:
        return ""
    rows = [[c.name, fmt(c.value), fmt(c.limit), "pass" if c.passed else "FAIL", c.detail] for c in checks]
    return "## Checks\n\n" + md_table(["check", "value", "limit", "result", "detail"], rows) + "\n"



# ------------------------------------------------------------------------------------------ collecting


def collect(study, cases: dict[str, Case], out_dir: Path) -> tuple[Path, Path]:
    """Write ``runs.csv`` (one row per run) and ``series.csv`` (run, time, probe, value) in ``out_dir``."""
    out_dir = Path(out_dir)
    runs_csv, series_csv = out_dir / "runs.csv", out_dir / "series.csv"
    with open(runs_csv, "w", newline="") as fr, open(series_csv, "w", newline="") as fs:
        rw, sw = csv.writer(fr), csv.writer(fs)
        rw.writerow(["run", "case", "scheme", "dx", "n_fluid", "status", "steps", "t_end", "wall_seconds",
                     "ppe_iterations_mean"])
        sw.writerow(["run", "case", "scheme", "dx", "t", "probe", "value"])
        for run in study.runs:
            case = cases[run.run_id]
            run_dir = out_dir / "runs" / run.run_id
            summary: dict[str, Any] = {}
            if (run_dir / "summary.json").is_file():
                summary = json.loads((run_dir / "summary.json").read_text())
            rw.writerow([run.run_id, case.name, case.solver.scheme, f"{case.resolution.dx:g}",
                         summary.get("n_fluid", ""), summary.get("status", "missing"), summary.get("steps", ""),
                         summary.get("t_end", ""), f"{summary.get('wall_seconds', math.nan):.1f}",
                         f"{summary.get('ppe_iterations_mean', math.nan):.1f}"])
            if not (run_dir / "probes.csv").is_file():
                continue
            header, data = read_probes(run_dir)
            for row in data:
                for name, value in zip(header[1:], row[1:]):
                    sw.writerow([run.run_id, case.name, case.solver.scheme, f"{case.resolution.dx:g}",
                                 f"{row[0]:.9g}", name, f"{value:.9g}"])
    return runs_csv, series_csv
