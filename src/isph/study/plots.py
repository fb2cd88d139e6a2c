"""Figures. Each function reads results (records or files) and writes one image."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import matplotlib
import matplotlib.ticker
from matplotlib.figure import Figure  # noqa: E402


class _Figures:
    """The two pyplot calls the figures need, made without pyplot: a figure made here is never
    registered with a GUI backend and importing isph leaves the user's backend (a notebook's)
    as it was; ``savefig`` renders with Agg."""

    @staticmethod
    def subplots(nrows=1, ncols=1, figsize=None, **kw):
        fig = Figure(figsize=figsize)
        return fig, fig.subplots(nrows, ncols, **kw)

    @staticmethod
    def close(fig) -> None:
        """Nothing to release: the figure belongs to no figure manager."""


plt = _Figures()

from ..analysis.accuracy import LAYOUTS, REGIONS, AccuracyRecord, slopes  # noqa: E402

_STYLE = {
    "sph": dict(color="tab:gray", marker="x"),
    "sfdi": dict(color="tab:blue", marker="s"),
    "mls": dict(color="tab:green", marker="^"),
    "c1ki": dict(color="tab:red", marker="o"),
}
#: Errors below this are round-off: the scheme is exact for the field there.
_ROUND_OFF = 1e-11
#: colour map of the pressure snapshots: perceptually uniform, readable in grey and by colour-blind readers
SNAPSHOT_CMAP = "viridis"


def plot_accuracy(records: Sequence[AccuracyRecord], path: Path, title: str = "") -> Path:
    """Paper Figs. 2-3 layout: rows uniform/random, columns inner/near-boundary; E(df/dx) vs dx."""
    order = slopes(records)
    fig, axes = plt.subplots(2, 2, figsize=(10, 8), sharex=True)
    schemes = list(dict.fromkeys(r.scheme for r in records))
    for row, layout in enumerate(LAYOUTS):
        for col, region in enumerate(REGIONS):
            ax = axes[row, col]
            for s in schemes:
                rs = sorted((r for r in records if (r.scheme, r.layout, r.region) == (s, layout, region)),
                            key=lambda r: r.dx)
                dx = [r.dx for r in rs]
                err = [max(r.error_x, 1e-16) for r in rs]
                slope = order[(s, layout, region)]
                label = f"{s} (exact to round-off)" if max(err) < _ROUND_OFF else f"{s} (slope {slope:.2f})"
                ax.loglog(dx, err, label=label, **_STYLE.get(s, {}))
            ax.set_title(f"{layout} nodes, {'inner area' if region == 'inner' else 'near-boundary area'}")
            ticks = sorted({r.dx for r in records})
            ax.xaxis.set_major_locator(matplotlib.ticker.FixedLocator(ticks))
            ax.xaxis.set_major_formatter(matplotlib.ticker.FixedFormatter([f"1/{round(1 / t)}" for t in ticks]))
            ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=8)
            if row == 1:
                ax.set_xlabel("node spacing dx (m)")
            if col == 0:
                ax.set_ylabel("mean |error| of df/dx (eq. 33)")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_run(run_dir: Path, max_snapshots: int = 6) -> list[Path]:
    """Figures of a run directory: probe time series and pressure-coloured snapshots (paper Fig. 7 style).

    Reads only the files a run wrote; writes into ``run_dir/plots``.
    """
    import meshio
    import numpy as np

    from ..runtime.io import read_probes, read_pvd

    run_dir = Path(run_dir)
    out = run_dir / "plots"
    out.mkdir(exist_ok=True)
    written = []
    header, data = read_probes(run_dir)
    units = probe_units(run_dir)
    if len(header) > 1:
        fig, axes = plt.subplots(len(header) - 1, 1, figsize=(8, 2.4 * (len(header) - 1)), sharex=True, squeeze=False)
        for k, name in enumerate(header[1:], start=1):
            ax = axes[k - 1, 0]
            ax.plot(data[:, 0], data[:, k], lw=1.2)
            ax.set_ylabel(_with_unit(name, units.get(name, "")))
            ax.grid(alpha=0.3)
        axes[-1, 0].set_xlabel("t (s)")
        fig.tight_layout()
        path = out / "probes.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    if ("front" in header or "column" in header) and (run_dir / "case.toml").exists():
        from ..setup.config import load_case_file

        written.append(plot_martin_moyce([(run_dir.name, load_case_file(run_dir / "case.toml"), header, data)],
                                         out / "martin_moyce.png"))
    frames = read_pvd(run_dir)
    if frames:
        pick = sorted({int(round(i)) for i in np.linspace(0, len(frames) - 1, min(max_snapshots, len(frames)))})
        meshes = [(frames[i][0], meshio.read(frames[i][1])) for i in pick]
        # a common colour scale for the frames, robust to single-particle impact spikes
        p_max = max(float(np.percentile(m.point_data["p"][m.point_data["kind"] == 0], 99.5))
                    if np.any(m.point_data["kind"] == 0) else 0.0 for _, m in meshes)
        span = np.ptp(meshes[0][1].points[:, :2], axis=0)
        # a long, shallow tank (a wave flume) is drawn stretched vertically, else it is a thin line
        stretch = span[0] / max(span[1], 1e-12) > 6.0
        for t, mesh in meshes:
            fluid = mesh.point_data["kind"] == 0
            fig, ax = plt.subplots(figsize=(12, 3.2) if stretch else (9, 4.5))
            xy = mesh.points
            ax.scatter(xy[~fluid, 0], xy[~fluid, 1], s=1, c="0.6")
            sc = ax.scatter(xy[fluid, 0], xy[fluid, 1], s=2, c=mesh.point_data["p"][fluid], cmap=SNAPSHOT_CMAP,
                            vmin=0.0, vmax=max(p_max, 1.0))
            fig.colorbar(sc, ax=ax, label="p (Pa)", extend="max", fraction=0.03 if stretch else 0.15)
            if not stretch:
                ax.set_aspect("equal")
            ax.set_title(f"t = {t:.4g} s" + (" (vertical scale stretched)" if stretch else ""))
            ax.set_xlabel("x (m)")
            ax.set_ylabel("y (m)")
            fig.tight_layout()
            path = out / f"snapshot_t{t:.4f}.png"
            fig.savefig(path, dpi=110)
            plt.close(fig)
            written.append(path)
    return written


def probe_units(run_dir: Path) -> dict[str, str]:
    """Probe name -> unit of a run's probes.csv columns (:func:`isph.runtime.io.describe_probes`)."""
    from ..runtime.io import describe_probes

    return {name: c.get("unit", "") for name, c in describe_probes(run_dir).items()}


