"""Study reports of the solitary-wave cases (paper sections 5.2-5.3, Figs. 10-17).

* ``solitary_wave``: crest height at the gauges along the tank (per cent of A), crest celerity
  against sqrt(g (d + A)), surface profiles against the Boussinesq wave at several times
  (Fig. 10) and the profile error at t = 15.32 s against d/dx (Fig. 11); the effect of
  particle shifting and of the surface pressure rule on the height decay (labelled runs).
* ``solitary_impact``: gauge elevations Set1/Set2 and dynamic wall pressures P1/P2 for each
  wall angle (Figs. 13-16), the run-up snapshot at t = 6 s (Fig. 17), the maximum run-up and
  the peak pressures; checks that the 120-degree wall reflects a lower wave at Set2.

Measures are defined in :mod:`isph.analysis.solitary`. Runs with the paper's boundary rules
(isph.study.tools.paper_partners) are shown as a second column beside their default run only.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np  # noqa: E402

from ..analysis.solitary import celerity, crest, moving_average, profile_error, surface_profile  # noqa: E402
from ..setup.config import Case  # noqa: E402
from ..setup.motion import GoringSolitary  # noqa: E402
from .plots import (
    _save,  # noqa: E402
    plt,  # noqa: E402 (figures without pyplot: the user's backend is left alone)
)
from .tools import (
    Report,
    ReportCheck,
    checks_markdown,
    default_runs,
    fmt,
    md_table,
    paired_runs,
    paper_cells,
    paper_columns,
    paper_partners,
    paper_status,
    partner_of,
    probe_series,
    run_metrics,
    write_csv,
)

#: the paper's profile-error time (Fig. 11)
ERROR_TIME = 15.32
#: Fig. 10 times
PROFILE_TIMES = (5.0, 10.0, 15.32)
#: done-when of issue 5: crest kept after 15 m, celerity error
CREST_KEPT_MIN = 0.90
CELERITY_TOLERANCE = 0.03


def _piston_law(case: Case) -> GoringSolitary:
    g = float(np.hypot(*case.physics.gravity))
    for w in case.walls:
        if w.motion.law == "goring_solitary":
            return GoringSolitary(w.motion.wave_height, w.motion.depth, g)
    raise ValueError(f"{case.name}: no goring_solitary wall")


def _gauges(case: Case, kind: str = "wave_gauge"):
    return [(p.name, p.x) for p in case.probes if p.kind == kind]


def _frame_at(run_dir: Path, t: float):
    """(time, fluid positions, fluid pressure, all points, kinds) of the snapshot nearest t."""
    import meshio

    from ..runtime.io import read_pvd

    frames = read_pvd(run_dir)
    if not frames:
        return None
    got, path = min(frames, key=lambda f: abs(f[0] - t))
    mesh = meshio.read(path)
    kind = mesh.point_data["kind"]
    return got, mesh.points[kind == 0, :2], mesh.point_data["p"][kind == 0], mesh.points[:, :2], kind


@functools.lru_cache(maxsize=None)
def _reference_solver(name: str):
    """The solver settings of the built-in case ``name`` (``solitary_wave`` for a case that is not built in)."""
    from ..setup.cases import builtin_cases, load_case

    return load_case(name if name in builtin_cases() else "solitary_wave").solver


def variant(case: Case) -> str:
    """What a run changes against its built-in case's settings: '' (the case's defaults), 'shifting',
    'surface p = 0' / 'surface extrapolated', 'alpha = ...' (the density-invariance weight). A case that is
    not built in is compared with the settings of ``solitary_wave``."""
    ref = _reference_solver(case.name)
    sol = case.solver
    parts = []
    if sol.shifting.enabled != ref.shifting.enabled:
        parts.append("shifting" if sol.shifting.enabled else "no shifting")
    if sol.free_surface.pressure != ref.free_surface.pressure:
        parts.append("surface p = 0" if sol.free_surface.pressure == "zero" else f"surface {sol.free_surface.pressure}")
    if sol.ppe.alpha != ref.ppe.alpha:
        parts.append(f"alpha = {sol.ppe.alpha:g}")
    return ", ".join(parts)


def _label(case: Case) -> str:
    law = _piston_law(case)
    extra = variant(case)
    return f"d/dx = {law.depth / case.resolution.dx:.3g}" + (f", {extra}" if extra else "")


# ------------------------------------------------------------------------------------------ propagation


def wave_metrics(case: Case, run_dir: Path) -> dict:
    """Crest heights and times at the gauges, celerity, and the profile error at ERROR_TIME."""
    law = _piston_law(case)
    out = {"dx": case.resolution.dx, "d_over_dx": law.depth / case.resolution.dx, "A": law.wave_height,
           "c_theory": law.celerity, "variant": variant(case), "label": _label(case), "gauges": {}}
    for name, x in _gauges(case):
        s = probe_series(run_dir, name)
        if s is None:
            continue
        h, tc = crest(*s)
        # a crest still rising at the end of the record has not passed the gauge, and a gauge that
        # never rose above half the wave height has seen no crest (the run has not got there)
        passed = tc < s[0][-1] - 0.3 and h > 0.5 * law.wave_height
        out["gauges"][name] = {"x": x, "height": h if passed else math.nan, "time": tc if passed else math.nan}
    formed = [g for g in out["gauges"].values() if g["x"] >= 5.0 and math.isfinite(g["time"])]
    out["celerity"] = celerity([g["x"] for g in formed], [g["time"] for g in formed])
    fr = _frame_at(run_dir, ERROR_TIME)
    if fr is not None and abs(fr[0] - ERROR_TIME) < 0.01:
        x, eta = surface_profile(fr[1], case.resolution.dx, law.depth, 0.0, 30.0)
        out["profile"] = profile_error(x, eta, law, fr[0])
    return out


def _kept(m: dict, name: str) -> float:
    g = m["gauges"].get(name)
    return g["height"] / m["A"] if g and math.isfinite(g["time"]) else math.nan


def plot_profiles(entries, path: Path) -> Path:
    """Fig. 10: eta / A against x near the crest at PROFILE_TIMES, one curve per run."""
    fig, axes = plt.subplots(len(PROFILE_TIMES), 1, figsize=(10, 2.6 * len(PROFILE_TIMES)), squeeze=False)
    for ax, t in zip(axes[:, 0], PROFILE_TIMES):
        law = None
        for run_id, case, run_dir, _ in entries:
            fr = _frame_at(run_dir, t)
            if fr is None or abs(fr[0] - t) > 0.01:
                continue
            law = _piston_law(case)
            x, eta = surface_profile(fr[1], case.resolution.dx, law.depth, 0.0, 30.0)
            ax.plot(x, eta / law.wave_height, lw=1.0, label=_label(case))
        if law is not None:
            xc = law.celerity * (t - law.t0) + law.displacement(law.t0)
            xs = np.linspace(xc - 5, xc + 5, 800)
            ax.plot(xs, law.surface(xs, t) / law.wave_height, "k--", lw=1.2, label="Boussinesq (analytical)")
            ax.set_xlim(xc - 5, xc + 5)
        ax.set_title(f"t = {t:g} s", fontsize=9)
        ax.set_ylabel("eta / A")
        ax.set_ylim(-0.2, 1.25)
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:  # a panel with no frame at t (the run failed before) has none
            ax.legend(fontsize=7, loc="upper left")
    axes[-1, 0].set_xlabel("x (m)")
    return _save(fig, path)


def plot_profile_error(metrics, path: Path) -> Path:
    """Fig. 11: profile error at ERROR_TIME against d/dx (the runs with the default settings)."""
    fig, ax = plt.subplots(figsize=(6, 4))
    ms = sorted((m for m in metrics if "profile" in m and not m["variant"]), key=lambda m: m["d_over_dx"])
    r = [m["d_over_dx"] for m in ms]
    ax.loglog(r, [m["profile"]["E"] for m in ms], "o-", label="E: analytical crest at c (t - t0) + xi(t0)")
    ax.loglog(r, [m["profile"]["E_shape"] for m in ms], "s--", label="E_shape: profile moved onto the crest")
    ax.set_xlabel("d / dx")
    ax.set_ylabel(f"mean |eta - eta_ana| / A at t = {ERROR_TIME:g} s")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_crest_decay(metrics, path: Path) -> Path:
    """Crest height at each gauge (per cent of A) along the tank, per run."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for m in metrics:
        gs = sorted((g for g in m["gauges"].values() if math.isfinite(g["time"])), key=lambda g: g["x"])
        ax.plot([g["x"] for g in gs], [100 * g["height"] / m["A"] for g in gs], "o-", label=m["label"])
    ax.axhline(100 * CREST_KEPT_MIN, color="0.5", ls=":", lw=1, label=f"{100 * CREST_KEPT_MIN:.0f} % of A")
    ax.set_xlabel("gauge x (m)")
    ax.set_ylabel("crest height (% of A)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_gauges(entries, path: Path) -> Path:
    """Gauge elevations against time with the analytical wave passing each gauge."""
    names = list(dict.fromkeys(n for _, c, _, _ in entries for n, _ in _gauges(c)))
    fig, axes = plt.subplots(len(names), 1, figsize=(9, 1.9 * len(names)), sharex=True, squeeze=False)
    for ax, name in zip(axes[:, 0], names):
        law, x = None, None
        for run_id, case, run_dir, _ in entries:
            s = probe_series(run_dir, name)
            if s is None:
                continue
            law = _piston_law(case)
            x = dict(_gauges(case))[name]
            ax.plot(s[0], s[1] / law.wave_height, lw=0.9, label=_label(case))
        if law is not None:
            ts = np.linspace(0, max(e[1].time.t_end for e in entries), 2000)
            ax.plot(ts, law.surface(x, ts) / law.wave_height, "k--", lw=1.0, label="Boussinesq")
        ax.set_ylabel(f"{name}: eta / A", fontsize=8)
        ax.set_ylim(-0.2, 1.25)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, loc="upper left")
    axes[-1, 0].set_xlabel("t (s)")
    return _save(fig, path)


