"""Snapshots for analysis: stable particle ids, wall normals and wall ids, the time inside each .vtu;
probes.json beside a plain probes.csv."""

import csv
import json

import meshio
import numpy as np
import pytest

from isph.runtime import checkpoint
from isph.runtime.checkpoint import CheckpointError, RunState
from isph.runtime.io import PROBE_COLUMNS, SNAPSHOT_FIELDS, ProbeWriter, read_probe_columns, read_pvd, write_vtu
from isph.setup.cases import load_case
from isph.setup.config import PROBE_KINDS, dump_case
from isph.setup.initial_state import build_particles
from isph.sph.particles import Kind


@pytest.fixture(scope="module")
def tank():
    case = load_case("still_tank", ["resolution.dx=0.05"])
    return case, build_particles(case)


def _drop_every_third(ps):
    return ps.without_fluid(np.arange(ps.n_fluid) % 3 == 0)


def test_ids_are_given_at_build_and_survive_the_removal_of_fluid(tank):
    _, ps = tank
    assert np.array_equal(ps.id, np.arange(ps.n))
    drop = np.arange(ps.n_fluid) % 3 == 0
    kept = _drop_every_third(ps)
    before = np.concatenate([np.flatnonzero(~drop), np.arange(ps.n_fluid, ps.n)])
    assert np.array_equal(kept.id, ps.id[before])  # nobody renumbered
    assert np.array_equal(kept.x, ps.x[before])
    assert len(np.unique(kept.id)) == kept.n
    # a second removal still refers to the first numbering
    again = kept.without_fluid(np.arange(kept.n_fluid) == 0)
    assert again.id[0] == kept.id[1] and again.id[-1] == ps.n - 1


def test_checkpoint_keeps_the_ids_and_refuses_an_older_format(tank, tmp_path, monkeypatch):
    case, ps = tank
    ps = _drop_every_third(ps)
    path = tmp_path / "checkpoint.npz"
    checkpoint.save(path, dump_case(case), ps, RunState(t=0.5), None)
    ps2, _, _ = checkpoint.load(path, dump_case(case))
    assert np.array_equal(ps2.id, ps.id) and ps2.id[0] == 1
    monkeypatch.setattr(checkpoint, "FORMAT_VERSION", 2)
    checkpoint.save(path, dump_case(case), ps, RunState(t=0.5), None)
    monkeypatch.undo()
    with pytest.raises(CheckpointError, match="format 2, this isph reads 3.*older isph.*from the start"):
        checkpoint.load(path, dump_case(case))


def _check_snapshot_arrays(ps, data: dict) -> None:
    assert np.array_equal(data["id"], ps.id)
    assert np.array_equal(data["kind"], ps.kind)
    assert np.array_equal(data["wall_id"], ps.wall_id)
    normal = np.asarray(data["normal"])
    assert normal.shape == (ps.n, 3) and np.array_equal(normal[:, :2], ps.normal) and not normal[:, 2].any()
    boundary = np.asarray(data["kind"]) != Kind.FLUID
    assert np.allclose(np.hypot(normal[boundary, 0], normal[boundary, 1]), 1.0)  # unit normals on walls
    assert not normal[~boundary].any() and (np.asarray(data["wall_id"])[~boundary] == -1).all()
    assert (np.asarray(data["wall_id"])[boundary] >= 0).all()


def test_a_snapshot_read_back_with_meshio_carries_ids_normals_wall_ids_and_time(tank, tmp_path):
    _, ps = tank
    ps = _drop_every_third(ps)
    ps.p[:] = np.random.default_rng(3).normal(size=ps.n)
    path = tmp_path / "frame.vtu"
    write_vtu(path, ps, 0.375)
    mesh = meshio.read(path)
    assert set(mesh.point_data) == set(SNAPSHOT_FIELDS)
    assert mesh.field_data["TimeValue"].tolist() == [0.375]
    assert np.array_equal(mesh.points[:, :2], ps.x) and np.array_equal(mesh.point_data["p"], ps.p)
    assert mesh.cells[0].type == "vertex" and len(mesh.cells[0].data) == ps.n
    _check_snapshot_arrays(ps, mesh.point_data)
    dummy = ps.kind == Kind.DUMMY  # a dummy particle belongs to the wall of the particle it mirrors
    assert np.array_equal(mesh.point_data["wall_id"][dummy], ps.wall_id[ps.owner[dummy]])
    write_vtu(path, ps)
    assert "TimeValue" not in meshio.read(path).field_data