def _with_unit(label: str, unit: str) -> str:
    return f"{label} ({unit})" if unit and unit != "-" else label


def plot_martin_moyce(runs, path: Path) -> Path:
    """Paper Fig. 5: surge front Z/L against T = t sqrt(2g/L) and column height H/H0 against
    tau = t sqrt(g/L), over Martin & Moyce (1952) Tables 2 and 6.

    ``runs``: (label, case, probe header, probe data) for each run to draw.
    """
    import numpy as np

    from ..analysis.reference import martin_moyce_column, martin_moyce_front
    from ..analysis.validation import column_geometry

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.3))
    T, Z = martin_moyce_front()
    a.plot(T, Z, "ks", mfc="none", label="Martin & Moyce 1952, Table 2")
    tau, H = martin_moyce_column()
    b.plot(tau, H, "ks", mfc="none", label="Martin & Moyce 1952, Table 6")
    for label, case, header, data in runs:
        _, L, H0 = column_geometry(case)
        g = float(np.linalg.norm(case.physics.gravity))
        t = data[:, 0]
        style = _STYLE.get(case.solver.scheme, {})
        color = style.get("color")
        if "front" in header:
            a.plot(t * np.sqrt(2 * g / L), data[:, header.index("front")] / L, color=color, lw=1.4, label=label)
        if "column" in header:
            b.plot(t * np.sqrt(g / L), data[:, header.index("column")] / H0, color=color, lw=1.4, label=label)
    a.set_xlim(0, 3.6)
    a.set_ylim(1, 4.5)
    a.set_xlabel("T = t sqrt(2g/L)")
    a.set_ylabel("Z = front / L")
    b.set_xlim(0, 7.8)
    b.set_ylim(0, 1.05)
    b.set_xlabel("tau = t sqrt(g/L)")
    b.set_ylabel("H / H0 (column at the wall)")
    for ax in (a, b):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _save(fig, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_probe_overlay(series, name: str, path: Path, unit: str = "") -> Path:
    """One probe of several runs over time. ``series``: (label, scheme, t, value) per run; ``unit``
    (e.g. from :func:`probe_units`) labels the axis."""
    fig, ax = plt.subplots(figsize=(9, 4))
    for label, scheme, t, v in series:
        ax.plot(t, v, lw=1.0, label=label)
    ax.set_xlabel("t (s)")
    ax.set_ylabel(_with_unit(name, unit))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return _save(fig, path)


def plot_impact_histories(histories, ref: dict, path: Path) -> Path:
    """Paper Fig. 8: p / (rho g H) at the Zhou sensor against t sqrt(g/H), one panel per scheme,
    one curve per resolution, over Buchner's curve. ``histories``: (metrics, t*, p*) per run."""
    import numpy as np

    from ..analysis.reference import buchner_pressure
    from ..analysis.signals import smooth
    from .tools import SMOOTHING

    schemes = list(dict.fromkeys(m.scheme for m, _, _ in histories))
    fig, axes = plt.subplots(len(schemes), 1, figsize=(9, 2.9 * len(schemes)), sharex=True, squeeze=False)
    t2, p2 = buchner_pressure("pysph", "P1")
    for ax, scheme in zip(axes[:, 0], schemes):
        ax.plot(ref["t"], ref["p"], "k-", lw=1.6, label="Zhou et al. 1999 (Buchner 2002, digitised)")
        ax.plot(t2, p2, "k:", lw=1.0, label="same curve, second digitisation")
        runs = sorted((h for h in histories if h[0].scheme == scheme), key=lambda h: -h[0].dx)
        colors = matplotlib.colormaps["viridis"](np.linspace(0.15, 0.85, max(len(runs), 1)))
        for (m, t, p), c in zip(runs, colors):
            tg, pg = smooth(t, p, SMOOTHING)
            ax.plot(t, p, color=c, lw=0.4, alpha=0.35)
            ax.plot(tg, pg, color=c, lw=1.4, label=f"dx = {m.dx:g} m, N = {m.n_fluid} (E = {m.error:.3f})")
        ax.set_title(f"{scheme}")
        ax.set_ylabel("p / (rho g H)")
        ax.set_xlim(0, 8)
        ax.set_ylim(-0.2, 1.6)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")
    axes[-1, 0].set_xlabel("t sqrt(g/H)")
    return _save(fig, path)


def plot_impact_errors(metrics, orders: dict, path: Path) -> Path:
    """Paper Fig. 9: the impact-pressure error E against the particle number N per scheme."""
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for scheme in dict.fromkeys(m.scheme for m in metrics):
        ms = sorted((m for m in metrics if m.scheme == scheme), key=lambda m: m.n_fluid)
        ax.loglog([m.n_fluid for m in ms], [m.error for m in ms], label=f"{scheme} (slope {orders[scheme]:.2f})",
                  **_STYLE.get(scheme, {}))
    ax.set_xlabel("fluid particles N")
    ax.set_ylabel("relative L2 error of p / (rho g H), 2 <= t* <= 7")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_zhou_2d_errors(per_run, slopes: dict, path: Path) -> Path:
    """The paper's Fig. 9 against the converged 2-D solution: the RMS over P1-P4 of the relative L2
    error against De Courcy et al. (2024), against the particle number N, per scheme."""
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for scheme in dict.fromkeys(r[1] for r in per_run):
        rs = sorted((r for r in per_run if r[1] == scheme), key=lambda r: r[4])
        ax.loglog([r[4] for r in rs], [r[6] for r in rs], label=f"{scheme} (slope {slopes[scheme]:.2f})",
                  **_STYLE.get(scheme, {}))
    ax.set_xlabel("fluid particles N")
    ax.set_ylabel("relative L2 error against De Courcy, P1-P4, 2.5 <= t* <= 5.5")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_zhou_2d_histories(runs: dict, refs: dict, path: Path) -> Path:
    """p* against t* at the four sensors P1-P4: the converged 2-D references and each scheme's
    finest run (``runs``: scheme -> (scheme, dx, {sensor: (t*, p*)}))."""
    from ..analysis.signals import smooth

    sensors = ("P1", "P2", "P3", "P4")
    fig, axes = plt.subplots(2, 2, figsize=(12, 7), sharex=True)
    labels = {"decourcy": "De Courcy et al. 2024 (H/dx 400)", "trixi_wcsph": "TrixiParticles WCSPH (H/dx 400)",
              "trixi_edac": "TrixiParticles EDAC (H/dx 400)"}
    for ax, sensor in zip(axes.flat, sensors):
        for src, style in zip(refs, ({"color": "k", "lw": 2.0}, {"color": "0.5", "ls": "--"},
                                     {"color": "0.5", "ls": ":"})):
            t, p = refs[src][sensor]
            ax.plot(t, p, label=labels.get(src, src), **style)
        for scheme, (_, dx, series) in runs.items():
            t, p = smooth(*series[sensor], 0.1)
            style = {k: v for k, v in _STYLE.get(scheme, {}).items() if k not in ("marker", "ms", "markersize")}
            ax.plot(t, p, label=f"isph {scheme}, dx = {dx:g} m", lw=1.2, **style)
        ax.set_xlim(2.0, 7.0)
        ax.set_title(sensor, fontsize=10)
        ax.set_ylabel("p / (rho g H)")
        ax.grid(True, alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("t sqrt(g/H)")
    axes[0, 0].legend(fontsize=7)
    return _save(fig, path)


def plot_snapshot_panels(run_dir: Path, times, time_unit: float, pressure_unit: float, path: Path,
                         title: str = "", time_label: str = "t") -> Path:
    """Paper Fig. 7: the snapshots nearest the non-dimensional ``times`` (t / time_unit), fluid
    coloured by p / pressure_unit on one scale; a time the run did not reach is marked so."""
    import meshio

    from ..runtime.io import read_pvd

    frames = read_pvd(run_dir)
    cols = 2
    rows = math.ceil(len(times) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(12, 2.6 * rows), squeeze=False)
    sc = None
    for ax, want in zip(axes.flat, times):
        t, frame = min(frames, key=lambda f: abs(f[0] / time_unit - want))
        mesh = meshio.read(frame)
        fluid = mesh.point_data["kind"] == 0
        xy = mesh.points
        ax.scatter(xy[~fluid, 0], xy[~fluid, 1], s=0.5, c="0.6")
        sc = ax.scatter(xy[fluid, 0], xy[fluid, 1], s=1.5, c=mesh.point_data["p"][fluid] / pressure_unit,
                        cmap=SNAPSHOT_CMAP, vmin=0.0, vmax=1.0)
        got = t / time_unit
        note = "" if abs(got - want) < 0.2 else " (not reached)"
        ax.set_title(f"{time_label} = {want:g} (snapshot at {got:.2f}){note}", fontsize=9)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(times):]:
        ax.axis("off")
    if sc is not None:
        fig.colorbar(sc, ax=axes, shrink=0.8, label="p / (rho g H)", extend="both")
    if title:
        fig.suptitle(title)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_height_series(entries, slope: float, paper_peaks: dict, out_dir: Path) -> list[Path]:
    """Paper Fig. 6 (p / (rho g L) against t sqrt(g/L), one panel per H/L, one curve per N) and the
    peak pressure against H/L with the paper's values and a line through the origin."""
    import numpy as np

    from ..analysis.signals import smooth
    from .tools import SMOOTHING

    ratios = sorted({e["ratio"] for e in entries})
    fig, axes = plt.subplots(len(ratios), 1, figsize=(8, 2.8 * len(ratios)), squeeze=False)
    for ax, r in zip(axes[:, 0], ratios):
        es = sorted((e for e in entries if e["ratio"] == r), key=lambda e: e["n"])
        colors = matplotlib.colormaps["viridis"](np.linspace(0.15, 0.85, max(len(es), 1)))
        for e, c in zip(es, colors):
            tg, pg = smooth(e["t"], e["p"], SMOOTHING)
            ax.plot(e["t"], e["p"], color=c, lw=0.4, alpha=0.35)
            ax.plot(tg, pg, color=c, lw=1.3, label=f"N = {e['n']} (peak {e['peak']:.2f})")
        if r in paper_peaks:
            ax.axhline(paper_peaks[r], color="k", ls="--", lw=0.8, label=f"paper's peak {paper_peaks[r]:g}")
        ax.set_title(f"H/L = {r:g}")
        ax.set_ylabel("p / (rho g L)")
        ax.set_xlabel("t sqrt(g/L)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")
    out = [_save(fig, Path(out_dir) / "height_series_history.png")]
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for n_rank in range(max(len([e for e in entries if e["ratio"] == r]) for r in ratios)):
        pts = []
        for r in ratios:
            es = sorted((e for e in entries if e["ratio"] == r), key=lambda e: e["n"])
            if n_rank < len(es):
                pts.append((r, es[n_rank]["peak"]))
        ax.plot(*zip(*pts), "o", label=f"resolution {n_rank + 1} (coarse to fine)", alpha=0.5 + 0.2 * n_rank)
    ax.plot(list(paper_peaks), list(paper_peaks.values()), "ks", mfc="none", ms=9, label="paper (Fig. 6)")
    if math.isfinite(slope):
        rr = np.linspace(0, max(ratios) * 1.05, 10)
        ax.plot(rr, slope * rr, "r--", lw=1, label=f"line through 0 (finest): {slope:.3f} H/L")
    ax.set_xlabel("H / L")
    ax.set_ylabel("peak p / (rho g L)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    out.append(_save(fig, Path(out_dir) / "height_series_peaks.png"))
    return out