def report_solitary_wave(study, cases: dict[str, Case], out_dir: Path) -> Report:
    out_dir = Path(out_dir)
    rep = Report()
    runs = default_runs(study, cases, out_dir)
    entries = [(run.run_id, case, run_dir, summary) for run, case, run_dir, summary in runs]
    metrics = run_metrics(runs, wave_metrics)
    gauge_names = list(dict.fromkeys(n for m in metrics for n in m["gauges"]))
    header = (["run", "d/dx", "variant", "N"] + [f"{n} (% A)" for n in gauge_names]
              + ["celerity (m/s)", "vs sqrt(g(d+A))", f"E at {ERROR_TIME:g} s (% A)", "E_shape (% A)",
                 "phase lag (m)", "wall s"])
    rows = []
    for m in metrics:
        pr = m.get("profile", {})
        rows.append([m["run"], f"{m['d_over_dx']:.3g}", m["variant"] or "default", m["n"]]
                    + [fmt(100 * _kept(m, n), ".1f") for n in gauge_names]
                    + [fmt(m["celerity"], ".4f"), fmt(m["celerity"] / m["c_theory"] - 1, "+.2%"),
                       fmt(100 * pr.get("E", math.nan), ".2f"), fmt(100 * pr.get("E_shape", math.nan), ".2f"),
                       fmt(pr.get("phase_lag", math.nan), "+.3f"), fmt(m["wall"], ".0f")])
    rep.tables.append(write_csv(out_dir / "solitary_wave.csv", header, rows))
    plain = [m for m in metrics if not m["variant"]]
    finest = min(plain, key=lambda m: m["dx"], default=None)
    if finest is not None:
        kept = _kept(finest, "G15")
        rep.checks.append(ReportCheck(f"crest kept after 15 m (G15 / A), d/dx = {finest['d_over_dx']:.3g}", kept,
                                      CREST_KEPT_MIN, bool(kept >= CREST_KEPT_MIN), "at least"))
        rel = abs(finest["celerity"] / finest["c_theory"] - 1)
        rep.checks.append(ReportCheck(f"crest celerity vs sqrt(g (d + A)) = {finest['c_theory']:.4f} m/s", rel,
                                      CELERITY_TOLERANCE, bool(rel <= CELERITY_TOLERANCE),
                                      f"fit over the gauges at x >= 5 m: {finest['celerity']:.4f} m/s"))
    if entries:
        rep.figures.append(plot_profiles(entries, out_dir / "solitary_profiles.png"))
        rep.figures.append(plot_profile_error(metrics, out_dir / "solitary_profile_error.png"))
        rep.figures.append(plot_crest_decay(metrics, out_dir / "solitary_crest_decay.png"))
        rep.figures.append(plot_gauges(entries, out_dir / "solitary_gauges.png"))
    rep.markdown = ("## Solitary wave propagation\n\nCrest: maximum of each gauge after a 0.1 s moving average, "
                    "per cent of A; celerity: slope of gauge x against crest time (x >= 5 m); E: mean |eta - "
                    f"eta_ana| / A within 3/k of the crest at t = {ERROR_TIME:g} s.\n\n" + md_table(header, rows)
                    + "\n\n" + _wave_paper_rules(study, cases, out_dir, rep) + checks_markdown(rep.checks))
    return rep


