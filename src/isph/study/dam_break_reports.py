"""The dam-break reports of a finished study: ``probes``, ``impact_pressure``, ``height_series``.

* ``probes``: every probe of every run on one figure per probe.
* ``impact_pressure``: the Zhou et al. (1999) sensor against Buchner's curve - the paper's Fig. 8
  (history per scheme and resolution), Fig. 9 (error against N) and Fig. 7 (snapshots).
* ``height_series``: the paper's Fig. 6 (p / (rho g L) against t sqrt(g/L) per H/L and N) and
  the peak pressure against H/L.
* ``solitary_wave``, ``solitary_impact``: Figs. 10-17, in :mod:`isph.study.wave_reports`.

Definitions (docs/validation.md): a pressure series is first smoothed by a centred moving
average of width 0.1 in non-dimensional time (a sensor and a digitised curve do not resolve
single-step spikes). The *rise* is the first time the smoothed p* reaches half the data's
plateau mean; the *plateau* is the mean p* over 3 <= t* <= 5; the *error* is the relative L2
difference sqrt(sum (p*_sim - p*_exp)^2 / sum p*_exp^2) over the digitised points with
2 <= t* <= 7 (the impact window), the simulated series interpolated at their times.

Runs with the paper's boundary rules (isph.study.tools.paper_partners) are left out of the tables,
fits and checks and shown as a second column beside their default run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..analysis.signals import first_crossing, relative_l2, smooth  # noqa: F401 (the report's definitions)
from ..setup.config import Case
from .tools import (
    SMOOTHING,
    Report,
    ReportCheck,
    checks_markdown,
    default_runs,
    finished_runs,
    fmt,
    md_table,
    normalised_series,
    paired_runs,
    paper_cells,
    paper_columns,
    paper_partners,
    pressure_units,
    probe_series,
    write_csv,
)

#: Zhou impact window and plateau, in t sqrt(g/H)
ERROR_WINDOW = (2.0, 7.0)
PLATEAU_WINDOW = (3.0, 5.0)
#: tolerances of the issue's done-when (the checks printed by the report)
RISE_TOLERANCE = 0.2
PLATEAU_TOLERANCE = 0.15
LINEARITY_TOLERANCE = 0.15
#: the paper's peak p / (rho g L) for H/L = 1, 2, 4 (section 5.1, Fig. 6)
PAPER_PEAKS = {1.0: 0.4, 2.0: 0.8, 4.0: 1.6}
#: times of the paper's Fig. 7 snapshots, t sqrt(g/H)
FIG7_TIMES = (0.0, 3.0, 6.0, 6.75, 9.0, 12.0)




# ------------------------------------------------------------------------------------------ probes


def report_probes(study, cases: dict[str, Case], out_dir: Path) -> Report:
    """Every probe of every run over time, one figure per probe."""
    from .plots import plot_probe_overlay, probe_units

    rep = Report()
    runs = list(finished_runs(study, cases, out_dir))
    names = list(dict.fromkeys(p.name for _, c, _, _ in runs for p in c.probes))
    units = {}
    for _, _, run_dir, _ in runs:
        for name, unit in probe_units(run_dir).items():
            units.setdefault(name, unit)
    for name in names:
        series = []
        for run, case, run_dir, _ in runs:
            s = probe_series(run_dir, name)
            if s is not None:
                series.append((run.run_id, case.solver.scheme, s[0], s[1]))
        rep.figures.append(plot_probe_overlay(series, name, Path(out_dir) / f"probe_{name}.png",
                                              unit=units.get(name, "")))
    return rep


# ------------------------------------------------------------------------------------------ Zhou


@dataclass
class ImpactMetrics:
    run_id: str
    scheme: str
    dx: float
    n_fluid: int
    rise: float
    plateau: float
    error: float
    peak: float
    t_end: float
    wall_seconds: float


def zhou_reference() -> dict:
    """Buchner's P1 curve and the numbers derived from it with the report's definitions."""
    from ..analysis.reference import buchner_pressure

    t, p = buchner_pressure("trixi", "P1")
    m = (t >= PLATEAU_WINDOW[0]) & (t <= PLATEAU_WINDOW[1])
    plateau = float(p[m].mean())
    return {"t": t, "p": p, "plateau": plateau, "rise": first_crossing(t, p, 0.5 * plateau)}


def impact_metrics(run_id: str, case: Case, ts: np.ndarray, ps: np.ndarray, summary: dict,
                   ref: dict) -> ImpactMetrics:
    """Rise, plateau, error and peak of the series p* (ps) against t* (ts) of one run."""
    tg, pg = smooth(ts, ps, SMOOTHING)
    m = (ts >= PLATEAU_WINDOW[0]) & (ts <= PLATEAU_WINDOW[1])
    plateau = float(np.nanmean(ps[m])) if ts[-1] >= PLATEAU_WINDOW[1] else math.nan
    return ImpactMetrics(run_id, case.solver.scheme, case.resolution.dx, int(summary.get("n_fluid", 0)),
                         first_crossing(tg, pg, 0.5 * ref["plateau"]), plateau,
                         relative_l2(tg, pg, ref["t"], ref["p"], ERROR_WINDOW), float(pg.max()),
                         float(ts[-1]), float(summary.get("wall_seconds", math.nan)))


def _impact_row(m: ImpactMetrics, ref: dict) -> list:
    return [m.run_id, m.scheme, f"{m.dx:g}", m.n_fluid, fmt(m.rise, ".2f"), fmt(m.rise - ref["rise"], "+.2f"),
            fmt(m.plateau), fmt(100 * (m.plateau / ref["plateau"] - 1), "+.1f") + "%", fmt(m.error),
            fmt(m.peak, ".2f"), fmt(m.t_end, ".2f"), fmt(m.wall_seconds, ".0f")]


#: the converged references the 2-D comparison reads (isph.analysis.reference.zhou_2d_reference); the first leads
ZHOU_2D_SOURCES = ("decourcy", "trixi_wcsph", "trixi_edac")
#: the done-when of the 2-D comparison: within 10% of the De Courcy means, rise within 0.2, at H/dx >= 60
ZHOU_2D_MEAN_TOLERANCE = 0.10
ZHOU_2D_RISE_TOLERANCE = 0.2
ZHOU_2D_MIN_H_OVER_DX = 60.0
CONSISTENT_SCHEMES = ("sfdi", "mls", "c1ki")


def report_zhou_2d(runs: list, cases: dict[str, Case], out_dir: Path, rep: Report) -> str:
    """The four sensors P1-P4 of every run against the converged 2-D references (isph.analysis.zhou):
    a table per run and sensor, the references' own numbers, the error against N per scheme (the
    paper's Fig. 9 redone against the converged solution), the checks; returns the markdown."""
    from ..analysis import fit_order
    from ..analysis.reference import zhou_2d_reference
    from ..analysis.validation import column_geometry
    from ..analysis.zhou import SENSORS, combined_error, reference_metrics, sensor_metrics
    from .plots import plot_zhou_2d_errors, plot_zhou_2d_histories

    refs = {src: {s: zhou_2d_reference(src, s) for s in SENSORS} for src in ZHOU_2D_SOURCES}
    own = {src: {s: reference_metrics(*refs[src][s], s) for s in SENSORS} for src in ZHOU_2D_SOURCES}
    dc = own["decourcy"]
    rows, per_run, series = [], [], {}
    for run, case, run_dir, summary in runs:
        got = {s: normalised_series(case, run_dir, s, "height") for s in SENSORS}
        if any(v is None for v in got.values()):
            continue  # a run made before the case had the four sensors
        h_over_dx = column_geometry(case)[2] / case.resolution.dx
        metrics = [sensor_metrics(*got[s], *refs["decourcy"][s], s) for s in SENSORS]
        others = {src: [sensor_metrics(*got[s], *refs[src][s], s).error for s in SENSORS]
                  for src in ZHOU_2D_SOURCES[1:]}
        per_run.append((run.run_id, case.solver.scheme, case.resolution.dx, h_over_dx,
                        int(summary.get("n_fluid", 0)), metrics, combined_error(metrics)))
        series[run.run_id] = (case.solver.scheme, case.resolution.dx, got)
        for k, m in enumerate(metrics):
            r = dc[m.sensor]
            rows.append([run.run_id, case.solver.scheme, f"{case.resolution.dx:g}", f"{h_over_dx:.0f}", m.sensor,
                         fmt(m.mean_35), fmt(100 * (m.mean_35 / r.mean_35 - 1), "+.1f") + "%", fmt(m.mean_46),
                         fmt(100 * (m.mean_46 / r.mean_46 - 1), "+.1f") + "%", fmt(m.rise, ".2f"),
                         fmt(m.rise - r.rise, "+.2f"), fmt(m.error), fmt(others["trixi_wcsph"][k]),
                         fmt(others["trixi_edac"][k])])
    if not per_run:
        return ""
    header = ["run", "scheme", "dx (m)", "H/dx", "sensor", "mean 3-5", "vs De Courcy", "mean 4-6", "vs De Courcy",
              "rise t*", "rise - De Courcy", "L2 vs De Courcy", "L2 vs Trixi WCSPH", "L2 vs Trixi EDAC"]
    rep.tables.append(write_csv(Path(out_dir) / "zhou_2d_sensors.csv", header, rows))
    ref_rows = [[src, s, fmt(own[src][s].mean_35), fmt(own[src][s].mean_46), fmt(own[src][s].rise, ".2f")]
                for src in ZHOU_2D_SOURCES for s in SENSORS]
    schemes = list(dict.fromkeys(r[1] for r in per_run))
    slopes = {sc: fit_order([r[4] for r in per_run if r[1] == sc], [r[6] for r in per_run if r[1] == sc])
              for sc in schemes}
    err_rows = [[sc, fmt(slopes[sc], ".2f")] + [f"{r[6]:.3f} (N = {r[4]})" for r in
                                                 sorted((r for r in per_run if r[1] == sc), key=lambda r: r[4])]
                for sc in schemes]
    rep.figures.append(plot_zhou_2d_errors(per_run, slopes, Path(out_dir) / "zhou_2d_error.png"))
    finest = {}
    for r in per_run:
        if r[3] >= ZHOU_2D_MIN_H_OVER_DX - 1e-9 and (r[1] not in finest or r[2] < finest[r[1]][2]):
            finest[r[1]] = r
    rep.figures.append(plot_zhou_2d_histories({sc: series[r[0]] for sc, r in finest.items()}, refs,
                                              Path(out_dir) / "zhou_2d_history.png"))
    for sc in CONSISTENT_SCHEMES:
        if sc in finest:
            run_id, _, dx, hdx, _, metrics, _ = finest[sc]
            dev = max(max(abs(m.mean_35 / dc[m.sensor].mean_35 - 1), abs(m.mean_46 / dc[m.sensor].mean_46 - 1))
                      for m in metrics)
            worst = max(metrics, key=lambda m: max(abs(m.mean_35 / dc[m.sensor].mean_35 - 1),
                                                   abs(m.mean_46 / dc[m.sensor].mean_46 - 1)))
            rep.checks.append(ReportCheck(
                f"{sc}, H/dx = {hdx:.0f}: P1-P4 means (t* 3-5, 4-6) against De Courcy (largest relative deviation)",
                dev, ZHOU_2D_MEAN_TOLERANCE, dev <= ZHOU_2D_MEAN_TOLERANCE,
                f"worst {worst.sensor}: {worst.mean_35:.3f} / {worst.mean_46:.3f} against "
                f"{dc[worst.sensor].mean_35:.3f} / {dc[worst.sensor].mean_46:.3f}"))
            drise = max(abs(m.rise - dc[m.sensor].rise) for m in metrics)
            rep.checks.append(ReportCheck(f"{sc}, H/dx = {hdx:.0f}: rise at P1-P4 against De Courcy (largest "
                                          "abs(t*_sim - t*_ref))", drise, ZHOU_2D_RISE_TOLERANCE,
                                          bool(drise <= ZHOU_2D_RISE_TOLERANCE),
                                          ", ".join(f"{m.sensor} {m.rise:.2f}/{dc[m.sensor].rise:.2f}"
                                                    for m in metrics)))
        if sc in slopes and math.isfinite(slopes[sc]):
            rep.checks.append(ReportCheck(f"{sc}: the error against De Courcy falls with N (fitted slope)",
                                          slopes[sc], 0.0, slopes[sc] < 0.0,
                                          ", ".join(fmt(r[6]) for r in sorted((r for r in per_run if r[1] == sc),
                                                                               key=lambda r: r[4]))))
    lowest = min(finest.values(), key=lambda r: r[6] if math.isfinite(r[6]) else math.inf, default=None)
    verdict = ""
    if lowest is not None:
        ranked = sorted(finest.values(), key=lambda r: r[6] if math.isfinite(r[6]) else math.inf)
        verdict = (f"At the finest resolution the lowest error against De Courcy is {lowest[1]}'s ("
                   + ", ".join(f"{r[1]} {r[6]:.3f}" for r in ranked) + "): C1_KI is "
                   + ("" if lowest[1] == "c1ki" else "not ") + "the lowest.")
    return (
        "## Against the converged 2-D references (sensors P1-P4)\n\n"
        "A 2-D model converges to a 2-D solution, not to the tank, so it is validated first against converged 2-D "
        "simulations of the same dam break (De Courcy et al. 2024, incompressible delta-SPH, H/dx = 400, digitised; "
        "TrixiParticles.jl WCSPH and EDAC, H/dx = 400) at their four 8.4 mm sensors on the downstream wall, centred "
        "6, 30, 60 and 160 mm up. Means over 3 <= t* <= 5 and 4 <= t* <= 6; rise = first t* at which the smoothed "
        "p* reaches half the reference's 3-5 mean; L2 = relative L2 over 2.5 <= t* <= 5.5.\n\n"
        "### The references\n\n" + md_table(["reference", "sensor", "mean 3-5", "mean 4-6", "rise t*"], ref_rows)
        + "\n\n### Every run\n\n" + md_table(header, rows)
        + "\n\n### Error against De Courcy against N (RMS over P1-P4 of the L2; the paper's Fig. 9 redone)\n\n"
        + md_table(["scheme", "slope"] + [f"N{i + 1}" for i in range(max((len(r) - 2 for r in err_rows), default=0))],
                    err_rows) + ("\n\n" + verdict if verdict else "") + "\n")


