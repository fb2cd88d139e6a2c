"""Studies: named grids of runs (case x scheme x resolution), run in parallel with dask.distributed.

A study is data, like a case. Built-in studies are TOML files in ``isph/studies``; a user's
own study is a file of the same form (docs/studies.md)::

    name = "impact_pressure"
    description = "one line"
    report = "impact_pressure"        # tables and figures made afterwards (isph.study.reports)

    [[grid]]                          # every combination of the lists below is one run
    case = "zhou_dam_break"           # a built-in case or a case file (relative to the study file)
    scheme = ["c1ki", "mls"]
    dx = [0.02, 0.01]
    set = ["time.t_end=1.855"]        # overrides for every run of this grid
    label = "short"                   # appended to the run ids (two grids of one case and scheme)

Each run writes a normal run directory ``OUT/runs/<run id>``. A run is *finished* when its
``summary.json`` exists (written last, atomically) and its ``case.toml`` is the run's resolved
case; a study started again skips finished runs and continues the runs that were in flight from
their checkpoints (or starts them again if they had none). The probe series of all runs are collected into
``OUT/series.csv``
(one row per run, time and probe) and the runs into ``OUT/runs.csv``.
"""

from __future__ import annotations

import itertools
import json
import logging
import math
import os
import shutil
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Sequence

from ..setup.config import Case, CaseError, dump_case

_GRID_KEYS = {"case", "scheme", "dx", "set", "label"}
_STUDY_KEYS = {"name", "description", "report", "grid"}


class StudyError(ValueError):
    """Problems in a study file; ``problems`` holds one line each."""

    def __init__(self, problems: Sequence[str]):
        self.problems = list(problems)
        super().__init__("\n".join(self.problems))


@dataclass(frozen=True)
class RunSpec:
    """One run of a study: a case with its overrides."""

    run_id: str
    case: str
    scheme: str | None
    dx: float | None
    overrides: tuple[str, ...]

    def all_overrides(self) -> list[str]:
        out = list(self.overrides)
        if self.scheme is not None:
            out.append(f"solver.scheme={self.scheme}")
        if self.dx is not None:
            out.append(f"resolution.dx={self.dx!r}")
        return out


@dataclass(frozen=True)
class Study:
    name: str
    description: str
    report: str
    runs: tuple[RunSpec, ...]
    source: str = ""


@dataclass
class StudyResult:
    """What a study did: run ids skipped (finished before), run now, and the summary of each run."""

    out_dir: Path
    skipped: list[str] = field(default_factory=list)
    ran: list[str] = field(default_factory=list)
    summaries: dict[str, dict] = field(default_factory=dict)
    report: Any = None

    @property
    def failed(self) -> list[str]:
        return [k for k, s in self.summaries.items() if s.get("status") != "completed"]


# ------------------------------------------------------------------------------------------ loading


def _study_files() -> dict[str, Path]:
    folder = resources.files("isph").joinpath("studies")
    return {Path(f.name).stem: Path(str(f)) for f in folder.iterdir() if f.name.endswith(".toml")}


def builtin_studies() -> dict[str, str]:
    """Name -> one-line description of every built-in study."""
    return {name: tomllib.loads(path.read_text()).get("description", "")
            for name, path in sorted(_study_files().items())}


def _as_list(value, key: str, kind, problems: list[str]) -> list:
    values = value if isinstance(value, list) else [value]
    out = []
    for v in values:
        if kind is float and isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0:
            out.append(float(v))
        elif kind is str and isinstance(v, str) and v:
            out.append(v)
        else:
            want = "a positive number" if kind is float else "a non-empty string"
            problems.append(f"{key}: {v!r} is not {want}")
    return out


