"""`isph run` end to end on a coarse still tank: outputs, summary, probes, and a clean failure."""

import csv
import json

import meshio
import pytest

COARSE = ["--set", "resolution.dx=0.025", "--set", "time.t_end=0.03", "--set", "output.snapshot_interval=0.01",
          "--quiet"]


@pytest.fixture(scope="module")
def still_run(tmp_path_factory, isph_main):
    out = tmp_path_factory.mktemp("still")
    assert isph_main("run", "still_tank", "--out", out, *COARSE) == 0
    return out


def test_run_writes_the_resolved_case_probes_snapshots_and_summary(still_run):
    for name in ("case.toml", "probes.csv", "snapshots.pvd", "summary.json"):
        assert (still_run / name).exists(), name
    summary = json.loads((still_run / "summary.json").read_text())
    for key in ("steps", "t_end", "wall_seconds", "n_particles", "n_fluid", "particle_steps_per_second",
                "ppe_iterations_mean", "ppe_iterations_max", "scheme"):
        assert key in summary
    assert summary["status"] == "completed" and summary["steps"] == 30
    assert summary["t_end"] == pytest.approx(0.03)
    frames = sorted((still_run / "snapshots").glob("*.vtu"))
    assert len(frames) == 4  # t = 0, 0.01, 0.02, 0.03
    mesh = meshio.read(frames[-1])
    assert {"p", "u", "rho", "kind", "free_surface"} <= set(mesh.point_data)
    assert len(mesh.points) == summary["n_particles"]


def test_bed_pressure_probe_reads_the_hydrostatic_pressure(still_run):
    rows = list(csv.DictReader((still_run / "probes.csv").open()))
    assert list(rows[0]) == ["t", "P_bed", "G_mid"]
    last = rows[-1]
    assert float(last["P_bed"]) == pytest.approx(1000 * 9.81 * 0.5, rel=0.01)
    assert float(last["G_mid"]) == pytest.approx(0.5, abs=0.005)


def test_resolved_case_reruns_as_is(still_run, tmp_path, isph_cli):
    proc = isph_cli("check", str(still_run / "case.toml"))
    assert proc.returncode == 0, proc.stderr


def test_a_failed_solve_stops_the_run_with_a_message_and_keeps_the_last_good_state(tmp_path, isph_cli):
    proc = isph_cli("run", "still_tank", "--out", str(tmp_path), *COARSE,
                    "--set", "solver.ppe.max_iterations=1", "--set", "solver.ppe.rtol=1e-12")
    assert proc.returncode == 1
    assert "did not converge" in proc.stderr and "Traceback" not in proc.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["steps"] == 0
    assert (tmp_path / "snapshots.pvd").exists()


def test_bad_overrides_are_one_line_errors(tmp_path, isph_cli):
    proc = isph_cli("run", "still_tank", "--out", str(tmp_path), "--set", "time.dt=-1", "--quiet")
    assert proc.returncode == 2 and "time.dt: must be > 0" in proc.stderr and "Traceback" not in proc.stderr


def test_plot_writes_probe_and_snapshot_figures(still_run, isph_cli):
    proc = isph_cli("plot", str(still_run))
    assert proc.returncode == 0, proc.stderr
    pngs = sorted(p.name for p in (still_run / "plots").glob("*.png"))
    assert "probes.png" in pngs and sum(n.startswith("snapshot_") for n in pngs) == 4
    assert all((still_run / "plots" / n).stat().st_size > 5000 for n in pngs)


def test_plot_refuses_a_directory_that_is_not_a_run(tmp_path, isph_cli):
    proc = isph_cli("plot", str(tmp_path))
    assert proc.returncode == 2 and "not a run directory" in proc.stderr and "Traceback" not in proc.stderr


def test_a_short_dam_break_plots_its_martin_moyce_comparison(tmp_path, isph_cli):
    run = tmp_path / "db"
    proc = isph_cli("run", "dam_break", "--out", str(run), "--quiet", "--set", "resolution.dx=0.05",
                    "--set", "time.t_end=0.1", "--set", "output.snapshot_interval=0.05")
    assert proc.returncode == 0, proc.stderr
    proc = isph_cli("plot", str(run), "--compare", str(tmp_path / "cmp.png"))
    assert proc.returncode == 0, proc.stderr
    assert (run / "plots" / "martin_moyce.png").stat().st_size > 5000
    assert (tmp_path / "cmp.png").stat().st_size > 5000


def test_the_last_step_is_never_a_sliver():
    from isph.runtime.simulation import _land_on

    assert _land_on(1.0, 0.3) == 0.3
    assert _land_on(0.35, 0.3) == 0.175  # two halves, not 0.3 + 0.05
    assert _land_on(0.3, 0.3) == 0.3 and _land_on(0.1, 0.3) == 0.1


def test_fluid_spilled_over_a_wall_is_no_part_of_the_surge_front():
    from isph.runtime.probes import ProbeSet
    from isph.setup.cases import load_case
    from isph.setup.initial_state import build_particles

    case = load_case("dam_break", ["resolution.dx=0.05"])
    ps = build_particles(case)
    probes = ProbeSet(case, ps)
    front = probes.names.index("front")
    before = probes.sample(ps)[front]
    ps.x[0] = [2.6, 0.5]  # one particle flew over the right wall (x = 2.0)
    assert probes.sample(ps)[front] == before
    assert int(ps.n_fluid - probes.inside(ps).sum()) == 1
