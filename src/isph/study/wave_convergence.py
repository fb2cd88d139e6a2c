"""Study report ``solitary_convergence``: the solitary wave's crest against the resolution d/dx, the
time step dt and the weight alpha of the density-invariance source (issue 14 point 4;
docs/validation.md, "Time step, surface rule and the density-invariance weight").

Each run is described by what sets its crest loss: d/dx, dt, alpha, the surface-pressure rule and
tau = dt / alpha, the relaxation time of the density-invariance source (it removes the fraction
alpha of the kernel-sum density error each step; docs/method.md §4.3). Checks:

* time convergence: runs that differ only in dt keep the same crest at their farthest common gauge,
  within TIME_CONVERGED points of A (shown for every such family; a check for the alpha = 0 ones,
  which the report claims are converged);
* the crest after 25 m at the finest d/dx that reached G25 is at least CREST_25M of A, and the
  crest celerity of that run is within CELERITY_TOLERANCE of sqrt(g (d + A)).
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

from ..setup.config import Case
from .plots import _save, plt
from .tools import Report, ReportCheck, checks_markdown, finished_runs, fmt, md_table, run_metrics, write_csv
from .wave_reports import _kept, wave_metrics

#: issue 14's done-when: crest after 25 m, celerity error
CREST_25M = 0.95
CELERITY_TOLERANCE = 0.01
#: two runs differing only in dt are converged in time when their crests differ by less (fraction of A)
TIME_CONVERGED = 0.002


def _describe(case: Case) -> dict:
    alpha = case.solver.ppe.alpha
    return {"dt": case.time.dt, "alpha": alpha, "surface": case.solver.free_surface.pressure,
            "tau": case.time.dt / alpha if alpha > 0 else math.inf, "tank": case.name}


def _family(m: dict) -> tuple:
    """What a run shares with the runs it differs from in dt only."""
    return (m["tank"], round(m["d_over_dx"], 6), m["alpha"], m["surface"])


def _common_gauge(ms: list[dict]) -> str | None:
    """The farthest gauge whose crest passed in every run of ms."""
    names = [n for n, g in sorted(ms[0]["gauges"].items(), key=lambda kv: -kv[1]["x"])]
    return next((n for n in names if all(math.isfinite(_kept(m, n)) for m in ms)), None)


def _time_families(metrics: list[dict], rep: Report) -> list[list]:
    """Rows (family, dts, gauge, crests, spread) of the runs that differ only in dt; checks for alpha = 0."""
    families = defaultdict(list)
    for m in metrics:
        families[_family(m)].append(m)
    rows = []
    for (tank, ratio, alpha, surface), ms in families.items():
        if len({m["dt"] for m in ms}) < 2:
            continue
        ms.sort(key=lambda m: -m["dt"])
        gauge = _common_gauge(ms)
        if gauge is None:
            continue
        kept = [_kept(m, gauge) for m in ms]
        spread = max(kept) - min(kept)
        label = f"{tank}, d/dx = {ratio:.3g}, alpha = {alpha:g}, surface {surface}"
        rows.append([label, " / ".join(f"{m['dt']:g}" for m in ms), gauge,
                     " / ".join(f"{100 * k:.2f}" for k in kept), f"{100 * spread:.2f}"])
        if alpha == 0:
            rep.checks.append(ReportCheck(f"converged in dt without density invariance ({label}, {gauge})", spread,
                                          TIME_CONVERGED, bool(spread < TIME_CONVERGED),
                                          "crest spread over dt, fraction of A"))
    return rows


def plot_crests(metrics: list[dict], path: Path) -> Path:
    """Crest height along the tank, one line per run, labelled by what sets the loss."""
    fig, ax = plt.subplots(figsize=(11, 4.8))
    for m in sorted(metrics, key=lambda m: (m["alpha"], m["d_over_dx"], -m["dt"])):
        gs = sorted((g for g in m["gauges"].values() if math.isfinite(g["time"])), key=lambda g: g["x"])
        ls = "-" if m["alpha"] == 0 else "--"
        ax.plot([g["x"] for g in gs], [100 * g["height"] / m["A"] for g in gs], "o" + ls, ms=3, lw=1,
                label=f"d/dx = {m['d_over_dx']:.3g}, dt = {m['dt']:g}, alpha = {m['alpha']:g}, p_s {m['surface']}")
    ax.axhline(100 * CREST_25M, color="0.5", ls=":", lw=1, label=f"{100 * CREST_25M:.0f} % of A")
    ax.set_xlabel("gauge x (m)")
    ax.set_ylabel("crest height (% of A)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6.5, loc="center left", bbox_to_anchor=(1.01, 0.5))  # beside the axes: no line hidden
    return _save(fig, path)


def report_solitary_convergence(study, cases: dict[str, Case], out_dir: Path) -> Report:
    out_dir = Path(out_dir)
    rep = Report()
    metrics = run_metrics(list(finished_runs(study, cases, out_dir)),
                          lambda case, run_dir: {**wave_metrics(case, run_dir), **_describe(case)})
    gauge_names = list(dict.fromkeys(n for m in metrics for n in m["gauges"]))
    header = (["run", "d/dx", "dt (s)", "alpha", "tau = dt/alpha (s)", "surface p"]
              + [f"{n} (% A)" for n in gauge_names] + ["celerity vs sqrt(g(d+A))", "status", "wall s"])
    rows = [[m["run"], f"{m['d_over_dx']:.3g}", f"{m['dt']:g}", f"{m['alpha']:g}", fmt(m["tau"], ".3g"), m["surface"]]
            + [fmt(100 * _kept(m, n), ".2f") for n in gauge_names]
            + [fmt(m["celerity"] / m["c_theory"] - 1, "+.2%"), m["status"], fmt(m["wall"], ".0f")] for m in metrics]
    rep.tables.append(write_csv(out_dir / "solitary_convergence.csv", header, rows))
    time_rows = _time_families(metrics, rep)
    far = [m for m in metrics if math.isfinite(_kept(m, "G25"))]
    if far:
        best = min(far, key=lambda m: (m["dx"], m["alpha"]))
        kept = _kept(best, "G25")
        rep.checks.append(ReportCheck(f"crest after 25 m (G25 / A), {best['run']}", kept, CREST_25M,
                                      bool(kept >= CREST_25M), "at least"))
        rel = abs(best["celerity"] / best["c_theory"] - 1)
        rep.checks.append(ReportCheck(f"celerity vs sqrt(g (d + A)) = {best['c_theory']:.4f} m/s, {best['run']}", rel,
                                      CELERITY_TOLERANCE, bool(rel <= CELERITY_TOLERANCE),
                                      f"fit over the gauges at x >= 5 m: {best['celerity']:.4f} m/s"))
    if metrics:
        rep.figures.append(plot_crests(metrics, out_dir / "solitary_convergence.png"))
    rep.markdown = (
        "## Solitary wave: crest against d/dx, dt and alpha\n\nCrest: maximum of each gauge after a 0.1 s moving "
        "average, per cent of A. tau = dt / alpha is the relaxation time of the density-invariance source.\n\n"
        + md_table(header, rows) + "\n\n### Runs that differ only in dt\n\n"
        + (md_table(["family", "dt (s)", "gauge", "crest (% A)", "spread (points)"], time_rows) if time_rows
           else "(none)") + "\n\n" + checks_markdown(rep.checks))
    return rep