def _wave_paper_rules(study, cases, out_dir: Path, rep: Report) -> str:
    """Crests, celerity and profile error of each default run beside its paper-rules run."""
    partners = paper_partners(study, cases, out_dir)
    rows, names = [], []
    pairs = []
    for run, case, run_dir, _ in default_runs(study, cases, out_dir):
        entry = partner_of(run, partners)
        if entry is not None:
            pairs.append((run, case, run_dir, entry))
            names += [n for n, _ in _gauges(case) if n not in names]

    def values(case, run_dir):
        m = wave_metrics(case, run_dir)
        return ([fmt(100 * _kept(m, n), ".1f") for n in names]
                + [fmt(m["celerity"] / m["c_theory"] - 1, "+.2%"),
                   fmt(100 * m.get("profile", {}).get("E", math.nan), ".2f")])

    for run, case, run_dir, entry in pairs:
        status = paper_status(entry)
        rows.append([run.run_id, f"{_piston_law(case).depth / case.resolution.dx:.3g}"] + paper_cells(
            values(case, run_dir), values(entry[1], entry[2]) if status is None else None, status))
    if not rows:
        return ""
    header = ["run", "d/dx"] + paper_columns([f"{n} (% A)" for n in names] + ["celerity vs sqrt(g(d+A))",
                                                                            f"E at {ERROR_TIME:g} s (% A)"])
    rep.tables.append(write_csv(out_dir / "solitary_wave_paper_rules.csv", header, rows))
    return ("### The paper's boundary rules beside the default\n\nThe same run with Neumann wall rows, p = 0 on "
            "surface particles, no shifting and alpha = 0.01 ('failed at t = ...' where it did not complete).\n\n"
            + md_table(header, rows) + "\n\n")


