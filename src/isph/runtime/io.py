"""Output files: VTK snapshots (.vtu + .pvd series), the probe CSV and its column notes, the run manifest."""

from __future__ import annotations

import base64
import csv
import json
import math
import os
import zlib
from pathlib import Path
from typing import Sequence
from xml.sax.saxutils import quoteattr

import numpy as np

from ..sph.particles import ParticleSet

#: point arrays of every snapshot: name -> (meaning, unit); docs/outputs.md lists them
SNAPSHOT_FIELDS = {
    "id": ("stable particle id, kept through removals and checkpoints", "-"),
    "kind": ("0 fluid, 1 wall, 2 dummy", "-"),
    "p": ("pressure", "Pa"),
    "u": ("velocity (x, y, 0)", "m/s"),
    "rho": ("density", "kg/m^3"),
    "free_surface": ("1 on the free surface (last step's detector)", "-"),
    "normal": ("unit wall normal into the fluid (x, y, 0) of a wall or dummy particle; 0 for fluid", "-"),
    "wall_id": ("index in the case's [[walls]] of the wall a wall or dummy particle belongs to; -1 for fluid",
                "-"),
}
_VTK_TYPES = {np.dtype("<f8"): "Float64", np.dtype("<i8"): "Int64", np.dtype("<i4"): "Int32",
              np.dtype("u1"): "UInt8"}
_BLOCK = 1 << 15  # bytes per zlib block, as VTK writes them
#: zlib's fastest level: a 9,632-particle snapshot in 19 instead of 42 ms (level 6), 1% larger
_ZLIB_LEVEL = 1


def _data_array(name: str, data: np.ndarray, **attrs) -> str:
    """One binary, zlib-compressed DataArray element (VTK XML, UInt64 headers)."""
    data = np.ascontiguousarray(data)
    data = data.astype(data.dtype.newbyteorder("<"), copy=False)
    raw = data.tobytes()
    blocks = [zlib.compress(raw[i:i + _BLOCK], _ZLIB_LEVEL) for i in range(0, len(raw), _BLOCK)]
    last = len(raw) - (len(blocks) - 1) * _BLOCK if blocks else 0
    header = np.array([len(blocks), _BLOCK, last, *map(len, blocks)], dtype="<u8")
    if data.ndim == 2:
        attrs["NumberOfComponents"] = data.shape[1]
    extra = "".join(f' {k}="{v}"' for k, v in attrs.items())
    return (f'<DataArray type="{_VTK_TYPES[data.dtype]}" Name={quoteattr(name)}{extra} format="binary">'
            + base64.b64encode(header.tobytes()).decode() + base64.b64encode(b"".join(blocks)).decode()
            + "</DataArray>")


def vtu_bytes(ps: ParticleSet, t: float | None = None) -> bytes:
    """The .vtu file of a snapshot (see :func:`write_vtu`)."""
    n = ps.n
    z = np.zeros((n, 1))
    fields = {
        "id": ps.id.astype(np.int64), "kind": ps.kind.astype(np.int32), "p": ps.p,
        "u": np.hstack([ps.u, z]), "rho": ps.rho, "free_surface": ps.free_surface.astype(np.int32),
        "normal": np.hstack([ps.normal, z]), "wall_id": ps.wall_id.astype(np.int32),
    }
    assert list(fields) == list(SNAPSHOT_FIELDS)
    parts = ['<?xml version="1.0"?>',
             '<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian" header_type="UInt64" '
             'compressor="vtkZLibDataCompressor">', "<UnstructuredGrid>"]
    if t is not None:  # ParaView and VTK's XML readers take the time of a lone .vtu from this array
        parts += ["<FieldData>", _data_array("TimeValue", np.array([float(t)]), NumberOfTuples=1), "</FieldData>"]
    parts += [f'<Piece NumberOfPoints="{n}" NumberOfCells="{n}">',
              '<PointData Scalars="p" Vectors="u" Normals="normal">',
              *(_data_array(k, v) for k, v in fields.items()), "</PointData>",
              "<Points>", _data_array("Points", np.hstack([ps.x, z])), "</Points>",
              "<Cells>", _data_array("connectivity", np.arange(n, dtype=np.int64)),
              _data_array("offsets", np.arange(1, n + 1, dtype=np.int64)),
              _data_array("types", np.ones(n, dtype=np.uint8)), "</Cells>",  # VTK_VERTEX
              "</Piece>", "</UnstructuredGrid>", "</VTKFile>", ""]
    return "\n".join(parts).encode()


def write_vtu(path: Path, ps: ParticleSet, t: float | None = None) -> None:
    """One snapshot: a vertex per particle with the arrays of :data:`SNAPSHOT_FIELDS` and, given
    ``t``, the simulated time as FieldData ``TimeValue`` (opens in ParaView; meshio and VTK read it)."""
    Path(path).write_bytes(vtu_bytes(ps, t))