def report_zhou_paper_rules(study, cases: dict[str, Case], out_dir: Path, ref: dict, rep: Report) -> str:
    """The paper's boundary rules beside the default (isph.study.tools): every default run that has a
    paper-rules run, at P1-P4 against De Courcy and at P against the measurement, each value of the default
    followed by the paper-rules one ('failed at t = ...' where that run did not complete)."""
    from ..analysis.reference import zhou_2d_reference
    from ..analysis.validation import column_geometry
    from ..analysis.zhou import SENSORS, reference_metrics, sensor_metrics

    partners = paper_partners(study, cases, out_dir)
    if not partners:
        return ""
    refs = {s: zhou_2d_reference("decourcy", s) for s in SENSORS}
    dc = {s: reference_metrics(*refs[s], s) for s in SENSORS}

    def at_sensors(case, run_dir):
        got = {s: normalised_series(case, run_dir, s, "height") for s in SENSORS}
        if any(v is None for v in got.values()):
            return None
        out = []
        for s in SENSORS:
            m = sensor_metrics(*got[s], *refs[s], s)
            out.append([fmt(m.mean_35), fmt(100 * (m.mean_35 / dc[s].mean_35 - 1), "+.1f") + "%", fmt(m.mean_46),
                        fmt(100 * (m.mean_46 / dc[s].mean_46 - 1), "+.1f") + "%", fmt(m.rise, ".2f"),
                        fmt(m.error)])
        return out

    def at_p(run_id, case, run_dir, summary):
        series = normalised_series(case, run_dir, "P", "height")
        if series is None:
            return None
        m = impact_metrics(run_id, case, *series, summary, ref)
        return [fmt(m.rise, ".2f"), fmt(m.plateau), fmt(100 * (m.plateau / ref["plateau"] - 1), "+.1f") + "%",
                fmt(m.error), fmt(m.peak, ".2f")]

    rows_2d, rows_p = [], []
    for run, case, run_dir, summary, entry, status in paired_runs(study, cases, out_dir):
        label = [run.run_id, case.solver.scheme, f"{column_geometry(case)[2] / case.resolution.dx:.0f}"]
        mine = at_sensors(case, run_dir)
        theirs = at_sensors(entry[1], entry[2]) if status is None else None
        if mine is not None:
            for k, s in enumerate(SENSORS):
                rows_2d.append(label + [s] + paper_cells(mine[k], theirs[k] if theirs else None, status))
        mine_p = at_p(run.run_id, case, run_dir, summary)
        if mine_p is not None:
            theirs_p = at_p(entry[0].run_id, entry[1], entry[2], entry[3]) if status is None else None
            rows_p.append(label + paper_cells(mine_p, theirs_p, status))
    if not rows_2d and not rows_p:
        return ""
    h2d = ["run", "scheme", "H/dx", "sensor"] + paper_columns(["mean 3-5", "vs De Courcy", "mean 4-6", "vs De Courcy",
                                                               "rise t*", "L2 vs De Courcy"])
    hp = ["run", "scheme", "H/dx"] + paper_columns(["rise t*", "plateau p*", "plateau vs data", "error E", "peak p*"])
    rep.tables.append(write_csv(Path(out_dir) / "zhou_paper_rules_2d.csv", h2d, rows_2d))
    rep.tables.append(write_csv(Path(out_dir) / "zhou_paper_rules_tank.csv", hp, rows_p))
    return ("## The paper's boundary rules beside the default\n\nThe same run with the paper's boundary rules "
            "(Neumann wall rows, p = 0 on surface particles, no shifting, alpha = 0.01); each default value is "
            "followed by the paper-rules one, or by 'failed at t = ...' where that run did not complete.\n\n"
            "### At P1-P4 against De Courcy\n\n" + md_table(h2d, rows_2d)
            + "\n\n### At P against Buchner's measurement\n\n" + md_table(hp, rows_p) + "\n\n")