# ------------------------------------------------------------------------------------------ impact


def impact_metrics(case: Case, run_dir: Path) -> dict:
    """Incident and reflected crest at the gauges, peak dynamic pressures, maximum run-up."""
    law = _piston_law(case)
    angles = [w.end_angle for w in case.walls if w.end_angle is not None]
    out = {"angle": angles[0] if angles else 90.0, "H": law.wave_height,
           "d": law.depth}
    for name in ("Set1", "Set2"):
        s = probe_series(run_dir, name)
        if s is None:
            continue
        h, tc = crest(*s)
        out[name] = {"incident": h, "t_incident": tc}
        # the reflected wave comes back after the incident crest has passed (> 1 s later at Set2)
        out[name]["reflected"], out[name]["t_reflected"] = crest(*s, after=tc + 1.0)
    for name in ("P1", "P2"):
        s = probe_series(run_dir, name)
        if s is not None:
            sm = moving_average(s[0], s[1], 0.02)
            i = int(np.nanargmax(sm))
            out[name] = {"peak": float(sm[i]), "t_peak": float(s[0][i]), "raw_peak": float(np.nanmax(s[1]))}
    s = probe_series(run_dir, "runup")
    if s is not None:
        i = int(np.nanargmax(s[1]))
        out["runup"] = {"max": float(s[1][i]), "t_max": float(s[0][i]), "R": float(s[1][i]) - law.depth}
    return out