class SnapshotSeries:
    """Snapshots ``DIR/snapshots/frame_NNNNN.vtu`` and the ParaView collection ``DIR/snapshots.pvd``.

    ``entries`` continues a series (a resumed run): frames the run recorded but that are not among
    them - written after the checkpoint - are deleted and the collection rewritten. ``recorder``
    (a :class:`~isph.runtime.rundir.RunDirectory`) lists every frame in the run's manifest before it is
    written; only recorded frames are ever deleted. A frame is written to a temporary file and
    renamed, so a full disk or a kill never leaves a torn .vtu under its final name.
    """

    def __init__(self, run_dir: Path, entries: Sequence[tuple[float, str]] | None = None, recorder=None):
        self.run_dir = Path(run_dir)
        self.folder = self.run_dir / "snapshots"
        self.folder.mkdir(parents=True, exist_ok=True)
        self.pvd = self.run_dir / "snapshots.pvd"
        self.recorder = recorder
        self.entries: list[tuple[float, str]] = [(float(t), str(f)) for t, f in (entries or [])]
        if entries is not None and recorder is not None:
            keep = {f for _, f in self.entries}
            stale = [f for f in recorder.recorded() if f.startswith("snapshots/frame_") and f not in keep]
            for f in stale:
                (self.run_dir / f).unlink(missing_ok=True)
            recorder.forget(*stale)
        if entries is not None:
            self._write_pvd()

    def write(self, t: float, ps: ParticleSet) -> Path:
        name = f"frame_{len(self.entries):05d}.vtu"
        path = self.folder / name
        if self.recorder is not None:
            self.recorder.record(f"snapshots/{name}")
        tmp = self.folder / (name + ".tmp")
        try:
            write_vtu(tmp, ps, t)
            os.replace(tmp, path)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        self.entries.append((t, f"snapshots/{name}"))
        self._write_pvd()
        return path

    def _write_pvd(self) -> None:
        rows = "\n".join(f'    <DataSet timestep="{t:.9g}" part="0" file={quoteattr(f)}/>' for t, f in self.entries)
        tmp = self.pvd.with_suffix(".pvd.tmp")
        tmp.write_text('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n  <Collection>\n'
                       f"{rows}\n  </Collection>\n</VTKFile>\n")
        tmp.replace(self.pvd)


class ProbeWriter:
    """``probes.csv``: a ``t`` column then one column per probe, written row by row.

    ``keep_rows`` continues a file (a resumed run): its header and first ``keep_rows`` rows are
    kept, anything after them (written after the checkpoint, or torn by a kill) is dropped.

    Beside it, ``probes.json`` describes each column (:func:`probe_columns`): written when the
    file is started (or continued without one) from ``case``, else from the run's ``case.toml``
    next to it; the CSV itself stays plain.
    """

    def __init__(self, path: Path, names: Sequence[str], keep_rows: int | None = None, case=None):
        self.path = Path(path)
        header = ",".join(["t", *names])
        # line-buffered: every row reaches the file at once, so a full disk or a kill loses none
        # of the rows before it
        if keep_rows is None:
            self._fh = self.path.open("w", newline="", buffering=1)
            self._csv = csv.writer(self._fh, lineterminator="\n")
            self._csv.writerow(["t", *names])
            self.rows = 0
        else:
            lines = self.path.read_text().split("\n") if self.path.exists() else []
            if not lines or lines[0].strip() != header or len(lines) < keep_rows + 1:
                raise ValueError(f"{self.path} does not hold the {keep_rows} probe rows of the checkpoint")
            tmp = self.path.with_name(self.path.name + ".tmp")
            tmp.write_text("\n".join(lines[:keep_rows + 1]) + "\n")
            tmp.replace(self.path)
            self._fh = self.path.open("a", newline="", buffering=1)
            self._csv = csv.writer(self._fh, lineterminator="\n")
            self.rows = keep_rows
        notes = self.path.with_name(COLUMNS_NAME)
        if keep_rows is None or not notes.exists():
            _write_columns(notes, names, case)

    def write(self, t: float, values: Sequence[float]) -> None:
        self._csv.writerow([f"{t:.9g}", *("nan" if math.isnan(v) else f"{v:.9g}" for v in values)])
        self.rows += 1

    def flush(self) -> None:
        """Everything written so far is on disk (before a checkpoint counts it)."""
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        self._fh.close()


