"""Built-in cases, shipped as TOML files beside this module, and the case loader.

``load_case("dam_break")`` or ``load_case("my_case.toml", ["time.t_end=0.5"])``.
"""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path
from typing import Sequence

from ..config import Case, CaseError, apply_overrides, case_from_dict, load_case_file


def _case_files() -> dict[str, Path]:
    folder = resources.files(__name__)
    return {Path(f.name).stem: Path(str(f)) for f in folder.iterdir() if f.name.endswith(".toml")}


def builtin_cases() -> dict[str, str]:
    """Name -> one-line description of every built-in case."""
    out = {}
    for name, path in sorted(_case_files().items()):
        out[name] = tomllib.loads(path.read_text()).get("description", "")
    return out


def load_case(name_or_path: str, overrides: Sequence[str] = ()) -> Case:
    """A built-in case by name, or a case file by path, with ``key=value`` overrides applied."""
    files = _case_files()
    if name_or_path in files:
        data = tomllib.loads(files[name_or_path].read_text())
        apply_overrides(data, overrides)
        return case_from_dict(data, name_or_path)
    path = Path(name_or_path)
    if not path.exists():
        raise CaseError([f"{name_or_path}: neither a built-in case ({', '.join(sorted(files))}) nor a file"])
    return load_case_file(path, overrides)