def report_impact_pressure(study, cases: dict[str, Case], out_dir: Path) -> Report:
    """Paper Figs. 7-9 for the Zhou et al. (1999) dam break."""
    from ..analysis import fit_order
    from .plots import plot_impact_errors, plot_impact_histories, plot_snapshot_panels

    out_dir = Path(out_dir)
    rep = Report()
    ref = zhou_reference()
    metrics, histories, low = [], [], []
    for run, case, run_dir, summary in default_runs(study, cases, out_dir):
        series = normalised_series(case, run_dir, "P", "height")
        if series is None:
            continue
        mt = impact_metrics(run.run_id, case, *series, summary, ref)
        metrics.append(mt)
        histories.append((mt, *series))
        lower = normalised_series(case, run_dir, "P_low", "height")
        if lower is not None:
            low.append(impact_metrics(run.run_id, case, *lower, summary, ref))
    header = ["run", "scheme", "dx (m)", "N", "rise t*", "rise - data", "plateau p*", "plateau vs data",
              "error E", "peak p*", "t* reached", "wall s"]
    rows = [_impact_row(m, ref) for m in metrics]
    rep.tables.append(write_csv(out_dir / "impact_pressure.csv", header, rows))
    schemes = list(dict.fromkeys(m.scheme for m in metrics))
    orders = {s: fit_order([m.n_fluid for m in metrics if m.scheme == s],
                             [m.error for m in metrics if m.scheme == s]) for s in schemes}
    if histories:
        rep.figures.append(plot_impact_histories(histories, ref, out_dir / "impact_pressure_history.png"))
        rep.figures.append(plot_impact_errors(metrics, orders, out_dir / "impact_pressure_error.png"))
    finest_c1ki = min((m for m in metrics if m.scheme == "c1ki"), key=lambda m: m.dx, default=None)
    tank_note = ""
    if finest_c1ki is not None:
        run_dir = out_dir / "runs" / finest_c1ki.run_id
        units = pressure_units(cases[finest_c1ki.run_id], "height")
        rep.figures.append(plot_snapshot_panels(run_dir, FIG7_TIMES, *units,
                                                out_dir / "impact_pressure_snapshots.png",
                                                f"{finest_c1ki.run_id}: p / (rho g H)", "t sqrt(g/H)"))
        # against the measurement: shown, not a check - the 2-D limit is not the tank (report_zhou_2d)
        tank_note = (f"c1ki at dx = {finest_c1ki.dx:g} against the measurement: rise {finest_c1ki.rise:.2f} "
                     f"(data {ref['rise']:.2f}, {finest_c1ki.rise - ref['rise']:+.2f}), plateau "
                     f"{finest_c1ki.plateau:.3f} (data {ref['plateau']:.3f}, "
                     f"{100 * (finest_c1ki.plateau / ref['plateau'] - 1):+.0f}%); the converged 2-D references read "
                     "about the same as isph here, not the measurement.")
    order_rows = [[s, fmt(orders[s], ".2f")] + [fmt(m.error) for m in sorted(
        (m for m in metrics if m.scheme == s), key=lambda m: m.n_fluid)] for s in schemes]
    low_rows = [_impact_row(m, ref)[:9] for m in low]
    low_md = ("\n\n### The shifted probe some codes use (P_low: the same 0.09 m sensor 0.045 m lower, centre 0.115 m; "
              "not the experiment's position), against the same measurement\n\n"
              + md_table(header[:9], low_rows)) if low_rows else ""
    markdown_2d = report_zhou_2d(default_runs(study, cases, out_dir), cases, out_dir, rep)
    markdown_paper = report_zhou_paper_rules(study, cases, out_dir, ref, rep)
    rep.markdown = markdown_2d + "\n" + markdown_paper + (
        f"## Against the tank: Buchner's measurement at the experiment's sensor (probe P)\n\nA measurement, "
        f"not a 2-D solution: every converged 2-D code reads about 40% below it at this sensor (above). "
        f"Data: Buchner (2002) P1, digitised; plateau mean "
        f"{ref['plateau']:.3f}, rise (half the plateau) at t* = {ref['rise']:.2f}. Error E: relative L2 over "
        f"{ERROR_WINDOW[0]:g} <= t* <= {ERROR_WINDOW[1]:g}; series smoothed over {SMOOTHING:g} in t*.\n\n"
        + md_table(header, rows) + "\n\n### Error against N (fitted slope of log E against log N)\n\n"
        + md_table(["scheme", "slope"] + [f"N{i + 1}" for i in range(max((len(r) - 2 for r in order_rows),
                                                                           default=0))], order_rows)
        + ("\n\n" + tank_note if tank_note else "") + low_md + "\n\n" + checks_markdown(rep.checks))
    return rep