def plot_impact_series(entries, names, ylabel: str, scale, path: Path) -> Path:
    """Figs. 13-16: probes against time, one panel per probe, one curve per wall angle."""
    fig, axes = plt.subplots(len(names), 1, figsize=(9, 2.6 * len(names)), sharex=True, squeeze=False)
    for ax, name in zip(axes[:, 0], names):
        for run_id, case, run_dir, m in entries:
            s = probe_series(run_dir, name)
            if s is not None:
                ax.plot(s[0], s[1] / scale(case), lw=1.0, label=f"{m['angle']:g} deg")
        ax.set_ylabel(f"{name}: {ylabel}", fontsize=8)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[-1, 0].set_xlabel("t (s)")
    return _save(fig, path)


def plot_runup_snapshots(entries, t: float, path: Path) -> Path:
    """Fig. 17: the fluid near the end wall at time t, coloured by pressure (kPa)."""
    fig, axes = plt.subplots(len(entries), 1, figsize=(9, 2.8 * len(entries)), squeeze=False)
    sc = None
    for ax, (run_id, case, run_dir, m) in zip(axes[:, 0], entries):
        fr = _frame_at(run_dir, t)
        if fr is None:
            continue
        got, fx, fp, pts, kind = fr
        near = fx[:, 0] > 8.0
        wall = (kind != 0) & (pts[:, 0] > 8.0)
        ax.scatter(pts[wall, 0], pts[wall, 1], s=0.6, c="0.6")
        sc = ax.scatter(fx[near, 0], fx[near, 1], s=1.2, c=fp[near] / 1000.0, cmap="viridis", vmin=0.0, vmax=5.0)
        ax.set_title(f"{m['angle']:g} deg wall, t = {got:.3f} s", fontsize=9)
        ax.set_aspect("equal")
        ax.set_xlim(8.0, 10.8)
        ax.set_ylim(-0.05, 0.85)
    if sc is not None:
        fig.colorbar(sc, ax=axes, shrink=0.8, label="p (kPa)", extend="max")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def report_solitary_impact(study, cases: dict[str, Case], out_dir: Path) -> Report:
    out_dir = Path(out_dir)
    rep = Report()
    entries = []
    runs = default_runs(study, cases, out_dir)
    for (run, case, run_dir, _), m in zip(runs, run_metrics(runs, impact_metrics)):
        entries.append((run.run_id, case, run_dir, m))
    entries.sort(key=lambda e: e[3]["angle"])
    header = ["run", "wall angle (deg)", "Set1 incident (m)", "Set2 incident (m)", "Set2 reflected (m)",
              "at t (s)", "P1 peak (Pa)", "P2 peak (Pa)", "P1 / P2 single-sample max (Pa)", "max run-up level (m)",
              "run-up R = level - d (m)",
              "R / H", "wall s"]
    rows = []
    for run_id, case, run_dir, m in entries:
        s1, s2 = m.get("Set1", {}), m.get("Set2", {})
        ru = m.get("runup", {})
        rows.append([run_id, f"{m['angle']:g}", fmt(s1.get("incident"), ".4f"), fmt(s2.get("incident"), ".4f"),
                     fmt(s2.get("reflected"), ".4f"), fmt(s2.get("t_reflected"), ".2f"),
                     fmt(m.get("P1", {}).get("peak"), ".0f"), fmt(m.get("P2", {}).get("peak"), ".0f"),
                     fmt(m.get("P1", {}).get("raw_peak"), ".0f") + " / "
                     + fmt(m.get("P2", {}).get("raw_peak"), ".0f"),
                     fmt(ru.get("max"), ".3f"), fmt(ru.get("R"), ".3f"),
                     fmt(ru.get("R", math.nan) / m["H"], ".2f"), fmt(m["wall"], ".0f")])
    rep.tables.append(write_csv(out_dir / "solitary_impact.csv", header, rows))
    by_angle = {m["angle"]: m for _, _, _, m in entries}
    if 90.0 in by_angle and 120.0 in by_angle:
        r90 = by_angle[90.0].get("Set2", {}).get("reflected", math.nan)
        r120 = by_angle[120.0].get("Set2", {}).get("reflected", math.nan)
        rep.checks.append(ReportCheck("reflected crest at Set2: 120-deg wall lower than 90-deg (ratio 120/90)",
                                      r120 / r90, 1.0, bool(r120 < r90), f"{r120:.4f} m against {r90:.4f} m"))
    if entries:
        rep.figures.append(plot_impact_series(entries, ["Set1", "Set2"], "eta / H",
                                              lambda c: _piston_law(c).wave_height, out_dir / "impact_gauges.png"))
        rep.figures.append(plot_impact_series(entries, ["P1", "P2"], "p_dyn (kPa)", lambda c: 1000.0,
                                              out_dir / "impact_pressures.png"))
        rep.figures.append(plot_impact_series(entries, ["runup"], "level (m)", lambda c: 1.0,
                                              out_dir / "impact_runup.png"))
        rep.figures.append(plot_runup_snapshots(entries, 6.0, out_dir / "impact_snapshot_t6.png"))
    rep.markdown = ("## Solitary wave impact on vertical and inclined walls\n\nIncident / reflected crest: the "
                    "largest elevation (0.1 s moving average) and the largest one more than 1 s after it; P1, P2: "
                    "dynamic pressure (total minus rho0 g (d - z)) after a 0.02 s moving average; run-up: the "
                    "highest water within 2 dx of the end wall.\n\n" + md_table(header, rows) + "\n\n"
                    + _impact_paper_rules(study, cases, out_dir, rep) + checks_markdown(rep.checks))
    return rep