def _strict(value):
    """``value`` with non-finite floats as None (strict JSON has no NaN or Infinity)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_strict(v) for v in value]
    return value


#: probe kind -> (unit, the keys that place it, definition) of its column in probes.csv (as
#: docs/cases.md defines the probes)
PROBE_COLUMNS = {
    "pressure": ("Pa", ("position", "wall", "height", "size"),
                 "mean over the sensor face (size along its wall segment) of the wall-line pressure; the dynamic "
                 "pressure (total minus rho0 |g| (still_water_level - y)) when still_water_level is set"),
    "wave_gauge": ("m", ("x", "window", "reading", "datum"),
                   "free-surface elevation at abscissa x above datum: the top of the water column standing on the "
                   "bed (reading = connected) or the highest fluid within the window (reading = highest)"),
    "surge_front": ("m", ("x", "direction"), "distance of the foremost fluid from the origin x (default: the "
                                              "initial fluid's trailing edge) along direction"),
    "column_height": ("m", ("x", "window", "reading", "datum"),
                      "height of the water column at abscissa x above datum (reading as for wave_gauge)"),
    "runup": ("m", ("wall", "x", "window", "datum"), "highest water on the last segment of wall `wall`, above "
                                                      "datum"),
}
COLUMNS_NAME = "probes.json"


def probe_columns(case) -> dict:
    """The description of probes.csv: for each column its name, kind, unit, definition, the keys
    that place the probe (position, abscissa, wall) and all its settings."""
    from ..setup.config import case_to_dict

    columns = [{"name": "t", "kind": "time", "unit": "s", "definition": "simulated time of the sample"}]
    for probe in case.probes:
        unit, where, definition = PROBE_COLUMNS[probe.kind]
        settings = {k: v for k, v in case_to_dict(probe).items() if k not in ("name", "kind")}
        columns.append({"name": probe.name, "kind": probe.kind, "unit": unit, "definition": definition,
                        **{k: settings[k] for k in where if k in settings}, "settings": settings})
    return {"file": "probes.csv", "case": case.name, "dx": case.resolution.dx, "columns": columns}


def _write_columns(path: Path, names: Sequence[str], case) -> None:
    if case is None and path.with_name("case.toml").is_file():
        from ..setup.config import CaseError, load_case_file

        try:
            case = load_case_file(path.with_name("case.toml"))
        except CaseError:
            case = None
    if case is None or [p.name for p in case.probes] != list(names):
        return  # nothing known about the columns: no notes rather than wrong ones
    write_json(path, probe_columns(case))


def read_probe_columns(run_dir: Path) -> dict[str, dict]:
    """Column name -> its description from ``run_dir/probes.json`` (empty if there is none)."""
    path = Path(run_dir) / COLUMNS_NAME
    try:
        return {c["name"]: c for c in json.loads(path.read_text())["columns"]}
    except (OSError, ValueError, KeyError, TypeError):
        return {}


def describe_probes(run_dir: Path) -> dict[str, dict]:
    """Column name -> description of a run's probes.csv: from probes.json, else from the run's
    case.toml (a run written before probes.json existed); empty if neither is there."""
    columns = read_probe_columns(run_dir)
    case_toml = Path(run_dir) / "case.toml"
    if not columns and case_toml.is_file():
        from ..setup.config import CaseError, load_case_file

        try:
            columns = {c["name"]: c for c in probe_columns(load_case_file(case_toml))["columns"]}
        except (CaseError, OSError):
            columns = {}
    return columns


def write_json(path: Path, data: dict) -> None:
    """Strict JSON (NaN and infinities written as null), atomically."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(_strict(data), indent=1, allow_nan=False) + "\n")
    tmp.replace(path)


def read_probes(run_dir: Path) -> tuple[list[str], np.ndarray]:
    """(column names, data) of ``run_dir/probes.csv``; 'nan' entries read as NaN. A run still in
    progress may have an empty file or a last line being written: both read as no (more) rows."""
    text = (Path(run_dir) / "probes.csv").read_text()
    lines = text.splitlines()
    if text and not text.endswith("\n"):
        lines = lines[:-1]  # a row still being written
    if not lines:
        return [], np.zeros((0, 0))
    header = lines[0].split(",")
    if len(lines) < 2:
        return header, np.zeros((0, len(header)))
    return header, np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]])


def read_pvd(run_dir: Path) -> list[tuple[float, Path]]:
    """(time, .vtu path) of every frame listed in ``run_dir/snapshots.pvd``."""
    import warnings
    import xml.etree.ElementTree as ET

    from ..errors import RunWarning

    pvd = Path(run_dir) / "snapshots.pvd"
    frames = [(float(d.get("timestep")), pvd.parent / d.get("file")) for d in ET.parse(pvd).getroot().iter("DataSet")]
    missing = [f for _, f in frames if not f.is_file()]
    if missing:  # deleted by hand: the others are still good
        warnings.warn(RunWarning(f"{len(missing)} snapshot(s) listed in {pvd} are missing ({missing[0].name}"
                                 f"{', ...' if len(missing) > 1 else ''}); they are left out"), stacklevel=2)
    return [(t, f) for t, f in frames if f.is_file()]
