"""The reports a study can ask for (``report = ...`` in the study file), by name.

* ``probes``: every probe of every run on one figure per probe.
* ``impact_pressure``: the Zhou et al. (1999) sensors against the converged 2-D references and
  Buchner's measurement - the paper's Figs. 7-9 (:mod:`isph.study.dam_break_reports`).
* ``height_series``: the paper's Fig. 6 (:mod:`isph.study.dam_break_reports`).
* ``solitary_wave``, ``solitary_impact``: Figs. 10-17 (:mod:`isph.study.wave_reports`).
* ``solitary_convergence``: the solitary crest against d/dx, dt and alpha (:mod:`isph.study.wave_convergence`).

A report is a function ``(study, cases, out_dir) -> Report`` (:mod:`isph.study.tools`); adding one
is a function and a line in ``REPORTS``.
"""

from __future__ import annotations

import math
from pathlib import Path

from ..setup.config import Case
from .dam_break_reports import report_height_series, report_impact_pressure, report_probes
from .tools import Report, collect, finished_runs, fmt, md_table
from .wave_convergence import report_solitary_convergence
from .wave_reports import report_solitary_impact, report_solitary_wave

REPORTS = {"probes": report_probes, "impact_pressure": report_impact_pressure,
           "height_series": report_height_series, "solitary_wave": report_solitary_wave,
           "solitary_impact": report_solitary_impact, "solitary_convergence": report_solitary_convergence}


def write_report(study, cases: dict[str, Case], out_dir: Path) -> Report:
    """Make the study's report and write ``report.md`` beside it."""
    out_dir = Path(out_dir)
    collect(study, cases, out_dir)
    rep = REPORTS[study.report](study, cases, out_dir)
    runs_md = []
    for run, case, run_dir, summary in finished_runs(study, cases, out_dir):
        runs_md.append([run.run_id, summary.get("n_fluid", "-"), summary.get("status", "missing"),
                        summary.get("steps", "-"), fmt(summary.get("wall_seconds", math.nan), ".0f")])
    text = (f"# Study {study.name}\n\n{study.description}\n\n## Runs\n\n"
            + md_table(["run", "N fluid", "status", "steps", "wall s"], runs_md) + "\n\n" + rep.markdown + "\n"
            + "Figures: " + ", ".join(p.name for p in rep.figures) + "\n")
    (out_dir / "report.md").write_text(text)
    return rep
