"""The solver's method families are plug-ins (docs/plugins.md): a plug-in registered here is a valid case value
and runs; an unknown name is a one-line error naming the choices; every method switch of the schema maps to a
registered plug-in; "off" is a no-op object."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from isph import api
from isph.registry import Registry, UnknownChoiceError
from isph.setup import config
from isph.setup.config import CaseError, case_from_dict
from isph.solver.plugins import FAMILIES, SWITCHES
from isph.solver.stepping import Model
from isph.solver.walls import BOUNDARY_MODELS, ExtrapolatedWalls

SOLVER = Path(__file__).resolve().parents[1] / "src" / "isph" / "solver"


def _tank(**solver) -> dict:
    """Still water 0.1 m deep in a 0.2 m tank at dx = 0.02 m: five rows of five particles."""
    return {"name": "tiny", "resolution": {"dx": 0.02}, "time": {"t_end": 0.004, "dt": 1e-3},
            "walls": [{"name": "tank", "points": [[0.0, 0.2], [0.0, 0.0], [0.1, 0.0], [0.1, 0.2]]}],
            "fluid": [{"name": "water", "min": [0.0, 0.0], "max": [0.1, 0.1]}],
            "probes": [{"name": "P", "kind": "pressure", "position": [0.05, 0.0]}],
            "solver": solver}


class CountingWalls(ExtrapolatedWalls):
    """A toy boundary model: Adami's wall rows, counting how often the step asks for them."""

    calls = 0

    def terms(self, ps, gravity, rho0):
        type(self).calls += 1
        return super().terms(ps, gravity, rho0)


@pytest.fixture
def counting_walls():
    CountingWalls.calls = 0
    BOUNDARY_MODELS.add("counting", CountingWalls)
    yield CountingWalls
    BOUNDARY_MODELS.remove("counting")


def test_a_boundary_model_registered_in_a_test_is_a_case_value_and_runs(counting_walls, tmp_path):
    case = case_from_dict(_tank(walls={"pressure": "counting"}))
    steps = []
    result = api.run(case, tmp_path / "toy", callbacks=[lambda sim, report: steps.append(report)])
    assert len(steps) == 4
    assert counting_walls.calls == len(steps)  # one PPE assembly per step
    # it wraps the default rows unchanged: the same bits as a run with them
    reference = api.run(case_from_dict(_tank()), tmp_path / "default")
    assert result.probes.equals(reference.probes)
    np.testing.assert_array_equal(result.snapshot()[1].point_data["p"], reference.snapshot()[1].point_data["p"])


def test_the_boundary_model_of_docs_plugins_md_runs(tmp_path):
    """The worked example of docs/plugins.md, as a user would paste it (absolute imports)."""
    text = (Path(__file__).resolve().parents[1] / "docs" / "plugins.md").read_text()
    code = text.split("```python\n")[1].split("```")[0].replace("from .walls", "from isph.solver.walls")
    namespace = {}
    exec(compile(code, "walls_any_fluid.py", "exec"), namespace)
    try:
        case = case_from_dict(_tank(walls={"pressure": "any_fluid"}))
        model = Model.from_case(case)
        assert type(model.boundary) is namespace["AnyFluidWalls"] is BOUNDARY_MODELS.get("any_fluid")
        steps = []
        api.run(case, tmp_path / "any", callbacks=[lambda sim, report: steps.append(report)])
        assert len(steps) == 4
    finally:
        BOUNDARY_MODELS.remove("any_fluid")


def test_a_plugin_is_a_valid_value_only_while_registered(counting_walls):
    assert "counting" in config.schema_markdown()
    BOUNDARY_MODELS.remove("counting")
    try:
        with pytest.raises(CaseError):
            case_from_dict(_tank(walls={"pressure": "counting"}))
    finally:
        BOUNDARY_MODELS.add("counting", CountingWalls)


def _set(data: dict, key: str, value) -> dict:
    node = data
    for part in key.split(".")[:-1]:
        node = node.setdefault(part, {})
    node[key.split(".")[-1]] = value
    return data


@pytest.mark.parametrize("key", sorted(FAMILIES))
def test_an_unknown_name_is_one_line_naming_the_choices(key):
    with pytest.raises(CaseError) as err:
        case_from_dict(_set(_tank(), key, "no_such_method"))
    assert len(err.value.problems) == 1
    line = err.value.problems[0]
    assert key in line and "no_such_method" in line
    assert all(name in line for name in FAMILIES[key])


def test_registry_get_names_the_choices():
    reg = Registry("toy family", "solver.toy")
    reg.register("a")(type("A", (), {}))
    assert reg.names() == ("a",) and reg.get("a").name == "a"
    with pytest.raises(UnknownChoiceError, match=r"unknown toy family 'b' \(solver.toy\); choose one of a"):
        reg.get("b")
    with pytest.raises(ValueError, match="already registered"):
        reg.add("a", object())


def _schema_fields(cls, prefix=""):
    for f in dataclasses.fields(cls):
        if f.metadata.get("kind") == "section":
            yield from _schema_fields(config._SECTION_TYPES.get(f.name, f.type), f"{prefix}{f.name}.")
        else:
            yield prefix + f.name, f


def _valid(key: str, name: str) -> dict:
    data = _set(_tank(), key, name)
    if key == "solver.ppe.solver" and name == "gmres":
        _set(data, "solver.ppe.backend", "scipy")  # the compiled backend runs bicgstab only
    return data


#: the plug-in object of Model that each case key selects (None: it feeds one, see the test)
_HOLDER = {"solver.scheme": "scheme", "solver.viscous_positions": "predictor", "solver.walls.pressure": "boundary",
           "solver.free_surface.tension_release": "tension"}


def test_every_method_switch_of_the_schema_maps_to_a_registered_plugin():
    fields = dict(_schema_fields(config.Solver, "solver."))
    strings = {k for k, f in fields.items() if f.metadata.get("kind") == "str"}
    assert strings == {k for k in FAMILIES if k.startswith("solver.")}  # no string switch without a registry
    for key in FAMILIES:
        meta = dict(_schema_fields(config.Case))[key].metadata
        assert meta["choices"] is FAMILIES[key]  # the schema reads the registry itself
        assert len(FAMILIES[key]) >= 2
        for name in FAMILIES[key]:
            assert FAMILIES[key].get(name) is not None
            model = Model.from_case(case_from_dict(_valid(key, name)))  # every registered value builds a model
            if key in _HOLDER:
                assert type(getattr(model, _HOLDER[key])) is FAMILIES[key].get(name)
    assert {k for k, f in fields.items() if f.metadata.get("kind") == "bool" and k.endswith(".enabled")} == \
        set(SWITCHES)


@pytest.mark.parametrize("key", sorted(SWITCHES))
def test_off_is_a_no_op_object(key):
    registry, names = SWITCHES[key]
    attr = key.split(".")[1]
    for value in (True, False):
        model = Model.from_case(case_from_dict(_set(_tank(), key, value)))
        assert type(getattr(model, attr)) is registry.get(names[value])
    off = getattr(Model.from_case(case_from_dict(_set(_tank(), key, False))), attr)
    u = np.ones((3, 2))
    assert (off.apply(None, u, 3, None) == 0 and (u == 1).all()) if attr == "collisions" else \
        off.shift(None, None, None, None, 1e-3) == (0.0, 0.0)
