"""The gradient-accuracy study of the paper's section 4 (docs/method.md §8).

On the unit square, for uniform and quasi-random (scrambled Halton) nodes and a
sequence of node counts N, every gradient scheme differentiates a test function;
the mean absolute error of eq. (33) is measured separately on the near-boundary
band (within 2 dx of the edge) and on the inner area. No ghost nodes are added:
supports are truncated at the edge, which is the point of the boundary test.
"""

from __future__ import annotations

import csv
import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
from scipy.stats import qmc

from ..operators import SCHEMES, Stencil, get_scheme
from . import fit_order, mean_abs_error

DEFAULT_N = (400, 1600, 6400, 25600)
DEFAULT_H_OVER_DX = 1.3
DEFAULT_SEED = 2017
LAYOUTS = ("uniform", "random")
REGIONS = ("inner", "boundary")
#: Width of the near-boundary band, in node spacings (paper section 4).
BOUNDARY_BAND = 2.0


@dataclass(frozen=True)
class AnalyticField:
    """A scalar field on the unit square with its exact gradient."""

    name: str
    formula: str
    f: Callable[[np.ndarray, np.ndarray], np.ndarray]
    dfdx: Callable[[np.ndarray, np.ndarray], np.ndarray]
    dfdy: Callable[[np.ndarray, np.ndarray], np.ndarray]


FIELDS: dict[str, AnalyticField] = {
    "poly2": AnalyticField(
        "poly2", "x^2 + y^2 + x y",
        lambda x, y: x * x + y * y + x * y,
        lambda x, y: 2.0 * x + y,
        lambda x, y: 2.0 * y + x,
    ),
    "sincos": AnalyticField(
        "sincos", "sin(pi x) cos(pi y)",
        lambda x, y: np.sin(np.pi * x) * np.cos(np.pi * y),
        lambda x, y: np.pi * np.cos(np.pi * x) * np.cos(np.pi * y),
        lambda x, y: -np.pi * np.sin(np.pi * x) * np.sin(np.pi * y),
    ),
}


@dataclass(frozen=True)
class AccuracyRecord:
    """One (scheme, layout, region, N) measurement; the keys of accuracy.json."""

    scheme: str
    layout: str
    region: str
    n: int
    dx: float
    h_over_dx: float
    error_x: float
    error_y: float
    seconds: float


def unit_square_nodes(layout: str, n: int, seed: int = DEFAULT_SEED) -> np.ndarray:
    """N nodes in the unit square: a cell-centred lattice or scrambled Halton points.

    The lattice needs N to be a perfect square; the spacing of both layouts is 1/sqrt(N).
    """
    if n < 4:
        raise ValueError(f"need at least 4 nodes, got {n}")
    if layout == "uniform":
        m = math.isqrt(n)
        if m * m != n:
            raise ValueError(f"uniform nodes need N to be a perfect square, got {n}")
        c = (np.arange(m) + 0.5) / m
        gx, gy = np.meshgrid(c, c, indexing="xy")
        return np.column_stack([gx.ravel(), gy.ravel()])
    if layout == "random":
        return qmc.Halton(d=2, scramble=True, seed=seed).random(n)
    raise ValueError(f"unknown layout {layout!r}; choose 'uniform' or 'random'")


def boundary_mask(nodes: np.ndarray, dx: float, band: float = BOUNDARY_BAND) -> np.ndarray:
    """True for nodes closer than ``band * dx`` to an edge of the unit square."""
    d = np.minimum(np.minimum(nodes[:, 0], 1.0 - nodes[:, 0]), np.minimum(nodes[:, 1], 1.0 - nodes[:, 1]))
    return d < band * dx


def _timed_gradient(scheme, stencil: Stencil, f: np.ndarray, repeats: int):
    """Prepare the scheme on the stencil and apply it to f; best wall time of ``repeats``."""
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        op = scheme.prepare(stencil)
        grad = op.gradient(f)
        best = min(best, time.perf_counter() - t0)
    return op, grad, best


def warm_up(schemes: Sequence[str], h_over_dx: float = DEFAULT_H_OVER_DX) -> None:
    """Compile every kernel once on a tiny set so timings exclude compilation."""
    nodes = unit_square_nodes("uniform", 64)
    st = Stencil.build(nodes, 1.0 / 64, h_over_dx / 8.0)
    for name in schemes:
        get_scheme(name).prepare(st).gradient(nodes[:, 0])