def study_from_dict(data: dict, source: str = "study", base: Path | None = None) -> Study:
    """Build a study from a parsed TOML table, reporting every problem at once."""
    problems: list[str] = []
    for key in sorted(set(data) - _STUDY_KEYS):
        problems.append(f"{key}: unknown key (known: {', '.join(sorted(_STUDY_KEYS))})")
    name = data.get("name")
    if not isinstance(name, str) or not name:
        problems.append("name: required, a non-empty string")
    report = data.get("report", "probes")
    from .reports import REPORTS

    if report not in REPORTS:
        problems.append(f"report: {report!r} is not one of {', '.join(REPORTS)}")
    grids = data.get("grid")
    if not isinstance(grids, list) or not grids or not all(isinstance(g, dict) for g in grids):
        problems.append("grid: required, one or more [[grid]] tables")
        grids = []
    runs: list[RunSpec] = []
    for i, g in enumerate(grids):
        key = f"grid[{i}]"
        for k in sorted(set(g) - _GRID_KEYS):
            problems.append(f"{key}.{k}: unknown key (known: {', '.join(sorted(_GRID_KEYS))})")
        case = g.get("case")
        if not isinstance(case, str) or not case:
            problems.append(f"{key}.case: required, a built-in case name or a case file")
            continue
        if base is not None and case.endswith(".toml") and not Path(case).is_absolute():
            case = str(base / case)
        schemes = _as_list(g["scheme"], f"{key}.scheme", str, problems) if "scheme" in g else [None]
        dxs = _as_list(g["dx"], f"{key}.dx", float, problems) if "dx" in g else [None]
        sets = _as_list(g.get("set", []), f"{key}.set", str, problems)
        label = g.get("label", "")
        if not isinstance(label, str) or not all(c.isalnum() or c in "_." for c in label):
            problems.append(f"{key}.label: {label!r} must be a word (letters, digits, _ and .)")
            label = ""
        for scheme, dx in itertools.product(schemes, dxs):
            parts = [Path(case).stem] + ([scheme] if scheme else []) + ([f"dx{dx:g}"] if dx else []) \
                + ([label] if label else [])
            runs.append(RunSpec("-".join(parts), case, scheme, dx, tuple(sets)))
    seen: set[str] = set()
    for r in runs:
        if r.run_id in seen:
            problems.append(f"grid: the run {r.run_id} appears twice")
        seen.add(r.run_id)
    if problems:
        raise StudyError([f"{source}: {p}" for p in problems])
    return Study(name, str(data.get("description", "")), report, tuple(runs), source)


def load_study(name_or_path: str) -> Study:
    """A built-in study by name, or a study file by path."""
    files = _study_files()
    if name_or_path in files:
        return study_from_dict(tomllib.loads(files[name_or_path].read_text()), name_or_path)
    path = Path(name_or_path)
    if not path.is_file():
        raise StudyError([f"{name_or_path}: neither a built-in study ({', '.join(sorted(files))}) nor a file"])
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise StudyError([f"{path}: not valid TOML: {exc}"]) from None
    return study_from_dict(data, str(path), base=path.parent)


def resolve_cases(study: Study, extra_overrides: Sequence[str] = ()) -> dict[str, Case]:
    """The resolved case of every run (all problems of all runs reported together)."""
    from ..setup.cases import load_case

    cases, problems = {}, []
    for run in study.runs:
        try:
            cases[run.run_id] = load_case(run.case, [*run.all_overrides(), *extra_overrides])
        except CaseError as exc:
            problems.extend(f"{run.run_id}: {p}" for p in exc.problems)
    if problems:
        raise StudyError(problems)
    return cases


# ------------------------------------------------------------------------------------------ running


def same_case(run_dir: Path, case: Case) -> bool:
    """``run_dir/case.toml`` is this case, reading the same data files (the SHA-256 of a time_series
    CSV in the run's manifest). The cases are compared as loaded by this version's schema, so a
    key added since the run was made counts with its default value."""
    from ..runtime.rundir import MANIFEST_NAME, data_files
    from ..setup.config import load_case_file

    try:
        if dump_case(load_case_file(run_dir / "case.toml")) != dump_case(case):
            return False
        data = data_files(case)
        if not data:
            return True
        recorded = json.loads((run_dir / MANIFEST_NAME).read_text()).get("data_files", {})
        return recorded == data
    except (OSError, ValueError, AttributeError, CaseError):
        return False


def is_finished(run_dir: Path, case: Case) -> bool:
    """The run in ``run_dir`` ended (summary.json written) with exactly this case."""
    return (run_dir / "summary.json").is_file() and same_case(run_dir, case)


def estimated_cost(case: Case) -> float:
    """Relative cost of a run, particles x steps ~ particles / dx x t_end, to start the longest first."""
    from ..setup.initial_state import estimated_particles

    return estimated_particles(case) / case.resolution.dx * case.time.t_end


