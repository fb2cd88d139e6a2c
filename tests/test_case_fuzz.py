"""Property-based tests of the case loader: malformed and extreme case files end in a clear error,
one line per problem naming its key, or in a valid run - never a traceback or a hang."""

import dataclasses
import math
import tomllib
from pathlib import Path

import tomli_w
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from isph.setup.cases import _case_files
from isph.setup.config import _SECTION_TYPES, REQUIRED, Case, CaseError, load_case_file
from isph.setup.initial_state import build_particles

BASE = tomllib.loads(_case_files()["dam_break"].read_text())
BASE["resolution"]["dx"] = 0.1  # a small valid case: 5 x 10 fluid particles
BASE["time"]["t_end"] = 0.002


def _scalar_fields(cls, path=()):
    """(path, metadata) of every scalar key of the schema, sections included."""
    for f in dataclasses.fields(cls):
        kind = f.metadata.get("kind")
        if kind == "section":
            yield from _scalar_fields(_SECTION_TYPES.get(f.name, f.type), path + (f.name,))
        elif kind != "list" and kind is not None:
            yield path + (f.name,), f


def _item_fields(list_name, index, cls):
    for f in dataclasses.fields(cls):
        yield (list_name, index, f.name), f


ITEM_TYPES = {f.name: f.metadata["item"] for f in dataclasses.fields(Case) if f.metadata.get("kind") == "list"}
FIELDS = list(_scalar_fields(Case))
for name, items in (("walls", BASE["walls"]), ("fluid", BASE["fluid"]), ("probes", BASE["probes"])):
    for i in range(len(items)):
        FIELDS.extend(_item_fields(name, i, ITEM_TYPES[name]))


def _key(path) -> str:
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (("." if out else "") + part)
    return out


def _wrong_value(field):
    """Values that can never be right for this key."""
    kind = field.metadata["kind"].rstrip("?")
    meta = field.metadata
    options = []
    if kind in ("float", "int"):
        options += [st.text(min_size=1, max_size=8), st.booleans(), st.lists(st.integers(), max_size=3)]
        if kind == "float":
            options.append(st.sampled_from([math.nan, math.inf, -math.inf]))
        else:
            options.append(st.floats(allow_nan=False, allow_infinity=False).filter(lambda v: v != int(v)))
        if meta.get("lo") is not None:
            lo = meta["lo"]
            options.append(st.floats(min_value=-1e12, max_value=lo, exclude_max=not meta.get("lo_open"),
                                     allow_nan=False).map(lambda v: int(v) if kind == "int" else v)
                           .filter(lambda v: v < lo or (meta.get("lo_open") and v == lo)))
        if meta.get("hi") is not None:
            hi = meta["hi"]
            options.append(st.floats(min_value=hi, max_value=1e12, exclude_min=True, allow_nan=False)
                           .map(lambda v: int(v) + 1 if kind == "int" else v).filter(lambda v: v > hi))
    elif kind == "str":
        options += [st.integers(), st.floats(allow_nan=False), st.booleans(), st.lists(st.text(max_size=3), max_size=2)]
        if meta.get("choices"):
            options.append(st.text(max_size=12).filter(lambda v: v not in meta["choices"]))
    elif kind == "bool":
        options += [st.integers(), st.text(max_size=5), st.floats(allow_nan=False)]
    elif kind in ("vec2", "mat2", "points"):
        options += [st.text(max_size=5), st.integers(), st.lists(st.floats(allow_nan=False), min_size=3, max_size=4)
                    if kind == "vec2" else st.lists(st.text(max_size=2), min_size=1, max_size=3)]
    return st.one_of(options)


def _set(data, path, value):
    node = data
    for part in path[:-1]:
        node = node[part] if isinstance(part, int) else node.setdefault(part, {})
    node[path[-1]] = value