def _impact_paper_rules(study, cases, out_dir: Path, rep: Report) -> str:
    """Reflected crest, peak pressures and run-up of each default run beside its paper-rules run."""

    def values(case, run_dir):
        m = impact_metrics(case, run_dir)
        return [fmt(m.get("Set2", {}).get("incident"), ".4f"), fmt(m.get("Set2", {}).get("reflected"), ".4f"),
                fmt(m.get("P1", {}).get("peak"), ".0f"), fmt(m.get("P2", {}).get("peak"), ".0f"),
                fmt(m.get("runup", {}).get("R"), ".3f")]

    rows = []
    for run, case, run_dir, _, entry, status in paired_runs(study, cases, out_dir):
        angles = [w.end_angle for w in case.walls if w.end_angle is not None]
        rows.append([run.run_id, f"{angles[0] if angles else 90.0:g}"] + paper_cells(
            values(case, run_dir), values(entry[1], entry[2]) if status is None else None, status))
    if not rows:
        return ""
    header = ["run", "wall angle (deg)"] + paper_columns(["Set2 incident (m)", "Set2 reflected (m)", "P1 peak (Pa)",
                                                          "P2 peak (Pa)", "run-up R (m)"])
    rep.tables.append(write_csv(out_dir / "solitary_impact_paper_rules.csv", header, rows))
    return ("### The paper's boundary rules beside the default\n\nThe same run with Neumann wall rows, p = 0 on "
            "surface particles, no shifting and alpha = 0.01 ('failed at t = ...' where it did not complete).\n\n"
            + md_table(header, rows) + "\n\n")