# ------------------------------------------------------------------------------------------ H/L series


#: the H/L series' sensors (docs/validation.md): the fixed 0.1 m sensor of the first round, and sensors placed
#: by H - 0.2, 0.25, 0.3 H up the right wall and 0.6 H up the left
HEIGHT_SENSORS = {"P": "right wall, 0.1 m (fixed)", "R20": "right wall, 0.2 H", "R25": "right wall, 0.25 H",
                  "R30": "right wall, 0.3 H", "L60": "left wall, 0.6 H"}
#: the paper's peaks are matched within this (relative), and a line through 0 within LINEARITY_TOLERANCE
PAPER_PEAK_TOLERANCE = 0.15


def _height_entry(run, case, run_dir, summary, sensor):
    from ..analysis.validation import column_geometry

    series = normalised_series(case, run_dir, sensor, "width")
    if series is None:
        return None
    _, L, H = column_geometry(case)
    ts, ps = series
    tg, pg = smooth(ts, ps, SMOOTHING)
    return dict(run=run.run_id, sensor=sensor, ratio=round(H / L, 6), dx=case.resolution.dx,
                n=int(summary.get("n_fluid", 0)), t=ts, p=ps, peak=float(pg.max()),
                t_peak=float(tg[int(np.argmax(pg))]), wall=float(summary.get("wall_seconds", math.nan)))


