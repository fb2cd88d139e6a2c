"""The Python API: load or build a case, run it, read its results (``import isph``).

    import isph

    case = isph.load_case("dam_break", ["resolution.dx=0.025", "time.t_end=0.5"])
    result = isph.run(case, "runs/my_dam_break")
    result.probes["front"]          # a pandas Series indexed by time (s)
    result.summary["steps"]
    t, mesh = result.snapshot(-1)   # the last frame, as a meshio mesh

A run writes the same directory `isph run` writes (docs/outputs.md); :func:`open_run` reads one
back, finished or still running. To watch or step a run, use a :class:`~isph.runtime.simulation.Simulation`
(``isph.Simulation``) and callbacks (the protocol: :mod:`isph.runtime.callbacks`)::

    def energy(sim, report):                      # after every step: sim.particles, sim.t, the StepReport
        print(sim.t, 0.5 * (sim.particles.m * (sim.particles.u ** 2).sum(axis=1)).sum())

    with isph.Simulation(case, "runs/b", callbacks=[energy]) as sim:
        while not sim.done:                       # the same run as sim.run() or `isph run`
            sim.step()
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence


@dataclass
class RunResult:
    """The outputs of a run directory: its summary, probe series and snapshots."""

    run_dir: Path
    summary: dict = field(default_factory=dict)

    @property
    def probes(self):
        """probes.csv as a pandas DataFrame indexed by the time t (s); units in :attr:`probe_units`."""
        import pandas as pd

        from .runtime.io import read_probes

        header, data = read_probes(self.run_dir)
        frame = pd.DataFrame(data, columns=header) if header else pd.DataFrame()
        return frame.set_index("t") if "t" in frame else frame

    @property
    def probe_units(self) -> dict[str, str]:
        """Probe name -> unit (Pa, m), from probes.json."""
        from .runtime.io import describe_probes

        return {name: c.get("unit", "") for name, c in describe_probes(self.run_dir).items()}

    def snapshots(self) -> list[tuple[float, Path]]:
        """(t, path) of every .vtu frame of the run, in time order."""
        from .runtime.io import read_pvd

        return read_pvd(self.run_dir)

    def snapshot(self, index: int = -1):
        """(t, meshio.Mesh) of one frame: points, and point data p, u, rho, kind, id, normal, wall_id, ..."""
        import meshio

        t, path = self.snapshots()[index]
        return t, meshio.read(path)

    @property
    def case(self):
        """The run's resolved case (its case.toml)."""
        from .setup.config import load_case_file

        return load_case_file(self.run_dir / "case.toml")


def open_run(run_dir: str | Path) -> RunResult:
    """The results in a run directory written by `isph run` or :func:`run`."""
    import json

    run_dir = Path(run_dir)
    if not (run_dir / "probes.csv").is_file():
        raise FileNotFoundError(f"{run_dir} holds no run (no probes.csv)")
    summary_path = run_dir / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.is_file() else {}
    return RunResult(run_dir, summary)


def run(case, out_dir: str | Path, *, progress: bool = False, overwrite: bool = False, resume: bool = False,
        callbacks: Sequence = (), callback: Callable | None = None) -> RunResult:
    """Run ``case`` (a :class:`~isph.setup.config.Case`, or the name or path :func:`load_case` takes) into
    ``out_dir``, as `isph run` does; returns its :class:`RunResult`. Raises
    :class:`~isph.errors.SimulationError` if a check stops the run (the directory then holds the
    last good state), :class:`~isph.runtime.callbacks.CallbackError` if a callback raised and
    :class:`~isph.runtime.rundir.RunDirectoryError` if ``out_dir`` holds another run and ``overwrite``
    is not set. ``callbacks``: functions ``f(sim, report)`` or callback objects
    (:mod:`isph.runtime.callbacks`); ``callback(state, particles, report)`` is the older form, called
    after each step with the loop state, the particle set and the step's report."""
    from .runtime.simulation import run_case

    if isinstance(case, (str, Path)):
        case = load_case(str(case))
    summary = run_case(case, Path(out_dir), progress=progress, resume=resume, overwrite=overwrite,
                       callback=callback, callbacks=callbacks)
    return RunResult(Path(out_dir), summary)


def load_case(name_or_path: str, overrides: Sequence[str] = ()):
    """A built-in case by name (`isph cases`) or a TOML case file, with ``key=value`` overrides."""
    from .setup.cases import load_case as _load

    return _load(name_or_path, list(overrides))


def case_from_dict(data: dict, source: str = "case"):
    """A case from a dict laid out as a case file (docs/cases.md); raises CaseError listing every problem."""
    from .setup.config import case_from_dict as _from_dict

    return _from_dict(data, source)


def builtin_cases() -> dict[str, str]:
    """Name -> one-line description of every built-in case."""
    from .setup.cases import builtin_cases as _builtin

    return _builtin()
