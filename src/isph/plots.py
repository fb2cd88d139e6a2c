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