def test_vtk_reads_the_snapshot_time_as_paraview_does(tank, tmp_path):
    vtk = pytest.importorskip("vtk")
    from vtk.util.numpy_support import vtk_to_numpy

    _, ps = tank
    ps = _drop_every_third(ps)
    path = tmp_path / "frame.vtu"
    write_vtu(path, ps, 1.25)
    reader = vtk.vtkXMLUnstructuredGridReader()
    reader.SetFileName(str(path))
    reader.UpdateInformation()
    info = reader.GetOutputInformation(0)
    steps = vtk.vtkStreamingDemandDrivenPipeline.TIME_STEPS()
    assert info.Has(steps) and tuple(info.Get(steps)) == (1.25,)  # the reader reports the time
    reader.Update()
    grid = reader.GetOutput()
    assert grid.GetNumberOfPoints() == ps.n and grid.GetNumberOfCells() == ps.n
    assert grid.GetFieldData().GetArray("TimeValue").GetValue(0) == 1.25
    pd = grid.GetPointData()
    assert pd.GetNormals().GetName() == "normal"
    _check_snapshot_arrays(ps, {name: vtk_to_numpy(pd.GetArray(name)) for name in ("id", "kind", "normal",
                                                                                   "wall_id")})
    assert np.array_equal(vtk_to_numpy(grid.GetPoints().GetData())[:, :2], ps.x)


def test_a_run_writes_the_time_into_every_frame_and_describes_its_probe_columns(tmp_path):
    from isph.runtime.simulation import run_case

    case = load_case("still_tank", ["resolution.dx=0.05", "time.t_end=0.02", "output.snapshot_interval=0.01",
                                    "output.probe_interval=0.005"])
    run_case(case, tmp_path, progress=False)
    frames = read_pvd(tmp_path)
    assert len(frames) == 3
    ids = None
    for t, frame in frames:
        mesh = meshio.read(frame)
        assert mesh.field_data["TimeValue"][0] == pytest.approx(t, rel=1e-8, abs=1e-12)
        ids = mesh.point_data["id"] if ids is None else ids
        assert np.array_equal(mesh.point_data["id"], ids)
    with open(tmp_path / "probes.csv", newline="") as fh:
        header = next(csv.reader(fh))  # a plain CSV: the header is the first line
    notes = json.loads((tmp_path / "probes.json").read_text())
    assert [c["name"] for c in notes["columns"]] == header == ["t", "P_bed", "G_mid"]
    cols = read_probe_columns(tmp_path)
    assert (cols["t"]["unit"], cols["P_bed"]["unit"], cols["G_mid"]["unit"]) == ("s", "Pa", "m")
    assert cols["P_bed"]["kind"] == "pressure" and cols["P_bed"]["position"] == [0.5, 0.0]
    assert cols["P_bed"]["size"] == 0.05 and cols["G_mid"]["x"] == 0.5
    assert cols["G_mid"]["settings"]["datum"] == 0.0 and cols["P_bed"]["definition"]


def test_every_probe_kind_has_a_unit_and_a_definition():
    assert set(PROBE_COLUMNS) == set(PROBE_KINDS)
    for unit, where, definition in PROBE_COLUMNS.values():
        assert unit in ("Pa", "m") and where and definition


def test_probe_notes_follow_the_case_given_or_beside_and_are_never_guessed(tmp_path):
    case = load_case("dam_break", [])
    names = [p.name for p in case.probes]
    ProbeWriter(tmp_path / "probes.csv", names, case=case).close()
    cols = read_probe_columns(tmp_path)
    assert list(cols) == ["t", *names] and {cols[n]["kind"] for n in names} == {p.kind for p in case.probes}
    # continued without notes: written again from the case.toml beside it
    (tmp_path / "probes.json").unlink()
    (tmp_path / "case.toml").write_text(dump_case(case))
    ProbeWriter(tmp_path / "probes.csv", names, keep_rows=0).close()
    assert list(read_probe_columns(tmp_path)) == ["t", *names]
    # a column list that is not the case's: no notes rather than wrong ones
    other = tmp_path / "other"
    other.mkdir()
    (other / "case.toml").write_text(dump_case(case))
    ProbeWriter(other / "probes.csv", ["a", "b"]).close()
    assert not (other / "probes.json").exists() and read_probe_columns(other) == {}


def test_the_outputs_page_documents_every_snapshot_array_and_probe_kind():
    from pathlib import Path

    page = (Path(__file__).parents[1] / "docs" / "outputs.md").read_text()
    for name, (_, unit) in SNAPSHOT_FIELDS.items():
        assert f"| `{name}` |" in page, name
    for kind, (unit, _, _) in PROBE_COLUMNS.items():
        assert f"| `{kind}` | {unit} |" in page, kind
    assert "TimeValue" in page and "isph schema" in page and "--export nc" in page
