"""Output files: VTK snapshots (.vtu + .pvd series, via meshio), the probe CSV, the run manifest."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Sequence
from xml.sax.saxutils import quoteattr

import meshio
import numpy as np

from .particles import ParticleSet


def write_vtu(path: Path, ps: ParticleSet) -> None:
    """One snapshot: points with p, u, rho, kind and the free-surface flag (opens in ParaView)."""
    points = np.column_stack([ps.x, np.zeros(ps.n)])
    cells = [("vertex", np.arange(ps.n, dtype=np.int64).reshape(-1, 1))]
    data = {
        "p": ps.p, "u": np.column_stack([ps.u, np.zeros(ps.n)]), "rho": ps.rho,
        "kind": ps.kind.astype(np.int32), "free_surface": ps.free_surface.astype(np.int32),
    }
    meshio.write(str(path), meshio.Mesh(points, cells, point_data=data), file_format="vtu", binary=True)


class SnapshotSeries:
    """Snapshots ``DIR/snapshots/frame_NNNNN.vtu`` and the ParaView collection ``DIR/snapshots.pvd``."""

    def __init__(self, run_dir: Path):
        self.folder = run_dir / "snapshots"
        self.folder.mkdir(parents=True, exist_ok=True)
        self.pvd = run_dir / "snapshots.pvd"
        self.entries: list[tuple[float, str]] = []

    def write(self, t: float, ps: ParticleSet) -> Path:
        name = f"frame_{len(self.entries):05d}.vtu"
        write_vtu(self.folder / name, ps)
        self.entries.append((t, f"snapshots/{name}"))
        self._write_pvd()
        return self.folder / name

    def _write_pvd(self) -> None:
        rows = "\n".join(f'    <DataSet timestep="{t:.9g}" part="0" file={quoteattr(f)}/>' for t, f in self.entries)
        tmp = self.pvd.with_suffix(".pvd.tmp")
        tmp.write_text('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n  <Collection>\n'
                       f"{rows}\n  </Collection>\n</VTKFile>\n")
        tmp.replace(self.pvd)


class ProbeWriter:
    """``probes.csv``: a ``t`` column then one column per probe, written row by row."""

    def __init__(self, path: Path, names: Sequence[str]):
        self.path = path
        self._fh = path.open("w", newline="")
        self._csv = csv.writer(self._fh)
        self._csv.writerow(["t", *names])

    def write(self, t: float, values: Sequence[float]) -> None:
        self._csv.writerow([f"{t:.9g}", *("nan" if math.isnan(v) else f"{v:.9g}" for v in values)])

    def close(self) -> None:
        self._fh.close()


def write_json(path: Path, data: dict) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=1) + "\n")
    tmp.replace(path)


def read_probes(run_dir: Path) -> tuple[list[str], np.ndarray]:
    """(column names, data) of ``run_dir/probes.csv``; 'nan' entries read as NaN."""
    lines = (Path(run_dir) / "probes.csv").read_text().splitlines()
    header = lines[0].split(",")
    if len(lines) < 2:
        return header, np.zeros((0, len(header)))
    return header, np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]])


def read_pvd(run_dir: Path) -> list[tuple[float, Path]]:
    """(time, .vtu path) of every frame listed in ``run_dir/snapshots.pvd``."""
    import xml.etree.ElementTree as ET

    pvd = Path(run_dir) / "snapshots.pvd"
    return [(float(d.get("timestep")), pvd.parent / d.get("file")) for d in ET.parse(pvd).getroot().iter("DataSet")]
