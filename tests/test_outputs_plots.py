"""Figures: pressure snapshots in a perceptually uniform colour map, probe axes with their units."""

import matplotlib.collections
import matplotlib.figure
import numpy as np
import pytest

from isph.runtime.io import ProbeWriter, SnapshotSeries
from isph.setup.cases import load_case
from isph.setup.config import dump_case
from isph.setup.initial_state import build_particles
from isph.study.plots import SNAPSHOT_CMAP, plot_probe_overlay, plot_run, plot_snapshot_panels, probe_units


@pytest.fixture
def saved(monkeypatch):
    """Every figure saved: (file name, y labels of its axes, colour maps of its scatters)."""
    seen = []
    savefig = matplotlib.figure.Figure.savefig

    def record(fig, path, *args, **kwargs):
        cmaps = [c.get_cmap().name for ax in fig.axes for c in ax.collections
                 if isinstance(c, matplotlib.collections.PathCollection) and c.get_array() is not None]
        seen.append((str(path), [ax.get_ylabel() for ax in fig.axes], cmaps))
        return savefig(fig, path, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", record)
    return seen


def _run_dir(tmp_path, with_notes=True):
    """A run directory as a run writes it: case.toml, probes.csv (+ probes.json), two snapshots."""
    case = load_case("still_tank", ["resolution.dx=0.05"])
    ps = build_particles(case)
    (tmp_path / "case.toml").write_text(dump_case(case))
    writer = ProbeWriter(tmp_path / "probes.csv", [p.name for p in case.probes], case=case if with_notes else None)
    for t in (0.0, 0.1, 0.2):
        writer.write(t, [4900.0 + t, 0.5 - t])
    writer.close()
    if not with_notes:
        (tmp_path / "probes.json").unlink(missing_ok=True)
    series = SnapshotSeries(tmp_path)
    series.write(0.0, ps)
    ps.p[:] = np.linspace(0.0, 5000.0, ps.n)
    series.write(0.2, ps)
    return tmp_path


def test_snapshots_use_a_perceptually_uniform_map_and_probe_axes_have_units(tmp_path, saved):
    assert SNAPSHOT_CMAP in ("viridis", "cividis")
    written = plot_run(_run_dir(tmp_path))
    assert len(written) == 3
    by_name = {p.rsplit("/", 1)[-1]: (labels, cmaps) for p, labels, cmaps in saved}
    assert by_name["probes.png"][0] == ["P_bed (Pa)", "G_mid (m)"]
    snaps = [v for k, v in by_name.items() if k.startswith("snapshot_")]
    assert len(snaps) == 2 and all(cmaps == [SNAPSHOT_CMAP] for _, cmaps in snaps)
    plot_snapshot_panels(tmp_path, [0.0, 0.2], 1.0, 5000.0, tmp_path / "panels.png")
    assert saved[-1][2] == [SNAPSHOT_CMAP, SNAPSHOT_CMAP]


def test_units_come_from_the_case_when_a_run_has_no_probes_json(tmp_path, saved):
    run = _run_dir(tmp_path, with_notes=False)
    assert not (run / "probes.json").exists()
    assert probe_units(run) == {"t": "s", "P_bed": "Pa", "G_mid": "m"}
    plot_run(run)
    assert [labels for p, labels, _ in saved if p.endswith("probes.png")] == [["P_bed (Pa)", "G_mid (m)"]]
    (run / "case.toml").unlink()
    assert probe_units(run) == {}  # nothing known: plain names, no made-up unit
    plot_probe_overlay([("a", "c1ki", np.arange(3.0), np.ones(3))], "G_mid", tmp_path / "o.png", unit="m")
    assert saved[-1][1] == ["G_mid (m)"]