def _height_entries(study, cases, out_dir, sensor):
    entries = [_height_entry(*r, sensor) for r in default_runs(study, cases, out_dir)]
    return [e for e in entries if e is not None]


def _height_paper_rules(study, cases, out_dir, rep: Report) -> str:
    """Each sensor's peak and its time beside the paper-rules run of the same H/L and dx."""
    rows = []
    for run, case, run_dir, summary, entry, status in paired_runs(study, cases, out_dir):
        for sensor in HEIGHT_SENSORS:
            mine = _height_entry(run, case, run_dir, summary, sensor)
            if mine is None:
                continue
            theirs = _height_entry(*entry, sensor) if status is None else None
            rows.append([run.run_id, sensor, f"{mine['ratio']:g}", f"{mine['dx']:.4g}", mine["n"]] + paper_cells(
                [fmt(mine["peak"]), fmt(mine["t_peak"], ".2f")],
                [fmt(theirs["peak"]), fmt(theirs["t_peak"], ".2f")] if theirs else None, status)
                + [fmt(PAPER_PEAKS.get(mine["ratio"]), ".1f")])
    if not rows:
        return ""
    header = ["run", "sensor", "H/L", "dx (m)", "N"] + paper_columns(["peak p/(rho g L)", "at t sqrt(g/L)"]) + ["paper"]
    rep.tables.append(write_csv(Path(out_dir) / "height_series_paper_rules.csv", header, rows))
    return ("### The paper's boundary rules beside the default\n\nThe same run with Neumann wall rows, p = 0 on "
            "surface particles, no shifting and alpha = 0.01 ('failed at t = ...' where it did not complete).\n\n"
            + md_table(header, rows) + "\n")