def execute_run(case: Case, run_dir: str, threads: int) -> dict:
    """Run one case into ``run_dir`` with ``threads`` Numba threads (on a dask worker): from the
    checkpoint an interrupted attempt left, else in a fresh directory. A run that fails records it
    in its summary; the failure is returned, not raised."""
    import numba

    from ..runtime.checkpoint import CheckpointError
    from ..runtime.simulation import SimulationError, run_case

    numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
    path = Path(run_dir)
    try:
        if (path / "checkpoint.npz").is_file() and same_case(path, case):
            try:  # an interrupted attempt that left a checkpoint goes on from it
                return run_case(case, path, progress=False, resume=True)
            except CheckpointError:
                pass
        if path.exists():
            shutil.rmtree(path)  # the remains of an interrupted attempt
        return run_case(case, path, progress=False)
    except SimulationError:
        return json.loads((path / "summary.json").read_text())


def _local_cluster(workers: int):
    from dask.distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                           silence_logs=logging.ERROR)
    return cluster, Client(cluster)


def run_study(study: Study, out_dir: Path, scheduler: str | None = None, workers: int | None = None,
              threads_per_run: int | None = None, extra_overrides: Sequence[str] = (),
              progress: bool = True) -> StudyResult:
    """Run every unfinished run of ``study`` into ``out_dir/runs`` through dask.distributed, then
    collect the series. ``scheduler``: the address of an existing cluster (isph installed on its
    workers); default: a local cluster of ``workers`` processes (default: one per core)."""
    from ..runtime.rundir import DirectoryLock

    out_dir = Path(out_dir)
    cases = resolve_cases(study, extra_overrides)
    with DirectoryLock(out_dir, "study"):  # two studies into one directory would delete each other's runs
        return _run_study_in(study, out_dir, cases, scheduler, workers, threads_per_run, progress)


def _run_study_in(study, out_dir, cases, scheduler, workers, threads_per_run, progress) -> StudyResult:
    from tqdm import tqdm

    runs_dir = out_dir / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)
    result = StudyResult(out_dir)
    todo = []
    for run in study.runs:
        if is_finished(runs_dir / run.run_id, cases[run.run_id]):
            result.skipped.append(run.run_id)
        else:
            todo.append(run)
    todo.sort(key=lambda r: -estimated_cost(cases[r.run_id]))
    cores = os.cpu_count() or 1
    bar = tqdm(total=len(study.runs), initial=len(result.skipped), disable=not progress, unit="run",
               desc=f"study {study.name}", bar_format="{desc}: {n}/{total} runs done [{elapsed}{postfix}]")
    try:
        if todo:
            from dask.distributed import Client, as_completed

            cluster = None
            if scheduler:
                client = Client(scheduler, timeout=10)
                threads = threads_per_run or 1
            else:
                n = max(1, min(workers or cores, len(todo)))
                cluster, client = _local_cluster(n)
                threads = threads_per_run or max(1, cores // n)
            try:
                futures = {}
                for run in todo:
                    case = cases[run.run_id]
                    fut = client.submit(execute_run, case, str(runs_dir / run.run_id), threads, pure=False,
                                        key=f"isph-{study.name}-{run.run_id}", priority=estimated_cost(case))
                    futures[fut] = run.run_id
                for fut in as_completed(futures):
                    run_id = futures[fut]
                    result.ran.append(run_id)
                    try:
                        summary = fut.result()
                    except Exception as exc:  # a bug in one run must not lose the others
                        summary = {"status": "error", "message": f"{type(exc).__name__}: {exc}"}
                    if summary.get("status") != "completed":
                        bar.write(f"study {study.name}: run {run_id} failed: {summary.get('message', '')}")
                    bar.set_postfix_str(f"last: {run_id}", refresh=False)
                    bar.update(1)
            finally:
                client.close()
                if cluster is not None:
                    cluster.close()
    finally:
        bar.close()
    for run in study.runs:
        path = runs_dir / run.run_id / "summary.json"
        result.summaries[run.run_id] = json.loads(path.read_text()) if path.is_file() else {"status": "missing"}
    from .reports import write_report

    result.report = write_report(study, cases, out_dir)
    return result
