"""What every study report shares: the report and check records, reading a run's probes, tables.

Public helpers of :mod:`isph.study.reports`, :mod:`isph.study.dam_break_reports` and
:mod:`isph.study.wave_reports` (and of a user's own report); imports no other report module.

The paper's rules beside the default: a grid whose ``set`` holds all of
:data:`isph.analysis.validation.PAPER_RULES` (``label = "paper_rules"`` in the built-in studies) is
paired with the default run of the same case, scheme, dx and other overrides (:func:`paper_partners`);
the reports leave it out of their own tables and fits and show it as a second column
(:func:`paper_columns`, :func:`paper_cells`), or "failed at t = ..." where it did not complete.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis.validation import PAPER_RULE_KEYS, PAPER_RULES, column_geometry, run_status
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


def run_metrics(runs, measure) -> list[dict]:
    """``measure(case, run_dir)`` (a dict) of each (run spec, case, run dir, summary) of ``runs``, with the run's
    id, fluid count, wall seconds and status added (keys run, n, wall, status)."""
    out = []
    for run, case, run_dir, summary in runs:
        m = measure(case, run_dir)
        m.update(run=run.run_id, n=int(summary.get("n_fluid", 0)), wall=float(summary.get("wall_seconds", math.nan)),
                 status=summary.get("status", "missing"))
        out.append(m)
    return out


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


# ------------------------------------------------------------------------------------------ the paper's rules

#: overrides in which a paper-rules run may differ from its default run beside the rules (a shorter run)
PAIRING_IGNORES = ("time.t_end",)


def _override_key(override: str) -> str:
    return override.split("=", 1)[0].strip()


def is_paper_rules(run) -> bool:
    """The run (a RunSpec) sets every one of the paper's boundary rules."""
    return all(rule in run.overrides for rule in PAPER_RULES)


def paper_pair_key(run) -> tuple:
    """What a default run and its paper-rules run share: case, scheme, dx and the overrides other than the
    rules and :data:`PAIRING_IGNORES`."""
    others = frozenset(o for o in run.overrides if _override_key(o) not in PAPER_RULE_KEYS + PAIRING_IGNORES)
    return run.case, run.scheme, run.dx, others


def default_runs(study, cases, out_dir):
    """:func:`finished_runs` without the paper-rules runs: what the report's own tables and fits use."""
    return [r for r in finished_runs(study, cases, out_dir) if not is_paper_rules(r[0])]


def paper_partners(study, cases, out_dir) -> dict:
    """{pair key of a default run: (run spec, case, run dir, summary or None)} of every paper-rules run of
    the study, finished or not (a run not yet made has no summary). Only runs whose own overrides leave the
    rules alone are paired (a grid that sets one rule is a variant, not the default)."""
    out = {}
    for run in study.runs:
        if not is_paper_rules(run):
            continue
        run_dir = Path(out_dir) / "runs" / run.run_id
        summary = json.loads((run_dir / "summary.json").read_text()) if (run_dir / "summary.json").is_file() else None
        out[paper_pair_key(run)] = (run, cases[run.run_id], run_dir, summary)
    return out


def partner_of(run, partners: dict):
    """The paper-rules entry paired with the default run ``run`` (a RunSpec), or None (no such run, or ``run``
    itself sets one of the rules)."""
    if any(_override_key(o) in PAPER_RULE_KEYS for o in run.overrides):
        return None
    return partners.get(paper_pair_key(run))


def paired_runs(study, cases, out_dir):
    """(run, case, run dir, summary, paper-rules entry, its status) of every default run that has a
    paper-rules partner (:func:`partner_of`); the status is None when that run completed."""
    partners = paper_partners(study, cases, out_dir)
    for run, case, run_dir, summary in default_runs(study, cases, out_dir):
        entry = partner_of(run, partners)
        if entry is not None:
            yield run, case, run_dir, summary, entry, paper_status(entry)


def paper_status(entry) -> str | None:
    """None if the paper-rules run completed; else 'failed at t = ... s', 'not finished' or 'not run'."""
    return run_status(entry[3] if entry is not None else None)


def paper_columns(names: list[str]) -> list[str]:
    """Each metric's header followed by its paper-rules header."""
    return [h for n in names for h in (n, f"{n}, paper rules")]


def paper_cells(default: list[str], paper: list[str] | None, status: str | None) -> list[str]:
    """Each default value followed by the paper-rules one; every paper-rules cell is ``status`` (e.g.
    'failed at t = 0.283 s') when that run did not complete - a number from an unstable run is not shown."""
    if status is not None or paper is None:
        paper = [status or "not run"] * len(default)
    return [c for pair in zip(default, paper) for c in pair]
