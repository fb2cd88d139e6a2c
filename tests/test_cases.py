"""Built-in cases load, build, and `isph cases` / `isph check` report them or their problems."""

from pathlib import Path

import numpy as np
import pytest

from isph.setup.cases import builtin_cases, load_case
from isph.setup.config import CaseError, schema_markdown, schema_rows
from isph.setup.initial_state import build_particles


@pytest.mark.parametrize("name", sorted(builtin_cases()))
def test_every_builtin_case_builds(name):
    ps = build_particles(load_case(name))
    assert ps.n_fluid > 0 and ps.n_wall > 0 and ps.n_dummy > 0


def test_dam_break_has_the_papers_particle_count_and_probe_names():
    case = load_case("dam_break")
    assert build_particles(case).n_fluid == 60 * 120
    assert [p.name for p in case.probes] == ["front", "column", "P1", "P2"]


def test_zhou_case_has_the_experiments_geometry_and_probes():
    case = load_case("zhou_dam_break")
    ps = build_particles(case)
    assert ps.n_fluid == round(1.2 / case.resolution.dx) * round(0.6 / case.resolution.dx)
    probes = {p.name: p for p in case.probes}
    assert probes["P"].position == (3.22, 0.16) and probes["P"].size == 0.09
    assert probes["H1"].x == 2.725 and probes["H2"].x == 2.228


@pytest.mark.parametrize("ratio, counts", [(1, (400, 1600, 4900)), (2, (800, 3200, 9800)),
                                           (4, (1600, 6400, 19600))])
def test_height_series_cases_have_the_papers_particle_counts(ratio, counts):
    for dx, n in zip((0.025, 0.0125, 0.5 / 70), counts):
        ps = build_particles(load_case(f"dam_break_series_hl{ratio}", [f"resolution.dx={dx!r}"]))
        assert ps.n_fluid == n


def test_dry_walls_start_at_zero_pressure_and_wet_walls_hydrostatic():
    case = load_case("zhou_dam_break", ["resolution.dx=0.03"])
    ps = build_particles(case)
    xb, pb = ps.x[ps.boundary], ps.p[ps.boundary]
    far_wall = xb[:, 0] > 3.0
    assert np.all(pb[far_wall] == 0.0)  # no water within the kernel support of the impact wall
    foot = (xb[:, 0] < 0.0) & (xb[:, 1] < 0.05) & (xb[:, 1] > 0.0)
    assert np.all(pb[foot] > 0.9 * 1000.0 * 9.81 * 0.55)


def test_unknown_case_names_the_choices():
    with pytest.raises(CaseError, match="neither a built-in case"):
        load_case("no_such_case")


def test_cases_command_lists_one_line_per_case(isph_cli):
    out = isph_cli("cases")
    assert out.returncode == 0
    assert len(out.stdout.strip().splitlines()) == len(builtin_cases())


def test_check_reports_every_problem_on_its_own_line_without_a_traceback(tmp_path, isph_cli):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\n[resolution]\ndx = -0.01\nspeed = 3\n[time]\nt_end = 1.0\n')
    out = isph_cli("check", str(bad))
    assert out.returncode == 2 and "Traceback" not in out.stderr
    lines = out.stderr.strip().splitlines()
    assert any("resolution.dx" in line for line in lines)
    assert any("resolution.speed: unknown key" in line for line in lines)
    assert any("time.dt: required key is missing" in line for line in lines)


def test_check_accepts_overrides(isph_cli):
    out = isph_cli("check", "still_tank", "--set", "resolution.dx=0.02")
    assert out.returncode == 0 and "1250 fluid" in out.stdout


def test_docs_case_reference_lists_every_key():
    text = (Path(__file__).parents[1] / "docs" / "cases.md").read_text()
    for key, *_ in schema_rows():
        assert f"`{key}`" in text, key


def test_docs_case_table_is_the_generated_one():
    """docs/cases.md carries the table `python -m isph.setup.config` prints (defaults and meanings in sync)."""
    text = (Path(__file__).parents[1] / "docs" / "cases.md").read_text()
    assert schema_markdown() in text


def test_the_worked_example_in_the_docs_builds(tmp_path):
    text = (Path(__file__).parents[1] / "docs" / "cases.md").read_text()
    block = text.split("```toml\n", 1)[1].split("```", 1)[0]
    path = tmp_path / "beach_tank.toml"
    path.write_text(block)
    from isph.setup.config import load_case_file

    case = load_case_file(path)
    ps = build_particles(case)
    assert ps.n_fluid > 0 and [p.name for p in case.probes] == ["G1", "P_slope"]