@st.composite
def malformed_cases(draw):
    """The base case with 1-3 keys made wrong (wrong type, out of range, unknown or missing),
    and the keys that must appear in the error."""
    data = tomllib.loads(tomli_w.dumps(BASE))
    expected = set()
    for _ in range(draw(st.integers(1, 3))):
        how = draw(st.sampled_from(["wrong", "wrong", "wrong", "unknown", "missing"]))
        if how == "wrong":
            path, f = draw(st.sampled_from(FIELDS))
            _set(data, path, draw(_wrong_value(f)))
            expected.add(_key(path))
        elif how == "unknown":
            table = draw(st.sampled_from([(), ("time",), ("solver",), ("solver", "ppe"), ("walls", 0), ("probes", 1)]))
            name = "zz_" + draw(st.text(alphabet="abcdefghij", min_size=1, max_size=6))
            _set(data, table + (name,), draw(st.integers()))
            expected.add(_key(table + (name,)))
        else:
            path = draw(st.sampled_from([("resolution", "dx"), ("time", "t_end"), ("time", "dt"), ("name",),
                                         ("walls", 0, "points"), ("probes", 0, "kind")]))
            node = data
            for part in path[:-1]:
                node = node[part]
            node.pop(path[-1], None)
            expected.add(_key(path))
    return data, expected


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.function_scoped_fixture])
@given(malformed_cases())
def test_every_malformed_case_gets_one_line_per_problem_naming_each_bad_key(tmp_path_factory, sample):
    data, expected = sample
    path = Path(tmp_path_factory.mktemp("fuzz")) / "case.toml"
    path.write_text(tomli_w.dumps(data))
    try:
        load_case_file(path)
    except CaseError as exc:
        problems = exc.problems
    else:
        raise AssertionError(f"accepted a malformed case: {expected}")
    assert problems and all(p.strip() and "\n" not in p and "Traceback" not in p for p in problems)
    text = "\n".join(problems)
    for key in expected:
        assert key in text, (key, problems)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                HealthCheck.function_scoped_fixture])
@given(st.text(max_size=200))
def test_arbitrary_text_is_a_clear_error_not_a_traceback(tmp_path_factory, text):
    path = Path(tmp_path_factory.mktemp("text")) / "case.toml"
    path.write_text(text, encoding="utf-8")
    try:
        load_case_file(path)
    except CaseError as exc:
        assert exc.problems and all(p.strip() for p in exc.problems)


EXTREME = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10 ** 30, 10 ** 30))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                HealthCheck.function_scoped_fixture])
@given(st.sampled_from([("resolution", "dx"), ("resolution", "h_over_dx"), ("time", "dt"), ("time", "t_end"),
                        ("physics", "rho0"), ("physics", "nu"), ("fluid", 0, "max"), ("walls", 0, "points")]),
       st.lists(EXTREME, min_size=1, max_size=2))
@example(("resolution", "dx"), [2.56805246478582e-285])  # found on CI: dx * dx underflowed to 0
@example(("resolution", "dx"), [5e-324])
@example(("walls", 0, "points"), [1e308])
@example(("walls", 0, "points"), [1e-200])  # a segment whose squared length underflows
def test_extreme_values_end_in_a_clear_error_or_a_valid_run(tmp_path_factory, path, values):
    from isph.runtime.simulation import SimulationError, run_case

    data = tomllib.loads(tomli_w.dumps(BASE))
    if path[-1] == "max":
        value = [BASE["fluid"][0]["max"][0], values[0]]
    elif path[-1] == "points":
        value = [[0.0, values[0]], [0.0, 0.0], [2.0, 0.0], [2.0, 1.5]]
    else:
        value = values[0]
    _set(data, path, value)
    folder = Path(tmp_path_factory.mktemp("extreme"))
    (folder / "case.toml").write_text(tomli_w.dumps(data))
    try:
        case = load_case_file(folder / "case.toml")
        ps = build_particles(case)
    except CaseError as exc:
        assert exc.problems and all(p.strip() and "\n" not in p for p in exc.problems)
        return
    if ps.n > 20_000 or case.time.t_end / min(case.time.dt, 1.0) > 50:
        return  # valid but too long for a unit test: checked to build
    try:
        summary = run_case(case, folder / "run", progress=False)
    except SimulationError as exc:  # a clear stop, e.g. a Courant number far above 1
        assert "step " in str(exc)
    else:
        assert summary["status"] == "completed"


def test_required_keys_are_required():
    required = [_key(p) for p, f in FIELDS if f.default is REQUIRED]
    assert "resolution.dx" in required and "time.t_end" in required


def test_a_wall_segment_of_zero_length_is_named():
    data = tomllib.loads(tomli_w.dumps(BASE))
    data["walls"][0]["points"] = [[0.0, 1.5], [0.0, 0.0], [0.0, 0.0], [2.0, 0.0]]
    try:
        __import__("isph.setup.config", fromlist=["case_from_dict"]).case_from_dict(data)
    except CaseError as exc:
        assert any("walls[0].points: points 1 and 2 coincide" in p for p in exc.problems), exc.problems
    else:
        raise AssertionError("accepted a zero-length wall segment")