def run_accuracy(
    schemes: Sequence[str] = tuple(SCHEMES),
    ns: Sequence[int] = DEFAULT_N,
    function: str = "poly2",
    h_over_dx: float = DEFAULT_H_OVER_DX,
    seed: int = DEFAULT_SEED,
    kernel: str = "cubic_spline",
    repeats: int = 3,
    log: Callable[[str], None] | None = None,
) -> tuple[list[AccuracyRecord], dict]:
    """Run the study; returns the records and a dict of fallback counts per (scheme, layout, n)."""
    tf = FIELDS[function]
    warm_up(schemes, h_over_dx)
    records: list[AccuracyRecord] = []
    fallbacks: dict = {}
    for layout in LAYOUTS:
        for n in ns:
            nodes = unit_square_nodes(layout, n, seed)
            dx = 1.0 / math.sqrt(n)
            x, y = nodes[:, 0], nodes[:, 1]
            f = tf.f(x, y)
            exact_x, exact_y = tf.dfdx(x, y), tf.dfdy(x, y)
            stencil = Stencil.build(nodes, dx * dx, h_over_dx * dx, kernel)
            near = boundary_mask(nodes, dx)
            for name in schemes:
                op, grad, seconds = _timed_gradient(get_scheme(name), stencil, f, repeats)
                fallbacks[(name, layout, n)] = op.n_fallback
                for region, mask in (("inner", ~near), ("boundary", near)):
                    records.append(AccuracyRecord(
                        name, layout, region, n, dx, h_over_dx,
                        mean_abs_error(grad[mask, 0], exact_x[mask]),
                        mean_abs_error(grad[mask, 1], exact_y[mask]),
                        seconds,
                    ))
            if log:
                log(f"  {layout:8s} N = {n:7d} done")
    return records, fallbacks


def slopes(records: Sequence[AccuracyRecord], component: str = "error_x") -> dict[tuple[str, str, str], float]:
    """Fitted order of ``component`` against dx for every (scheme, layout, region)."""
    groups: dict[tuple[str, str, str], list[AccuracyRecord]] = {}
    for r in records:
        groups.setdefault((r.scheme, r.layout, r.region), []).append(r)
    return {
        key: fit_order([r.dx for r in rs], [getattr(r, component) for r in rs])
        for key, rs in groups.items()
    }


def format_table(records: Sequence[AccuracyRecord]) -> str:
    """A plain-text table of df/dx errors, one block per layout and region."""
    ns = sorted({r.n for r in records})
    schemes = list(dict.fromkeys(r.scheme for r in records))
    order = slopes(records)
    lines = []
    for layout in LAYOUTS:
        for region in REGIONS:
            lines.append(f"{layout} nodes, {region} area: mean |error| of df/dx (eq. 33)")
            lines.append("  scheme " + "".join(f"{'N=' + str(n):>12s}" for n in ns) + f"{'slope':>8s}")
            for s in schemes:
                row = {r.n: r.error_x for r in records if (r.scheme, r.layout, r.region) == (s, layout, region)}
                cells = "".join(f"{row.get(n, float('nan')):12.3e}" for n in ns)
                lines.append(f"  {s:6s} {cells}{order[(s, layout, region)]:8.2f}")
            lines.append("")
    lines.append("cost of prepare + apply, microseconds per particle (best of repeats):")
    lines.append("  scheme " + "".join(f"{'N=' + str(n):>12s}" for n in ns))
    for s in schemes:
        row = {r.n: r.seconds / r.n * 1e6 for r in records if r.scheme == s and r.layout == "random"}
        lines.append(f"  {s:6s} " + "".join(f"{row.get(n, float('nan')):12.3f}" for n in ns))
    return "\n".join(lines)


def write_outputs(records: Sequence[AccuracyRecord], out: Path) -> dict[str, Path]:
    """Write accuracy.csv and accuracy.json into ``out``; returns their paths."""
    out.mkdir(parents=True, exist_ok=True)
    rows = [asdict(r) for r in records]
    csv_path = out / "accuracy.csv"
    with csv_path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    json_path = out / "accuracy.json"
    json_path.write_text(json.dumps(rows, indent=1) + "\n")
    return {"csv": csv_path, "json": json_path}