def _linearity(finest: dict) -> tuple[float, float]:
    """(slope of the least-squares line through 0 of peak against H/L, largest relative deviation from it)."""
    if len(finest) < 2:
        return math.nan, math.nan
    r = np.array(sorted(finest))
    pk = np.array([finest[k]["peak"] for k in r])
    slope = float((r * pk).sum() / (r * r).sum())
    return slope, float(np.abs(pk / (slope * r) - 1.0).max())


def report_height_series(study, cases: dict[str, Case], out_dir: Path) -> Report:
    """Paper Fig. 6: p / (rho g L) against t sqrt(g/L) per H/L and N; peak against H/L, at every
    sensor of the series; which sensor (if any) gives the paper's 0.4 / 0.8 / 1.6 and a line."""
    from .plots import plot_height_series

    out_dir = Path(out_dir)
    rep = Report()
    header = ["run", "sensor", "H/L", "dx (m)", "N", "peak p/(rho g L)", "at t sqrt(g/L)", "paper",
              "peak p/(rho g H)", "wall s"]
    rows, verdicts, summary_rows = [], [], []
    for sensor, where in HEIGHT_SENSORS.items():
        entries = _height_entries(study, cases, out_dir, sensor)
        if not entries:
            continue
        rows += [[e["run"], sensor, f"{e['ratio']:g}", f"{e['dx']:.4g}", e["n"], fmt(e["peak"]),
                  fmt(e["t_peak"], ".2f"), fmt(PAPER_PEAKS.get(e["ratio"]), ".1f"), fmt(e["peak"] / e["ratio"]),
                  fmt(e["wall"], ".0f")] for e in sorted(entries, key=lambda e: (e["ratio"], e["n"]))]
        finest = {}
        for e in entries:
            if e["ratio"] not in finest or e["dx"] < finest[e["ratio"]]["dx"]:
                finest[e["ratio"]] = e
        slope, dev = _linearity(finest)
        paper_dev = max((abs(finest[r]["peak"] / PAPER_PEAKS[r] - 1.0) for r in finest if r in PAPER_PEAKS),
                        default=math.nan)
        at_start = all(finest[r]["t_peak"] < 0.2 for r in finest)
        matches = (math.isfinite(paper_dev) and paper_dev <= PAPER_PEAK_TOLERANCE and math.isfinite(dev)
                   and dev <= LINEARITY_TOLERANCE and len(finest) == 3)
        summary_rows.append([sensor, where] + [fmt(finest[r]["peak"]) if r in finest else "-" for r in (1.0, 2.0, 4.0)]
                            + [fmt(100 * paper_dev, ".0f") + "%", fmt(100 * dev, ".0f") + "%",
                               "yes" + (" (its peak is the hydrostatic start, t = 0: no impact)" if at_start else "")
                               if matches else "no"])
        if matches:
            verdicts.append((sensor, where, at_start))
        if sensor == "P":
            rep.figures.extend(plot_height_series(entries, slope, PAPER_PEAKS, out_dir))
    rep.tables.append(write_csv(out_dir / "height_series.csv", header, rows))
    impact = [v for v in verdicts if not v[2]]
    if impact:
        verdict = ("Reproduces the paper's 0.4 / 0.8 / 1.6 within 15% and a line within 15%: "
                   + ", ".join(f"{s} ({w})" for s, w, _ in impact) + ". Assumption: the paper's lost sensor was there.")
    elif verdicts:
        verdict = ("Only " + ", ".join(f"{s} ({w})" for s, w, _ in verdicts) + " gives the paper's numbers, and "
                   "there they are the hydrostatic pressure of the column at t = 0 (0.4 H rho g), not an impact: no "
                   "impact sensor of the series reproduces the paper's 0.4 / 0.8 / 1.6. The paper's sensor (its "
                   "height and wall were lost with the text) is therefore not identified.")
    else:
        verdict = ("No sensor reproduces the paper's 0.4 / 0.8 / 1.6 within 15% and a line within 15%; the paper's "
                   "sensor (its height and wall were lost with the text) is not identified.")
    rep.markdown = (
        "## Dam-break series H/L = 1, 2, 4\n\nPeak: maximum of p / (rho g L) at each sensor after a moving average of "
        f"{SMOOTHING:g} in t sqrt(g/L). The paper's text lost its sensor's height and wall; the series is read at "
        "five sensors: the fixed 0.1 m one of the first round (shown, no check: a fixed height cannot give a peak "
        "linear in H) and four placed by H.\n\n### Which sensor gives the paper's peaks (finest resolution)\n\n"
        + md_table(["sensor", "where", "H/L = 1", "H/L = 2", "H/L = 4", "largest deviation from the paper",
                     "from a line through 0", "matches"], summary_rows)
        + "\n\n" + verdict + "\n\n### Every run and sensor\n\n" + md_table(header, rows) + "\n\n"
        + _height_paper_rules(study, cases, out_dir, rep))
    return rep
