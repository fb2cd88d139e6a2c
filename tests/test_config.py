"""The case schema: every problem reported at once, naming its key; overrides; TOML round trip."""

import tomllib

import pytest

from isph.setup.config import CaseError, apply_overrides, case_from_dict, dump_case, schema_rows

BASE = {"name": "c", "resolution": {"dx": 0.01}, "time": {"t_end": 1.0, "dt": 1e-3},
        "walls": [{"name": "tank", "points": [[0, 1], [0, 0], [1, 0], [1, 1]]}],
        "fluid": [{"name": "water", "min": [0, 0], "max": [0.5, 0.5]}]}


def _problems(data):
    with pytest.raises(CaseError) as info:
        case_from_dict(data)
    return info.value.problems


def test_defaults_fill_in_and_the_case_is_usable():
    case = case_from_dict(BASE)
    assert case.solver.scheme == "c1ki" and case.solver.ppe.alpha == 0.01
    assert case.h == pytest.approx(0.013)


def test_unknown_keys_are_rejected_with_their_names():
    problems = _problems({**BASE, "resolution": {"dx": 0.01, "hh": 2}, "colour": "blue"})
    assert any("resolution.hh: unknown key" in p for p in problems)
    assert any("colour: unknown key" in p for p in problems)


def test_all_problems_are_reported_together():
    data = {**BASE, "resolution": {"dx": -1.0}, "solver": {"scheme": "kgc"}, "time": {"t_end": 1.0}}
    problems = _problems(data)
    assert any("resolution.dx: must be > 0" in p for p in problems)
    assert any("solver.scheme: 'kgc' is not one of sph, sfdi, mls, c1ki" in p for p in problems)
    assert any("time.dt: required key is missing" in p for p in problems)


@pytest.mark.parametrize("key, value, fragment", [
    ("gravity", [0, "x"], "physics.gravity: expected two numbers"),
    ("rho0", 0.0, "physics.rho0: must be > 0"),
    ("nu", True, "physics.nu: expected a finite number"),
])
def test_bad_physics_values_name_the_key(key, value, fragment):
    assert any(fragment in p for p in _problems({**BASE, "physics": {key: value}}))


def test_duplicate_names_and_inverted_rectangles_are_rejected():
    data = {**BASE, "fluid": [{"name": "w", "min": [0, 0], "max": [0.5, 0.5]},
                              {"name": "w", "min": [0.5, 0.5], "max": [0.2, 0.9]}]}
    problems = _problems(data)
    assert any("'w' is used more than once" in p for p in problems)
    assert any("fluid[1].max" in p for p in problems)


def test_overrides_reach_tables_and_named_list_items():
    data = tomllib.loads(dump_case(case_from_dict(BASE)))
    apply_overrides(data, ["time.t_end=0.5", "solver.scheme=mls", "fluid.water.max=[0.4, 0.4]"])
    case = case_from_dict(data)
    assert case.time.t_end == 0.5 and case.solver.scheme == "mls" and case.fluid[0].max == (0.4, 0.4)
    with pytest.raises(CaseError, match="no item named 'lake'"):
        apply_overrides(data, ["fluid.lake.max=[1, 1]"])


def test_resolved_case_round_trips_through_toml():
    case = case_from_dict(BASE)
    assert case_from_dict(tomllib.loads(dump_case(case))) == case


def test_every_key_has_a_unit_column_and_a_meaning():
    rows = list(schema_rows())
    assert len(rows) > 40
    assert all(meaning for _, _, _, _, meaning, _ in rows)


def test_every_number_with_a_range_shows_it_in_the_docs_table():
    allowed = {key: a for key, kind, _, _, _, a in schema_rows()}
    assert allowed["physics.rho0"] == "0 < v <= 100000"
    assert allowed["time.cfl"] == "0 <= v <= 1"
    assert allowed["solver.scheme"].startswith("`sph`")
