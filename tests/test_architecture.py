"""The package's layers (docs/architecture.md): no module imports a layer above its own, and there is
no import cycle, counting imports inside functions too."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "isph"

#: bottom to top; a module may import its own layer and the layers below it
LAYERS = {"errors": 0, "_version": 0, "registry": 0, "sph": 1, "operators": 2, "solver": 3, "setup": 4,
          "runtime": 5, "analysis": 6, "study": 7, "api": 8, "bench": 8, "cli": 8, "__init__": 8}


def _module(path: Path) -> str:
    parts = list(path.relative_to(SRC.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path) -> set[str]:
    """Every isph module the file imports, anywhere in it (``from . import x`` counts as module x)."""
    mod = _module(path)
    package = mod if path.name == "__init__.py" else mod.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target == "isph" or target.startswith("isph."):
                for alias in node.names:
                    candidate = f"{target}.{alias.name}"
                    found.add(candidate if _exists(candidate) else target)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.startswith("isph."))
    found.discard(mod)
    return {m for m in found if _exists(m)}


def _exists(mod: str) -> bool:
    rel = Path(*mod.split(".")[1:])
    return (SRC / rel).with_suffix(".py").is_file() or (SRC / rel / "__init__.py").is_file()


def _layer(mod: str) -> int:
    parts = mod.split(".")
    return LAYERS["__init__"] if len(parts) == 1 else LAYERS[parts[1]]


GRAPH = {_module(p): _imports(p) for p in SRC.rglob("*.py")}


def test_every_module_belongs_to_a_layer():
    assert all(mod == "isph" or mod.split(".")[1] in LAYERS for mod in GRAPH), sorted(GRAPH)


@pytest.mark.parametrize("mod", sorted(GRAPH))
def test_no_import_runs_up_a_layer(mod):
    up = sorted(t for t in GRAPH[mod] if _layer(t) > _layer(mod))
    assert not up, f"{mod} (layer {_layer(mod)}) imports a higher layer: {up}"


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A cycle of the directed graph as [a, b, ..., a], or None (depth-first search)."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for t in sorted(graph.get(m, ())):
            if state.get(t) == 1:
                return stack[stack.index(t):] + [t]
            if t not in state:
                found = visit(t)
                if found:
                    return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state:
            found = visit(m)
            if found:
                return found
    return None


def test_no_import_cycle():
    # a package's __init__ importing its own children is no cycle of behaviour: those edges are left out
    graph = {m: {t for t in ts if not t.startswith(m + ".")} for m, ts in GRAPH.items()}
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_the_cycle_search_finds_a_cycle_of_three_and_none_in_a_chain():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None


# ------------------------------------------------------------------------------------------ function length

#: issue 13: the step and the run loop read as a short sequence of named parts
FUNCTION_LIMIT = 60
SHORT_LAYERS = ("solver", "runtime")


def _long_functions(path: Path, limit: int = FUNCTION_LIMIT) -> list[str]:
    """Functions (methods, Numba kernels, nested functions) longer than ``limit`` lines, def to last line."""
    return [f"{n.name} (line {n.lineno}): {n.end_lineno - n.lineno + 1} lines"
            for n in ast.walk(ast.parse(path.read_text()))
            if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) and n.end_lineno - n.lineno + 1 > limit]


@pytest.mark.parametrize("path", sorted(p for layer in SHORT_LAYERS for p in (SRC / layer).glob("*.py")),
                         ids=lambda p: f"{p.parent.name}/{p.name}")
def test_no_function_of_the_solver_and_run_layers_is_over_60_lines(path):
    long = _long_functions(path)
    assert not long, f"{path.parent.name}/{path.name}: " + "; ".join(long)


def test_the_length_count_sees_a_long_function(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("def f():\n" + "    x = 1\n" * 70)
    assert _long_functions(f) == ["f (line 1): 71 lines"]
