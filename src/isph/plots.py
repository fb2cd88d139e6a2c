"""Figures. Each function reads results (records or files) and writes one image."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from .accuracy import LAYOUTS, REGIONS, AccuracyRecord, slopes  # noqa: E402

_STYLE = {
    "sph": dict(color="tab:gray", marker="x"),
    "sfdi": dict(color="tab:blue", marker="s"),
    "mls": dict(color="tab:green", marker="^"),
    "c1ki": dict(color="tab:red", marker="o"),
}
#: Errors below this are round-off: the scheme is exact for the field there.
_ROUND_OFF = 1e-11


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

    from .io import read_probes, read_pvd

    run_dir = Path(run_dir)
    out = run_dir / "plots"
    out.mkdir(exist_ok=True)
    written = []
    header, data = read_probes(run_dir)
    if len(header) > 1:
        fig, axes = plt.subplots(len(header) - 1, 1, figsize=(8, 2.4 * (len(header) - 1)), sharex=True, squeeze=False)
        for k, name in enumerate(header[1:], start=1):
            ax = axes[k - 1, 0]
            ax.plot(data[:, 0], data[:, k], lw=1.2)
            ax.set_ylabel(name)
            ax.grid(alpha=0.3)
        axes[-1, 0].set_xlabel("t (s)")
        fig.tight_layout()
        path = out / "probes.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    if ("front" in header or "column" in header) and (run_dir / "case.toml").exists():
        from .config import load_case_file

        written.append(plot_martin_moyce([(run_dir.name, load_case_file(run_dir / "case.toml"), header, data)],
                                         out / "martin_moyce.png"))
    frames = read_pvd(run_dir)
    if frames:
        pick = sorted({int(round(i)) for i in np.linspace(0, len(frames) - 1, min(max_snapshots, len(frames)))})
        meshes = [(frames[i][0], meshio.read(frames[i][1])) for i in pick]
        # a common colour scale for the frames, robust to single-particle impact spikes
        p_max = max(float(np.percentile(m.point_data["p"][m.point_data["kind"] == 0], 99.5))
                    if np.any(m.point_data["kind"] == 0) else 0.0 for _, m in meshes)
        for t, mesh in meshes:
            fluid = mesh.point_data["kind"] == 0
            fig, ax = plt.subplots(figsize=(9, 4.5))
            xy = mesh.points
            ax.scatter(xy[~fluid, 0], xy[~fluid, 1], s=1, c="0.6")
            sc = ax.scatter(xy[fluid, 0], xy[fluid, 1], s=2, c=mesh.point_data["p"][fluid], cmap="jet",
                            vmin=0.0, vmax=max(p_max, 1.0))
            fig.colorbar(sc, ax=ax, label="p (Pa)", extend="max")
            ax.set_aspect("equal")
            ax.set_title(f"t = {t:.4g} s")
            ax.set_xlabel("x (m)")
            ax.set_ylabel("y (m)")
            fig.tight_layout()
            path = out / f"snapshot_t{t:.4f}.png"
            fig.savefig(path, dpi=110)
            plt.close(fig)
            written.append(path)
    return written


def plot_martin_moyce(runs, path: Path) -> Path:
    """Paper Fig. 5: surge front Z/L against T = t sqrt(2g/L) and column height H/H0 against
    tau = t sqrt(g/L), over Martin & Moyce (1952) Tables 2 and 6.

    ``runs``: (label, case, probe header, probe data) for each run to draw.
    """
    import numpy as np

    from .reference import martin_moyce_column, martin_moyce_front
    from .validation import column_geometry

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
