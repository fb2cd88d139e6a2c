"""`isph schema`: the case format as JSON Schema, agreeing with the case loader on every built-in case
and on broken ones."""

import copy
import json
import tomllib
from importlib import resources
from pathlib import Path

import pytest

from isph.setup.config import CaseError, case_from_dict
from isph.setup.schema import DRAFT, case_schema

jsonschema = pytest.importorskip("jsonschema")

CASES = sorted(Path(str(p)) for p in resources.files("isph.setup.cases").iterdir() if p.name.endswith(".toml"))


@pytest.fixture(scope="module")
def validator():
    schema = case_schema()
    assert schema["$schema"] == DRAFT
    jsonschema.Draft202012Validator.check_schema(schema)  # a valid draft 2020-12 schema
    return jsonschema.Draft202012Validator(schema)


def _loader_accepts(data) -> bool:
    try:
        case_from_dict(copy.deepcopy(data))
    except CaseError:
        return False
    return True


@pytest.mark.parametrize("path", CASES, ids=lambda p: p.stem)
def test_every_built_in_case_is_valid(validator, path):
    data = tomllib.loads(path.read_text())
    assert [e.message for e in validator.iter_errors(data)] == []


def _dam_break():
    return tomllib.loads(next(p for p in CASES if p.stem == "dam_break").read_text())


_DROP = object()


def _edit(data, key: str, value):
    """Set (or with _DROP remove) a dotted key; list items are addressed by index."""
    *parents, last = key.split(".")
    for part in parents:
        data = data[int(part)] if isinstance(data, list) else data.setdefault(part, {})
    if value is _DROP:
        del data[last]
    else:
        data[last] = value


@pytest.mark.parametrize("key, value, fragment", [
    ("resolution.dx", "0.01", "is not of type 'number'"),
    ("time.t_end", True, "is not of type 'number'"),
    ("solver.ppe.max_iterations", 2.5, "is not of type 'integer'"),
    ("colour", "blue", "Additional properties"),
    ("solver.ppe.tolerance", 1e-6, "Additional properties"),
    ("probes.0.sise", 0.1, "Additional properties"),
    ("resolution.dx", _DROP, "'dx' is a required property"),
    ("time", _DROP, "'time' is a required property"),
    ("resolution.h_over_dx", 5.0, "maximum"),
    ("resolution.dx", 0.0, "less than or equal to the minimum"),
    ("solver.scheme", "simple", "is not one of"),
    ("walls.0.points", [[0.0, 1.0]], "too short"),
    ("physics.gravity", [0.0, -9.81, 0.0], "too long"),
    ("fluid", [], "should be non-empty"),
    ("walls.0.motion", {"law": "sinusoid", "amplitude": 0.1}, "'period' is a required"),
])
def test_a_broken_case_is_rejected_by_the_schema_and_the_loader(validator, key, value, fragment):
    data = _dam_break()
    _edit(data, key, value)
    messages = [e.message for e in validator.iter_errors(data)]
    assert any(fragment in m for m in messages), messages
    assert not _loader_accepts(data)


def _leaves(node, path=()):
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _leaves(v, (*path, k))
    elif isinstance(node, list) and node and all(isinstance(v, dict) for v in node):
        for i, v in enumerate(node):
            yield from _leaves(v, (*path, i))
    else:
        yield path, node


def _set(data, path, value):
    for k in path[:-1]:
        data = data[k]
    data[path[-1]] = value


@pytest.mark.parametrize("path", CASES, ids=lambda p: p.stem)
def test_schema_and_loader_agree_on_a_wrong_type_or_unknown_key_anywhere(validator, path):
    data = tomllib.loads(path.read_text())
    wrong = {bool: "yes", str: 3, int: "3", float: "3.0", list: "[1, 2]"}
    checked = 0
    for where, value in _leaves(data):
        broken = copy.deepcopy(data)
        _set(broken, where, wrong[type(value)])
        assert not validator.is_valid(broken) and not _loader_accepts(broken), where
        renamed = copy.deepcopy(data)
        _set(renamed, (*where[:-1], f"{where[-1]}_typo"), value)
        assert not validator.is_valid(renamed) and not _loader_accepts(renamed), where
        checked += 1
    assert checked > 10


def test_isph_schema_prints_the_schema_and_writes_it_to_a_file(tmp_path, isph_cli):
    proc = isph_cli("schema")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout) == case_schema()
    out = tmp_path / "case.schema.json"
    proc = isph_cli("schema", "--out", str(out))
    assert proc.returncode == 0 and json.loads(out.read_text()) == case_schema()
    proc = isph_cli("schema", "--out", str(tmp_path / "no" / "x.json"))
    assert proc.returncode == 2 and "cannot write" in proc.stderr and "Traceback" not in proc.stderr


def test_every_key_documents_its_unit_and_meaning():
    def walk(node, key=""):
        if node.get("type") == "object":
            for name, sub in node["properties"].items():
                yield from walk(sub, f"{key}.{name}".lstrip("."))
        elif node.get("type") == "array" and "items" in node and node["items"].get("type") == "object":
            yield from walk(node["items"], key + "[]")
        else:
            yield key, node

    keys = dict(walk(case_schema()))
    assert keys["resolution.dx"]["description"].endswith("[m]")
    assert keys["time.t_end"]["exclusiveMinimum"] == 0.0
    assert keys["probes[].kind"]["enum"][0] == "pressure"
    assert all(node.get("description") for node in keys.values())
